// The instant loop of both simulator modes: k = 1..steps over a team of
// threads, each with a contiguous range of agents, the barriers between the
// phases, and the failure a serial run would report.
//
// A mode supplies a Worker per thread (Mode::worker(t, team)) whose calls
// read in the paper's order (Section III-A, synchronous sampling):
//
//   transmit(k)      2. plant step, measurement, observer, encoder: every
//                       packet of instant k is formed before any delivery
//   ─ barrier ─         (deliveries read every sender's packet)
//   close(k)         3. deliveries (none if k is jammed), 4. decoders, θ and
//                       the control u(k), 5. recording
//   ─ barrier ─         only if Mode::kBarrierAfterClose (the next transmit
//                       reads what other threads' close wrote)
//   end_instant(k)      per-thread bookkeeping after instant k
//   finish()            after the last instant
//
// A mode may fuse work into a phase where the order allows it (faithful mode
// checks instant k−1's decoder copies inside transmit(k): one pass over the
// agents instead of two). transmit and close return a PhaseError; if any
// thread's phase failed, all threads stop after that phase's barrier.
#pragma once

#include <cstdint>
#include <vector>

#include "qcdos/status.hpp"
#include "thread_team.hpp"

namespace qcdos::host::detail {

/// A firmware call that failed inside the loop (what == nullptr: none).
struct PhaseError {
  const char* what = nullptr;  ///< the failing firmware call
  Status status = Status::ok;
  std::int64_t agent = -1;
};

/// The failure a serial run reports: the earliest instant, then the lowest agent.
struct InstantFailure {
  PhaseError error;
  std::int64_t instant = -1;
  bool failed() const noexcept { return error.what != nullptr; }
  bool before(const InstantFailure& other) const noexcept {
    return !other.failed() || instant < other.instant || (instant == other.instant && error.agent < other.error.agent);
  }
};

/// Runs instants 1..steps of `mode` on `team` threads (team becomes 1 if no
/// thread could be started) and returns the first failure, if any.
template <class Mode>
InstantFailure run_instants(Mode& mode, std::int64_t steps, int& team) {
  SpinBarrier barrier(team);
  // One thread (every run of a batch worker, every small network): its failure
  // slot on the stack, so that a run allocates nothing here.
  InstantFailure single;
  std::vector<InstantFailure> several(team > 1 ? static_cast<std::size_t>(team) : 0);
  InstantFailure* const failures = team > 1 ? several.data() : &single;
  auto instants = [&](int t) {
    typename Mode::Worker worker = mode.worker(t, team);
    // All threads stop together, after the phase in which any of them failed.
    auto stop_after_phase = [&](const PhaseError& e, std::int64_t k) {
      if (e.what != nullptr) failures[t] = InstantFailure{e, k};
      return team > 1 ? barrier.arrive_and_wait_any(e.what != nullptr) : e.what != nullptr;
    };
    for (std::int64_t k = 1; k <= steps; ++k) {
      if (stop_after_phase(worker.transmit(k), k)) return;
      const PhaseError closed = worker.close(k);
      if constexpr (Mode::kBarrierAfterClose) {
        if (stop_after_phase(closed, k)) return;
      } else if (closed.what != nullptr) {  // a mode without that barrier never fails in close()
        failures[t] = InstantFailure{closed, k};
        return;
      }
      worker.end_instant(k);
    }
    worker.finish();
  };
  run_on_team(team, instants);
  InstantFailure first;
  for (int t = 0; t < team; ++t)
    if (failures[t].failed() && failures[t].before(first)) first = failures[t];
  return first;
}

}  // namespace qcdos::host::detail
