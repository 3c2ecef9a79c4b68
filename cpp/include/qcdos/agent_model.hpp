// The configuration every agent of a network shares: plant matrices, gains,
// quantizer and zoom factors. On a microcontroller it is a `const` object in
// flash; in a simulation one copy serves all N agents. Its members are
// private: configure() is the only writer, so the derived values it caches
// (2σ, θ's clamp) always match the parameters.
#pragma once

#include <cmath>
#include <cstdint>

#include <Eigen/Core>

#include "qcdos/dimensions.hpp"
#include "qcdos/observer.hpp"
#include "qcdos/status.hpp"
#include "qcdos/uniform_quantizer.hpp"
#include "qcdos/zoom_parameter.hpp"

namespace qcdos {

template <class Scalar, int StateSize, int InputSize, int OutputSize>
class AgentModel {
 public:
  using Dims = Dimensions<Scalar, StateSize, InputSize, OutputSize>;
  using StateMatrix = typename Dims::StateMatrix;
  using InputMatrix = typename Dims::InputMatrix;
  using OutputMatrix = typename Dims::OutputMatrix;
  using ObserverGain = typename Dims::ObserverGain;
  using FeedbackGain = typename Dims::FeedbackGain;

  Eigen::Index state_size() const noexcept { return A_.rows(); }
  Eigen::Index input_size() const noexcept { return B_.cols(); }
  Eigen::Index output_size() const noexcept { return C_.rows(); }

  /// Validates and stores everything; on error the model is unchanged.
  /// With `kind == measured_state`, F is ignored and C must be the identity.
  /// The only way to change a model: the values derived from the parameters
  /// (2σ, θ's upper clamp, the quantizer's range) are computed here, so they
  /// cannot fall out of step with them.
  Status configure(const StateMatrix& A, const InputMatrix& B, const OutputMatrix& C, const ObserverGain& F,
                   const FeedbackGain& K, ObserverKind kind, Scalar gamma1, Scalar gamma2, Scalar theta0,
                   Scalar sigma, std::int32_t R) {
    const Eigen::Index n = A.rows();
    if (A.cols() != n || B.rows() != n || C.cols() != n || F.rows() != n || F.cols() != C.rows() ||
        K.rows() != B.cols() || K.cols() != n)
      return Status::dimension_mismatch;
    if (!A.allFinite() || !B.allFinite() || !C.allFinite() || !F.allFinite() || !K.allFinite())
      return Status::non_finite;
    if (kind == ObserverKind::measured_state) {
      if (C.rows() != n) return Status::dimension_mismatch;
      if (!C.isIdentity(Scalar(0))) return Status::invalid_argument;
    }
    UniformQuantizer<Scalar> q;
    Status s = q.configure(R, sigma);
    if (s != Status::ok) return s;
    ZoomParameter<Scalar> z;
    // θ's upper clamp keeps θ·2σ·z finite for |z| ≤ R (after a long DoS the
    // decoders would otherwise compute Inf·0 = NaN for a zero index).
    s = z.configure(theta0, gamma1, gamma2, ZoomParameter<Scalar>::upper_clamp_for(R, sigma));
    if (s != Status::ok) return s;
    A_ = A;
    B_ = B;
    C_ = C;
    F_ = F;
    K_ = K;
    observer_kind_ = kind;
    quantizer_ = q;
    zoom_ = z;
    two_sigma_ = Scalar(2) * sigma;
    configured_ = true;
    return Status::ok;
  }

  /// True after a successful configure(): until then the fixed-size matrices
  /// hold indeterminate values, and Agent::configure refuses the model.
  bool configured() const noexcept { return configured_; }
  const StateMatrix& A() const noexcept { return A_; }
  const InputMatrix& B() const noexcept { return B_; }
  const OutputMatrix& C() const noexcept { return C_; }
  /// Zero for ObserverKind::measured_state (configure ignores F then).
  const ObserverGain& F() const noexcept { return F_; }
  const FeedbackGain& K() const noexcept { return K_; }
  ObserverKind observer_kind() const noexcept { return observer_kind_; }
  const UniformQuantizer<Scalar>& quantizer() const noexcept { return quantizer_; }
  /// The configured θ0, γ1, γ2 and θ's clamp (agents copy it).
  const ZoomParameter<Scalar>& zoom() const noexcept { return zoom_; }
  /// 2σ: the decoder step is θ(k−1)·2σ.
  Scalar two_sigma() const noexcept { return two_sigma_; }

 private:
  StateMatrix A_;
  InputMatrix B_;
  OutputMatrix C_;
  ObserverGain F_;  ///< zero for ObserverKind::measured_state
  FeedbackGain K_;
  ObserverKind observer_kind_ = ObserverKind::luenberger;
  // Beside the one-byte observer_kind_, in its padding: sizeof is what it was
  // when these were public, which the C API's fixed storage relies on.
  bool configured_ = false;
  UniformQuantizer<Scalar> quantizer_;
  ZoomParameter<Scalar> zoom_;
  Scalar two_sigma_ = Scalar(2);
};

}  // namespace qcdos
