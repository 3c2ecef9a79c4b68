// DoS family generators (cpp/src/dos_families.cpp): exact counts, the gaps
// between bursts, reproducibility per seed, and the budgets of Assumptions 1
// and 2 checked by brute force over every window on the instant grid.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "check.hpp"
#include "qcdos_host/dos_families.hpp"

namespace {

using qcdos::host::budget_masks;
using qcdos::host::composition_masks;
using qcdos::host::DosBudget;
using qcdos::host::periodic_masks;

void compositions_have_exact_counts() {
  const std::int64_t steps = 50, jammed = 17, bursts = 6, count = 40;
  std::vector<std::uint64_t> seeds(count);
  for (std::int64_t r = 0; r < count; ++r) seeds[r] = 1000 + r;
  std::unique_ptr<bool[]> buf(new bool[static_cast<std::size_t>(count * (steps + 1))]());
  bool* out = buf.get();
  QCDOS_CHECK(composition_masks(steps, jammed, bursts, seeds.data(), count, out).empty());
  for (std::int64_t r = 0; r < count; ++r) {
    const bool* m = out + r * (steps + 1);
    QCDOS_CHECK(!m[0]);
    std::int64_t J = 0, Q = 0;
    for (std::int64_t k = 1; k <= steps; ++k) {
      J += m[k];
      Q += m[k] && !m[k - 1];
    }
    QCDOS_CHECK_EQ(J, jammed);
    QCDOS_CHECK_EQ(Q, bursts);
  }
  // Mask r depends on seeds[r] only.
  std::unique_ptr<bool[]> one(new bool[static_cast<std::size_t>(steps + 1)]());
  QCDOS_CHECK(composition_masks(steps, jammed, bursts, seeds.data() + 7, 1, one.get())
                  .empty());
  bool same = true;
  for (std::int64_t k = 0; k <= steps; ++k) same = same && one[k] == buf[7 * (steps + 1) + k];
  QCDOS_CHECK(same);
  // Tightest packing: bursts separated by exactly one free instant.
  std::uint64_t s = 3;
  std::unique_ptr<bool[]> tight(new bool[12]());
  QCDOS_CHECK(composition_masks(11, 6, 6, &s, 1, tight.get()).empty());
  for (int k = 1; k <= 11; ++k) QCDOS_CHECK_EQ(static_cast<int>(tight[k]), k % 2);
  // Infeasible requests are refused and leave the buffer alone.
  QCDOS_CHECK(!composition_masks(11, 6, 7, &s, 1, tight.get()).empty());
  QCDOS_CHECK(!composition_masks(10, 6, 6, &s, 1, tight.get()).empty());
  QCDOS_CHECK(!composition_masks(10, 0, 1, &s, 1, tight.get()).empty());
}

void periodic_pattern() {
  std::uint64_t s = 0;
  std::unique_ptr<bool[]> m(new bool[21]());
  QCDOS_CHECK(periodic_masks(20, 5, 2, 3, &s, 1, m.get()).empty());
  for (int k = 1; k <= 20; ++k) QCDOS_CHECK_EQ(static_cast<int>(m[k]), ((k - 3) % 5 + 5) % 5 < 2 ? 1 : 0);
  QCDOS_CHECK(!m[0]);
  QCDOS_CHECK(!periodic_masks(20, 0, 0, 0, &s, 1, m.get()).empty());
}

// Brute force over windows [a Δ, b Δ], 1 <= a <= b <= steps, of the schedule
// DosSchedule.from_steps builds (one interval [k0 Δ, (k1 + 1) Δ) per run of
// jammed instants, clipped to the horizon): the suprema of both assumptions
// are attained at interval starts and (clipped) ends, which lie on the grid.
bool within_budget(const bool* m, std::int64_t steps, const DosBudget& b) {
  const double dt = b.delta_t;
  for (std::int64_t a = 1; a <= steps; ++a)
    for (std::int64_t e = a; e <= steps; ++e) {
      std::int64_t n = 0, jammed_segments = 0;
      for (std::int64_t k = a; k <= e; ++k) n += m[k] && !m[k - 1];
      for (std::int64_t k = a; k < e; ++k) jammed_segments += m[k];  // [kΔ, (k+1)Δ) inside [aΔ, eΔ]
      const double span = static_cast<double>(e - a) * dt;
      if (static_cast<double>(n) > b.eta + span / b.tau_D + 1e-9) return false;
      if (static_cast<double>(jammed_segments) * dt > b.kappa + span / b.T + 1e-9) return false;
    }
  return true;
}

void budgets_are_kept() {
  const std::int64_t steps = 120, count = 12;
  std::vector<std::uint64_t> seeds(count);
  for (std::int64_t r = 0; r < count; ++r) seeds[r] = r;
  for (double p : {1.0, 0.5}) {
    DosBudget b;
    b.eta = 2.0;
    b.tau_D = 0.7;
    b.kappa = 0.45;
    b.T = 3.0;
    b.delta_t = 0.1;
    b.p_start = p;
    b.p_continue = p;
    std::unique_ptr<bool[]> buf(new bool[static_cast<std::size_t>(count * (steps + 1))]());
    bool* out = buf.get();
    QCDOS_CHECK(budget_masks(steps, b, seeds.data(), count, out).empty());
    std::int64_t jammed = 0;
    for (std::int64_t r = 0; r < count; ++r) {
      QCDOS_CHECK(within_budget(out + r * (steps + 1), steps, b));
      for (std::int64_t k = 0; k <= steps; ++k) jammed += out[r * (steps + 1) + k];
    }
    QCDOS_CHECK(jammed > 0);
  }
  DosBudget bad;
  bad.T = 1.0;
  std::uint64_t s = 0;
  std::unique_ptr<bool[]> m(new bool[11]());
  QCDOS_CHECK(!budget_masks(10, bad, &s, 1, m.get()).empty());
}

}  // namespace

int main() {
  compositions_have_exact_counts();
  periodic_pattern();
  budgets_are_kept();
  QCDOS_TEST_MAIN_END();
}
