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

#include "qcdos_host/dos_timeline.hpp"
#include "summary.hpp"

namespace qcdos::host {

namespace {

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

/// f(k0, k_end) for each run of jammed instants [k0, k_end) of mask[1..steps],
/// in order.
template <class F>
void for_each_jammed_run(const bool* mask, std::int64_t steps, F&& f) {
  std::int64_t k = 1;
  while (k <= steps) {
    if (!mask[k]) {
      ++k;
      continue;
    }
    const std::int64_t k0 = k;
    while (k <= steps && mask[k]) ++k;
    f(k0, k);
  }
}

/// mask_intervals of one mask row, each interval checked against the run of
/// the mask it came from (DosTimeline::instant_range, the rule the timeline
/// builds its events with): true when every interval jams exactly its run,
/// so that the timeline reproduces the mask and the run may skip that check
/// (NetworkRunner::run_checked_mask), with `events` the on/off events within
/// the horizon. False: the run takes NetworkRunner::run's full check, and its
/// failure report if there is one.
bool checked_mask_intervals(const bool* mask, std::int64_t steps, double delta_t, std::vector<double>& intervals,
                            std::size_t& events) {
  intervals.clear();
  events = 0;
  bool exact = delta_t > 0.0 && std::isfinite(delta_t) && steps >= 0;  // else build() refuses the timeline
  for_each_jammed_run(mask, steps, [&](std::int64_t k0, std::int64_t k_end) {
    // The products DosSchedule.from_steps computes (k0 * dt, (k_end - k0) * dt), as mask_intervals.
    const double start = static_cast<double>(k0) * delta_t, length = static_cast<double>(k_end - k0) * delta_t;
    intervals.push_back(start);
    intervals.push_back(length);
    std::int64_t lo = 0, hi = 0;
    exact = exact && std::isfinite(start) && std::isfinite(length) &&
            DosTimeline::instant_range(start, length, delta_t, steps, lo, hi) && lo == k0 && hi == k_end;
    events += hi <= steps ? 2 : 1;  // the "off" event of a run that lasts to the horizon is never reached
  });
  return exact;
}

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
        bool checked = false;
        std::size_t dos_events = 0;
        if (masks != nullptr) {
          p.jammed = masks + r * S;
          checked = checked_mask_intervals(p.jammed, base.steps, base.delta_t, scratch.intervals, dos_events);
          p.intervals = scratch.intervals.data();
          p.n_intervals = static_cast<std::int64_t>(scratch.intervals.size() / 2);
        }
        if (seeds != nullptr) p.seed = seeds[r];
        const SimReport& rep = checked ? runner.run_checked_mask(p, out, dos_events) : runner.run(p, out);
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
  for_each_jammed_run(mask, steps, [&](std::int64_t k0, std::int64_t k_end) {
    // The products DosSchedule.from_steps computes (k0 * dt, (k_end - k0) * dt).
    intervals.push_back(static_cast<double>(k0) * delta_t);
    intervals.push_back(static_cast<double>(k_end - k0) * delta_t);
  });
}

void run_batch_masks(const SimProblem& base, const bool* masks, const std::uint64_t* seeds, std::size_t runs,
                     bool single_precision, BatchReport& report, std::vector<RunSummary>& summaries, unsigned threads,
                     double threshold) {
  if (single_precision) batch_masks<float>(base, masks, seeds, runs, report, summaries, threads, threshold);
  else batch_masks<double>(base, masks, seeds, runs, report, summaries, threads, threshold);
}

}  // namespace qcdos::host
