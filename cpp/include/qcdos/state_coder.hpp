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

#include "qcdos/status.hpp"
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
    update_from_prediction(next, step, z);
  }

  /// x̃(k) = prediction + step·z, with prediction = A x̃(k−1) already computed.
  void update_from_prediction(const State& prediction, Scalar step, const Indices& z) noexcept {
    for (Eigen::Index c = 0; c < xtilde_.size(); ++c) xtilde_(c) = prediction(c) + step * Scalar(z(c));
  }

  void set(const State& value) noexcept { xtilde_ = value; }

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
    prediction_.setZero(n);
    prediction_fresh_ = false;
  }
  void reset() noexcept {
    decoder_.reset();
    z_.setZero();
    prediction_.setZero();
    prediction_fresh_ = false;
  }

  /// Computes z(k) from x̂(k), x̃(k−1) and θ(k−1). Returns true on overflow.
  /// Forced inline: one call site in the firmware (Agent::prepare).
  QCDOS_ALWAYS_INLINE bool encode(const StateMatrix& A, const State& xhat, Scalar theta_prev,
              const UniformQuantizer<Scalar>& quantizer) noexcept {
    prediction_.noalias() = A * decoder_.value();  // A x̃(k−1): reused by update/predict below
    prediction_fresh_ = true;
    State innovation = xhat - prediction_;
    innovation /= theta_prev;
    return quantizer.index(innovation, z_);
  }

  /// encode() immediately followed by update(A, step) if `success`, else by
  /// predict(A): for a caller that knows the outcome of instant k before it
  /// encodes (the shared-mode simulator, where the DoS is global and known).
  /// The same operations in the same order, so the same bits, without keeping
  /// the prediction A x̃(k−1) between two calls.
  QCDOS_ALWAYS_INLINE bool encode_and_close(const StateMatrix& A, const State& xhat, Scalar theta_prev,
                                            const UniformQuantizer<Scalar>& quantizer, bool success,
                                            Scalar step) noexcept {
    State prediction;
    prediction.noalias() = A * decoder_.value();
    State innovation = xhat - prediction;
    innovation /= theta_prev;
    const bool overflow = quantizer.index(innovation, z_);
    if (success) decoder_.update_from_prediction(prediction, step, z_);
    else decoder_.set(prediction);
    prediction_fresh_ = false;
    return overflow;
  }

  /// The encoder's own copy of the decoder, advanced with the same rule. After
  /// encode() the product A x̃(k−1) is already known; it is the same value the
  /// decoders compute (same operands, same operations), so reusing it keeps
  /// every copy bit-identical and saves a matrix-vector product per instant.
  void update(const StateMatrix& A, Scalar step) noexcept {
    if (!prediction_fresh_) {
      decoder_.update(A, step, z_);
      return;
    }
    decoder_.update_from_prediction(prediction_, step, z_);
    prediction_fresh_ = false;
  }
  void predict(const StateMatrix& A) noexcept {
    if (!prediction_fresh_) {
      decoder_.predict(A);
      return;
    }
    decoder_.set(prediction_);
    prediction_fresh_ = false;
  }

  const Indices& indices() const noexcept { return z_; }
  const State& value() const noexcept { return decoder_.value(); }

 private:
  Decoder decoder_;
  Indices z_;
  State prediction_;  ///< A x̃(k−1) from the last encode()
  bool prediction_fresh_ = false;
};

}  // namespace qcdos
