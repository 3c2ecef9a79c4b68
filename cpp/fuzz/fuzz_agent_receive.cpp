// Fuzz target: Agent::receive_packet in the prepared phase of an instant,
// compiled four times: QCDOS_FUZZ_SCALAR float/double × QCDOS_FUZZ_RUNTIME_SIZES
// 0 (Agent<S, 2, 2, 1, 4>) / 1 (Agent<S, Dynamic, Dynamic, Dynamic, kDynamic>).
//
// Input: byte 0: bits 0-1 pick the receiving agent of agent_fixture.hpp (0 is
// the centre with three neighbours, 1-3 are leaves with one), bit 2 seals the
// CRC of every record, bit 3 closes the instant (finish) after the records.
// Then records, each a length byte L and data:
//   L < 0x80: L & 0x3F raw bytes;
//   L ≥ 0x80: the genuine packet of agent (L >> 4) & 3 with the next L & 0x0F
//             bytes XORed onto its first bytes (0 bytes: the packet itself).
// Each record is passed to receive_packet. The expected verdict comes from an
// oracle independent of agent.hpp: the documented wire format
// (packet_oracle.hpp), then admission in the documented order — unknown sender,
// repeated (the instant of this sender's last accepted packet), stale instant,
// sync byte — with its own copy of each slot's last accepted instant. After
// every call the agent's whole observable state (every getter, every neighbour
// slot) must equal the state before the call with only what the verdict
// allows changed: on a refusal the rejection counter (and the sync-mismatch
// counter for that verdict), on acceptance that slot's indices and last
// instant. finish must report ok / partial_delivery / jammed from the oracle's
// count of accepted packets, and with the genuine packets u equals u(7) of the
// fixture bit for bit.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include "agent_fixture.hpp"
#include "fuzz_check.hpp"
#include "packet_oracle.hpp"

#ifndef QCDOS_FUZZ_SCALAR
#define QCDOS_FUZZ_SCALAR double
#endif
#ifndef QCDOS_FUZZ_RUNTIME_SIZES
#define QCDOS_FUZZ_RUNTIME_SIZES 0
#endif

namespace {

using S = QCDOS_FUZZ_SCALAR;
using Fixture = qcdos_fuzz::AgentFixture<S, QCDOS_FUZZ_RUNTIME_SIZES != 0>;
using AgentT = typename Fixture::AgentT;

// Every getter of the agent as bytes (scalars by their bits, so that −0 and
// NaN payloads count), in a fixed order; neighbour slots separately so that
// the expected change can be applied to them.
struct Slot {
  std::uint16_t id;
  std::vector<std::uint8_t> weight_and_decoder;
  std::vector<std::int32_t> z;
  std::uint32_t last_step;
  bool operator==(const Slot& o) const {
    return id == o.id && weight_and_decoder == o.weight_and_decoder && z == o.z && last_step == o.last_step;
  }
};
struct Snapshot {
  std::vector<std::uint8_t> rest;  ///< everything but the slots and the two rejection counters
  std::vector<Slot> slots;
  std::uint32_t rejected = 0, sync_mismatches = 0;
  bool operator==(const Snapshot& o) const {
    return rest == o.rest && slots == o.slots && rejected == o.rejected && sync_mismatches == o.sync_mismatches;
  }
};

template <class T>
void put(std::vector<std::uint8_t>& out, const T& value) {
  const auto* p = reinterpret_cast<const std::uint8_t*>(&value);
  out.insert(out.end(), p, p + sizeof value);
}
template <class Derived>
void put_matrix(std::vector<std::uint8_t>& out, const Eigen::MatrixBase<Derived>& m) {
  put(out, m.size());
  for (Eigen::Index i = 0; i < m.size(); ++i) put(out, m(i));
}

Snapshot snapshot(const AgentT& a) {
  Snapshot s;
  put(s.rest, a.id());
  put(s.rest, a.step());
  put(s.rest, a.phase());
  put_matrix(s.rest, a.estimate());
  put_matrix(s.rest, a.own_decoded());
  put_matrix(s.rest, a.input());
  put(s.rest, a.theta());
  const auto& zoom = a.zoom();
  put(s.rest, zoom.theta0());
  put(s.rest, zoom.gamma1());
  put(s.rest, zoom.gamma2());
  put(s.rest, zoom.upper_clamp());
  put(s.rest, zoom.guard_engaged());
  put(s.rest, zoom.successes());
  put(s.rest, a.overflowed());
  put(s.rest, a.overflow_count());
  put(s.rest, a.partial_count());
  const qcdos::PacketHeader h = a.outgoing_header();
  put(s.rest, h.sender);
  put(s.rest, h.step);
  put(s.rest, h.sync);
  put_matrix(s.rest, a.outgoing_indices());
  put(s.rest, a.neighbour_count());
  std::uint8_t packet[64];
  std::size_t written = 0;
  put(s.rest, a.write_packet(packet, sizeof packet, written));
  s.rest.insert(s.rest.end(), packet, packet + written);
  for (std::size_t i = 0; i < a.neighbour_count(); ++i) {
    const auto& nb = a.neighbour(i);
    Slot slot{nb.id, {}, {}, nb.last_step};
    put(slot.weight_and_decoder, nb.weight);
    put_matrix(slot.weight_and_decoder, nb.decoder.value());
    for (Eigen::Index c = 0; c < nb.z.size(); ++c) slot.z.push_back(nb.z(c));
    s.slots.push_back(slot);
  }
  s.rejected = a.rejected_count();
  s.sync_mismatches = a.sync_mismatch_count();
  return s;
}

const Fixture& fixture() {
  static const Fixture f;
  QCDOS_FUZZ_CHECK(f.ok);
  return f;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const Fixture& f = fixture();
  qcdos_fuzz::Input in(data, size);
  const unsigned flags = in.byte();
  const int receiver = static_cast<int>(flags & 3u);
  AgentT agent = f.agents[receiver];
  const std::uint32_t step = agent.step();
  const std::uint8_t sync = static_cast<std::uint8_t>(agent.zoom().successes() & 0xFFu);
  Snapshot expected = snapshot(agent);
  std::vector<bool> genuine(expected.slots.size(), false);  // slot accepted with the genuine packet's indices

  while (!in.empty()) {
    const unsigned length = in.byte();
    std::vector<std::uint8_t> record;
    if (length < 0x80u) {
      std::size_t n = length & 0x3Fu;
      const unsigned char* p = in.take(n);
      record.assign(p, p + n);
    } else {
      record = f.packets[(length >> 4) & 3u];
      std::size_t n = length & 0x0Fu;
      const unsigned char* p = in.take(n);
      for (std::size_t i = 0; i < n && i < record.size(); ++i) record[i] ^= p[i];
    }
    if (flags & 4u) qcdos_test::seal_crc(record.data(), record.size());

    // The oracle's verdict and the state change it allows.
    const qcdos_test::ExpectedPacket parsed = qcdos_test::parse_packet(record, 2, Fixture::kR);
    qcdos::Status verdict = parsed.status;
    std::size_t accepted_slot = expected.slots.size();
    if (verdict == qcdos::Status::ok) {
      std::size_t slot = 0;
      while (slot < expected.slots.size() && expected.slots[slot].id != parsed.header.sender) ++slot;
      if (slot == expected.slots.size()) verdict = qcdos::Status::packet_unknown_sender;
      else if (parsed.header.step == expected.slots[slot].last_step && parsed.header.step != 0)
        verdict = qcdos::Status::packet_repeated;
      else if (parsed.header.step != step) verdict = qcdos::Status::packet_stale_step;
      else if (parsed.header.sync != sync) verdict = qcdos::Status::packet_sync_mismatch;
      else accepted_slot = slot;
    }
    if (accepted_slot < expected.slots.size()) {
      Slot& slot = expected.slots[accepted_slot];
      slot.z = parsed.indices;
      slot.last_step = step;
      const auto& real = f.packets[slot.id];
      genuine[accepted_slot] = qcdos_test::parse_packet(real, 2, Fixture::kR).indices == parsed.indices;
    } else {
      ++expected.rejected;
      if (verdict == qcdos::Status::packet_sync_mismatch) ++expected.sync_mismatches;
    }

    const qcdos::Status got = agent.receive_packet(record.empty() ? nullptr : record.data(), record.size());
    if (got != verdict)
      std::fprintf(stderr, "receiver %d, %zu bytes: receive_packet %s, oracle %s\n", receiver, record.size(),
                   qcdos::to_string(got), qcdos::to_string(verdict));
    QCDOS_FUZZ_CHECK(got == verdict);
    QCDOS_FUZZ_CHECK(snapshot(agent) == expected);  // nothing else changed
  }

  if (flags & 8u) {
    std::size_t arrived = 0;
    bool all_genuine = true;
    for (std::size_t i = 0; i < expected.slots.size(); ++i) {
      arrived += expected.slots[i].last_step == step ? 1 : 0;
      all_genuine = all_genuine && expected.slots[i].last_step == step && genuine[i];
    }
    const qcdos::Status want = arrived == expected.slots.size() ? qcdos::Status::ok
                               : arrived == 0                   ? qcdos::Status::jammed
                                                                : qcdos::Status::partial_delivery;
    const S theta = agent.theta();
    const S gamma = want == qcdos::Status::ok ? agent.zoom().gamma1() : agent.zoom().gamma2();
    typename AgentT::Input u = AgentT::Input::Constant(2, S(7));
    QCDOS_FUZZ_CHECK(agent.finish(u) == want);
    QCDOS_FUZZ_CHECK(agent.phase() == AgentT::Phase::idle);
    QCDOS_FUZZ_CHECK(agent.theta() == theta * gamma);  // no clamp this close to θ0
    if (want != qcdos::Status::ok) QCDOS_FUZZ_CHECK(u.isZero(0));
    if (all_genuine) {
      const auto& ref = f.u_all_delivered[receiver];
      QCDOS_FUZZ_CHECK(std::memcmp(u.data(), ref.data(), sizeof(S) * 2) == 0);
    }
  }
  return 0;
}
