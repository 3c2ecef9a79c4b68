// Faithful mode: every agent is a qcdos::Agent (the firmware class) with its
// own decoder copies of its neighbours, driving a qcdos::LinearPlant; packets
// go through Agent::receive_from_slot (header + indices) or, with wire_bytes,
// are serialised and parsed (receive_packet). After every instant each
// decoder copy is compared bitwise with the sender's own copy (copy_mismatches).
#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include "modes.hpp"
#include "instant_loop.hpp"
#include "problem.hpp"
#include "qcdos/agent.hpp"
#include "qcdos/linear_plant.hpp"
#include "qcdos/packet.hpp"
#include "recorder.hpp"
#include "simd_dispatch.hpp"
#include "thread_team.hpp"

namespace qcdos::host {

#ifdef QCDOS_TEST_FAULT_INJECTION
// Test builds only (cpp/tests/test_threads): Agent::prepare "fails" for these
// agents at this instant, to exercise the threaded error path (no valid input
// makes the firmware fail inside the loop).
std::int64_t test_fail_agents[2] = {-1, -1};
std::int64_t test_fail_instant = -1;
#endif

namespace detail {
namespace {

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
  QCDOS_HOST_NOINLINE_NOCLONE PhaseError open(std::int64_t first, std::int64_t last, bool check_previous,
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
  QCDOS_HOST_NOINLINE_NOCLONE PhaseError close(std::int64_t first, std::int64_t last, bool deliveries,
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
  QCDOS_HOST_NOINLINE_NOCLONE void check(std::int64_t first, std::int64_t last, const Scalar* xtilde_row, Scalar theta0,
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
          const __m128i held = _mm_loadu_si128(reinterpret_cast<const __m128i*>(a.neighbours_begin()[slot].decoder.value().data()));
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
          differ += bitwise_differ(a.neighbours_begin()[e - loop_.indptr[i]].decoder.value(),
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

/// Per-thread counts, merged after the loop.
struct Tally {
  std::vector<std::int64_t> sync, partial, copies;  // per instant
  std::int64_t rejected = 0, theta_mismatches = 0;
};

/// Faithful mode for run_instants (instant_loop.hpp).
template <class Scalar, class AgentT, class Plant>
struct FaithfulMode {
  static constexpr bool kBarrierAfterClose = true;
  using Loop = FaithfulLoop<Scalar, AgentT, Plant>;
  using Input = typename AgentT::Input;
  const Loop& loop;
  const SimOutputs<Scalar>& out;
  const char* jammed;
  std::int64_t steps;
  const AgentT* agents;
  SimReport& rep;
  std::vector<Tally> tallies;
  Input u_template;  ///< a correctly sized input, copied per thread (finish writes u into it)

  struct Worker {
    FaithfulMode& mode;
    int t;
    std::int64_t first, last;
    Tally& tally;
    Input u_scratch;
    Scalar theta0;  ///< θ(k−1) as agent 0 holds it, for the check of instant k−1

    /// The check of instant k−1 (every decoder copy must equal the sender's
    /// own copy, bit for bit; k ≥ 2), then sample, observe, encode, transmit for k.
    PhaseError transmit(std::int64_t k) {
      const SimOutputs<Scalar>& out = mode.out;
      const std::int64_t N = mode.loop.N;
      const SimOutputs<Scalar> now = out.at(k, N, mode.loop.n, mode.loop.w);  // the rows that hold instant k
      // x̃ of instant k−1 is still in its row when transmit(k) reads it: it
      // writes no x̃, and rows are rewritten by close() only (cycled rows two
      // instants later; with latest_only, one thread, the same row by close(k) itself).
      const Scalar* const xtilde_previous = out.at(k - 1, N, mode.loop.n, mode.loop.w).xtilde;
      std::int64_t at = -1;
      PhaseError err = mode.loop.open(first, last, k >= 2, xtilde_previous, theta0, tally.copies[k - 1],
                                      tally.theta_mismatches, now.overflow, now.z, at);
      err.agent = at;
      return err;
    }
    /// Deliveries (unless jammed), finish, record: the thread's own agents.
    PhaseError close(std::int64_t k) {
      const std::int64_t N = mode.loop.N;
      const SimOutputs<Scalar> now = mode.out.at(k, N, mode.loop.n, mode.loop.w);
      std::int64_t at = -1;
      PhaseError err = mode.loop.close(first, last, mode.jammed[k] == 0, now, u_scratch, tally.sync[k],
                                       tally.rejected, tally.partial[k], at);
      err.agent = at;
      tally_latest(now, k, 0, N, mode.loop.n);  // summary recording: one thread only (see run_faithful)
      return err;
    }
    void end_instant(std::int64_t k) {
      theta0 = mode.agents[0].theta();
      if (t == 0) {
        mode.out.theta[k] = theta0;
        if (mode.rep.zoom_guard_from < 0 && mode.agents[0].zoom().guard_engaged()) mode.rep.zoom_guard_from = k;
      }
    }
    /// The check of the last instant (no transmit follows it).
    void finish() {
      if (mode.steps >= 1)
        mode.loop.check(first, last, mode.out.at(mode.steps, mode.loop.N, mode.loop.n, mode.loop.w).xtilde, theta0,
                        tally.copies[mode.steps], tally.theta_mismatches);
    }
  };

  Worker worker(int t, int team) {
    const std::int64_t N = loop.N;
    return Worker{*this, t, N * t / team, N * (t + 1) / team, tallies[static_cast<std::size_t>(t)], u_template,
                  agents[0].theta()};
  }
};

}  // namespace

template <class Scalar, int N_, int W_, int V_, int MaxNb>
SimReport run_faithful(const SimProblem& p, const SimOutputs<Scalar>& out, const InstantPlan& plan, SimReport rep) {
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
    if (plants[i].configure(model.A(), model.B(), model.C(), T::initial_state(p, i)) != Status::ok)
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

  // Instant 0 (the plan recorded its channel state).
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


  // Threads: contiguous agent ranges, at least 512 agents each, two barriers
  // per instant (after transmit, whose packets the deliveries read; after
  // close, whose recorded x̃ row and θ the next transmit's check reads). Not
  // with per-link loss (its random draws are taken in link order) nor with
  // summary recording (one reused row).
  int team = !lossy && !out.latest_only ? team_size(p.threads, N) : 1;
  FaithfulMode<Scalar, AgentT, typename T::Plant> mode{loop, out, plan.jammed.data(), steps, agents.data(), rep,
                                                       std::vector<Tally>(static_cast<std::size_t>(team)), u_scratch};
  for (Tally& t : mode.tallies) {
    t.sync.assign(static_cast<std::size_t>(steps) + 1, 0);
    t.partial.assign(static_cast<std::size_t>(steps) + 1, 0);
    t.copies.assign(static_cast<std::size_t>(steps) + 1, 0);
  }
  const InstantFailure failed = run_instants(mode, steps, team);
  rep.threads = team;
  rep.dos_events = plan.dos_events;
  if (failed.failed())
    return failure(rep, SimStatus::firmware_error,
                   std::string(failed.error.what) + ": " + qcdos::to_string(failed.error.status), failed.instant);
  for (std::int64_t k = 1; k <= steps; ++k) {
    std::int64_t sync = 0, partial = 0, copies = 0;
    for (const Tally& t : mode.tallies) {
      sync += t.sync[k];
      partial += t.partial[k];
      copies += t.copies[k];
    }
    out.partial_deliveries[k] = partial;
    out.sync_mismatches[k] = sync;
    out.copy_mismatches[k] = copies;
  }
  for (const Tally& t : mode.tallies) {
    rep.rejected_packets += t.rejected;
    rep.theta_mismatches += t.theta_mismatches;
  }
  return rep;
}


#define QCDOS_HOST_FAITHFUL(Scalar, N_, W_, V_, Nb) \
  template SimReport run_faithful<Scalar, N_, W_, V_, Nb>(const SimProblem&, const SimOutputs<Scalar>&, \
                                                           const InstantPlan&, SimReport);
QCDOS_HOST_FAITHFUL_KERNELS(QCDOS_HOST_FAITHFUL)
#undef QCDOS_HOST_FAITHFUL

}  // namespace detail
}  // namespace qcdos::host
