// The paper's general example (Section IV) as a 4-agent star network of
// firmware agents exchanging real packet bytes: shared by several C++ tests.
#pragma once

#include <array>
#include <cstdint>

#include "qcdos/qcdos.hpp"

namespace qcdos_test {

template <class S>
struct PaperNetwork {
  static constexpr int kAgents = 4;
  using Model = qcdos::AgentModel<S, 2, 2, 1>;
  using AgentT = qcdos::Agent<S, 2, 2, 1, 4>;
  using Plant = qcdos::LinearPlant<S, 2, 2, 1>;

  Model model;
  std::array<AgentT, kAgents> agents;
  std::array<Plant, kAgents> plants;
  std::array<typename AgentT::Input, kAgents> u;
  std::array<std::array<std::uint8_t, 48>, kAgents> packets{};  // a double refresh packet is 44 bytes
  std::array<std::size_t, kAgents> packet_length{};
  int copy_mismatches = 0;

  qcdos::Status setup() {
    typename Model::StateMatrix A;
    A << S(1.1162), S(0.1109), S(0.2218), S(1.1162);
    typename Model::InputMatrix B;
    B << S(0.1052), S(0.0053), S(0), S(0.1052);
    typename Model::OutputMatrix C;
    C << S(1), S(2);
    typename Model::ObserverGain F;
    F << S(0.2757), S(0.2134);
    typename Model::FeedbackGain K;
    K << S(4.2), S(0), S(0), S(4.2);
    qcdos::Status s = model.configure(A, B, C, F, K, qcdos::ObserverKind::luenberger, S(0.85), S(1.4), S(2), S(0.5), 5);
    if (s != qcdos::Status::ok) return s;
    // Star: agent 0 is the centre.
    const std::uint16_t leaves[3] = {1, 2, 3};
    const S ones[3] = {S(1), S(1), S(1)};
    const std::uint16_t centre[1] = {0};
    s = agents[0].configure(&model, 0, leaves, ones, 3);
    for (std::uint16_t i = 1; i < kAgents && s == qcdos::Status::ok; ++i) s = agents[i].configure(&model, i, centre, ones, 1);
    if (s != qcdos::Status::ok) return s;
    const S x0[kAgents][2] = {{S(1), S(-2)}, {S(-1.5), S(0.5)}, {S(2), S(1)}, {S(-0.5), S(-1)}};
    for (int i = 0; i < kAgents; ++i) {
      typename Plant::State x;
      x << x0[i][0], x0[i][1];
      if ((s = plants[i].configure(A, B, C, x)) != qcdos::Status::ok) return s;
      if ((s = agents[i].start(plants[i].output())) != qcdos::Status::ok) return s;
      u[i].setZero();
    }
    return qcdos::Status::ok;
  }

  /// One instant; `jammed` drops every packet. Returns the first error status.
  qcdos::Status step(bool jammed) noexcept {
    for (int i = 0; i < kAgents; ++i) {
      plants[i].step(u[i]);
      if (qcdos::Status s = agents[i].measure(plants[i].output()); s != qcdos::Status::ok) return s;
      if (qcdos::Status s = agents[i].prepare(); qcdos::is_error(s)) return s;
      if (qcdos::Status s = agents[i].write_packet(packets[i].data(), packets[i].size(), packet_length[i]);
          s != qcdos::Status::ok)
        return s;
    }
    if (!jammed) {
      for (int i = 0; i < kAgents; ++i)
        for (std::size_t slot = 0; slot < agents[i].neighbour_count(); ++slot) {
          const int j = agents[i].neighbour(slot)->id;
          if (qcdos::Status s = agents[i].receive_packet(packets[j].data(), packet_length[j]); s != qcdos::Status::ok)
            return s;
        }
    }
    for (int i = 0; i < kAgents; ++i) {
      const qcdos::Status s = agents[i].finish(u[i]);
      if (s != (jammed ? qcdos::Status::jammed : qcdos::Status::ok)) return s == qcdos::Status::ok ? qcdos::Status::invalid_argument : s;
    }
    // Every decoder copy of x~_j and theta_j must equal j's own, bit for bit.
    for (int i = 0; i < kAgents; ++i)
      for (std::size_t slot = 0; slot < agents[i].neighbour_count(); ++slot) {
        const auto& nb = *agents[i].neighbour(slot);
        if (!(nb.decoder.value().array() == agents[nb.id].own_decoded().array()).all() ||
            !(nb.theta == agents[nb.id].theta()))
          ++copy_mismatches;
      }
    return qcdos::Status::ok;
  }

  static bool jammed_at(int k) noexcept { return (k >= 5 && k <= 8) || (k >= 20 && k <= 22) || k == 31 || (k >= 40 && k <= 45); }
};

}  // namespace qcdos_test
