// The threads of one run: a spinning barrier that also ORs a per-thread flag
// (the collective "someone failed: stop"), a team launcher that falls back to
// one thread when no more can be started, and the team size rule.
// Host only (std::thread).
#pragma once

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

#include "qcdos/uniform_quantizer.hpp"  // QCDOS_QUANTIZER_SSE2 (_mm_pause)

namespace qcdos::host::detail {

/// Barrier for the few threads of one run, which meet once (shared mode) or
/// twice (faithful) per instant, thousands of times per run, microseconds apart:
/// spin on a generation counter with the CPU's pause hint, then yield, so that
/// an oversubscribed machine is not starved by the waiting thread.
class SpinBarrier {
 public:
  explicit SpinBarrier(int count) noexcept : count_(count) {}
  void arrive_and_wait() noexcept { (void)arrive_and_wait_any(false); }

  /// Also returns the OR of every thread's `flag` for this crossing, the same
  /// value for all of them: a collective decision (e.g. "someone failed: stop")
  /// that a fast thread's next phase cannot change before a slow one reads it.
  bool arrive_and_wait_any(bool flag) noexcept {
    const unsigned generation = generation_.load(std::memory_order_acquire);
    if (flag) pending_.store(true, std::memory_order_relaxed);
    if (waiting_.fetch_add(1, std::memory_order_acq_rel) + 1 == count_) {
      // Last to arrive: every flag is in (the acq_rel counter orders them).
      // The result of this crossing lives in the slot of its parity until
      // the crossing after next, which no thread can reach before reading it.
      results_[generation % 2] = pending_.exchange(false, std::memory_order_relaxed);
      waiting_.store(0, std::memory_order_relaxed);
      generation_.store(generation + 1, std::memory_order_release);
      return results_[generation % 2];
    }
    wait_for(generation);
    return results_[generation % 2];
  }

 private:
  void wait_for(unsigned generation) const noexcept {
    for (int spin = 0; generation_.load(std::memory_order_acquire) == generation; ++spin) {
      if (spin < 4000) {
#if QCDOS_QUANTIZER_SSE2
        _mm_pause();
#endif
      } else {
        std::this_thread::yield();
      }
    }
  }

  const int count_;
  std::atomic<int> waiting_{0};
  std::atomic<unsigned> generation_{0};
  std::atomic<bool> pending_{false};
  bool results_[2] = {false, false};  ///< written by the last arriver before the release store
};

/// Runs body(t) for t = 0 … team − 1, t = 0 on the calling thread, and
/// returns when all are done. If a thread cannot be started, none runs: team
/// becomes 1 and body(0) does all the work (the bodies derive their ranges
/// from `team`, and skip their barriers when it is 1).
template <class Body>
void run_on_team(int& team, Body& body) {
  if (team > 1) {
    std::vector<std::thread> workers;
    std::atomic<int> go{0};  // 1: run, −1: a thread could not be started
    try {
      for (int t = 1; t < team; ++t)
        workers.emplace_back([&body, &go, t] {
          int g;
          while ((g = go.load(std::memory_order_acquire)) == 0) std::this_thread::yield();
          if (g > 0) body(t);
        });
    } catch (...) {  // std::system_error: no more threads
      go.store(-1, std::memory_order_release);
      for (auto& th : workers) th.join();
      team = 1;
    }
    if (team > 1) {
      go.store(1, std::memory_order_release);
      body(0);
      for (auto& th : workers) th.join();
      return;
    }
  }
  body(0);
}

/// Threads for an instant loop over N agents: at most `requested`, and at
/// least 512 agents each (below that the barriers cost more than they save).
inline int team_size(int requested, std::int64_t N) noexcept {
  return static_cast<int>(std::max<std::int64_t>(1, std::min<std::int64_t>(requested, N / 512)));
}

}  // namespace qcdos::host::detail
