// How many instructions a faithful loop takes without the firmware: a
// hand-written instant loop for exactly the benchmark's case (n = 2, w = 2,
// v = 1, degree ≤ 4, double, global DoS, no per-link loss) that keeps every
// receiver's own copy of every neighbour's decoder, as faithful mode must, but
// none of the firmware's structure: flat arrays instead of `Agent` objects, no
// phases or status values, no per-call checks, and packet admission cut to one
// 64-bit compare of the packet's instant and sync byte, the index range and
// the arrival count. It uses the firmware's quantizer and ZoomParameter and
// performs the same floating-point operations in the same order, so its trace
// must equal run_network's faithful trace bit for bit — checked by every run
// (exit status 1 otherwise; also a CTest), so the count is that of a loop
// that computes the right trace. It is one such loop, not a proof that none
// could be shorter.
//   ./faithful_floor N STEPS [nodos]               runs both, compares, prints
//   valgrind --tool=callgrind --instr-atstart=no ./faithful_floor N STEPS [nodos]
// instruments only the floor loop (callgrind client requests).
//
// What the comparison does not test: admission's refusal paths are never
// taken here (global DoS, no loss, saturated indices stay within ±R), and the
// problem (shared with sim_loop.cpp) saturates the quantizer from instant 39
// on (ρ(A) = 1.27 against γ1 = 0.85); both loops cost the same per
// agent-instant before and after (304 and 529 instructions at 200–220 as at
// 10–30). This is a measurement, not a simulator: it has none of the firmware
// checks that make faithful mode a conformance test of the firmware (phase,
// slot, sender id, repeated and stale packets, per-link counters).
#include <emmintrin.h>
#if __has_include(<valgrind/callgrind.h>)
#include <valgrind/callgrind.h>
#else  // no valgrind headers: the comparison still runs (CTest), only uninstrumented
#define CALLGRIND_START_INSTRUMENTATION
#define CALLGRIND_STOP_INSTRUMENTATION
#endif

#include <chrono>
#include <climits>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <vector>

#include "qcdos/uniform_quantizer.hpp"
#include "qcdos/zoom_parameter.hpp"
#include "ring_problem.hpp"

namespace {

using Quantizer = qcdos::UniformQuantizer<double>;
using Zoom = qcdos::ZoomParameter<double>;

// One 2-vector per SSE2 register (lane c = component c). The products are
// rounded as Eigen's fixed-size ones: row r of M v = M(r,0) v0 + M(r,1) v1.
struct Matrix2 {
  __m128d col0, col1;
  explicit Matrix2(const double* row_major) noexcept
      : col0(_mm_set_pd(row_major[2], row_major[0])), col1(_mm_set_pd(row_major[3], row_major[1])) {}
  __m128d operator*(__m128d v) const noexcept {
    return _mm_add_pd(_mm_mul_pd(col0, _mm_unpacklo_pd(v, v)), _mm_mul_pd(col1, _mm_unpackhi_pd(v, v)));
  }
};

inline __m128d load_indices(const std::int32_t* z) noexcept {
  return _mm_cvtepi32_pd(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(z)));
}

// Sum of the two lanes, lane 0 first (a 1×2 by 2×1 product as Eigen rounds it).
inline double lane_sum(__m128d v) noexcept { return _mm_cvtsd_f64(_mm_add_sd(v, _mm_unpackhi_pd(v, v))); }

struct AgentState {
  __m128d x, xhat, xtilde, prediction, u;
  double y_prev;
  Zoom zoom;
};

struct Floor {
  const RingProblem& ring;
  Quantizer quantizer;
  std::vector<AgentState> agents;
  struct Copy {
    __m128d value;  // (a struct: std::vector<__m128d> drops the type's alignment attribute, with a warning)
  };
  std::vector<Copy> copies;           // per CSR link e = (j → i): receiver i's copy of x̃_j
  std::vector<std::uint64_t> outbox;  // per sender: the packet's instant and sync byte in one word
  double two_sigma;

  explicit Floor(const RingProblem& r) : ring(r), agents(r.N), copies(r.indices.size()), outbox(r.N) {
    const auto& p = r.p;
    if (quantizer.configure(static_cast<std::int32_t>(p.R), p.sigma) != qcdos::Status::ok) std::abort();
    two_sigma = 2.0 * p.sigma;
    for (long i = 0; i < r.N; ++i) {
      AgentState& a = agents[i];
      a.x = _mm_loadu_pd(p.x0 + 2 * i);
      a.xhat = a.xtilde = a.prediction = a.u = _mm_setzero_pd();
      a.y_prev = lane_sum(_mm_mul_pd(_mm_loadu_pd(RingProblem::C), a.x));
      if (a.zoom.configure(p.theta0, p.gamma1, p.gamma2, Zoom::upper_clamp_for(static_cast<std::int32_t>(p.R), p.sigma)) !=
          qcdos::Status::ok)
        std::abort();
    }
    for (Copy& c : copies) c.value = _mm_setzero_pd();
  }

  static std::uint64_t key(std::uint32_t step, std::uint8_t sync) noexcept {
    return (std::uint64_t(step) << 8) | sync;
  }

  // Every copy held by receivers in [0, N) against its sender's x̃ in `row`, bit for bit.
  long check(const double* row) const noexcept {
    __m128i equal = _mm_set1_epi8(-1);
    for (std::size_t e = 0; e < copies.size(); ++e)
      equal = _mm_and_si128(equal, _mm_cmpeq_epi8(_mm_castpd_si128(copies[e].value),
                                                  _mm_castpd_si128(_mm_loadu_pd(row + 2 * ring.indices[e]))));
    if (_mm_movemask_epi8(equal) == 0xFFFF) return 0;
    long differ = 0;
    for (std::size_t e = 0; e < copies.size(); ++e)
      differ += std::memcmp(&copies[e], row + 2 * ring.indices[e], sizeof(__m128d)) != 0;
    return differ;
  }

  // Instant k, recorded into `out`.
  void instant(long k, const qcdos::host::SimOutputs<double>& out) noexcept {
    const long N = ring.N;
    const std::int64_t* const indptr = ring.indptr.data();
    const std::int64_t* const indices = ring.indices.data();
    const Matrix2 A(RingProblem::A), B(RingProblem::B), K(RingProblem::K);
    const __m128d C = _mm_loadu_pd(RingProblem::C), F = _mm_loadu_pd(RingProblem::F);
    const double* const weights = ring.weights.data();
    std::int32_t* const z_row = out.z + k * N * 2;
    // Open: sample, observe, encode, transmit.
    for (long i = 0; i < N; ++i) {
      AgentState& a = agents[i];
      const __m128d bu = B * a.u;
      a.x = _mm_add_pd(A * a.x, bu);
      const double y = lane_sum(_mm_mul_pd(C, a.x));
      const double innovation = a.y_prev - lane_sum(_mm_mul_pd(C, a.xhat));
      a.xhat = _mm_add_pd(_mm_add_pd(A * a.xhat, bu), _mm_mul_pd(F, _mm_set1_pd(innovation)));
      a.y_prev = y;
      a.prediction = A * a.xtilde;
      __m128i z;
      const __m128d chi = _mm_div_pd(_mm_sub_pd(a.xhat, a.prediction), _mm_set1_pd(a.zoom.theta()));
      out.overflow[k * N + i] = quantizer.index_lanes(chi, z) != 0;
      _mm_storel_epi64(reinterpret_cast<__m128i*>(z_row + 2 * i), z);
      outbox[i] = key(static_cast<std::uint32_t>(k), a.zoom.sync_byte());
    }
    // Close: admission, decoders, control, θ, record.
    const bool jammed = ring.jam[k];
    const __m128i bias = _mm_set1_epi32(static_cast<std::int32_t>(ring.p.R) + INT32_MIN);  // z + R, sign-flipped
    const __m128i limit = _mm_set1_epi32(static_cast<std::int32_t>(2 * ring.p.R) + INT32_MIN);
    double* const x_row = out.x + k * N * 2;
    double* const xhat_row = out.xhat + k * N * 2;
    double* const xtilde_row = out.xtilde + k * N * 2;
    double* const u_row = out.u + k * N * 2;
    for (long i = 0; i < N; ++i) {
      AgentState& a = agents[i];
      const std::int64_t begin = indptr[i], end = indptr[i + 1];
      bool success = false;
      if (!jammed) {
        // Every packet for instant k with this receiver's sync byte, and indices in [−R, R]
        // (z + R ≤ 2R as unsigned: a signed compare after flipping the sign bits).
        const std::uint64_t expected = key(static_cast<std::uint32_t>(k), a.zoom.sync_byte());
        bool headers = true;
        __m128i out_of_range = _mm_setzero_si128();
        for (std::int64_t e = begin; e < end; ++e) {
          const std::int64_t j = indices[e];
          headers &= outbox[j] == expected;
          const __m128i z = _mm_loadl_epi64(reinterpret_cast<const __m128i*>(z_row + 2 * j));
          out_of_range = _mm_or_si128(out_of_range, _mm_cmpgt_epi32(_mm_add_epi32(z, bias), limit));
        }
        success = headers && (_mm_movemask_epi8(out_of_range) & 0xFF) == 0;
      }
      if (success) {
        const __m128d step = _mm_set1_pd(a.zoom.theta() * two_sigma);
        a.xtilde = _mm_add_pd(a.prediction, _mm_mul_pd(step, load_indices(z_row + 2 * i)));
        __m128d coupling = _mm_setzero_pd();
        for (std::int64_t e = begin; e < end; ++e) {
          const __m128d copy = _mm_add_pd(A * copies[e].value, _mm_mul_pd(step, load_indices(z_row + 2 * indices[e])));
          copies[e].value = copy;
          coupling = _mm_add_pd(coupling, _mm_mul_pd(_mm_set1_pd(weights[e]), _mm_sub_pd(copy, a.xtilde)));
        }
        a.u = K * coupling;
      } else {
        a.xtilde = a.prediction;
        for (std::int64_t e = begin; e < end; ++e) copies[e].value = A * copies[e].value;
        a.u = _mm_setzero_pd();
      }
      (void)a.zoom.update(success);  // the firmware loop ignores the clamp status too
      _mm_storeu_pd(x_row + 2 * i, a.x);
      _mm_storeu_pd(xhat_row + 2 * i, a.xhat);
      _mm_storeu_pd(xtilde_row + 2 * i, a.xtilde);
      _mm_storeu_pd(u_row + 2 * i, a.u);
    }
    out.theta[k] = agents[0].zoom.theta();
  }
};

template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0;
}

}  // namespace

int main(int argc, char** argv) {
  const long N = argc > 1 ? std::atol(argv[1]) : 1000;
  const long steps = argc > 2 ? std::atol(argv[2]) : 100;
  if (N < 5 || steps < 6) {  // the ring with chords i±1, i±2 needs 5 agents; instant 5 is the first jammed one
    std::printf("usage: faithful_floor N STEPS [nodos] (N >= 5, STEPS >= 6)\n");
    return 2;
  }
  const bool dos = !(argc > 3 && std::strcmp(argv[3], "nodos") == 0);  // default: every fifth instant jammed
  RingProblem ring(N, steps, false, dos);
  RingTrace reference(N, steps), floor_trace(N, steps);
  // Both into pre-touched buffers (RingTrace zero-fills them), one thread.
  const auto t0 = std::chrono::steady_clock::now();
  const qcdos::host::SimReport rep = qcdos::host::run_network(ring.p, reference.o);
  const auto t1 = std::chrono::steady_clock::now();
  if (rep.status != qcdos::host::SimStatus::ok) {
    std::printf("run_network refused the problem: %s\n", rep.message.c_str());
    return 1;
  }
  // What the floor takes for granted of this problem: the channel is the
  // schedule, and every copy equals its sender's (run_network checks them too).
  bool as_assumed = true;
  for (long k = 0; k <= steps; ++k)
    as_assumed = as_assumed && reference.jo[k] == ring.jam[k] && reference.cm[k] == 0 && reference.pd[k] == 0 &&
                 reference.sm[k] == 0;

  Floor floor(ring);
  // Instant 0 as run_network records it (x0, y(0), zeros, θ0).
  for (long i = 0; i < N; ++i) _mm_storeu_pd(&floor_trace.x[2 * i], floor.agents[i].x);
  floor_trace.th[0] = ring.p.theta0;
  long mismatches = 0;
  CALLGRIND_START_INSTRUMENTATION;
  for (long k = 1; k <= steps; ++k) {
    floor.instant(k, floor_trace.o);
    mismatches += floor.check(floor_trace.o.xtilde + k * N * 2);
  }
  CALLGRIND_STOP_INSTRUMENTATION;
  const auto t2 = std::chrono::steady_clock::now();

  const bool same = same_bits(reference.x, floor_trace.x) && same_bits(reference.xh, floor_trace.xh) &&
                    same_bits(reference.xt, floor_trace.xt) && same_bits(reference.u, floor_trace.u) &&
                    same_bits(reference.z, floor_trace.z) && same_bits(reference.th, floor_trace.th) &&
                    std::memcmp(reference.ov.get(), floor_trace.ov.get(), (steps + 1) * N) == 0 && as_assumed;
  if (std::getenv("FLOOR_DEBUG")) {
    auto first = [&](const char* name, const auto& a, const auto& b) {
      for (std::size_t t = 0; t < a.size(); ++t)
        if (std::memcmp(&a[t], &b[t], sizeof(a[t])) != 0) {
          std::printf("%s differs first at flat %zu: %.17g vs %.17g\n", name, t, double(a[t]), double(b[t]));
          return;
        }
    };
    first("x", reference.x, floor_trace.x); first("xhat", reference.xh, floor_trace.xh);
    first("xtilde", reference.xt, floor_trace.xt); first("u", reference.u, floor_trace.u);
    first("z", reference.z, floor_trace.z); first("theta", reference.th, floor_trace.th);
  }
  const double firmware_s = std::chrono::duration<double>(t1 - t0).count();
  const double floor_s = std::chrono::duration<double>(t2 - t1).count();
  std::printf("N=%ld steps=%ld floor trace %s run_network's faithful trace; copy mismatches %ld; "
              "one thread, pre-touched buffers: run_network faithful %.4f s, floor %.4f s (with its check)\n",
              N, steps, same ? "equals" : "DIFFERS FROM", mismatches, firmware_s, floor_s);
  return same && mismatches == 0 ? 0 : 1;
}
