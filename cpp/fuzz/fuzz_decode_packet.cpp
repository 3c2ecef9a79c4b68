// Fuzz target: qcdos::decode_packet against the independent parser of
// cpp/tests/packet_oracle.hpp.
//
// Input: byte 0 picks n (bits 0-2, n = 0..5), bit 6 forces the version byte to
// 1 and bit 7 seals the CRC (so that mutations reach the version, padding and
// index checks instead of stopping at the CRC); byte 1 picks R from a table
// that includes the smallest and largest supported R; the rest is the packet.
// Checks: the same verdict as the oracle; on a refusal header and indices are
// untouched; on acceptance the oracle's header and indices, and encode_packet
// reproduces the input byte for byte.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "fuzz_check.hpp"
#include "packet_oracle.hpp"
#include "qcdos/packet.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 2) return 0;
  static constexpr std::int32_t kRs[] = {1, 2, 3, 5, 7, 19, 100, 255, 1000, 65535, 65536, qcdos::kMaxQuantizerR};
  const std::size_t n = static_cast<std::size_t>(data[0] & 0x07u) % 6;
  const std::int32_t R = kRs[data[1] % (sizeof kRs / sizeof kRs[0])];
  std::vector<std::uint8_t> packet(data + 2, data + size);
  if ((data[0] & 0x40u) && !packet.empty()) packet[0] = qcdos::kPacketVersion;
  if (data[0] & 0x80u) qcdos_test::seal_crc(packet.data(), packet.size());

  const qcdos_test::ExpectedPacket want = qcdos_test::parse_packet(packet, n, R);
  qcdos::PacketHeader got{0x1111, 0x22222222u, 0x33};
  std::int32_t z[8] = {0x7777, 0x7777, 0x7777, 0x7777, 0x7777, 0x7777, 0x7777, 0x7777};
  // A heap copy of exactly the packet's length: ASan sees any read past its end.
  const qcdos::Status s = qcdos::decode_packet(packet.empty() ? nullptr : packet.data(), packet.size(), n, R, got, z);
  if (s != want.status)
    std::fprintf(stderr, "n=%zu R=%d length=%zu: decode_packet %s, oracle %s\n", n, R, packet.size(),
                 qcdos::to_string(s), qcdos::to_string(want.status));
  QCDOS_FUZZ_CHECK(s == want.status);
  if (s != qcdos::Status::ok) {
    QCDOS_FUZZ_CHECK(got.sender == 0x1111 && got.step == 0x22222222u && got.sync == 0x33);
    for (std::int32_t v : z) QCDOS_FUZZ_CHECK(v == 0x7777);
    return 0;
  }
  QCDOS_FUZZ_CHECK(got.sender == want.header.sender && got.step == want.header.step && got.sync == want.header.sync);
  for (std::size_t c = 0; c < n; ++c) QCDOS_FUZZ_CHECK(z[c] == want.indices[c]);
  for (std::size_t c = n; c < 8; ++c) QCDOS_FUZZ_CHECK(z[c] == 0x7777);  // nothing written past n
  std::vector<std::uint8_t> again(packet.size());
  std::size_t written = 0;
  QCDOS_FUZZ_CHECK(qcdos::encode_packet(got, z, n, R, again.data(), again.size(), written) == qcdos::Status::ok);
  QCDOS_FUZZ_CHECK(written == packet.size() && again == packet);
  return 0;
}
