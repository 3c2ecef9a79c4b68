// run_network's fixed-size kernels allocate nothing inside the instant loop: a
// counting global operator new around whole runs of 10 and of 30 instants
// gives the same count (the allocations are setup: agents, tables, per-thread
// tallies), for faithful and shared mode, one and two threads, dropped
// packets (the recovery protocol's refreshes) and wire bytes. (benchmarks/sim_loop.cpp reports the same count; this keeps
// it checked.)
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "check.hpp"
#include "qcdos_host/batch.hpp"
#include "counting_new.hpp"
#include "ring_problem.hpp"

struct Variant {
  const char* name;
  bool shared;
  int threads;
  bool drops;  ///< lose some packets (every 7th receiver's first link, every 3rd instant): the recovery path
  bool wire_bytes;
};

// Allocations made by one run_network call of `steps` instants.
long allocations(const Variant& v, long N, long steps, std::string& kernel) {
  RingProblem ring(N, steps, v.shared);
  ring.p.threads = v.threads;
  std::vector<std::int64_t> drops;  // built before the run: (k, sender, receiver), sorted by (k, receiver, sender)
  if (v.drops)
    for (long k = 1; k <= steps; k += 3)
      for (long i = 0; i < N; i += 7) drops.insert(drops.end(), {k, ring.indices[ring.indptr[i]], i});
  ring.p.drops = drops.data();
  ring.p.n_drops = static_cast<std::int64_t>(drops.size() / 3);
  ring.p.wire_bytes = v.wire_bytes;
  RingTrace trace(N, steps);
  const long before = qcdos_test::allocations.load();
  const qcdos::host::SimReport rep = qcdos::host::run_network(ring.p, trace.o);
  const long made = qcdos_test::allocations.load() - before;
  QCDOS_CHECK(rep.status == qcdos::host::SimStatus::ok);
  kernel = rep.kernel;
  // the report's strings may allocate; they are built before the loop or after it
  return made;
}

// Allocations made by one run_batch_masks call of `runs` runs (one worker, shared
// mode, N = 5 on a ring, 40 instants, masks with a jammed instant at k = 3 + r % 7);
// `summaries` receives the runs' summaries.
long batch_allocations(long runs, std::vector<qcdos::host::RunSummary>& summaries,
                       std::vector<qcdos::host::RunSummary>& reference) {
  const long steps = 40, N = 5;
  RingProblem ring(N, steps, true, false);
  std::vector<char> masks(static_cast<std::size_t>(runs * (steps + 1)), 0);
  for (long r = 0; r < runs; ++r) masks[r * (steps + 1) + 3 + r % 7] = 1;
  const bool* rows = reinterpret_cast<const bool*>(masks.data());
  qcdos::host::BatchReport report;
  const long before = qcdos_test::allocations.load();
  qcdos::host::run_batch_masks(ring.p, rows, nullptr, static_cast<std::size_t>(runs), false, report, summaries, 1,
                               1e-2);
  const long made = qcdos_test::allocations.load() - before;
  QCDOS_CHECK_EQ(report.failed_run, -1);
  QCDOS_CHECK(report.first.kernel == "shared<double,2,2,1>");
  // The same runs one by one through run_batch (run_network per run, scratch
  // outputs): every summary the same bits.
  std::vector<std::vector<double>> intervals(static_cast<std::size_t>(runs));
  std::vector<qcdos::host::SimProblem> problems(static_cast<std::size_t>(runs), ring.p);
  for (long r = 0; r < runs; ++r) {
    problems[r].jammed = rows + r * (steps + 1);
    qcdos::host::mask_intervals(problems[r].jammed, steps, ring.p.delta_t, intervals[r]);
    problems[r].intervals = intervals[r].data();
    problems[r].n_intervals = static_cast<std::int64_t>(intervals[r].size() / 2);
  }
  std::vector<qcdos::host::SimReport> reports;
  qcdos::host::run_batch(problems, std::vector<qcdos::host::SimOutputs<double>>{}, reports, reference, 1, 1e-2);
  return made;
}

int main() {
  const long probe = qcdos_test::allocations.load();
  // Through a volatile pointer: at -O2 GCC may elide a `delete new int` pair
  // (new-expression elision), and the probe would count nothing.
  int* volatile probe_pointer = new int(1);
  delete probe_pointer;
  QCDOS_CHECK_EQ(qcdos_test::allocations.load() - probe, 1);  // the counter really counts

  const Variant variants[] = {
      {"faithful", false, 1, false, false}, {"faithful, 2 threads", false, 2, false, false},
      {"faithful, dropped packets", false, 1, true, false}, {"faithful, dropped packets, wire bytes", false, 1, true, true},
      {"faithful, wire bytes", false, 1, false, true}, {"shared", true, 1, false, false},
      {"shared, 2 threads", true, 2, false, false},
  };
  const long N = 1100;  // >= 2 x 512 agents: two threads really run
  for (const Variant& v : variants) {
    std::string kernel10, kernel30;
    const long a10 = allocations(v, N, 10, kernel10), a30 = allocations(v, N, 30, kernel30);
    if (a10 != a30) std::printf("%s (%s): %ld allocations at 10 instants, %ld at 30\n", v.name, kernel10.c_str(), a10, a30);
    QCDOS_CHECK_EQ(a10, a30);
    QCDOS_CHECK(a10 > 0);  // setup does allocate: the count covers the call
    QCDOS_CHECK(kernel10.find("X") == std::string::npos);  // a fixed-size kernel ran (Dynamic would be "X")
  }
  // A batch worker keeps its setup (NetworkRunner) and scratch from run to run:
  // 10 and 30 runs make the same number of allocations (the setup's), and
  // every run's summary equals the one run_network's trace gives.
  std::vector<qcdos::host::RunSummary> s10, s30, r10, r30;
  const long b10 = batch_allocations(10, s10, r10), b30 = batch_allocations(30, s30, r30);
  if (b10 != b30) std::printf("run_batch_masks: %ld allocations for 10 runs, %ld for 30\n", b10, b30);
  QCDOS_CHECK_EQ(b10, b30);
  for (std::size_t r = 0; r < s30.size(); ++r) {
    QCDOS_CHECK(std::memcmp(&s30[r].disagreement_final, &r30[r].disagreement_final, sizeof(double)) == 0);
    QCDOS_CHECK(std::memcmp(&s30[r].theta_min, &r30[r].theta_min, sizeof(double)) == 0);
    QCDOS_CHECK_EQ(s30[r].max_index, r30[r].max_index);
    QCDOS_CHECK_EQ(s30[r].overflow_count, r30[r].overflow_count);
    QCDOS_CHECK_EQ(s30[r].last_resolved, r30[r].last_resolved);
    QCDOS_CHECK_EQ(s30[r].resolution_lost_from, r30[r].resolution_lost_from);
  }
  QCDOS_TEST_MAIN_END();
}
