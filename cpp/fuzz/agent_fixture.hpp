// The network the agent fuzz targets (and the seed-corpus generator) start
// from: the paper's general example (n = 2, w = 2, v = 1, R = 5) as a star of
// four agents, agent 0 in the centre, run for six instants (instants 2 and 5
// jammed, so that the last-success age differs from 1 for some packets), then
// brought to the prepared phase of instant 7 with every agent's genuine packet
// for it at hand. For fixed sizes (Agent<S, 2, 2, 1, 4>) and for run-time
// sizes (Agent<S, Dynamic, Dynamic, Dynamic, kDynamic>, the simulator's
// storage="dynamic" instantiation).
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
  using Model = qcdos::AgentModel<S, kN, kW, kV>;
  using AgentT = qcdos::Agent<S, kN, kW, kV, RunTimeSizes ? qcdos::kDynamic : 4>;
  using Plant = Eigen::Matrix<S, kN, 1>;

  Model model;
  std::array<AgentT, kAgents> agents;
  /// Genuine packet of each agent for the prepared instant.
  std::array<std::vector<std::uint8_t>, kAgents> packets;
  /// The indices in each genuine packet.
  std::array<std::array<std::int32_t, 2>, kAgents> indices{};
  /// u(7) of each agent when every genuine neighbour packet arrives.
  std::array<typename AgentT::Input, kAgents> u_all_delivered;
  bool ok = false;

  AgentFixture() { ok = build(); }

 private:
  typename Model::StateMatrix A = Model::StateMatrix::Zero(2, 2);
  typename Model::InputMatrix B = Model::InputMatrix::Zero(2, 2);
  typename Model::OutputMatrix C = Model::OutputMatrix::Zero(1, 2);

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
        packets[i].assign(qcdos::packet_size(2, kR), 0);
        std::size_t written = 0;
        if (agents[i].write_packet(packets[i].data(), packets[i].size(), written) != qcdos::Status::ok) return false;
      }
      if (k == 7) break;  // stay prepared: the fuzz targets feed instant 7
      const bool jammed = k == 2 || k == 5;
      for (int i = 0; i < kAgents && !jammed; ++i)
        for (std::size_t slot = 0; slot < agents[i].neighbour_count(); ++slot)
          if (agents[i].receive_packet(packets[agents[i].neighbour(slot)->id].data(), packets[0].size()) !=
              qcdos::Status::ok)
            return false;
      for (int i = 0; i < kAgents; ++i)
        if (agents[i].finish(u[i]) != (jammed ? qcdos::Status::jammed : qcdos::Status::ok)) return false;
    }
    for (int i = 0; i < kAgents; ++i) {
      indices[i] = {agents[i].outgoing_indices()(0), agents[i].outgoing_indices()(1)};
      AgentT copy = agents[i];
      for (std::size_t slot = 0; slot < copy.neighbour_count(); ++slot)
        if (copy.receive_packet(packets[copy.neighbour(slot)->id].data(), packets[0].size()) != qcdos::Status::ok)
          return false;
      u_all_delivered[i] = AgentT::Input::Zero(2);
      if (copy.finish(u_all_delivered[i]) != qcdos::Status::ok) return false;
    }
    return true;
  }
};

}  // namespace qcdos_fuzz
