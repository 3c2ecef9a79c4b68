// DoS families as study axes: generators of many per-instant masks at once.
//
// A mask is steps + 1 bools, mask[k] = the transmission attempt at instant k
// fails; mask[0] is always false (no attempt at k = 0). Mask r of a call is
// drawn from std::mt19937_64(seeds[r]) alone, with the integer and real
// conversions written here (portable, unlike the std distributions), so a
// mask depends on its seed and parameters only, not on how many masks are
// generated together or in which order.
//
// Families
//   composition  exactly `jammed` jammed instants among 1..steps, in exactly
//                `bursts` maximal runs, uniform over all such masks (two
//                independent uniform compositions: the jammed instants into
//                `bursts` runs, the free ones into the gaps around them).
//                DosSchedule.from_steps of such a mask has n(0, steps·Δ) =
//                bursts and |Ξ(0, steps·Δ)| = jammed·Δ.
//   periodic     mask[k] = (k − phase) mod period < on, for k ≥ 1; a negative
//                phase draws the phase of each mask uniformly in [0, period).
//   budget       a random attacker that never breaks Assumptions 1 and 2 with
//                the given (η, τ_D, κ, T): instant by instant it starts a burst
//                with probability p_start (at a free instant) or continues one
//                with probability p_continue, whenever the budgets still allow
//                it (both 1: the greedy attacker that jams whenever it may).
//                The budgets are checked on the schedule DosSchedule.from_steps
//                builds (each jammed instant charged a full Δ, the windows
//                Δ ≤ τ ≤ t ≤ steps·Δ of DosSchedule.fit_eta / fit_kappa).
#pragma once

#include <cstdint>
#include <string>

namespace qcdos::host {

/// Fills out[r·(steps+1) .. ] for r < count. Returns an empty string, or what
/// is infeasible (out untouched then).
std::string composition_masks(std::int64_t steps, std::int64_t jammed, std::int64_t bursts, const std::uint64_t* seeds,
                              std::int64_t count, bool* out);

std::string periodic_masks(std::int64_t steps, std::int64_t period, std::int64_t on, std::int64_t phase,
                           const std::uint64_t* seeds, std::int64_t count, bool* out);

struct DosBudget {
  double eta = 0.0;      ///< transitions allowed beyond the average rate (Assumption 1)
  double tau_D = 1.0;    ///< average dwell time, seconds (> 0, may be +inf)
  double kappa = 0.0;    ///< DoS time allowed beyond the average fraction, seconds (Assumption 2)
  double T = 2.0;        ///< 1/T = average DoS fraction, T > 1 (may be +inf)
  double delta_t = 0.1;  ///< sampling period Δ, seconds
  double p_start = 1.0;
  double p_continue = 1.0;
};

std::string budget_masks(std::int64_t steps, const DosBudget& budget, const std::uint64_t* seeds, std::int64_t count,
                         bool* out);

}  // namespace qcdos::host
