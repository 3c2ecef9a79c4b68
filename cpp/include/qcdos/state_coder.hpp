// Encoder and decoder of one state stream, eqs. (eq estimator) and (Q_i).
//
// Decoder (every copy, at the sender and at each neighbour):
//   success: x̃(k) = A x̃(k−1) + θ(k−1)·2σ·z(k)
//   jammed:  x̃(k) = A x̃(k−1)
// Encoder = decoder + quantization: z(k) = index of Q_R((x̂(k) − A x̃(k−1))/θ(k−1)).
//
// Bit-identical copies are the whole point: encoder and decoders run this one
// piece of code on the same inputs, so their x̃ agree to the last bit (given the
// same compiler flags; see docs/reliability.md on -ffp-contract=off).
#pragma once

#include <cstdint>

#include <Eigen/Core>

#include "qcdos/uniform_quantizer.hpp"

namespace qcdos {

template <class Scalar, int StateSize>
class StateDecoder {
 public:
  using State = Eigen::Matrix<Scalar, StateSize, 1>;
  using StateMatrix = Eigen::Matrix<Scalar, StateSize, StateSize>;
  using Indices = Eigen::Matrix<std::int32_t, StateSize, 1>;

  void resize(Eigen::Index n) { xtilde_.setZero(n); }
  void reset() noexcept { xtilde_.setZero(); }

  /// Successful instant: `step` is θ(k−1)·2σ (computed once per instant by the caller).
  void update(const StateMatrix& A, Scalar step, const Indices& z) noexcept {
    State next = A * xtilde_;
    for (Eigen::Index c = 0; c < next.size(); ++c) next(c) += step * Scalar(z(c));
    xtilde_ = next;
  }

  /// Jammed instant: open-loop prediction.
  void predict(const StateMatrix& A) noexcept {
    State next = A * xtilde_;
    xtilde_ = next;
  }

  const State& value() const noexcept { return xtilde_; }

 private:
  State xtilde_;
};

template <class Scalar, int StateSize>
class StateEncoder {
 public:
  using Decoder = StateDecoder<Scalar, StateSize>;
  using State = typename Decoder::State;
  using StateMatrix = typename Decoder::StateMatrix;
  using Indices = typename Decoder::Indices;

  void resize(Eigen::Index n) {
    decoder_.resize(n);
    z_.setZero(n);
  }
  void reset() noexcept {
    decoder_.reset();
    z_.setZero();
  }

  /// Computes z(k) from x̂(k), x̃(k−1) and θ(k−1). Returns true on overflow.
  bool encode(const StateMatrix& A, const State& xhat, Scalar theta_prev,
              const UniformQuantizer<Scalar>& quantizer) noexcept {
    State innovation = xhat;
    innovation.noalias() -= A * decoder_.value();
    innovation /= theta_prev;
    return quantizer.index(innovation, z_);
  }

  /// The encoder's own copy of the decoder, advanced with the same rule.
  void update(const StateMatrix& A, Scalar step) noexcept { decoder_.update(A, step, z_); }
  void predict(const StateMatrix& A) noexcept { decoder_.predict(A); }

  const Indices& indices() const noexcept { return z_; }
  const State& value() const noexcept { return decoder_.value(); }

 private:
  Decoder decoder_;
  Indices z_;
};

}  // namespace qcdos
