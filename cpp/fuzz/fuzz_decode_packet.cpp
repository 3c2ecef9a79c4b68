// Fuzz target: qcdos::decode_packet (packet format version 2, both profiles,
// normal and refresh packets) against the independent parser of
// cpp/tests/packet_oracle.hpp.
//
// Input: byte 0: bits 0-2 pick n (n = 0..5), bit 3 the compact profile, bit 4
// a float receiver (refresh bodies of width 4; double otherwise), bit 5 a
// non-zero configuration id, bit 6 forces the first byte to the profile's
// marker (version 2, or 11 + the configuration id) and bit 7 seals the CRC (so
// that mutations reach the field, padding, index and refresh checks instead of
// stopping at the CRC); byte 1 picks R from a table that includes the
// smallest and largest R of each profile; the rest is the packet. Formats that
// do not exist (packet_format_fits) are skipped.
// Checks: the same verdict as the oracle; on a refusal header, indices and
// refresh outputs are untouched; on acceptance the oracle's header, indices and
// refresh body, and encode_packet reproduces the input byte for byte.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include "fuzz_check.hpp"
#include "packet_oracle.hpp"
#include "qcdos/packet.hpp"

namespace {

template <class Scalar>
int run(const std::vector<std::uint8_t>& packet, std::size_t n, std::int32_t R, const qcdos::PacketFormat& f) {
  const qcdos_test::ExpectedPacket want = qcdos_test::parse_packet(packet, n, R, f, sizeof(Scalar));
  const qcdos::PacketHeader untouched{0x1111, 0x22222222u, 0x33, 0x44, true, true};
  qcdos::PacketHeader got = untouched;
  std::int32_t z[8] = {0x7777, 0x7777, 0x7777, 0x7777, 0x7777, 0x7777, 0x7777, 0x7777};
  Scalar x[8] = {Scalar(7), Scalar(7), Scalar(7), Scalar(7), Scalar(7), Scalar(7), Scalar(7), Scalar(7)};
  qcdos::RefreshOutput<Scalar> body{x, Scalar(5), true};
  // A heap copy of exactly the packet's length: ASan sees any read past its end.
  const qcdos::Status s =
      qcdos::decode_packet<Scalar>(packet.empty() ? nullptr : packet.data(), packet.size(), n, R, f, got, z, &body);
  if (s != want.status)
    std::fprintf(stderr, "n=%zu R=%d length=%zu: decode_packet %s, oracle %s\n", n, R, packet.size(),
                 qcdos::to_string(s), qcdos::to_string(want.status));
  QCDOS_FUZZ_CHECK(s == want.status);
  auto same = [](const qcdos::PacketHeader& a, const qcdos::PacketHeader& b) {
    return a.sender == b.sender && a.step == b.step && a.epoch == b.epoch && a.age == b.age && a.request == b.request &&
           a.refresh == b.refresh;
  };
  if (s != qcdos::Status::ok) {
    QCDOS_FUZZ_CHECK(same(got, untouched));
    for (std::int32_t v : z) QCDOS_FUZZ_CHECK(v == 0x7777);
    for (Scalar v : x) QCDOS_FUZZ_CHECK(v == Scalar(7));
    QCDOS_FUZZ_CHECK(body.theta == Scalar(5) && body.guard);
    return 0;
  }
  QCDOS_FUZZ_CHECK(same(got, want.header));
  for (std::size_t c = 0; c < n; ++c) QCDOS_FUZZ_CHECK(z[c] == want.indices[c]);
  for (std::size_t c = n; c < 8; ++c) QCDOS_FUZZ_CHECK(z[c] == 0x7777);  // nothing written past n
  if (got.refresh) {
    for (std::size_t c = 0; c < n; ++c) QCDOS_FUZZ_CHECK(static_cast<double>(x[c]) == want.xtilde[c]);
    QCDOS_FUZZ_CHECK(static_cast<double>(body.theta) == want.theta && body.guard == want.guard);
  }
  for (std::size_t c = got.refresh ? n : 0; c < 8; ++c) QCDOS_FUZZ_CHECK(x[c] == Scalar(7));
  const qcdos::RefreshView<Scalar> view{x, body.theta, body.guard};
  std::vector<std::uint8_t> again(packet.size());
  std::size_t written = 0;
  QCDOS_FUZZ_CHECK(qcdos::encode_packet<Scalar>(f, got, z, n, R, got.refresh ? &view : nullptr, again.data(),
                                                again.size(), written) == qcdos::Status::ok);
  QCDOS_FUZZ_CHECK(written == packet.size() && again == packet);
  return 0;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 2) return 0;
  static constexpr std::int32_t kRs[] = {1, 2, 3, 5, 7, 19, 100, 255, 1000, 32767, 32768, 65535};
  const std::size_t n = static_cast<std::size_t>(data[0] & 0x07u) % 6;
  const std::int32_t R = kRs[data[1] % (sizeof kRs / sizeof kRs[0])];
  const bool compact = (data[0] & 0x08u) != 0;
  const qcdos::PacketFormat f{compact ? qcdos::PacketProfile::compact : qcdos::PacketProfile::full,
                              static_cast<std::uint16_t>((data[0] & 0x20u) ? (compact ? 9 : 0x1234) : 0)};
  if (!qcdos::packet_format_fits(f.profile, n, R)) return 0;
  std::vector<std::uint8_t> packet(data + 2, data + size);
  if ((data[0] & 0x40u) && !packet.empty())
    packet[0] = compact ? static_cast<std::uint8_t>((packet[0] & 0x30u) | 0xC0u | f.config_id) : qcdos::kPacketVersion;
  if (data[0] & 0x80u) qcdos_test::seal_crc(packet.data(), packet.size());
  return (data[0] & 0x10u) ? run<float>(packet, n, R, f) : run<double>(packet, n, R, f);
}
