// The problem as the kernels see it: failure reports, the model and initial
// states converted to the working Scalar, and the argument checks (problem.cpp). Internal to cpp/src.
#pragma once

#include <cstdint>
#include <string>
#include <utility>

#include "qcdos/agent_model.hpp"
#include "qcdos/dimensions.hpp"
#include "qcdos/linear_plant.hpp"
#include "qcdos_host/simulator.hpp"

namespace qcdos::host::detail {

inline SimReport failure(SimReport rep, SimStatus s, std::string message, std::int64_t instant = -1) {
  rep.status = s;
  rep.message = std::move(message);
  rep.instant = instant;
  return rep;
}

/// Every argument check of run_network (sizes, CSR lists, steps, drops,
/// packet format, mode) before anything is built: status ok or the failure to return.
SimReport validate(const SimProblem& p);

/// The row-major doubles at `p` converted to the matrix's Scalar.
template <class M>
void load(M& m, const double* p, Eigen::Index rows, Eigen::Index cols) {
  m.setZero(rows, cols);
  for (Eigen::Index r = 0; r < rows; ++r)
    for (Eigen::Index c = 0; c < cols; ++c) m(r, c) = static_cast<typename M::Scalar>(p[r * cols + c]);
}

/// The Eigen types of one instantiation and the problem converted to them.
template <class Scalar, int N_, int W_, int V_>
struct Types : Dimensions<Scalar, N_, W_, V_> {
  using Model = AgentModel<Scalar, N_, W_, V_>;
  using Plant = LinearPlant<Scalar, N_, W_, V_>;
  using State = typename Dimensions<Scalar, N_, W_, V_>::State;

  static Status make_model(const SimProblem& p, Model& model) {
    typename Model::StateMatrix A;
    typename Model::InputMatrix B;
    typename Model::OutputMatrix C;
    typename Model::ObserverGain F;
    typename Model::FeedbackGain K;
    load(A, p.A, p.n, p.n);
    load(B, p.B, p.n, p.w);
    load(C, p.C, p.v, p.n);
    load(K, p.K, p.w, p.n);
    ObserverKind kind = ObserverKind::luenberger;
    if (p.F == nullptr) {
      kind = ObserverKind::measured_state;
      F.setZero(p.n, p.v);
    } else {
      load(F, p.F, p.n, p.v);
    }
    return model.configure(A, B, C, F, K, kind, static_cast<Scalar>(p.gamma1), static_cast<Scalar>(p.gamma2),
                           static_cast<Scalar>(p.theta0), static_cast<Scalar>(p.sigma), p.R);
  }

  static State initial_state(const SimProblem& p, std::int64_t i) {
    State x;
    x.setZero(p.n);
    for (Eigen::Index c = 0; c < p.n; ++c) x(c) = static_cast<Scalar>(p.x0[i * p.n + c]);
    return x;
  }
};

}  // namespace qcdos::host::detail
