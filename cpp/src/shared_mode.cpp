// Shared mode: each agent's decoded state x̃_i is computed once, by its own
// encoder, and read by all its neighbours — valid only when every copy is
// identical, i.e. under the paper's global DoS. The same floating-point
// operations in the same order as faithful mode (agent_equations.hpp), so the
// traces are bit-identical. The loops are in shared_kernels.hpp.
#include <algorithm>
#include <cstdint>
#include <cstring>
#include <memory>
#include <optional>
#include <vector>

#include "instant_loop.hpp"
#include "modes.hpp"
#include "moments.hpp"
#include "problem.hpp"
#include "qcdos/zoom_parameter.hpp"
#include "recorder.hpp"
#include "serial_pair_loop.hpp"
#include "shared_kernels.hpp"
#include "simd_dispatch.hpp"
#include "thread_team.hpp"

namespace qcdos::host::detail {
namespace {

/// Shared mode for run_instants (instant_loop.hpp): one barrier per instant,
/// between advance (every x̃(k)) and control (which reads the neighbours' x̃(k)).
template <class Scalar, int N_, int W_, int V_>
struct SharedMode {
  /// Nothing else is shared: advance(k+1) writes row k+1 and the thread's own
  /// agents, whose u(k) this thread's control wrote.
  static constexpr bool kBarrierAfterClose = false;
  using Loop = SharedLoop<Scalar, N_, W_, V_>;
  const Loop& loop;
  const SimOutputs<Scalar>& out;
  const char* jammed;
  const Scalar* thetas;  ///< θ(k), k = 0..steps: under global DoS a function of the timeline only
  std::int64_t steps;
  bool moments;  ///< compute state_moments in the loop (SimOutputs::moments_*)

  struct Worker {
    const SharedMode& mode;
    int t, team;
    std::int64_t first, last;
    /// The rows of the current instant, moved there once per instant by
    /// transmit for both phases: only the six per-agent pointers the loops
    /// read change (SimOutputs::at's arithmetic); copying the whole
    /// SimOutputs, some forty fields, cost about a tenth of an instant of a
    /// 4-agent network.
    SimOutputs<Scalar> now;

    /// `now` at the rows of instant k, as mode.out.at(k, N, n, w) forms them.
    void move_rows(std::int64_t k) {
      const SimOutputs<Scalar>& out = mode.out;
      const Loop& loop = mode.loop;
      const std::int64_t N = loop.N, n = loop.n, w = loop.w;
      const std::int64_t kept = out.row_of(k, N), cycled = (k % 2) * N;
      now.x = out.x + kept * n;
      now.overflow = out.overflow + kept;
      now.xhat = out.xhat + (out.keep_xhat ? kept : cycled) * n;
      now.xtilde = out.xtilde + (out.keep_xtilde ? kept : cycled) * n;
      now.u = out.u + (out.keep_u ? kept : cycled) * w;
      now.z = out.z + (out.keep_z ? kept : cycled) * n;
    }

    /// 2. plant, observer, encoder — and the agents' own decoders, whose
    /// outcome is known (global DoS) — for instant k.
    PhaseError transmit(std::int64_t k) {
      const Loop& loop = mode.loop;
      move_rows(k);
      loop.advance(now, mode.jammed[k] != 0, mode.thetas[k - 1], first, last);
      return PhaseError{};
    }
    /// 3. the deliveries are the shared x̃ row; 4. control u(k); 5. recording.
    PhaseError close(std::int64_t k) const {
      const Loop& loop = mode.loop;
      loop.control(now, mode.jammed[k] != 0, first, last);
      tally_latest(now, k, 0, loop.N, loop.n);  // summary recording: one thread only (see run_shared)
      return PhaseError{};
    }
    /// The moments of x while the rows are still in the cache: rows [4g, 4g + 4)
    /// once instant 4g + 3 is advanced by every thread (the barrier of that
    /// instant), by thread g % team; x rows are never rewritten.
    void end_instant(std::int64_t k) const {
      if (mode.moments && k % 4 == 3 && (k / 4) % team == t)
        moments_rows_any(mode.out.x, k - 3, k + 1, mode.loop.N, static_cast<int>(mode.loop.n), mode.out.moments_hi,
                         mode.out.moments_lo, mode.out.moments_mean);
    }
    void finish() const {}
  };

  Worker worker(int t, int team) const {
    const std::int64_t N = loop.N, n_pairs = (N + 1) / 2;
    // Contiguous ranges of whole pairs.
    auto first_of = [&](int s) { return std::min<std::int64_t>(N, 2 * (n_pairs * s / team)); };
    return Worker{*this, t, team, first_of(t), t + 1 == team ? N : first_of(t + 1), out};
  }
};

/// Instant 0 of one agent: x(0), y(0) = C x(0), x̂(0) = 0 (or y(0), measured
/// state), x̃(0) = 0, z(0) = 0 (as Agent::start and LinearPlant::output).
template <class T, class Model>
void start_agent(const Model& model, const SimProblem& p, std::int64_t i, AgentState<T>& s) {
  const Eigen::Index n = p.n;
  s.x = T::initial_state(p, i);
  s.y_prev = model.C() * s.x;
  s.xhat.setZero(n);
  if (model.observer_kind() == ObserverKind::measured_state) EigenArithmetic::assign_measurement(s.xhat, s.y_prev);
  s.xtilde.setZero(n);
  s.z.setZero(n);
}

/// Shared mode's setup for one problem (the model, the weights and offsets of
/// the links, the agents' storage, the loop) and its runs. run_shared builds
/// one for a single run; a NetworkRunner keeps one for many runs that differ
/// only in their DoS (batch workers), so that a run then only resets the
/// agents and sweeps the instants: no heap allocation for the fixed sizes.
template <class Scalar, int N_, int W_, int V_>
class SharedSetup final : public PreparedRun<Scalar> {
 public:
  using T = Types<Scalar, N_, W_, V_>;
  using Loop = SharedLoop<Scalar, N_, W_, V_>;

  SharedSetup() = default;
  // loop_ refers to model_ and to the vectors' storage: neither moves.
  SharedSetup(const SharedSetup&) = delete;
  SharedSetup& operator=(const SharedSetup&) = delete;

  /// Everything that depends on the problem but not on its DoS. False when
  /// AgentModel::configure refuses the model.
  bool configure(const SimProblem& p) {
    if (T::make_model(p, model_) != Status::ok) return false;
    const std::int64_t N = p.N;
    const std::int64_t* indptr = p.indptr;
    const std::int64_t nnz = indptr[N];
    nb_w_.resize(static_cast<std::size_t>(nnz));
    for (std::int64_t e = 0; e < nnz; ++e) nb_w_[e] = static_cast<Scalar>(p.weights[e]);
    // The Eigen kernels keep per-agent states; the pair kernel keeps them in
    // its lanes (agent i: lane i % 2 of pair i / 2; the padding lane of an
    // odd N holds zeros).
    states_.resize(Loop::kPairs ? 0 : static_cast<std::size_t>(N));
    pairs_.resize(Loop::kPairs ? static_cast<std::size_t>((N + 1) / 2) : 0);
    // One spare input (zero): the pair kernel's padding lane when N is odd.
    u_.resize(static_cast<std::size_t>(N) + 1);
    // Fixed sizes read x̃_j from the trace row at offsets j·n.
    offsets_.resize(Loop::kFixed ? static_cast<std::size_t>(nnz) : 0);
    if constexpr (Loop::kFixed)
      for (std::int64_t e = 0; e < nnz; ++e) offsets_[e] = p.indices[e] * p.n;
    bool unit_weights = true;
    for (std::int64_t e = 0; e < nnz; ++e) unit_weights = unit_weights && nb_w_[e] == Scalar(1);
    const std::int64_t degree0 = indptr[1] - indptr[0];
    bool regular = true;
    for (std::int64_t i = 1; i < N && regular; ++i) regular = indptr[i + 1] - indptr[i] == degree0;
    const int uniform_degree = regular && degree0 >= 2 && degree0 <= 4 ? static_cast<int>(degree0) : 0;
    const bool wide = std::strcmp(shared_simd_level(p.simd_baseline), "avx2") == 0;
    constants_.emplace(model_);
    loop_.emplace(Loop{model_, N, p.n, p.w, indptr, p.indices, states_.data(), u_.data(), offsets_.data(), nb_w_.data(),
                       unit_weights, uniform_degree, pairs_.data(), wide, &*constants_});
    return true;
  }

  /// One run of the configured problem under `plan` (p: the configured
  /// problem, possibly with another mask, intervals and seed).
  void run(const SimProblem& p, const SimOutputs<Scalar>& out, const InstantPlan& plan, SimReport& rep) override {
    const Loop& loop = *loop_;
    const std::int64_t N = p.N, steps = p.steps;
    const Eigen::Index n = p.n, w = p.w;
    // Instant 0, recorded.
    AgentState<T> s0;
    for (std::int64_t i = 0; i < N; ++i) {
      AgentState<T>& s = Loop::kPairs ? s0 : states_[i];
      start_agent<T>(model_, p, i, s);
      u_[i].setZero(w);
      put(out.x + i * n, s.x);
      put(out.xhat + i * n, s.xhat);
      put(out.xtilde + i * n, s.xtilde);
      put(out.z + i * n, s.z);
      put(out.u + i * w, u_[i]);
      out.overflow[i] = false;
#if QCDOS_QUANTIZER_SSE2
      if constexpr (Loop::kPairs) {
        auto lane = [l = i % 2](Lane2& v, double value) {
          alignas(16) double two[2];
          _mm_store_pd(two, v.v);
          two[l] = value;
          v.v = _mm_load_pd(two);
        };
        typename Loop::Pair& pr = pairs_[i / 2];
        if (i % 2 == 0) pr = typename Loop::Pair{};  // zeros (the padding lane of an odd N stays so)
        for (Eigen::Index c = 0; c < n; ++c) {
          lane(pr.x.c[c], s.x(c));
          lane(pr.xhat.c[c], s.xhat(c));
          lane(pr.xtilde.c[c], s.xtilde(c));
        }
        for (Eigen::Index c = 0; c < p.v; ++c) lane(pr.y_prev.c[c], s.y_prev(c));
      }
#endif
    }
    u_[N].setZero(w);
    loop.zero_inputs(0, N);  // u(0) = 0
    rep.bytes_per_agent = Loop::kPairs ? sizeof(typename Loop::Pair) / 2 + sizeof(typename T::Input)
                                       : sizeof(AgentState<T>) + sizeof(typename T::Input);
    rep.simd = Loop::kFixed ? shared_simd_level(p.simd_baseline) : "scalar";

    // The channel outcome and θ of every instant depend on the DoS timeline
    // only (global DoS): one serial pass first, so that the agents' loops can
    // run on several threads without sharing the zoom state.
    ZoomParameter<Scalar> zoom = model_.zoom();
    zoom.reset();
    thetas_.resize(static_cast<std::size_t>(steps) + 1);
    thetas_[0] = zoom.theta();
    out.theta[0] = thetas_[0];
    zero_counters(out, steps + 1);  // no loss, no recovery under global DoS: one fill per counter
    tally_latest(out, 0, 0, N, n);
    for (std::int64_t k = 1; k <= steps; ++k) {
      (void)zoom.update(!plan.jammed_at(k));  // a clamp is reported below, as zoom_guard_from
      thetas_[k] = zoom.theta();
      out.theta[k] = thetas_[k];
      if (rep.zoom_guard_from < 0 && zoom.guard_engaged()) rep.zoom_guard_from = k;
    }
    rep.dos_events = plan.dos_events;

    // Threads: the pair kernels only (the Eigen kernels run all agents in one
    // call), each thread a contiguous range of whole pairs. Not with summary
    // recording (latest_only): its one reused row would need two more barriers
    // per instant, and simulate_many already runs one task per thread.
    int team = Loop::kPairs && !out.latest_only ? team_size(p.threads, N) : 1;
    const bool moments = out.moments_hi != nullptr && !out.latest_only;
#if QCDOS_QUANTIZER_SSE2
    if constexpr (Loop::kPairs) {
      if (team == 1 && N < kSerialLoopAgents) {  // a small network: the run's instants in one call
        run_serial_pairs(loop, out, plan.jammed.data(), thetas_.data(), steps);
        if (moments) {  // every row at once: a row's moments depend on that row only (the same bits)
          moments_rows_any(out.x, 0, steps + 1, N, static_cast<int>(n), out.moments_hi, out.moments_lo,
                           out.moments_mean);
          rep.moments_filled = true;
        }
        rep.threads = 1;
        return;
      }
    }
#endif
    SharedMode<Scalar, N_, W_, V_> mode{loop, out, plan.jammed.data(), thetas_.data(), steps, moments};
    (void)run_instants(mode, steps, team);  // shared mode calls no firmware that can fail inside the loop
    if (moments) {  // the last, incomplete group of four rows
      moments_rows_any(out.x, (steps + 1) / 4 * 4, steps + 1, N, static_cast<int>(n), out.moments_hi, out.moments_lo,
                       out.moments_mean);
      rep.moments_filled = true;
    }
    rep.threads = team;
  }

 private:
  typename T::Model model_;
  std::vector<Scalar> nb_w_;
  std::vector<AgentState<T>> states_;
  std::vector<typename Loop::Pair> pairs_;
  std::vector<typename T::Input> u_;
  std::vector<std::int64_t> offsets_;
  std::vector<Scalar> thetas_;  ///< θ(k), k = 0..steps, of the current run
  std::optional<PairConstants<Scalar, N_, W_, V_>> constants_;  ///< the pair kernel's lane forms of model_
  std::optional<Loop> loop_;
};

}  // namespace

template <class Scalar, int N_, int W_, int V_>
SimReport run_shared(const SimProblem& p, const SimOutputs<Scalar>& out, const InstantPlan& plan, SimReport rep) {
  SharedSetup<Scalar, N_, W_, V_> setup;
  if (!setup.configure(p)) return failure(rep, SimStatus::model_refused, "AgentModel::configure refused the model");
  setup.run(p, out, plan, rep);
  return rep;
}

template <class Scalar, int N_, int W_, int V_>
std::unique_ptr<PreparedRun<Scalar>> prepare_shared(const SimProblem& p) {
  auto setup = std::make_unique<SharedSetup<Scalar, N_, W_, V_>>();
  if (!setup->configure(p)) return nullptr;
  return setup;
}

#define QCDOS_HOST_SHARED(Scalar, N_, W_, V_)                                                                           \
  template SimReport run_shared<Scalar, N_, W_, V_>(const SimProblem&, const SimOutputs<Scalar>&, const InstantPlan&, \
                                                    SimReport);                                                       \
  template std::unique_ptr<PreparedRun<Scalar>> prepare_shared<Scalar, N_, W_, V_>(const SimProblem&);
QCDOS_HOST_SHARED_KERNELS(QCDOS_HOST_SHARED)
#undef QCDOS_HOST_SHARED

}  // namespace qcdos::host::detail
