// Discrete-event network simulator: see qcdos_host/simulator.hpp for the model.
//
// Event order within one instant k (time kΔ), identical in both modes:
//   1. DoS on/off events with effect at or before k (DosTimeline sweep);
//   2. every plant steps with u(k−1) and every agent measures y(k), advances its
//      observer and encodes z(k)  (all transmissions of instant k are formed
//      before any delivery: the paper's synchronous sampling);
//   3. deliveries (zero latency): none if k is jammed, otherwise every directed
//      link j→i in receiver-then-neighbour order, minus per-link losses;
//   4. every agent closes the instant (decoders, θ, u(k));
//   5. recording and, in faithful mode, the bitwise copy-consistency check.
// No heap allocation happens inside the loop for the fixed-size kernels: all
// agents, plants, scratch vectors and packet buffers live in vectors sized
// during setup. Run-time-size (Eigen::Dynamic) kernels allocate Eigen
// temporaries inside the firmware calls; they exist for generality, not speed.
#include "qcdos_host/simulator.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <atomic>
#include <random>
#include <thread>
#include <type_traits>
#include <utility>
#include <vector>

#include "qcdos/agent.hpp"
#include "qcdos/linear_plant.hpp"
#include "qcdos/observer.hpp"
#include "qcdos/packet.hpp"
#include "qcdos/state_coder.hpp"
#include "qcdos_host/dos_timeline.hpp"
#include "shared_pair_kernel.hpp"

namespace qcdos::host {

const char* to_string(SimStatus s) noexcept {
  switch (s) {
    case SimStatus::ok: return "ok";
    case SimStatus::invalid_argument: return "invalid_argument";
    case SimStatus::model_refused: return "model_refused";
    case SimStatus::agent_refused: return "agent_refused";
    case SimStatus::dos_mismatch: return "dos_mismatch";
    case SimStatus::link_loss_shared: return "link_loss_shared";
    case SimStatus::too_many_agents: return "too_many_agents";
    case SimStatus::firmware_error: return "firmware_error";
  }
  return "unknown";
}

bool wire_ids(std::int64_t N, const std::int64_t* indptr, const std::int64_t* indices, std::uint16_t* ids,
              std::int64_t& colours) {
  constexpr std::int64_t kIds = 65536;
  if (N <= kIds) {
    for (std::int64_t i = 0; i < N; ++i) ids[i] = static_cast<std::uint16_t>(i);
    colours = N;
    return true;
  }
  // Greedy distance-2 colouring: an agent only has to tell its neighbours
  // apart (and from itself), like short link-layer addresses in a real mesh.
  // An agent and its neighbours need distinct ids: refuse a hub of degree
  // >= 65536 at once (the colouring would also be O(N * degree) there).
  for (std::int64_t i = 0; i < N; ++i)
    if (indptr[i + 1] - indptr[i] >= kIds) return false;
  std::vector<std::int64_t> colour(static_cast<std::size_t>(N), -1);
  std::vector<std::int64_t> stamp(kIds, -1);
  std::int64_t used = 0;
  for (std::int64_t i = 0; i < N; ++i) {
    for (std::int64_t e = indptr[i]; e < indptr[i + 1]; ++e) {
      const std::int64_t j = indices[e];
      if (colour[j] >= 0) stamp[colour[j]] = i;
      for (std::int64_t f = indptr[j]; f < indptr[j + 1]; ++f) {
        const std::int64_t l = indices[f];
        if (l != i && colour[l] >= 0) stamp[colour[l]] = i;
      }
    }
    std::int64_t c = 0;
    while (c < kIds && stamp[c] == i) ++c;
    if (c == kIds) return false;
    colour[i] = c;
    ids[i] = static_cast<std::uint16_t>(c);
    used = std::max(used, c + 1);
  }
  colours = used;
  return true;
}

namespace {

/// Portable uniform [0, 1) from the top 53 bits (std::uniform_real_distribution
/// is implementation-defined, so traces would differ between standard libraries).
struct LinkRng {
  explicit LinkRng(std::uint64_t seed) : engine(seed) {}
  double next() noexcept { return static_cast<double>(engine() >> 11) * 0x1.0p-53; }
  std::mt19937_64 engine;
};

template <class M>
void load(M& m, const double* p, Eigen::Index rows, Eigen::Index cols) {
  m.setZero(rows, cols);
  for (Eigen::Index r = 0; r < rows; ++r)
    for (Eigen::Index c = 0; c < cols; ++c) m(r, c) = static_cast<typename M::Scalar>(p[r * cols + c]);
}

// A plain copy of the (contiguous) vector: for fixed sizes the compiler turns
// the constant-size memcpy into one or two vector moves (no per-component loop,
// no call).
template <class Scalar, class Derived>
inline void put(Scalar* dst, const Eigen::PlainObjectBase<Derived>& v) noexcept {
  static_assert(std::is_same<Scalar, typename Derived::Scalar>::value, "put copies bits: types must match");
  std::memcpy(dst, v.data(), sizeof(Scalar) * static_cast<std::size_t>(v.size()));
}

/// True when the n = a.size() scalars of `a` and those at `b` differ in any bit.
template <class A>
inline bool bitwise_differ(const A& a, const typename A::Scalar* b) noexcept {
  constexpr std::size_t bytes = sizeof(typename A::Scalar) * static_cast<std::size_t>(A::SizeAtCompileTime);
  if constexpr (A::SizeAtCompileTime != Eigen::Dynamic && bytes % 8 == 0 && bytes <= 64) {
    // Fixed size: OR of the XORed 64-bit words, straight-line (no call, no loop).
    const unsigned char* pa = reinterpret_cast<const unsigned char*>(a.data());
    const unsigned char* pb = reinterpret_cast<const unsigned char*>(b);
    std::uint64_t diff = 0;
    for (std::size_t o = 0; o < bytes; o += 8) {
      std::uint64_t wa, wb;
      std::memcpy(&wa, pa + o, 8);
      std::memcpy(&wb, pb + o, 8);
      diff |= wa ^ wb;
    }
    return diff != 0;
  } else {
    return std::memcmp(a.data(), b, sizeof(typename A::Scalar) * static_cast<std::size_t>(a.size())) != 0;
  }
}

template <class Scalar, int N_, int W_, int V_>
struct Types {
  using Model = AgentModel<Scalar, N_, W_, V_>;
  using Plant = LinearPlant<Scalar, N_, W_, V_>;
  using Obs = Observer<Scalar, N_, W_, V_>;
  using Encoder = StateEncoder<Scalar, N_>;
  using State = Eigen::Matrix<Scalar, N_, 1>;
  using Input = Eigen::Matrix<Scalar, W_, 1>;
  using Output = Eigen::Matrix<Scalar, V_, 1>;

  static Status make_model(const SimProblem& p, Model& model) {
    typename Model::StateMatrix A;
    typename Model::InputMatrix B;
    typename Model::OutputMatrix C;
    typename Model::ObserverGain F;
    typename Model::FeedbackGain K;
    load(A, p.A, p.n, p.n);
    load(B, p.B, p.n, p.w);
    load(C, p.C, p.v, p.n);
    load(K, p.K, p.w, p.n);
    ObserverKind kind = ObserverKind::luenberger;
    if (p.F == nullptr) {
      kind = ObserverKind::measured_state;
      F.setZero(p.n, p.v);
    } else {
      load(F, p.F, p.n, p.v);
    }
    return model.configure(A, B, C, F, K, kind, static_cast<Scalar>(p.gamma1), static_cast<Scalar>(p.gamma2),
                           static_cast<Scalar>(p.theta0), static_cast<Scalar>(p.sigma), p.R);
  }

  static State initial_state(const SimProblem& p, std::int64_t i) {
    State x;
    x.setZero(p.n);
    for (Eigen::Index c = 0; c < p.n; ++c) x(c) = static_cast<Scalar>(p.x0[i * p.n + c]);
    return x;
  }
};

/// Summary recording: what the overwritten rows held that a summary needs.
template <class Scalar>
void tally_latest(const SimOutputs<Scalar>& out, std::int64_t k, std::int64_t row, std::int64_t N, Eigen::Index n) {
  if (!out.latest_only) return;
  std::int64_t zmax = 0, overflows = 0;
  const std::int32_t* z = out.z + row * n;
  for (std::int64_t e = 0; e < N * n; ++e) zmax = std::max<std::int64_t>(zmax, z[e] < 0 ? -std::int64_t{z[e]} : z[e]);
  for (std::int64_t i = 0; i < N; ++i) overflows += out.overflow[row + i] ? 1 : 0;
  out.z_max_abs[k] = zmax;
  out.overflow_count[k] = overflows;
}

template <class Scalar>
void record_zero_counters(const SimOutputs<Scalar>& out, std::int64_t k) {
  out.partial_deliveries[k] = 0;
  out.sync_mismatches[k] = 0;
  out.copy_mismatches[k] = 0;
}

SimReport failure(SimReport rep, SimStatus s, std::string message, std::int64_t instant = -1) {
  rep.status = s;
  rep.message = std::move(message);
  rep.instant = instant;
  return rep;
}

// ---------------------------------------------------------------- faithful mode

#if defined(__GNUC__)
#define QCDOS_HOST_NOINLINE __attribute__((noinline))
#else
#define QCDOS_HOST_NOINLINE
#endif

// x86-64 hosts: the shared-mode loops are compiled twice, for the baseline
// (SSE2) and for AVX2, and the AVX2 copy runs where the CPU has it. Same source,
// same IEEE operations (128-bit, VEX-encoded: three-operand forms need fewer
// register copies; no FMA: target("avx2") does not enable it and
// -ffp-contract=off forbids contraction), so the same bits — tested by running
// both (SimProblem::simd_baseline, set from QCDOS_SIMD=baseline by the
// bindings, forces the SSE2 copy).
#if QCDOS_QUANTIZER_SSE2 && defined(__x86_64__) && defined(__GNUC__)
#define QCDOS_HOST_AVX2_CLONES 1
#define QCDOS_TARGET_AVX2 __attribute__((target("avx2")))
#else
#define QCDOS_HOST_AVX2_CLONES 0
#define QCDOS_TARGET_AVX2
#endif

/// Which copy of the shared-mode loops runs: "avx2", "sse2" (the baseline) or
/// "scalar" (no SIMD kernels in this build).
const char* shared_simd_level(bool force_baseline) noexcept {
#if QCDOS_HOST_AVX2_CLONES
  if (force_baseline) return "sse2";
  return __builtin_cpu_supports("avx2") ? "avx2" : "sse2";
#elif QCDOS_QUANTIZER_SSE2
  (void)force_baseline;
  return "sse2";
#else
  (void)force_baseline;
  return "scalar";
#endif
}

/// Barrier for the few threads of one run, which meet once (shared mode) or
/// twice (faithful) per instant, thousands of times per run, microseconds apart:
/// spin on a generation counter with the CPU's pause hint, then yield, so that
/// an oversubscribed machine is not starved by the waiting thread.
class SpinBarrier {
 public:
  explicit SpinBarrier(int count) noexcept : count_(count) {}
  void arrive_and_wait() noexcept { (void)arrive_and_wait_any(false); }

  /// Also returns the OR of every thread's `flag` for this crossing, the same
  /// value for all of them: a collective decision (e.g. "someone failed: stop")
  /// that a fast thread's next phase cannot change before a slow one reads it.
  bool arrive_and_wait_any(bool flag) noexcept {
    const unsigned generation = generation_.load(std::memory_order_acquire);
    if (flag) pending_.store(true, std::memory_order_relaxed);
    if (waiting_.fetch_add(1, std::memory_order_acq_rel) + 1 == count_) {
      // Last to arrive: every flag is in (the acq_rel counter orders them).
      // The result of this crossing lives in the slot of its parity until
      // the crossing after next, which no thread can reach before reading it.
      results_[generation % 2] = pending_.exchange(false, std::memory_order_relaxed);
      waiting_.store(0, std::memory_order_relaxed);
      generation_.store(generation + 1, std::memory_order_release);
      return results_[generation % 2];
    }
    wait_for(generation);
    return results_[generation % 2];
  }

 private:
  void wait_for(unsigned generation) const noexcept {
    for (int spin = 0; generation_.load(std::memory_order_acquire) == generation; ++spin) {
      if (spin < 4000) {
#if QCDOS_QUANTIZER_SSE2
        _mm_pause();
#endif
      } else {
        std::this_thread::yield();
      }
    }
  }

  const int count_;
  std::atomic<int> waiting_{0};
  std::atomic<unsigned> generation_{0};
  std::atomic<bool> pending_{false};
  bool results_[2] = {false, false};  ///< written by the last arriver before the release store
};

/// Runs body(t) for t = 0 … team − 1, t = 0 on the calling thread, and
/// returns when all are done. If a thread cannot be started, none runs: team
/// becomes 1 and body(0) does all the work (the bodies derive their ranges
/// from `team`, and skip their barriers when it is 1).
template <class Body>
void run_on_team(int& team, Body& body) {
  if (team > 1) {
    std::vector<std::thread> workers;
    std::atomic<int> go{0};  // 1: run, −1: a thread could not be started
    try {
      for (int t = 1; t < team; ++t)
        workers.emplace_back([&body, &go, t] {
          int g;
          while ((g = go.load(std::memory_order_acquire)) == 0) std::this_thread::yield();
          if (g > 0) body(t);
        });
    } catch (...) {  // std::system_error: no more threads
      go.store(-1, std::memory_order_release);
      for (auto& th : workers) th.join();
      team = 1;
    }
    if (team > 1) {
      go.store(1, std::memory_order_release);
      body(0);
      for (auto& th : workers) th.join();
      return;
    }
  }
  body(0);
}

#ifdef QCDOS_TEST_FAULT_INJECTION
}  // namespace
// Test builds only (cpp/tests/test_threads): Agent::prepare "fails" for these
// agents at this instant, to exercise the threaded error path (no valid input
// makes the firmware fail inside the loop).
std::int64_t test_fail_agents[2] = {-1, -1};
std::int64_t test_fail_instant = -1;
namespace {
#endif

struct PhaseError {
  const char* what = nullptr;  ///< the failing firmware call, nullptr if none failed
  Status status = Status::ok;
};

/// The per-instant phases of faithful mode, one loop over all agents each.
/// They are kept out of line on purpose: inlined into the (large) run_faithful,
/// GCC's function-growth limits stopped it from inlining the firmware calls
/// (Agent::receive_from_slot → admit, finish, …) into these loops; as separate
/// functions they are small enough for that. One call per phase and instant.
template <class Scalar, class AgentT, class Plant>
struct FaithfulLoop {
  AgentT* agents;
  Plant* plants;
  std::int64_t N;
  Eigen::Index n, w;
  const std::int64_t* indptr;
  const std::int64_t* indices;
  bool wire_bytes;
  std::size_t pkt;
  std::uint8_t* buffers;
  std::size_t* lengths;
  bool lossy;
  double link_loss;
  LinkRng* rng;
  /// n as a compile-time constant where it is one (no load and multiplication
  /// per link for the sender's row offset j·n).
  static constexpr Eigen::Index kStateSize = AgentT::State::SizeAtCompileTime;
  Eigen::Index state_size() const noexcept { return kStateSize != Eigen::Dynamic ? kStateSize : n; }
  /// The packets of the current instant, one header per sender; their indices
  /// are the trace's z row. Receivers read these compact arrays instead of
  /// the senders' Agent objects: with a random graph the latter means a cache
  /// miss per link, the former stays in cache.
  PacketHeader* outbox;

  // Two passes over the agents per instant, each over a range [first, last)
  // (links are in receiver order, CSR, so a receiver's links are its own):
  //   open(k):  the copy check of instant k−1, then sample, observe, encode,
  //             transmit for instant k;
  //   close(k): deliveries to the agent, finish, record.
  // The work per agent is the same as in separate phases; fusing them reads
  // each Agent object twice per instant instead of five times, which is what
  // bounds this mode once the agents no longer fit in the cache (N = 10^4:
  // 4.6 MB of Agent objects).

  /// Instant k's deliveries to agent i: every link j → i in slot order.
  QCDOS_ALWAYS_INLINE void deliver_to(std::int64_t i, const std::int32_t* z_row, std::int64_t& sync,
                                      std::int64_t& rejected) const {
    const std::int64_t begin = indptr[i], end = indptr[i + 1];
    AgentT& a = agents[i];
    if (!wire_bytes && !lossy) {
      // The common case: every link delivers (header, indices). Slot s of
      // agent i is its link begin + s (Agent::configure took them in CSR order).
      // A loop of its own, without the per-link tests of the options below.
      const Eigen::Index sn = state_size();
      std::size_t slot = 0;
      for (std::int64_t e = begin; e < end; ++e, ++slot) {
        const std::int64_t j = indices[e];
        const Status s = a.receive_from_slot(slot, outbox[j], z_row + j * sn);
        if (s != Status::ok) {
          if (s == Status::packet_sync_mismatch) ++sync;
          else ++rejected;
        }
      }
      return;
    }
    for (std::int64_t e = begin; e < end; ++e) {
      if (lossy && rng->next() < link_loss) continue;  // one thread only (the draws are in link order)
      const std::int64_t j = indices[e];
      const Status s = wire_bytes ? a.receive_packet(buffers + j * pkt, lengths[j])
                                  : a.receive_from_slot(static_cast<std::size_t>(e - begin), outbox[j],
                                                        z_row + j * state_size());
      if (s == Status::packet_sync_mismatch) ++sync;
      else if (s != Status::ok) ++rejected;
    }
  }

  /// Instant k−1's check for receivers in [first, last) (when `check_previous`:
  /// k ≥ 2; see check()), then instant k's sample, observe, encode, transmit.
  QCDOS_HOST_NOINLINE PhaseError open(std::int64_t first, std::int64_t last, bool check_previous,
                                      const Scalar* xtilde_previous, Scalar theta0, std::int64_t& copies,
                                      std::int64_t& theta_mismatches, bool* overflow_row, std::int32_t* z_row,
                                      std::int64_t& failed_at) const {
    AgentT* const agents = this->agents;
    Plant* const plants = this->plants;
    PacketHeader* const outbox = this->outbox;
    const Eigen::Index n = this->n;
    const bool wire_bytes = this->wire_bytes;
    CopyCheck check(*this, xtilde_previous);
    std::int64_t mismatched_theta = 0;
    for (std::int64_t i = first; i < last; ++i) {
      failed_at = i;
      AgentT& a = agents[i];
      if (check_previous) {
        mismatched_theta += a.theta() != theta0 ? 1 : 0;
        check.links(i);
      }
#ifdef QCDOS_TEST_FAULT_INJECTION
      // Two statuses, so that the report shows which agent's failure it kept.
      if ((i == test_fail_agents[0] || i == test_fail_agents[1]) && std::int64_t(a.step()) + 1 == test_fail_instant)
        return PhaseError{"prepare", i == test_fail_agents[0] ? Status::invalid_argument : Status::dimension_mismatch};
#endif
      plants[i].step(a.input());
      Status s = a.measure(plants[i].output());
      if (s != Status::ok) return PhaseError{"measure", s};
      s = a.prepare();
      if (is_error(s)) return PhaseError{"prepare", s};
      overflow_row[i] = s == Status::quantizer_overflow;
      outbox[i] = a.outgoing_header();
      put(z_row + i * n, a.outgoing_indices());  // z(k) is final once prepared
      if (wire_bytes) {
        s = a.write_packet(buffers + i * pkt, pkt, lengths[i]);
        if (s != Status::ok) return PhaseError{"write_packet", s};
      }
    }
    if (check_previous) {
      theta_mismatches += mismatched_theta;
      copies += check.mismatches(first, last);
    }
    return PhaseError{};
  }

  /// Instant k for agents in [first, last): deliveries (unless jammed), finish,
  /// and the trace rows of instant k (`now`, row 0; z was recorded in open()).
  template <class Input>
  QCDOS_HOST_NOINLINE PhaseError close(std::int64_t first, std::int64_t last, bool deliveries,
                                       const SimOutputs<Scalar>& now, Input& u_scratch, std::int64_t& sync,
                                       std::int64_t& rejected, std::int64_t& partial, std::int64_t& failed_at) const {
    AgentT* const agents = this->agents;
    Plant* const plants = this->plants;
    const Eigen::Index n = this->n, w = this->w;
    // Locals: stores to the output arrays could otherwise alias these pointers.
    const std::int32_t* const z_row = now.z;
    Scalar* const out_x = now.x;
    Scalar* const out_xhat = now.xhat;
    Scalar* const out_xtilde = now.xtilde;
    Scalar* const out_u = now.u;
    for (std::int64_t i = first; i < last; ++i) {
      failed_at = i;
      if (deliveries) deliver_to(i, z_row, sync, rejected);
      AgentT& a = agents[i];
      const Status s = a.finish(u_scratch);
      if (s == Status::partial_delivery) ++partial;
      else if (is_error(s)) return PhaseError{"finish", s};
      put(out_x + i * n, plants[i].state());
      put(out_xhat + i * n, a.estimate());
      put(out_xtilde + i * n, a.own_decoded());
      put(out_u + i * w, a.input());
    }
    return PhaseError{};
  }

  /// The check of the last instant (no open() follows it).
  QCDOS_HOST_NOINLINE void check(std::int64_t first, std::int64_t last, const Scalar* xtilde_row, Scalar theta0,
                                 std::int64_t& copies, std::int64_t& theta_mismatches) const {
    std::int64_t mismatched_theta = 0;
    for (std::int64_t i = first; i < last; ++i) mismatched_theta += agents[i].theta() != theta0 ? 1 : 0;
    theta_mismatches += mismatched_theta;
    CopyCheck check(*this, xtilde_row);
    for (std::int64_t i = first; i < last; ++i) check.links(i);
    copies += check.mismatches(first, last);
  }

  /// Every decoder copy a receiver holds of x̃_j against the sender's own copy
  /// (the recorded x̃ row of the same instant), bit for bit, after all agents
  /// closed the instant (open() and check() compare θ with agent 0's beside it).
  class CopyCheck {
   public:
    CopyCheck(const FaithfulLoop& loop, const Scalar* xtilde_row) noexcept : loop_(loop), row_(xtilde_row) {}
    /// Looks at receiver i's copies.
    QCDOS_ALWAYS_INLINE void links(std::int64_t i) noexcept {
#if QCDOS_QUANTIZER_SSE2
      if constexpr (kOneRegister) {
        // AND the byte-equality masks of all links; mismatches() counts per
        // link only if some copy differs (which the paper's global DoS never
        // causes: only per-link loss or a partial delivery do).
        const AgentT& a = loop_.agents[i];
        const std::int64_t* const end = loop_.indices + loop_.indptr[i + 1];
        std::size_t slot = 0;
        for (const std::int64_t* j = loop_.indices + loop_.indptr[i]; j != end; ++j, ++slot) {
          const __m128i held = _mm_loadu_si128(reinterpret_cast<const __m128i*>(a.neighbour(slot).decoder.value().data()));
          const __m128i own = _mm_loadu_si128(reinterpret_cast<const __m128i*>(row_ + *j * kStateSize));
          equal_ = _mm_and_si128(equal_, _mm_cmpeq_epi8(held, own));
        }
        return;
      }
#endif
      (void)i;
    }
    /// The number of links into [first, last) whose copies differ (links() saw them all).
    std::int64_t mismatches(std::int64_t first, std::int64_t last) const noexcept {
#if QCDOS_QUANTIZER_SSE2
      if constexpr (kOneRegister)
        if (_mm_movemask_epi8(equal_) == 0xFFFF) return 0;
#endif
      const Eigen::Index sn = loop_.state_size();
      std::int64_t differ = 0;
      for (std::int64_t i = first; i < last; ++i) {
        const AgentT& a = loop_.agents[i];
        for (std::int64_t e = loop_.indptr[i]; e < loop_.indptr[i + 1]; ++e)
          differ += bitwise_differ(a.neighbour(static_cast<std::size_t>(e - loop_.indptr[i])).decoder.value(),
                                   row_ + loop_.indices[e] * sn) ? 1 : 0;
      }
      return differ;
    }

   private:
    using State = typename AgentT::State;
    // One 16-byte register per copy (two doubles, or four floats): compared bytewise.
    static constexpr bool kOneRegister = State::SizeAtCompileTime != Eigen::Dynamic && sizeof(State) == 16;
    const FaithfulLoop& loop_;
    const Scalar* row_;
#if QCDOS_QUANTIZER_SSE2
    __m128i equal_ = _mm_set1_epi8(-1);
#endif
  };
};

template <class Scalar, int N_, int W_, int V_, int MaxNb>
SimReport run_faithful(const SimProblem& p, const SimOutputs<Scalar>& out, DosTimeline& tl, SimReport rep) {
  using T = Types<Scalar, N_, W_, V_>;
  using AgentT = Agent<Scalar, N_, W_, V_, MaxNb>;
  typename T::Model model;  // one shared copy: agents keep a pointer to it
  if (T::make_model(p, model) != Status::ok) return failure(rep, SimStatus::model_refused, "AgentModel::configure refused the model");

  const std::int64_t N = p.N, steps = p.steps;
  const Eigen::Index n = p.n, w = p.w;
  const std::int64_t* indptr = p.indptr;
  const std::int64_t* indices = p.indices;
  const std::int64_t nnz = indptr[N];

  std::vector<std::uint16_t> ids(static_cast<std::size_t>(N));
  if (!wire_ids(N, indptr, indices, ids.data(), rep.wire_id_colours))
    return failure(rep, SimStatus::too_many_agents,
                   "faithful mode: packets carry 16-bit sender ids and no distance-2 colouring of this graph fits in "
                   "65536 ids; use mode='shared'");
  rep.short_addresses = N > 65536;
  std::vector<std::uint16_t> nb_ids(static_cast<std::size_t>(nnz));
  std::vector<Scalar> nb_w(static_cast<std::size_t>(nnz));
  for (std::int64_t e = 0; e < nnz; ++e) {
    nb_ids[e] = ids[indices[e]];
    nb_w[e] = static_cast<Scalar>(p.weights[e]);
  }

  std::vector<AgentT> agents(static_cast<std::size_t>(N));
  std::vector<typename T::Plant> plants(static_cast<std::size_t>(N));
  for (std::int64_t i = 0; i < N; ++i) {
    const Status s = agents[i].configure(&model, ids[i], nb_ids.data() + indptr[i], nb_w.data() + indptr[i],
                                         static_cast<std::size_t>(indptr[i + 1] - indptr[i]));
    if (s != Status::ok) return failure(rep, SimStatus::agent_refused, std::string("Agent::configure: ") + qcdos::to_string(s));
    if (plants[i].configure(model.A, model.B, model.C, T::initial_state(p, i)) != Status::ok)
      return failure(rep, SimStatus::model_refused, "LinearPlant::configure refused the plant");
  }
  const std::size_t pkt = p.wire_bytes ? packet_size(static_cast<std::size_t>(n), p.R) : 0;
  std::vector<std::uint8_t> buffers(static_cast<std::size_t>(N) * pkt);
  std::vector<std::size_t> lengths(p.wire_bytes ? static_cast<std::size_t>(N) : 0);
  rep.bytes_per_agent = sizeof(AgentT) + sizeof(typename T::Plant) + sizeof(PacketHeader) + pkt +
                        (p.wire_bytes ? sizeof(std::size_t) : 0);

  LinkRng rng(p.seed);
  const bool lossy = p.link_loss > 0.0;
  typename T::Input u_scratch;
  u_scratch.setZero(w);

  // Instant 0.
  tl.rewind();
  out.jammed[0] = tl.advance_to(0);
  for (std::int64_t i = 0; i < N; ++i) {
    const Status s = agents[i].start(plants[i].output());
    if (s != Status::ok) return failure(rep, SimStatus::firmware_error, std::string("Agent::start: ") + qcdos::to_string(s), 0);
    put(out.x + i * n, plants[i].state());
    put(out.xhat + i * n, agents[i].estimate());
    put(out.xtilde + i * n, agents[i].own_decoded());
    put(out.z + i * n, agents[i].outgoing_indices());
    put(out.u + i * w, agents[i].input());
    out.overflow[i] = false;
  }
  out.theta[0] = agents[0].theta();
  record_zero_counters(out, 0);
  tally_latest(out, 0, 0, N, n);

  std::vector<PacketHeader> outbox(static_cast<std::size_t>(N));
  using Loop = FaithfulLoop<Scalar, AgentT, typename T::Plant>;
  const Loop loop{agents.data(), plants.data(), N, n, w, indptr, indices, p.wire_bytes, pkt, buffers.data(),
                  lengths.data(), lossy, p.link_loss, &rng, outbox.data()};

  // Channel state per instant (one serial pass: the timeline is a sweep).
  std::vector<char> jams(static_cast<std::size_t>(steps) + 1, 0);
  for (std::int64_t k = 1; k <= steps; ++k) {
    jams[k] = tl.advance_to(k);
    out.jammed[k] = jams[k] != 0;
  }
  rep.dos_events = tl.processed();

  // Threads: contiguous agent ranges, at least 512 agents each, two barriers
  // per instant (after open(), whose packets the deliveries read; after
  // close(), whose recorded x̃ row and θ the next open()'s check reads). Not
  // with per-link loss (its random draws are taken in link order) nor with
  // summary recording (one reused row).
  int team = 1;
  if (!lossy && !out.latest_only)
    team = static_cast<int>(std::max<std::int64_t>(1, std::min<std::int64_t>(p.threads, N / 512)));
  struct Tally {
    std::vector<std::int64_t> sync, partial, copies;  // per instant
    std::int64_t rejected = 0, theta_mismatches = 0;
    PhaseError error;
    std::int64_t error_agent = -1, error_instant = -1;
  };
  std::vector<Tally> tallies(static_cast<std::size_t>(team));
  for (Tally& t : tallies) {
    t.sync.assign(static_cast<std::size_t>(steps) + 1, 0);
    t.partial.assign(static_cast<std::size_t>(steps) + 1, 0);
    t.copies.assign(static_cast<std::size_t>(steps) + 1, 0);
  }
  std::vector<typename T::Input> u_scratches(static_cast<std::size_t>(team), u_scratch);
  SpinBarrier barrier(team);
  auto instants = [&](int t) {
    const std::int64_t first = N * t / team, last = N * (t + 1) / team;
    Tally& tally = tallies[t];
    auto fail = [&](const PhaseError& e, std::int64_t agent, std::int64_t k) {
      tally.error = e;
      tally.error_agent = agent;
      tally.error_instant = k;
    };
    // All threads stop together, after the phase in which any of them failed.
    auto stop_after_phase = [&](bool failed_here) {
      return team > 1 ? barrier.arrive_and_wait_any(failed_here) : failed_here;
    };
    Scalar theta0 = agents[0].theta();  // θ(k−1) as agent 0 holds it, for the check of instant k−1
    for (std::int64_t k = 1; k <= steps; ++k) {
      const SimOutputs<Scalar> now = out.at(k, N, n, w);  // the rows that hold instant k
      // x̃ of instant k−1 is still in its row when open(k) reads it: open() writes
      // no x̃, and rows are rewritten by close() only (cycled rows two instants
      // later; with latest_only, one thread, the same row by close(k) itself).
      const Scalar* const xtilde_previous = out.at(k - 1, N, n, w).xtilde;
      std::int64_t at = -1;
      // 5. the check of k−1 (every decoder copy must equal the sender's own copy, bit for bit);
      // 2. sample, observe, encode, transmit for k.
      PhaseError err = loop.open(first, last, k >= 2, xtilde_previous, theta0, tally.copies[k - 1],
                                 tally.theta_mismatches, now.overflow, now.z, at);
      if (err.what != nullptr) fail(err, at, k);
      if (stop_after_phase(err.what != nullptr)) return;
      // 3. deliveries, 4. close the instant, 5. record (the receiver's own agents only).
      err = loop.close(first, last, jams[k] == 0, now, u_scratches[t], tally.sync[k], tally.rejected,
                       tally.partial[k], at);
      if (err.what != nullptr) fail(err, at, k);
      tally_latest(now, k, 0, N, n);  // summary recording: one thread only (see above)
      if (stop_after_phase(err.what != nullptr)) return;
      theta0 = agents[0].theta();
      if (t == 0) {
        out.theta[k] = theta0;
        if (rep.zoom_guard_from < 0 && agents[0].zoom().guard_engaged()) rep.zoom_guard_from = k;
      }
    }
    if (steps >= 1)
      loop.check(first, last, out.at(steps, N, n, w).xtilde, theta0, tally.copies[steps], tally.theta_mismatches);
  };
  run_on_team(team, instants);
  rep.threads = team;
  // The failure a serial run reports: the earliest instant, then the lowest agent.
  const Tally* bad = nullptr;
  for (const Tally& t : tallies)
    if (t.error.what != nullptr &&
        (bad == nullptr || t.error_instant < bad->error_instant ||
         (t.error_instant == bad->error_instant && t.error_agent < bad->error_agent)))
      bad = &t;
  if (bad != nullptr)
    return failure(rep, SimStatus::firmware_error, std::string(bad->error.what) + ": " + qcdos::to_string(bad->error.status),
                   bad->error_instant);
  for (std::int64_t k = 1; k <= steps; ++k) {
    std::int64_t sync = 0, partial = 0, copies = 0;
    for (const Tally& t : tallies) {
      sync += t.sync[k];
      partial += t.partial[k];
      copies += t.copies[k];
    }
    out.partial_deliveries[k] = partial;
    out.sync_mismatches[k] = sync;
    out.copy_mismatches[k] = copies;
  }
  for (const Tally& t : tallies) {
    rep.rejected_packets += t.rejected;
    rep.theta_mismatches += t.theta_mismatches;
  }
  return rep;
}

// ---------------------------------------------------------------- shared mode

/// The two per-instant loops of shared mode, out of line for the same reason as
/// FaithfulLoop (so that the firmware calls inside them are inlined).
template <class Scalar, int N_, int W_, int V_>
struct SharedLoop {
  using T = Types<Scalar, N_, W_, V_>;
  // Fixed sizes: Eigen evaluates `v += B * u` coefficient-wise as v + (B u), so
  // a precomputed B u gives the same bits. Run-time sizes go through GEMV,
  // which accumulates differently (signed zeros): keep the plain expressions.
  static constexpr bool kReuseBu = N_ != Eigen::Dynamic && W_ != Eigen::Dynamic;
  static constexpr bool kFixed = kReuseBu && V_ != Eigen::Dynamic;
  /// Two agents per SSE2 register (shared_pair_kernel.hpp) where it applies.
  static constexpr bool kPairs = std::is_same<Scalar, double>::value && kFixed && detail::kPairKernelApplies<N_, W_, V_>;
  using Pair = typename detail::PairStorage<Scalar, N_, W_, V_>::type;

  const typename T::Model& model;
  std::int64_t N;
  Eigen::Index n, w;
  const std::int64_t* indptr;
  typename T::State* x;
  typename T::Obs* obs;
  typename T::Encoder* enc;
  typename T::Input* u;
  const typename T::State* const* nb_x;
  const typename T::State* nb_wv;
  // Scratch, sized during setup (run-time-size kernels would allocate otherwise).
  typename T::State& next;
  typename T::State& coupling;
  typename T::State& bu;
  typename T::Output& y;
  const std::int64_t* offsets;  ///< per link j → i: j·n, where x̃_j starts in a trace row
  const Scalar* weights;
  bool unit_weights;  ///< every a_ij == 1: the coupling skips the multiplications (1·d == d exactly)
  /// Every agent has this many neighbours (2, 3 or 4: rings, cubic and
  /// 4-regular graphs), else 0: the control loop then has a compile-time trip
  /// count (unrolled, no per-agent loop tests) instead of the general loop.
  int uniform_degree;
  Pair* pairs;        ///< kPairs: ceil(N/2) pairs, u has N + 1 entries (the last one zero)
  bool wide;          ///< run the AVX2 copies of the fixed-size loops (shared_simd_level)

  // Plant, observer, encoder and the agent's decoder (the one copy all its
  // neighbours share): the same expressions as LinearPlant::step,
  // Agent::measure/prepare/finish (so the rounding is the same). The decoder
  // of agent i only needs agent i's own z(k), so it is advanced right after
  // encoding, while everything is still in registers. B u(k−1) is formed once
  // for the plant and the observer (Observer::advance_with_bu: same value).
  /// Agents [first, last) (first even: whole pairs); the Eigen kernels below
  /// run all agents (they share scratch vectors: one thread only).
  void advance(const SimOutputs<Scalar>& out, std::int64_t row, bool jam, Scalar theta_prev, std::int64_t first = 0,
               std::int64_t last = -1) const {
    if (last < 0) last = N;
    if constexpr (kPairs) {
      const bool measured = model.observer_kind == ObserverKind::measured_state;
      if (measured) {
        if (jam) advance_pairs<ObserverKind::measured_state, false>(out, row, theta_prev, first, last);
        else advance_pairs<ObserverKind::measured_state, true>(out, row, theta_prev, first, last);
      } else {
        if (jam) advance_pairs<ObserverKind::luenberger, false>(out, row, theta_prev, first, last);
        else advance_pairs<ObserverKind::luenberger, true>(out, row, theta_prev, first, last);
      }
    } else if constexpr (kReuseBu) {
      // Fixed sizes: the observer kind and the channel outcome become template
      // parameters, so the loop body has no per-agent branch on them.
      const bool measured = model.observer_kind == ObserverKind::measured_state;
      if (measured) {
        if (jam) advance_fixed<ObserverKind::measured_state, false>(out, row, theta_prev);
        else advance_fixed<ObserverKind::measured_state, true>(out, row, theta_prev);
      } else {
        if (jam) advance_fixed<ObserverKind::luenberger, false>(out, row, theta_prev);
        else advance_fixed<ObserverKind::luenberger, true>(out, row, theta_prev);
      }
    } else {
      advance_dynamic(out, row, jam, theta_prev);
    }
  }

  /// The matrices the loop reads, copied into the loop's own frame: the
  /// compiler may then keep them in registers (a reference to the model could
  /// alias the output arrays it stores to). The observer kind is a constant
  /// here (Observer reads `model.observer_kind`).
  template <ObserverKind Kind>
  struct LoopModel {
    static constexpr ObserverKind observer_kind = Kind;
    typename T::Model::StateMatrix A;
    typename T::Model::InputMatrix B;
    typename T::Model::OutputMatrix C;
    typename T::Model::ObserverGain F;
  };

  template <ObserverKind Kind, bool Success>
  QCDOS_HOST_NOINLINE void advance_fixed(const SimOutputs<Scalar>& out, std::int64_t row, Scalar theta_prev) const {
    const LoopModel<Kind> m{model.A, model.B, model.C, model.F};
    const UniformQuantizer<Scalar> quantizer = model.quantizer;
    const Scalar step = theta_prev * model.two_sigma;
    typename T::State* const x = this->x;
    typename T::Obs* const obs = this->obs;
    typename T::Encoder* const enc = this->enc;
    const typename T::Input* const u = this->u;
    const std::int64_t N = this->N;
    constexpr Eigen::Index n = N_;
    Scalar* const out_x = out.x + row * n;
    Scalar* const out_xhat = out.xhat + row * n;
    Scalar* const out_xtilde = out.xtilde + row * n;
    std::int32_t* const out_z = out.z + row * n;
    bool* const out_overflow = out.overflow + row;
    for (std::int64_t i = 0; i < N; ++i) {
      typename T::State bu, next;
      typename T::Output y;
      bu.noalias() = m.B * u[i];
      next.noalias() = m.A * x[i];
      next += bu;
      x[i] = next;
      y.noalias() = m.C * next;
      obs[i].advance_with_bu(m, y, bu);
      out_overflow[i] = enc[i].encode_and_close(m.A, obs[i].estimate(), theta_prev, quantizer, Success, step);
      put(out_x + i * n, next);
      put(out_xhat + i * n, obs[i].estimate());
      put(out_xtilde + i * n, enc[i].value());
      put(out_z + i * n, enc[i].indices());
    }
  }

#if QCDOS_QUANTIZER_SSE2
  template <ObserverKind Kind, bool Success>
  void advance_pairs(const SimOutputs<Scalar>& out, std::int64_t row, Scalar theta_prev, std::int64_t first, std::int64_t last) const {
#if QCDOS_HOST_AVX2_CLONES
    if (wide) return advance_pairs_avx2<Kind, Success>(out, row, theta_prev, first, last);
#endif
    advance_pairs_baseline<Kind, Success>(out, row, theta_prev, first, last);
  }
  template <ObserverKind Kind, bool Success>
  QCDOS_HOST_NOINLINE void advance_pairs_baseline(const SimOutputs<Scalar>& out, std::int64_t row, Scalar theta_prev, std::int64_t first, std::int64_t last) const {
    advance_pairs_body<Kind, Success>(out, row, theta_prev, first, last);
  }
#if QCDOS_HOST_AVX2_CLONES
  template <ObserverKind Kind, bool Success>
  QCDOS_HOST_NOINLINE QCDOS_TARGET_AVX2 void advance_pairs_avx2(const SimOutputs<Scalar>& out, std::int64_t row,
                                                                Scalar theta_prev, std::int64_t first,
                                                                std::int64_t last) const {
    advance_pairs_body<Kind, Success>(out, row, theta_prev, first, last);
  }
#endif
  template <ObserverKind Kind, bool Success>
  QCDOS_ALWAYS_INLINE void advance_pairs_body(const SimOutputs<Scalar>& out, std::int64_t row, Scalar theta_prev, std::int64_t first, std::int64_t last) const {
    using K = detail::PairKernel<N_, W_, V_>;
    const typename K::Coefficients k(model);
    const UniformQuantizer<double> quantizer = model.quantizer;
    const __m128d theta = _mm_set1_pd(theta_prev), step = _mm_set1_pd(theta_prev * model.two_sigma);
    constexpr Eigen::Index n = N_, w = W_;
    Pair* const pairs = this->pairs;
    const double* const u = this->u[0].data();  // N + 1 contiguous inputs of w doubles
    double* const out_x = out.x + row * n;
    double* const out_xhat = out.xhat + row * n;
    double* const out_xtilde = out.xtilde + row * n;
    std::int32_t* const out_z = out.z + row * n;
    bool* const out_overflow = out.overflow + row;
    const std::int64_t full = last / 2;  // pairs [first / 2, full) are whole
    for (std::int64_t p = first / 2; p < full; ++p) {
      const std::int64_t i = 2 * p;
      K::template advance_pair<Kind, Success, true>(pairs[p], k, quantizer, theta, step, u + i * w, u + (i + 1) * w,
                                                     out_x + i * n, out_xhat + i * n, out_xtilde + i * n,
                                                     out_z + i * n, out_overflow + i);
    }
    if (last % 2 != 0) {  // the last agent (last == N) alone in lane 0; lane 1 is padding (zero input, never recorded)
      const std::int64_t i = last - 1;
      K::template advance_pair<Kind, Success, false>(pairs[full], k, quantizer, theta, step, u + i * w, u + N * w,
                                                      out_x + i * n, out_xhat + i * n, out_xtilde + i * n,
                                                      out_z + i * n, out_overflow + i);
    }
  }
#else
  template <ObserverKind Kind, bool Success>
  void advance_pairs(const SimOutputs<Scalar>&, std::int64_t, Scalar, std::int64_t, std::int64_t) const {}
#endif

  QCDOS_HOST_NOINLINE void advance_dynamic(const SimOutputs<Scalar>& out, std::int64_t row, bool jam, Scalar theta_prev) const {
    const Scalar step = theta_prev * model.two_sigma;
    typename T::State& next = this->next;  // run-time sizes: the scratch sized during setup (no heap here)
    typename T::Output& y = this->y;
    for (std::int64_t i = 0; i < N; ++i) {
      next.noalias() = model.A * x[i];
      next.noalias() += model.B * u[i];
      x[i] = next;
      y.noalias() = model.C * x[i];
      obs[i].advance(model, y, u[i]);
      out.overflow[row + i] = enc[i].encode(model.A, obs[i].estimate(), theta_prev, model.quantizer);
      if (!jam) enc[i].update(model.A, step);
      else enc[i].predict(model.A);
      put(out.x + (row + i) * n, x[i]);
      put(out.xhat + (row + i) * n, obs[i].estimate());
      put(out.xtilde + (row + i) * n, enc[i].value());
      put(out.z + (row + i) * n, enc[i].indices());
    }
  }

  // Control: the neighbour sum in the agents' slot order (CSR, ascending j).
  void control(const SimOutputs<Scalar>& out, std::int64_t row, bool jam, std::int64_t first = 0,
               std::int64_t last = -1) const {
    if (last < 0) last = N;
    if constexpr (kFixed) {
      if (jam) control_jammed(out, row, first, last);
      else if (unit_weights) control_by_degree<true>(out, row, first, last);
      else control_by_degree<false>(out, row, first, last);
    } else {
      control_dynamic(out, row, jam);
    }
  }

  // Fixed sizes: the neighbours' x̃_j(k) are read from the trace row that
  // advance() has just written (AoS, compact: a random graph's neighbours stay
  // in cache better than in the state arrays). u = K Σ_j a_ij (x̃_j − x̃_i), the
  // sum from zero in slot order, as Agent::finish.
  template <bool UnitWeights>
  void control_by_degree(const SimOutputs<Scalar>& out, std::int64_t row, std::int64_t first, std::int64_t last) const {
    switch (uniform_degree) {
      case 2: return control_fixed<UnitWeights, 2>(out, row, first, last);
      case 3: return control_fixed<UnitWeights, 3>(out, row, first, last);
      case 4: return control_fixed<UnitWeights, 4>(out, row, first, last);
      default: return control_fixed<UnitWeights, 0>(out, row, first, last);
    }
  }
  template <bool UnitWeights, int Degree>
  void control_fixed(const SimOutputs<Scalar>& out, std::int64_t row, std::int64_t first, std::int64_t last) const {
#if QCDOS_HOST_AVX2_CLONES
    if (wide) return control_fixed_avx2<UnitWeights, Degree>(out, row, first, last);
#endif
    control_fixed_baseline<UnitWeights, Degree>(out, row, first, last);
  }
  template <bool UnitWeights, int Degree>
  QCDOS_HOST_NOINLINE void control_fixed_baseline(const SimOutputs<Scalar>& out, std::int64_t row, std::int64_t first, std::int64_t last) const {
    control_fixed_body<UnitWeights, Degree>(out, row, first, last);
  }
#if QCDOS_HOST_AVX2_CLONES
  template <bool UnitWeights, int Degree>
  QCDOS_HOST_NOINLINE QCDOS_TARGET_AVX2 void control_fixed_avx2(const SimOutputs<Scalar>& out, std::int64_t row, std::int64_t first, std::int64_t last) const {
    control_fixed_body<UnitWeights, Degree>(out, row, first, last);
  }
#endif
  template <bool UnitWeights, class State, int... S>
  static QCDOS_ALWAYS_INLINE void add_links(State& coupling, const Scalar* xt, const std::int64_t* o, const Scalar* wt,
                                            const State& xi, std::integer_sequence<int, S...>) noexcept {
    if constexpr (UnitWeights) ((coupling += Eigen::Map<const State>(xt + o[S]) - xi), ...);
    else ((coupling += wt[S] * (Eigen::Map<const State>(xt + o[S]) - xi)), ...);
    (void)wt;
  }
  template <bool UnitWeights, int Degree>
  QCDOS_ALWAYS_INLINE void control_fixed_body(const SimOutputs<Scalar>& out, std::int64_t row, std::int64_t first, std::int64_t last) const {
    using State = typename T::State;
    const typename T::Model::FeedbackGain K = model.K;
    typename T::Input* const u = this->u;
    const std::int64_t* const indptr = this->indptr;
    const std::int64_t* const offsets = this->offsets;
    const Scalar* const weights = this->weights;
    constexpr Eigen::Index n = N_, w = W_;
    const Scalar* const xt = out.xtilde + row * n;
    Scalar* const out_u = out.u + row * w;
#if QCDOS_QUANTIZER_SSE2
    __m128d k0 = _mm_setzero_pd(), k1 = _mm_setzero_pd();  // K's columns (n = w = 2)
    if constexpr (N_ == 2 && W_ == 2) {
      k0 = _mm_set_pd(K(1, 0), K(0, 0));
      k1 = _mm_set_pd(K(1, 1), K(0, 1));
    }
#endif
    const std::int64_t* o = offsets + indptr[first];  // walks all links of the range, receiver by receiver
    const Scalar* wt = weights + indptr[first];
    for (std::int64_t i = first; i < last; ++i) {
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
        for (; o != pairs_end; o += 2, wt += 2) {
          if constexpr (UnitWeights) {
            coupling += Eigen::Map<const State>(xt + o[0]) - xi;
            coupling += Eigen::Map<const State>(xt + o[1]) - xi;
          } else {
            coupling += wt[0] * (Eigen::Map<const State>(xt + o[0]) - xi);
            coupling += wt[1] * (Eigen::Map<const State>(xt + o[1]) - xi);
          }
        }
        if (o != end) {
          if constexpr (UnitWeights) coupling += Eigen::Map<const State>(xt + o[0]) - xi;
          else coupling += wt[0] * (Eigen::Map<const State>(xt + o[0]) - xi);
          ++o;
          ++wt;
        }
      }
      typename T::Input ui;
#if QCDOS_QUANTIZER_SSE2
      if constexpr (N_ == 2 && W_ == 2 && std::is_same<Scalar, double>::value) {
        // u = K(:,0) c0 + K(:,1) c1: row r is K(r,0) c0 + K(r,1) c1, the sum
        // Eigen's fixed-size product forms, without the round trip of the
        // coupling through memory that GCC makes for it.
        const __m128d c = _mm_loadu_pd(coupling.data());
        const __m128d v = _mm_add_pd(_mm_mul_pd(k0, _mm_unpacklo_pd(c, c)), _mm_mul_pd(k1, _mm_unpackhi_pd(c, c)));
        _mm_storeu_pd(ui.data(), v);
      } else
#endif
      {
        ui.noalias() = K * coupling;
      }
      u[i] = ui;
      put(out_u + i * w, ui);
    }
  }

  QCDOS_HOST_NOINLINE void control_jammed(const SimOutputs<Scalar>& out, std::int64_t row, std::int64_t first,
                                          std::int64_t last) const {
    for (std::int64_t i = first; i < last; ++i) {
      u[i].setZero();
      put(out.u + (row + i) * w, u[i]);
    }
  }

  QCDOS_HOST_NOINLINE void control_dynamic(const SimOutputs<Scalar>& out, std::int64_t row, bool jam) const {
    typename T::State coupling = this->coupling;
    const typename T::Encoder* enc = this->enc;
    typename T::Input* u = this->u;
    const typename T::State* const* nb_x = this->nb_x;
    const typename T::State* nb_wv = this->nb_wv;
    const std::int64_t* indptr = this->indptr;
    const std::int64_t N = this->N;
    const Eigen::Index w = this->w;
    Scalar* const out_u = out.u;
    if (!jam) {
      for (std::int64_t i = 0; i < N; ++i) {
        const typename T::State& xi = enc[i].value();
        coupling.setZero();
        for (std::int64_t e = indptr[i]; e < indptr[i + 1]; ++e) coupling += nb_wv[e].cwiseProduct(*nb_x[e] - xi);
        u[i].noalias() = model.K * coupling;
        put(out_u + (row + i) * w, u[i]);
      }
    } else {
      for (std::int64_t i = 0; i < N; ++i) {
        u[i].setZero();
        put(out_u + (row + i) * w, u[i]);
      }
    }
  }
};

// Rows [begin, end) of state_moments (defined with it, below).
template <class Scalar>
void moments_rows_any(const Scalar* x, std::int64_t begin, std::int64_t end, std::int64_t N, int n, Scalar* hi,
                      Scalar* lo, Scalar* mean);

template <class Scalar, int N_, int W_, int V_>
SimReport run_shared(const SimProblem& p, const SimOutputs<Scalar>& out, DosTimeline& tl, SimReport rep) {
  using T = Types<Scalar, N_, W_, V_>;
  typename T::Model model;
  if (T::make_model(p, model) != Status::ok) return failure(rep, SimStatus::model_refused, "AgentModel::configure refused the model");

  const std::int64_t N = p.N, steps = p.steps;
  const Eigen::Index n = p.n, w = p.w, v = p.v;
  const std::int64_t* indptr = p.indptr;
  const std::int64_t* indices = p.indices;
  const std::int64_t nnz = indptr[N];
  std::vector<Scalar> nb_w(static_cast<std::size_t>(nnz));
  for (std::int64_t e = 0; e < nnz; ++e) nb_w[e] = static_cast<Scalar>(p.weights[e]);

  // Contiguous per-agent state: plant x, observer, encoder (= every copy of the
  // agent's decoder under global DoS), input. θ is one value for the network.
  std::vector<typename T::State> x(static_cast<std::size_t>(N));
  std::vector<typename T::Obs> obs(static_cast<std::size_t>(N));
  std::vector<typename T::Encoder> enc(static_cast<std::size_t>(N));
  // One spare input (zero): the pair kernel's padding lane when N is odd.
  std::vector<typename T::Input> u(static_cast<std::size_t>(N) + 1);
  ZoomParameter<Scalar> zoom = model.zoom;
  zoom.reset();
  rep.bytes_per_agent = sizeof(typename T::State) + sizeof(typename T::Obs) + sizeof(typename T::Encoder) +
                        sizeof(typename T::Input);
  using Loop = SharedLoop<Scalar, N_, W_, V_>;
  // The per-link tables each control loop reads (the other stays empty):
  // fixed sizes read neighbours from the trace row at offsets j·n; run-time
  // sizes read each edge's neighbour decoder (resolved once: enc is never
  // resized) and its weight as a vector (w, …, w), so that the coupling term is
  // a component-wise product, the same multiplications as a_ij·(x̃_j − x̃_i)
  // without a broadcast per edge.
  const std::size_t links = static_cast<std::size_t>(nnz);
  std::vector<std::int64_t> offsets(Loop::kFixed ? links : 0);
  std::vector<const typename T::State*> nb_x(Loop::kFixed ? 0 : links);
  std::vector<typename T::State> nb_wv(Loop::kFixed ? 0 : links);
  for (std::int64_t e = 0; e < nnz; ++e) {
    if constexpr (Loop::kFixed) {
      offsets[e] = indices[e] * n;
    } else {
      nb_x[e] = &enc[indices[e]].value();
      nb_wv[e].setConstant(n, nb_w[e]);
    }
  }
  typename T::State next, coupling, bu;
  next.setZero(n);
  bu.setZero(n);
  coupling.setZero(n);
  typename T::Output y;
  y.setZero(v);
  bool unit_weights = true;
  for (std::int64_t e = 0; e < nnz; ++e) unit_weights = unit_weights && nb_w[e] == Scalar(1);
  const std::int64_t degree0 = indptr[1] - indptr[0];
  bool regular = true;
  for (std::int64_t i = 1; i < N && regular; ++i) regular = indptr[i + 1] - indptr[i] == degree0;
  const int uniform_degree = regular && degree0 >= 2 && degree0 <= 4 ? static_cast<int>(degree0) : 0;
  std::vector<typename Loop::Pair> pairs(Loop::kPairs ? static_cast<std::size_t>((N + 1) / 2) : 0);
  u[N].setZero(w);
  Loop loop{model, N, n, w, indptr, x.data(), obs.data(), enc.data(), u.data(), nb_x.data(), nb_wv.data(),
            next, coupling, bu, y, offsets.data(), nb_w.data(), unit_weights, uniform_degree, pairs.data(),
            std::strcmp(shared_simd_level(p.simd_baseline), "avx2") == 0};
  rep.simd = Loop::kFixed ? shared_simd_level(p.simd_baseline) : "scalar";

  tl.rewind();
  out.jammed[0] = tl.advance_to(0);
  for (std::int64_t i = 0; i < N; ++i) {
    x[i] = T::initial_state(p, i);
    obs[i].resize(n, v);
    enc[i].resize(n);
    u[i].setZero(w);
    y = model.C * x[i];  // as LinearPlant::output()
    obs[i].start(model, y);
    put(out.x + i * n, x[i]);
    put(out.xhat + i * n, obs[i].estimate());
    put(out.xtilde + i * n, enc[i].value());
    put(out.z + i * n, enc[i].indices());
    put(out.u + i * w, u[i]);
    out.overflow[i] = false;
  }
  out.theta[0] = zoom.theta();
  record_zero_counters(out, 0);
  tally_latest(out, 0, 0, N, n);
#if QCDOS_QUANTIZER_SSE2
  if constexpr (Loop::kPairs) {
    // Instant 0 into the lanes: agent i is lane i % 2 of pair i / 2; the
    // padding lane of an odd N holds zeros.
    auto lane = [](__m128d& v, std::int64_t l, double value) {
      alignas(16) double two[2];
      _mm_store_pd(two, v);
      two[l] = value;
      v = _mm_load_pd(two);
    };
    for (auto& pr : pairs) {
      for (auto& c : pr.x) c = _mm_setzero_pd();
      for (auto& c : pr.xhat) c = _mm_setzero_pd();
      for (auto& c : pr.y_prev) c = _mm_setzero_pd();
      for (auto& c : pr.xtilde) c = _mm_setzero_pd();
    }
    for (std::int64_t i = 0; i < N; ++i) {
      typename Loop::Pair& pr = pairs[i / 2];
      y = model.C * x[i];
      for (Eigen::Index c = 0; c < n; ++c) {
        lane(pr.x[c], i % 2, x[i](c));
        lane(pr.xhat[c], i % 2, obs[i].estimate()(c));
        lane(pr.xtilde[c], i % 2, enc[i].value()(c));
      }
      for (Eigen::Index c = 0; c < v; ++c) lane(pr.y_prev[c], i % 2, y(c));
    }
    rep.bytes_per_agent = sizeof(typename Loop::Pair) / 2 + sizeof(typename T::Input);
  }
#endif

  // The channel outcome and θ of every instant depend on the DoS timeline
  // only (global DoS): one serial pass first, so that the agents' loops below
  // can run on several threads without sharing the zoom state.
  std::vector<char> jams(static_cast<std::size_t>(steps) + 1, 0);
  std::vector<Scalar> thetas(static_cast<std::size_t>(steps) + 1);
  thetas[0] = zoom.theta();
  for (std::int64_t k = 1; k <= steps; ++k) {
    const bool jam = tl.advance_to(k);
    out.jammed[k] = jam;
    jams[k] = jam;
    zoom.update(!jam);
    thetas[k] = zoom.theta();
    out.theta[k] = thetas[k];
    record_zero_counters(out, k);
    if (rep.zoom_guard_from < 0 && zoom.guard_engaged()) rep.zoom_guard_from = k;
  }
  rep.dos_events = tl.processed();

  // Threads: the pair kernels only (the Eigen kernels share scratch vectors),
  // each thread a contiguous range of whole pairs, and at least 512 agents
  // each (below that the barriers cost more than they save). Not with summary
  // recording (latest_only): its one reused row would need two more barriers
  // per instant, and simulate_many already runs one task per thread.
  const std::int64_t n_pairs = (N + 1) / 2;
  int team = 1;
  if constexpr (Loop::kPairs)
    if (!out.latest_only) team = static_cast<int>(std::max<std::int64_t>(1, std::min<std::int64_t>(p.threads, N / 512)));
  auto first_of = [&](int t) { return std::min<std::int64_t>(N, 2 * (n_pairs * t / team)); };
  SpinBarrier barrier(team);
  // The moments of x (state_moments) while the rows are still in the cache:
  // rows [4g, 4g + 4) once instant 4g + 3 is advanced by every thread (the
  // barrier of that instant), by thread g % team; x rows are never rewritten.
  // The same function on the same rows as state_moments, so the same bits.
  const bool moments = out.moments_hi != nullptr && !out.latest_only;
  auto instants = [&](int t) {
    const std::int64_t first = first_of(t), last = t + 1 == team ? N : first_of(t + 1);
    for (std::int64_t k = 1; k <= steps; ++k) {
      const SimOutputs<Scalar> now = out.at(k, N, n, w);  // the rows that hold instant k
      loop.advance(now, 0, jams[k] != 0, thetas[k - 1], first, last);
      // Control reads every agent's x̃(k) from row k, so all of advance(k)
      // must be done; nothing else is shared: advance(k+1) writes row k+1 and
      // the thread's own agents (whose u(k) this thread's control wrote).
      if (team > 1) barrier.arrive_and_wait();
      loop.control(now, 0, jams[k] != 0, first, last);
      tally_latest(now, k, 0, N, n);  // summary recording: one thread only (see above)
      if (moments && k % 4 == 3 && (k / 4) % team == t)
        moments_rows_any(out.x, k - 3, k + 1, N, static_cast<int>(n), out.moments_hi, out.moments_lo,
                         out.moments_mean);
    }
  };
  run_on_team(team, instants);
  if (moments) {  // the last, incomplete group of four rows
    moments_rows_any(out.x, (steps + 1) / 4 * 4, steps + 1, N, static_cast<int>(n), out.moments_hi, out.moments_lo,
                     out.moments_mean);
    rep.moments_filled = true;
  }
  rep.threads = team;
  return rep;
}

// ---------------------------------------------------------------- dispatch

std::string size_name(int N_) { return N_ == Eigen::Dynamic ? std::string("X") : std::to_string(N_); }

template <class Scalar, int N_, int W_, int V_>
SimReport by_mode(const SimProblem& p, const SimOutputs<Scalar>& out, DosTimeline& tl, std::int64_t max_degree) {
  SimReport rep;
  const std::string scalar = std::is_same<Scalar, double>::value ? "double" : "float";
  const std::string sizes = size_name(N_) + "," + size_name(W_) + "," + size_name(V_);
  if (p.mode == SimMode::shared) {
    rep.kernel = "shared<" + scalar + "," + sizes + ">";
    return run_shared<Scalar, N_, W_, V_>(p, out, tl, rep);
  }
  if constexpr (N_ != Eigen::Dynamic) {
    // Neighbour slots live inside the agent: pick the smallest capacity that fits.
    if (max_degree <= 4) {
      rep.kernel = "faithful<" + scalar + "," + sizes + ",nb4>";
      return run_faithful<Scalar, N_, W_, V_, 4>(p, out, tl, rep);
    }
    if (max_degree <= 16) {
      rep.kernel = "faithful<" + scalar + "," + sizes + ",nb16>";
      return run_faithful<Scalar, N_, W_, V_, 16>(p, out, tl, rep);
    }
  }
  rep.kernel = "faithful<" + scalar + "," + sizes + ",nbX>";
  return run_faithful<Scalar, N_, W_, V_, kDynamic>(p, out, tl, rep);
}

SimReport validate(const SimProblem& p) {
  SimReport rep;
  auto bad = [&](const char* what) { return failure(rep, SimStatus::invalid_argument, what); };
  if (p.n < 1 || p.w < 1 || p.v < 1) return bad("sizes n, w, v must be >= 1");
  if (p.N < 1) return bad("N must be >= 1");
  if (!p.A || !p.B || !p.C || !p.K || !p.indptr || !p.indices || !p.weights || !p.x0 || !p.jammed)
    return bad("a required input is missing");
  if (p.steps < 0 || p.steps >= static_cast<std::int64_t>(std::numeric_limits<std::uint32_t>::max()))
    return bad("steps must be in [0, 2^32 - 1) (the packet's instant counter is 32-bit)");
  if (p.indptr[0] != 0) return bad("indptr[0] must be 0");
  // All of indptr first: only a non-decreasing indptr bounds every row by
  // indptr[N], the length of indices and weights (the caller's contract).
  for (std::int64_t i = 0; i < p.N; ++i)
    if (p.indptr[i + 1] < p.indptr[i]) return bad("indptr must be non-decreasing");
  for (std::int64_t i = 0; i < p.N; ++i) {
    // An agent learns "k ∈ H" only from its neighbours' packets (all arrived:
    // success, none: DoS); without any it cannot tell, and faithful mode's
    // firmware would count every instant a success while shared mode follows
    // the DoS: the two modes would disagree. The paper's graph is connected.
    if (p.indptr[i + 1] == p.indptr[i])
      return bad("every agent needs at least one neighbour (an agent without links cannot observe the channel; the "
                 "paper's graph is connected)");
    for (std::int64_t e = p.indptr[i]; e < p.indptr[i + 1]; ++e) {
      const std::int64_t j = p.indices[e];
      if (j < 0 || j >= p.N || j == i) return bad("neighbour index out of range or a self loop");
      if (e > p.indptr[i] && !(p.indices[e - 1] < j)) return bad("neighbour lists must be sorted by j without repeats");
      if (!(p.weights[e] > 0.0) || !std::isfinite(p.weights[e])) return bad("weights must be finite and > 0");
    }
  }
  if (!(p.link_loss >= 0.0 && p.link_loss <= 1.0)) return bad("link_loss must be in [0, 1]");
  if (p.mode == SimMode::shared && p.link_loss > 0.0)
    return failure(rep, SimStatus::link_loss_shared,
                   "shared mode keeps one decoder copy per sender, which is only valid under global DoS; "
                   "per-link loss needs mode='faithful'");
  if (p.mode == SimMode::shared && p.wire_bytes) return bad("wire_bytes needs mode='faithful'");
  if (p.jammed[0]) return bad("jammed[0] must be False (no transmission at instant 0)");
  if (p.threads < 1) return bad("threads must be >= 1");
  return rep;
}

template <class Scalar>
SimReport run_any(const SimProblem& p, const SimOutputs<Scalar>& out) {
  SimReport rep = validate(p);
  if (rep.status != SimStatus::ok) return rep;
  DosTimeline tl;
  if (!tl.build(p.intervals, p.n_intervals, p.delta_t, p.steps))
    return failure(rep, SimStatus::invalid_argument, "DoS intervals must be finite, non-negative (start, length) pairs and delta_t > 0");
  const std::int64_t bad = tl.first_disagreement(p.jammed, p.steps);
  if (bad >= 0)
    return failure(rep, SimStatus::dos_mismatch,
                   "the DoS intervals and the per-instant jammed mask disagree at instant " + std::to_string(bad), bad);
  std::int64_t max_degree = 0;
  for (std::int64_t i = 0; i < p.N; ++i) max_degree = std::max(max_degree, p.indptr[i + 1] - p.indptr[i]);

  if constexpr (std::is_same<Scalar, double>::value) {
    if (!p.force_dynamic) {
      if (p.n == 1 && p.w == 1 && p.v == 1) return by_mode<Scalar, 1, 1, 1>(p, out, tl, max_degree);
      if (p.n == 2 && p.w == 2 && p.v == 1) return by_mode<Scalar, 2, 2, 1>(p, out, tl, max_degree);
      if (p.n == 2 && p.w == 1 && p.v == 1) return by_mode<Scalar, 2, 1, 1>(p, out, tl, max_degree);
    }
  }
  return by_mode<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::Dynamic>(p, out, tl, max_degree);
}

}  // namespace

template <class Scalar>
void prefault(const SimOutputs<Scalar>& out, std::int64_t rows, std::int64_t N, int n, int w, int threads) {
  if (threads < 2) return;
  const std::size_t cells = static_cast<std::size_t>(rows) * static_cast<std::size_t>(N);
  struct Span {
    unsigned char* data;
    std::size_t bytes;
  };
  // Arrays not kept are two rows that the kernel touches itself.
  const auto kept = [cells](bool keep) { return keep ? cells : std::size_t{0}; };
  const Span spans[] = {{reinterpret_cast<unsigned char*>(out.x), cells * n * sizeof(Scalar)},
                        {reinterpret_cast<unsigned char*>(out.xhat), kept(out.keep_xhat) * n * sizeof(Scalar)},
                        {reinterpret_cast<unsigned char*>(out.xtilde), kept(out.keep_xtilde) * n * sizeof(Scalar)},
                        {reinterpret_cast<unsigned char*>(out.u), kept(out.keep_u) * w * sizeof(Scalar)},
                        {reinterpret_cast<unsigned char*>(out.z), kept(out.keep_z) * n * sizeof(std::int32_t)},
                        {reinterpret_cast<unsigned char*>(out.overflow), cells * sizeof(bool)}};
  std::size_t total = 0;
  for (const Span& s : spans) total += s.bytes;
  if (total < (std::size_t{64} << 20)) return;  // small traces: not worth starting threads
  int team = threads;
  auto touch = [&](int t) {
    for (const Span& s : spans) {
      const std::size_t begin = s.bytes * t / team, end = s.bytes * (t + 1) / team;
      // Writing zero is harmless (the kernel writes every element later) and
      // volatile keeps the compiler from dropping the stores.
      for (std::size_t b = begin; b < end; b += 4096) static_cast<volatile unsigned char*>(s.data)[b] = 0;
    }
  };
  run_on_team(team, touch);
}

template void prefault(const SimOutputs<double>&, std::int64_t, std::int64_t, int, int, int);
template void prefault(const SimOutputs<float>&, std::int64_t, std::int64_t, int, int, int);

namespace {

/// Rows [begin, end) of state_moments. The sums are sequential over the agents
/// (the order is part of the definition), so each is a chain of dependent
/// additions: four rows are summed side by side to keep the adder busy, and
/// for NC > 0 (n == NC, a compile-time count) all components in one pass over
/// the rows; NC == 0 runs one pass per component for any n.
template <class Scalar, int NC>
void moments_rows(const Scalar* x, std::int64_t begin, std::int64_t end, std::int64_t N, int n, Scalar* hi, Scalar* lo,
                  Scalar* mean) {
  constexpr int kBlock = 4;
  constexpr int kLanes = NC > 0 ? NC : 1;  // components per pass
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  const int passes = NC > 0 ? 1 : n;
  const std::int64_t stride = NC > 0 ? NC : n;
  for (std::int64_t k0 = begin; k0 < end; k0 += kBlock) {
    const int rows = static_cast<int>(std::min<std::int64_t>(kBlock, end - k0));
    for (int pass = 0; pass < passes; ++pass) {
      const Scalar* row[kBlock];
      Scalar top[kBlock][kLanes], bottom[kBlock][kLanes], sum[kBlock][kLanes];
      bool any_nan[kBlock][kLanes];
      for (int r = 0; r < kBlock; ++r) {
        row[r] = x + (k0 + std::min(r, rows - 1)) * N * stride + pass;  // a short block repeats its last row
        for (int c = 0; c < kLanes; ++c) {
          // The sum starts at the first element, as np.cumsum does (0 + x would turn −0 into +0).
          top[r][c] = bottom[r][c] = sum[r][c] = row[r][c];
          any_nan[r][c] = row[r][c] != row[r][c];
        }
      }
      for (std::int64_t i = 1; i < N; ++i) {
        for (int r = 0; r < kBlock; ++r) {
          for (int c = 0; c < kLanes; ++c) {
            const Scalar v = row[r][i * stride + c];
            any_nan[r][c] |= v != v;
            top[r][c] = v > top[r][c] ? v : top[r][c];
            bottom[r][c] = v < bottom[r][c] ? v : bottom[r][c];
            sum[r][c] += v;
          }
        }
      }
      for (int r = 0; r < rows; ++r) {
        for (int c = 0; c < kLanes; ++c) {
          const std::int64_t at = (k0 + r) * n + pass + c;
          hi[at] = any_nan[r][c] ? nan : top[r][c];
          lo[at] = any_nan[r][c] ? nan : bottom[r][c];
          mean[at] = sum[r][c] / static_cast<Scalar>(N);
        }
      }
    }
  }
}

template <class Scalar>
void moments_rows_any(const Scalar* x, std::int64_t begin, std::int64_t end, std::int64_t N, int n, Scalar* hi,
                      Scalar* lo, Scalar* mean) {
  if (n == 2) moments_rows<Scalar, 2>(x, begin, end, N, n, hi, lo, mean);
  else if (n == 1) moments_rows<Scalar, 1>(x, begin, end, N, n, hi, lo, mean);
  else moments_rows<Scalar, 0>(x, begin, end, N, n, hi, lo, mean);
}

template <class Scalar>
void moments_any(const Scalar* x, std::int64_t rows, std::int64_t N, int n, Scalar* hi, Scalar* lo, Scalar* mean,
                 int threads) {
  const std::int64_t team = std::max<std::int64_t>(1, std::min<std::int64_t>({threads, rows, rows * N / 65536 + 1}));
  std::vector<std::thread> workers;
  auto range = [&](std::int64_t t) { return rows * t / team; };
  try {
    for (std::int64_t t = 1; t < team; ++t)
      workers.emplace_back([=] { moments_rows_any(x, range(t), range(t + 1), N, n, hi, lo, mean); });
  } catch (...) {  // no more threads: this one does the rest
    moments_rows_any(x, range(static_cast<std::int64_t>(workers.size()) + 1), rows, N, n, hi, lo, mean);
  }
  moments_rows_any(x, 0, range(1), N, n, hi, lo, mean);
  for (auto& th : workers) th.join();
}

}  // namespace

void state_moments(const double* x, std::int64_t rows, std::int64_t N, int n, double* hi, double* lo, double* mean,
                   int threads) {
  moments_any(x, rows, N, n, hi, lo, mean, threads);
}
void state_moments(const float* x, std::int64_t rows, std::int64_t N, int n, float* hi, float* lo, float* mean,
                   int threads) {
  moments_any(x, rows, N, n, hi, lo, mean, threads);
}

SimReport check_problem(const SimProblem& problem) { return validate(problem); }
SimReport run_network(const SimProblem& problem, const SimOutputs<double>& out) { return run_any(problem, out); }
SimReport run_network(const SimProblem& problem, const SimOutputs<float>& out) { return run_any(problem, out); }

}  // namespace qcdos::host
