// The benchmark problem shared by sim_loop.cpp and faithful_floor.cpp: n = 2,
// w = 2, v = 1, degree 4 (ring with chords i±1, i±2), unit weights, double,
// every fifth instant jammed (or none: jammed instants skip the deliveries and
// the control, so they are cheaper), and trace buffers for every instant.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <vector>

#include "qcdos_host/simulator.hpp"

struct RingProblem {
  static constexpr double A[4] = {1.1162, 0.1109, 0.2218, 1.1162}, B[4] = {0.1052, 0.0053, 0, 0.1052},
                          C[2] = {1, 2}, F[2] = {0.2757, 0.2134}, K[4] = {1.0, 0, 0, 1.0};  // row-major
  long N, steps;
  std::vector<std::int64_t> indptr, indices;
  std::vector<double> weights, x0, intervals;
  std::unique_ptr<bool[]> jam;
  qcdos::host::SimProblem p;

  RingProblem(long N_, long steps_, bool shared, bool dos = true)
      : N(N_), steps(steps_), indptr(N_ + 1), jam(new bool[steps_ + 1]) {
    for (long i = 0; i < N; ++i) {
      long nb[4] = {(i + N - 2) % N, (i + N - 1) % N, (i + 1) % N, (i + 2) % N};
      std::sort(nb, nb + 4);
      for (long j : nb) indices.push_back(j);
      indptr[i + 1] = static_cast<std::int64_t>(indices.size());
    }
    weights.assign(indices.size(), 1.0);
    x0.resize(2 * N);
    for (long i = 0; i < N; ++i) {
      x0[2 * i] = std::sin(0.37 * i);
      x0[2 * i + 1] = std::cos(0.11 * i);
    }
    const double dt = 0.1;
    for (long k = 0; k <= steps; ++k) {
      jam[k] = dos && k > 0 && k % 5 == 0;
      if (jam[k]) {
        intervals.push_back((k - 0.5) * dt);
        intervals.push_back(dt);
      }
    }
    p.n = 2; p.w = 2; p.v = 1; p.N = N;
    p.A = A; p.B = B; p.C = C; p.F = F; p.K = K;
    p.gamma1 = 0.85; p.gamma2 = 1.4; p.theta0 = 2.0; p.sigma = 0.5; p.R = 1000;
    p.indptr = indptr.data(); p.indices = indices.data(); p.weights = weights.data(); p.x0 = x0.data();
    p.steps = steps; p.delta_t = dt; p.jammed = jam.get();
    p.intervals = intervals.data(); p.n_intervals = static_cast<std::int64_t>(intervals.size() / 2);
    p.mode = shared ? qcdos::host::SimMode::shared : qcdos::host::SimMode::faithful;
    const char* simd = std::getenv("QCDOS_SIMD");  // as the bindings do: "baseline" forces the SSE2 copy
    p.simd_baseline = simd != nullptr && std::strcmp(simd, "baseline") == 0;
  }
};

/// Trace buffers for every instant 0..steps of a RingProblem.
struct RingTrace {
  std::vector<double> x, xh, xt, u, th;
  std::vector<std::int32_t> z;
  std::unique_ptr<bool[]> jo, ov;
  std::vector<std::int64_t> pd, sm, cm;
  qcdos::host::SimOutputs<double> o;

  RingTrace(long N, long steps) {
    const std::size_t S = static_cast<std::size_t>(steps + 1);
    x.assign(S * N * 2, 0.0); xh = x; xt = x; u = x; th.assign(S, 0.0);
    z.assign(S * N * 2, 0);
    jo.reset(new bool[S]()); ov.reset(new bool[S * N]());
    pd.assign(S, 0); sm = pd; cm = pd;
    o.x = x.data(); o.xhat = xh.data(); o.xtilde = xt.data(); o.u = u.data(); o.theta = th.data(); o.z = z.data();
    o.jammed = jo.get(); o.overflow = ov.get(); o.partial_deliveries = pd.data(); o.sync_mismatches = sm.data();
    o.copy_mismatches = cm.data();
  }
};
