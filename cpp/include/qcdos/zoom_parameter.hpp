// The zooming scale θ(k) of eq. (eq h): θ(k) = γ1 θ(k−1) after a successful
// instant (zoom in), γ2 θ(k−1) after a jammed one (zoom out).
//
// Guards: θ divides the quantizer input, so it must never reach 0, a subnormal
// or Inf in the chosen Scalar. It is clamped to [min_normal, upper], where
// upper is 1/min_normal unless the caller gives a smaller one (AgentModel
// does: the decoders multiply θ·2σ by indices up to R, which must stay finite,
// or a zero index makes Inf·0 = NaN); the clamp is deterministic, so every
// agent's copy of θ stays identical, and a sticky flag records that a guard
// engaged (the theory no longer applies then).
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>

#include "qcdos/status.hpp"

namespace qcdos {

template <class Scalar>
class ZoomParameter {
 public:
  static constexpr Scalar min_theta() noexcept { return std::numeric_limits<Scalar>::min(); }
  static constexpr Scalar max_theta() noexcept { return Scalar(1) / std::numeric_limits<Scalar>::min(); }

  /// The upper clamp for a quantizer with range R and step σ: the largest θ
  /// for which θ·2σ·z stays finite for every |z| ≤ R (with a factor 2 to spare),
  /// at most max_theta(). Computed as max / (2R+1) / (2σ), which cannot overflow.
  /// 2R+1 is formed in 64-bit integers (in int32 it overflows for R > 2^30 − 1,
  /// undefined behaviour, before any quantizer check could refuse such an R).
  static Scalar upper_clamp_for(std::int32_t R, Scalar sigma) noexcept {
    const Scalar levels = static_cast<Scalar>(2 * static_cast<std::int64_t>(R) + 1);
    const Scalar bound = std::numeric_limits<Scalar>::max() / levels / (Scalar(2) * sigma);
    return bound < max_theta() ? bound : max_theta();
  }

  /// Requires θ0 in [min_theta(), upper], upper in [min_theta(), max_theta()],
  /// 0 < γ1 < 1 and γ2 > 0 (all finite). On error nothing changes.
  Status configure(Scalar theta0, Scalar gamma1, Scalar gamma2, Scalar upper = max_theta()) noexcept {
    if (!std::isfinite(theta0) || !std::isfinite(gamma1) || !std::isfinite(gamma2) || !std::isfinite(upper))
      return Status::non_finite;
    if (!(upper >= min_theta() && upper <= max_theta())) return Status::invalid_argument;
    if (!(theta0 >= min_theta() && theta0 <= upper)) return Status::invalid_argument;
    if (!(gamma1 > Scalar(0) && gamma1 < Scalar(1))) return Status::invalid_argument;
    if (!(gamma2 > Scalar(0))) return Status::invalid_argument;
    theta0_ = theta0;
    gamma1_ = gamma1;
    gamma2_ = gamma2;
    upper_ = upper;
    reset();
    return Status::ok;
  }

  void reset() noexcept {
    theta_ = theta0_;
    guard_engaged_ = false;
    successes_ = 0;
  }

  /// Advances θ after instant k. Returns zoom_guard when a clamp engaged.
  Status update(bool success) noexcept {
    if (success) ++successes_;
    return advance(theta_, guard_engaged_, success);
  }

  /// The one θ update of the scheme, on any (θ, guard flag) pair with this
  /// object's γ1, γ2 and clamp: update() applies it to the object's own θ, and
  /// an agent applies it to its copies of its neighbours' θ, so that a copy and
  /// the scale it mirrors compute the same bits by construction.
  Status advance(Scalar& theta, bool& guard, bool success) const noexcept {
    Scalar next = theta * (success ? gamma1_ : gamma2_);
    bool clamped = false;
    if (!(next >= min_theta())) {  // also catches NaN (cannot happen with valid γ)
      next = min_theta();
      clamped = true;
    } else if (next > upper_) {
      next = upper_;
      clamped = true;
    }
    theta = next;
    guard = guard || clamped;
    return clamped ? Status::zoom_guard : Status::ok;
  }

  /// Adoption (docs/recovery.md, finish step 5): θ := a larger scale heard from a
  /// neighbour (the caller checks that it is larger and within the clamp); the
  /// guard flag is or-ed with that scale's.
  void adopt(Scalar theta, bool guard) noexcept {
    theta_ = theta;
    guard_engaged_ = guard_engaged_ || guard;
  }

  Scalar theta() const noexcept { return theta_; }
  Scalar theta0() const noexcept { return theta0_; }
  Scalar gamma1() const noexcept { return gamma1_; }
  Scalar gamma2() const noexcept { return gamma2_; }
  /// The upper clamp of θ (configure's `upper`).
  Scalar upper_clamp() const noexcept { return upper_; }
  bool guard_engaged() const noexcept { return guard_engaged_; }
  /// Number of successful instants so far. Its low byte (sync_byte) was the
  /// first packet format's sync field; the current format carries the epoch and
  /// the last success's age instead (docs/recovery.md). Kept for callers that
  /// log it.
  std::uint32_t successes() const noexcept { return successes_; }
  std::uint8_t sync_byte() const noexcept { return static_cast<std::uint8_t>(successes_ & 0xFFu); }

 private:
  Scalar theta0_ = Scalar(1);
  Scalar gamma1_ = Scalar(0.5);
  Scalar gamma2_ = Scalar(2);
  Scalar theta_ = Scalar(1);
  Scalar upper_ = max_theta();
  bool guard_engaged_ = false;
  std::uint32_t successes_ = 0;
};

}  // namespace qcdos
