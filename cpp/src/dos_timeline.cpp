#include "qcdos_host/dos_timeline.hpp"

#include <algorithm>
#include <cmath>

namespace qcdos::host {

bool DosTimeline::build(const double* intervals, std::int64_t count, double delta_t, std::int64_t steps) {
  events_.clear();
  rewind();
  if (!(delta_t > 0.0) || !std::isfinite(delta_t) || count < 0 || steps < 0) return false;
  if (count > 0 && intervals == nullptr) return false;
  events_.reserve(static_cast<std::size_t>(2 * count));
  for (std::int64_t q = 0; q < count; ++q) {
    const double start = intervals[2 * q], length = intervals[2 * q + 1];
    if (!std::isfinite(start) || !std::isfinite(length) || start < 0.0 || length < 0.0) {
      events_.clear();
      return false;
    }
    std::int64_t lo = 0, hi = 0;
    if (!instant_range(start, length, delta_t, steps, lo, hi)) continue;  // jams nothing within 1..steps
    events_.push_back(DosEvent{lo, start, true});
    events_.push_back(DosEvent{hi, start + length, false});
  }
  // Time order; at equal instants the order does not matter (a counter of
  // active intervals is kept), but a stable rule keeps the event log readable.
  const auto earlier = [](const DosEvent& a, const DosEvent& b) {
    if (a.instant != b.instant) return a.instant < b.instant;
    return !a.on && b.on;  // off before on
  };
  // Sorted disjoint intervals (every DosSchedule, every mask's runs) give
  // events in order already: no sort, and no temporary buffer of stable_sort
  // (a heap allocation per run of a batch).
  if (!std::is_sorted(events_.begin(), events_.end(), earlier)) std::stable_sort(events_.begin(), events_.end(), earlier);
  return true;
}

std::int64_t DosTimeline::first_disagreement(const bool* mask, std::int64_t steps) const {
  // advance_to's sweep on local counters: no copy of the events (a batch
  // checks every run's mask, and a copy would be a heap allocation per run).
  std::size_t next = 0;
  std::int64_t active = 0;
  for (std::int64_t k = 0; k <= steps; ++k) {
    while (next < events_.size() && events_[next].instant <= k) active += events_[next++].on ? 1 : -1;
    if ((active > 0 && k > 0) != mask[k]) return k;
  }
  return -1;
}

void DosTimeline::mask(std::int64_t steps, bool* out) const {
  std::size_t next = 0;
  std::int64_t active = 0;
  for (std::int64_t k = 0; k <= steps; ++k) {
    while (next < events_.size() && events_[next].instant <= k) active += events_[next++].on ? 1 : -1;
    out[k] = active > 0 && k > 0;
  }
}

}  // namespace qcdos::host
