// The DoS signal as a time-ordered list of on/off events over sampling instants.
//
// A schedule is a set of intervals H_q = {h_q} ∪ [h_q, h_q + τ_q) in seconds
// (python/qcdos/dos.py). The algorithm only sees it at the sampling instants
// kΔ: the attempt at k fails iff kΔ ∈ some H_q. This class maps every interval
// to the half-open range [first, stop) of instants it jams, with exactly the
// rule of DosSchedule._instant_ranges (comparison in units of Δ, tolerance
// kGridTol, pulses hit the instant they sit on), and turns each range into two
// events, "on" at `first` and "off" at `stop`. The simulator sweeps the events
// in time order alongside the instants (a merged sweep: no priority queue is
// needed because both streams are sorted), so the channel state at instant k is
// known in O(1) amortised, without allocating inside the instant loop.
//
// Python passes the intervals, the per-instant mask, or both. For a schedule
// the binding derives the mask from the events (mask(): the rule of
// DosSchedule.jammed); for a mask, the intervals come from the mask
// (mask_intervals, those of DosSchedule.from_steps); first_disagreement()
// checks that the two agree instant by instant either way.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace qcdos::host {

/// Same value as dos.GRID_TOL: an instant within 1e-9 Δ of an interval end is on it.
inline constexpr double kGridTol = 1e-9;

struct DosEvent {
  std::int64_t instant = 0;  ///< first sampling instant at which the event is in effect
  double time = 0.0;         ///< the event's time in seconds (start or open end of the interval)
  bool on = false;           ///< true: DoS switches on; false: switches off
};

class DosTimeline {
 public:
  /// Builds the events of `count` intervals given as (start, length) pairs in
  /// seconds (row-major, count × 2) for instants 1..steps. Intervals that jam
  /// no instant of the horizon produce no event. Returns false (and leaves the
  /// timeline empty) when an interval is not finite/non-negative or Δ ≤ 0.
  bool build(const double* intervals, std::int64_t count, double delta_t, std::int64_t steps);

  /// The instants [lo, hi) within 1..steps that the interval (start, length)
  /// (seconds, finite, non-negative) jams, by the rule above: false when it
  /// jams none (build makes no event for it). A caller that derived the
  /// interval from a mask can check it against the mask's run with this.
  /// (Inline: build calls it once per interval, a batch once per run of a mask.)
  static bool instant_range(double start, double length, double delta_t, std::int64_t steps, std::int64_t& lo,
                            std::int64_t& hi) noexcept {
    // Mirror of DosSchedule._instant_ranges, operation for operation (the end
    // is start + length, as DosSchedule.ends computes it).
    const double lo_clip = 1.0, hi_clip = static_cast<double>(steps) + 1.0;
    const double us = start / delta_t;
    const double ue = (start + length) / delta_t;
    double first = std::ceil(us - kGridTol);
    double stop = std::ceil(ue - kGridTol);
    const double near = std::nearbyint(us);  // numpy.rint: round half to even
    const bool pulse_hit = std::fabs(near - us) <= kGridTol;
    if (pulse_hit && stop <= first) stop = first + 1.0;
    stop = std::max(stop, first);
    const double lo_instant = std::min(std::max(first, lo_clip), hi_clip);
    const double hi_instant = std::min(std::max(stop, lo_clip), hi_clip);
    if (!(hi_instant > lo_instant)) return false;
    lo = static_cast<std::int64_t>(lo_instant);
    hi = static_cast<std::int64_t>(hi_instant);
    return true;
  }

  /// First instant k in 0..steps where the events disagree with mask[k]
  /// (dos.py's DosSchedule.jammed), or -1 when they agree everywhere.
  std::int64_t first_disagreement(const bool* mask, std::int64_t steps) const;

  /// The per-instant mask out[0..steps] of the events: DosSchedule.jammed's
  /// mask (the same rule, operation for operation), without NumPy.
  void mask(std::int64_t steps, bool* out) const;

  /// Restarts the sweep before instant 0.
  void rewind() noexcept {
    next_ = 0;
    active_ = 0;
    processed_ = 0;
  }

  /// Processes every event that takes effect at or before instant k (k must
  /// not decrease between calls) and returns whether instant k is jammed.
  bool advance_to(std::int64_t k) noexcept {
    while (next_ < events_.size() && events_[next_].instant <= k) {
      active_ += events_[next_].on ? 1 : -1;
      ++next_;
      ++processed_;
    }
    return active_ > 0 && k > 0;  // instant 0 carries no transmission attempt
  }

  const std::vector<DosEvent>& events() const noexcept { return events_; }
  /// Number of events processed so far by advance_to().
  std::size_t processed() const noexcept { return processed_; }

 private:
  std::vector<DosEvent> events_;
  std::size_t next_ = 0;
  std::int64_t active_ = 0;
  std::size_t processed_ = 0;
};

}  // namespace qcdos::host
