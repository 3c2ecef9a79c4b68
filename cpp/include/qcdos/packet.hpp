// Wire format of one agent's packet for one instant: packet format version 2
// (docs/recovery.md, "Wire format"). Two profiles, told apart by the first byte.
//
// Full profile (any network), 15-byte header:
//   offset  size  field
//   0       1     version = 2
//   1       1     flags: bit 0 refresh, bit 1 request; other bits zero
//   2       2     network configuration id
//   4       1     n, the state size
//   5       2     R, the quantizer range
//   7       2     sender id
//   9       4     instant k
//   13      1     epoch e mod 256
//   14      1     age of the last success, k − ℓ (0 = none, or 256 or more)
//   15      P     n indices, z + R in ceil(log2(2R+1)) bits each, LSB first;
//                 unused bits of the last byte are zero
//   15+P    S     refresh only: scalar width w (1 byte: 4 or 8), x̃ (n × w
//                 bytes, IEEE 754 little endian), θ (w bytes), guard (0 or 1)
//   end     2     CRC-16/CCITT-FALSE over every byte before it, big endian
//
// Compact profile (≤ 256 agents, n ≤ 16, index width ≤ 16 bits, configuration
// ids 0–15), 5-byte header:
//   0   bits 7–6 = 11, bit 5 refresh, bit 4 request, bits 3–0 configuration id
//   1   bits 7–4 = n − 1, bits 3–0 = index width − 1
//   2   sender id
//   3   instant k mod 256
//   4   bits 7–4 = epoch mod 16, bits 3–0 = age (0 = none, or 16 or more)
//   then indices, refresh body and CRC as in the full profile.
//
// Integers are little endian. A packet identifies its format, so a receiver
// configured differently refuses it with a status naming the field
// (packet_profile_mismatch, packet_config_mismatch, packet_state_size_mismatch,
// packet_range_mismatch, packet_scalar_mismatch) instead of reading wrong indices.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>

#include "qcdos/crc16.hpp"
#include "qcdos/status.hpp"
#include "qcdos/uniform_quantizer.hpp"

namespace qcdos {

inline constexpr std::uint8_t kPacketVersion = 2;
inline constexpr std::size_t kPacketCrcBytes = 2;
inline constexpr std::size_t kFullHeaderBytes = 15;
inline constexpr std::size_t kCompactHeaderBytes = 5;
/// Limits of the compact profile.
inline constexpr std::size_t kCompactMaxStateSize = 16;
inline constexpr int kCompactMaxIndexBits = 16;
inline constexpr std::uint16_t kCompactMaxConfigId = 15;
inline constexpr std::uint16_t kCompactMaxSender = 255;
/// Limits of the full profile's one-byte n and two-byte R.
inline constexpr std::size_t kFullMaxStateSize = 255;
inline constexpr std::int32_t kFullMaxR = 65535;

enum class PacketProfile : std::uint8_t { full = 0, compact = 1 };

/// What a receiver expects of every packet (and a sender writes into it).
struct PacketFormat {
  PacketProfile profile = PacketProfile::full;
  std::uint16_t config_id = 0;  ///< the network configuration id the user sets
};

/// Verification window W of docs/recovery.md: 256 (full) or 16 (compact); also
/// the modulus of the epoch field and the bound of the age field.
constexpr std::uint32_t verification_window(PacketProfile p) noexcept { return p == PacketProfile::full ? 256u : 16u; }

constexpr std::size_t packet_header_bytes(PacketProfile p) noexcept {
  return p == PacketProfile::full ? kFullHeaderBytes : kCompactHeaderBytes;
}

struct PacketHeader {
  std::uint16_t sender = 0;
  std::uint32_t step = 0;   ///< instant k (decoded from the compact profile: k mod 256)
  std::uint8_t epoch = 0;   ///< epoch field: e mod 256 (full) or mod 16 (compact)
  std::uint8_t age = 0;     ///< k − ℓ, or 0: no success yet or ℓ outside the window
  bool request = false;     ///< the sender has a doubtful or stale slot
  bool refresh = false;     ///< a refresh body follows the indices
};
// Agent's admission reads step … refresh as one 8-byte word: keep them adjacent.
static_assert(sizeof(bool) == 1 && offsetof(PacketHeader, epoch) == offsetof(PacketHeader, step) + 4 &&
                  offsetof(PacketHeader, age) == offsetof(PacketHeader, step) + 5 &&
                  offsetof(PacketHeader, request) == offsetof(PacketHeader, step) + 6 &&
                  offsetof(PacketHeader, refresh) == offsetof(PacketHeader, step) + 7,
              "PacketHeader: step, epoch, age, request and refresh must be adjacent");

/// The header fields step … refresh a neighbour slot expects of its next
/// packet (Agent::Neighbour::expected): PacketHeader's layout from `step` on, so that
/// the agent compares the two as one 8-byte word.
struct ExpectedHeader {
  std::uint32_t step = 0;
  std::uint8_t epoch = 0, age = 0, request = 0, refresh = 0;  ///< refresh 0xFF: the slot cannot verify
};
static_assert(sizeof(ExpectedHeader) == 8 && offsetof(PacketHeader, refresh) - offsetof(PacketHeader, step) ==
                                                 offsetof(ExpectedHeader, refresh),
              "ExpectedHeader mirrors PacketHeader's step … refresh bytes");

/// The refresh body a sender writes: its x̃(k−1) (n values), θ(k−1) and θ's guard flag.
template <class Scalar>
struct RefreshView {
  const Scalar* xtilde = nullptr;
  Scalar theta = Scalar(0);
  bool guard = false;
};

/// Where decode_packet writes a refresh body (xtilde: room for n values).
template <class Scalar>
struct RefreshOutput {
  Scalar* xtilde = nullptr;
  Scalar theta = Scalar(0);
  bool guard = false;
};

/// True when (profile, n, R) has a wire format: R in [1, kMaxQuantizerR] and,
/// full, n ≤ 255 and R ≤ 65535; compact, 1 ≤ n ≤ 16 and index width ≤ 16 bits.
constexpr bool packet_format_fits(PacketProfile profile, std::size_t n, std::int32_t R) noexcept {
  if (R < 1 || R > kMaxQuantizerR) return false;
  if (profile == PacketProfile::full) return n <= kFullMaxStateSize && R <= kFullMaxR;
  return n >= 1 && n <= kCompactMaxStateSize && index_bits(R) <= kCompactMaxIndexBits;
}

/// Total packet length in bytes; 0 when no packet of this format exists
/// (packet_format_fits is false, or a refresh with a scalar width other than 4 or 8).
constexpr std::size_t packet_size(std::size_t n, std::int32_t R, PacketProfile profile = PacketProfile::full,
                                  bool refresh = false, std::size_t scalar_width = 8) noexcept {
  if (!packet_format_fits(profile, n, R)) return 0;
  if (refresh && scalar_width != 4 && scalar_width != 8) return 0;
  const std::size_t bits = n * static_cast<std::size_t>(index_bits(R));
  const std::size_t body = refresh ? 2 + (n + 1) * scalar_width : 0;
  return packet_header_bytes(profile) + (bits + 7) / 8 + body + kPacketCrcBytes;
}

namespace packet_detail {

template <class Scalar>
constexpr bool kWireScalar = std::numeric_limits<Scalar>::is_iec559 && (sizeof(Scalar) == 4 || sizeof(Scalar) == 8);

template <class Scalar>
inline void put_scalar(std::uint8_t* out, Scalar v) noexcept {
  static_assert(kWireScalar<Scalar>, "refresh bodies carry IEEE 754 binary32 or binary64");
  if constexpr (sizeof(Scalar) == 4) {
    std::uint32_t bits;
    std::memcpy(&bits, &v, 4);
    for (int b = 0; b < 4; ++b) out[b] = static_cast<std::uint8_t>((bits >> (8 * b)) & 0xFFu);
  } else {
    std::uint64_t bits;
    std::memcpy(&bits, &v, 8);
    for (int b = 0; b < 8; ++b) out[b] = static_cast<std::uint8_t>((bits >> (8 * b)) & 0xFFu);
  }
}

template <class Scalar>
inline Scalar get_scalar(const std::uint8_t* in) noexcept {
  static_assert(kWireScalar<Scalar>, "refresh bodies carry IEEE 754 binary32 or binary64");
  Scalar v;
  if constexpr (sizeof(Scalar) == 4) {
    std::uint32_t bits = 0;
    for (int b = 0; b < 4; ++b) bits |= static_cast<std::uint32_t>(in[b]) << (8 * b);
    std::memcpy(&v, &bits, 4);
  } else {
    std::uint64_t bits = 0;
    for (int b = 0; b < 8; ++b) bits |= static_cast<std::uint64_t>(in[b]) << (8 * b);
    std::memcpy(&v, &bits, 8);
  }
  return v;
}

// Finite without <cmath> classification calls (bits of the exponent not all ones).
template <class Scalar>
inline bool finite(Scalar v) noexcept {
  return v - v == Scalar(0);
}

inline std::uint32_t read_code(const std::uint8_t* payload, std::size_t& bit_pos, int bits) noexcept {
  std::uint32_t code = 0;
  for (int b = 0; b < bits; ++b, ++bit_pos)
    code |= static_cast<std::uint32_t>((payload[bit_pos / 8] >> (bit_pos % 8)) & 1u) << b;
  return code;
}

}  // namespace packet_detail

/// Serialises one packet of `format`: the header fields, n indices and, when
/// `refresh` is not null, the refresh body. Refuses a format that does not fit
/// (invalid_argument: see packet_format_fits; also a compact sender id > 255 or
/// configuration id > 15, or header fields wider than the profile's), indices
/// outside [−R, R] (packet_index_out_of_range) and short buffers
/// (buffer_too_small); writes the length to `written` on success. header.refresh
/// is ignored: the body pointer decides.
template <class Scalar = double>
inline Status encode_packet(const PacketFormat& format, const PacketHeader& header, const std::int32_t* indices,
                            std::size_t n, std::int32_t R, const RefreshView<Scalar>* refresh, std::uint8_t* buffer,
                            std::size_t capacity, std::size_t& written) noexcept {
  const PacketProfile profile = format.profile;
  if (!packet_format_fits(profile, n, R)) return Status::invalid_argument;
  const bool compact = profile == PacketProfile::compact;
  if (compact && (format.config_id > kCompactMaxConfigId || header.sender > kCompactMaxSender || header.epoch > 15 ||
                  header.age > 15))
    return Status::invalid_argument;
  const std::size_t total = packet_size(n, R, profile, refresh != nullptr, sizeof(Scalar));
  if (buffer == nullptr || capacity < total) return Status::buffer_too_small;
  for (std::size_t c = 0; c < n; ++c)
    if (indices[c] < -R || indices[c] > R) return Status::packet_index_out_of_range;
  if (refresh != nullptr && n > 0 && refresh->xtilde == nullptr) return Status::invalid_argument;
  const std::uint8_t flag_refresh = refresh != nullptr ? 1u : 0u, flag_request = header.request ? 1u : 0u;
  if (compact) {
    buffer[0] = static_cast<std::uint8_t>(0xC0u | (flag_refresh << 5) | (flag_request << 4) | (format.config_id & 0x0Fu));
    buffer[1] = static_cast<std::uint8_t>(((n - 1) << 4) | static_cast<std::size_t>(index_bits(R) - 1));
    buffer[2] = static_cast<std::uint8_t>(header.sender);
    buffer[3] = static_cast<std::uint8_t>(header.step & 0xFFu);
    buffer[4] = static_cast<std::uint8_t>((header.epoch << 4) | header.age);
  } else {
    buffer[0] = kPacketVersion;
    buffer[1] = static_cast<std::uint8_t>(flag_refresh | (flag_request << 1));
    buffer[2] = static_cast<std::uint8_t>(format.config_id & 0xFFu);
    buffer[3] = static_cast<std::uint8_t>(format.config_id >> 8);
    buffer[4] = static_cast<std::uint8_t>(n);
    buffer[5] = static_cast<std::uint8_t>(R & 0xFF);
    buffer[6] = static_cast<std::uint8_t>((R >> 8) & 0xFF);
    buffer[7] = static_cast<std::uint8_t>(header.sender & 0xFFu);
    buffer[8] = static_cast<std::uint8_t>(header.sender >> 8);
    for (int b = 0; b < 4; ++b) buffer[9 + b] = static_cast<std::uint8_t>((header.step >> (8 * b)) & 0xFFu);
    buffer[13] = header.epoch;
    buffer[14] = header.age;
  }
  const int bits = index_bits(R);
  const std::size_t head = packet_header_bytes(profile);
  std::uint8_t* payload = buffer + head;
  const std::size_t payload_bytes = (n * static_cast<std::size_t>(bits) + 7) / 8;
  for (std::size_t i = 0; i < payload_bytes; ++i) payload[i] = 0;
  std::size_t bit_pos = 0;
  for (std::size_t c = 0; c < n; ++c) {
    const std::uint32_t code = static_cast<std::uint32_t>(indices[c] + R);
    for (int b = 0; b < bits; ++b, ++bit_pos)
      if ((code >> b) & 1u) payload[bit_pos / 8] = static_cast<std::uint8_t>(payload[bit_pos / 8] | (1u << (bit_pos % 8)));
  }
  if (refresh != nullptr) {
    std::uint8_t* body = payload + payload_bytes;
    body[0] = static_cast<std::uint8_t>(sizeof(Scalar));
    std::size_t at = 1;
    for (std::size_t c = 0; c < n; ++c, at += sizeof(Scalar)) packet_detail::put_scalar(body + at, refresh->xtilde[c]);
    packet_detail::put_scalar(body + at, refresh->theta);
    at += sizeof(Scalar);
    body[at] = refresh->guard ? 1u : 0u;
  }
  const std::uint16_t crc = crc16_ccitt(buffer, total - kPacketCrcBytes);
  buffer[total - 2] = static_cast<std::uint8_t>(crc >> 8);
  buffer[total - 1] = static_cast<std::uint8_t>(crc & 0xFFu);
  written = total;
  return Status::ok;
}

/// Parses a packet for a receiver of `format`, n indices, range R and Scalar.
/// Checks, in order: length (at least a CRC and a first byte), CRC, profile and
/// version (packet_unknown_version, packet_profile_mismatch), the header's
/// format fields (packet_config_mismatch, packet_state_size_mismatch,
/// packet_range_mismatch), a refresh body's scalar width
/// (packet_scalar_mismatch), the exact length, padding, index range, the
/// refresh body's values (finite x̃, finite θ > 0, guard 0 or 1:
/// packet_bad_refresh). A refresh packet needs `refresh` (its body goes there;
/// null: invalid_argument). On any failure nothing is written.
template <class Scalar = double>
inline Status decode_packet(const std::uint8_t* data, std::size_t length, std::size_t n, std::int32_t R,
                            const PacketFormat& format, PacketHeader& header, std::int32_t* indices,
                            RefreshOutput<Scalar>* refresh) noexcept {
  const PacketProfile profile = format.profile;
  if (!packet_format_fits(profile, n, R)) return Status::invalid_argument;
  if (data == nullptr || length < 1 + kPacketCrcBytes) return Status::packet_wrong_length;
  const std::uint16_t crc = crc16_ccitt(data, length - kPacketCrcBytes);
  const std::uint16_t sent =
      static_cast<std::uint16_t>((static_cast<std::uint16_t>(data[length - 2]) << 8) | data[length - 1]);
  if (crc != sent) return Status::packet_bad_crc;
  const bool compact_packet = (data[0] & 0xC0u) == 0xC0u;
  if (!compact_packet && data[0] != kPacketVersion) return Status::packet_unknown_version;
  if (compact_packet != (profile == PacketProfile::compact)) return Status::packet_profile_mismatch;
  const std::size_t head = packet_header_bytes(profile);
  if (length < head + kPacketCrcBytes) return Status::packet_wrong_length;
  const int bits = index_bits(R);
  bool is_refresh = false;
  if (compact_packet) {
    if ((data[0] & 0x0Fu) != format.config_id) return Status::packet_config_mismatch;
    if (static_cast<std::size_t>(data[1] >> 4) + 1 != n) return Status::packet_state_size_mismatch;
    if ((data[1] & 0x0F) + 1 != bits) return Status::packet_range_mismatch;
    is_refresh = (data[0] & 0x20u) != 0;
  } else {
    if ((data[1] & ~0x03u) != 0) return Status::packet_unknown_version;  // flags of a later format
    if (static_cast<std::uint16_t>(data[2] | (data[3] << 8)) != format.config_id) return Status::packet_config_mismatch;
    if (data[4] != n) return Status::packet_state_size_mismatch;
    if (static_cast<std::int32_t>(data[5] | (data[6] << 8)) != R) return Status::packet_range_mismatch;
    is_refresh = (data[1] & 0x01u) != 0;
  }
  const std::size_t payload_bytes = (n * static_cast<std::size_t>(bits) + 7) / 8;
  if (is_refresh) {
    if (length < head + payload_bytes + 1 + kPacketCrcBytes) return Status::packet_wrong_length;
    const std::uint8_t width = data[head + payload_bytes];
    if (width != sizeof(Scalar)) return Status::packet_scalar_mismatch;
    if (refresh == nullptr || (n > 0 && refresh->xtilde == nullptr)) return Status::invalid_argument;
  }
  if (length != packet_size(n, R, profile, is_refresh, sizeof(Scalar))) return Status::packet_wrong_length;
  const std::uint8_t* payload = data + head;
  const std::size_t used_bits = n * static_cast<std::size_t>(bits);
  for (std::size_t bit = used_bits; bit < payload_bytes * 8; ++bit)
    if ((payload[bit / 8] >> (bit % 8)) & 1u) return Status::packet_bad_padding;
  // A check pass first, so that a bad index leaves `indices` untouched.
  std::size_t bit_pos = 0;
  for (std::size_t c = 0; c < n; ++c)
    if (packet_detail::read_code(payload, bit_pos, bits) > static_cast<std::uint32_t>(2 * R))
      return Status::packet_index_out_of_range;
  const std::uint8_t* body = payload + payload_bytes + 1;
  if (is_refresh) {
    for (std::size_t c = 0; c < n; ++c)
      if (!packet_detail::finite(packet_detail::get_scalar<Scalar>(body + c * sizeof(Scalar))))
        return Status::packet_bad_refresh;
    const Scalar theta = packet_detail::get_scalar<Scalar>(body + n * sizeof(Scalar));
    const std::uint8_t guard = body[(n + 1) * sizeof(Scalar)];
    if (!packet_detail::finite(theta) || !(theta > Scalar(0)) || guard > 1) return Status::packet_bad_refresh;
  }
  bit_pos = 0;
  for (std::size_t c = 0; c < n; ++c)
    indices[c] = static_cast<std::int32_t>(packet_detail::read_code(payload, bit_pos, bits)) - R;
  if (compact_packet) {
    header.sender = data[2];
    header.step = data[3];
    header.epoch = static_cast<std::uint8_t>(data[4] >> 4);
    header.age = static_cast<std::uint8_t>(data[4] & 0x0Fu);
    header.request = (data[0] & 0x10u) != 0;
  } else {
    header.sender = static_cast<std::uint16_t>(data[7] | (static_cast<std::uint16_t>(data[8]) << 8));
    header.step = 0;
    for (int b = 0; b < 4; ++b) header.step |= static_cast<std::uint32_t>(data[9 + b]) << (8 * b);
    header.epoch = data[13];
    header.age = data[14];
    header.request = (data[1] & 0x02u) != 0;
  }
  header.refresh = is_refresh;
  if (is_refresh) {
    for (std::size_t c = 0; c < n; ++c) refresh->xtilde[c] = packet_detail::get_scalar<Scalar>(body + c * sizeof(Scalar));
    refresh->theta = packet_detail::get_scalar<Scalar>(body + n * sizeof(Scalar));
    refresh->guard = body[(n + 1) * sizeof(Scalar)] != 0;
  }
  return Status::ok;
}

}  // namespace qcdos
