// Local observer of eq. (local observer):
//   x̂(k) = A x̂(k−1) + B u(k−1) + F (y(k−1) − C x̂(k−1)),  x̂(0) = 0,
// and the paper's scalar-case variant (Section III-D) in which the state is
// measured directly and x̂(k) = y(k) = x(k).
//
// The observer does not own A, B, C, F: they live in the (usually const,
// flash-resident) AgentModel and are passed in, so that many simulated agents
// share one copy.
#pragma once

#include <Eigen/Core>

#include "qcdos/agent_equations.hpp"
#include "qcdos/dimensions.hpp"
#include "qcdos/status.hpp"  // QCDOS_ALWAYS_INLINE

namespace qcdos {

template <class Scalar, int StateSize, int InputSize, int OutputSize>
class Observer {
 public:
  using Dims = Dimensions<Scalar, StateSize, InputSize, OutputSize>;
  using State = typename Dims::State;
  using Input = typename Dims::Input;
  using Output = typename Dims::Output;

  void resize(Eigen::Index n, Eigen::Index v) {
    xhat_.setZero(n);
    y_prev_.setZero(v);
  }

  /// Instant 0: x̂(0) = 0 (luenberger) or y(0) (measured state); remembers y(0).
  template <class Model>
  void start(const Model& model, const Output& y0) noexcept {
    if (model.observer_kind() == ObserverKind::measured_state) {
      EigenArithmetic::assign_measurement(xhat_, y0);
    } else {
      xhat_.setZero();
    }
    y_prev_ = y0;
  }

  /// Instant k ≥ 1, given y(k) just measured and u(k−1). Forced inline: one
  /// call site in the firmware (Agent::prepare).
  template <class Model>
  QCDOS_ALWAYS_INLINE void advance(const Model& model, const Output& y_now, const Input& u_prev) noexcept {
    advance_adding(model, y_now, model.B() * u_prev);
  }

  const State& estimate() const noexcept { return xhat_; }

 private:
  // The observer equation (agent_equations.hpp) with the input term B u(k−1)
  // given as an Eigen expression (the product, evaluated lazily) or as a
  // precomputed vector.
  template <class Model, class InputTerm>
  QCDOS_ALWAYS_INLINE void advance_adding(const Model& model, const Output& y_now, const InputTerm& bu_prev) noexcept {
    equations::observe<EigenArithmetic>(model, xhat_, y_prev_, y_now, bu_prev);
  }

  State xhat_;
  Output y_prev_;
};

}  // namespace qcdos
