// Shared mode's instant loop for a small network on one thread: every
// instant of a run in one call of the pair kernel (included by shared_mode.cpp
// only, after shared_kernels.hpp).
//
// run_instants calls advance(k) and control(k) once per instant; each call
// dispatches on the observer kind, the channel outcome, the SIMD copy and the
// degree, and copies the model's lane constants into its frame. On a network
// of a few agents (a batch worker's runs of the paper's 4-agent example) that
// fixed cost was as large as the agents' arithmetic. Here the dispatch and
// the copies are made once per run, and the instant loop runs the same
// per-pair code as the SharedLoop loops (pair_instant, coupling_of, the same
// products), in the same order: advance of every pair, then control of every
// pair. So the traces are the same bits.
#pragma once

#include <cstdint>
#include <type_traits>

#include "recorder.hpp"
#include "shared_kernels.hpp"
#include "simd_dispatch.hpp"

namespace qcdos::host::detail {

/// Below this many agents a one-thread run of the pair kernel takes
/// run_serial_pairs. Above it the per-instant calls cost nothing beside the
/// agents' work, and the large-network loops stay as they are measured.
inline constexpr std::int64_t kSerialLoopAgents = 64;

/// The row of one per-agent output array at instants k = 1, 2, … in turn
/// (SimOutputs::at): a kept array's row is k (or 1 from k = 1 on with
/// latest_only), another's is k % 2. `size`: the entries per row.
template <class T>
struct RowCursor {
  T* at;
  std::int64_t to_odd, to_even;  ///< the moves to an odd and to an even instant
  RowCursor(T* base, std::int64_t size, bool kept, bool latest_only) noexcept {
    const std::int64_t forward = kept && !latest_only ? size : 0, toggle = kept ? 0 : size;
    to_odd = forward + toggle;
    to_even = forward - toggle;
    at = base + size - to_odd;  // so that next(1) gives row 1, for every kind of array
  }
  QCDOS_ALWAYS_INLINE T* next(std::int64_t k) noexcept { return at += (k & 1) != 0 ? to_odd : to_even; }
};

#if QCDOS_QUANTIZER_SSE2

/// Instants 1..steps of `loop` (all agents, one thread). jammed[k], thetas[k]:
/// the run's plan (θ(k) from the DoS timeline). Vex: the AVX2 copy.
template <int N_, int W_, int V_, ObserverKind Kind, bool UnitWeights, bool Vex>
QCDOS_ALWAYS_INLINE void serial_pairs_body(const SharedLoop<double, N_, W_, V_>& loop, const SimOutputs<double>& out,
                                           const char* jammed, const double* thetas, std::int64_t steps) noexcept {
  using Loop = SharedLoop<double, N_, W_, V_>;
  using Pair = typename Loop::Pair;
  constexpr std::int64_t n = N_, w = W_;
  // The model's lane forms, copied once per run into this frame (see LoopModel).
  const PairModel<N_, W_, V_, Kind> m = loop.constants->template model<Kind>();
  const LaneMatrix<W_, N_> K = loop.constants->K;
  const LaneMatrix<N_, W_> B = loop.constants->B;
  const UniformQuantizer<double> quantizer = loop.model.quantizer();
  const double two_sigma = loop.model.two_sigma();
  Lanes<N_> bu_zero;  // B·0 (signed zeros, as zero_inputs forms it)
  PairArithmetic::product(bu_zero, B, Lanes<W_>{});
  const std::int64_t N = loop.N, full = N / 2;  // pairs [0, full) are whole
  Pair* const pairs = loop.pairs;
  const std::int64_t* const offsets = loop.offsets;
  const double* const weights = loop.weights;
  // The rows of instant k, as SimOutputs::at forms them, moved from instant
  // to instant instead of recomputed (and kept in locals: the loop's stores
  // through double* could alias `out`, so `out` would be reread every instant).
  const bool latest_only = out.latest_only;
  RowCursor<double> x_rows(out.x, N * n, true, latest_only), xhat_rows(out.xhat, N * n, out.keep_xhat, latest_only),
      xtilde_rows(out.xtilde, N * n, out.keep_xtilde, latest_only), u_rows(out.u, N * w, out.keep_u, latest_only);
  RowCursor<std::int32_t> z_rows(out.z, N * n, out.keep_z, latest_only);
  RowCursor<bool> overflow_rows(out.overflow, N, true, latest_only);
  for (std::int64_t k = 1; k <= steps; ++k) {
    double* const x = x_rows.next(k);
    bool* const overflow = overflow_rows.next(k);
    double* const xhat = xhat_rows.next(k);
    double* const xtilde = xtilde_rows.next(k);
    double* const u = u_rows.next(k);
    std::int32_t* const z = z_rows.next(k);
    const double theta_prev = thetas[k - 1];
    const Lane2 theta{_mm_set1_pd(theta_prev)}, step{_mm_set1_pd(theta_prev * two_sigma)};
    // advance(k): SharedLoop::advance_pairs_body.
    auto advance = [&](auto success) {
      constexpr bool Success = decltype(success)::value;
      for (std::int64_t p = 0; p < full; ++p)
        Loop::template pair_instant<Success, true, Vex>(m, quantizer, theta, step, pairs[p], x + 2 * p * n,
                                                        xhat + 2 * p * n, xtilde + 2 * p * n, z + 2 * p * n,
                                                        overflow + 2 * p);
      if (N % 2 != 0) {
        const std::int64_t i = N - 1;
        Loop::template pair_instant<Success, false, Vex>(m, quantizer, theta, step, pairs[full], x + i * n,
                                                         xhat + i * n, xtilde + i * n, z + i * n, overflow + i);
      }
    };
    if (jammed[k] != 0) {
      advance(std::false_type{});
      // control(k) jammed: u = 0, the input terms B·0 (control_jammed).
      for (std::int64_t p = 0; p < (N + 1) / 2; ++p) pairs[p].bu = bu_zero;
      const typename Loop::Input zero = Loop::Input::Zero();
      for (std::int64_t i = 0; i < N; ++i) put(u + i * w, zero);
    } else {
      advance(std::true_type{});
      // control(k): SharedLoop::control_pairs_loop over all agents, the
      // general link loop (Degree 0).
      const std::int64_t* o = offsets;
      const double* wt = weights;
      for (std::int64_t p = 0; p < full; ++p)
        loop.template control_pair<UnitWeights, 0, true>(xtilde, 2 * p, o, wt, K, B, pairs[p], u);
      if (N % 2 != 0) loop.template control_pair<UnitWeights, 0, false>(xtilde, N - 1, o, wt, K, B, pairs[full], u);
    }
    if (latest_only) {  // summary recording: the tallies of the row about to be reused
      SimOutputs<double> now = out;
      now.z = z;
      now.overflow = overflow;
      tally_latest(now, k, 0, N, n);
    }
  }
}

template <int N_, int W_, int V_, ObserverKind Kind, bool UnitWeights>
QCDOS_HOST_NOINLINE void serial_pairs_baseline(const SharedLoop<double, N_, W_, V_>& loop,
                                               const SimOutputs<double>& out, const char* jammed,
                                               const double* thetas, std::int64_t steps) noexcept {
  serial_pairs_body<N_, W_, V_, Kind, UnitWeights, false>(loop, out, jammed, thetas, steps);
}
#if QCDOS_HOST_AVX2_CLONES
template <int N_, int W_, int V_, ObserverKind Kind, bool UnitWeights>
QCDOS_HOST_NOINLINE QCDOS_TARGET_AVX2 void serial_pairs_avx2(const SharedLoop<double, N_, W_, V_>& loop,
                                                             const SimOutputs<double>& out, const char* jammed,
                                                             const double* thetas, std::int64_t steps) noexcept {
  serial_pairs_body<N_, W_, V_, Kind, UnitWeights, true>(loop, out, jammed, thetas, steps);
}
#endif

template <int N_, int W_, int V_, ObserverKind Kind, bool UnitWeights>
void serial_pairs_copy(const SharedLoop<double, N_, W_, V_>& loop, const SimOutputs<double>& out, const char* jammed,
                       const double* thetas, std::int64_t steps) noexcept {
#if QCDOS_HOST_AVX2_CLONES
  if (loop.wide) return serial_pairs_avx2<N_, W_, V_, Kind, UnitWeights>(loop, out, jammed, thetas, steps);
#endif
  serial_pairs_baseline<N_, W_, V_, Kind, UnitWeights>(loop, out, jammed, thetas, steps);
}

/// The run's instants 1..steps: the one dispatch of the run (observer kind,
/// unit weights, SIMD copy), then serial_pairs_body.
template <int N_, int W_, int V_>
void run_serial_pairs(const SharedLoop<double, N_, W_, V_>& loop, const SimOutputs<double>& out, const char* jammed,
                      const double* thetas, std::int64_t steps) noexcept {
  constexpr ObserverKind measured = ObserverKind::measured_state, luenberger = ObserverKind::luenberger;
  if (loop.model.observer_kind() == measured) {
    if (loop.unit_weights) serial_pairs_copy<N_, W_, V_, measured, true>(loop, out, jammed, thetas, steps);
    else serial_pairs_copy<N_, W_, V_, measured, false>(loop, out, jammed, thetas, steps);
  } else {
    if (loop.unit_weights) serial_pairs_copy<N_, W_, V_, luenberger, true>(loop, out, jammed, thetas, steps);
    else serial_pairs_copy<N_, W_, V_, luenberger, false>(loop, out, jammed, thetas, steps);
  }
}

#endif

}  // namespace qcdos::host::detail
