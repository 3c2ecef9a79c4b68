// Host-side plant model x(k) = A x(k−1) + B u(k−1), y(k) = C x(k) (eq. (system)).
#pragma once

#include <Eigen/Core>

#include "qcdos/agent_equations.hpp"
#include "qcdos/dimensions.hpp"
#include "qcdos/status.hpp"

namespace qcdos {

template <class Scalar, int StateSize, int InputSize, int OutputSize>
class LinearPlant {
 public:
  using Dims = Dimensions<Scalar, StateSize, InputSize, OutputSize>;
  using StateMatrix = typename Dims::StateMatrix;
  using InputMatrix = typename Dims::InputMatrix;
  using OutputMatrix = typename Dims::OutputMatrix;
  using State = typename Dims::State;
  using Input = typename Dims::Input;
  using Output = typename Dims::Output;

  Status configure(const StateMatrix& A, const InputMatrix& B, const OutputMatrix& C, const State& x0) {
    if (A.rows() != A.cols() || B.rows() != A.rows() || C.cols() != A.rows() || x0.size() != A.rows())
      return Status::dimension_mismatch;
    if (!A.allFinite() || !B.allFinite() || !C.allFinite() || !x0.allFinite()) return Status::non_finite;
    A_ = A;
    B_ = B;
    C_ = C;
    x_ = x0;
    return Status::ok;
  }

  /// x(k) = A x(k−1) + B u(k−1).
  template <class InputDerived>
  QCDOS_ALWAYS_INLINE void step(const Eigen::MatrixBase<InputDerived>& u_prev) noexcept {
    equations::plant<EigenArithmetic>(A_, x_, B_ * u_prev);
  }

  const State& state() const noexcept { return x_; }
  Output output() const noexcept { return C_ * x_; }
  const StateMatrix& A() const noexcept { return A_; }

 private:
  StateMatrix A_;
  InputMatrix B_;
  OutputMatrix C_;
  State x_;
};

}  // namespace qcdos
