// The configuration every agent of a network shares: plant matrices, gains,
// quantizer and zoom factors. On a microcontroller it is a `const` object in
// flash; in a simulation one copy serves all N agents.
#pragma once

#include <cmath>
#include <cstdint>

#include <Eigen/Core>

#include "qcdos/observer.hpp"
#include "qcdos/status.hpp"
#include "qcdos/uniform_quantizer.hpp"
#include "qcdos/zoom_parameter.hpp"

namespace qcdos {

template <class Scalar, int StateSize, int InputSize, int OutputSize>
struct AgentModel {
  using StateMatrix = Eigen::Matrix<Scalar, StateSize, StateSize>;
  using InputMatrix = Eigen::Matrix<Scalar, StateSize, InputSize>;
  using OutputMatrix = Eigen::Matrix<Scalar, OutputSize, StateSize>;
  using ObserverGain = Eigen::Matrix<Scalar, StateSize, OutputSize>;
  using FeedbackGain = Eigen::Matrix<Scalar, InputSize, StateSize>;

  StateMatrix A;
  InputMatrix B;
  OutputMatrix C;
  ObserverGain F;  ///< unused (zero) for ObserverKind::measured_state
  FeedbackGain K;
  ObserverKind observer_kind = ObserverKind::luenberger;
  /// Set by a successful configure(): until then the fixed-size matrices hold
  /// indeterminate values, and Agent::configure refuses the model. (Beside the
  /// one-byte observer_kind, in its padding: sizeof is unchanged, which the C
  /// API's fixed storage relies on.)
  bool configured = false;
  UniformQuantizer<Scalar> quantizer;
  ZoomParameter<Scalar> zoom;  ///< the configured θ0, γ1, γ2 (agents copy it)
  Scalar two_sigma = Scalar(2);  ///< 2σ, cached: the decoder step is θ(k−1)·2σ

  Eigen::Index state_size() const noexcept { return A.rows(); }
  Eigen::Index input_size() const noexcept { return B.cols(); }
  Eigen::Index output_size() const noexcept { return C.rows(); }

  /// Validates and stores everything; on error the model is unchanged.
  /// With `kind == measured_state`, F is ignored and C must be the identity.
  Status configure(const StateMatrix& A_, const InputMatrix& B_, const OutputMatrix& C_, const ObserverGain& F_,
                   const FeedbackGain& K_, ObserverKind kind, Scalar gamma1, Scalar gamma2, Scalar theta0,
                   Scalar sigma, std::int32_t R) {
    const Eigen::Index n = A_.rows();
    if (A_.cols() != n || B_.rows() != n || C_.cols() != n || F_.rows() != n || F_.cols() != C_.rows() ||
        K_.rows() != B_.cols() || K_.cols() != n)
      return Status::dimension_mismatch;
    if (!A_.allFinite() || !B_.allFinite() || !C_.allFinite() || !F_.allFinite() || !K_.allFinite())
      return Status::non_finite;
    if (kind == ObserverKind::measured_state) {
      if (C_.rows() != n) return Status::dimension_mismatch;
      if (!C_.isIdentity(Scalar(0))) return Status::invalid_argument;
    }
    UniformQuantizer<Scalar> q;
    Status s = q.configure(R, sigma);
    if (s != Status::ok) return s;
    ZoomParameter<Scalar> z;
    // θ's upper clamp keeps θ·2σ·z finite for |z| ≤ R (after a long DoS the
    // decoders would otherwise compute Inf·0 = NaN for a zero index).
    s = z.configure(theta0, gamma1, gamma2, ZoomParameter<Scalar>::upper_clamp_for(R, sigma));
    if (s != Status::ok) return s;
    A = A_;
    B = B_;
    C = C_;
    F = F_;
    K = K_;
    observer_kind = kind;
    quantizer = q;
    zoom = z;
    two_sigma = Scalar(2) * sigma;
    configured = true;
    return Status::ok;
  }
};

}  // namespace qcdos
