// Wall time of qcdos::host::run_network (shared mode, n = 2, degree 4, no DoS)
// writing a full trace into fresh output buffers (as every simulate() call
// does: NumPy allocates them) or into buffers touched beforehand, to separate
// the kernel from the cost of first-touch page faults.
//   ./first_touch N STEPS THREADS PRETOUCH(0|1) [RECORD(all|x)]   prints the best of 3 runs
// RECORD x: only x and overflow for every instant (simulate(record=("x",))),
// xhat, xtilde, u, z in two-row scratch buffers. Also prints the best time of
// state_moments over the x array (what Trace.resolution_lost needs).
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <cmath>
#include <vector>
#include <memory>
#include <algorithm>
#include "qcdos_host/simulator.hpp"
int main(int argc, char** argv) {
  if (argc < 5) return 2;
  const long N = atol(argv[1]), steps = atol(argv[2]); const int threads = atoi(argv[3]); const bool pretouch = atoi(argv[4]) != 0;
  const bool all = argc < 6 || std::strcmp(argv[5], "x") != 0;
  const double h=0.1, A[4] = {cos(h), sin(h), -sin(h), cos(h)}, B[4] = {h,0,0,h}, C[2] = {1, 0};
  const double F[2] = {0.5, 0.1}, K[4] = {0.2, 0, 0, 0.2};
  std::vector<std::int64_t> indptr(N + 1), indices;
  for (long i = 0; i < N; ++i) { long nb[4] = {(i + N - 2) % N, (i + N - 1) % N, (i + 1) % N, (i + 2) % N}; std::sort(nb, nb + 4); for (long j : nb) indices.push_back(j); indptr[i + 1] = indices.size(); }
  std::vector<double> weights(indices.size(), 1.0), x0(2 * N);
  for (long i = 0; i < N; ++i) { x0[2*i] = std::sin(0.37 * i); x0[2*i+1] = std::cos(0.11 * i); }
  std::unique_ptr<bool[]> jam(new bool[steps + 1]()); 
  qcdos::host::SimProblem p; p.n = 2; p.w = 2; p.v = 1; p.N = N; p.A = A; p.B = B; p.C = C; p.F = F; p.K = K;
  p.gamma1 = 0.97; p.gamma2 = 1.4; p.theta0 = 2.0; p.sigma = 0.5; p.R = 20;
  p.indptr = indptr.data(); p.indices = indices.data(); p.weights = weights.data(); p.x0 = x0.data();
  p.steps = steps; p.delta_t = 0.1; p.jammed = jam.get(); p.intervals = nullptr; p.n_intervals = 0; p.mode = qcdos::host::SimMode::shared; p.threads = threads;
  double no_intervals[2] = {0, 0};
  p.intervals = no_intervals;
  double best = 1e300, best_moments = 1e300;
  int used = 0;
  for (int rep = 0; rep < 3; ++rep) {
  const std::size_t S = steps + 1, Sk = all ? S : 2;  // Sk: rows of xhat, xtilde, u, z
  double* x = (double*)malloc(S*N*2*8); double* xh = (double*)malloc(Sk*N*2*8); double* xt = (double*)malloc(Sk*N*2*8); double* u = (double*)malloc(Sk*N*2*8);
  std::int32_t* z = (std::int32_t*)malloc(Sk*N*2*4); bool* ov = (bool*)malloc(S*N);
  std::vector<double> th(S); std::unique_ptr<bool[]> jo(new bool[S]); std::vector<std::int64_t> pd(S), sm(S), cm(S);
  if (pretouch) { memset(x,0,S*N*16); memset(xh,0,Sk*N*16); memset(xt,0,Sk*N*16); memset(u,0,Sk*N*16); memset(z,0,Sk*N*8); memset(ov,0,S*N); }
  qcdos::host::SimOutputs<double> o; o.x = x; o.xhat = xh; o.xtilde = xt; o.u = u; o.theta = th.data(); o.z = z; o.jammed = jo.get(); o.overflow = ov; o.partial_deliveries = pd.data(); o.sync_mismatches = sm.data(); o.copy_mismatches = cm.data();
  o.keep_xhat = o.keep_xtilde = o.keep_u = o.keep_z = all;
  auto t0 = std::chrono::steady_clock::now();
  const qcdos::host::SimReport r = qcdos::host::run_network(p, o);
  auto t1 = std::chrono::steady_clock::now();
  if (r.status != qcdos::host::SimStatus::ok) return 1;
  best = std::min(best, std::chrono::duration<double>(t1 - t0).count());
  if (std::getenv("FT_VERBOSE")) printf("rep %d: %.6f\n", rep, std::chrono::duration<double>(t1 - t0).count());
  used = r.threads;
  std::vector<double> hi(S * 2), lo(S * 2), mean(S * 2);
  auto t2 = std::chrono::steady_clock::now();
  qcdos::host::state_moments(x, S, N, 2, hi.data(), lo.data(), mean.data(), threads);
  best_moments = std::min(best_moments, std::chrono::duration<double>(std::chrono::steady_clock::now() - t2).count());
  free(x); free(xh); free(xt); free(u); free(z); free(ov);
  }
  printf("threads=%d pretouch=%d record=%s seconds=%.6f moments_seconds=%.6f\n", used, pretouch ? 1 : 0,
         all ? "all" : "x", best, best_moments);
  return 0;
}
