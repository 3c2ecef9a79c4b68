// Host-side plant model x(k) = A x(k−1) + B u(k−1), y(k) = C x(k) (eq. (system)).
#pragma once

#include <Eigen/Core>

#include "qcdos/status.hpp"

namespace qcdos {

template <class Scalar, int StateSize, int InputSize, int OutputSize>
class LinearPlant {
 public:
  using StateMatrix = Eigen::Matrix<Scalar, StateSize, StateSize>;
  using InputMatrix = Eigen::Matrix<Scalar, StateSize, InputSize>;
  using OutputMatrix = Eigen::Matrix<Scalar, OutputSize, StateSize>;
  using State = Eigen::Matrix<Scalar, StateSize, 1>;
  using Input = Eigen::Matrix<Scalar, InputSize, 1>;
  using Output = Eigen::Matrix<Scalar, OutputSize, 1>;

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
  void step(const Eigen::MatrixBase<InputDerived>& u_prev) noexcept {
    State next = A_ * x_;
    next.noalias() += B_ * u_prev;
    x_ = next;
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
