// Batch runs of the host simulator: see qcdos_host/batch.hpp.
#include "qcdos_host/batch.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <memory>
#include <thread>
#include <type_traits>
#include <vector>

#include "qcdos/uniform_quantizer.hpp"  // QCDOS_QUANTIZER_SSE2

namespace qcdos::host {

namespace {

template <class Scalar>
double disagreement_at(const SimProblem& p, const Scalar* x, std::int64_t k) {
  const std::int64_t N = p.N, n = p.n;
  const Scalar* row = x + k * N * n;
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

/// Below this many agents a summary computes the resolution flags of x
/// itself, after the run (small_row_scan): the rows are in the cache anyway,
/// and the kernel's pass over groups of rows (moments_rows_any) cost more
/// than the run's control loop there.
constexpr std::int64_t kSummaryMomentsAgents = 16;

/// What summarize_run reads of the rows' flags (instants = rows: every row kept).
struct RowScan {
  std::int64_t first_lost = -1, first_nonfinite = -1, last_resolved = -1;
  bool lost_last = false;
};

/// The flags row_flags(...) gives for every row k of a (rows, N, n) array x
/// (lost, nonfinite) from the row's moments (state_moments: exact max and min, NaN if
/// the component has a NaN; the left-to-right sum over agents divided by N),
/// computed without storing them, both components in one SSE2 register for
/// double and n = 2. The same flags: without NaN, max and min are exact and
/// order-free (so are the maxima over components row_flags takes from 0), the
/// sums run in the same order per component, and a NaN anywhere in a
/// component makes the row lost and non-finite, as in row_flags. What
/// summarize_run reads of them goes into `scan`. False: not this case (the
/// caller takes state_moments and row_flags).
template <class Scalar>
bool small_row_scan(const Scalar* x, std::int64_t rows, std::int64_t N, std::int64_t n, RowScan& scan) {
#if QCDOS_QUANTIZER_SSE2
  if constexpr (std::is_same<Scalar, double>::value) {
    if (n != 2 || N >= kSummaryMomentsAgents) return false;
    scan = RowScan{};
    const auto record = [&scan](std::int64_t k, bool lost, bool nonfinite) {
      if (lost && scan.first_lost < 0) scan.first_lost = k;
      if (nonfinite && scan.first_nonfinite < 0) scan.first_nonfinite = k;
      if (!lost) scan.last_resolved = k;
      scan.lost_last = lost;
    };
    const double scale = 64.0 * std::numeric_limits<double>::epsilon();
    const __m128d count = _mm_set1_pd(static_cast<double>(N)), sign = _mm_set1_pd(-0.0);
    for (std::int64_t k = 0; k < rows; ++k) {
      const double* row = x + k * N * 2;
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
        record(k, true, true);
        continue;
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
      const bool finite = std::isfinite(mag);
      const bool lost = (!dev_nan && dev <= scale * mag && mag > 0) || !finite;
      record(k, lost, !finite);
    }
    return true;
  }
#endif
  (void)x, (void)rows, (void)N, (void)n, (void)scan;
  return false;
}

/// The true entries of flags[0..count) (bools are the bytes 0 and 1: sixteen
/// at a time summed by SSE2's sum of absolute differences).
inline std::int64_t count_true(const bool* flags, std::int64_t count) {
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

/// max(0, z[0..count)) and min(0, z[0..count)), four at a time with SSE2
/// (exact: integer maxima do not depend on the order).
inline void z_range(const std::int32_t* z, std::int64_t count, std::int32_t& z_hi, std::int32_t& z_lo) {
  std::int32_t hi = 0, lo = 0;
  std::int64_t e = 0;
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

}  // namespace

/// A worker's buffers for summarize: reused from run to run.
template <class Scalar>
struct SummaryScratch {
  std::vector<Scalar> hi, lo, mean;  ///< state_moments of x, when the kernel did not fill them
};

/// summarize with a worker's scratch; `moments_filled`: the run's kernel filled
/// out.moments_* (SimReport::moments_filled), which the flags then read.
template <class Scalar>
RunSummary summarize_run(const SimProblem& p, const SimOutputs<Scalar>& out, double threshold, bool moments_filled,
                         SummaryScratch<Scalar>& scratch);

namespace {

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

/// Scratch trace buffers owned by one worker.
template <class Scalar>
struct Scratch {
  std::vector<Scalar> x, xhat, xtilde, u, theta;
  std::vector<std::int32_t> z;
  std::unique_ptr<bool[]> jammed, overflow;
  std::size_t jammed_cap = 0, overflow_cap = 0;
  std::vector<std::int64_t> partial, sync, copies;

  std::vector<std::int64_t> z_max_abs, overflow_count;
  std::vector<Scalar> moments_hi, moments_lo, moments_mean;  ///< full rows: the kernel may fill them
  std::vector<double> intervals;  ///< run_batch_masks: the run's intervals, from its mask row
  SummaryScratch<Scalar> summary;

  /// Summary recording. When the full x, z and overflow rows of the run fit in
  /// kSummaryTraceBudget they are kept for every instant (x̂, x̃ and u cycle
  /// through two rows: nothing reads them afterwards), so that resolution and
  /// finiteness can be checked at every instant. Otherwise two rows of
  /// per-agent data (instant 0 and the latest) and per-instant tallies: memory
  /// is then independent of steps × N.
  SimOutputs<Scalar> bind(const SimProblem& p) {
    const std::size_t S = static_cast<std::size_t>(p.steps + 1), N = static_cast<std::size_t>(p.N);
    const std::size_t agent_bytes = static_cast<std::size_t>(p.n) * (sizeof(Scalar) + sizeof(std::int32_t)) + 1;
    const bool full = S <= kSummaryTraceBudget / (N * agent_bytes);
    const std::size_t kept = full ? S : std::min<std::size_t>(S, 2);
    const std::size_t cycled = std::min<std::size_t>(S, 2);
    x.resize(kept * N * p.n);
    z.resize(kept * N * p.n);
    xhat.resize(cycled * N * p.n);
    xtilde.resize(cycled * N * p.n);
    u.resize(cycled * N * p.w);
    theta.resize(S);
    partial.resize(S);
    sync.resize(S);
    copies.resize(S);
    z_max_abs.resize(S);
    overflow_count.resize(S);
    if (jammed_cap < S) jammed.reset(new bool[jammed_cap = S]);
    if (overflow_cap < kept * N) overflow.reset(new bool[overflow_cap = kept * N]);
    SimOutputs<Scalar> o;
    o.x = x.data();
    o.xhat = xhat.data();
    o.xtilde = xtilde.data();
    o.u = u.data();
    o.theta = theta.data();
    o.z = z.data();
    o.jammed = jammed.get();
    o.overflow = overflow.get();
    o.partial_deliveries = partial.data();
    o.sync_mismatches = sync.data();
    o.copy_mismatches = copies.data();
    o.latest_only = !full;
    if (full && p.N < kSummaryMomentsAgents) {
      o.keep_xhat = o.keep_xtilde = o.keep_u = false;  // the summary computes its flags (small_row_scan)
    } else if (full) {
      o.keep_xhat = o.keep_xtilde = o.keep_u = false;
      // The moments of x for the resolution flags: shared mode computes them
      // during the run, while the rows are in the cache (SimReport::moments_filled).
      moments_hi.resize(S * p.n);
      moments_lo.resize(S * p.n);
      moments_mean.resize(S * p.n);
      o.moments_hi = moments_hi.data();
      o.moments_lo = moments_lo.data();
      o.moments_mean = moments_mean.data();
    } else {
      o.z_max_abs = z_max_abs.data();
      o.overflow_count = overflow_count.data();
    }
    return o;
  }
};

/// Runs worker(t) for t = 0 … threads − 1 (threads ≥ 1), t = 0 on the calling
/// thread, and returns when all are done.
template <class Worker>
void on_threads(unsigned threads, Worker& worker) {
  if (threads == 1) {
    worker(0u);
    return;
  }
  std::vector<std::thread> pool;
  pool.reserve(threads - 1);
  for (unsigned t = 1; t < threads; ++t) pool.emplace_back(worker, t);
  worker(0u);
  for (auto& t : pool) t.join();
}

/// Worker threads for `runs` runs: `threads` (0: hardware concurrency), at most one per run.
unsigned worker_count(unsigned threads, std::size_t runs) {
  if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
  return static_cast<unsigned>(std::min<std::size_t>(threads, runs));
}

template <class Scalar>
void batch(const std::vector<SimProblem>& problems, const std::vector<SimOutputs<Scalar>>& outputs,
           std::vector<SimReport>& reports, std::vector<RunSummary>& summaries, unsigned threads, double threshold) {
  const std::size_t runs = problems.size();
  reports.assign(runs, SimReport{});
  summaries.assign(runs, RunSummary{});
  if (runs == 0) return;
  const bool own = outputs.empty();
  if (!own && outputs.size() != runs) {
    for (auto& r : reports) {
      r.status = SimStatus::invalid_argument;
      r.message = "outputs must be empty or have one entry per problem";
    }
    return;
  }
  std::atomic<std::size_t> next{0};
  auto worker = [&](unsigned) {
    Scratch<Scalar> scratch;
    for (;;) {
      const std::size_t r = next.fetch_add(1, std::memory_order_relaxed);
      if (r >= runs) return;
      const SimProblem& p = problems[r];
      if (own) {
        // bind() sizes the scratch rows from steps and N: check them first.
        SimReport checked = check_problem(p);
        if (checked.status != SimStatus::ok) {
          reports[r] = std::move(checked);
          continue;
        }
      }
      SimOutputs<Scalar> out = own ? scratch.bind(p) : outputs[r];
      reports[r] = run_network(p, out);
      if (reports[r].status == SimStatus::ok)
        summaries[r] = summarize_run(p, out, threshold, reports[r].moments_filled, scratch.summary);
    }
  };
  on_threads(worker_count(threads, runs), worker);
}

/// One run per row of `masks` (and/or entry of `seeds`), each worker with its
/// own NetworkRunner (the setup of `base`, made once per worker) and scratch
/// buffers (bound once: every run has base's steps and N), so that a run
/// allocates nothing in shared mode: the mask row is read in place, its
/// intervals go into the worker's vector, and the report's per-run fields
/// into report.runs[r].
template <class Scalar>
void batch_masks(const SimProblem& base, const bool* masks, const std::uint64_t* seeds, std::size_t runs,
                 BatchReport& report, std::vector<RunSummary>& summaries, unsigned threads, double threshold) {
  report = BatchReport{};
  report.runs.assign(runs, RunCounts{});
  summaries.assign(runs, RunSummary{});
  if (runs == 0) return;
  threads = worker_count(threads, runs);
  struct Failure {
    std::int64_t run = -1;
    SimReport report;
  };
  std::vector<Failure> failures(threads);  // each worker's first (its runs come in increasing order)
  const std::size_t S = static_cast<std::size_t>(base.steps + 1);
  // Runs are taken in chunks of consecutive ones: fewer atomic increments on
  // the shared counter, and each worker writes whole stretches of report.runs
  // and summaries instead of every other entry (cache lines shared between
  // the workers). Chunks stay small beside runs / threads, to balance the load.
  const std::size_t chunk = std::max<std::size_t>(1, std::min<std::size_t>(16, runs / (8 * std::size_t{threads})));
  std::atomic<std::size_t> next{0};
  auto worker = [&](unsigned t) {
    NetworkRunner<Scalar> runner(base);
    Scratch<Scalar> scratch;
    SimOutputs<Scalar> out;
    if (runner.setup().status == SimStatus::ok) out = scratch.bind(base);  // bind() needs checked steps and N
    SimProblem p = base;
    for (;;) {
      const std::size_t first = next.fetch_add(chunk, std::memory_order_relaxed);
      if (first >= runs) return;
      for (std::size_t r = first; r < std::min(runs, first + chunk); ++r) {
        if (masks != nullptr) {
          p.jammed = masks + r * S;
          mask_intervals(p.jammed, base.steps, base.delta_t, scratch.intervals);
          p.intervals = scratch.intervals.data();
          p.n_intervals = static_cast<std::int64_t>(scratch.intervals.size() / 2);
        }
        if (seeds != nullptr) p.seed = seeds[r];
        const SimReport& rep = runner.run(p, out);
        if (r == 0) report.first = rep;
        report.runs[r] = RunCounts{rep.dos_events, rep.zoom_guard_from, rep.rejected_packets, rep.theta_mismatches};
        if (rep.status != SimStatus::ok) {
          if (failures[t].run < 0) failures[t] = Failure{static_cast<std::int64_t>(r), rep};
          continue;
        }
        summaries[r] = summarize_run(p, out, threshold, rep.moments_filled, scratch.summary);
      }
    }
  };
  on_threads(threads, worker);
  for (Failure& f : failures)
    if (f.run >= 0 && (report.failed_run < 0 || f.run < report.failed_run)) {
      report.failed_run = f.run;
      report.failure = std::move(f.report);
    }
}

}  // namespace

template <class Scalar>
RunSummary summarize_run(const SimProblem& p, const SimOutputs<Scalar>& out, double threshold, bool moments_filled,
                         SummaryScratch<Scalar>& scratch) {
  RunSummary s;
  const std::int64_t S = p.steps + 1, N = p.N, n = p.n;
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
    ov = count_true(out.overflow, S * N);
  } else {
    // max |z| = max(max z, −min z, 0): two reductions in int32
    // (|z| <= R < 2^23, so −min z fits; int64 only at the end).
    std::int32_t z_hi = 0, z_lo = 0;
    z_range(out.z, S * N * n, z_hi, z_lo);
    mx = std::max<std::int64_t>(z_hi, -static_cast<std::int64_t>(z_lo));
    ov = count_true(out.overflow, S * N);
  }
  s.max_index = mx;
  s.overflow_count = ov;
  double lo = static_cast<double>(out.theta[0]), hi = lo;
  for (std::int64_t k = 1; k < S; ++k) {
    lo = std::min(lo, static_cast<double>(out.theta[k]));
    hi = std::max(hi, static_cast<double>(out.theta[k]));
  }
  s.theta_min = lo;
  s.theta_max = hi;
  s.consensus = s.ratio < threshold && ov == 0;

  // First saturated encoder.
  if (out.latest_only) {
    for (std::int64_t k = 0; k < S && s.overflow_first < 0; ++k)
      if (out.overflow_count[k] > 0) s.overflow_first = k;
  } else if (ov > 0) {  // no overflow counted: none to find
    for (std::int64_t e = 0; e < S * N; ++e)
      if (out.overflow[e]) {
        s.overflow_first = e / N;
        break;
      }
  }
  // Resolution of δ and finiteness of x: every instant, or k = 0 and k = steps
  // when only those rows were kept.
  const std::int64_t rows = out.latest_only ? std::min<std::int64_t>(S, 2) : S;
  const Scalar *m_hi = out.moments_hi, *lo_m = out.moments_lo, *mean = out.moments_mean;
  RowScan scan;
  const bool small = !out.latest_only && !moments_filled && small_row_scan(out.x, rows, N, n, scan);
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

template RunSummary summarize<double>(const SimProblem&, const SimOutputs<double>&, double);
template RunSummary summarize<float>(const SimProblem&, const SimOutputs<float>&, double);

void run_batch(const std::vector<SimProblem>& problems, const std::vector<SimOutputs<double>>& outputs,
               std::vector<SimReport>& reports, std::vector<RunSummary>& summaries, unsigned threads,
               double threshold) {
  batch<double>(problems, outputs, reports, summaries, threads, threshold);
}
void run_batch(const std::vector<SimProblem>& problems, const std::vector<SimOutputs<float>>& outputs,
               std::vector<SimReport>& reports, std::vector<RunSummary>& summaries, unsigned threads,
               double threshold) {
  batch<float>(problems, outputs, reports, summaries, threads, threshold);
}

void mask_intervals(const bool* mask, std::int64_t steps, double delta_t, std::vector<double>& intervals) {
  intervals.clear();
  std::int64_t k = 1;
  while (k <= steps) {
    if (!mask[k]) {
      ++k;
      continue;
    }
    const std::int64_t k0 = k;
    while (k <= steps && mask[k]) ++k;
    // The products DosSchedule.from_steps computes (k0 * dt, (k_end - k0) * dt).
    intervals.push_back(static_cast<double>(k0) * delta_t);
    intervals.push_back(static_cast<double>(k - k0) * delta_t);
  }
}

void run_batch_masks(const SimProblem& base, const bool* masks, const std::uint64_t* seeds, std::size_t runs,
                     bool single_precision, BatchReport& report, std::vector<RunSummary>& summaries, unsigned threads,
                     double threshold) {
  if (single_precision) batch_masks<float>(base, masks, seeds, runs, report, summaries, threads, threshold);
  else batch_masks<double>(base, masks, seeds, runs, report, summaries, threads, threshold);
}

}  // namespace qcdos::host
