// run_network's fixed-size kernels allocate nothing inside the instant loop: a
// counting global operator new around whole runs of 10 and of 30 instants
// gives the same count (the allocations are setup: agents, tables, per-thread
// tallies), for faithful and shared mode, one and two threads, dropped
// packets (the recovery protocol's refreshes) and wire bytes. (benchmarks/sim_loop.cpp reports the same count; this keeps
// it checked.)
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "check.hpp"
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
  QCDOS_TEST_MAIN_END();
}
