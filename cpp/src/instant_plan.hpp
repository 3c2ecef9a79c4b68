// The channel outcome of every instant, from the DoS timeline (event order
// step 1 of an instant: DoS on/off events with effect at or before k). One
// serial sweep before the instant loop, so that the loop's threads only read it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <vector>

#include "qcdos_host/dos_timeline.hpp"

namespace qcdos::host::detail {

struct InstantPlan {
  std::vector<char> jammed;    ///< [k], k = 0..steps: nonzero when instant k is jammed
  std::size_t dos_events = 0;  ///< on/off events processed within the horizon (SimReport::dos_events)

  InstantPlan() = default;
  /// Sweeps `timeline` from the start over instants 0..steps and records each
  /// outcome in jammed and in `out_jammed` (the trace's per-instant array).
  InstantPlan(DosTimeline& timeline, std::int64_t steps, bool* out_jammed) { sweep(timeline, steps, out_jammed); }

  /// The constructor's sweep into this plan's storage: a plan reused from run
  /// to run (NetworkRunner) allocates only when a run is longer than all before.
  void sweep(DosTimeline& timeline, std::int64_t steps, bool* out_jammed) {
    jammed.resize(static_cast<std::size_t>(steps) + 1);
    timeline.rewind();
    for (std::int64_t k = 0; k <= steps; ++k) {
      jammed[static_cast<std::size_t>(k)] = timeline.advance_to(k);
      out_jammed[k] = jammed[static_cast<std::size_t>(k)] != 0;
    }
    dos_events = timeline.processed();
  }
  /// The plan of a mask whose intervals the caller checked against it
  /// (NetworkRunner::run_checked_mask): the mask itself, and `events` on/off
  /// events within the horizon, as sweep() would find them.
  void from_mask(const bool* mask, std::int64_t steps, bool* out_jammed, std::size_t events) {
    const std::size_t count = static_cast<std::size_t>(steps) + 1;
    jammed.resize(count);
    std::memcpy(jammed.data(), mask, count);  // bools are the bytes 0 and 1, as sweep() stores them
    std::memcpy(out_jammed, mask, count);
    dos_events = events;
  }
  bool jammed_at(std::int64_t k) const noexcept { return jammed[static_cast<std::size_t>(k)] != 0; }
};

}  // namespace qcdos::host::detail
