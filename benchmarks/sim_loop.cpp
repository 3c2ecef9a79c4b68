// Instruction and allocation count of the host simulator's instant loop:
// qcdos::host::run_network for n = 2, w = 2, v = 1, degree 4 (ring with chords
// i±1, i±2), double, 20 % of instants jammed, faithful or shared mode.
//   ./sim_loop N STEPS MODE          prints the heap allocations made by the call
//   valgrind --tool=callgrind --instr-atstart=no ./sim_loop N STEPS MODE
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

#include "qcdos_host/simulator.hpp"

static std::atomic<long> g_allocs{0};
void* operator new(std::size_t n) {
  g_allocs.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

int main(int argc, char** argv) {
  const long N = argc > 1 ? std::atol(argv[1]) : 1000;
  const long steps = argc > 2 ? std::atol(argv[2]) : 100;
  const bool shared = argc > 3 && std::strcmp(argv[3], "shared") == 0;
  const double A[4] = {1.1162, 0.1109, 0.2218, 1.1162}, B[4] = {0.1052, 0.0053, 0, 0.1052}, C[2] = {1, 2};
  const double F[2] = {0.2757, 0.2134}, K[4] = {1.0, 0, 0, 1.0};
  std::vector<std::int64_t> indptr(N + 1), indices;
  for (long i = 0; i < N; ++i) {
    long nb[4] = {(i + N - 2) % N, (i + N - 1) % N, (i + 1) % N, (i + 2) % N};
    std::sort(nb, nb + 4);
    for (long j : nb) indices.push_back(j);
    indptr[i + 1] = indices.size();
  }
  std::vector<double> weights(indices.size(), 1.0), x0(2 * N);
  for (long i = 0; i < N; ++i) {
    x0[2 * i] = std::sin(0.37 * i);
    x0[2 * i + 1] = std::cos(0.11 * i);
  }
  const double dt = 0.1;
  std::unique_ptr<bool[]> jam(new bool[steps + 1]);
  std::vector<double> iv;
  for (long k = 0; k <= steps; ++k) {
    jam[k] = k > 0 && k % 5 == 0;
    if (jam[k]) {
      iv.push_back((k - 0.5) * dt);
      iv.push_back(dt);
    }
  }
  qcdos::host::SimProblem p;
  p.n = 2; p.w = 2; p.v = 1; p.N = N;
  p.A = A; p.B = B; p.C = C; p.F = F; p.K = K;
  p.gamma1 = 0.85; p.gamma2 = 1.4; p.theta0 = 2.0; p.sigma = 0.5; p.R = 1000;
  p.indptr = indptr.data(); p.indices = indices.data(); p.weights = weights.data(); p.x0 = x0.data();
  p.steps = steps; p.delta_t = dt; p.jammed = jam.get();
  p.intervals = iv.data(); p.n_intervals = static_cast<std::int64_t>(iv.size() / 2);
  p.mode = shared ? qcdos::host::SimMode::shared : qcdos::host::SimMode::faithful;
  const char* simd = std::getenv("QCDOS_SIMD");  // as the bindings do: "baseline" forces the SSE2 copy
  p.simd_baseline = simd != nullptr && std::strcmp(simd, "baseline") == 0;
  const std::size_t S = steps + 1;
  std::vector<double> x(S * N * 2), xh(S * N * 2), xt(S * N * 2), u(S * N * 2), th(S);
  std::vector<std::int32_t> z(S * N * 2);
  std::unique_ptr<bool[]> jo(new bool[S]), ov(new bool[S * N]);
  std::vector<std::int64_t> pd(S), sm(S), cm(S);
  qcdos::host::SimOutputs<double> o;
  o.x = x.data(); o.xhat = xh.data(); o.xtilde = xt.data(); o.u = u.data(); o.theta = th.data(); o.z = z.data();
  o.jammed = jo.get(); o.overflow = ov.get(); o.partial_deliveries = pd.data(); o.sync_mismatches = sm.data();
  o.copy_mismatches = cm.data();
  const long before = g_allocs.load();
  CALLGRIND_START_INSTRUMENTATION;
  qcdos::host::SimReport rep = qcdos::host::run_network(p, o);
  CALLGRIND_STOP_INSTRUMENTATION;
  const long allocs = g_allocs.load() - before;
  std::printf("N=%ld steps=%ld mode=%s status=%s kernel=%s allocations=%ld copy_mismatches=%lld theta=%g\n", N, steps,
              shared ? "shared" : "faithful", qcdos::host::to_string(rep.status), rep.kernel.c_str(), allocs,
              static_cast<long long>(cm[steps]), th[steps]);
  return rep.status == qcdos::host::SimStatus::ok ? 0 : 1;
}
