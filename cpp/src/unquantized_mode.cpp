// Unquantized mode: the paper's controller and DoS with exact communication,
// the baseline that tells quantization's cost apart from the DoS's.
//
// Same plant, observer and control as the quantized scheme (agent_equations.hpp),
// but the channel carries x̂_j(k) itself instead of an index:
//
//   decoder   x̃_j(k) = x̂_j(k)           (k not jammed: the exact state estimate arrives)
//             x̃_j(k) = A x̃_j(k−1)        (k jammed: the decoder predicts, as in the scheme)
//   control   u_i(k) = K Σ_j a_ij (x̃_j(k) − x̃_i(k))   (not jammed; 0 when jammed)
//
// There is no quantizer and no zoom parameter θ: the trace records z = 0, no
// overflow and θ = NaN (not defined). Under global DoS every copy of x̃_j is
// the same, so one copy per agent is kept (as in shared mode). The NumPy
// oracle of this mode is python/qcdos/reference_unquantized.py: the same
// operations in the same order, so fixed-size double runs agree bit for bit.
//
// One thread runs all agents (control reads the neighbours' x̃ from their
// states, which the next transmit overwrites): the mode is a baseline, run
// many at a time by simulate_many, not a large-network kernel.
#include <cstdint>
#include <limits>
#include <vector>

#include "instant_loop.hpp"
#include "modes.hpp"
#include "problem.hpp"
#include "qcdos/agent_equations.hpp"
#include "recorder.hpp"

namespace qcdos::host::detail {
namespace {

template <class T>
struct ExactAgent {
  typename T::State x, xhat, xtilde;
  typename T::Output y_prev;
  typename T::Input u;
};

template <class Scalar, int N_, int W_, int V_>
struct UnquantizedMode {
  static constexpr bool kBarrierAfterClose = false;  // one thread (see the file comment)
  using T = Types<Scalar, N_, W_, V_>;
  using Ar = EigenArithmetic;
  const typename T::Model& model;
  const SimProblem& p;
  const SimOutputs<Scalar>& out;
  const InstantPlan& plan;
  std::vector<ExactAgent<T>>& agents;

  struct Worker {
    const UnquantizedMode& mode;

    /// 2. plant step with u(k−1), y(k) = C x(k), observer x̂(k); 3.–4. the
    /// decoders: x̂(k) delivered exactly, or the prediction A x̃(k−1) when jammed.
    PhaseError transmit(std::int64_t k) const {
      const auto& m = mode.model;
      const SimOutputs<Scalar> row = mode.out.at(k, mode.p.N, mode.p.n, mode.p.w);
      const bool jam = mode.plan.jammed_at(k);
      const Eigen::Index n = mode.p.n;
      for (std::int64_t i = 0; i < mode.p.N; ++i) {
        ExactAgent<T>& s = mode.agents[static_cast<std::size_t>(i)];
        typename T::State bu;
        Ar::product(bu, m.B(), s.u);  // B u(k−1) once, for the plant and the observer
        equations::plant<Ar>(m.A(), s.x, bu);
        typename T::Output y;
        Ar::product(y, m.C(), s.x);
        equations::observe<Ar>(m, s.xhat, s.y_prev, y, bu);
        if (jam) {
          typename T::State prediction;
          equations::predict<Ar>(m.A(), s.xtilde, prediction);
          s.xtilde = prediction;
        } else {
          s.xtilde = s.xhat;
        }
        put(row.x + i * n, s.x);
        put(row.xhat + i * n, s.xhat);
        put(row.xtilde + i * n, s.xtilde);
        for (Eigen::Index c = 0; c < n; ++c) row.z[i * n + c] = 0;
        row.overflow[i] = false;
      }
      return PhaseError{};
    }
    /// 4. control u(k) from the neighbours' x̃_j(k) in slot order; 5. recording.
    PhaseError close(std::int64_t k) const {
      const auto& m = mode.model;
      const SimProblem& p = mode.p;
      const SimOutputs<Scalar> row = mode.out.at(k, p.N, p.n, p.w);
      const bool jam = mode.plan.jammed_at(k);
      for (std::int64_t i = 0; i < p.N; ++i) {
        ExactAgent<T>& s = mode.agents[static_cast<std::size_t>(i)];
        if (jam) {
          s.u.setZero(p.w);
        } else {
          typename T::State coupling;
          coupling.setZero(p.n);
          for (std::int64_t e = p.indptr[i]; e < p.indptr[i + 1]; ++e)
            equations::couple(coupling, static_cast<Scalar>(p.weights[e]),
                              mode.agents[static_cast<std::size_t>(p.indices[e])].xtilde, s.xtilde);
          equations::control<Ar>(m.K(), coupling, s.u);
        }
        put(row.u + i * p.w, s.u);
      }
      mode.out.theta[k] = std::numeric_limits<Scalar>::quiet_NaN();
      record_zero_counters(mode.out, k);
      tally_latest(row, k, 0, p.N, p.n);
      return PhaseError{};
    }
    void end_instant(std::int64_t) const {}
    void finish() const {}
  };

  Worker worker(int, int) const { return Worker{*this}; }
};

}  // namespace

template <class Scalar, int N_, int W_, int V_>
SimReport run_unquantized(const SimProblem& p, const SimOutputs<Scalar>& out, const InstantPlan& plan, SimReport rep) {
  using T = Types<Scalar, N_, W_, V_>;
  typename T::Model model;
  // The model's quantizer and zoom parameters are checked (the same refusals
  // as the other modes) but never used.
  if (T::make_model(p, model) != Status::ok) return failure(rep, SimStatus::model_refused, "AgentModel::configure refused the model");
  const Eigen::Index n = p.n;
  std::vector<ExactAgent<T>> agents(static_cast<std::size_t>(p.N));
  for (std::int64_t i = 0; i < p.N; ++i) {  // instant 0, as Agent::start
    ExactAgent<T>& s = agents[static_cast<std::size_t>(i)];
    s.x = T::initial_state(p, i);
    s.y_prev = model.C() * s.x;
    s.xhat.setZero(n);
    if (model.observer_kind() == ObserverKind::measured_state) EigenArithmetic::assign_measurement(s.xhat, s.y_prev);
    s.xtilde.setZero(n);
    s.u.setZero(p.w);
    put(out.x + i * n, s.x);
    put(out.xhat + i * n, s.xhat);
    put(out.xtilde + i * n, s.xtilde);
    put(out.u + i * p.w, s.u);
    for (Eigen::Index c = 0; c < n; ++c) out.z[i * n + c] = 0;
    out.overflow[i] = false;
  }
  out.theta[0] = std::numeric_limits<Scalar>::quiet_NaN();
  record_zero_counters(out, 0);
  tally_latest(out, 0, 0, p.N, n);
  rep.bytes_per_agent = sizeof(ExactAgent<T>);
  rep.dos_events = plan.dos_events;
  UnquantizedMode<Scalar, N_, W_, V_> mode{model, p, out, plan, agents};
  int team = 1;
  (void)run_instants(mode, p.steps, team);  // no firmware call that can fail inside the loop
  rep.threads = team;
  return rep;
}

#define QCDOS_HOST_UNQUANTIZED(Scalar, N_, W_, V_) \
  template SimReport run_unquantized<Scalar, N_, W_, V_>(const SimProblem&, const SimOutputs<Scalar>&, const InstantPlan&, SimReport);
QCDOS_HOST_SHARED_KERNELS(QCDOS_HOST_UNQUANTIZED)
#undef QCDOS_HOST_UNQUANTIZED

}  // namespace qcdos::host::detail
