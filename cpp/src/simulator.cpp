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
#include <memory>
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

/// The compiled sizes (n, w, v) of an instantiation, as a value for generic lambdas.
template <int N_, int W_, int V_>
struct Sizes {
  static constexpr int n = N_, w = W_, v = V_;
};

/// f(Sizes<...>{}) for the instantiation that runs p: a fixed size (double)
/// where one is compiled and not refused by force_dynamic, else run-time sizes.
template <class Scalar, class F>
auto with_sizes(const SimProblem& p, F&& f) {
  if constexpr (std::is_same<Scalar, double>::value) {
    if (!p.force_dynamic) {
      if (p.n == 1 && p.w == 1 && p.v == 1) return f(Sizes<1, 1, 1>{});
      if (p.n == 2 && p.w == 2 && p.v == 1) return f(Sizes<2, 2, 1>{});
      if (p.n == 2 && p.w == 1 && p.v == 1) return f(Sizes<2, 1, 1>{});
    }
  }
  return f(Sizes<Eigen::Dynamic, Eigen::Dynamic, Eigen::Dynamic>{});
}

/// "double,2,2,1": the working type and sizes of an instantiation, for SimReport::kernel.
template <class Scalar, int N_, int W_, int V_>
std::string kernel_types() {
  return std::string(std::is_same<Scalar, double>::value ? "double" : "float") + "," + size_name(N_) + "," +
         size_name(W_) + "," + size_name(V_);
}

/// After a shared-mode run: under global DoS only, every agent's θ is θ(k) and
/// nothing is lost or recovered (run_shared zeroed the per-instant counts).
template <class Scalar>
void finish_shared(const SimProblem& p, const SimOutputs<Scalar>& out, const SimReport& rep) {
  if (rep.status == SimStatus::ok && out.theta_max != nullptr)
    for (std::int64_t k = 0; k <= p.steps; ++k) out.theta_max[k] = out.theta_min[k] = out.theta[k];
  for (std::int64_t* perlink : {out.link_losses, out.link_recoveries})
    if (perlink != nullptr) std::fill(perlink, perlink + p.N * p.N, std::int64_t{0});
}

template <class Scalar, int N_, int W_, int V_>
SimReport by_mode(const SimProblem& p, const SimOutputs<Scalar>& out, const InstantPlan& plan, std::int64_t max_degree) {
  SimReport rep;
  const std::string types = kernel_types<Scalar, N_, W_, V_>();
  if (p.mode == SimMode::unquantized) {
    rep.kernel = "unquantized<" + types + ">";
    return run_unquantized<Scalar, N_, W_, V_>(p, out, plan, rep);
  }
  if (p.mode == SimMode::shared) {
    rep.kernel = "shared<" + types + ">";
    rep = run_shared<Scalar, N_, W_, V_>(p, out, plan, rep);
    finish_shared(p, out, rep);
    return rep;
  }
  if constexpr (N_ != Eigen::Dynamic) {
    // Neighbour slots live inside the agent: pick the smallest capacity that fits.
    if (max_degree <= 4) {
      rep.kernel = "faithful<" + types + ",nb4>";
      return run_faithful<Scalar, N_, W_, V_, 4>(p, out, plan, rep);
    }
    if (max_degree <= 16) {
      rep.kernel = "faithful<" + types + ",nb16>";
      return run_faithful<Scalar, N_, W_, V_, 16>(p, out, plan, rep);
    }
  }
  rep.kernel = "faithful<" + types + ",nbX>";
  return run_faithful<Scalar, N_, W_, V_, kDynamic>(p, out, plan, rep);
}

/// Step 1 of every run, the checks that depend on the DoS: the timeline of
/// p's intervals, which must reproduce p's mask. Status ok or the failure.
SimReport check_dos(const SimProblem& p, DosTimeline& tl) {
  SimReport rep;
  if (!tl.build(p.intervals, p.n_intervals, p.delta_t, p.steps))
    return failure(rep, SimStatus::invalid_argument, "DoS intervals must be finite, non-negative (start, length) pairs and delta_t > 0");
  const std::int64_t bad = tl.first_disagreement(p.jammed, p.steps);
  if (bad >= 0)
    return failure(rep, SimStatus::dos_mismatch,
                   "the DoS intervals and the per-instant jammed mask disagree at instant " + std::to_string(bad), bad);
  return rep;
}

template <class Scalar>
SimReport run_any(const SimProblem& p, const SimOutputs<Scalar>& out) {
  SimReport rep = detail::validate(p);
  if (rep.status != SimStatus::ok) return rep;
  DosTimeline tl;
  rep = check_dos(p, tl);
  if (rep.status != SimStatus::ok) return rep;
  const InstantPlan plan(tl, p.steps, out.jammed);  // 1. the channel state of every instant
  std::int64_t max_degree = 0;
  for (std::int64_t i = 0; i < p.N; ++i) max_degree = std::max(max_degree, p.indptr[i + 1] - p.indptr[i]);
  return with_sizes<Scalar>(p, [&](auto sizes) {
    using S = decltype(sizes);
    return by_mode<Scalar, S::n, S::w, S::v>(p, out, plan, max_degree);
  });
}

}  // namespace

SimReport run_network(const SimProblem& problem, const SimOutputs<double>& out) { return run_any(problem, out); }
SimReport run_network(const SimProblem& problem, const SimOutputs<float>& out) { return run_any(problem, out); }

template <class Scalar>
struct NetworkRunner<Scalar>::State {
  SimReport setup;   ///< the base problem's checks (status) and, shared mode, the kernel's name
  SimReport report;  ///< the latest run's
  /// Shared mode: the setup every run reuses; nullptr for the other modes
  /// (run_network per run) and when the model was refused (model_refused).
  std::unique_ptr<detail::PreparedRun<Scalar>> prepared;
  bool model_refused = false;
  DosTimeline timeline;  ///< the current run's, its events' storage reused
  InstantPlan plan;      ///< the current run's, its storage reused
};

template <class Scalar>
NetworkRunner<Scalar>::NetworkRunner(const SimProblem& base) : state_(std::make_unique<State>()) {
  State& s = *state_;
  s.setup = detail::validate(base);
  if (s.setup.status != SimStatus::ok || base.mode != SimMode::shared) return;
  with_sizes<Scalar>(base, [&](auto sizes) {
    using S = decltype(sizes);
    s.setup.kernel = "shared<" + kernel_types<Scalar, S::n, S::w, S::v>() + ">";
    s.prepared = detail::prepare_shared<Scalar, S::n, S::w, S::v>(base);
    s.model_refused = s.prepared == nullptr;
    return 0;
  });
}

template <class Scalar>
NetworkRunner<Scalar>::~NetworkRunner() = default;

template <class Scalar>
const SimReport& NetworkRunner<Scalar>::setup() const noexcept {
  return state_->setup;
}

template <class Scalar>
bool NetworkRunner<Scalar>::start_run(const SimProblem& p, const SimOutputs<Scalar>& out) {
  State& s = *state_;
  SimReport& rep = s.report;
  if (s.setup.status != SimStatus::ok) {
    rep = s.setup;
    return false;
  }
  if (s.prepared == nullptr && !s.model_refused) {
    rep = run_network(p, out);
    return false;
  }
  // run_network's order: the checks of validate() that depend on the mask,
  // the DoS, then the model. The report's strings are assigned only when they
  // change (the kernel's name stays), so that a run allocates nothing.
  rep.status = SimStatus::ok;
  rep.message.clear();
  rep.instant = -1;
  if (rep.kernel != s.setup.kernel) rep.kernel = s.setup.kernel;
  rep.threads = 1;
  rep.dos_events = 0;
  rep.zoom_guard_from = -1;
  rep.rejected_packets = 0;
  rep.theta_mismatches = 0;
  rep.wire_id_colours = 0;
  rep.short_addresses = false;
  rep.moments_filled = false;
  rep.bytes_per_agent = 0;
  if (p.jammed == nullptr) {
    rep = failure(rep, SimStatus::invalid_argument, "a required input is missing");
    return false;
  }
  if (p.jammed[0]) {
    rep = failure(rep, SimStatus::invalid_argument, "jammed[0] must be False (no transmission at instant 0)");
    return false;
  }
  return true;
}

template <class Scalar>
const SimReport& NetworkRunner<Scalar>::run(const SimProblem& p, const SimOutputs<Scalar>& out) {
  State& s = *state_;
  SimReport& rep = s.report;
  if (!start_run(p, out)) return rep;
  if (!s.timeline.build(p.intervals, p.n_intervals, p.delta_t, p.steps) ||
      s.timeline.first_disagreement(p.jammed, p.steps) >= 0) {
    const SimReport dos = check_dos(p, s.timeline);  // the failure's report, as run_network words it
    rep = failure(rep, dos.status, dos.message, dos.instant);
    return rep;
  }
  if (s.model_refused) return rep = failure(rep, SimStatus::model_refused, "AgentModel::configure refused the model");
  s.plan.sweep(s.timeline, p.steps, out.jammed);
  s.prepared->run(p, out, s.plan, rep);
  finish_shared(p, out, rep);
  return rep;
}

template <class Scalar>
const SimReport& NetworkRunner<Scalar>::run_checked_mask(const SimProblem& p, const SimOutputs<Scalar>& out,
                                                         std::size_t dos_events) {
  State& s = *state_;
  SimReport& rep = s.report;
  if (!start_run(p, out)) return rep;
  if (s.model_refused) return rep = failure(rep, SimStatus::model_refused, "AgentModel::configure refused the model");
  s.plan.from_mask(p.jammed, p.steps, out.jammed, dos_events);
  s.prepared->run(p, out, s.plan, rep);
  finish_shared(p, out, rep);
  return rep;
}

template class NetworkRunner<double>;
template class NetworkRunner<float>;

}  // namespace qcdos::host
