// Packet round trips and every rejection path of decode_packet.
#include <array>
#include <cstdint>
#include <vector>

#include "check.hpp"
#include "qcdos/packet.hpp"

using qcdos::Status;

int main() {
  // CRC-16/CCITT-FALSE check value.
  const std::uint8_t digits[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  QCDOS_CHECK_EQ(qcdos::crc16_ccitt(digits, 9), 0x29B1);

  std::uint32_t lcg = 12345u;
  auto next = [&lcg]() { return lcg = lcg * 1664525u + 1013904223u; };
  for (std::int32_t R : {1, 2, 5, 19, 255, 1000, 65535, 1 << 20}) {
    for (std::size_t n : {std::size_t{1}, std::size_t{2}, std::size_t{3}, std::size_t{7}}) {
      std::vector<std::int32_t> z(n), back(n, 99);
      for (auto& v : z) v = static_cast<std::int32_t>(next() % static_cast<std::uint32_t>(2 * R + 1)) - R;
      z[0] = R;  // extremes
      if (n > 1) z[1] = -R;
      std::vector<std::uint8_t> buf(qcdos::packet_size(n, R));
      std::size_t written = 0;
      qcdos::PacketHeader h{0xBEEF, 0xDEADBEEFu, 0x5A};
      QCDOS_CHECK(qcdos::encode_packet(h, z.data(), n, R, buf.data(), buf.size(), written) == Status::ok);
      QCDOS_CHECK_EQ(written, buf.size());
      qcdos::PacketHeader g;
      QCDOS_CHECK(qcdos::decode_packet(buf.data(), written, n, R, g, back.data()) == Status::ok);
      QCDOS_CHECK_EQ(g.sender, 0xBEEF);
      QCDOS_CHECK_EQ(g.step, 0xDEADBEEFu);
      QCDOS_CHECK_EQ(g.sync, 0x5A);
      QCDOS_CHECK(back == z);
      // Wrong length, bad CRC.
      QCDOS_CHECK(qcdos::decode_packet(buf.data(), written - 1, n, R, g, back.data()) == Status::packet_wrong_length);
      auto bad = buf;
      bad[3] ^= 0x01;
      QCDOS_CHECK(qcdos::decode_packet(bad.data(), written, n, R, g, back.data()) == Status::packet_bad_crc);
    }
  }
  // Unknown version (CRC recomputed so that only the version check can fail).
  std::array<std::int32_t, 2> z{1, -1};
  std::array<std::uint8_t, 64> buf{};
  std::size_t written = 0;
  QCDOS_CHECK(qcdos::encode_packet({1, 2, 3}, z.data(), 2, 5, buf.data(), buf.size(), written) == Status::ok);
  auto refresh_crc = [&]() {
    const std::uint16_t crc = qcdos::crc16_ccitt(buf.data(), written - 2);
    buf[written - 2] = static_cast<std::uint8_t>(crc >> 8);
    buf[written - 1] = static_cast<std::uint8_t>(crc & 0xFF);
  };
  qcdos::PacketHeader g{};
  std::array<std::int32_t, 2> out{7, 7};
  buf[0] = 2;
  refresh_crc();
  QCDOS_CHECK(qcdos::decode_packet(buf.data(), written, 2, 5, g, out.data()) == Status::packet_unknown_version);
  buf[0] = qcdos::kPacketVersion;
  // Index out of range: R = 5 uses 4 bits per index, codes 11..15 are invalid.
  buf[8] = 0x0F;  // first code = 15 → z = 10 > R
  refresh_crc();
  QCDOS_CHECK(qcdos::decode_packet(buf.data(), written, 2, 5, g, out.data()) == Status::packet_index_out_of_range);
  QCDOS_CHECK(out[0] == 7 && out[1] == 7);  // untouched on rejection
  // Padding bits: R = 2 (3 bits) × 2 indices = 6 bits, two padding bits.
  QCDOS_CHECK(qcdos::encode_packet({1, 2, 3}, z.data(), 2, 2, buf.data(), buf.size(), written) == Status::ok);
  buf[8] |= 0x80;
  refresh_crc();
  QCDOS_CHECK(qcdos::decode_packet(buf.data(), written, 2, 2, g, out.data()) == Status::packet_bad_padding);
  // Encoder refusals.
  std::array<std::int32_t, 2> too_big{6, 0};
  QCDOS_CHECK(qcdos::encode_packet({}, too_big.data(), 2, 5, buf.data(), buf.size(), written) ==
              Status::packet_index_out_of_range);
  QCDOS_CHECK(qcdos::encode_packet({}, z.data(), 2, 5, buf.data(), 5, written) == Status::buffer_too_small);
  QCDOS_TEST_MAIN_END();
}
