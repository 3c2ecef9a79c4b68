// The summary of one recorded run (RunSummary, see qcdos_host/batch.hpp):
// summarize() and the batch workers' summarize_run.
#include "summary.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <type_traits>
#include <vector>

#include "qcdos/uniform_quantizer.hpp"  // QCDOS_QUANTIZER_SSE2
#include "row_scans.hpp"
#include "simd_dispatch.hpp"

namespace qcdos::host {

namespace {


/// max_i max_c |x_ic(k) − mean_c| (batch.hpp), NaN-propagating: the first NaN
/// deviation stays.
template <class Scalar>
double disagreement_at(const SimProblem& p, const Scalar* x, std::int64_t k) {
  const std::int64_t N = p.N, n = p.n;
  const Scalar* row = x + k * N * n;
#if QCDOS_QUANTIZER_SSE2
  if constexpr (std::is_same<Scalar, double>::value) {
    if (n == 2) {
      // Both components in one register: the sums from 0 in the same order,
      // and without a NaN the worst deviation is a maximum (order-free). With
      // a NaN the loop below decides which NaN is the first.
      __m128d sum = _mm_setzero_pd();
      for (std::int64_t i = 0; i < N; ++i) sum = _mm_add_pd(sum, _mm_loadu_pd(row + 2 * i));
      const __m128d mean = _mm_div_pd(sum, _mm_set1_pd(static_cast<double>(N))), sign = _mm_set1_pd(-0.0);
      __m128d worst = _mm_setzero_pd(), unordered = _mm_setzero_pd();
      for (std::int64_t i = 0; i < N; ++i) {
        const __m128d d = _mm_andnot_pd(sign, _mm_sub_pd(_mm_loadu_pd(row + 2 * i), mean));
        unordered = _mm_or_pd(unordered, _mm_cmpunord_pd(d, d));
        worst = _mm_max_pd(d, worst);
      }
      if (_mm_movemask_pd(unordered) == 0) {
        alignas(16) double w2[2];
        _mm_store_pd(w2, worst);
        return std::max(w2[0], w2[1]);
      }
    }
  }
#endif
  double worst = 0.0;
  for (std::int64_t c = 0; c < n; ++c) {
    Scalar sum = 0;  // left-to-right, as np.cumsum(x, axis=1)[:, -1] in the working dtype
    for (std::int64_t i = 0; i < N; ++i) sum += row[i * n + c];
    const Scalar mean = sum / static_cast<Scalar>(N);
    for (std::int64_t i = 0; i < N; ++i) {
      const Scalar d = std::abs(row[i * n + c] - mean);
      if (d > worst || std::isnan(static_cast<double>(d))) worst = std::isnan(worst) ? worst : static_cast<double>(d);
    }
  }
  return worst;
}


/// Resolution and finiteness of instant `k` of x from its moments (hi, lo,
/// mean: n entries each): the formula of qcdos.trace.resolution_lost (ulps =
/// 64) in Scalar, so the flags are the same bits. np.maximum's NaN
/// propagation is kept as two flags instead of NaN values: a NaN magnitude
/// (a NaN extreme) makes the instant non-finite and lost, a NaN deviation
/// (inf - inf) fails the comparison.
template <class Scalar>
struct RowFlags {
  bool lost, nonfinite;
};

template <class Scalar>
RowFlags<Scalar> row_flags(const Scalar* hi, const Scalar* lo, const Scalar* mean, int n) {
  const Scalar scale = Scalar(64) * std::numeric_limits<Scalar>::epsilon();
  Scalar mag = 0, dev = 0;
  bool mag_nan = false, dev_nan = false;
  for (int c = 0; c < n; ++c) {
    const Scalar a = std::abs(hi[c]), b = std::abs(lo[c]);
    const Scalar d = static_cast<Scalar>(hi[c] - mean[c]), e = static_cast<Scalar>(mean[c] - lo[c]);
    mag_nan |= std::isnan(a) || std::isnan(b);
    dev_nan |= std::isnan(d) || std::isnan(e);
    mag = mag < a ? a : mag;
    mag = mag < b ? b : mag;
    dev = dev < d ? d : dev;
    dev = dev < e ? e : dev;
  }
  const bool finite = !mag_nan && std::isfinite(mag);
  return {(!dev_nan && dev <= static_cast<Scalar>(scale * mag) && mag > 0) || !finite, !finite};
}

/// The flags of every row of x in one pass (row_scans.hpp) where it applies
/// (double, n = 2, a small network): false elsewhere (the caller takes
/// state_moments and row_flags).
template <class Scalar>
bool small_row_scan(const Scalar* x, std::int64_t rows, std::int64_t N, std::int64_t n, bool wide,
                    detail::RowScan& scan) {
#if QCDOS_QUANTIZER_SSE2
  if constexpr (std::is_same<Scalar, double>::value) {
    if (n == 2 && N < kSummaryMomentsAgents) {
      detail::row_scan_n2(x, rows, N, wide, scan);
      return true;
    }
  }
#endif
  (void)x, (void)rows, (void)N, (void)n, (void)wide, (void)scan;
  return false;
}

}  // namespace

template <class Scalar>
RunSummary summarize_run(const SimProblem& p, const SimOutputs<Scalar>& out, double threshold, bool moments_filled,
                         SummaryScratch<Scalar>& scratch) {
  RunSummary s;
  const std::int64_t S = p.steps + 1, N = p.N, n = p.n;
  const bool wide = detail::avx2_copy_runs(p.simd_baseline);  // the scans' AVX2 copies
  s.disagreement0 = disagreement_at(p, out.x, 0);
  s.disagreement_final = disagreement_at(p, out.x, out.row_of(p.steps, N) / N);
  if (s.disagreement0 == 0.0) s.ratio = s.disagreement_final == 0.0 ? 0.0 : std::numeric_limits<double>::infinity();
  else s.ratio = s.disagreement_final / s.disagreement0;
  std::int64_t mx = 0, ov = 0;
  if (out.latest_only) {  // the simulator tallied each instant before its row was reused
    for (std::int64_t k = 0; k < S; ++k) {
      mx = std::max(mx, out.z_max_abs[k]);
      ov += out.overflow_count[k];
    }
  } else if (!out.keep_z) {  // z not recorded (simulate_many(summary=False, record=...) reads no summary)
    mx = -1;
    ov = detail::count_true(out.overflow, S * N);
  } else {
    // max |z| = max(max z, −min z, 0): two reductions in int32
    // (|z| <= R < 2^23, so −min z fits; int64 only at the end).
    std::int32_t z_hi = 0, z_lo = 0;
    detail::z_range(out.z, S * N * n, wide, z_hi, z_lo);
    mx = std::max<std::int64_t>(z_hi, -static_cast<std::int64_t>(z_lo));
    ov = detail::count_true(out.overflow, S * N);
  }
  s.max_index = mx;
  s.overflow_count = ov;
  detail::theta_range(out.theta, S, s.theta_min, s.theta_max);
  s.consensus = s.ratio < threshold && ov == 0;

  // First saturated encoder.
  if (out.latest_only) {
    for (std::int64_t k = 0; k < S && s.overflow_first < 0; ++k)
      if (out.overflow_count[k] > 0) s.overflow_first = k;
  } else if (ov > 0) {  // no overflow counted: none to find
    // The first true flag (bools are the bytes 0 and 1).
    const void* first = std::memchr(out.overflow, 1, static_cast<std::size_t>(S * N));
    if (first != nullptr) s.overflow_first = (static_cast<const bool*>(first) - out.overflow) / N;
  }
  // Resolution of δ and finiteness of x: every instant, or k = 0 and k = steps
  // when only those rows were kept.
  const std::int64_t rows = out.latest_only ? std::min<std::int64_t>(S, 2) : S;
  const Scalar *m_hi = out.moments_hi, *lo_m = out.moments_lo, *mean = out.moments_mean;
  detail::RowScan scan;
  const bool small = !out.latest_only && !moments_filled && small_row_scan(out.x, rows, N, n, wide, scan);
  if (!small && !(moments_filled && !out.latest_only)) {  // state_moments of x into the worker's scratch
    const std::size_t cells = static_cast<std::size_t>(rows * n);
    scratch.hi.resize(cells);
    scratch.lo.resize(cells);
    scratch.mean.resize(cells);
    state_moments(out.x, rows, N, static_cast<int>(n), scratch.hi.data(), scratch.lo.data(), scratch.mean.data(), 1);
    m_hi = scratch.hi.data();
    lo_m = scratch.lo.data();
    mean = scratch.mean.data();
  }
  s.every_instant = !out.latest_only || S <= 2;
  auto instant = [&](std::int64_t row) { return out.latest_only && row == 1 ? p.steps : row; };
  bool lost_last = false;
  if (small) {  // every row kept: instant(r) = r
    s.resolution_lost_from = scan.first_lost;
    s.nonfinite_from = scan.first_nonfinite;
    s.last_resolved = scan.last_resolved;
    lost_last = scan.lost_last;
  }
  for (std::int64_t r = 0; r < rows && !small; ++r) {
    const RowFlags<Scalar> f = row_flags(m_hi + r * n, lo_m + r * n, mean + r * n, static_cast<int>(n));
    if (f.lost && s.resolution_lost_from < 0) s.resolution_lost_from = instant(r);
    if (f.nonfinite && s.nonfinite_from < 0) s.nonfinite_from = instant(r);
    if (!f.lost) s.last_resolved = instant(r);
    lost_last = f.lost;
  }
  s.resolution_lost_final = lost_last;
  if (!s.every_instant && s.resolution_lost_final) s.last_resolved = -1;  // the instants between are unknown
  if (s.last_resolved >= 0)
    s.disagreement_resolved = disagreement_at(p, out.x, out.row_of(s.last_resolved, N) / N);
  else
    s.disagreement_resolved = std::numeric_limits<double>::quiet_NaN();
  return s;
}

template <class Scalar>
RunSummary summarize(const SimProblem& p, const SimOutputs<Scalar>& out, double threshold) {
  SummaryScratch<Scalar> scratch;
  return summarize_run(p, out, threshold, false, scratch);
}

template RunSummary summarize_run<double>(const SimProblem&, const SimOutputs<double>&, double, bool,
                                          SummaryScratch<double>&);
template RunSummary summarize_run<float>(const SimProblem&, const SimOutputs<float>&, double, bool,
                                         SummaryScratch<float>&);
template RunSummary summarize<double>(const SimProblem&, const SimOutputs<double>&, double);
template RunSummary summarize<float>(const SimProblem&, const SimOutputs<float>&, double);

}  // namespace qcdos::host
