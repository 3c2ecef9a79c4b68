// The sizes of one agent, in one place: state n, input w, output v, and the
// Eigen types that follow from them (the paper's x ∈ R^n, u ∈ R^w, y ∈ R^v,
// A, B, C, F, K). AgentModel, Agent, Observer and LinearPlant take their
// vector and matrix types from here, so a size is spelled once per program:
//
//   using Dims = qcdos::Dimensions<float, 2, 2, 1>;
//   Dims::State x;  Dims::StateMatrix A;  …
//
// Any size may be qcdos::kDynamic (run-time size, heap-allocated: host only).
#pragma once

#include <cstdint>

#include <Eigen/Core>

namespace qcdos {

template <class Scalar_, int StateSize, int InputSize, int OutputSize>
struct Dimensions {
  using Scalar = Scalar_;
  static constexpr int state_size = StateSize;    ///< n (or Eigen::Dynamic)
  static constexpr int input_size = InputSize;    ///< w
  static constexpr int output_size = OutputSize;  ///< v
  /// Every size is known at compile time (no heap anywhere in the agent).
  static constexpr bool fixed = StateSize != Eigen::Dynamic && InputSize != Eigen::Dynamic && OutputSize != Eigen::Dynamic;

  using State = Eigen::Matrix<Scalar, StateSize, 1>;    ///< x, x̂, x̃
  using Input = Eigen::Matrix<Scalar, InputSize, 1>;    ///< u
  using Output = Eigen::Matrix<Scalar, OutputSize, 1>;  ///< y
  using Indices = Eigen::Matrix<std::int32_t, StateSize, 1>;  ///< z, the quantizer indices sent
  using StateMatrix = Eigen::Matrix<Scalar, StateSize, StateSize>;    ///< A
  using InputMatrix = Eigen::Matrix<Scalar, StateSize, InputSize>;    ///< B
  using OutputMatrix = Eigen::Matrix<Scalar, OutputSize, StateSize>;  ///< C
  using ObserverGain = Eigen::Matrix<Scalar, StateSize, OutputSize>;  ///< F
  using FeedbackGain = Eigen::Matrix<Scalar, InputSize, StateSize>;   ///< K
};

}  // namespace qcdos
