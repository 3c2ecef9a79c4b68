// The simulator's threaded instant loops (SimProblem::threads) under
// ThreadSanitizer: faithful mode (packet headers and serialised bytes) and
// shared mode on 2 and 3 threads must run without a data race report and give
// exactly the trace of the one-thread run. N odd: the shared kernel's last pair
// is padded; every 5th instant jammed. A firmware failure injected into one or
// two threads' ranges (QCDOS_TEST_FAULT_INJECTION, this build only) must stop
// every thread and be reported as the one-thread run reports it. Built twice:
// test_threads_no_simd (QCDOS_NO_SIMD) runs the portable paths that non-x86
// hosts use (scalar quantizer, Eigen shared kernel) against faithful mode.
// Runs that keep only x (SimOutputs::keep_* false: xhat, xtilde, u and z in
// two-row buffers the threads cycle through) must give the same x, θ,
// overflow flags and counters, without a race report either. The moments of
// x (state_moments), which shared mode computes on its threads during the run
// while faithful mode leaves them to a pass afterwards, must agree too.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>
#include <vector>

#include "check.hpp"
#include "qcdos/uniform_quantizer.hpp"  // QCDOS_QUANTIZER_SSE2
#include "qcdos_host/simulator.hpp"

namespace qcdos::host {
extern std::int64_t test_fail_agents[2];
extern std::int64_t test_fail_instant;
}  // namespace qcdos::host

namespace {

constexpr long kN = 1537, kSteps = 30;

struct Run {
  std::vector<double> x, xhat, xtilde, u, theta;
  std::vector<std::int32_t> z;
  std::unique_ptr<bool[]> jammed, overflow;
  std::vector<std::int64_t> partial, sync, copies;
  std::vector<double> hi, lo, mean;  // moments of x: filled during the run (shared mode) or by state_moments
  qcdos::host::SimReport report;

  /// The arrays every run keeps.
  bool same_kept(const Run& o) const {
    const std::size_t S = kSteps + 1;
    return x == o.x && theta == o.theta && std::memcmp(overflow.get(), o.overflow.get(), S * kN) == 0 &&
           partial == o.partial && sync == o.sync && copies == o.copies && hi == o.hi && lo == o.lo &&
           mean == o.mean;
  }
  bool operator==(const Run& o) const {
    return same_kept(o) && xhat == o.xhat && xtilde == o.xtilde && u == o.u && z == o.z;
  }
};

Run run(qcdos::host::SimMode mode, bool wire_bytes, int threads, bool keep_all = true) {
  static const double A[4] = {1.0, 0.1, -0.1, 1.0}, B[4] = {0.1, 0, 0, 0.1}, C[2] = {1, 0}, F[2] = {0.5, 0.1},
                      K[4] = {0.2, 0, 0, 0.2};
  static std::vector<std::int64_t> indptr(kN + 1), indices;
  static std::vector<double> weights, x0(2 * kN), intervals;
  static std::unique_ptr<bool[]> jam(new bool[kSteps + 1]());
  if (indices.empty()) {
    for (long i = 0; i < kN; ++i) {
      long nb[4] = {(i + kN - 7) % kN, (i + kN - 1) % kN, (i + 1) % kN, (i + 7) % kN};
      std::sort(nb, nb + 4);
      for (long j : nb) indices.push_back(j);
      indptr[i + 1] = static_cast<std::int64_t>(indices.size());
    }
    for (std::size_t e = 0; e < indices.size(); ++e) weights.push_back(e % 3 == 0 ? 1.5 : 1.0);
    for (long i = 0; i < kN; ++i) {
      x0[2 * i] = std::sin(0.37 * i);
      x0[2 * i + 1] = std::cos(0.11 * i);
    }
    for (long k = 1; k <= kSteps; ++k)
      if (k % 5 == 0) {
        jam[k] = true;
        intervals.push_back((k - 0.5) * 0.1);
        intervals.push_back(0.1);
      }
  }
  qcdos::host::SimProblem p;
  p.n = 2; p.w = 2; p.v = 1; p.N = kN;
  p.A = A; p.B = B; p.C = C; p.F = F; p.K = K;
  p.gamma1 = 0.9; p.gamma2 = 1.4; p.theta0 = 2.0; p.sigma = 0.5; p.R = 20;
  p.indptr = indptr.data(); p.indices = indices.data(); p.weights = weights.data(); p.x0 = x0.data();
  p.steps = kSteps; p.delta_t = 0.1; p.jammed = jam.get();
  p.intervals = intervals.data(); p.n_intervals = static_cast<std::int64_t>(intervals.size() / 2);
  p.mode = mode; p.wire_bytes = wire_bytes; p.threads = threads;
  const std::size_t S = kSteps + 1;
  Run r;
  const std::size_t rows = keep_all ? S : 2;  // of xhat, xtilde, u, z
  r.x.assign(S * kN * 2, 0); r.xhat.assign(rows * kN * 2, 0); r.xtilde = r.xhat; r.u = r.xhat; r.theta.assign(S, 0);
  r.z.assign(rows * kN * 2, 0);
  r.jammed.reset(new bool[S]()); r.overflow.reset(new bool[S * kN]());
  r.partial.assign(S, 0); r.sync = r.partial; r.copies = r.partial;
  qcdos::host::SimOutputs<double> o;
  o.x = r.x.data(); o.xhat = r.xhat.data(); o.xtilde = r.xtilde.data(); o.u = r.u.data(); o.theta = r.theta.data();
  o.z = r.z.data(); o.jammed = r.jammed.get(); o.overflow = r.overflow.get();
  o.partial_deliveries = r.partial.data(); o.sync_mismatches = r.sync.data(); o.copy_mismatches = r.copies.data();
  o.keep_xhat = o.keep_xtilde = o.keep_u = o.keep_z = keep_all;
  r.hi.assign(S * 2, 0); r.lo = r.hi; r.mean = r.hi;
  o.moments_hi = r.hi.data(); o.moments_lo = r.lo.data(); o.moments_mean = r.mean.data();
  r.report = qcdos::host::run_network(p, o);
  if (!r.report.moments_filled)
    qcdos::host::state_moments(r.x.data(), static_cast<std::int64_t>(S), kN, 2, r.hi.data(), r.lo.data(),
                               r.mean.data(), 1);
  return r;
}

}  // namespace

int main() {
  using qcdos::host::SimMode;
  const Run reference = run(SimMode::faithful, false, 1);
  QCDOS_CHECK(reference.report.status == qcdos::host::SimStatus::ok);
  QCDOS_CHECK_EQ(reference.report.threads, 1);
  for (int threads : {2, 3}) {
    for (bool bytes : {false, true}) {
      const Run f = run(SimMode::faithful, bytes, threads);
      QCDOS_CHECK(f.report.status == qcdos::host::SimStatus::ok);
      QCDOS_CHECK_EQ(f.report.threads, threads);
      QCDOS_CHECK(f == reference);
    }
    const Run s = run(SimMode::shared, false, threads);
    QCDOS_CHECK(s.report.status == qcdos::host::SimStatus::ok);
#if QCDOS_QUANTIZER_SSE2
    QCDOS_CHECK_EQ(s.report.threads, threads);
    QCDOS_CHECK(s.report.simd != "scalar");
#else
    // QCDOS_NO_SIMD (test_threads_no_simd): the Eigen kernel, one thread.
    QCDOS_CHECK_EQ(s.report.threads, 1);
    QCDOS_CHECK(s.report.simd == "scalar");
#endif
    QCDOS_CHECK(s == reference);  // shared == faithful, bit for bit (moments of x too)
    QCDOS_CHECK(s.report.moments_filled && !reference.report.moments_filled);  // during the run vs after it
    for (SimMode mode : {SimMode::faithful, SimMode::shared}) {
      const Run x_only = run(mode, false, threads, false);
      QCDOS_CHECK(x_only.report.status == qcdos::host::SimStatus::ok);
      QCDOS_CHECK_EQ(x_only.report.threads, mode == SimMode::faithful || QCDOS_QUANTIZER_SSE2 ? threads : 1);
      QCDOS_CHECK(x_only.same_kept(reference));
    }
  }
  // Injected failures: at instant 5, agents in the first, the last or two
  // threads' ranges; each run must return (no thread left at a barrier) with
  // the report of the one-thread run: the earliest instant, then the lowest
  // agent (agent cases[c][0] fails with invalid_argument, cases[c][1] with
  // dimension_mismatch, so the message says whose failure was kept).
  const std::int64_t cases[][2] = {{0, -1}, {kN - 1, -1}, {kN / 2 + 3, kN / 3}, {700, 1400}};
  for (const auto& agents : cases) {
    qcdos::host::test_fail_agents[0] = agents[0];
    qcdos::host::test_fail_agents[1] = agents[1];
    qcdos::host::test_fail_instant = 5;
    const Run serial = run(SimMode::faithful, false, 1);
    QCDOS_CHECK(serial.report.status == qcdos::host::SimStatus::firmware_error);
    QCDOS_CHECK_EQ(serial.report.instant, 5);
    const bool second_is_lower = agents[1] >= 0 && agents[1] < agents[0];
    QCDOS_CHECK(serial.report.message ==
                (second_is_lower ? "prepare: dimension_mismatch" : "prepare: invalid_argument"));
    for (int threads : {2, 3}) {
      const Run f = run(SimMode::faithful, false, threads);
      QCDOS_CHECK(f.report.status == qcdos::host::SimStatus::firmware_error);
      QCDOS_CHECK_EQ(f.report.instant, serial.report.instant);
      QCDOS_CHECK(f.report.message == serial.report.message);
    }
  }
  qcdos::host::test_fail_agents[0] = qcdos::host::test_fail_agents[1] = qcdos::host::test_fail_instant = -1;
  QCDOS_TEST_MAIN_END();
}
