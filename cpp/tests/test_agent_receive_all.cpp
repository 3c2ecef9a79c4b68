// Agent::receive_all (one packet per slot, the simulator's common round) is
// receive_from_slot for every slot in order: two copies of the paper's star
// network run the same instants, one admitting each round with receive_all,
// the other slot by slot, and after every instant every observable of every
// agent and slot must be the same. The schedule takes receive_all through each
// of its paths: the common one, a lost packet (then sync mismatches, requests
// and refresh packets with their bodies), a wrong sender, an index out of
// range, a repeat of a packet already admitted, jammed instants.
#include <cstdint>
#include <cstdio>
#include <cstring>

#include "check.hpp"
#include "paper_network.hpp"

using qcdos::Status;

namespace {

template <class S>
struct Packet {
  qcdos::PacketHeader header;
  std::int32_t z[2] = {0, 0};
  S xtilde[2] = {S(0), S(0)};
  qcdos::RefreshView<S> body;
};

// The packets of one receiver's round, slot s from packets[from[s]].
template <class S>
struct Round {
  const Packet<S>* packets;
  const int* from;
  const qcdos::PacketHeader& header(std::size_t s) const noexcept { return packets[from[s]].header; }
  const std::int32_t* indices(std::size_t s) const noexcept { return packets[from[s]].z; }
  qcdos::RefreshView<S> refresh(std::size_t s) const noexcept { return packets[from[s]].body; }
};

template <class S>
bool same_bits(const S& a, const S& b) {
  return std::memcmp(&a, &b, sizeof(S)) == 0;
}

template <class AgentT>
bool same_agent(const AgentT& a, const AgentT& b) {
  bool same = a.step() == b.step() && a.phase() == b.phase() && a.epoch() == b.epoch() &&
              a.last_success() == b.last_success() && a.refresh_due() == b.refresh_due() &&
              a.adopted() == b.adopted() && a.not_live_count() == b.not_live_count() &&
              a.heard_count() == b.heard_count() && a.stored_count() == b.stored_count() &&
              a.partial_count() == b.partial_count() && a.sync_mismatch_count() == b.sync_mismatch_count() &&
              a.rejected_count() == b.rejected_count() && a.refresh_sent_count() == b.refresh_sent_count() &&
              a.refresh_received_count() == b.refresh_received_count() && a.adoption_count() == b.adoption_count() &&
              same_bits(a.theta(), b.theta()) && a.zoom().guard_engaged() == b.zoom().guard_engaged() &&
              std::memcmp(a.own_decoded().data(), b.own_decoded().data(), sizeof(a.own_decoded())) == 0 &&
              std::memcmp(a.input().data(), b.input().data(), sizeof(a.input())) == 0;
  for (std::size_t s = 0; s < a.neighbour_count(); ++s) {
    const auto& p = *a.neighbour(s);
    const auto& q = *b.neighbour(s);
    same = same && std::memcmp(p.decoder.value().data(), q.decoder.value().data(), sizeof(p.decoder.value())) == 0 &&
           std::memcmp(p.z.data(), q.z.data(), sizeof(p.z)) == 0 && same_bits(p.theta, q.theta) &&
           std::memcmp(&p.expected, &q.expected, sizeof(p.expected)) == 0 && p.last_step == q.last_step &&
           p.last_success == q.last_success && p.epoch == q.epoch && p.guard == q.guard && p.request == q.request &&
           p.state == q.state;
  }
  return same;
}

template <class S>
void receive_all_is_receive_from_slot_in_order() {
  using Net = qcdos_test::PaperNetwork<S>;
  Net all, each;  // all: receive_all; each: receive_from_slot per slot
  QCDOS_CHECK(all.setup() == Status::ok && each.setup() == Status::ok);
  constexpr int kAgents = Net::kAgents;
  Packet<S> packets[kAgents];
  int from[kAgents][4] = {};
  for (int i = 0; i < kAgents; ++i)
    for (std::size_t s = 0; s < all.agents[i].neighbour_count(); ++s) from[i][s] = all.agents[i].neighbour(s)->id;
  int non_ok_rounds = 0;
  for (int k = 1; k <= 40; ++k) {
    const bool jammed = k >= 20 && k <= 22;
    for (Net* net : {&all, &each})
      for (int i = 0; i < kAgents; ++i) {
        net->plants[i].step(net->u[i]);
        QCDOS_CHECK(net->agents[i].measure(net->plants[i].output()) == Status::ok);
        QCDOS_CHECK(!qcdos::is_error(net->agents[i].prepare()));
      }
    for (int i = 0; i < kAgents; ++i) {  // the packets (the same in both networks: checked below)
      const auto& a = all.agents[i];
      Packet<S>& p = packets[i];
      p.header = a.outgoing_header();
      for (int c = 0; c < 2; ++c) p.z[c] = a.outgoing_indices()(c);
      const qcdos::RefreshView<S> r = a.outgoing_refresh();
      for (int c = 0; c < 2; ++c) p.xtilde[c] = r.xtilde[c];
      p.body = qcdos::RefreshView<S>{p.xtilde, r.theta, r.guard};
    }
    if (k == 12) packets[2].header.sender = 7;  // a wrong sender for the centre's slot 1
    if (k == 15) packets[3].z[1] = 6;           // out of [−5, 5] (R = 5)
    for (int i = 0; i < kAgents; ++i) {
      auto& a = all.agents[i];
      auto& b = each.agents[i];
      if (jammed) continue;
      const std::size_t count = a.neighbour_count();
      if (k == 5 && i == 0) {  // the packet 1 -> 0 is lost: slot by slot in both, slot 0 skipped
        for (std::size_t s = 1; s < count; ++s) {
          const Packet<S>& p = packets[from[i][s]];
          QCDOS_CHECK(a.receive_from_slot(s, p.header, p.z) == b.receive_from_slot(s, p.header, p.z));
        }
        continue;
      }
      if (k == 18 && i == 0) {  // slot 0's packet admitted once before the round: a repeat in it
        const Packet<S>& p = packets[from[i][0]];
        QCDOS_CHECK(a.receive_from_slot(0, p.header, p.z) == Status::ok);
        QCDOS_CHECK(b.receive_from_slot(0, p.header, p.z) == Status::ok);
      }
      const Status round = a.receive_all(Round<S>{packets, from[i]});
      Status first = Status::ok;
      for (std::size_t s = 0; s < count; ++s) {
        const Packet<S>& p = packets[from[i][s]];
        const Status one = b.receive_from_slot(s, p.header, p.z, p.header.refresh ? &p.body : nullptr);
        if (first == Status::ok) first = one;
      }
      if (round != first) std::printf("instant %d agent %d: receive_all %s, slot by slot %s\n", k, i,
                                      qcdos::to_string(round), qcdos::to_string(first));
      QCDOS_CHECK(round == first);
      non_ok_rounds += round != Status::ok ? 1 : 0;
    }
    for (int i = 0; i < kAgents; ++i) {
      const Status fa = all.agents[i].finish(all.u[i]);
      QCDOS_CHECK(fa == each.agents[i].finish(each.u[i]));
      QCDOS_CHECK(same_agent(all.agents[i], each.agents[i]));
      QCDOS_CHECK(same_bits(all.plants[i].state()(0), each.plants[i].state()(0)));
    }
  }
  // Every path above was taken: the loss's verification failure and refreshes,
  // the refusals (wrong sender, index range, repeat) and rounds that were not ok.
  const auto& centre = all.agents[0];
  QCDOS_CHECK(centre.sync_mismatch_count() >= 1u);
  QCDOS_CHECK(centre.refresh_received_count() >= 1u && all.agents[1].refresh_received_count() >= 1u);
  QCDOS_CHECK_EQ(centre.rejected_count(), 3u);
  QCDOS_CHECK(non_ok_rounds >= 5);
  // The round outside the prepared phase is refused before any packet is looked at.
  QCDOS_CHECK(all.agents[1].receive_all(Round<S>{packets, from[1]}) == Status::wrong_phase);
}

}  // namespace

int main() {
  receive_all_is_receive_from_slot_in_order<double>();
  receive_all_is_receive_from_slot_in_order<float>();
  QCDOS_TEST_MAIN_END();
}
