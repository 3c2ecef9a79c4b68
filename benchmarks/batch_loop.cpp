// Instruction and allocation count of a batch of small runs: run_batch_masks
// on the paper's general example (N = 4, n = 2, w = 2, v = 1, double, shared
// mode), `runs` runs of `steps` instants, one DoS mask per run (random bursts
// from a fixed linear congruential generator, about a fifth of the instants
// jammed), on `threads` workers.
//   ./batch_loop RUNS [STEPS] [THREADS] [faithful]  prints the heap allocations and the time of the call
//   valgrind --tool=callgrind --instr-atstart=no ./batch_loop RUNS
// instruments only the run_batch_masks call. Two run counts and the difference
// give the cost of one run without the per-worker setup.
#include <valgrind/callgrind.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <vector>

#include "qcdos_host/batch.hpp"

#include "counting_new.hpp"

int main(int argc, char** argv) {
  const long runs = argc > 1 ? std::atol(argv[1]) : 1000;
  const long steps = argc > 2 ? std::atol(argv[2]) : 100;
  const unsigned threads = argc > 3 ? static_cast<unsigned>(std::atol(argv[3])) : 1;
  const bool faithful = argc > 4 && std::strcmp(argv[4], "faithful") == 0;
  // qcdos.examples.paper_general(): Section IV's general example.
  const double A[] = {1.1162, 0.1109, 0.2218, 1.1162}, B[] = {0.1052, 0.0053, 0.0, 0.1052}, C[] = {1.0, 2.0};
  const double F[] = {0.2757, 0.2134}, K[] = {4.2, 0.0, 0.0, 4.2};
  const std::int64_t indptr[] = {0, 3, 4, 5, 6}, indices[] = {1, 2, 3, 0, 0, 0};
  const double weights[] = {1, 1, 1, 1, 1, 1}, x0[] = {1.0, -0.6, -0.8, 0.9, 0.5, 1.0, -1.0, -0.4};
  const long S = steps + 1;
  std::vector<char> masks(static_cast<std::size_t>(runs * S), 0);
  std::uint64_t lcg = 12345;
  auto draw = [&lcg] { return (lcg = lcg * 6364136223846793005ULL + 1442695040888963407ULL) >> 33; };
  for (long r = 0; r < runs; ++r)
    for (long k = 1; k < S; ++k)
      if (draw() % 15 == 0)  // a burst of 1..5 instants
        for (long e = k + static_cast<long>(draw() % 5); k < S && k <= e; ++k) masks[r * S + k] = 1;
  qcdos::host::SimProblem p;
  p.n = 2, p.w = 2, p.v = 1, p.N = 4;
  p.A = A, p.B = B, p.C = C, p.F = F, p.K = K;
  p.gamma1 = 0.85, p.gamma2 = 1.4, p.theta0 = 0.8, p.sigma = 0.5, p.R = 5;
  p.indptr = indptr, p.indices = indices, p.weights = weights, p.x0 = x0;
  p.steps = steps, p.delta_t = 0.1;
  p.jammed = reinterpret_cast<const bool*>(masks.data());
  p.mode = faithful ? qcdos::host::SimMode::faithful : qcdos::host::SimMode::shared;
  qcdos::host::BatchReport report;
  std::vector<qcdos::host::RunSummary> sums;
  const long before = g_allocs.load();
  const auto t0 = std::chrono::steady_clock::now();
  CALLGRIND_START_INSTRUMENTATION;
  qcdos::host::run_batch_masks(p, reinterpret_cast<const bool*>(masks.data()), nullptr, static_cast<std::size_t>(runs),
                               false, report, sums, threads, 1e-2);
  CALLGRIND_STOP_INSTRUMENTATION;
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const long allocs = g_allocs.load() - before;
  double ratio_sum = 0;
  for (const auto& s : sums) ratio_sum += s.ratio;
  std::printf("runs=%ld steps=%ld threads=%u kernel=%s failed_run=%lld allocations=%ld seconds=%.6f runs_per_s=%.4g "
              "ratio_sum=%.17g\n",
              runs, steps, threads, report.first.kernel.c_str(), static_cast<long long>(report.failed_run), allocs,
              seconds, runs / seconds, ratio_sum);
  return report.failed_run < 0 ? 0 : 1;
}
