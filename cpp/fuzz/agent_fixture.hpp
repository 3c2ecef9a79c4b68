// The network the agent fuzz targets (and the seed-corpus generator) start
// from: the paper's general example (n = 2, w = 2, v = 1, R = 5) as a star of
// four agents, agent 0 in the centre, run for six instants (instants 2 and 5
// jammed, so that the last-success age differs from 1 for some packets), then
// brought to the prepared phase of instant 7 with every agent's genuine packet
// for it at hand. For fixed sizes (Agent<S, 2, 2, 1, 4>) and for run-time
// sizes (Agent<S, Dynamic, Dynamic, Dynamic, kDynamic>, the simulator's
// storage="dynamic" instantiation).
//
// Four histories, so that instant 7 meets every slot state of the recovery
// protocol (docs/recovery.md), not only live ones:
//   0  no packet lost: every slot live, every copy uniform (the fast path);
//   1  leaf 1 → centre lost at 6: the centre's slot of leaf 1 is doubtful at
//      7, and leaf 1's genuine packet fails its verification there;
//   2  leaf 1 → centre lost at 4: that slot went stale at 6, so at 7 it is
//      stale and the centre's own packet is a refresh carrying the request flag;
//   3  centre → leaf 2 lost at 6: leaf 2 decided jammed at 6; at 7 the centre's
//      copy of leaf 2 and leaf 2's copy of the centre both guessed wrong.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "qcdos/qcdos.hpp"

namespace qcdos_fuzz {

template <class S, bool RunTimeSizes>
struct AgentFixture {
  static constexpr int kN = RunTimeSizes ? Eigen::Dynamic : 2;
  static constexpr int kW = RunTimeSizes ? Eigen::Dynamic : 2;
  static constexpr int kV = RunTimeSizes ? Eigen::Dynamic : 1;
  static constexpr int kAgents = 4;
  static constexpr std::int32_t kR = 5;
  static constexpr int kHistories = 4;
  using Model = qcdos::AgentModel<S, kN, kW, kV>;
  using AgentT = qcdos::Agent<S, kN, kW, kV, RunTimeSizes ? qcdos::kDynamic : 4>;
  using Plant = Eigen::Matrix<S, kN, 1>;

  Model model;
  std::array<AgentT, kAgents> agents;
  /// Genuine packet of each agent for the prepared instant.
  std::array<std::vector<std::uint8_t>, kAgents> packets;
  /// u(7) of each agent when every genuine neighbour packet arrives (compared
  /// only when each slot stored its sender's genuine packet, byte for byte).
  std::array<typename AgentT::Input, kAgents> u_all_delivered;
  int history = 0;
  bool ok = false;

  explicit AgentFixture(int history_index = 0) : history(history_index) { ok = build(); }

 private:
  typename Model::StateMatrix A = Model::StateMatrix::Zero(2, 2);
  typename Model::InputMatrix B = Model::InputMatrix::Zero(2, 2);
  typename Model::OutputMatrix C = Model::OutputMatrix::Zero(1, 2);

  // The history's one lost packet (instant, sender, receiver), or none.
  bool lost(int k, int sender, int receiver) const {
    static constexpr int kLost[kHistories][3] = {{0, -1, -1}, {6, 1, 0}, {4, 1, 0}, {6, 0, 2}};
    const int h = history >= 0 && history < kHistories ? history : 0;
    return k == kLost[h][0] && sender == kLost[h][1] && receiver == kLost[h][2];
  }

  bool build() {
    A << S(1.1162), S(0.1109), S(0.2218), S(1.1162);
    B << S(0.1052), S(0.0053), S(0), S(0.1052);
    C << S(1), S(2);
    typename Model::ObserverGain F = Model::ObserverGain::Zero(2, 1);
    F << S(0.2757), S(0.2134);
    typename Model::FeedbackGain K = Model::FeedbackGain::Zero(2, 2);
    K << S(4.2), S(0), S(0), S(4.2);
    if (model.configure(A, B, C, F, K, qcdos::ObserverKind::luenberger, S(0.85), S(1.4), S(2), S(0.5), kR) !=
        qcdos::Status::ok)
      return false;
    const std::uint16_t leaves[3] = {1, 2, 3};
    const S ones[3] = {S(1), S(1), S(1)};
    const std::uint16_t centre[1] = {0};
    if (agents[0].configure(&model, 0, leaves, ones, 3) != qcdos::Status::ok) return false;
    for (std::uint16_t i = 1; i < kAgents; ++i)
      if (agents[i].configure(&model, i, centre, ones, 1) != qcdos::Status::ok) return false;
    const S x0[kAgents][2] = {{S(1), S(-2)}, {S(-1.5), S(0.5)}, {S(2), S(1)}, {S(-0.5), S(-1)}};
    std::array<Plant, kAgents> x;
    std::array<typename AgentT::Input, kAgents> u;
    for (int i = 0; i < kAgents; ++i) {
      x[i] = Plant::Zero(2);
      x[i] << x0[i][0], x0[i][1];
      u[i] = AgentT::Input::Zero(2);
      if (agents[i].start(C * x[i]) != qcdos::Status::ok) return false;
    }
    for (int k = 1; k <= 7; ++k) {
      for (int i = 0; i < kAgents; ++i) {
        const Plant next = A * x[i] + B * u[i];
        x[i] = next;
        if (agents[i].measure(C * x[i]) != qcdos::Status::ok) return false;
        if (qcdos::is_error(agents[i].prepare())) return false;
        // Room for a refresh packet; trimmed to what was written.
        packets[i].assign(qcdos::packet_size(2, kR, qcdos::PacketProfile::full, true, sizeof(S)), 0);
        std::size_t written = 0;
        if (agents[i].write_packet(packets[i].data(), packets[i].size(), written) != qcdos::Status::ok) return false;
        packets[i].resize(written);
      }
      if (k == 7) break;  // stay prepared: the fuzz targets feed instant 7
      const bool jammed = k == 2 || k == 5;
      for (int i = 0; i < kAgents && !jammed; ++i)
        for (std::size_t slot = 0; slot < agents[i].neighbour_count(); ++slot) {
          const int sender = agents[i].neighbour(slot)->id;
          if (lost(k, sender, i)) continue;
          if (!heard(agents[i].receive_packet(packets[sender].data(), packets[sender].size()))) return false;
        }
      for (int i = 0; i < kAgents; ++i)
        if (qcdos::is_error(agents[i].finish(u[i]))) return false;
    }
    for (int i = 0; i < kAgents; ++i) {
      AgentT copy = agents[i];
      for (std::size_t slot = 0; slot < copy.neighbour_count(); ++slot) {
        const int sender = copy.neighbour(slot)->id;
        if (!heard(copy.receive_packet(packets[sender].data(), packets[sender].size()))) return false;
      }
      u_all_delivered[i] = AgentT::Input::Zero(2);
      if (qcdos::is_error(copy.finish(u_all_delivered[i]))) return false;
    }
    return true;
  }

  // A genuine packet is always heard: its z stored, or its slot stale or made stale.
  static bool heard(qcdos::Status s) {
    return s == qcdos::Status::ok || s == qcdos::Status::slot_stale || s == qcdos::Status::packet_sync_mismatch;
  }
};

}  // namespace qcdos_fuzz
