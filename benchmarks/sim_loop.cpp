// Instruction and allocation count of the host simulator's instant loop:
// qcdos::host::run_network for n = 2, w = 2, v = 1, degree 4 (ring with chords
// i±1, i±2), double, 20 % of instants jammed (or none: "nodos"), faithful or
// shared mode.
//   ./sim_loop N STEPS MODE [nodos]  prints the heap allocations made by the call
//   valgrind --tool=callgrind --instr-atstart=no ./sim_loop N STEPS MODE [nodos]
// instruments only the run_network call (callgrind client requests). Run two
// step counts and take the difference to cancel setup (agents, timeline, ...).
#include <valgrind/callgrind.h>

#include <algorithm>
#include <atomic>
#include <memory>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <new>
#include <vector>

#include "ring_problem.hpp"

#include "counting_new.hpp"

int main(int argc, char** argv) {
  const long N = argc > 1 ? std::atol(argv[1]) : 1000;
  const long steps = argc > 2 ? std::atol(argv[2]) : 100;
  const bool shared = argc > 3 && std::strcmp(argv[3], "shared") == 0;
  const bool dos = !(argc > 4 && std::strcmp(argv[4], "nodos") == 0);  // default: every fifth instant jammed
  RingProblem ring(N, steps, shared, dos);
  RingTrace trace(N, steps);
  const qcdos::host::SimProblem& p = ring.p;
  const qcdos::host::SimOutputs<double>& o = trace.o;
  const long before = g_allocs.load();
  CALLGRIND_START_INSTRUMENTATION;
  qcdos::host::SimReport rep = qcdos::host::run_network(p, o);
  CALLGRIND_STOP_INSTRUMENTATION;
  const long allocs = g_allocs.load() - before;
  std::printf("N=%ld steps=%ld mode=%s status=%s kernel=%s allocations=%ld copy_mismatches=%lld theta=%g\n", N, steps,
              shared ? "shared" : "faithful", qcdos::host::to_string(rep.status), rep.kernel.c_str(), allocs,
              static_cast<long long>(trace.cm[steps]), trace.th[steps]);
  return rep.status == qcdos::host::SimStatus::ok ? 0 : 1;
}
