// Batch runs of the host simulator (issue "Performance: a benchmark suite, a
// batch API"): many independent run_network() calls spread over worker
// threads (std::thread, a shared atomic work queue, one run per task).
//
// Every task is one SimProblem. If the caller provides output buffers for a
// task they are filled exactly as run_network() fills them; otherwise the
// worker runs into its own scratch buffers, reused from task to task (memory
// is threads × one run's trace, independent of the number of runs), and only
// the RunSummary is kept.
//
// Summary recording keeps, per worker, the full x, z and overflow rows of a run
// when they fit in kSummaryTraceBudget bytes (x̂, x̃, u cycle through two rows),
// so that every instant can be checked for lost float resolution; a larger run
// falls back to two rows (instant 0 and the latest) and per-instant tallies,
// and then checks resolution at k = 0 and k = steps only (every_instant false).
//
// Summary statistics (computed from the recorded trace of the run, in double):
//   disagreement0 / disagreement_final
//       max_i max_c |x_ic(k) − mean_j x_jc(k)| at k = 0 and k = steps, where
//       the mean is the left-to-right sum over j = 0..N−1 divided by N
//       (python: qcdos.batch.summarize uses np.cumsum for the same order).
//   ratio       disagreement_final / disagreement0 (0 if both are 0, +inf if
//               only disagreement0 is 0).
//   max_index   max |z| over all instants, agents, components.
//               (−1 when z was not recorded: SimOutputs::keep_z false)
//   overflow_count  agent-instants whose encoder saturated.
//   theta_min / theta_max  over k = 0..steps.
//   consensus   ratio < threshold and overflow_count == 0 (the C++ verdict,
//               unchanged; qcdos.batch classifies runs from the fields below
//               with its own, configurable verdict).
//   overflow_first  first instant with a saturated encoder (−1: none).
//   resolution_lost_from  first instant at which the float type no longer
//               resolves δ = x − mean(x) (python: qcdos.trace.resolution_lost,
//               same bits), −1: never; resolution_lost_final: at k = steps.
//   last_resolved  last instant whose δ is resolved (−1: none);
//               disagreement_resolved: the disagreement there.
//   nonfinite_from  first instant with a non-finite state entry (−1: none).
//   every_instant  false when the fallback checked only k = 0 and k = steps
//               (then resolution_lost_from and nonfinite_from are among {0,
//               steps} and last_resolved is steps or −1).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "qcdos_host/simulator.hpp"

namespace qcdos::host {

struct RunSummary {
  double disagreement0 = 0.0;
  double disagreement_final = 0.0;
  double ratio = 0.0;
  std::int64_t max_index = 0;
  std::int64_t overflow_count = 0;
  double theta_min = 0.0;
  double theta_max = 0.0;
  bool consensus = false;
  std::int64_t overflow_first = -1;
  std::int64_t resolution_lost_from = -1;
  bool resolution_lost_final = false;
  std::int64_t last_resolved = -1;
  double disagreement_resolved = 0.0;
  std::int64_t nonfinite_from = -1;
  bool every_instant = true;
};

/// Bytes of full x/z/overflow rows a batch worker keeps per run for summaries
/// (above it: two rows, see the top of this file).
inline constexpr std::size_t kSummaryTraceBudget = std::size_t{32} << 20;

/// Runs problems[r] for every r on `threads` workers (0: hardware concurrency,
/// at most problems.size()). outputs is either empty (summary only, scratch
/// buffers) or has one entry per problem. reports and summaries are resized to
/// problems.size(). Thread-safe with respect to the inputs (read only).
void run_batch(const std::vector<SimProblem>& problems, const std::vector<SimOutputs<double>>& outputs,
               std::vector<SimReport>& reports, std::vector<RunSummary>& summaries, unsigned threads,
               double threshold);
void run_batch(const std::vector<SimProblem>& problems, const std::vector<SimOutputs<float>>& outputs,
               std::vector<SimReport>& reports, std::vector<RunSummary>& summaries, unsigned threads,
               double threshold);

/// What differs from run to run in the reports of run_batch_masks.
struct RunCounts {
  std::size_t dos_events = 0;
  std::int64_t zoom_guard_from = -1;
  std::int64_t rejected_packets = 0;
  std::int64_t theta_mismatches = 0;
};

/// The reports of run_batch_masks: run 0's in full (kernel, simd, threads and
/// bytes_per_agent are the same for every run), every run's counts, and the
/// lowest run that failed, if any, with its report.
struct BatchReport {
  SimReport first;
  std::vector<RunCounts> runs;
  std::int64_t failed_run = -1;
  SimReport failure;
};

/// Runs of one problem under many DoS masks and/or seeds: run r is `base` with
/// jammed = masks + r·(steps+1) and its intervals derived from that row
/// (mask_intervals), and seed = seeds[r]; either array may be nullptr (then
/// base's mask / seed for every run). Summaries only. Each of the `threads`
/// workers (0: hardware concurrency, at most `runs`) takes runs from a shared
/// queue and keeps one NetworkRunner (base's setup, made once) and one set of
/// scratch buffers for all of them: in shared mode a run allocates nothing.
/// `single_precision`: float instead of double.
void run_batch_masks(const SimProblem& base, const bool* masks, const std::uint64_t* seeds, std::size_t runs,
                     bool single_precision, BatchReport& report, std::vector<RunSummary>& summaries, unsigned threads,
                     double threshold);

/// The (start, length) pairs in seconds of the runs of jammed instants of
/// mask[0..steps], appended to `intervals` (cleared first): the intervals of
/// DosSchedule.from_steps(mask, delta_t), bit for bit (the same products).
void mask_intervals(const bool* mask, std::int64_t steps, double delta_t, std::vector<double>& intervals);

/// The summary of one recorded run (buffers as in SimOutputs).
template <class Scalar>
RunSummary summarize(const SimProblem& p, const SimOutputs<Scalar>& out, double threshold);

}  // namespace qcdos::host
