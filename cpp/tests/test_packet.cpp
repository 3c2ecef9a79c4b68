// Packet format version 2: round trips in both profiles (normal and refresh
// packets, double and float bodies), the documented sizes, every named
// mismatch and every rejection path of decode_packet, and the encoder's refusals.
#include <array>
#include <cstdint>
#include <cstring>
#include <vector>

#include "check.hpp"
#include "qcdos/packet.hpp"

using qcdos::PacketFormat;
using qcdos::PacketProfile;
using qcdos::Status;

namespace {

void qcdos_reseal(std::vector<std::uint8_t>& d) {
  const std::uint16_t crc = qcdos::crc16_ccitt(d.data(), d.size() - 2);
  d[d.size() - 2] = static_cast<std::uint8_t>(crc >> 8);
  d[d.size() - 1] = static_cast<std::uint8_t>(crc & 0xFF);
}

std::uint32_t lcg = 12345u;
std::uint32_t next() { return lcg = lcg * 1664525u + 1013904223u; }

template <class Scalar>
void round_trip(const PacketFormat& f, std::size_t n, std::int32_t R, bool refresh) {
  const bool compact = f.profile == PacketProfile::compact;
  std::vector<std::int32_t> z(n), back(n, 99);
  for (auto& v : z) v = static_cast<std::int32_t>(next() % static_cast<std::uint32_t>(2 * R + 1)) - R;
  if (n > 0) z[0] = R;  // extremes
  if (n > 1) z[1] = -R;
  std::vector<Scalar> x(n), xb(n, Scalar(9));
  for (std::size_t c = 0; c < n; ++c) x[c] = static_cast<Scalar>(0.1 * static_cast<double>(c) - 3.25e7);
  const qcdos::RefreshView<Scalar> body{x.data(), Scalar(1.5e-30), true};
  std::vector<std::uint8_t> buf(qcdos::packet_size(n, R, f.profile, refresh, sizeof(Scalar)));
  QCDOS_CHECK(!buf.empty());
  std::size_t written = 0;
  qcdos::PacketHeader h;
  h.sender = compact ? 0xBE : 0xBEEF;
  h.step = 0xDEADBEEFu;
  h.epoch = compact ? 11 : 0xA5;
  h.age = compact ? 7 : 0x5A;
  h.request = true;
  QCDOS_CHECK(qcdos::encode_packet<Scalar>(f, h, z.data(), n, R, refresh ? &body : nullptr, buf.data(), buf.size(),
                                           written) == Status::ok);
  QCDOS_CHECK_EQ(written, buf.size());
  qcdos::PacketHeader g;
  qcdos::RefreshOutput<Scalar> out{xb.data(), Scalar(0), false};
  QCDOS_CHECK(qcdos::decode_packet<Scalar>(buf.data(), written, n, R, f, g, back.data(), &out) == Status::ok);
  QCDOS_CHECK_EQ(g.sender, h.sender);
  QCDOS_CHECK_EQ(g.step, compact ? 0xEFu : 0xDEADBEEFu);  // the compact profile carries k mod 256
  QCDOS_CHECK(g.epoch == h.epoch && g.age == h.age && g.request && g.refresh == refresh);
  QCDOS_CHECK(back == z);
  if (refresh) {
    QCDOS_CHECK(std::memcmp(xb.data(), x.data(), n * sizeof(Scalar)) == 0 && out.theta == body.theta && out.guard);
  } else {
    for (Scalar v : xb) QCDOS_CHECK(v == Scalar(9));
  }
  // Wrong length, bad CRC.
  {
    const Status cut = qcdos::decode_packet<Scalar>(buf.data(), written - 1, n, R, f, g, back.data(), &out);
    // The CRC is read from the last two bytes whatever the length: a cut packet
    // fails it, or (when the shifted bytes happen to match) the length check.
    QCDOS_CHECK(cut == Status::packet_bad_crc || cut == Status::packet_wrong_length);
  }
  auto longer = buf;
  longer.push_back(0);
  qcdos_reseal(longer);
  QCDOS_CHECK(qcdos::decode_packet<Scalar>(longer.data(), longer.size(), n, R, f, g, back.data(), &out) ==
              Status::packet_wrong_length);
  auto bad = buf;
  bad[3] ^= 0x01;
  QCDOS_CHECK(qcdos::decode_packet<Scalar>(bad.data(), written, n, R, f, g, back.data(), &out) == Status::packet_bad_crc);
}

}  // namespace

int main() {
  // CRC-16/CCITT-FALSE check value.
  const std::uint8_t digits[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  QCDOS_CHECK_EQ(qcdos::crc16_ccitt(digits, 9), 0x29B1);

  for (const PacketFormat f : {PacketFormat{PacketProfile::full, 0}, PacketFormat{PacketProfile::full, 0xC0DE},
                               PacketFormat{PacketProfile::compact, 0}, PacketFormat{PacketProfile::compact, 13}})
    for (std::int32_t R : {1, 2, 5, 19, 255, 1000, 32767, 65535})
      for (std::size_t n : {std::size_t{1}, std::size_t{2}, std::size_t{3}, std::size_t{7}, std::size_t{16}})
        for (bool refresh : {false, true}) {
          if (!qcdos::packet_format_fits(f.profile, n, R)) continue;
          round_trip<double>(f, n, R, refresh);
          round_trip<float>(f, n, R, refresh);
        }

  // The documented sizes (docs/recovery.md, "Message sizes"): n = 2, R = 5.
  QCDOS_CHECK_EQ(qcdos::packet_size(2, 5, PacketProfile::full), 18u);
  QCDOS_CHECK_EQ(qcdos::packet_size(2, 5, PacketProfile::compact), 8u);
  QCDOS_CHECK_EQ(qcdos::packet_size(2, 5, PacketProfile::full, true, 4), 32u);
  QCDOS_CHECK_EQ(qcdos::packet_size(2, 5, PacketProfile::compact, true, 4), 22u);
  QCDOS_CHECK_EQ(qcdos::packet_size(2, 5, PacketProfile::full, true, 8), 44u);
  QCDOS_CHECK_EQ(qcdos::packet_size(2, 5, PacketProfile::compact, true, 8), 34u);
  // Formats that do not exist.
  QCDOS_CHECK_EQ(qcdos::packet_size(17, 5, PacketProfile::compact), 0u);
  QCDOS_CHECK_EQ(qcdos::packet_size(2, 32768, PacketProfile::compact), 0u);  // 17-bit indices
  QCDOS_CHECK_EQ(qcdos::packet_size(256, 5, PacketProfile::full), 0u);
  QCDOS_CHECK_EQ(qcdos::packet_size(2, 5, PacketProfile::full, true, 2), 0u);

  // The packet: sender 3, instant 17, indices (1, -5), R = 5.
  const std::array<std::int32_t, 2> z{1, -5};
  std::array<std::uint8_t, 64> buf{};
  std::size_t written = 0;
  qcdos::PacketHeader h;
  h.sender = 3;
  h.step = 17;
  const PacketFormat full{}, compact{PacketProfile::compact, 0};
  QCDOS_CHECK(qcdos::encode_packet<double>(full, h, z.data(), 2, 5, nullptr, buf.data(), buf.size(), written) == Status::ok);
  QCDOS_CHECK_EQ(written, 18u);
  qcdos::PacketHeader g{};
  std::array<std::int32_t, 2> out{7, 7};
  auto decode = [&](std::size_t n, std::int32_t R, const PacketFormat& f) {
    return qcdos::decode_packet<double>(buf.data(), written, n, R, f, g, out.data(), nullptr);
  };
  QCDOS_CHECK(decode(2, 5, full) == Status::ok);
  QCDOS_CHECK(decode(2, 6, full) == Status::packet_range_mismatch);  // same 4-bit width, another R
  QCDOS_CHECK(decode(1, 5, full) == Status::packet_state_size_mismatch);
  QCDOS_CHECK(decode(2, 5, PacketFormat{PacketProfile::full, 1}) == Status::packet_config_mismatch);
  QCDOS_CHECK(decode(2, 5, compact) == Status::packet_profile_mismatch);
  QCDOS_CHECK(qcdos::encode_packet<double>(compact, h, z.data(), 2, 5, nullptr, buf.data(), buf.size(), written) ==
              Status::ok);
  QCDOS_CHECK_EQ(written, 8u);  // the paper example's normal packet in 8 bytes, CRC included
  QCDOS_CHECK(decode(2, 5, compact) == Status::ok && g.sender == 3 && g.step == 17 && out == z);
  QCDOS_CHECK(decode(2, 9, compact) == Status::packet_range_mismatch);  // 5 bits instead of 4
  QCDOS_CHECK(decode(3, 5, compact) == Status::packet_state_size_mismatch);
  QCDOS_CHECK(decode(2, 5, PacketFormat{PacketProfile::compact, 2}) == Status::packet_config_mismatch);
  QCDOS_CHECK(decode(2, 5, full) == Status::packet_profile_mismatch);

  // Single-field corruptions behind a valid CRC.
  auto refresh_crc = [&]() {
    const std::uint16_t crc = qcdos::crc16_ccitt(buf.data(), written - 2);
    buf[written - 2] = static_cast<std::uint8_t>(crc >> 8);
    buf[written - 1] = static_cast<std::uint8_t>(crc & 0xFF);
  };
  QCDOS_CHECK(qcdos::encode_packet<double>(full, h, z.data(), 2, 5, nullptr, buf.data(), buf.size(), written) == Status::ok);
  buf[0] = 1;  // version 1
  refresh_crc();
  QCDOS_CHECK(decode(2, 5, full) == Status::packet_unknown_version);
  buf[0] = qcdos::kPacketVersion;
  buf[1] = 0x04;  // a flag this version does not define
  refresh_crc();
  QCDOS_CHECK(decode(2, 5, full) == Status::packet_unknown_version);
  buf[1] = 0;
  // Index out of range: R = 5 uses 4 bits per index, codes 11..15 are invalid.
  buf[15] = 0x0F;  // first code = 15 → z = 10 > R
  refresh_crc();
  out = {7, 7};
  QCDOS_CHECK(decode(2, 5, full) == Status::packet_index_out_of_range);
  QCDOS_CHECK(out[0] == 7 && out[1] == 7);  // untouched on rejection
  // Padding bits: R = 2 (3 bits) × 2 indices = 6 bits, two padding bits.
  const std::array<std::int32_t, 2> small{1, -1};
  QCDOS_CHECK(qcdos::encode_packet<double>(full, h, small.data(), 2, 2, nullptr, buf.data(), buf.size(), written) == Status::ok);
  buf[15] |= 0x80;
  refresh_crc();
  QCDOS_CHECK(decode(2, 2, full) == Status::packet_bad_padding);
  // Refresh packets: the receiver's scalar width, a body it can hold, finite values.
  const std::array<double, 2> x{0.5, -1.0};
  const qcdos::RefreshView<double> body{x.data(), 0.25, false};
  QCDOS_CHECK(qcdos::encode_packet<double>(compact, h, z.data(), 2, 5, &body, buf.data(), buf.size(), written) == Status::ok);
  QCDOS_CHECK_EQ(written, 34u);
  std::array<float, 2> xf{};
  qcdos::RefreshOutput<float> as_float{xf.data(), 0.0f, false};
  QCDOS_CHECK(qcdos::decode_packet<float>(buf.data(), written, 2, 5, compact, g, out.data(), &as_float) ==
              Status::packet_scalar_mismatch);
  QCDOS_CHECK(decode(2, 5, compact) == Status::invalid_argument);  // a refresh, and nowhere to put its body
  std::array<double, 2> xd{};
  qcdos::RefreshOutput<double> as_double{xd.data(), 0.0, false};
  QCDOS_CHECK(qcdos::decode_packet<double>(buf.data(), written, 2, 5, compact, g, out.data(), &as_double) == Status::ok);
  QCDOS_CHECK(g.refresh && xd == x && as_double.theta == 0.25 && !as_double.guard);
  buf[written - 3] = 2;  // guard byte
  refresh_crc();
  QCDOS_CHECK(qcdos::decode_packet<double>(buf.data(), written, 2, 5, compact, g, out.data(), &as_double) ==
              Status::packet_bad_refresh);
  buf[written - 3] = 0;
  for (int b = 0; b < 8; ++b) buf[written - 11 + b] = b == 7 ? 0x7F : (b == 6 ? 0xF0 : 0);  // theta = +Inf
  refresh_crc();
  QCDOS_CHECK(qcdos::decode_packet<double>(buf.data(), written, 2, 5, compact, g, out.data(), &as_double) ==
              Status::packet_bad_refresh);
  // Encoder refusals.
  const std::array<std::int32_t, 2> too_big{6, 0};
  QCDOS_CHECK(qcdos::encode_packet<double>(full, h, too_big.data(), 2, 5, nullptr, buf.data(), buf.size(), written) ==
              Status::packet_index_out_of_range);
  QCDOS_CHECK(qcdos::encode_packet<double>(full, h, z.data(), 2, 5, nullptr, buf.data(), 5, written) == Status::buffer_too_small);
  h.sender = 256;  // one byte in the compact profile
  QCDOS_CHECK(qcdos::encode_packet<double>(compact, h, z.data(), 2, 5, nullptr, buf.data(), buf.size(), written) ==
              Status::invalid_argument);
  h.sender = 3;
  QCDOS_CHECK(qcdos::encode_packet<double>(PacketFormat{PacketProfile::compact, 16}, h, z.data(), 2, 5, nullptr,
                                           buf.data(), buf.size(), written) == Status::invalid_argument);
  QCDOS_CHECK(qcdos::encode_packet<double>(full, h, z.data(), 2, 70000, nullptr, buf.data(), buf.size(), written) ==
              Status::invalid_argument);
  QCDOS_TEST_MAIN_END();
}
