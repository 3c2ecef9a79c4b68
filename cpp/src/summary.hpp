// The summary of one recorded run (RunSummary, qcdos_host/batch.hpp) as a
// batch worker computes it: with the worker's scratch buffers, and reading the
// moments of x when the run's kernel filled them. Internal to cpp/src
// (summary.cpp; batch.cpp's workers).
#pragma once

#include <cstdint>
#include <vector>

#include "qcdos_host/batch.hpp"

namespace qcdos::host {

/// Below this many agents a summary computes the resolution flags of x
/// itself, after the run (small_row_scan): the rows are in the cache anyway,
/// and the kernel's pass over groups of rows (moments_rows_any) cost more
/// than the run's control loop there.
inline constexpr std::int64_t kSummaryMomentsAgents = 16;

/// A worker's buffers for summarize: reused from run to run.
template <class Scalar>
struct SummaryScratch {
  std::vector<Scalar> hi, lo, mean;  ///< state_moments of x, when the kernel did not fill them
};

/// summarize with a worker's scratch; `moments_filled`: the run's kernel filled
/// out.moments_* (SimReport::moments_filled), which the flags then read.
/// Defined in summary.cpp for double and float.
template <class Scalar>
RunSummary summarize_run(const SimProblem& p, const SimOutputs<Scalar>& out, double threshold, bool moments_filled,
                         SummaryScratch<Scalar>& scratch);

}  // namespace qcdos::host
