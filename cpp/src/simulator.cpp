// Discrete-event network simulator: see qcdos_host/simulator.hpp for the model
// and docs/architecture.md for the parts. This file checks the problem, plans
// the instants and dispatches to the instantiation of a mode (modes.hpp).
//
// Event order within one instant k (time kΔ), identical in both modes:
//   1. DoS on/off events with effect at or before k (DosTimeline sweep);
//   2. every plant steps with u(k−1) and every agent measures y(k), advances its
//      observer and encodes z(k)  (all transmissions of instant k are formed
//      before any delivery: the paper's synchronous sampling);
//   3. deliveries (zero latency): none if k is jammed, otherwise every directed
//      link j→i in receiver-then-neighbour order, minus the dropped packets;
//   4. every agent closes the instant (decoders, θ, u(k));
//   5. recording and, in faithful mode, the bitwise copy-consistency check.
// (instant_plan.hpp does 1 for every instant before the loop; instant_loop.hpp
// runs 2–5 over the mode.)
// No heap allocation happens inside the loop for the fixed-size kernels: all
// agents, plants, scratch vectors and packet buffers live in vectors sized
// during setup. Run-time-size (Eigen::Dynamic) kernels allocate Eigen
// temporaries inside the firmware calls; they exist for generality, not speed.
#include "qcdos_host/simulator.hpp"

#include <algorithm>
#include <cstdint>
#include <initializer_list>
#include <string>
#include <type_traits>

#include "instant_plan.hpp"
#include "modes.hpp"
#include "problem.hpp"
#include "qcdos_host/dos_timeline.hpp"

namespace qcdos::host {
namespace {

using detail::failure;
using detail::InstantPlan;
using detail::run_faithful;
using detail::run_shared;
using detail::run_unquantized;

std::string size_name(int N_) { return N_ == Eigen::Dynamic ? std::string("X") : std::to_string(N_); }

template <class Scalar, int N_, int W_, int V_>
SimReport by_mode(const SimProblem& p, const SimOutputs<Scalar>& out, const InstantPlan& plan, std::int64_t max_degree) {
  SimReport rep;
  const std::string scalar = std::is_same<Scalar, double>::value ? "double" : "float";
  const std::string sizes = size_name(N_) + "," + size_name(W_) + "," + size_name(V_);
  if (p.mode == SimMode::unquantized) {
    rep.kernel = "unquantized<" + scalar + "," + sizes + ">";
    return run_unquantized<Scalar, N_, W_, V_>(p, out, plan, rep);
  }
  if (p.mode == SimMode::shared) {
    rep.kernel = "shared<" + scalar + "," + sizes + ">";
    rep = run_shared<Scalar, N_, W_, V_>(p, out, plan, rep);
    // Global DoS only: every agent's θ is θ(k), nothing is lost, stale or refreshed
    // (run_shared zeroed the per-instant counts with the others).
    if (rep.status == SimStatus::ok && out.theta_max != nullptr)
      for (std::int64_t k = 0; k <= p.steps; ++k) out.theta_max[k] = out.theta_min[k] = out.theta[k];
    for (std::int64_t* perlink : {out.link_losses, out.link_recoveries})
      if (perlink != nullptr) std::fill(perlink, perlink + p.N * p.N, std::int64_t{0});
    return rep;
  }
  if constexpr (N_ != Eigen::Dynamic) {
    // Neighbour slots live inside the agent: pick the smallest capacity that fits.
    if (max_degree <= 4) {
      rep.kernel = "faithful<" + scalar + "," + sizes + ",nb4>";
      return run_faithful<Scalar, N_, W_, V_, 4>(p, out, plan, rep);
    }
    if (max_degree <= 16) {
      rep.kernel = "faithful<" + scalar + "," + sizes + ",nb16>";
      return run_faithful<Scalar, N_, W_, V_, 16>(p, out, plan, rep);
    }
  }
  rep.kernel = "faithful<" + scalar + "," + sizes + ",nbX>";
  return run_faithful<Scalar, N_, W_, V_, kDynamic>(p, out, plan, rep);
}

template <class Scalar>
SimReport run_any(const SimProblem& p, const SimOutputs<Scalar>& out) {
  SimReport rep = detail::validate(p);
  if (rep.status != SimStatus::ok) return rep;
  DosTimeline tl;
  if (!tl.build(p.intervals, p.n_intervals, p.delta_t, p.steps))
    return failure(rep, SimStatus::invalid_argument, "DoS intervals must be finite, non-negative (start, length) pairs and delta_t > 0");
  const std::int64_t bad = tl.first_disagreement(p.jammed, p.steps);
  if (bad >= 0)
    return failure(rep, SimStatus::dos_mismatch,
                   "the DoS intervals and the per-instant jammed mask disagree at instant " + std::to_string(bad), bad);
  const InstantPlan plan(tl, p.steps, out.jammed);  // 1. the channel state of every instant
  std::int64_t max_degree = 0;
  for (std::int64_t i = 0; i < p.N; ++i) max_degree = std::max(max_degree, p.indptr[i + 1] - p.indptr[i]);

  if constexpr (std::is_same<Scalar, double>::value) {
    if (!p.force_dynamic) {
      if (p.n == 1 && p.w == 1 && p.v == 1) return by_mode<Scalar, 1, 1, 1>(p, out, plan, max_degree);
      if (p.n == 2 && p.w == 2 && p.v == 1) return by_mode<Scalar, 2, 2, 1>(p, out, plan, max_degree);
      if (p.n == 2 && p.w == 1 && p.v == 1) return by_mode<Scalar, 2, 1, 1>(p, out, plan, max_degree);
    }
  }
  return by_mode<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::Dynamic>(p, out, plan, max_degree);
}

}  // namespace

SimReport run_network(const SimProblem& problem, const SimOutputs<double>& out) { return run_any(problem, out); }
SimReport run_network(const SimProblem& problem, const SimOutputs<float>& out) { return run_any(problem, out); }

}  // namespace qcdos::host
