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

#include "qcdos/status.hpp"  // QCDOS_ALWAYS_INLINE

namespace qcdos {

enum class ObserverKind : unsigned char {
  luenberger,      ///< eq. (local observer) with gain F
  measured_state,  ///< x̂(k) = y(k): requires C = I (Section III-D)
};

template <class Scalar, int StateSize, int InputSize, int OutputSize>
class Observer {
 public:
  using State = Eigen::Matrix<Scalar, StateSize, 1>;
  using Input = Eigen::Matrix<Scalar, InputSize, 1>;
  using Output = Eigen::Matrix<Scalar, OutputSize, 1>;

  void resize(Eigen::Index n, Eigen::Index v) {
    xhat_.setZero(n);
    y_prev_.setZero(v);
  }

  /// Instant 0: x̂(0) = 0 (luenberger) or y(0) (measured state); remembers y(0).
  template <class Model>
  void start(const Model& model, const Output& y0) noexcept {
    if (model.observer_kind == ObserverKind::measured_state) {
      set_from_measurement(y0);
    } else {
      xhat_.setZero();
    }
    y_prev_ = y0;
  }

  /// Instant k ≥ 1, given y(k) just measured and u(k−1). Forced inline: one
  /// call site in the firmware (Agent::prepare).
  template <class Model>
  QCDOS_ALWAYS_INLINE void advance(const Model& model, const Output& y_now, const Input& u_prev) noexcept {
    advance_adding(model, y_now, model.B * u_prev);
  }

  /// Same as advance() for a caller that already has the product B u(k−1)
  /// (the shared-mode simulator computes it for the plant step). advance()
  /// adds the lazily evaluated B·u_prev, which is rounded as the same sum
  /// B(:,0)u0 + B(:,1)u1 + … before it is added, so the result is bit-identical
  /// for fixed sizes (the simulator uses it only there).
  template <class Model>
  void advance_with_bu(const Model& model, const Output& y_now, const State& bu_prev) noexcept {
    advance_adding(model, y_now, bu_prev);
  }

  const State& estimate() const noexcept { return xhat_; }

 private:
  // The observer equation with the input term B u(k−1) given as an Eigen
  // expression (the product, evaluated lazily) or as a precomputed vector.
  template <class Model, class InputTerm>
  QCDOS_ALWAYS_INLINE void advance_adding(const Model& model, const Output& y_now, const InputTerm& bu_prev) noexcept {
    if (model.observer_kind == ObserverKind::measured_state) {
      set_from_measurement(y_now);
    } else {
      // innovation uses y(k−1): the observer is a one-step predictor.
      Output innovation = y_prev_;
      innovation.noalias() -= model.C * xhat_;
      State next = model.A * xhat_;
      next.noalias() += bu_prev;
      next.noalias() += model.F * innovation;
      xhat_ = next;
    }
    y_prev_ = y_now;
  }

  // measured_state needs v == n; AgentModel::configure refuses it otherwise, so
  // for fixed sizes with v != n this branch is never taken and compiles to nothing.
  void set_from_measurement(const Output& y) noexcept {
    if constexpr (StateSize == OutputSize || StateSize == Eigen::Dynamic || OutputSize == Eigen::Dynamic) xhat_ = y;
  }

  State xhat_;
  Output y_prev_;
};

}  // namespace qcdos
