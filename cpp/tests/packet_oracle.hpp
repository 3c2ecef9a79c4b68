// An independent reading of the wire format documented in packet.hpp's header
// comment, shared by the seeded malformed-input test (test_packet_fuzz.cpp) and
// the coverage-guided fuzz targets (cpp/fuzz/): a second implementation to
// compare the firmware's decode_packet with, verdict by verdict.
//
// It is deliberately written differently from packet.hpp: the CRC goes one
// message bit at a time, indices are read most significant bit first, widths
// and codes are computed in 64-bit arithmetic, and the result is a std::vector.
#pragma once

#include <cstddef>
#include <cstdint>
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
};

/// The verdict of the documented format for n indices of range R, checks in
/// the documented order: length, CRC, version, padding, index range. Only for
/// R in [1, kMaxQuantizerR] (other R have no packet format).
inline ExpectedPacket parse_packet(const std::uint8_t* d, std::size_t size, std::size_t n, std::int32_t R) {
  ExpectedPacket e{qcdos::Status::ok, {}, {}};
  int bits = 1;
  while ((std::int64_t{1} << bits) < 2 * std::int64_t{R} + 1) ++bits;
  const std::size_t payload = (n * static_cast<std::size_t>(bits) + 7) / 8;
  if (d == nullptr || size != 8 + payload + 2) return {qcdos::Status::packet_wrong_length, {}, {}};
  const std::uint16_t sent = static_cast<std::uint16_t>(d[size - 2] << 8 | d[size - 1]);
  if (crc_bitwise(d, size - 2) != sent) return {qcdos::Status::packet_bad_crc, {}, {}};
  if (d[0] != 1) return {qcdos::Status::packet_unknown_version, {}, {}};
  auto bit = [&](std::size_t k) { return (d[8 + k / 8] >> (k % 8)) & 1; };
  for (std::size_t k = n * bits; k < payload * 8; ++k)
    if (bit(k)) return {qcdos::Status::packet_bad_padding, {}, {}};
  for (std::size_t c = 0; c < n; ++c) {
    std::int64_t code = 0;
    for (int b = bits - 1; b >= 0; --b) code = code * 2 + bit(c * bits + b);
    if (code > 2 * std::int64_t{R}) return {qcdos::Status::packet_index_out_of_range, {}, {}};
    e.indices.push_back(static_cast<std::int32_t>(code - R));
  }
  e.header.sender = static_cast<std::uint16_t>(d[1] | d[2] << 8);
  e.header.step = std::uint32_t{d[3]} | std::uint32_t{d[4]} << 8 | std::uint32_t{d[5]} << 16 | std::uint32_t{d[6]} << 24;
  e.header.sync = d[7];
  return e;
}

inline ExpectedPacket parse_packet(const std::vector<std::uint8_t>& d, std::size_t n, std::int32_t R) {
  return parse_packet(d.empty() ? nullptr : d.data(), d.size(), n, R);
}

}  // namespace qcdos_test
