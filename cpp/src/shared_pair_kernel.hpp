// Shared-mode instant loop with two agents per SSE2 register (host only).
//
// The Eigen kernel of shared mode (SharedLoop in simulator.cpp) packs the n
// state components of one agent into a register; for n = 2 that leaves every
// matrix-vector product with broadcasts and horizontal sums. Here lane l of
// every register belongs to agent 2p + l instead: A x̃ for two agents is
// n² multiplications and n(n−1) additions with no shuffles, and the quantizer
// (UniformQuantizer::index_lanes) handles one component of both agents at once.
//
// Bit identity with the firmware (faithful mode, the Agent class) is the
// contract. Every lane performs the scalar operations of the Eigen
// expressions in Agent/Observer/StateEncoder/LinearPlant in the same order;
// this needs inner dimensions ≤ 2, where a product sum has one addition, so
// Eigen's evaluation order cannot change the value (a + b = b + a exactly;
// only a NaN's payload can follow the operand order, and every NaN arising
// here is the default NaN) — hence the size limit in kPairKernelApplies. The tests check faithful == shared
// bitwise and C++ == NumPy reference on every dispatched size.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <type_traits>

#include "qcdos/agent_model.hpp"
#include "qcdos/observer.hpp"
#include "qcdos/uniform_quantizer.hpp"

#if QCDOS_QUANTIZER_SSE2
#include <emmintrin.h>
#endif

// Loops over the (at most two) components: GCC at -O2 does not always peel
// them, and a rolled loop keeps its arrays in memory instead of registers.
#if defined(__GNUC__)
#define QCDOS_UNROLL _Pragma("GCC unroll 4")
#else
#define QCDOS_UNROLL
#endif

namespace qcdos::host::detail {

/// Sizes the pair kernel handles (double only; see the file comment).
template <int N_, int W_, int V_>
inline constexpr bool kPairKernelApplies =
    QCDOS_QUANTIZER_SSE2 && N_ >= 1 && N_ <= 2 && W_ >= 1 && W_ <= 2 && V_ >= 1 && V_ <= 2;

#if QCDOS_QUANTIZER_SSE2

template <int N_, int W_, int V_>
struct PairKernel {
  static_assert(kPairKernelApplies<N_, W_, V_>, "sizes outside the pair kernel");
  using Model = AgentModel<double, N_, W_, V_>;

  /// Agents 2p and 2p+1: plant, observer, own decoder, lane 0 and lane 1.
  struct alignas(16) Pair {
    __m128d x[N_];
    __m128d xhat[N_];
    __m128d y_prev[V_];
    __m128d xtilde[N_];
  };

  /// The model's coefficients, each broadcast to both lanes.
  struct Coefficients {
    __m128d A[N_][N_], B[N_][W_], C[V_][N_], F[N_][V_];
    explicit Coefficients(const Model& m) noexcept {
      QCDOS_UNROLL
      for (int r = 0; r < N_; ++r) {
        QCDOS_UNROLL
        for (int c = 0; c < N_; ++c) A[r][c] = _mm_set1_pd(m.A(r, c));
        QCDOS_UNROLL
        for (int c = 0; c < W_; ++c) B[r][c] = _mm_set1_pd(m.B(r, c));
        QCDOS_UNROLL
        for (int c = 0; c < V_; ++c) F[r][c] = _mm_set1_pd(m.F(r, c));
      }
      QCDOS_UNROLL
      for (int r = 0; r < V_; ++r)
        QCDOS_UNROLL
        for (int c = 0; c < N_; ++c) C[r][c] = _mm_set1_pd(m.C(r, c));
    }
  };

  /// out = M v for D ≤ 2 terms per row: M(r,0) v0 [+ M(r,1) v1].
  template <int Rows, int D>
  static QCDOS_ALWAYS_INLINE void product(const __m128d (&M)[Rows][D], const __m128d (&v)[D], __m128d (&out)[Rows]) noexcept {
    static_assert(D <= 2, "one addition per row keeps Eigen's order");
    QCDOS_UNROLL
    for (int r = 0; r < Rows; ++r) {
      __m128d acc = _mm_mul_pd(M[r][0], v[0]);
      if constexpr (D == 2) acc = _mm_add_pd(acc, _mm_mul_pd(M[r][1], v[1]));
      out[r] = acc;
    }
  }

  /// Component c of agents i (lane 0) and i+1 (lane 1) from AoS rows of `Size` doubles.
  template <int Size>
  static QCDOS_ALWAYS_INLINE void gather(const double* a, const double* b, __m128d (&out)[Size]) noexcept {
    if constexpr (Size == 2) {
      const __m128d va = _mm_loadu_pd(a), vb = _mm_loadu_pd(b);
      out[0] = _mm_unpacklo_pd(va, vb);
      out[1] = _mm_unpackhi_pd(va, vb);
    } else {
      out[0] = _mm_set_pd(b[0], a[0]);
    }
  }

  /// Stores lanes back as AoS rows of the two agents (adjacent in `dst`), or
  /// only agent 2p's row when the pair is the padded last one.
  template <bool Both, int Size>
  static QCDOS_ALWAYS_INLINE void scatter(double* dst, const __m128d (&v)[Size]) noexcept {
    if constexpr (Size == 2) {
      _mm_storeu_pd(dst, _mm_unpacklo_pd(v[0], v[1]));
      if constexpr (Both) _mm_storeu_pd(dst + 2, _mm_unpackhi_pd(v[0], v[1]));
    } else {
      if constexpr (Both) _mm_storeu_pd(dst, v[0]);
      else _mm_storel_pd(dst, v[0]);
    }
  }

  /// One instant of plant, observer, encoder and own decoder for agents 2p,
  /// 2p+1 (the same equations as SharedLoop::advance_fixed, lane by lane), and
  /// their trace rows. Returns nothing: the overflow flags go to the trace.
  template <ObserverKind Kind, bool Success, bool Both>
  static QCDOS_ALWAYS_INLINE void advance_pair(Pair& s, const Coefficients& k, const UniformQuantizer<double>& q,
                                               __m128d theta_prev, __m128d step, const double* u0, const double* u1,
                                               double* x_row, double* xhat_row, double* xtilde_row,
                                               std::int32_t* z_row, bool* overflow_row) noexcept {
    __m128d u[W_], bu[N_], next[N_], y[V_];
    gather<W_>(u0, u1, u);
    product(k.B, u, bu);                                  // B u(k−1)
    product(k.A, s.x, next);                              // A x(k−1)
    QCDOS_UNROLL
    for (int r = 0; r < N_; ++r) s.x[r] = _mm_add_pd(next[r], bu[r]);
    product(k.C, s.x, y);                                 // y(k) = C x(k)
    if constexpr (Kind == ObserverKind::measured_state) {
      QCDOS_UNROLL
      for (int r = 0; r < N_; ++r) s.xhat[r] = y[r];      // v == n, C = I
    } else {
      __m128d cx[V_], innovation[V_], ax[N_], fe[N_];
      product(k.C, s.xhat, cx);
      QCDOS_UNROLL
      for (int r = 0; r < V_; ++r) innovation[r] = _mm_sub_pd(s.y_prev[r], cx[r]);  // y(k−1) − C x̂(k−1)
      product(k.A, s.xhat, ax);
      product(k.F, innovation, fe);
      QCDOS_UNROLL
      for (int r = 0; r < N_; ++r) s.xhat[r] = _mm_add_pd(_mm_add_pd(ax[r], bu[r]), fe[r]);
    }
    QCDOS_UNROLL
    for (int r = 0; r < V_; ++r) s.y_prev[r] = y[r];
    // Encoder: z = Q((x̂ − A x̃(k−1)) / θ(k−1)); decoder x̃ = A x̃(k−1) [+ θ 2σ z].
    __m128d prediction[N_];
    product(k.A, s.xtilde, prediction);
    __m128i z[N_];
    __m128d overflow_lanes = _mm_setzero_pd();
    QCDOS_UNROLL
    for (int r = 0; r < N_; ++r) {
      overflow_lanes = _mm_or_pd(overflow_lanes,
                                 q.index_lanes_mask(_mm_div_pd(_mm_sub_pd(s.xhat[r], prediction[r]), theta_prev), z[r]));
      if constexpr (Success) s.xtilde[r] = _mm_add_pd(prediction[r], _mm_mul_pd(step, _mm_cvtepi32_pd(z[r])));
      else s.xtilde[r] = prediction[r];
    }
    scatter<Both>(x_row, s.x);
    scatter<Both>(xhat_row, s.xhat);
    scatter<Both>(xtilde_row, s.xtilde);
    if constexpr (N_ == 2) {
      const __m128i rows = _mm_unpacklo_epi32(z[0], z[1]);  // z_{2p}(0), z_{2p}(1), z_{2p+1}(0), z_{2p+1}(1)
      if constexpr (Both) _mm_storeu_si128(reinterpret_cast<__m128i*>(z_row), rows);
      else _mm_storel_epi64(reinterpret_cast<__m128i*>(z_row), rows);
    } else {
      if constexpr (Both) _mm_storel_epi64(reinterpret_cast<__m128i*>(z_row), z[0]);
      else z_row[0] = _mm_cvtsi128_si32(z[0]);
    }
    const int overflow = _mm_movemask_pd(overflow_lanes);  // bit l: agent 2p + l overflowed
    if constexpr (Both) {
      // Both agents' flags with one 2-byte store: bit l of `overflow` → byte l.
      static constexpr std::uint16_t kBytes[4] = {0x0000, 0x0001, 0x0100, 0x0101};  // little-endian (x86)
      std::memcpy(overflow_row, &kBytes[overflow], 2);
    } else {
      overflow_row[0] = (overflow & 1) != 0;
    }
  }
};

#endif

/// The pair state type where the kernel applies, a placeholder elsewhere.
template <class Scalar, int N_, int W_, int V_, class = void>
struct PairStorage {
  using type = char;
};
#if QCDOS_QUANTIZER_SSE2
template <int N_, int W_, int V_>
struct PairStorage<double, N_, W_, V_, std::enable_if_t<kPairKernelApplies<N_, W_, V_>>> {
  using type = typename PairKernel<N_, W_, V_>::Pair;
};
#endif

}  // namespace qcdos::host::detail
