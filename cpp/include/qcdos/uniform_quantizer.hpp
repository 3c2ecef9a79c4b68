// The paper's finite-level uniform quantizer q_R (eq. (quantizer)).
//
//   q_R(χ) = 0            for |χ| < σ
//          = 2σm          for (2m−1)σ ≤ χ < (2m+1)σ, m = 1..R
//          = 2Rσ          for χ ≥ (2R+1)σ
//          = −q_R(−χ)     for χ ≤ −σ
//
// The firmware works with the integer index z = q_R(χ)/(2σ) ∈ [−R, R]: that is
// what goes on the wire. Overflow (the paper's "saturation") means |χ| > (2R+1)σ.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <type_traits>
#include <utility>

#include <Eigen/Core>

#include "qcdos/status.hpp"

// Two double components at once with SSE2 (every x86-64 host has it): the same
// IEEE operations lane by lane as the scalar index() below, so the indices are
// identical (tested against it in cpp/tests/test_quantizer.cpp); it halves the
// quantizer's share of the simulator's per-agent work. Other targets (the
// Cortex-M4F build) use the scalar code. Define QCDOS_NO_SIMD to force it.
#if defined(__SSE2__) && !defined(QCDOS_NO_SIMD)
#include <emmintrin.h>
#define QCDOS_QUANTIZER_SSE2 1
#else
#define QCDOS_QUANTIZER_SSE2 0
#endif

namespace qcdos {

/// Largest supported R: indices are int32 and thresholds (2m±1)σ must be
/// exactly representable multiples in float (24-bit significand).
inline constexpr std::int32_t kMaxQuantizerR = (1 << 23) - 1;

/// Bits needed for one index: ceil(log2(2R+1)), for R in [1, kMaxQuantizerR];
/// 0 for any other R (no quantizer accepts it; callers check R first).
constexpr int index_bits(std::int32_t R) noexcept {
  if (R < 1 || R > kMaxQuantizerR) return 0;  // also keeps the shift below 32 and the loop finite
  const std::uint32_t levels = 2u * static_cast<std::uint32_t>(R) + 1u;
  int bits = 0;
  while ((std::uint32_t{1} << bits) < levels) ++bits;
  return bits;
}

template <class Scalar>
class UniformQuantizer {
  static_assert(std::numeric_limits<Scalar>::is_iec559, "Scalar must be an IEEE floating-point type");

 public:
  /// Sets (R, σ). Returns invalid_argument (and keeps the old values) unless
  /// 1 ≤ R ≤ kMaxQuantizerR and σ is finite and a normal positive number: a
  /// subnormal σ has lost precision already, and FPUs in flush-to-zero or
  /// denormals-are-zero mode (set by some fast-math libraries, optional on
  /// microcontrollers) would divide by zero with it.
  Status configure(std::int32_t R, Scalar sigma) noexcept {
    if (R < 1 || R > kMaxQuantizerR) return Status::invalid_argument;
    if (!(sigma >= std::numeric_limits<Scalar>::min()) || !std::isfinite(sigma)) return Status::invalid_argument;
    // (2R+1)σ must itself be finite, or the overflow test is meaningless.
    if (!std::isfinite(Scalar(2 * R + 1) * sigma)) return Status::invalid_argument;
    R_ = R;
    sigma_ = sigma;
    range_ = Scalar(2 * R + 1) * sigma;
    return Status::ok;
  }

  std::int32_t R() const noexcept { return R_; }
  Scalar sigma() const noexcept { return sigma_; }
  std::int32_t levels() const noexcept { return 2 * R_ + 1; }
  int bits() const noexcept { return index_bits(R_); }
  /// The unsaturated range (2R+1)σ.
  Scalar range() const noexcept { return range_; }

  /// Index of q_R(χ); sets `overflow` when |χ| > (2R+1)σ or χ is NaN.
  /// NaN and ±Inf saturate to ±R following the sign bit: no float-to-int cast
  /// ever sees a value outside [0, R].
  std::int32_t index(Scalar chi, bool& overflow) const noexcept {
    const bool negative = std::signbit(chi);
    const Scalar magnitude = std::fabs(chi);
    std::int32_t m;
    if (!(magnitude < range_)) {
      m = R_;  // |χ| ≥ (2R+1)σ, ±Inf, NaN
      overflow = !(magnitude <= range_);  // |χ| = (2R+1)σ is the last level, not an overflow; NaN overflows
    } else {
      overflow = false;  // decided here so the common path makes one comparison
      // Candidate from the closed form m = floor((|χ|/σ + 1)/2) (t < R + 1 ≤ 2^23,
      // so the cast is safe), then one correction against the thresholds
      // (2m−1)σ and (2m+1)σ computed exactly as the definition writes them, so
      // that boundary values land in the paper's half-open intervals despite
      // the rounding of |χ|/σ. The rounding moves t by far less than 1/2, so the
      // candidate is off by at most one and a single step in either direction
      // suffices; |χ| < σ comes out as 0 the same way.
      if constexpr (std::is_same<Scalar, double>::value) {
        // double: a candidate that is never too high, so only the upper
        // threshold has to be tested (this runs for every state component of
        // every agent at every instant). t is scaled by (1 − 2^−40): with
        // unit roundoff u = 2^−53, the four roundings (|χ|/σ, +1, ×½(1 − 2^−40),
        // and (2m+1)σ itself; the exact product is representable when it is
        // subnormal) move t by a factor within (1 ± u)^4, so for the exact
        // answer m* ∈ [0, R]: |χ| < (2m*+1)σ(1+u) gives t < (m*+1)(1+u)^4(1 − 2^−40)
        // < m* + 1, and |χ| ≥ (2m*−1)σ(1−u) gives t ≥ m*(1−u)^4(1 − 2^−40)
        // > m* − 1 as m* ≤ 2^23. The candidate floor(t) is m* − 1 or m* (t < R + 1 ≤
        // 2^23: the cast is safe), and one test against (2m+1)σ, computed as the
        // definition writes it, decides; the result is exactly the two-sided one
        // below. (float's u = 2^−24 leaves no room for such a margin at R ~ 2^23.)
        constexpr Scalar kHalfBelow = 0.5 * (1.0 - 0x1p-40);  // exact in double
        const Scalar t = (magnitude / sigma_ + Scalar(1)) * kHalfBelow;
        m = static_cast<std::int32_t>(t);
        m += static_cast<std::int32_t>(magnitude >= Scalar(2 * m + 1) * sigma_);
      } else {
        const Scalar t = (magnitude / sigma_ + Scalar(1)) / Scalar(2);
        m = static_cast<std::int32_t>(t);
        // No range checks are needed around the correction (this is the hot path:
        // every component of every agent at every instant): for m = 0 the lower
        // threshold −σ is below any |χ| ≥ 0; a candidate of R + 1 (t rounded up
        // to R + 1) has lower threshold (2R+1)σ = range() > |χ| and steps down;
        // for m = R the upper threshold (2R+1)σ = range() > |χ| never steps up.
        // The two tests exclude each other ((2m−1)σ ≤ (2m+1)σ after rounding
        // too), so adding both 0/1 terms is the if/else-if of the definition.
        m += static_cast<std::int32_t>(magnitude >= Scalar(2 * m + 1) * sigma_) -
             static_cast<std::int32_t>(magnitude < Scalar(2 * m - 1) * sigma_);
      }
    }
    return negative ? -m : m;
  }

  std::int32_t index(Scalar chi) const noexcept {
    bool overflow = false;
    return index(chi, overflow);
  }

  /// q_R value of an index: 2σz.
  Scalar value(std::int32_t z) const noexcept { return Scalar(2) * sigma_ * Scalar(z); }

  /// Vector version Q_R: writes the indices, returns true if any component overflowed.
  /// Forced inline: it runs once per agent and instant, and inlined into that
  /// loop its constants are loaded once instead of at every call.
  template <class InDerived, class OutDerived>
  QCDOS_ALWAYS_INLINE bool index(const Eigen::MatrixBase<InDerived>& chi, Eigen::MatrixBase<OutDerived>& z) const noexcept {
    constexpr int size = InDerived::SizeAtCompileTime;
#if QCDOS_QUANTIZER_SSE2
    if constexpr (size == 2 && std::is_same<Scalar, double>::value) {
      std::int32_t pair[2];
      const bool overflow = index_pair(chi.coeff(0), chi.coeff(1), pair);
      z.coeffRef(0) = pair[0];
      z.coeffRef(1) = pair[1];
      return overflow;
    } else
#endif
    if constexpr (size != Eigen::Dynamic && size <= 8) {
      // Fixed small sizes: fully unrolled (GCC does not peel this loop at -O2,
      // and it runs once per agent and instant).
      return index_unrolled(chi, z, std::make_integer_sequence<Eigen::Index, size>{});
    } else {
      bool any = false;
      for (Eigen::Index c = 0; c < chi.size(); ++c) {
        bool o = false;
        z(c) = index(chi(c), o);
        any = any || o;
      }
      return any;
    }
  }

#if QCDOS_QUANTIZER_SSE2
  /// Host SIMD form of index(Scalar, bool&) for double: two independent values,
  /// one per 64-bit lane of `chi`, whatever they stand for (two components of
  /// one agent, or one component of two agents). Writes the indices to the two
  /// low int32 lanes of `m` (lane l of chi → dword l) and returns the overflow
  /// flags as bits (bit l set: lane l overflowed).
  ///
  /// Every lane runs the scalar double path's operations in the same order:
  /// magnitude, candidate t = (|χ|/σ + 1)·½(1 − 2^−40) truncated, one test
  /// against (2m+1)σ, so the indices are identical (tested against it in
  /// cpp/tests/test_quantizer.cpp). Saturated lanes (|χ| ≥ (2R+1)σ, ±Inf,
  /// NaN) first have their magnitude replaced by the largest double below
  /// (2R+1)σ: that value lies in the last interval [(2R−1)σ, (2R+1)σ), so the
  /// same two steps give exactly R, as the scalar path's explicit branch does,
  /// and no lane converts an out-of-range value. (minpd returns its second
  /// operand when the first is NaN.)
  template <class Dummy = Scalar>
  QCDOS_ALWAYS_INLINE int index_lanes(__m128d chi, __m128i& m) const noexcept {
    return _mm_movemask_pd(index_lanes_mask(chi, m));
  }

  /// index_lanes() returning the overflow flags as a lane mask (all ones where
  /// the lane overflowed), for a caller that combines several before testing.
  template <class Dummy = Scalar>
  QCDOS_ALWAYS_INLINE __m128d index_lanes_mask(__m128d chi, __m128i& m) const noexcept {
    static_assert(std::is_same<Dummy, double>::value, "index_lanes is the double-precision path");
    constexpr double kHalfBelow = 0.5 * (1.0 - 0x1p-40);  // as in index()
    const __m128d magnitude = _mm_and_pd(chi, _mm_castsi128_pd(_mm_set1_epi64x(0x7fffffffffffffffLL)));
    const __m128d sigma = _mm_set1_pd(sigma_), range = _mm_set1_pd(range_);
    // range_ is positive and finite (configure): its bit pattern minus one is
    // the next double below it.
    const __m128d below_range = _mm_castsi128_pd(_mm_sub_epi64(_mm_castpd_si128(range), _mm_set1_epi64x(1)));
    const __m128d clamped = _mm_min_pd(magnitude, below_range);
    const __m128d t = _mm_mul_pd(_mm_add_pd(_mm_div_pd(clamped, sigma), _mm_set1_pd(1.0)), _mm_set1_pd(kHalfBelow));
    m = _mm_cvttpd_epi32(t);  // int32 lanes 0, 1 (t < R + 1 ≤ 2^23)
    const __m128i odd = _mm_add_epi32(_mm_add_epi32(m, m), _mm_set1_epi32(1));
    const __m128d upper = _mm_mul_pd(_mm_cvtepi32_pd(odd), sigma);  // (2m+1)σ, as Scalar(2m+1)·σ
    // 64-bit lane masks to the int32 layout of m: dwords 0 and 2 → 0 and 1.
    const __m128i step_up = _mm_shuffle_epi32(_mm_castpd_si128(_mm_cmple_pd(upper, clamped)), _MM_SHUFFLE(3, 3, 2, 0));
    m = _mm_sub_epi32(m, step_up);  // mask −1: m + 1
    // Sign bit of each lane (its high dword) → 0 or −1; (m ^ s) − s negates where set.
    const __m128i sign = _mm_srai_epi32(_mm_shuffle_epi32(_mm_castpd_si128(chi), _MM_SHUFFLE(3, 3, 3, 1)), 31);
    m = _mm_sub_epi32(_mm_xor_si128(m, sign), sign);
    // Overflow: !(|χ| ≤ (2R+1)σ), NaN included.
    return _mm_cmpnle_pd(magnitude, range);
  }
#endif

 private:
#if QCDOS_QUANTIZER_SSE2
  template <class Dummy = Scalar>  // a template: explicit instantiations for float must not instantiate it
  QCDOS_ALWAYS_INLINE bool index_pair(double c0, double c1, std::int32_t* z) const noexcept {
    __m128i m;
    const int overflow = index_lanes(_mm_set_pd(c1, c0), m);  // lane 0 = component 0
    _mm_storel_epi64(reinterpret_cast<__m128i*>(z), m);  // both indices, one store
    return overflow != 0;
  }
#endif

  template <class InDerived, class OutDerived, Eigen::Index... C>
  bool index_unrolled(const Eigen::MatrixBase<InDerived>& chi, Eigen::MatrixBase<OutDerived>& z,
                      std::integer_sequence<Eigen::Index, C...>) const noexcept {
    bool any = false;
    bool o = false;
    ((z(C) = index(chi(C), o), any = any || o), ...);  // components in order 0, 1, …
    return any;
  }

  std::int32_t R_ = 1;
  Scalar sigma_ = Scalar(1);
  Scalar range_ = Scalar(3);  ///< (2R+1)σ, cached: compared on every index()
};

}  // namespace qcdos
