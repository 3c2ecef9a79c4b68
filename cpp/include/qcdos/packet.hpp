// Wire format of one agent's packet for one instant.
//
//   offset  size  field
//   0       1     version (kPacketVersion)
//   1       2     sender id, little endian
//   3       4     instant number k, little endian
//   7       1     sync byte: number of successful instants so far, mod 256
//   8       P     n indices, each stored as z + R in ceil(log2(2R+1)) bits,
//                 packed LSB first; unused bits of the last byte are zero
//   8+P     2     CRC-16/CCITT-FALSE over bytes [0, 8+P), big endian
//
// Only integers travel: the receiver multiplies by its own θ(k−1)·2σ. Both
// ends must agree on n and R (they are part of the network configuration, not
// of the packet); a mismatch shows up as a wrong length or a bad index.
#pragma once

#include <cstddef>
#include <cstdint>

#include "qcdos/crc16.hpp"
#include "qcdos/status.hpp"
#include "qcdos/uniform_quantizer.hpp"

namespace qcdos {

inline constexpr std::uint8_t kPacketVersion = 1;
inline constexpr std::size_t kPacketHeaderBytes = 8;
inline constexpr std::size_t kPacketCrcBytes = 2;

struct PacketHeader {
  std::uint16_t sender = 0;
  std::uint32_t step = 0;
  std::uint8_t sync = 0;
};

/// Total packet length in bytes for n indices of quantizer range R; 0 for an
/// R outside [1, kMaxQuantizerR] (no packet exists for it).
constexpr std::size_t packet_size(std::size_t n, std::int32_t R) noexcept {
  if (R < 1 || R > kMaxQuantizerR) return 0;
  const std::size_t bits = n * static_cast<std::size_t>(index_bits(R));
  return kPacketHeaderBytes + (bits + 7) / 8 + kPacketCrcBytes;
}

/// Serialises header and indices into `buffer`. Refuses indices outside [−R, R]
/// (packet_index_out_of_range) and short buffers (buffer_too_small); writes the
/// length to `written` on success.
inline Status encode_packet(const PacketHeader& header, const std::int32_t* indices, std::size_t n,
                            std::int32_t R, std::uint8_t* buffer, std::size_t capacity,
                            std::size_t& written) noexcept {
  if (R < 1 || R > kMaxQuantizerR) return Status::invalid_argument;
  const std::size_t total = packet_size(n, R);
  if (capacity < total) return Status::buffer_too_small;
  for (std::size_t c = 0; c < n; ++c)
    if (indices[c] < -R || indices[c] > R) return Status::packet_index_out_of_range;
  buffer[0] = kPacketVersion;
  buffer[1] = static_cast<std::uint8_t>(header.sender & 0xFFu);
  buffer[2] = static_cast<std::uint8_t>(header.sender >> 8);
  for (int b = 0; b < 4; ++b) buffer[3 + b] = static_cast<std::uint8_t>((header.step >> (8 * b)) & 0xFFu);
  buffer[7] = header.sync;
  const int bits = index_bits(R);
  std::uint8_t* payload = buffer + kPacketHeaderBytes;
  const std::size_t payload_bytes = total - kPacketHeaderBytes - kPacketCrcBytes;
  for (std::size_t i = 0; i < payload_bytes; ++i) payload[i] = 0;
  std::size_t bit_pos = 0;
  for (std::size_t c = 0; c < n; ++c) {
    const std::uint32_t code = static_cast<std::uint32_t>(indices[c] + R);
    for (int b = 0; b < bits; ++b, ++bit_pos)
      if ((code >> b) & 1u) payload[bit_pos / 8] = static_cast<std::uint8_t>(payload[bit_pos / 8] | (1u << (bit_pos % 8)));
  }
  const std::uint16_t crc = crc16_ccitt(buffer, total - kPacketCrcBytes);
  buffer[total - 2] = static_cast<std::uint8_t>(crc >> 8);
  buffer[total - 1] = static_cast<std::uint8_t>(crc & 0xFFu);
  written = total;
  return Status::ok;
}

/// Parses a packet. Checks, in order: length, CRC, version, padding, index
/// range. On any failure `header` and `indices` are left untouched.
inline Status decode_packet(const std::uint8_t* data, std::size_t length, std::size_t n, std::int32_t R,
                            PacketHeader& header, std::int32_t* indices) noexcept {
  if (R < 1 || R > kMaxQuantizerR) return Status::invalid_argument;
  const std::size_t total = packet_size(n, R);
  if (data == nullptr || length != total) return Status::packet_wrong_length;
  const std::uint16_t crc = crc16_ccitt(data, total - kPacketCrcBytes);
  const std::uint16_t sent = static_cast<std::uint16_t>((static_cast<std::uint16_t>(data[total - 2]) << 8) | data[total - 1]);
  if (crc != sent) return Status::packet_bad_crc;
  if (data[0] != kPacketVersion) return Status::packet_unknown_version;
  const int bits = index_bits(R);
  const std::uint8_t* payload = data + kPacketHeaderBytes;
  const std::size_t used_bits = n * static_cast<std::size_t>(bits);
  const std::size_t payload_bytes = total - kPacketHeaderBytes - kPacketCrcBytes;
  for (std::size_t bit = used_bits; bit < payload_bytes * 8; ++bit)
    if ((payload[bit / 8] >> (bit % 8)) & 1u) return Status::packet_bad_padding;
  // Decode into a check pass first so that a bad index leaves `indices` untouched.
  std::size_t bit_pos = 0;
  for (std::size_t c = 0; c < n; ++c) {
    std::uint32_t code = 0;
    for (int b = 0; b < bits; ++b, ++bit_pos) code |= static_cast<std::uint32_t>((payload[bit_pos / 8] >> (bit_pos % 8)) & 1u) << b;
    if (code > static_cast<std::uint32_t>(2 * R)) return Status::packet_index_out_of_range;
  }
  bit_pos = 0;
  for (std::size_t c = 0; c < n; ++c) {
    std::uint32_t code = 0;
    for (int b = 0; b < bits; ++b, ++bit_pos) code |= static_cast<std::uint32_t>((payload[bit_pos / 8] >> (bit_pos % 8)) & 1u) << b;
    indices[c] = static_cast<std::int32_t>(code) - R;
  }
  header.sender = static_cast<std::uint16_t>(data[1] | (static_cast<std::uint16_t>(data[2]) << 8));
  header.step = 0;
  for (int b = 0; b < 4; ++b) header.step |= static_cast<std::uint32_t>(data[3 + b]) << (8 * b);
  header.sync = data[7];
  return Status::ok;
}

}  // namespace qcdos
