// The self-test: the paper's general example network (N = 4, star graph) run
// on one chip, float32, one in-memory channel. The same code runs on the host
// (to produce the golden vectors) and on the Cortex-M4F (to check itself).
//
// Instant k = 1..FW_STEPS, for every agent i:
//   plant     x_i(k) = A x_i(k−1) + B u_i(k−1),  y_i(k) = C x_i(k)   (measure)
//   agent     measure(y) → prepare() → write_packet()                 (send)
//   channel   k ∉ H: each agent receives every neighbour's packet except the
//             lost ones (FW_DROPS); k ∈ H: none
//   agent     finish() → u_i(k)                                        (actuate)
// Packets are packet format version 2 in the compact profile: 8 bytes
// normally, 22 for a refresh (docs/recovery.md).
// Agents 0..2 are qcdos::Agent objects used from C++; agent 3 is driven from C
// through the C API (c_agent.c) when `c_agent3` is true.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>

#include <Eigen/Core>

#include "qcdos/agent.hpp"
#include "qcdos/agent_model.hpp"
#include "qcdos/linear_plant.hpp"
#include "qcdos/packet.hpp"
#include "qcdos/status.hpp"

#include "c_agent.h"
#include "scenario_params.h"

namespace fw {

using Model = qcdos::AgentModel<float, FW_N, FW_W, FW_V>;
using Agent = qcdos::Agent<float, FW_N, FW_W, FW_V, 4>;
using Plant = qcdos::LinearPlant<float, FW_N, FW_W, FW_V>;
using Status = qcdos::Status;

inline constexpr qcdos::PacketFormat kFormat{FW_COMPACT_PROFILE ? qcdos::PacketProfile::compact : qcdos::PacketProfile::full,
                                             FW_CONFIG_ID};
/// A normal packet and a refresh packet (float body): the record holds the longer.
inline constexpr std::size_t kPacketBytes = qcdos::packet_size(FW_N, FW_R, kFormat.profile);
inline constexpr std::size_t kMaxPacketBytes = qcdos::packet_size(FW_N, FW_R, kFormat.profile, true, sizeof(float));
static_assert(!FW_COMPACT_PROFILE || (kPacketBytes == 8 && kMaxPacketBytes == 22),
              "compact, n = 2, R = 5: 5 header + 1 payload + 2 CRC bytes; a refresh adds 2 + 3 x 4");
static_assert(kMaxPacketBytes <= QCDOS_C_MAX_PACKET_BYTES, "C API buffer bound");

/// k ∈ H?
inline bool jammed(std::uint32_t k) noexcept {
  static const std::uint32_t ranges[FW_DOS_RANGE_COUNT][2] = FW_DOS_RANGES;
  for (const auto& r : ranges)
    if (k >= r[0] && k <= r[1]) return true;
  return false;
}

/// Is the packet sender → receiver of instant k lost (FW_DROPS)?
inline bool dropped(std::uint32_t k, int sender, int receiver) noexcept {
  static const std::uint32_t drops[FW_DROP_COUNT][3] = FW_DROPS;
  for (const auto& d : drops)
    if (d[0] == k && d[1] == static_cast<std::uint32_t>(sender) && d[2] == static_cast<std::uint32_t>(receiver))
      return true;
  return false;
}

/// Everything that leaves or describes one instant.
struct InstantRecord {
  std::uint8_t packets[FW_AGENTS][kMaxPacketBytes];  ///< bytes each agent sent for instant k (zero-padded)
  std::uint8_t length[FW_AGENTS];                    ///< their lengths (normal or refresh)
  std::uint8_t outcome[FW_AGENTS];                   ///< finish() status (ok, jammed or partial_delivery)
  std::uint32_t digest;  ///< FNV-1a over the float bits of x_i, x̂_i, u_i, θ_i of all agents
};

/// Reasons a run stops early (the firmware misbehaved, not a golden mismatch).
enum class RunError : std::uint8_t { none = 0, configure, start, prepare, write, receive, finish_outcome };

struct RunResult {
  RunError error = RunError::none;
  std::uint32_t step = 0;  ///< instant of the error
  std::uint8_t agent = 0;
  Status status = Status::ok;
  std::uint32_t overflows = 0;  ///< quantizer overflows over the run (all agents)
  float theta = 0.0f;           ///< θ(FW_STEPS)
  float max_disagreement = 0.0f;  ///< max_i ‖x_i − x̄‖∞ at the end
};

namespace detail {
template <class M>
M row_major(const float* p) noexcept {
  M m;
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    for (Eigen::Index c = 0; c < m.cols(); ++c) m(r, c) = p[r * m.cols() + c];
  return m;
}
inline void fnv(std::uint32_t& h, float f) noexcept {
  std::uint32_t bits;
  std::memcpy(&bits, &f, sizeof bits);
  for (int b = 0; b < 4; ++b) {
    h ^= (bits >> (8 * b)) & 0xFFu;
    h *= 16777619u;
  }
}
}  // namespace detail

/// The whole network's memory (static on the MCU: ~2 KB).
struct Network {
  Model model;
  Agent agents[FW_AGENTS];  ///< agents[3] unused when agent 3 runs through the C API
  Plant plants[FW_AGENTS];
  Plant::Input u[FW_AGENTS];
  std::uint8_t channel[FW_AGENTS][kMaxPacketBytes];
  std::size_t length[FW_AGENTS];
};

/// Star graph: centre 0 with neighbours 1..3, leaves with neighbour 0; a_ij = 1.
inline std::size_t neighbours_of(int i, std::uint16_t* ids, float* weights) noexcept {
  if (i == 0) {
    for (int j = 1; j < FW_AGENTS; ++j) {
      ids[j - 1] = static_cast<std::uint16_t>(j);
      weights[j - 1] = 1.0f;
    }
    return FW_AGENTS - 1;
  }
  ids[0] = 0;
  weights[0] = 1.0f;
  return 1;
}

/// Runs the scenario; calls `sink(k, record)` after every instant (sink returns
/// false to stop early).
template <class Sink>
RunResult run(Network& net, bool c_agent3, Sink&& sink) noexcept {
  RunResult res;
  const float A[] = FW_A_ROWMAJOR, B[] = FW_B_ROWMAJOR, C[] = FW_C_ROWMAJOR, F[] = FW_F_ROWMAJOR, K[] = FW_K_ROWMAJOR;
  const float x0[FW_AGENTS][FW_N] = FW_X0;
  auto fail = [&res](RunError e, std::uint32_t k, int i, Status s) {
    res.error = e;
    res.step = k;
    res.agent = static_cast<std::uint8_t>(i);
    res.status = s;
    return res;
  };

  Status s = net.model.configure(detail::row_major<Model::StateMatrix>(A), detail::row_major<Model::InputMatrix>(B),
                                 detail::row_major<Model::OutputMatrix>(C), detail::row_major<Model::ObserverGain>(F),
                                 detail::row_major<Model::FeedbackGain>(K), qcdos::ObserverKind::luenberger, FW_GAMMA1,
                                 FW_GAMMA2, FW_THETA0, FW_SIGMA, FW_R);
  if (s != Status::ok) return fail(RunError::configure, 0, -1, s);
  for (int i = 0; i < FW_AGENTS; ++i) {
    s = net.plants[i].configure(net.model.A(), net.model.B(), net.model.C(), Plant::State(x0[i][0], x0[i][1]));
    if (s != Status::ok) return fail(RunError::configure, 0, i, s);
    net.u[i].setZero();
    std::uint16_t ids[FW_AGENTS];
    float w[FW_AGENTS];
    const std::size_t count = neighbours_of(i, ids, w);
    const Plant::Output y0 = net.plants[i].output();
    if (c_agent3 && i == 3) {
      s = static_cast<Status>(fw_c_agent_init(static_cast<std::uint16_t>(i), ids, w, count, y0.data()));
      if (s != Status::ok) return fail(RunError::configure, 0, i, s);
      continue;
    }
    s = net.agents[i].configure(&net.model, static_cast<std::uint16_t>(i), ids, w, count, kFormat);
    if (s != Status::ok) return fail(RunError::configure, 0, i, s);
    s = net.agents[i].start(y0);
    if (s != Status::ok) return fail(RunError::start, 0, i, s);
  }

  InstantRecord rec;
  for (std::uint32_t k = 1; k <= FW_STEPS; ++k) {
    const bool dos = jammed(k);
    // measure → prepare → send
    for (int i = 0; i < FW_AGENTS; ++i) {
      net.plants[i].step(net.u[i]);
      const Plant::Output y = net.plants[i].output();
      Status prep;
      if (c_agent3 && i == 3) {
        qcdos_status ps = QCDOS_OK;
        std::size_t written = 0;
        const qcdos_status ws = fw_c_agent_send(y.data(), net.channel[i], sizeof net.channel[i], &written, &ps);
        prep = static_cast<Status>(ps);
        if (ws != QCDOS_OK) return fail(qcdos::is_error(prep) ? RunError::prepare : RunError::write, k, i, static_cast<Status>(ws));
        net.length[i] = written;
      } else {
        Agent& a = net.agents[i];
        s = a.measure(y);
        if (s != Status::ok) return fail(RunError::prepare, k, i, s);
        prep = a.prepare();
        if (qcdos::is_error(prep)) return fail(RunError::prepare, k, i, prep);
        s = a.write_packet(net.channel[i], sizeof net.channel[i], net.length[i]);
        if (s != Status::ok) return fail(RunError::write, k, i, s);
      }
      if (prep == Status::quantizer_overflow) ++res.overflows;
      if (net.length[i] != kPacketBytes && net.length[i] != kMaxPacketBytes)
        return fail(RunError::write, k, i, Status::packet_wrong_length);
      std::memset(rec.packets[i], 0, kMaxPacketBytes);
      std::memcpy(rec.packets[i], net.channel[i], net.length[i]);
      rec.length[i] = static_cast<std::uint8_t>(net.length[i]);
    }
    // channel: nothing during DoS (global), otherwise every packet but the lost ones
    if (!dos) {
      for (int i = 0; i < FW_AGENTS; ++i) {
        std::uint16_t ids[FW_AGENTS];
        float w[FW_AGENTS];
        const std::size_t count = neighbours_of(i, ids, w);
        for (std::size_t a = 0; a < count; ++a) {
          const int j = ids[a];
          if (dropped(k, j, i)) continue;
          s = (c_agent3 && i == 3) ? static_cast<Status>(fw_c_agent_receive(net.channel[j], net.length[j]))
                                   : net.agents[i].receive_packet(net.channel[j], net.length[j]);
          // ok, or heard without z (slot_stale, packet_sync_mismatch: the recovery at work)
          if (qcdos::is_error(s)) return fail(RunError::receive, k, i, s);
        }
      }
    }
    // finish → actuate
    std::uint32_t h = 2166136261u;
    for (int i = 0; i < FW_AGENTS; ++i) {
      float theta;
      Plant::State xhat;
      if (c_agent3 && i == 3) {
        s = static_cast<Status>(fw_c_agent_finish(net.u[i].data()));
        theta = fw_c_agent_theta();
        fw_c_agent_estimate(xhat.data());
      } else {
        s = net.agents[i].finish(net.u[i]);
        theta = net.agents[i].theta();
        xhat = net.agents[i].estimate();
      }
      // Jammed in the DoS; otherwise ok, partial_delivery (a loss, a stale slot) or
      // jammed (a leaf whose only neighbour's packet was lost).
      if (dos ? s != Status::jammed : qcdos::is_error(s))
        return fail(RunError::finish_outcome, k, i, s);
      rec.outcome[i] = static_cast<std::uint8_t>(s);
      for (int c = 0; c < FW_N; ++c) detail::fnv(h, net.plants[i].state()(c));
      for (int c = 0; c < FW_N; ++c) detail::fnv(h, xhat(c));
      for (int c = 0; c < FW_W; ++c) detail::fnv(h, net.u[i](c));
      detail::fnv(h, theta);
      res.theta = theta;
    }
    rec.digest = h;
    if (!sink(k, static_cast<const InstantRecord&>(rec))) {
      res.step = k;
      return res;
    }
  }
  Plant::State mean = Plant::State::Zero();
  for (int i = 0; i < FW_AGENTS; ++i) mean += net.plants[i].state();
  mean /= float(FW_AGENTS);
  for (int i = 0; i < FW_AGENTS; ++i) {
    const float d = (net.plants[i].state() - mean).cwiseAbs().maxCoeff();
    if (d > res.max_disagreement) res.max_disagreement = d;
  }
  res.step = FW_STEPS;
  return res;
}

}  // namespace fw
