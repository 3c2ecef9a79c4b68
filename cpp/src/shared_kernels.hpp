// The per-instant loops of shared mode (included by shared_mode.cpp only).
//
// advance(k): every agent's plant, observer, encoder and own decoder — the one
// copy of x̃_i all its neighbours read, valid under the paper's global DoS —
// through advance_agent, written once over an arithmetic and run as
//   - the pair kernel: two agents per SSE2 register (pair_arithmetic.hpp),
//     fixed sizes, double, compiled twice (SSE2 and AVX2, simd_dispatch.hpp);
//   - the Eigen kernels: fixed sizes without SSE2, and run-time sizes.
// control(k): u_i = K Σ_j a_ij (x̃_j − x̃_i) from the x̃ row advance wrote.
//
// The loops are out of line (QCDOS_HOST_NOINLINE) so that everything inside
// them is inlined; the observer kind and the channel outcome are template
// parameters, so the loop bodies have no per-agent branch on them.
#pragma once

#include <cstdint>
#include <type_traits>
#include <utility>

#include "pair_arithmetic.hpp"
#include "problem.hpp"
#include "qcdos/agent_equations.hpp"
#include "recorder.hpp"
#include "simd_dispatch.hpp"

namespace qcdos::host::detail {

/// One agent between instants, for the Eigen kernels (the pair kernel keeps
/// two agents per Pair instead).
template <class Dims>
struct AgentState {
  typename Dims::State x;       ///< plant
  typename Dims::State xhat;    ///< observer
  typename Dims::Output y_prev;  ///< observer: y(k−1)
  typename Dims::State xtilde;  ///< own decoder = every neighbour's copy
  typename Dims::Indices z;     ///< z(k)
};

/// Instant k of one agent (or of two, in lanes) in shared mode: plant step
/// with u(k−1), y(k) = C x(k), observer, encoder and own decoder with the
/// known outcome. bu is B u(k−1), as a vector or as the product expression.
/// Returns the arithmetic's overflow flag(s).
template <class Ar, bool Success, class Model, class Quantizer, class InputTerm, class Real, class State,
          class Output, class Indices>
QCDOS_ALWAYS_INLINE auto advance_agent(const Model& m, const Quantizer& q, const InputTerm& bu, const Real& theta_prev,
                                       const Real& step, State& x, State& xhat, Output& y_prev, State& xtilde,
                                       Indices& z) noexcept {
  equations::plant<Ar>(m.A(), x, bu);
  Output y;
  Ar::product(y, m.C(), x);
  equations::observe<Ar>(m, xhat, y_prev, y, bu);
  return equations::encode_and_decode<Ar, Success>(m.A(), xhat, theta_prev, step, q, xtilde, z);
}

#if QCDOS_QUANTIZER_SSE2
/// K for n = w = 2 as its two columns in registers: u = K(:,0) c0 + K(:,1) c1,
/// row r being K(r,0) c0 + K(r,1) c1, the sum Eigen's fixed-size product
/// forms, without the round trip of the coupling through memory that GCC makes
/// for it.
struct GainColumns2 {
  __m128d k0, k1;
};
#endif

/// EigenArithmetic plus the product with GainColumns2 (the control of n = w = 2).
struct ControlArithmetic : EigenArithmetic {
  using EigenArithmetic::product;
#if QCDOS_QUANTIZER_SSE2
  template <class Input, class State>
  static QCDOS_ALWAYS_INLINE void product(Input& u, const GainColumns2& K, const State& coupling) noexcept {
    const __m128d c = _mm_loadu_pd(coupling.data());
    _mm_storeu_pd(u.data(), _mm_add_pd(_mm_mul_pd(K.k0, _mm_unpacklo_pd(c, c)), _mm_mul_pd(K.k1, _mm_unpackhi_pd(c, c))));
  }
#endif
};

/// The lane forms of the model's matrices the pair kernel reads (A, B, C, F as
/// PairModel for both observer kinds, K and B for control), broadcast once
/// per setup instead of at every instant (on a 4-agent network that was a
/// tenth of advance). The loops copy them into their own frame, where the
/// compiler can keep them in registers (see LoopModel).
template <class Scalar, int N_, int W_, int V_, class = void>
struct PairConstants {
  template <class Model>
  explicit PairConstants(const Model&) noexcept {}
};
#if QCDOS_QUANTIZER_SSE2
template <int N_, int W_, int V_>
struct PairConstants<double, N_, W_, V_, std::enable_if_t<kPairKernelApplies<N_, W_, V_>>> {
  PairModel<N_, W_, V_, ObserverKind::luenberger> luenberger;
  PairModel<N_, W_, V_, ObserverKind::measured_state> measured;
  LaneMatrix<W_, N_> K;
  LaneMatrix<N_, W_> B;
  explicit PairConstants(const AgentModel<double, N_, W_, V_>& m) noexcept
      : luenberger(m), measured(m), K(LaneMatrix<W_, N_>::broadcast(m.K())), B(LaneMatrix<N_, W_>::broadcast(m.B())) {}
  template <ObserverKind Kind>
  const PairModel<N_, W_, V_, Kind>& model() const noexcept {
    if constexpr (Kind == ObserverKind::luenberger) return luenberger;
    else return measured;
  }
};
#endif

template <class Scalar, int N_, int W_, int V_>
struct SharedLoop {
  using T = Types<Scalar, N_, W_, V_>;
  static constexpr bool kFixed = T::fixed;
  /// Two agents per SSE2 register where it applies.
  static constexpr bool kPairs = std::is_same<Scalar, double>::value && kFixed && kPairKernelApplies<N_, W_, V_>;
  using Pair = typename PairStorage<Scalar, N_, W_, V_>::type;
  using State = typename T::State;
  using Input = typename T::Input;

  const typename T::Model& model;
  std::int64_t N;
  Eigen::Index n, w;
  const std::int64_t* indptr;
  const std::int64_t* indices;
  AgentState<T>* states;  ///< the Eigen kernels' agents (empty with kPairs)
  Input* u;               ///< N + 1 inputs (the last one zero: the pair kernel's padding lane)
  const std::int64_t* offsets;  ///< per link j → i: j·n, where x̃_j starts in a trace row
  const Scalar* weights;
  bool unit_weights;  ///< every a_ij == 1: the coupling skips the multiplications (1·d == d exactly)
  /// Every agent has this many neighbours (2, 3 or 4: rings, cubic and
  /// 4-regular graphs), else 0: the control loop then has a compile-time trip
  /// count (unrolled, no per-agent loop tests) instead of the general loop.
  int uniform_degree;
  Pair* pairs;  ///< kPairs: ceil(N/2) pairs
  bool wide;    ///< run the AVX2 copies of the fixed-size loops (shared_simd_level)
  /// kPairs: the model's lane forms (the setup's, built once)
  const PairConstants<Scalar, N_, W_, V_>* constants;

  /// Instant k (trace rows `out`) for agents [first, last) (first even: whole
  /// pairs); the Eigen kernels run on one thread, all agents.
  void advance(const SimOutputs<Scalar>& out, bool jam, Scalar theta_prev, std::int64_t first, std::int64_t last) const {
    if (model.observer_kind() == ObserverKind::measured_state) {
      if (jam) advance_kind<ObserverKind::measured_state, false>(out, theta_prev, first, last);
      else advance_kind<ObserverKind::measured_state, true>(out, theta_prev, first, last);
    } else {
      if (jam) advance_kind<ObserverKind::luenberger, false>(out, theta_prev, first, last);
      else advance_kind<ObserverKind::luenberger, true>(out, theta_prev, first, last);
    }
  }

  template <ObserverKind Kind, bool Success>
  void advance_kind(const SimOutputs<Scalar>& out, Scalar theta_prev, std::int64_t first, std::int64_t last) const {
#if QCDOS_QUANTIZER_SSE2
    if constexpr (kPairs) {
#if QCDOS_HOST_AVX2_CLONES
      if (wide) return advance_pairs_avx2<Kind, Success>(out, theta_prev, first, last);
#endif
      advance_pairs_baseline<Kind, Success>(out, theta_prev, first, last);
    } else
#endif
    if constexpr (kFixed) {
      advance_fixed<Kind, Success>(out, theta_prev);
    } else {
      advance_dynamic<Success>(out, theta_prev);
    }
    (void)first;  // the Eigen kernels run all agents (one thread)
    (void)last;
  }

  /// The matrices the loop reads, copied into the loop's own frame: the
  /// compiler may then keep them in registers (a reference to the model could
  /// alias the output arrays it stores to). The observer kind is a constant.
  template <ObserverKind Kind>
  struct LoopModel {
    static constexpr ObserverKind observer_kind() noexcept { return Kind; }
    const typename T::StateMatrix& A() const noexcept { return A_; }
    const typename T::InputMatrix& B() const noexcept { return B_; }
    const typename T::OutputMatrix& C() const noexcept { return C_; }
    const typename T::ObserverGain& F() const noexcept { return F_; }
    typename T::StateMatrix A_;
    typename T::InputMatrix B_;
    typename T::OutputMatrix C_;
    typename T::ObserverGain F_;
  };

  // Fixed sizes without the pair kernel: B u(k−1) is formed once for the plant
  // and the observer (Eigen evaluates `v += B * u` coefficient-wise as
  // v + (B u) for fixed sizes, so the precomputed vector gives the same bits).
  template <ObserverKind Kind, bool Success>
  QCDOS_HOST_NOINLINE void advance_fixed(const SimOutputs<Scalar>& out, Scalar theta_prev) const {
    const LoopModel<Kind> m{model.A(), model.B(), model.C(), model.F()};
    const UniformQuantizer<Scalar> quantizer = model.quantizer();
    const Scalar step = theta_prev * model.two_sigma();
    AgentState<T>* const states = this->states;
    const Input* const u = this->u;
    const std::int64_t N = this->N;
    constexpr Eigen::Index n = N_;
    for (std::int64_t i = 0; i < N; ++i) {
      AgentState<T>& s = states[i];
      State bu;
      EigenArithmetic::product(bu, m.B(), u[i]);
      out.overflow[i] = advance_agent<EigenArithmetic, Success>(m, quantizer, bu, theta_prev, step, s.x, s.xhat,
                                                                s.y_prev, s.xtilde, s.z);
      put(out.x + i * n, s.x);
      put(out.xhat + i * n, s.xhat);
      put(out.xtilde + i * n, s.xtilde);
      put(out.z + i * n, s.z);
    }
  }

  // Run-time sizes: the plant and the observer each add the product B u(k−1)
  // (GEMV accumulates differently from a precomputed vector: signed zeros).
  template <bool Success>
  QCDOS_HOST_NOINLINE void advance_dynamic(const SimOutputs<Scalar>& out, Scalar theta_prev) const {
    const Scalar step = theta_prev * model.two_sigma();
    for (std::int64_t i = 0; i < N; ++i) {
      AgentState<T>& s = states[i];
      out.overflow[i] = advance_agent<EigenArithmetic, Success>(model, model.quantizer(), model.B() * u[i], theta_prev,
                                                                step, s.x, s.xhat, s.y_prev, s.xtilde, s.z);
      put(out.x + i * n, s.x);
      put(out.xhat + i * n, s.xhat);
      put(out.xtilde + i * n, s.xtilde);
      put(out.z + i * n, s.z);
    }
  }

#if QCDOS_QUANTIZER_SSE2
  template <ObserverKind Kind, bool Success>
  QCDOS_HOST_NOINLINE void advance_pairs_baseline(const SimOutputs<Scalar>& out, Scalar theta_prev, std::int64_t first,
                                                  std::int64_t last) const {
    advance_pairs_body<Kind, Success, false>(out, theta_prev, first, last);
  }
#if QCDOS_HOST_AVX2_CLONES
  template <ObserverKind Kind, bool Success>
  QCDOS_HOST_NOINLINE QCDOS_TARGET_AVX2 void advance_pairs_avx2(const SimOutputs<Scalar>& out, Scalar theta_prev,
                                                                std::int64_t first, std::int64_t last) const {
    advance_pairs_body<Kind, Success, true>(out, theta_prev, first, last);
  }
#endif
  /// Whole pairs, then the last agent alone (odd N): in lane 0, lane 1 being
  /// padding (zero input, never recorded).
  template <ObserverKind Kind, bool Success, bool Vex>
  QCDOS_ALWAYS_INLINE void advance_pairs_body(const SimOutputs<Scalar>& out, Scalar theta_prev, std::int64_t first,
                                              std::int64_t last) const {
    const PairModel<N_, W_, V_, Kind> m = constants->template model<Kind>();  // a copy in this frame
    const UniformQuantizer<double> quantizer = model.quantizer();
    const Lane2 theta{_mm_set1_pd(theta_prev)}, step{_mm_set1_pd(theta_prev * model.two_sigma())};
    constexpr Eigen::Index n = N_;
    Pair* const pairs = this->pairs;
    double* const out_x = out.x;
    double* const out_xhat = out.xhat;
    double* const out_xtilde = out.xtilde;
    std::int32_t* const out_z = out.z;
    bool* const out_overflow = out.overflow;
    const std::int64_t full = last / 2;  // pairs [first / 2, full) are whole
    for (std::int64_t p = first / 2; p < full; ++p)
      pair_instant<Success, true, Vex>(m, quantizer, theta, step, pairs[p], out_x + 2 * p * n, out_xhat + 2 * p * n,
                                  out_xtilde + 2 * p * n, out_z + 2 * p * n, out_overflow + 2 * p);
    if (last % 2 != 0) {
      const std::int64_t i = last - 1;
      pair_instant<Success, false, Vex>(m, quantizer, theta, step, pairs[full], out_x + i * n, out_xhat + i * n,
                                   out_xtilde + i * n, out_z + i * n, out_overflow + i);
    }
  }
  /// Agents i = 2p (lane 0) and i + 1 (lane 1), with their input terms
  /// B u(k−1) from the Pair (control formed them in lanes), and their trace
  /// rows (only agent i's when !Both). Vex: the AVX2 copy.
  template <bool Success, bool Both, bool Vex, class Model>
  static QCDOS_ALWAYS_INLINE void pair_instant(const Model& m, const UniformQuantizer<double>& quantizer, Lane2 theta,
                                               Lane2 step, Pair& s, double* x_row, double* xhat_row,
                                               double* xtilde_row, std::int32_t* z_row, bool* overflow_row) noexcept {
    LaneIndices<N_> z;
    const __m128d overflow =
        advance_agent<PairArithmetic, Success>(m, quantizer, s.bu, theta, step, s.x, s.xhat, s.y_prev, s.xtilde, z);
    // x and x̃ from registers (a store through a double* may alias the Pair,
    // so the compiler would reload them after the first row is written); x̂
    // too in the AVX2 copy, from the Pair in the SSE2 copy: there, with x̂ in
    // registers too, its two-operand forms need more register copies than the
    // reloads cost (measured with benchmarks/run.py).
    const Lanes<N_> x = s.x, xtilde = s.xtilde;
    if constexpr (Vex) {
      const Lanes<N_> xhat = s.xhat;
      scatter<Both>(x_row, x);
      scatter<Both>(xhat_row, xhat);
    } else {
      scatter<Both>(x_row, x);
      scatter<Both>(xhat_row, s.xhat);
    }
    scatter<Both>(xtilde_row, xtilde);
    scatter<Both>(z_row, z);
    scatter_overflow<Both>(overflow_row, overflow);
  }
#endif

  // Control: the neighbour sum in the agents' slot order (CSR, ascending j).
  void control(const SimOutputs<Scalar>& out, bool jam, std::int64_t first, std::int64_t last) const {
    if (jam) control_jammed(out, first, last);
    else if constexpr (kFixed) {
      if (unit_weights) control_by_degree<true>(out, first, last);
      else control_by_degree<false>(out, first, last);
    } else {
      control_dynamic(out);
    }
  }

  template <bool UnitWeights>
  void control_by_degree(const SimOutputs<Scalar>& out, std::int64_t first, std::int64_t last) const {
    switch (uniform_degree) {
      case 2: return control_fixed<UnitWeights, 2>(out, first, last);
      case 3: return control_fixed<UnitWeights, 3>(out, first, last);
      case 4: return control_fixed<UnitWeights, 4>(out, first, last);
      default: return control_fixed<UnitWeights, 0>(out, first, last);
    }
  }
  template <bool UnitWeights, int Degree>
  void control_fixed(const SimOutputs<Scalar>& out, std::int64_t first, std::int64_t last) const {
#if QCDOS_HOST_AVX2_CLONES
    if (wide) return control_fixed_avx2<UnitWeights, Degree>(out, first, last);
#endif
    control_fixed_baseline<UnitWeights, Degree>(out, first, last);
  }
  template <bool UnitWeights, int Degree>
  QCDOS_HOST_NOINLINE void control_fixed_baseline(const SimOutputs<Scalar>& out, std::int64_t first,
                                                  std::int64_t last) const {
    control_fixed_body<UnitWeights, Degree>(out, first, last);
  }
#if QCDOS_HOST_AVX2_CLONES
  template <bool UnitWeights, int Degree>
  QCDOS_HOST_NOINLINE QCDOS_TARGET_AVX2 void control_fixed_avx2(const SimOutputs<Scalar>& out, std::int64_t first,
                                                                std::int64_t last) const {
    control_fixed_body<UnitWeights, Degree>(out, first, last);
  }
#endif

  /// Link `o` of the current receiver (x̃_j read from the trace row `xt`).
  template <bool UnitWeights>
  static QCDOS_ALWAYS_INLINE void add_link(State& coupling, const Scalar* xt, const std::int64_t* o, const Scalar* wt,
                                           const State& xi) noexcept {
    if constexpr (UnitWeights) equations::couple(coupling, UnitWeight{}, Eigen::Map<const State>(xt + *o), xi);
    else equations::couple(coupling, *wt, Eigen::Map<const State>(xt + *o), xi);
  }
  template <bool UnitWeights, int... S>
  static QCDOS_ALWAYS_INLINE void add_links(State& coupling, const Scalar* xt, const std::int64_t* o, const Scalar* wt,
                                            const State& xi, std::integer_sequence<int, S...>) noexcept {
    (add_link<UnitWeights>(coupling, xt, o + S, wt + S, xi), ...);
  }

  // Fixed sizes: the neighbours' x̃_j(k) are read from the trace row that
  // advance() has just written (AoS, compact: a random graph's neighbours stay
  // in cache better than in the state arrays). The sum from zero in slot
  // order, as Agent::finish.
  template <bool UnitWeights, int Degree>
  QCDOS_ALWAYS_INLINE void control_fixed_body(const SimOutputs<Scalar>& out, std::int64_t first,
                                              std::int64_t last) const {
#if QCDOS_QUANTIZER_SSE2
    if constexpr (kPairs) {
      control_pairs_loop<UnitWeights, Degree>(out, first, last);
      return;
    }
    if constexpr (N_ == 2 && W_ == 2 && std::is_same<Scalar, double>::value) {
      const typename T::FeedbackGain& K = model.K();
      control_fixed_loop<UnitWeights, Degree>(
          out, first, last, GainColumns2{_mm_set_pd(K(1, 0), K(0, 0)), _mm_set_pd(K(1, 1), K(0, 1))});
      return;
    }
#endif
    const typename T::FeedbackGain K = model.K();
    control_fixed_loop<UnitWeights, Degree>(out, first, last, K);
  }

  /// The coupling Σ_j a_ij (x̃_j − x̃_i) of agent i, its links read from `o`
  /// and `wt` (advanced past them): from zero, in slot order.
  template <bool UnitWeights, int Degree>
  QCDOS_ALWAYS_INLINE State coupling_of(const Scalar* xt, std::int64_t i, const std::int64_t*& o,
                                        const Scalar*& wt) const {
    constexpr Eigen::Index n = N_;
    const State xi = Eigen::Map<const State>(xt + i * n);
    State coupling = State::Zero();
    if constexpr (Degree > 0) {
      // Every agent has Degree links: unrolled at compile time (a fold over
      // the slots: GCC -O2 keeps a 4-trip loop), the same additions in slot
      // order as the general loop below.
      add_links<UnitWeights>(coupling, xt, o, wt, xi, std::make_integer_sequence<int, Degree>{});
      o += Degree;
      wt += Degree;
    } else {
      // Two links per iteration (fewer loop tests), still added one by one in slot order.
      const std::int64_t* const end = offsets + indptr[i + 1];
      const std::int64_t* const pairs_end = o + ((end - o) & ~std::int64_t{1});
      for (; o != pairs_end; o += 2, wt += 2)
        add_links<UnitWeights>(coupling, xt, o, wt, xi, std::make_integer_sequence<int, 2>{});
      if (o != end) {
        add_link<UnitWeights>(coupling, xt, o, wt, xi);
        ++o;
        ++wt;
      }
    }
    return coupling;
  }

  template <bool UnitWeights, int Degree, class Gain>
  QCDOS_ALWAYS_INLINE void control_fixed_loop(const SimOutputs<Scalar>& out, std::int64_t first, std::int64_t last,
                                              const Gain K) const {
    Input* const u = this->u;
    constexpr Eigen::Index w = W_;
    const Scalar* const xt = out.xtilde;
    Scalar* const out_u = out.u;
    const std::int64_t* o = offsets + indptr[first];  // walks all links of the range, receiver by receiver
    const Scalar* wt = weights + indptr[first];
    for (std::int64_t i = first; i < last; ++i) {
      const State coupling = coupling_of<UnitWeights, Degree>(xt, i, o, wt);
      Input ui;
      equations::control<ControlArithmetic>(K, coupling, ui);
      u[i] = ui;
      put(out_u + i * w, ui);
    }
  }

#if QCDOS_QUANTIZER_SSE2
  /// The pair kernel: the couplings of agents 2p and 2p + 1 (each as above),
  /// then u = K·coupling for both in lanes, recorded, and the input term
  /// B u(k) of the next advance, kept in the Pair: formed here, where the
  /// registers are free, instead of in advance, which needs every register it
  /// has for the model and the quantizer. Odd N: the last pair's padding lane
  /// gets K·0.
  template <bool UnitWeights, int Degree>
  QCDOS_ALWAYS_INLINE void control_pairs_loop(const SimOutputs<Scalar>& out, std::int64_t first,
                                              std::int64_t last) const {
    const LaneMatrix<W_, N_> K = constants->K;  // copies in this frame
    const LaneMatrix<N_, W_> B = constants->B;
    Pair* const pairs = this->pairs;
    const Scalar* const xt = out.xtilde;
    Scalar* const out_u = out.u;
    const std::int64_t* o = offsets + indptr[first];
    const Scalar* wt = weights + indptr[first];
    const std::int64_t full = last / 2;
    for (std::int64_t p = first / 2; p < full; ++p)
      control_pair<UnitWeights, Degree, true>(xt, 2 * p, o, wt, K, B, pairs[p], out_u);
    if (last % 2 != 0) control_pair<UnitWeights, Degree, false>(xt, last - 1, o, wt, K, B, pairs[full], out_u);
  }

  /// control(k) of one pair: agents i and i + 1 (Whole), or agent i alone in
  /// lane 0 (odd N's last pair: the padding lane's coupling is zero). Their
  /// couplings (o, wt: the link cursors, moved past their links), u = K·coupling
  /// in lanes, recorded in out_u, and the input term B u(k) kept in the Pair.
  template <bool UnitWeights, int Degree, bool Whole>
  QCDOS_ALWAYS_INLINE void control_pair(const Scalar* xt, std::int64_t i, const std::int64_t*& o, const Scalar*& wt,
                                        const LaneMatrix<W_, N_>& K, const LaneMatrix<N_, W_>& B, Pair& pair,
                                        Scalar* out_u) const {
    constexpr Eigen::Index w = W_;
    const State c0 = coupling_of<UnitWeights, Degree>(xt, i, o, wt);
    State c1;
    if constexpr (Whole) c1 = coupling_of<UnitWeights, Degree>(xt, i + 1, o, wt);
    else c1 = State::Zero();
    Lanes<N_> c;
    gather<N_>(c0.data(), c1.data(), c);
    Lanes<W_> ui;
    equations::control<PairArithmetic>(K, c, ui);
    PairArithmetic::product(pair.bu, B, ui);
    scatter<Whole>(out_u + i * w, ui);
  }
#endif

  /// u = 0 for agents [first, last): the pair kernel's input terms become B·0
  /// (signed zeros, as the product with a zero input gives them).
  void zero_inputs(std::int64_t first, std::int64_t last) const {
#if QCDOS_QUANTIZER_SSE2
    if constexpr (kPairs) {
      Lanes<N_> bu;
      PairArithmetic::product(bu, constants->B, Lanes<W_>{});
      for (std::int64_t p = first / 2; p < (last + 1) / 2; ++p) pairs[p].bu = bu;
    }
#endif
    (void)first;
    (void)last;
  }

  QCDOS_HOST_NOINLINE void control_jammed(const SimOutputs<Scalar>& out, std::int64_t first, std::int64_t last) const {
    Input zero;
    zero.setZero(w);
    zero_inputs(first, last);
    for (std::int64_t i = first; i < last; ++i) {
      if constexpr (!kPairs) u[i] = zero;
      put(out.u + i * w, zero);
    }
  }

  // Run-time sizes: x̃_j from the neighbours' states (one thread, all agents).
  QCDOS_HOST_NOINLINE void control_dynamic(const SimOutputs<Scalar>& out) const {
    State coupling;
    coupling.setZero(n);
    for (std::int64_t i = 0; i < N; ++i) {
      const State& xi = states[i].xtilde;
      coupling.setZero();
      for (std::int64_t e = indptr[i]; e < indptr[i + 1]; ++e)
        equations::couple(coupling, weights[e], states[indices[e]].xtilde, xi);
      equations::control<EigenArithmetic>(model.K(), coupling, u[i]);
      put(out.u + i * w, u[i]);
    }
  }
};

}  // namespace qcdos::host::detail
