// DoS families (see qcdos_host/dos_families.hpp).
#include "qcdos_host/dos_families.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

namespace qcdos::host {

namespace {

/// Uniform integer in [0, n), n ≥ 1, without modulo bias (rejection of the
/// lowest 2^64 mod n values).
std::uint64_t uniform_below(std::mt19937_64& rng, std::uint64_t n) {
  const std::uint64_t reject_below = (0 - n) % n;  // 2^64 mod n
  for (;;) {
    const std::uint64_t r = rng();
    if (r >= reject_below) return r % n;
  }
}

/// Uniform real in [0, 1) from the top 53 bits.
double uniform_unit(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

/// A uniform composition of `total` into `parts` positive parts (parts ≥ 1,
/// total ≥ parts): parts − 1 distinct cut points among 1..total−1 (Floyd's
/// sampling), written as the part sizes in `sizes`.
void composition(std::mt19937_64& rng, std::int64_t total, std::int64_t parts, std::vector<char>& marks,
                 std::vector<std::int64_t>& sizes) {
  const std::int64_t slots = total - 1, cuts = parts - 1;
  marks.assign(static_cast<std::size_t>(std::max<std::int64_t>(slots, 0)), 0);
  for (std::int64_t j = slots - cuts; j < slots; ++j) {
    const auto t = static_cast<std::int64_t>(uniform_below(rng, static_cast<std::uint64_t>(j + 1)));
    if (marks[t]) marks[j] = 1;
    else marks[t] = 1;
  }
  sizes.clear();
  std::int64_t last = 0;
  for (std::int64_t c = 0; c < slots; ++c)
    if (marks[c]) {
      sizes.push_back(c + 1 - last);
      last = c + 1;
    }
  sizes.push_back(total - last);
}

}  // namespace

std::string composition_masks(std::int64_t steps, std::int64_t jammed, std::int64_t bursts, const std::uint64_t* seeds,
                              std::int64_t count, bool* out) {
  if (steps < 0) return "steps must be >= 0";
  if (count < 0) return "count must be >= 0";
  if (jammed < 0 || jammed > steps) return "jammed instants must be in [0, steps]";
  if (bursts < 0) return "bursts must be >= 0";
  if ((bursts == 0) != (jammed == 0)) return "bursts is 0 exactly when jammed is 0";
  if (bursts > jammed) return "more bursts than jammed instants";
  const std::int64_t free = steps - jammed;
  if (bursts > free + 1) return "too few free instants to separate the bursts (need bursts - 1 <= steps - jammed)";
  const std::size_t width = static_cast<std::size_t>(steps + 1);
  std::vector<char> marks;
  std::vector<std::int64_t> runs, gaps;
  for (std::int64_t r = 0; r < count; ++r) {
    bool* m = out + static_cast<std::size_t>(r) * width;
    std::fill(m, m + width, false);
    if (bursts == 0) continue;
    std::mt19937_64 rng(seeds[r]);
    composition(rng, jammed, bursts, marks, runs);
    // Free instants into bursts + 1 gaps, the interior ones >= 1: a composition
    // of free + 2 into positive parts, minus one from the two outer gaps.
    composition(rng, free + 2, bursts + 1, marks, gaps);
    gaps.front() -= 1;
    gaps.back() -= 1;
    std::int64_t k = 1;
    for (std::int64_t q = 0; q < bursts; ++q) {
      k += gaps[q];
      for (std::int64_t i = 0; i < runs[q]; ++i) m[k++] = true;
    }
  }
  return {};
}

std::string periodic_masks(std::int64_t steps, std::int64_t period, std::int64_t on, std::int64_t phase,
                           const std::uint64_t* seeds, std::int64_t count, bool* out) {
  if (steps < 0) return "steps must be >= 0";
  if (count < 0) return "count must be >= 0";
  if (period < 1) return "period must be >= 1 instant";
  if (on < 0 || on > period) return "jammed instants per period must be in [0, period]";
  const std::size_t width = static_cast<std::size_t>(steps + 1);
  for (std::int64_t r = 0; r < count; ++r) {
    std::int64_t ph = phase;
    if (ph < 0) {
      std::mt19937_64 rng(seeds[r]);
      ph = static_cast<std::int64_t>(uniform_below(rng, static_cast<std::uint64_t>(period)));
    }
    ph %= period;
    bool* m = out + static_cast<std::size_t>(r) * width;
    m[0] = false;
    for (std::int64_t k = 1; k <= steps; ++k) m[k] = ((k - ph) % period + period) % period < on;
  }
  return {};
}

std::string budget_masks(std::int64_t steps, const DosBudget& b, const std::uint64_t* seeds, std::int64_t count,
                         bool* out) {
  if (steps < 0) return "steps must be >= 0";
  if (count < 0) return "count must be >= 0";
  if (!(b.delta_t > 0) || !std::isfinite(b.delta_t)) return "delta_t must be finite and > 0";
  if (!(b.eta >= 0) || !std::isfinite(b.eta)) return "eta must be finite and >= 0";
  if (!(b.kappa >= 0) || !std::isfinite(b.kappa)) return "kappa must be finite and >= 0";
  if (!(b.tau_D > 0)) return "tau_D must be > 0";
  if (!(b.T > 1)) return "T must be > 1 (Assumption 2)";
  if (!(b.p_start >= 0 && b.p_start <= 1)) return "p_start must be in [0, 1]";
  if (!(b.p_continue >= 0 && b.p_continue <= 1)) return "p_continue must be in [0, 1]";
  const double dt = b.delta_t, horizon = static_cast<double>(steps) * dt;
  const double rate = 1.0 / b.tau_D, frac = 1.0 / b.T;
  // Rounding tolerance of the two checks, far below one instant's worth.
  const double eta_tol = 1e-9 * std::max(1.0, b.eta), kappa_tol = 1e-9 * std::max(dt, b.kappa);
  const std::size_t width = static_cast<std::size_t>(steps + 1);
  for (std::int64_t r = 0; r < count; ++r) {
    std::mt19937_64 rng(seeds[r]);
    bool* m = out + static_cast<std::size_t>(r) * width;
    std::fill(m, m + width, false);
    // Assumption 1 (as DosSchedule.fit_eta): on the transitions h_0 < h_1 < ...
    // the excess of window [h_a, h_b] is (b + 1 − rate·h_b) + (rate·h_a − a);
    // `left` is the running max over a of the second term.
    double left = -std::numeric_limits<double>::infinity();
    std::int64_t transitions = 0;
    // Assumption 2 (as fit_kappa): sup over τ of |Ξ(τ, t)| − (t − τ)/T at the
    // current t, a Kadane scan over the one-instant segments [kΔ, (k+1)Δ).
    double run = 0.0;
    for (std::int64_t k = 1; k <= steps; ++k) {
      const double start = static_cast<double>(k) * dt;
      const double length = std::min(static_cast<double>(k + 1) * dt, horizon) - start;
      const bool continuing = m[k - 1];
      const double p = continuing ? b.p_continue : b.p_start;
      bool jam = p >= 1.0 || uniform_unit(rng) < p;
      double left_after = left;
      if (jam && !continuing) {  // a new off/on transition at h = kΔ
        const double h = start;
        left_after = std::max(left, rate * h - static_cast<double>(transitions));
        const double excess = static_cast<double>(transitions) + 1.0 - rate * h + left_after;
        if (excess > b.eta + eta_tol) jam = false;
      }
      const double run_after = jam ? std::max(run, 0.0) + length * (1.0 - frac) : run - length * frac;
      if (jam && run_after > b.kappa + kappa_tol) jam = false;
      if (jam) {
        m[k] = true;
        if (!continuing) {
          left = left_after;
          ++transitions;
        }
        run = run_after;
      } else {
        run -= length * frac;
      }
    }
  }
  return {};
}

}  // namespace qcdos::host
