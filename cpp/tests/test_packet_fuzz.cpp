// Malformed radio input, seeded and repeatable (run under ASan/UBSan), packet
// format version 2 in both profiles, normal and refresh packets, double and
// float bodies: random bytes of random and of the right length, random
// payloads behind a valid header prefix with a valid CRC (so that the field,
// padding, index-range and refresh checks are reached), every single-bit
// corruption of valid packets (with the CRC as is, and resealed), random
// double-bit corruptions. decode_packet must give the verdict of the
// independent parser of packet_oracle.hpp, leave its outputs untouched on
// every refusal, and re-encode what it accepts to the same bytes; an Agent fed
// random bytes changes nothing but its counters.
// GCC 12 at -O2 (Release) inlines decode_packet into fuzz_agent() with a
// random buffer of at most 23 bytes and warns that the refresh body's reads
// could pass its end, not seeing that the exact-length check returns first
// (the sanitizer build runs the same code under ASan without a report).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Warray-bounds"
#endif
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
using qcdos::PacketFormat;
using qcdos::PacketProfile;

std::mt19937_64 rng(20261214);

int decoded_ok = 0, refused = 0;
std::array<int, 64> verdicts{};

bool same_header(const qcdos::PacketHeader& a, const qcdos::PacketHeader& b) {
  return a.sender == b.sender && a.step == b.step && a.epoch == b.epoch && a.age == b.age && a.request == b.request &&
         a.refresh == b.refresh;
}

template <class Scalar>
void check_one(const std::vector<std::uint8_t>& d, std::size_t n, std::int32_t R, const PacketFormat& f) {
  const Expected want = qcdos_test::parse_packet(d, n, R, f, sizeof(Scalar));
  qcdos::PacketHeader got{0x1111, 0x22222222u, 0x33, 0x44, true, true};
  const qcdos::PacketHeader untouched = got;
  std::vector<std::int32_t> z(n, 0x7777);
  std::vector<Scalar> x(n, Scalar(7));
  qcdos::RefreshOutput<Scalar> body{x.data(), Scalar(5), true};
  const Status s = qcdos::decode_packet<Scalar>(d.empty() ? nullptr : d.data(), d.size(), n, R, f, got, z.data(), &body);
  if (s != want.status)
    std::printf("%s n=%zu R=%d length=%zu: decode_packet %s, expected %s\n",
                f.profile == PacketProfile::full ? "full" : "compact", n, R, d.size(), qcdos::to_string(s),
                qcdos::to_string(want.status));
  QCDOS_CHECK(s == want.status);
  ++verdicts[static_cast<int>(s)];
  if (s != Status::ok) {
    ++refused;
    QCDOS_CHECK(same_header(got, untouched));  // untouched
    for (std::int32_t v : z) QCDOS_CHECK_EQ(v, 0x7777);
    for (Scalar v : x) QCDOS_CHECK(v == Scalar(7));
    QCDOS_CHECK(body.theta == Scalar(5) && body.guard);
    return;
  }
  ++decoded_ok;
  QCDOS_CHECK(z == want.indices);
  QCDOS_CHECK(same_header(got, want.header));
  const qcdos::RefreshView<Scalar> view{x.data(), body.theta, body.guard};
  if (got.refresh) {
    for (std::size_t c = 0; c < n; ++c) QCDOS_CHECK(static_cast<double>(x[c]) == want.xtilde[c]);
    QCDOS_CHECK(static_cast<double>(body.theta) == want.theta && body.guard == want.guard);
  }
  std::vector<std::uint8_t> again(d.size());
  std::size_t written = 0;
  QCDOS_CHECK(qcdos::encode_packet<Scalar>(f, got, z.data(), n, R, got.refresh ? &view : nullptr, again.data(),
                                           again.size(), written) == Status::ok);
  QCDOS_CHECK(written == d.size() && again == d);
}

std::vector<std::uint8_t> random_bytes(std::size_t length) {
  std::vector<std::uint8_t> d(length);
  for (auto& b : d) b = static_cast<std::uint8_t>(rng());
  return d;
}

void seal(std::vector<std::uint8_t>& d) { qcdos_test::seal_crc(d.data(), d.size()); }

template <class Scalar>
std::vector<std::uint8_t> valid_packet(std::size_t n, std::int32_t R, const PacketFormat& f, bool refresh) {
  std::vector<std::int32_t> z(n);
  for (auto& v : z) v = static_cast<std::int32_t>(rng() % static_cast<std::uint64_t>(2 * R + 1)) - R;
  const bool compact = f.profile == PacketProfile::compact;
  qcdos::PacketHeader h;
  h.sender = static_cast<std::uint16_t>(compact ? rng() % 256 : rng() % 65536);
  h.step = static_cast<std::uint32_t>(compact ? rng() % 256 : rng());
  h.epoch = static_cast<std::uint8_t>(rng() % (compact ? 16 : 256));
  h.age = static_cast<std::uint8_t>(rng() % (compact ? 16 : 256));
  h.request = rng() % 2 == 1;
  h.refresh = refresh;
  std::vector<Scalar> x(n);
  for (auto& v : x) v = static_cast<Scalar>(static_cast<double>(rng() % 2001) / 7.0 - 140.0);
  const qcdos::RefreshView<Scalar> view{x.data(), Scalar(0.375), rng() % 2 == 1};
  std::vector<std::uint8_t> d(qcdos::packet_size(n, R, f.profile, refresh, sizeof(Scalar)));
  std::size_t written = 0;
  QCDOS_CHECK(qcdos::encode_packet<Scalar>(f, h, z.data(), n, R, refresh ? &view : nullptr, d.data(), d.size(),
                                           written) == Status::ok);
  return d;
}

template <class Scalar>
void fuzz_format(std::size_t n, std::int32_t R, const PacketFormat& f) {
  const std::size_t size = qcdos::packet_size(n, R, f.profile);
  const std::size_t refresh_size = qcdos::packet_size(n, R, f.profile, true, sizeof(Scalar));
  const std::uint8_t first = f.profile == PacketProfile::full ? 2 : static_cast<std::uint8_t>(0xC0 | f.config_id);
  for (int t = 0; t < 100; ++t) check_one<Scalar>(random_bytes(rng() % (refresh_size + 8)), n, R, f);  // mostly wrong length
  for (int t = 0; t < 300; ++t) {  // right length, valid CRC: the format checks, or accepted
    auto d = random_bytes(t % 3 == 0 ? refresh_size : size);
    if (t % 2 == 0) {  // reach the later checks half the time
      const auto good = valid_packet<Scalar>(n, R, f, t % 3 == 0);
      std::copy(good.begin(), good.begin() + static_cast<std::ptrdiff_t>(f.profile == PacketProfile::full ? 7 : 2), d.begin());
      d[0] = static_cast<std::uint8_t>((good[0] & (f.profile == PacketProfile::full ? 0xFF : 0xF0)) | (first & 0x0F));
    }
    seal(d);
    check_one<Scalar>(d, n, R, f);
  }
  for (bool refresh : {false, true}) {
    const auto good = valid_packet<Scalar>(n, R, f, refresh);
    check_one<Scalar>(good, n, R, f);
    for (std::size_t k = 0; k < good.size() * 8; ++k) {  // every single-bit error
      auto d = good;
      d[k / 8] = static_cast<std::uint8_t>(d[k / 8] ^ (1u << (k % 8)));
      check_one<Scalar>(d, n, R, f);
      seal(d);  // the same error with a valid CRC: the field checks see it
      check_one<Scalar>(d, n, R, f);
    }
    for (int t = 0; t < 50; ++t) {  // random double-bit errors
      auto d = good;
      const std::size_t a = rng() % (d.size() * 8), b = rng() % (d.size() * 8);
      d[a / 8] = static_cast<std::uint8_t>(d[a / 8] ^ (1u << (a % 8)));
      d[b / 8] = static_cast<std::uint8_t>(d[b / 8] ^ (1u << (b % 8)));
      check_one<Scalar>(d, n, R, f);
    }
  }
}

void fuzz_decoder() {
  for (std::int32_t R : {1, 2, 3, 5, 19, 100, 255, 1000, 32767, 65535}) {
    for (std::size_t n : {std::size_t{0}, std::size_t{1}, std::size_t{2}, std::size_t{3}, std::size_t{5}, std::size_t{16}}) {
      for (const PacketFormat f : {PacketFormat{PacketProfile::full, 0}, PacketFormat{PacketProfile::full, 4242},
                                   PacketFormat{PacketProfile::compact, 0}, PacketFormat{PacketProfile::compact, 9}}) {
        if (!qcdos::packet_format_fits(f.profile, n, R)) continue;
        fuzz_format<double>(n, R, f);
        fuzz_format<float>(n, R, f);
      }
    }
  }
  // Every verdict was reached (a fuzzer that only ever hit the length check would prove little).
  for (Status s : {Status::ok, Status::packet_wrong_length, Status::packet_bad_crc, Status::packet_unknown_version,
                   Status::packet_bad_padding, Status::packet_index_out_of_range, Status::packet_profile_mismatch,
                   Status::packet_config_mismatch, Status::packet_state_size_mismatch, Status::packet_range_mismatch,
                   Status::packet_scalar_mismatch, Status::packet_bad_refresh}) {
    if (verdicts[static_cast<int>(s)] == 0) std::printf("verdict never reached: %s\n", qcdos::to_string(s));
    QCDOS_CHECK(verdicts[static_cast<int>(s)] > 0);
  }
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
    QCDOS_CHECK(net.agents[i].write_packet(net.packets[i].data(), net.packets[i].size(), net.packet_length[i]) == Status::ok);
  }
  const auto copy = centre.neighbour(0)->decoder.value();
  const auto z_before = centre.neighbour(0)->z;
  const double theta = centre.theta();
  const std::uint32_t rejected0 = centre.rejected_count();
  int rejected = 0;
  for (int t = 0; t < 5000; ++t) {
    auto d = random_bytes(rng() % 24);
    if (d.size() == net.packet_length[1] && t % 2 == 0) {
      d[0] = 2;
      seal(d);
    }
    const Status s = centre.receive_packet(d.data(), d.size());
    QCDOS_CHECK(qcdos::is_error(s));  // nothing random is a neighbour's packet of this format for this instant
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
