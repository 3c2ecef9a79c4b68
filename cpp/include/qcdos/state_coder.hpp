// Encoder and decoder of one state stream, eqs. (eq estimator) and (Q_i).
//
// Decoder (every copy, at the sender and at each neighbour):
//   success: x̃(k) = A x̃(k−1) + θ(k−1)·2σ·z(k)
//   jammed:  x̃(k) = A x̃(k−1)
// Encoder = decoder + quantization: z(k) = index of Q_R((x̂(k) − A x̃(k−1))/θ(k−1)).
//
// Bit-identical copies are the whole point: encoder and decoders run the one
// piece of code in agent_equations.hpp on the same inputs, so their x̃ agree to the last bit (given the
// same compiler flags; see docs/reliability.md on -ffp-contract=off).
#pragma once

#include <cstdint>

#include <Eigen/Core>

#include "qcdos/agent_equations.hpp"
#include "qcdos/dimensions.hpp"
#include "qcdos/status.hpp"
#include "qcdos/uniform_quantizer.hpp"

namespace qcdos {

template <class Scalar, int StateSize>
class StateDecoder {
 public:
  using State = typename Dimensions<Scalar, StateSize, 1, 1>::State;
  using StateMatrix = typename Dimensions<Scalar, StateSize, 1, 1>::StateMatrix;
  using Indices = typename Dimensions<Scalar, StateSize, 1, 1>::Indices;

  void resize(Eigen::Index n) { xtilde_.setZero(n); }
  void reset() noexcept { xtilde_.setZero(); }

  /// Successful instant: `step` is θ(k−1)·2σ (computed once per instant by the caller).
  void update(const StateMatrix& A, Scalar step, const Indices& z) noexcept {
    State prediction;
    equations::predict<EigenArithmetic>(A, xtilde_, prediction);
    update_from_prediction(prediction, step, z);
  }

  /// x̃(k) = prediction + step·z, with prediction = A x̃(k−1) already computed.
  void update_from_prediction(const State& prediction, Scalar step, const Indices& z) noexcept {
    equations::decode<EigenArithmetic>(prediction, step, z, xtilde_);
  }

  /// Jammed instant: open-loop prediction x̃(k) = A x̃(k−1).
  void predict(const StateMatrix& A) noexcept {
    State prediction;
    equations::predict<EigenArithmetic>(A, xtilde_, prediction);
    xtilde_ = prediction;
  }
  /// x̃(k) = prediction (a jammed instant whose prediction is already computed).
  void set(const State& prediction) noexcept { xtilde_ = prediction; }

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
    equations::predict<EigenArithmetic>(A, decoder_.value(), prediction_);  // reused by update/predict below
    prediction_fresh_ = true;
    return equations::encode<EigenArithmetic>(xhat, prediction_, theta_prev, quantizer, z_);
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
