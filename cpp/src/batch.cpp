// Batch runs of the host simulator: see qcdos_host/batch.hpp.
#include "qcdos_host/batch.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <memory>
#include <thread>
#include <vector>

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

/// max that propagates NaN, as np.maximum.
template <class Scalar>
Scalar nan_max(Scalar a, Scalar b) {
  if (std::isnan(a) || std::isnan(b)) return std::numeric_limits<Scalar>::quiet_NaN();
  return a < b ? b : a;
}

/// Resolution and finiteness of `rows` consecutive instants of x (C order,
/// rows × N × n): the formula of qcdos.trace.resolution_lost (ulps = 64) on
/// the moments of state_moments, in Scalar, so the flags are the same bits.
template <class Scalar>
void resolution_flags(const Scalar* x, std::int64_t rows, std::int64_t N, int n, std::vector<char>& lost,
                      std::vector<char>& nonfinite) {
  std::vector<Scalar> hi(static_cast<std::size_t>(rows * n)), lo(hi.size()), mean(hi.size());
  state_moments(x, rows, N, n, hi.data(), lo.data(), mean.data(), 1);
  const Scalar scale = Scalar(64) * std::numeric_limits<Scalar>::epsilon();
  lost.assign(static_cast<std::size_t>(rows), 0);
  nonfinite.assign(static_cast<std::size_t>(rows), 0);
  for (std::int64_t k = 0; k < rows; ++k) {
    Scalar mag = 0, dev = 0;
    for (int c = 0; c < n; ++c) {
      const std::size_t e = static_cast<std::size_t>(k * n + c);
      mag = nan_max(mag, nan_max(std::abs(hi[e]), std::abs(lo[e])));
      dev = nan_max(dev, nan_max(static_cast<Scalar>(hi[e] - mean[e]), static_cast<Scalar>(mean[e] - lo[e])));
    }
    const bool finite = std::isfinite(mag);
    nonfinite[k] = !finite;
    lost[k] = (dev <= scale * mag && mag > 0) || !finite;
  }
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
  SimProblem problem;             ///< run_batch_masks: the run being computed
  std::vector<double> intervals;  ///< run_batch_masks: its intervals, from its mask row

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
    if (full) {
      o.keep_xhat = o.keep_xtilde = o.keep_u = false;
    } else {
      o.z_max_abs = z_max_abs.data();
      o.overflow_count = overflow_count.data();
    }
    return o;
  }
};

/// Runs get(r, scratch) for r in 0..runs-1 on `threads` workers. `get` returns
/// the run's problem; it may point into the worker's scratch (mask_runs).
template <class Scalar, class GetProblem>
void batch_of(std::size_t runs, GetProblem get, const std::vector<SimOutputs<Scalar>>& outputs,
              std::vector<SimReport>& reports, std::vector<RunSummary>& summaries, unsigned threads,
              double threshold) {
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
  if (threads == 0) threads = std::max(1u, std::thread::hardware_concurrency());
  threads = static_cast<unsigned>(std::min<std::size_t>(threads, runs));
  std::atomic<std::size_t> next{0};
  auto worker = [&]() {
    Scratch<Scalar> scratch;
    for (;;) {
      const std::size_t r = next.fetch_add(1, std::memory_order_relaxed);
      if (r >= runs) return;
      const SimProblem& p = get(r, scratch);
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
      if (reports[r].status == SimStatus::ok) summaries[r] = summarize(p, out, threshold);
    }
  };
  if (threads == 1) {
    worker();
    return;
  }
  std::vector<std::thread> pool;
  pool.reserve(threads);
  for (unsigned t = 0; t < threads; ++t) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
}

template <class Scalar>
void batch(const std::vector<SimProblem>& problems, const std::vector<SimOutputs<Scalar>>& outputs,
           std::vector<SimReport>& reports, std::vector<RunSummary>& summaries, unsigned threads, double threshold) {
  batch_of<Scalar>(problems.size(), [&](std::size_t r, Scratch<Scalar>&) -> const SimProblem& { return problems[r]; },
                   outputs, reports, summaries, threads, threshold);
}

template <class Scalar>
void batch_masks(const SimProblem& base, const bool* masks, const std::uint64_t* seeds, std::size_t runs,
                 std::vector<SimReport>& reports, std::vector<RunSummary>& summaries, unsigned threads,
                 double threshold) {
  const std::vector<SimOutputs<Scalar>> none;
  const std::size_t S = static_cast<std::size_t>(base.steps + 1);
  batch_of<Scalar>(
      runs,
      [&](std::size_t r, Scratch<Scalar>& scratch) -> const SimProblem& {
        SimProblem& p = scratch.problem;
        p = base;
        if (masks != nullptr) {
          p.jammed = masks + r * S;
          mask_intervals(p.jammed, base.steps, base.delta_t, scratch.intervals);
          p.intervals = scratch.intervals.data();
          p.n_intervals = static_cast<std::int64_t>(scratch.intervals.size() / 2);
        }
        if (seeds != nullptr) p.seed = seeds[r];
        return p;
      },
      none, reports, summaries, threads, threshold);
}

}  // namespace

template <class Scalar>
RunSummary summarize(const SimProblem& p, const SimOutputs<Scalar>& out, double threshold) {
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
    for (std::int64_t e = 0; e < S * N; ++e) ov += out.overflow[e] ? 1 : 0;
  } else {
    const std::int64_t nz = S * N * n;
    for (std::int64_t e = 0; e < nz; ++e) mx = std::max<std::int64_t>(mx, std::llabs(static_cast<long long>(out.z[e])));
    for (std::int64_t e = 0; e < S * N; ++e) ov += out.overflow[e] ? 1 : 0;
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
  } else {
    for (std::int64_t e = 0; e < S * N; ++e)
      if (out.overflow[e]) {
        s.overflow_first = e / N;
        break;
      }
  }
  // Resolution of δ and finiteness of x: every instant, or k = 0 and k = steps
  // when only those rows were kept.
  std::vector<char> lost, nonfinite;
  const std::int64_t rows = out.latest_only ? std::min<std::int64_t>(S, 2) : S;
  resolution_flags(out.x, rows, N, static_cast<int>(n), lost, nonfinite);
  s.every_instant = !out.latest_only || S <= 2;
  auto instant = [&](std::int64_t row) { return out.latest_only && row == 1 ? p.steps : row; };
  for (std::int64_t r = 0; r < rows; ++r) {
    if (lost[r] && s.resolution_lost_from < 0) s.resolution_lost_from = instant(r);
    if (nonfinite[r] && s.nonfinite_from < 0) s.nonfinite_from = instant(r);
    if (!lost[r]) s.last_resolved = instant(r);
  }
  s.resolution_lost_final = lost[rows - 1] != 0;
  if (!s.every_instant && s.resolution_lost_final) s.last_resolved = -1;  // the instants between are unknown
  if (s.last_resolved >= 0)
    s.disagreement_resolved = disagreement_at(p, out.x, out.row_of(s.last_resolved, N) / N);
  else
    s.disagreement_resolved = std::numeric_limits<double>::quiet_NaN();
  return s;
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
                     bool single_precision, std::vector<SimReport>& reports, std::vector<RunSummary>& summaries,
                     unsigned threads, double threshold) {
  if (single_precision) batch_masks<float>(base, masks, seeds, runs, reports, summaries, threads, threshold);
  else batch_masks<double>(base, masks, seeds, runs, reports, summaries, threads, threshold);
}

}  // namespace qcdos::host
