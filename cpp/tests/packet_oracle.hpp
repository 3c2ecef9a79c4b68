// An independent reading of packet format version 2 (docs/recovery.md, "Wire
// format"; packet.hpp's header comment), shared by the seeded malformed-input
// test (test_packet_fuzz.cpp) and the coverage-guided fuzz targets (cpp/fuzz/):
// a second implementation to compare the firmware's decode_packet with,
// verdict by verdict.
//
// It is deliberately written differently from packet.hpp: the CRC goes one
// message bit at a time, indices are read most significant bit first, widths
// and codes are computed in 64-bit arithmetic, fields are read with one
// little-endian helper, and the result is a std::vector.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include "qcdos/packet.hpp"
#include "qcdos/status.hpp"

namespace qcdos_test {

// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) one message bit at a time,
// compared with the register's top bit, where crc16.hpp XORs a whole byte into
// the register first: a second implementation of the same definition.
inline std::uint16_t crc_bitwise(const std::uint8_t* data, std::size_t n) {
  std::uint16_t crc = 0xFFFF;
  for (std::size_t i = 0; i < n; ++i)
    for (int b = 7; b >= 0; --b) {
      const bool top = ((crc >> 15) & 1u) != (((data[i] >> b) & 1u) != 0);
      crc = static_cast<std::uint16_t>(crc << 1);
      if (top) crc ^= 0x1021;
    }
  return crc;
}

/// Overwrites the last two bytes with a valid CRC over whatever precedes them.
inline void seal_crc(std::uint8_t* data, std::size_t n) {
  if (n < 2) return;
  const std::uint16_t crc = crc_bitwise(data, n - 2);
  data[n - 2] = static_cast<std::uint8_t>(crc >> 8);
  data[n - 1] = static_cast<std::uint8_t>(crc & 0xFF);
}

struct ExpectedPacket {
  qcdos::Status status;
  qcdos::PacketHeader header;
  std::vector<std::int32_t> indices;
  std::vector<double> xtilde;  ///< refresh body (as double), empty for a normal packet
  double theta = 0;
  bool guard = false;
};

inline std::uint64_t little_endian(const std::uint8_t* p, int bytes) {
  std::uint64_t v = 0;
  for (int b = bytes - 1; b >= 0; --b) v = v << 8 | p[b];
  return v;
}

inline double wire_real(const std::uint8_t* p, std::size_t width) {
  if (width == 4) {
    const std::uint32_t bits = static_cast<std::uint32_t>(little_endian(p, 4));
    float f;
    std::memcpy(&f, &bits, 4);
    return f;
  }
  const std::uint64_t bits = little_endian(p, 8);
  double d;
  std::memcpy(&d, &bits, 8);
  return d;
}

/// The verdict of the documented format for a receiver of `format`, n indices
/// of range R and scalar width `width` (4 or 8), checks in the documented
/// order: length, CRC, version/profile, format fields, scalar width, exact
/// length, padding, index range, refresh values. Only for (n, R) with a wire
/// format (qcdos::packet_format_fits).
inline ExpectedPacket parse_packet(const std::uint8_t* d, std::size_t size, std::size_t n, std::int32_t R,
                                   qcdos::PacketFormat format = {}, std::size_t width = 8) {
  using qcdos::Status;
  auto fail = [](Status s) { return ExpectedPacket{s, {}, {}, {}, 0, false}; };
  int bits = 1;
  while ((std::int64_t{1} << bits) < 2 * std::int64_t{R} + 1) ++bits;
  const bool compact_rx = format.profile == qcdos::PacketProfile::compact;
  const std::size_t head = compact_rx ? 5 : 15;
  const std::size_t payload = (n * static_cast<std::size_t>(bits) + 7) / 8;
  if (d == nullptr || size < 3) return fail(Status::packet_wrong_length);
  if (crc_bitwise(d, size - 2) != static_cast<std::uint16_t>(d[size - 2] << 8 | d[size - 1]))
    return fail(Status::packet_bad_crc);
  const bool compact = d[0] >= 0xC0;
  if (!compact && d[0] != 2) return fail(Status::packet_unknown_version);
  if (compact != compact_rx) return fail(Status::packet_profile_mismatch);
  if (size < head + 2) return fail(Status::packet_wrong_length);
  bool refresh;
  if (compact) {
    if ((d[0] & 15) != format.config_id) return fail(Status::packet_config_mismatch);
    if (std::size_t{d[1]} / 16 + 1 != n) return fail(Status::packet_state_size_mismatch);
    if (d[1] % 16 + 1 != bits) return fail(Status::packet_range_mismatch);
    refresh = (d[0] / 32) % 2 == 1;
  } else {
    if (d[1] > 3) return fail(Status::packet_unknown_version);
    if (little_endian(d + 2, 2) != format.config_id) return fail(Status::packet_config_mismatch);
    if (d[4] != n) return fail(Status::packet_state_size_mismatch);
    if (little_endian(d + 5, 2) != static_cast<std::uint64_t>(R)) return fail(Status::packet_range_mismatch);
    refresh = d[1] % 2 == 1;
  }
  std::size_t expected = head + payload + 2;
  if (refresh) {
    if (size < head + payload + 3) return fail(Status::packet_wrong_length);
    if (d[head + payload] != width) return fail(Status::packet_scalar_mismatch);
    expected += 2 + (n + 1) * width;
  }
  if (size != expected) return fail(Status::packet_wrong_length);
  auto bit = [&](std::size_t k) { return (d[head + k / 8] >> (k % 8)) & 1; };
  for (std::size_t k = n * bits; k < payload * 8; ++k)
    if (bit(k)) return fail(Status::packet_bad_padding);
  ExpectedPacket e{Status::ok, {}, {}, {}, 0, false};
  for (std::size_t c = 0; c < n; ++c) {
    std::int64_t code = 0;
    for (int b = bits - 1; b >= 0; --b) code = code * 2 + bit(c * bits + b);
    if (code > 2 * std::int64_t{R}) return fail(Status::packet_index_out_of_range);
    e.indices.push_back(static_cast<std::int32_t>(code - R));
  }
  if (refresh) {
    const std::uint8_t* body = d + head + payload + 1;
    for (std::size_t c = 0; c < n; ++c) {
      e.xtilde.push_back(wire_real(body + c * width, width));
      if (!std::isfinite(e.xtilde.back())) return fail(Status::packet_bad_refresh);
    }
    e.theta = wire_real(body + n * width, width);
    const std::uint8_t guard = body[(n + 1) * width];
    if (!std::isfinite(e.theta) || e.theta <= 0 || guard > 1) return fail(Status::packet_bad_refresh);
    e.guard = guard == 1;
  }
  if (compact) {
    e.header.sender = d[2];
    e.header.step = d[3];
    e.header.epoch = static_cast<std::uint8_t>(d[4] / 16);
    e.header.age = static_cast<std::uint8_t>(d[4] % 16);
    e.header.request = (d[0] / 16) % 2 == 1;
  } else {
    e.header.sender = static_cast<std::uint16_t>(little_endian(d + 7, 2));
    e.header.step = static_cast<std::uint32_t>(little_endian(d + 9, 4));
    e.header.epoch = d[13];
    e.header.age = d[14];
    e.header.request = d[1] / 2 == 1;
  }
  e.header.refresh = refresh;
  return e;
}

inline ExpectedPacket parse_packet(const std::vector<std::uint8_t>& d, std::size_t n, std::int32_t R,
                                   qcdos::PacketFormat format = {}, std::size_t width = 8) {
  return parse_packet(d.empty() ? nullptr : d.data(), d.size(), n, R, format, width);
}

}  // namespace qcdos_test
