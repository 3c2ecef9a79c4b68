// The per-agent equations of the scheme (Section III-A), each written once.
//
//   plant     x(k)  = A x(k−1) + B u(k−1)                          (host side)
//   observer  x̂(k)  = A x̂(k−1) + B u(k−1) + F (y(k−1) − C x̂(k−1))
//             (measured state: x̂(k) = y(k))
//   encoder   z(k)  = Q_R((x̂(k) − A x̃(k−1)) / θ(k−1))
//   decoder   x̃(k)  = A x̃(k−1) + θ(k−1)·2σ·z(k)    (success)
//             x̃(k)  = A x̃(k−1)                     (jammed)
//   control   u(k)  = K Σ_j a_ij (x̃_j(k) − x̃_i(k))   (success; 0 when jammed)
//
// Every function is a template over an *arithmetic*: a class of static
// functions giving the few vector operations the equations need (product,
// add, …). EigenArithmetic (below) maps each to one Eigen statement and serves
// the firmware classes (LinearPlant, Observer, StateEncoder, Agent) and the
// host simulator's fixed- and run-time-size kernels; the host's two-agents-
// per-register kernel supplies an SSE2 arithmetic in which every "component" is
// one component of two agents (cpp/src/pair_arithmetic.hpp). So the order of
// the floating-point operations is fixed here, in one place, and every copy of
// a decoder — at the sender, at each neighbour, in either simulator mode —
// computes the same bits (given the same compiler flags; see
// docs/reliability.md on -ffp-contract=off).
//
// Each operation is one Eigen statement on purpose: run-time-size products go
// through Eigen's GEMV, where `v -= M x` and `v = y − M x` round differently,
// so the statements below are the ones the traces were made with.
#pragma once

#include <cstdint>
#include <type_traits>

#include <Eigen/Core>

#include "qcdos/status.hpp"  // QCDOS_ALWAYS_INLINE

namespace qcdos {

enum class ObserverKind : unsigned char {
  luenberger,      ///< eq. (local observer) with gain F
  measured_state,  ///< x̂(k) = y(k): requires C = I (Section III-D)
};

/// The vector operations of the equations for Eigen vectors and matrices.
struct EigenArithmetic {
  /// out = M v
  template <class Out, class M, class V>
  static QCDOS_ALWAYS_INLINE void product(Out& out, const M& m, const V& v) noexcept {
    out.noalias() = m * v;
  }
  /// out += M v
  template <class Out, class M, class V>
  static QCDOS_ALWAYS_INLINE void add_product(Out& out, const M& m, const V& v) noexcept {
    out.noalias() += m * v;
  }
  /// out −= M v
  template <class Out, class M, class V>
  static QCDOS_ALWAYS_INLINE void subtract_product(Out& out, const M& m, const V& v) noexcept {
    out.noalias() -= m * v;
  }
  /// out += term, where term is a vector or a (lazily evaluated) product.
  template <class Out, class Term>
  static QCDOS_ALWAYS_INLINE void add(Out& out, const Term& term) noexcept {
    out.noalias() += term;
  }
  /// out = (a − b) / s
  template <class Out, class A, class B, class S>
  static QCDOS_ALWAYS_INLINE void difference_over(Out& out, const A& a, const B& b, const S& s) noexcept {
    out = a - b;
    out /= s;
  }
  /// z = Q_R(chi) componentwise; true if any component overflowed.
  template <class Quantizer, class In, class Indices>
  static QCDOS_ALWAYS_INLINE bool quantize(const Quantizer& q, const In& chi, Indices& z) noexcept {
    return q.index(chi, z);
  }
  template <class V>
  static QCDOS_ALWAYS_INLINE Eigen::Index size(const V& v) noexcept {
    return v.size();
  }
  template <class V>
  static QCDOS_ALWAYS_INLINE auto& at(V& v, Eigen::Index c) noexcept {
    return v.coeffRef(c);
  }
  template <class V>
  static QCDOS_ALWAYS_INLINE auto at(const V& v, Eigen::Index c) noexcept {
    return v.coeff(c);
  }
  /// Index c of z as a real number (to be multiplied by the step θ·2σ).
  template <class Real, class Indices>
  static QCDOS_ALWAYS_INLINE Real index_value(const Indices& z, Eigen::Index c) noexcept {
    return Real(z.coeff(c));
  }
  /// x̂ = y for the measured-state observer. Sizes with v ≠ n never take it
  /// (AgentModel::configure refuses them), so it compiles to nothing there.
  template <class State, class Output>
  static QCDOS_ALWAYS_INLINE void assign_measurement(State& xhat, const Output& y) noexcept {
    constexpr int n = State::SizeAtCompileTime, v = Output::SizeAtCompileTime;
    if constexpr (n == v || n == Eigen::Dynamic || v == Eigen::Dynamic) xhat = y;
  }
};

/// A link weight a_ij = 1 (every weight of the graph is one): a_ij·d is d
/// exactly, so the multiplication is left out.
struct UnitWeight {};

template <class Difference>
QCDOS_ALWAYS_INLINE const Difference& weighted(UnitWeight, const Difference& d) noexcept {
  return d;
}
template <class Weight, class Difference, class = std::enable_if_t<!std::is_same<Weight, UnitWeight>::value>>
QCDOS_ALWAYS_INLINE auto weighted(const Weight& a, const Difference& d) noexcept {
  return a * d;
}

namespace equations {

/// Plant: x(k) = A x(k−1) + B u(k−1), with the input term B u(k−1) given as a
/// vector or as the product expression.
template <class Ar, class StateMatrix, class State, class InputTerm>
QCDOS_ALWAYS_INLINE void plant(const StateMatrix& A, State& x, const InputTerm& bu_prev) noexcept {
  State next;
  Ar::product(next, A, x);
  Ar::add(next, bu_prev);
  x = next;
}

/// Observer, instant k ≥ 1, given y(k) just measured and the input term
/// B u(k−1); `model` gives observer_kind(), A(), C(), F(). The innovation
/// uses y(k−1): the observer is a one-step predictor.
template <class Ar, class Model, class State, class Output, class InputTerm>
QCDOS_ALWAYS_INLINE void observe(const Model& model, State& xhat, Output& y_prev, const Output& y_now,
                                 const InputTerm& bu_prev) noexcept {
  if (model.observer_kind() == ObserverKind::measured_state) {
    Ar::assign_measurement(xhat, y_now);
  } else {
    Output innovation = y_prev;
    Ar::subtract_product(innovation, model.C(), xhat);  // y(k−1) − C x̂(k−1)
    State next;
    Ar::product(next, model.A(), xhat);
    Ar::add(next, bu_prev);
    Ar::add_product(next, model.F(), innovation);
    xhat = next;
  }
  y_prev = y_now;
}

/// The decoder's prediction A x̃(k−1) (every copy: encoder and neighbours).
template <class Ar, class StateMatrix, class State>
QCDOS_ALWAYS_INLINE void predict(const StateMatrix& A, const State& xtilde, State& prediction) noexcept {
  Ar::product(prediction, A, xtilde);
}

/// Encoder: z(k) = Q_R((x̂(k) − A x̃(k−1)) / θ(k−1)), given the prediction
/// A x̃(k−1). Returns the arithmetic's overflow flag(s).
template <class Ar, class State, class Theta, class Quantizer, class Indices>
QCDOS_ALWAYS_INLINE auto encode(const State& xhat, const State& prediction, const Theta& theta_prev,
                                const Quantizer& q, Indices& z) noexcept {
  State chi;
  Ar::difference_over(chi, xhat, prediction, theta_prev);
  return Ar::quantize(q, chi, z);
}

/// Decoder after a successful instant: x̃(k) = A x̃(k−1) + θ(k−1)·2σ·z(k),
/// given the prediction A x̃(k−1) and step = θ(k−1)·2σ. (After a jammed
/// instant x̃(k) is the prediction itself.)
template <class Ar, class State, class Step, class Indices>
QCDOS_ALWAYS_INLINE void decode(const State& prediction, const Step& step, const Indices& z, State& xtilde) noexcept {
  for (Eigen::Index c = 0; c < Ar::size(xtilde); ++c)
    Ar::at(xtilde, c) = Ar::at(prediction, c) + step * Ar::template index_value<Step>(z, c);
}

/// Encoder and the sender's own decoder for a caller that knows the outcome of
/// instant k when it encodes (global DoS): z(k), then x̃(k). Returns the
/// overflow flag(s).
template <class Ar, bool Success, class StateMatrix, class State, class Theta, class Quantizer, class Indices>
QCDOS_ALWAYS_INLINE auto encode_and_decode(const StateMatrix& A, const State& xhat, const Theta& theta_prev,
                                           const Theta& step, const Quantizer& q, State& xtilde,
                                           Indices& z) noexcept {
  State prediction;
  predict<Ar>(A, xtilde, prediction);
  const auto overflow = encode<Ar>(xhat, prediction, theta_prev, q, z);
  if constexpr (Success) decode<Ar>(prediction, step, z, xtilde);
  else xtilde = prediction;
  return overflow;
}

/// One link of the control sum: coupling += a_ij (x̃_j − x̃_i). Callers add
/// the links in slot order (ascending j) to a coupling that starts at zero.
template <class State, class Weight, class Xj, class Xi>
QCDOS_ALWAYS_INLINE void couple(State& coupling, const Weight& a_ij, const Xj& xtilde_j, const Xi& xtilde_i) noexcept {
  coupling += weighted(a_ij, xtilde_j - xtilde_i);
}

/// Control after a successful instant: u(k) = K · coupling (zero when jammed).
template <class Ar, class Gain, class State, class Input>
QCDOS_ALWAYS_INLINE void control(const Gain& K, const State& coupling, Input& u) noexcept {
  Ar::product(u, K, coupling);
}

}  // namespace equations
}  // namespace qcdos
