// Fuzz target: Agent::receive_packet in the prepared phase of an instant,
// compiled four times: QCDOS_FUZZ_SCALAR float/double × QCDOS_FUZZ_RUNTIME_SIZES
// 0 (Agent<S, 2, 2, 1, 4>) / 1 (Agent<S, Dynamic, Dynamic, Dynamic, kDynamic>).
//
// Input: byte 0: bits 0-1 pick the receiving agent of agent_fixture.hpp (0 is
// the centre with three neighbours, 1-3 are leaves with one), bit 2 seals the
// CRC of every record, bit 3 closes the instant (finish) after the records,
// bits 4-5 pick the fixture's history (its slots live, doubtful or stale at
// instant 7, see agent_fixture.hpp).
// Then records, each a length byte L and data:
//   L < 0x80: L & 0x3F raw bytes;  (at most 8 records are read)
//   L ≥ 0x80: the genuine packet of agent (L >> 4) & 3 with the next L & 0x0F
//             bytes XORed onto its first bytes (0 bytes: the packet itself).
// Each record is passed to receive_packet. The expected verdict comes from an
// oracle independent of agent.hpp: the documented wire format (packet format
// version 2, packet_oracle.hpp), then admission and the recovery protocol's
// Receive steps in the order of docs/recovery.md — unknown sender, repeated
// (the instant of this sender's last accepted packet), stale instant, a
// refresh body the copy cannot take (θ outside the clamp, an age not before
// this instant), then heard: a refresh resets the copy and makes the slot
// live, a stale slot ignores z (slot_stale), otherwise the copy is verified by
// epoch and last-success age inside the window (ok, z stored; or
// packet_sync_mismatch, the slot becomes stale) — with its own copy of every
// slot. After every call the agent's whole observable state (every getter,
// every neighbour slot) must equal the oracle's expectation. finish must
// report ok / partial_delivery / jammed from the oracle's counts (heard,
// stored), θ must zoom by γ1 on a success and γ2 otherwise whatever the
// request flags (unless it adopted a larger copy), the next packet must be a
// refresh exactly after a failed verification, an adoption, or a heard request
// flag when the agent's own packet of the instant was not a refresh, and with
// the genuine packets u equals u(7) of the fixture bit for bit.
#include <cstddef>
#include <cstdint>
#include <cstring>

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
// the expected change can be applied to them. Fixed-size buffers: this runs
// twice per record, and heap traffic under ASan would dominate the run time.
struct Bytes {
  std::uint8_t data[256];
  std::size_t size = 0;
  template <class T>
  void put(const T& value) {
    QCDOS_FUZZ_CHECK(size + sizeof value <= sizeof data);
    std::memcpy(data + size, &value, sizeof value);
    size += sizeof value;
  }
  template <class Derived>
  void put_matrix(const Eigen::MatrixBase<Derived>& m) {
    put(m.size());
    for (Eigen::Index i = 0; i < m.size(); ++i) put(m(i));
  }
  bool operator==(const Bytes& o) const { return size == o.size && std::memcmp(data, o.data, size) == 0; }
};
struct Slot {
  std::uint16_t id;
  Bytes weight_and_decoder;  ///< weight, then x~_j
  std::int32_t z[2];
  std::uint32_t last_step, epoch, last_success;
  S theta;
  bool guard;
  qcdos::SlotState state;
  bool operator==(const Slot& o) const {
    return id == o.id && weight_and_decoder == o.weight_and_decoder && z[0] == o.z[0] && z[1] == o.z[1] &&
           last_step == o.last_step && epoch == o.epoch && last_success == o.last_success &&
           std::memcmp(&theta, &o.theta, sizeof theta) == 0 && guard == o.guard && state == o.state;
  }
};
struct Snapshot {
  Bytes rest;  ///< everything but the slots and the counters a packet may move
  Slot slots[3];
  std::size_t slot_count = 0;
  std::uint32_t rejected = 0, sync_mismatches = 0, refreshes_received = 0;
  std::size_t heard = 0, stored = 0, not_live = 0;
  bool refresh_due = false;  ///< a failed verification makes the own refresh due (docs/recovery.md)
  bool operator==(const Snapshot& o) const {
    if (!(rest == o.rest) || slot_count != o.slot_count || rejected != o.rejected || refresh_due != o.refresh_due ||
        sync_mismatches != o.sync_mismatches || refreshes_received != o.refreshes_received || heard != o.heard ||
        stored != o.stored || not_live != o.not_live)
      return false;
    for (std::size_t i = 0; i < slot_count; ++i)
      if (!(slots[i] == o.slots[i])) return false;
    return true;
  }
};

void put_decoder(Slot& slot, S weight, const typename AgentT::State& x) {
  slot.weight_and_decoder.size = 0;
  slot.weight_and_decoder.put(weight);
  slot.weight_and_decoder.put_matrix(x);
}

void snapshot(const AgentT& a, Snapshot& s) {
  s.rest.size = 0;
  s.rest.put(a.id());
  s.rest.put(a.step());
  s.rest.put(a.phase());
  s.rest.put_matrix(a.estimate());
  s.rest.put_matrix(a.own_decoded());
  s.rest.put_matrix(a.input());
  s.rest.put(a.theta());
  const auto& zoom = a.zoom();
  s.rest.put(zoom.theta0());
  s.rest.put(zoom.gamma1());
  s.rest.put(zoom.gamma2());
  s.rest.put(zoom.upper_clamp());
  s.rest.put(zoom.guard_engaged());
  s.rest.put(zoom.successes());
  s.rest.put(a.overflowed());
  s.rest.put(a.overflow_count());
  s.rest.put(a.partial_count());
  s.rest.put(a.epoch());
  s.rest.put(a.last_success());
  s.rest.put(a.refresh_sent_count());
  s.rest.put(a.adoption_count());
  const qcdos::PacketHeader h = a.outgoing_header();  // the packet of this instant is already prepared
  s.rest.put(h.sender);
  s.rest.put(h.step);
  s.rest.put(h.epoch);
  s.rest.put(h.age);
  s.rest.put(h.request);
  s.rest.put(h.refresh);
  s.rest.put_matrix(a.outgoing_indices());
  s.rest.put(a.neighbour_count());
  std::uint8_t packet[64];
  std::size_t written = 0;
  s.rest.put(a.write_packet(packet, sizeof packet, written));
  for (std::size_t i = 0; i < written; ++i) s.rest.put(packet[i]);
  QCDOS_FUZZ_CHECK(a.neighbour_count() <= 3);
  s.slot_count = a.neighbour_count();
  for (std::size_t i = 0; i < s.slot_count; ++i) {
    const auto& nb = *a.neighbour(i);  // i < neighbour_count(): never null
    Slot& slot = s.slots[i];
    slot.id = nb.id;
    put_decoder(slot, nb.weight, nb.decoder.value());
    QCDOS_FUZZ_CHECK(nb.z.size() == 2);
    slot.z[0] = nb.z(0);
    slot.z[1] = nb.z(1);
    slot.last_step = nb.last_step;
    slot.epoch = nb.epoch;
    slot.last_success = nb.last_success;
    slot.theta = nb.theta;
    slot.guard = nb.guard;
    slot.state = nb.state;
  }
  s.rejected = a.rejected_count();
  s.sync_mismatches = a.sync_mismatch_count();
  s.refreshes_received = a.refresh_received_count();
  s.heard = a.heard_count();
  s.stored = a.stored_count();
  s.not_live = a.not_live_count();
  s.refresh_due = a.refresh_due();
}

const Fixture& fixture(int history) {
  static const Fixture histories[Fixture::kHistories] = {Fixture(0), Fixture(1), Fixture(2), Fixture(3)};
  const Fixture& f = histories[history];
  QCDOS_FUZZ_CHECK(f.ok);
  return f;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  qcdos_fuzz::Input in(data, size);
  const unsigned flags = in.byte();
  const Fixture& f = fixture(static_cast<int>((flags >> 4) & 3u));
  const int receiver = static_cast<int>(flags & 3u);
  AgentT agent = f.agents[receiver];
  const std::uint32_t step = agent.step();
  const std::uint32_t W = agent.verification_window();
  Snapshot expected, after;
  snapshot(agent, expected);
  // Slot stored its sender's genuine packet: the same bytes, not only the same
  // indices (a forged header with another age or epoch can verify and store
  // those indices on a copy that the genuine packet would have made stale).
  bool genuine[3] = {false, false, false};
  bool any_refresh = false;
  bool request_heard = false;  // a heard packet carried the request flag

  // At most kMaxRecords packets per input: longer inputs add run time, not states.
  constexpr int kMaxRecords = 8;
  for (int records = 0; records < kMaxRecords && !in.empty(); ++records) {
    const unsigned length = in.byte();
    std::uint8_t record[64];
    std::size_t record_size = 0;
    if (length < 0x80u) {
      record_size = length & 0x3Fu;
      const unsigned char* p = in.take(record_size);
      std::memcpy(record, p, record_size);
    } else {
      const auto& base = f.packets[(length >> 4) & 3u];
      record_size = base.size();
      std::memcpy(record, base.data(), record_size);
      std::size_t n = length & 0x0Fu;
      const unsigned char* p = in.take(n);
      for (std::size_t i = 0; i < n && i < record_size; ++i) record[i] ^= p[i];
    }
    if (flags & 4u) qcdos_test::seal_crc(record, record_size);

    // The oracle's verdict and the state change it allows.
    const qcdos_test::ExpectedPacket parsed =
        qcdos_test::parse_packet(record_size == 0 ? nullptr : record, record_size, 2, Fixture::kR, {}, sizeof(S));
    qcdos::Status verdict = parsed.status;
    std::size_t slot_index = expected.slot_count;
    if (verdict == qcdos::Status::ok) {
      std::size_t slot = 0;
      while (slot < expected.slot_count && expected.slots[slot].id != parsed.header.sender) ++slot;
      const qcdos::PacketHeader& h = parsed.header;
      if (slot == expected.slot_count) verdict = qcdos::Status::packet_unknown_sender;
      else if (h.step == expected.slots[slot].last_step && h.step != 0) verdict = qcdos::Status::packet_repeated;
      else if (h.step != step) verdict = qcdos::Status::packet_stale_step;
      else if (h.refresh && !(parsed.theta >= double(qcdos::ZoomParameter<S>::min_theta()) &&
                              parsed.theta <= double(agent.zoom().upper_clamp()) && h.age < step && h.age < W &&
                              h.epoch < W))
        verdict = qcdos::Status::packet_bad_refresh;
      else slot_index = slot;
    }
    if (slot_index < expected.slot_count) {
      Slot& slot = expected.slots[slot_index];
      const qcdos::PacketHeader& h = parsed.header;
      slot.last_step = step;
      ++expected.heard;
      request_heard = request_heard || h.request;
      auto set_state = [&](qcdos::SlotState next) {
        if (slot.state == qcdos::SlotState::live && next != qcdos::SlotState::live) ++expected.not_live;
        if (slot.state != qcdos::SlotState::live && next == qcdos::SlotState::live) --expected.not_live;
        slot.state = next;
      };
      if (h.refresh) {
        typename AgentT::State x = agent.own_decoded();
        for (int c = 0; c < 2; ++c) x(c) = static_cast<S>(parsed.xtilde[static_cast<std::size_t>(c)]);
        put_decoder(slot, agent.neighbour(slot_index)->weight, x);
        slot.theta = static_cast<S>(parsed.theta);
        slot.guard = parsed.guard;
        slot.epoch = h.epoch;
        slot.last_success = h.age == 0 ? 0 : step - h.age;
        set_state(qcdos::SlotState::live);
        ++expected.refreshes_received;
        any_refresh = true;
      }
      if (slot.state == qcdos::SlotState::stale) {
        verdict = qcdos::Status::slot_stale;
      } else {
        const std::uint32_t ls = slot.last_success;
        const bool window = ls != 0 ? step - ls < W : step < W;
        const std::uint32_t age = ls != 0 ? step - ls : 0;
        if (window && h.age == age && h.epoch == slot.epoch % W) {
          set_state(qcdos::SlotState::live);
          slot.z[0] = parsed.indices[0];
          slot.z[1] = parsed.indices[1];
          ++expected.stored;
          const auto& real = f.packets[slot.id];
          genuine[slot_index] = record_size == real.size() && std::memcmp(record, real.data(), record_size) == 0;
        } else {
          set_state(qcdos::SlotState::stale);
          ++expected.sync_mismatches;
          expected.refresh_due = true;
          verdict = qcdos::Status::packet_sync_mismatch;
        }
      }
    } else {
      ++expected.rejected;
    }

    const qcdos::Status got = agent.receive_packet(record_size == 0 ? nullptr : record, record_size);
    if (got != verdict)
      std::fprintf(stderr, "receiver %d, %zu bytes: receive_packet %s, oracle %s\n", receiver, record_size,
                   qcdos::to_string(got), qcdos::to_string(verdict));
    QCDOS_FUZZ_CHECK(got == verdict);
    snapshot(agent, after);
    QCDOS_FUZZ_CHECK(after == expected);  // nothing else changed
  }

  if (flags & 8u) {
    bool all_genuine = !any_refresh && expected.stored == expected.slot_count;
    for (std::size_t i = 0; i < expected.slot_count; ++i) all_genuine = all_genuine && genuine[i];
    const qcdos::Status want = expected.stored == expected.slot_count ? qcdos::Status::ok
                               : expected.heard == 0                  ? qcdos::Status::jammed
                                                                      : qcdos::Status::partial_delivery;
    const S theta = agent.theta();
    // The paper's zoom: the request flags (own or heard) play no part.
    const S gamma = expected.heard != 0 ? agent.zoom().gamma1() : agent.zoom().gamma2();
    const bool sent_refresh = agent.outgoing_header().refresh;
    typename AgentT::Input u = AgentT::Input::Constant(2, S(7));
    QCDOS_FUZZ_CHECK(agent.finish(u) == want);
    QCDOS_FUZZ_CHECK(agent.phase() == AgentT::Phase::idle);
    if (agent.adopted()) QCDOS_FUZZ_CHECK(agent.theta() > theta * gamma && agent.refresh_due());
    else QCDOS_FUZZ_CHECK(agent.theta() == theta * gamma);  // no clamp this close to θ0
    // A refresh sent for this instant answers the requests heard in it.
    QCDOS_FUZZ_CHECK(agent.refresh_due() ==
                     (expected.refresh_due || agent.adopted() || (request_heard && !sent_refresh)));
    if (expected.stored == 0) QCDOS_FUZZ_CHECK(u.isZero(0));
    if (all_genuine) {
      const auto& ref = f.u_all_delivered[receiver];
      QCDOS_FUZZ_CHECK(std::memcmp(u.data(), ref.data(), sizeof(S) * 2) == 0);
    }
  }
  return 0;
}
