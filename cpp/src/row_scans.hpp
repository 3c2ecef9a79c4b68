// The SIMD passes of a run's summary over its recorded rows (summary.cpp):
// the resolution and finiteness flags of every row of x for a small network
// (n = 2, double), max |z|, the overflow count, the range of θ, and a row's
// disagreement. Each is exact — the same value as the scalar definition in
// summary.cpp / qcdos.batch.summarize — because it takes maxima and minima
// (order-free without NaN), keeps every sum in the definition's order, and
// leaves the cases where a NaN could make the order matter to the scalar code.
// The AVX2 copies (simd_dispatch.hpp) work on twice as many entries per
// instruction; the SSE2 ones run elsewhere and under QCDOS_SIMD=baseline.
#pragma once

#include <algorithm>
#include <cstdint>
#include <limits>
#include <type_traits>

#include "simd_dispatch.hpp"

#if QCDOS_QUANTIZER_SSE2
#include <emmintrin.h>
#endif
#if QCDOS_HOST_AVX2_CLONES
#include <immintrin.h>
#endif

namespace qcdos::host::detail {

/// What summarize_run reads of the rows' flags (instants = rows: every row kept).
struct RowScan {
  std::int64_t first_lost = -1, first_nonfinite = -1, last_resolved = -1;
  bool lost_last = false;
  void record(std::int64_t k, bool lost, bool nonfinite) noexcept {
    if (lost && first_lost < 0) first_lost = k;
    if (nonfinite && first_nonfinite < 0) first_nonfinite = k;
    if (!lost) last_resolved = k;
    lost_last = lost;
  }
};

#if QCDOS_QUANTIZER_SSE2
/// The flags of one row of N agents × 2 components (see row_scan_n2).
QCDOS_ALWAYS_INLINE void row_flags_n2(const double* row, std::int64_t N, bool& lost, bool& nonfinite) noexcept {
  const double scale = 64.0 * std::numeric_limits<double>::epsilon();
  const __m128d count = _mm_set1_pd(static_cast<double>(N)), sign = _mm_set1_pd(-0.0);
  __m128d top = _mm_loadu_pd(row), bottom = top, sum = top;
  __m128d unordered = _mm_cmpunord_pd(top, top);
  for (std::int64_t i = 1; i < N; ++i) {
    const __m128d v = _mm_loadu_pd(row + 2 * i);
    unordered = _mm_or_pd(unordered, _mm_cmpunord_pd(v, v));
    top = _mm_max_pd(v, top);  // exact when nothing is NaN
    bottom = _mm_min_pd(v, bottom);
    sum = _mm_add_pd(sum, v);  // x[0] + x[1] + ... per component, as np.cumsum
  }
  if (_mm_movemask_pd(unordered) != 0) {  // a NaN extreme: the magnitude is NaN
    lost = nonfinite = true;
    return;
  }
  const __m128d mean = _mm_div_pd(sum, count);
  const __m128d mags = _mm_max_pd(_mm_andnot_pd(sign, top), _mm_andnot_pd(sign, bottom));
  const __m128d d = _mm_sub_pd(top, mean), e = _mm_sub_pd(mean, bottom);
  const bool dev_nan = _mm_movemask_pd(_mm_or_pd(_mm_cmpunord_pd(d, d), _mm_cmpunord_pd(e, e))) != 0;
  const __m128d devs = _mm_max_pd(d, e);
  alignas(16) double m2[2], d2[2];
  _mm_store_pd(m2, mags);
  _mm_store_pd(d2, devs);
  const double mag = std::max(0.0, std::max(m2[0], m2[1])), dev = std::max(0.0, std::max(d2[0], d2[1]));
  const bool finite = mag < std::numeric_limits<double>::infinity();  // mag is not NaN here
  lost = (!dev_nan && dev <= scale * mag && mag > 0) || !finite;
  nonfinite = !finite;
}

inline void row_scan_n2_baseline(const double* x, std::int64_t rows, std::int64_t N, RowScan& scan) noexcept {
  for (std::int64_t k = 0; k < rows; ++k) {
    bool lost, nonfinite;
    row_flags_n2(x + k * N * 2, N, lost, nonfinite);
    scan.record(k, lost, nonfinite);
  }
}
#endif

#if QCDOS_HOST_AVX2_CLONES
/// Rows k and k + 1 side by side: the 128-bit half h of every register holds
/// row k + h, with the operations of row_flags_n2 lane by lane. The maxima over
/// the two components, which row_flags_n2 takes in scalars, are taken against
/// the half's other lane (the same value: a maximum of two numbers), and
/// every test is a lane mask, so a row costs no branch.
QCDOS_TARGET_AVX2 inline void row_scan_n2_avx2(const double* x, std::int64_t rows, std::int64_t N,
                                               RowScan& scan) noexcept {
  const __m256d count = _mm256_set1_pd(static_cast<double>(N)), sign = _mm256_set1_pd(-0.0);
  const __m256d zero = _mm256_setzero_pd(), infinity = _mm256_set1_pd(std::numeric_limits<double>::infinity());
  const __m256d scale = _mm256_set1_pd(64.0 * std::numeric_limits<double>::epsilon());
  const std::int64_t stride = N * 2;  // doubles per row
  std::int64_t k = 0;
  for (; k + 1 < rows; k += 2) {
    // Agent i of rows k (low half) and k + 1 (high half). (No lambda: it
    // would not inherit the AVX2 target.)
    const double* a = x + k * stride;
    const double* b = a + stride;
    __m256d top = _mm256_loadu2_m128d(b, a), bottom = top, sum = top;
    __m256d unordered = _mm256_cmp_pd(top, top, _CMP_UNORD_Q);
    for (std::int64_t i = 1; i < N; ++i) {
      const __m256d v = _mm256_loadu2_m128d(b + 2 * i, a + 2 * i);
      unordered = _mm256_or_pd(unordered, _mm256_cmp_pd(v, v, _CMP_UNORD_Q));
      top = _mm256_max_pd(v, top);
      bottom = _mm256_min_pd(v, bottom);
      sum = _mm256_add_pd(sum, v);
    }
    const __m256d mean = _mm256_div_pd(sum, count);
    const __m256d mags = _mm256_max_pd(_mm256_andnot_pd(sign, top), _mm256_andnot_pd(sign, bottom));
    const __m256d d = _mm256_sub_pd(top, mean), e = _mm256_sub_pd(mean, bottom);
    __m256d dev_nan = _mm256_or_pd(_mm256_cmp_pd(d, d, _CMP_UNORD_Q), _mm256_cmp_pd(e, e, _CMP_UNORD_Q));
    const __m256d devs = _mm256_max_pd(d, e);
    // Across the row's two components (swap the lanes of each half).
    const __m256d mag = _mm256_max_pd(mags, _mm256_permute_pd(mags, 0x5));
    const __m256d dev = _mm256_max_pd(_mm256_max_pd(devs, _mm256_permute_pd(devs, 0x5)), zero);
    dev_nan = _mm256_or_pd(dev_nan, _mm256_permute_pd(dev_nan, 0x5));
    unordered = _mm256_or_pd(unordered, _mm256_permute_pd(unordered, 0x5));
    // A NaN extreme (unordered) or an infinite magnitude: non-finite and lost.
    const __m256d nonfinite = _mm256_or_pd(unordered, _mm256_cmp_pd(mag, infinity, _CMP_NLT_UQ));
    const __m256d resolved_lost = _mm256_andnot_pd(
        dev_nan, _mm256_and_pd(_mm256_cmp_pd(dev, _mm256_mul_pd(scale, mag), _CMP_LE_OQ),
                               _mm256_cmp_pd(mag, zero, _CMP_GT_OQ)));
    const int lost = _mm256_movemask_pd(_mm256_or_pd(resolved_lost, nonfinite));
    const int bad = _mm256_movemask_pd(nonfinite);
    scan.record(k, (lost & 1) != 0, (bad & 1) != 0);  // bit 0: row k, bit 2: row k + 1
    scan.record(k + 1, (lost & 4) != 0, (bad & 4) != 0);
  }
  if (k < rows) {  // an odd row count: the last row alone
    bool lost, nonfinite;
    row_flags_n2(x + k * stride, N, lost, nonfinite);
    scan.record(k, lost, nonfinite);
  }
}
#endif

/// Every row's flags (lost, nonfinite) of a (rows, N, 2) array of doubles:
/// those row_flags gives from the row's moments (summary.cpp). The same
/// flags: without NaN, max and min are exact and order-free (so are the
/// maxima over components row_flags takes from 0), the sums run in the same
/// order per component, and a NaN anywhere in a component makes the row lost
/// and non-finite, as in row_flags. `wide`: the AVX2 copy.
inline void row_scan_n2(const double* x, std::int64_t rows, std::int64_t N, bool wide, RowScan& scan) noexcept {
  scan = RowScan{};
#if QCDOS_HOST_AVX2_CLONES
  if (wide) return row_scan_n2_avx2(x, rows, N, scan);
#endif
  (void)wide;
#if QCDOS_QUANTIZER_SSE2
  row_scan_n2_baseline(x, rows, N, scan);
#endif
}

/// The true entries of flags[0..count) (bools are the bytes 0 and 1: sixteen
/// at a time summed by SSE2's sum of absolute differences).
inline std::int64_t count_true(const bool* flags, std::int64_t count) noexcept {
  std::int64_t c = 0, e = 0;
#if QCDOS_QUANTIZER_SSE2
  __m128i sums = _mm_setzero_si128();
  for (; e + 16 <= count; e += 16)
    sums = _mm_add_epi64(sums, _mm_sad_epu8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(flags + e)),
                                            _mm_setzero_si128()));
  alignas(16) std::int64_t two[2];
  _mm_store_si128(reinterpret_cast<__m128i*>(two), sums);
  c = two[0] + two[1];
#endif
  for (; e < count; ++e) c += static_cast<unsigned char>(flags[e]);
  return c;
}

/// max(0, z[0..count)) and min(0, z[0..count)) (exact: integer maxima do not
/// depend on the order): four at a time with SSE2, eight with AVX2.
#if QCDOS_HOST_AVX2_CLONES
QCDOS_TARGET_AVX2 inline std::int64_t z_range_avx2(const std::int32_t* z, std::int64_t count, std::int32_t& hi,
                                                   std::int32_t& lo) noexcept {
  __m256i vh = _mm256_setzero_si256(), vl = vh;
  std::int64_t e = 0;
  for (; e + 8 <= count; e += 8) {
    const __m256i v = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(z + e));
    vh = _mm256_max_epi32(vh, v);
    vl = _mm256_min_epi32(vl, v);
  }
  alignas(32) std::int32_t h8[8], l8[8];
  _mm256_store_si256(reinterpret_cast<__m256i*>(h8), vh);
  _mm256_store_si256(reinterpret_cast<__m256i*>(l8), vl);
  for (int j = 0; j < 8; ++j) {
    hi = std::max(hi, h8[j]);
    lo = std::min(lo, l8[j]);
  }
  return e;
}
#endif

inline void z_range(const std::int32_t* z, std::int64_t count, bool wide, std::int32_t& z_hi,
                    std::int32_t& z_lo) noexcept {
  std::int32_t hi = 0, lo = 0;
  std::int64_t e = 0;
#if QCDOS_HOST_AVX2_CLONES
  if (wide) e = z_range_avx2(z, count, hi, lo);
#endif
  (void)wide;
#if QCDOS_QUANTIZER_SSE2
  __m128i vh = _mm_setzero_si128(), vl = vh;
  for (; e + 4 <= count; e += 4) {
    const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(z + e));
    const __m128i gt = _mm_cmpgt_epi32(v, vh), lt = _mm_cmplt_epi32(v, vl);
    vh = _mm_or_si128(_mm_and_si128(gt, v), _mm_andnot_si128(gt, vh));
    vl = _mm_or_si128(_mm_and_si128(lt, v), _mm_andnot_si128(lt, vl));
  }
  alignas(16) std::int32_t h4[4], l4[4];
  _mm_store_si128(reinterpret_cast<__m128i*>(h4), vh);
  _mm_store_si128(reinterpret_cast<__m128i*>(l4), vl);
  for (int j = 0; j < 4; ++j) {
    hi = std::max(hi, h4[j]);
    lo = std::min(lo, l4[j]);
  }
#endif
  for (; e < count; ++e) {
    hi = std::max(hi, z[e]);
    lo = std::min(lo, z[e]);
  }
  z_hi = hi;
  z_lo = lo;
}

/// The range of θ over theta[0..count): lo = std::min(lo, θ(k)) and
/// hi = std::max(hi, θ(k)) for k = 1, 2, … from θ(0). For double, two chains
/// side by side (odd and even k), each from θ(0) with the same selection rule
/// (_mm_min_pd(t, lo) is t < lo ? t : lo, as std::min(lo, t)), merged at the
/// end: a NaN θ(k) is skipped and a NaN θ(0) stays, as in one chain, and the
/// extreme of the non-NaN values is one number (θ > 0 or +0 after underflow:
/// no −0 whose sign the order could pick).
template <class Scalar>
void theta_range(const Scalar* theta, std::int64_t count, double& lo_out, double& hi_out) noexcept {
  double lo = static_cast<double>(theta[0]), hi = lo;
  std::int64_t k = 1;
#if QCDOS_QUANTIZER_SSE2
  if constexpr (std::is_same<Scalar, double>::value) {
    __m128d vlo = _mm_set1_pd(lo), vhi = vlo;
    for (; k + 2 <= count; k += 2) {
      const __m128d t = _mm_loadu_pd(theta + k);
      vlo = _mm_min_pd(t, vlo);
      vhi = _mm_max_pd(t, vhi);
    }
    alignas(16) double l2[2], h2[2];
    _mm_store_pd(l2, vlo);
    _mm_store_pd(h2, vhi);
    lo = std::min(l2[0], l2[1]);
    hi = std::max(h2[0], h2[1]);
  }
#endif
  for (; k < count; ++k) {
    lo = std::min(lo, static_cast<double>(theta[k]));
    hi = std::max(hi, static_cast<double>(theta[k]));
  }
  lo_out = lo;
  hi_out = hi;
}

}  // namespace qcdos::host::detail
