// Two agents per SSE2 register: an arithmetic for the equations of
// qcdos/agent_equations.hpp (host only, shared mode, double).
//
// Eigen packs the n state components of one agent into a register; for n = 2
// that leaves every matrix-vector product with broadcasts and horizontal sums.
// Here lane l of every register belongs to agent 2p + l instead: A x̃ for two
// agents is n² multiplications and n(n−1) additions with no shuffles, and the
// quantizer (UniformQuantizer::index_lanes_mask) handles one component of both
// agents at once.
//
// Bit identity with EigenArithmetic (the firmware) is the contract: every lane
// performs the same scalar operations in the same order. That needs inner
// dimensions ≤ 2, where a product sum has one addition, so Eigen's evaluation
// order cannot change the value (a + b = b + a exactly; only a NaN's payload
// can follow the operand order, and every NaN arising here is the default NaN)
// — hence the size limit in kPairKernelApplies. The tests check faithful ==
// shared bitwise and C++ == NumPy reference on every dispatched size.
#pragma once

#include <cstdint>
#include <cstring>
#include <type_traits>

#include "qcdos/agent_equations.hpp"
#include "qcdos/agent_model.hpp"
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

/// One component of two agents (lane 0: agent 2p, lane 1: agent 2p + 1), with
/// the four IEEE operations lane by lane.
struct Lane2 {
  __m128d v;
};
QCDOS_ALWAYS_INLINE Lane2 operator+(Lane2 a, Lane2 b) noexcept { return {_mm_add_pd(a.v, b.v)}; }
QCDOS_ALWAYS_INLINE Lane2 operator-(Lane2 a, Lane2 b) noexcept { return {_mm_sub_pd(a.v, b.v)}; }
QCDOS_ALWAYS_INLINE Lane2 operator*(Lane2 a, Lane2 b) noexcept { return {_mm_mul_pd(a.v, b.v)}; }
QCDOS_ALWAYS_INLINE Lane2 operator/(Lane2 a, Lane2 b) noexcept { return {_mm_div_pd(a.v, b.v)}; }

/// A vector of Size components of two agents.
template <int Size>
struct Lanes {
  Lane2 c[Size];
};
/// Quantizer indices of two agents: int32 lanes 0 and 1 of each component.
template <int Size>
struct LaneIndices {
  __m128i c[Size];
};
/// A matrix whose coefficients are broadcast to both lanes.
template <int Rows, int Cols>
struct LaneMatrix {
  Lane2 m[Rows][Cols];
  template <class Matrix>
  static LaneMatrix broadcast(const Matrix& from) noexcept {
    LaneMatrix out;
    QCDOS_UNROLL
    for (int r = 0; r < Rows; ++r)
      QCDOS_UNROLL
      for (int c = 0; c < Cols; ++c) out.m[r][c] = Lane2{_mm_set1_pd(from(r, c))};
    return out;
  }
};

/// The arithmetic of agent_equations.hpp over Lanes (see EigenArithmetic for
/// what each operation means).
struct PairArithmetic {
  template <int Rows, int D>
  static QCDOS_ALWAYS_INLINE void product(Lanes<Rows>& out, const LaneMatrix<Rows, D>& M, const Lanes<D>& v) noexcept {
    static_assert(D <= 2, "one addition per row keeps Eigen's order");
    QCDOS_UNROLL
    for (int r = 0; r < Rows; ++r) {
      Lane2 acc = M.m[r][0] * v.c[0];
      if constexpr (D == 2) acc = acc + M.m[r][1] * v.c[1];
      out.c[r] = acc;
    }
  }
  template <int Rows, int D>
  static QCDOS_ALWAYS_INLINE void add_product(Lanes<Rows>& out, const LaneMatrix<Rows, D>& M, const Lanes<D>& v) noexcept {
    Lanes<Rows> p;
    product(p, M, v);
    add(out, p);
  }
  template <int Rows, int D>
  static QCDOS_ALWAYS_INLINE void subtract_product(Lanes<Rows>& out, const LaneMatrix<Rows, D>& M,
                                                   const Lanes<D>& v) noexcept {
    Lanes<Rows> p;
    product(p, M, v);
    QCDOS_UNROLL
    for (int r = 0; r < Rows; ++r) out.c[r] = out.c[r] - p.c[r];
  }
  template <int Size>
  static QCDOS_ALWAYS_INLINE void add(Lanes<Size>& out, const Lanes<Size>& term) noexcept {
    QCDOS_UNROLL
    for (int r = 0; r < Size; ++r) out.c[r] = out.c[r] + term.c[r];
  }
  template <int Size>
  static QCDOS_ALWAYS_INLINE void difference_over(Lanes<Size>& out, const Lanes<Size>& a, const Lanes<Size>& b,
                                                  Lane2 s) noexcept {
    QCDOS_UNROLL
    for (int r = 0; r < Size; ++r) out.c[r] = (a.c[r] - b.c[r]) / s;
  }
  /// Returns the overflow flags as a lane mask (all ones where that agent overflowed).
  template <int Size>
  static QCDOS_ALWAYS_INLINE __m128d quantize(const UniformQuantizer<double>& q, const Lanes<Size>& chi,
                                              LaneIndices<Size>& z) noexcept {
    __m128d overflow = _mm_setzero_pd();
    QCDOS_UNROLL
    for (int r = 0; r < Size; ++r) overflow = _mm_or_pd(overflow, q.index_lanes_mask(chi.c[r].v, z.c[r]));
    return overflow;
  }
  template <int Size>
  static constexpr int size(const Lanes<Size>&) noexcept {
    return Size;
  }
  template <int Size>
  static QCDOS_ALWAYS_INLINE Lane2& at(Lanes<Size>& v, int c) noexcept {
    return v.c[c];
  }
  template <int Size>
  static QCDOS_ALWAYS_INLINE Lane2 at(const Lanes<Size>& v, int c) noexcept {
    return v.c[c];
  }
  template <class Real, int Size>
  static QCDOS_ALWAYS_INLINE Lane2 index_value(const LaneIndices<Size>& z, int c) noexcept {
    return Lane2{_mm_cvtepi32_pd(z.c[c])};
  }
  template <int N_, int V_>
  static QCDOS_ALWAYS_INLINE void assign_measurement(Lanes<N_>& xhat, const Lanes<V_>& y) noexcept {
    if constexpr (N_ == V_) xhat = y;  // v == n, C = I (AgentModel::configure)
  }
};

/// The model in lanes, with the interface the equations read (A(), C(),
/// F(), observer_kind()); the observer kind is a compile-time constant.
template <int N_, int W_, int V_, ObserverKind Kind>
struct PairModel {
  LaneMatrix<N_, N_> A_;
  LaneMatrix<N_, W_> B_;
  LaneMatrix<V_, N_> C_;
  LaneMatrix<N_, V_> F_;
  explicit PairModel(const AgentModel<double, N_, W_, V_>& m) noexcept
      : A_(LaneMatrix<N_, N_>::broadcast(m.A())),
        B_(LaneMatrix<N_, W_>::broadcast(m.B())),
        C_(LaneMatrix<V_, N_>::broadcast(m.C())),
        F_(LaneMatrix<N_, V_>::broadcast(m.F())) {}
  static constexpr ObserverKind observer_kind() noexcept { return Kind; }
  const LaneMatrix<N_, N_>& A() const noexcept { return A_; }
  const LaneMatrix<N_, W_>& B() const noexcept { return B_; }
  const LaneMatrix<V_, N_>& C() const noexcept { return C_; }
  const LaneMatrix<N_, V_>& F() const noexcept { return F_; }
};

/// Agents 2p and 2p+1 between instants: plant, observer, own decoder, and
/// the input term B u(k−1) that control formed for the next advance.
template <int N_, int W_, int V_>
struct alignas(16) Pair {
  Lanes<N_> x;
  Lanes<N_> xhat;
  Lanes<V_> y_prev;
  Lanes<N_> xtilde;
  Lanes<N_> bu;
};

/// Component c of agents i (lane 0) and i+1 (lane 1) from AoS rows of `Size` doubles.
template <int Size>
QCDOS_ALWAYS_INLINE void gather(const double* a, const double* b, Lanes<Size>& out) noexcept {
  if constexpr (Size == 2) {
    const __m128d va = _mm_loadu_pd(a), vb = _mm_loadu_pd(b);
    out.c[0].v = _mm_unpacklo_pd(va, vb);
    out.c[1].v = _mm_unpackhi_pd(va, vb);
  } else {
    out.c[0].v = _mm_set_pd(b[0], a[0]);
  }
}

/// Stores lanes back as AoS rows of the two agents (adjacent in `dst`), or
/// only agent 2p's row when the pair is the padded last one.
template <bool Both, int Size>
QCDOS_ALWAYS_INLINE void scatter(double* dst, const Lanes<Size>& v) noexcept {
  if constexpr (Size == 2) {
    _mm_storeu_pd(dst, _mm_unpacklo_pd(v.c[0].v, v.c[1].v));
    if constexpr (Both) _mm_storeu_pd(dst + 2, _mm_unpackhi_pd(v.c[0].v, v.c[1].v));
  } else {
    if constexpr (Both) _mm_storeu_pd(dst, v.c[0].v);
    else _mm_storel_pd(dst, v.c[0].v);
  }
}

/// The indices of the two agents as their AoS rows of z.
template <bool Both, int Size>
QCDOS_ALWAYS_INLINE void scatter(std::int32_t* z_row, const LaneIndices<Size>& z) noexcept {
  if constexpr (Size == 2) {
    const __m128i rows = _mm_unpacklo_epi32(z.c[0], z.c[1]);  // z_{2p}(0), z_{2p}(1), z_{2p+1}(0), z_{2p+1}(1)
    if constexpr (Both) _mm_storeu_si128(reinterpret_cast<__m128i*>(z_row), rows);
    else _mm_storel_epi64(reinterpret_cast<__m128i*>(z_row), rows);
  } else {
    if constexpr (Both) _mm_storel_epi64(reinterpret_cast<__m128i*>(z_row), z.c[0]);
    else z_row[0] = _mm_cvtsi128_si32(z.c[0]);
  }
}

/// The overflow flags of the two agents (a lane mask) as their two bools.
template <bool Both>
QCDOS_ALWAYS_INLINE void scatter_overflow(bool* overflow_row, __m128d overflow_lanes) noexcept {
  const int overflow = _mm_movemask_pd(overflow_lanes);  // bit l: agent 2p + l overflowed
  if constexpr (Both) {
    // Both agents' flags with one 2-byte store: bit l of `overflow` → byte l.
    static constexpr std::uint16_t kBytes[4] = {0x0000, 0x0001, 0x0100, 0x0101};  // little-endian (x86)
    std::memcpy(overflow_row, &kBytes[overflow], 2);
  } else {
    overflow_row[0] = (overflow & 1) != 0;
  }
}

#endif

/// The pair state type where the kernel applies, a placeholder elsewhere.
template <class Scalar, int N_, int W_, int V_, class = void>
struct PairStorage {
  using type = char;
};
#if QCDOS_QUANTIZER_SSE2
template <int N_, int W_, int V_>
struct PairStorage<double, N_, W_, V_, std::enable_if_t<kPairKernelApplies<N_, W_, V_>>> {
  using type = Pair<N_, W_, V_>;
};
#endif

}  // namespace qcdos::host::detail
