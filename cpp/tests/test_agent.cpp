// Agent behaviour: a full network run (consensus, copies identical, θ
// zooming), call-order errors and every admission (receive) rejection path.
#include <cmath>

#include <cstdio>

#include "check.hpp"
#include "paper_network.hpp"

using qcdos::Status;

// Float runs are shorter: the common mode grows like rho(A)^k = 1.27^k and by
// k ~ 75 float no longer resolves x^ - A x~ at the scale theta (docs/reliability.md).
template <class S>
void network_run(int steps, S shrink) {
  qcdos_test::PaperNetwork<S> net;
  QCDOS_CHECK(net.setup() == Status::ok);
  const S d0 = (net.plants[0].state() - net.plants[1].state()).norm();
  S theta_prev = net.agents[0].theta();
  for (int k = 1; k <= steps; ++k) {
    const bool jammed = net.jammed_at(k);
    QCDOS_CHECK(net.step(jammed) == Status::ok);
    const S expected = theta_prev * (jammed ? S(1.4) : S(0.85));
    QCDOS_CHECK(net.agents[0].theta() == expected);
    theta_prev = net.agents[0].theta();
    for (int i = 0; i < 4; ++i) QCDOS_CHECK(net.agents[i].theta() == net.agents[0].theta());
  }
  QCDOS_CHECK_EQ(net.copy_mismatches, 0);
  const S d1 = (net.plants[0].state() - net.plants[1].state()).norm();
  if (!(d1 < shrink * d0)) std::printf("disagreement ratio %g\n", static_cast<double>(d1 / d0));
  QCDOS_CHECK(d1 < shrink * d0);
  for (int i = 0; i < 4; ++i) QCDOS_CHECK_EQ(net.agents[i].overflow_count(), 0u);
}

void rejections() {
  qcdos_test::PaperNetwork<double> net;
  QCDOS_CHECK(net.setup() == Status::ok);
  auto& centre = net.agents[0];
  typename qcdos_test::PaperNetwork<double>::AgentT::Input u;
  // Call order.
  QCDOS_CHECK(centre.prepare() == Status::wrong_phase);
  QCDOS_CHECK(centre.finish(u) == Status::wrong_phase);
  QCDOS_CHECK(centre.receive_packet(net.packets[1].data(), 12) == Status::wrong_phase);
  QCDOS_CHECK(net.step(false) == Status::ok);  // instant 1
  for (int i = 0; i < 4; ++i) {
    net.plants[i].step(net.u[i]);
    QCDOS_CHECK(net.agents[i].measure(net.plants[i].output()) == Status::ok);
    QCDOS_CHECK(!qcdos::is_error(net.agents[i].prepare()));
    QCDOS_CHECK(net.agents[i].write_packet(net.packets[i].data(), 32, net.packet_length[i]) == Status::ok);
  }
  QCDOS_CHECK(centre.measure(net.plants[0].output()) == Status::wrong_phase);
  const std::uint32_t k = centre.step();
  QCDOS_CHECK_EQ(k, 2u);
  std::int32_t z[2] = {0, 0};
  const std::uint8_t sync = net.agents[1].outgoing_header().sync;
  QCDOS_CHECK(centre.receive({9, k, sync}, z) == Status::packet_unknown_sender);
  QCDOS_CHECK(centre.receive({1, k - 1, sync}, z) == Status::packet_repeated);  // instant 1 already accepted
  QCDOS_CHECK(centre.receive({1, k + 5, sync}, z) == Status::packet_stale_step);
  QCDOS_CHECK(centre.receive({1, k, static_cast<std::uint8_t>(sync + 1)}, z) == Status::packet_sync_mismatch);
  std::int32_t big[2] = {6, 0};
  QCDOS_CHECK(centre.receive({1, k, sync}, big) == Status::packet_index_out_of_range);
  QCDOS_CHECK(centre.receive_packet(net.packets[1].data(), net.packet_length[1] - 1) == Status::packet_wrong_length);
  QCDOS_CHECK(centre.receive_packet(net.packets[1].data(), net.packet_length[1]) == Status::ok);
  QCDOS_CHECK(centre.receive_packet(net.packets[1].data(), net.packet_length[1]) == Status::packet_repeated);
  QCDOS_CHECK_EQ(centre.sync_mismatch_count(), 1u);
  // unknown sender, repeated, stale, sync byte, index range, wrong length, repeated again
  QCDOS_CHECK_EQ(centre.rejected_count(), 7u);
  // Only one of three neighbours: partial delivery, handled as jammed.
  const double theta = centre.theta();
  QCDOS_CHECK(centre.finish(u) == Status::partial_delivery);
  QCDOS_CHECK(u.isZero(0.0));
  QCDOS_CHECK(centre.theta() == theta * 1.4);
  QCDOS_CHECK_EQ(centre.partial_count(), 1u);
  // A leaf that got its only neighbour's packet succeeds.
  QCDOS_CHECK(net.agents[1].receive_packet(net.packets[0].data(), net.packet_length[0]) == Status::ok);
  QCDOS_CHECK(net.agents[1].finish(u) == Status::ok);
  // Configuration refusals leave the agent as it was (a leaf, mid-instant).
  auto& leaf = net.agents[2];
  const auto phase = leaf.phase();
  const std::size_t count = leaf.neighbour_count();
  const std::uint16_t nb_id = leaf.neighbour(0)->id;
  const double nb_weight = leaf.neighbour(0)->weight, theta2 = leaf.theta();
  const auto nb_copy = leaf.neighbour(0)->decoder.value();
  const auto own = leaf.own_decoded();
  const auto estimate = leaf.estimate();
  const std::uint16_t self[1] = {2};
  const double w[1] = {1.0};
  const double wneg[1] = {-1.0};
  QCDOS_CHECK(net.agents[2].configure(&net.model, 2, self, w, 1) == Status::invalid_argument);
  const std::uint16_t other[1] = {0};
  QCDOS_CHECK(net.agents[2].configure(&net.model, 2, other, wneg, 1) == Status::invalid_argument);
  const std::uint16_t many[5] = {0, 1, 3, 4, 5};
  const double w5[5] = {1, 1, 1, 1, 1};
  QCDOS_CHECK(net.agents[2].configure(&net.model, 2, many, w5, 5) == Status::too_many_neighbours);
  QCDOS_CHECK_EQ(leaf.step(), 2u);
  QCDOS_CHECK(leaf.phase() == phase);
  QCDOS_CHECK_EQ(leaf.id(), 2u);
  QCDOS_CHECK_EQ(leaf.neighbour_count(), count);
  QCDOS_CHECK_EQ(leaf.neighbour(0)->id, nb_id);
  QCDOS_CHECK(leaf.neighbour(0)->weight == nb_weight && leaf.theta() == theta2);
  QCDOS_CHECK(leaf.neighbour(0)->decoder.value() == nb_copy && leaf.own_decoded() == own && leaf.estimate() == estimate);
  // A slot past the last neighbour (and far past the capacity) is nullptr, not a read out of range.
  QCDOS_CHECK(leaf.neighbour(count) == nullptr && leaf.neighbour(1000) == nullptr);
  QCDOS_CHECK(leaf.neighbours_end() - leaf.neighbours_begin() == static_cast<std::ptrdiff_t>(count));
  // …and it still closes the instant normally with its centre's packet.
  QCDOS_CHECK(leaf.receive_packet(net.packets[0].data(), net.packet_length[0]) == Status::ok);
  QCDOS_CHECK(leaf.finish(u) == Status::ok);
}

int main() {
  network_run<double>(120, 1e-3);
  network_run<float>(70, 1e-2f);
  rejections();
  QCDOS_TEST_MAIN_END();
}
