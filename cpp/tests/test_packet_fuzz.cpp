// Malformed radio input, seeded and repeatable (run under ASan/UBSan): random
// bytes of random and of the right length, random payloads with a valid CRC
// (so that the version, padding and index-range checks are reached), every
// single-bit and random double-bit corruption of valid packets. decode_packet
// must give the verdict of the independent parser of packet_oracle.hpp (checks
// in the documented order: length, CRC, version, padding, index range), leave its
// outputs untouched on every refusal, and re-encode what it accepts to the
// same bytes; an Agent fed the same bytes changes nothing but its counters.
#include <array>
#include <cstdint>
#include <random>
#include <vector>

#include "check.hpp"
#include "packet_oracle.hpp"
#include "paper_network.hpp"
#include "qcdos/packet.hpp"

using qcdos::Status;

namespace {

using qcdos_test::crc_bitwise;
using Expected = qcdos_test::ExpectedPacket;

Expected parse(const std::vector<std::uint8_t>& d, std::size_t n, std::int32_t R) {
  return qcdos_test::parse_packet(d, n, R);
}

std::mt19937_64 rng(20261214);

int decoded_ok = 0, refused = 0;
std::array<int, 32> verdicts{};

void check_one(const std::vector<std::uint8_t>& d, std::size_t n, std::int32_t R) {
  const Expected want = parse(d, n, R);
  qcdos::PacketHeader got{0x1111, 0x22222222u, 0x33};
  std::vector<std::int32_t> z(n, 0x7777);
  const Status s = qcdos::decode_packet(d.empty() ? nullptr : d.data(), d.size(), n, R, got, z.data());
  if (s != want.status)
    std::printf("n=%zu R=%d length=%zu: decode_packet %s, expected %s\n", n, R, d.size(), qcdos::to_string(s),
                qcdos::to_string(want.status));
  QCDOS_CHECK(s == want.status);
  ++verdicts[static_cast<int>(s)];
  if (s != Status::ok) {
    ++refused;
    QCDOS_CHECK(got.sender == 0x1111 && got.step == 0x22222222u && got.sync == 0x33);  // untouched
    for (std::int32_t v : z) QCDOS_CHECK_EQ(v, 0x7777);
    return;
  }
  ++decoded_ok;
  QCDOS_CHECK(z == want.indices);
  QCDOS_CHECK(got.sender == want.header.sender && got.step == want.header.step && got.sync == want.header.sync);
  std::vector<std::uint8_t> again(d.size());
  std::size_t written = 0;
  QCDOS_CHECK(qcdos::encode_packet(got, z.data(), n, R, again.data(), again.size(), written) == Status::ok);
  QCDOS_CHECK(written == d.size() && again == d);
}

std::vector<std::uint8_t> random_bytes(std::size_t length) {
  std::vector<std::uint8_t> d(length);
  for (auto& b : d) b = static_cast<std::uint8_t>(rng());
  return d;
}

void seal(std::vector<std::uint8_t>& d) { qcdos_test::seal_crc(d.data(), d.size()); }

std::vector<std::uint8_t> valid_packet(std::size_t n, std::int32_t R) {
  std::vector<std::int32_t> z(n);
  for (auto& v : z) v = static_cast<std::int32_t>(rng() % static_cast<std::uint64_t>(2 * R + 1)) - R;
  const qcdos::PacketHeader h{static_cast<std::uint16_t>(rng()), static_cast<std::uint32_t>(rng()),
                              static_cast<std::uint8_t>(rng())};
  std::vector<std::uint8_t> d(qcdos::packet_size(n, R));
  std::size_t written = 0;
  QCDOS_CHECK(qcdos::encode_packet(h, z.data(), n, R, d.data(), d.size(), written) == Status::ok);
  return d;
}

void fuzz_decoder() {
  for (std::int32_t R : {1, 2, 3, 5, 19, 100, 255, 1000, 65535, qcdos::kMaxQuantizerR}) {
    for (std::size_t n : {std::size_t{0}, std::size_t{1}, std::size_t{2}, std::size_t{3}, std::size_t{5}}) {
      const std::size_t size = qcdos::packet_size(n, R);
      for (int t = 0; t < 200; ++t) check_one(random_bytes(rng() % (size + 8)), n, R);  // mostly wrong length
      for (int t = 0; t < 400; ++t) {  // right length, valid CRC: version, padding, range, or accepted
        auto d = random_bytes(size);
        if (t % 2 == 0) d[0] = 1;  // reach the padding and range checks half the time
        seal(d);
        check_one(d, n, R);
      }
      const auto good = valid_packet(n, R);
      check_one(good, n, R);
      for (std::size_t k = 0; k < good.size() * 8; ++k) {  // every single-bit error
        auto d = good;
        d[k / 8] = static_cast<std::uint8_t>(d[k / 8] ^ (1u << (k % 8)));
        check_one(d, n, R);
      }
      for (int t = 0; t < 100; ++t) {  // random double-bit errors
        auto d = good;
        const std::size_t a = rng() % (d.size() * 8), b = rng() % (d.size() * 8);
        d[a / 8] = static_cast<std::uint8_t>(d[a / 8] ^ (1u << (a % 8)));
        d[b / 8] = static_cast<std::uint8_t>(d[b / 8] ^ (1u << (b % 8)));
        check_one(d, n, R);
      }
    }
  }
  // Every verdict was reached (a fuzzer that only ever hit the length check would prove little).
  for (Status s : {Status::ok, Status::packet_wrong_length, Status::packet_bad_crc, Status::packet_unknown_version,
                   Status::packet_bad_padding, Status::packet_index_out_of_range})
    QCDOS_CHECK(verdicts[static_cast<int>(s)] > 0);
  std::printf("decoder: %d accepted, %d refused\n", decoded_ok, refused);
}

// An agent in the middle of an instant, fed garbage: only the counters move.
void fuzz_agent() {
  qcdos_test::PaperNetwork<double> net;
  QCDOS_CHECK(net.setup() == Status::ok);
  QCDOS_CHECK(net.step(false) == Status::ok);
  auto& centre = net.agents[0];
  for (int i = 0; i < 4; ++i) {
    net.plants[i].step(net.u[i]);
    QCDOS_CHECK(net.agents[i].measure(net.plants[i].output()) == Status::ok);
    QCDOS_CHECK(!qcdos::is_error(net.agents[i].prepare()));
    QCDOS_CHECK(net.agents[i].write_packet(net.packets[i].data(), 32, net.packet_length[i]) == Status::ok);
  }
  const auto copy = centre.neighbour(0)->decoder.value();
  const auto z_before = centre.neighbour(0)->z;
  const double theta = centre.theta();
  const std::uint32_t rejected0 = centre.rejected_count();
  int rejected = 0;
  for (int t = 0; t < 5000; ++t) {
    auto d = random_bytes(rng() % 16);
    if (d.size() == net.packet_length[1] && t % 2 == 0) {
      d[0] = 1;
      seal(d);
    }
    const Status s = centre.receive_packet(d.data(), d.size());
    QCDOS_CHECK(qcdos::is_error(s));  // nothing random is a neighbour's packet for this instant and sync byte
    rejected += qcdos::is_error(s) ? 1 : 0;
  }
  QCDOS_CHECK_EQ(centre.rejected_count() - rejected0, static_cast<std::uint32_t>(rejected));
  QCDOS_CHECK(centre.phase() == qcdos_test::PaperNetwork<double>::AgentT::Phase::prepared);
  QCDOS_CHECK(centre.theta() == theta && centre.neighbour(0)->decoder.value() == copy && centre.neighbour(0)->z == z_before);
  // The real packets are still admitted after the garbage, and the instant closes normally.
  for (int j = 1; j < 4; ++j) QCDOS_CHECK(centre.receive_packet(net.packets[j].data(), net.packet_length[j]) == Status::ok);
  typename qcdos_test::PaperNetwork<double>::AgentT::Input u;
  QCDOS_CHECK(centre.finish(u) == Status::ok);
}

}  // namespace

int main() {
  fuzz_decoder();
  fuzz_agent();
  QCDOS_TEST_MAIN_END();
}
