// Faithful mode's per-thread counts (sync mismatches, partial deliveries,
// stale slots, recoveries, adoptions, θ range, copy mismatches, refreshes,
// rejected packets) and their merge into the trace after the instant loop.
// Included by faithful_mode.cpp only.
#pragma once

#include <cstdint>
#include <vector>

#include "qcdos_host/simulator.hpp"

namespace qcdos::host::detail {

/// One thread's counts of one instant's close (merged per instant after the loop).
template <class Scalar>
struct CloseCounts {
  std::int64_t sync = 0, partial = 0, stale = 0, recoveries = 0, adoptions = 0;
  Scalar theta_max = Scalar(0), theta_min = Scalar(0);
  bool any = false;  ///< theta_max/min hold a value
};

/// Per-thread counts, merged after the loop.
template <class Scalar>
struct Tally {
  std::vector<std::int64_t> copies, refreshes;  // per instant
  std::vector<CloseCounts<Scalar>> closes;      // per instant
  std::int64_t rejected = 0, theta_mismatches = 0;
};

/// The threads' counts of every instant into the trace's per-instant arrays
/// (those the caller asked for) and the run's totals into the report.
template <class Scalar>
void merge_tallies(const std::vector<Tally<Scalar>>& tallies, std::int64_t steps, const SimOutputs<Scalar>& out,
                   SimReport& rep) {
  for (std::int64_t k = 1; k <= steps; ++k) {
    std::int64_t copies = 0, refreshes = 0;
    CloseCounts<Scalar> c;
    for (const Tally<Scalar>& t : tallies) {
      copies += t.copies[k];
      refreshes += t.refreshes[k];
      const CloseCounts<Scalar>& tc = t.closes[k];
      c.sync += tc.sync;
      c.partial += tc.partial;
      c.stale += tc.stale;
      c.recoveries += tc.recoveries;
      c.adoptions += tc.adoptions;
      if (tc.any) {
        c.theta_max = !c.any || tc.theta_max > c.theta_max ? tc.theta_max : c.theta_max;
        c.theta_min = !c.any || tc.theta_min < c.theta_min ? tc.theta_min : c.theta_min;
        c.any = true;
      }
    }
    out.partial_deliveries[k] = c.partial;
    out.sync_mismatches[k] = c.sync;
    out.copy_mismatches[k] = copies;
    if (out.stale_links != nullptr) out.stale_links[k] = c.stale;
    if (out.recoveries != nullptr) out.recoveries[k] = c.recoveries;
    if (out.refreshes != nullptr) out.refreshes[k] = refreshes;
    if (out.adoptions != nullptr) out.adoptions[k] = c.adoptions;
    if (out.theta_max != nullptr) {
      out.theta_max[k] = c.theta_max;
      out.theta_min[k] = c.theta_min;
    }
  }
  for (const Tally<Scalar>& t : tallies) {
    rep.rejected_packets += t.rejected;
    rep.theta_mismatches += t.theta_mismatches;
  }
}

}  // namespace qcdos::host::detail
