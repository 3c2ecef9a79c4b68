// Faithful mode: every agent is a qcdos::Agent (the firmware class) with its
// own decoder copies of its neighbours, driving a qcdos::LinearPlant; packets
// go through Agent::receive_from_slot (header, indices and a refresh body) or,
// with wire_bytes, are serialised in packet format version 2 and parsed
// (receive_packet). Lost packets come from the problem's explicit drop list
// (SimProblem::drops); the recovery protocol of docs/recovery.md runs inside
// the agents. After every instant each live decoder copy (x̃_j and θ_j) is
// compared bitwise with the sender's own (copy_mismatches).
#include <algorithm>
#include <limits>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

#include "modes.hpp"
#include "instant_loop.hpp"
#include "problem.hpp"
#include "qcdos/agent.hpp"
#include "qcdos/linear_plant.hpp"
#include "qcdos/packet.hpp"
#include "faithful_copy_check.hpp"
#include "faithful_counts.hpp"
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
  using ScalarType = Scalar;
  using AgentType = AgentT;
  AgentT* agents;
  Plant* plants;
  std::int64_t N;
  Eigen::Index n, w;
  const std::int64_t* indptr;
  const std::int64_t* indices;
  bool wire_bytes;
  std::size_t pkt;  ///< bytes per agent in `buffers`: the longest packet (a refresh)
  std::uint8_t* buffers;
  std::size_t* lengths;
  /// Drops: the link index e (CSR position of j → i) of every drop, sorted by
  /// instant then e; those of instant k are [drop_begin[k], drop_begin[k + 1]).
  const std::int64_t* drop_link;
  const std::int64_t* drop_begin;
  /// The packets of the current instant, one header per sender; their indices
  /// are the trace's z row. Receivers read these compact arrays instead of
  /// the senders' Agent objects: with a random graph the latter means a cache
  /// miss per link, the former stays in cache.
  PacketHeader* outbox;
  /// The refresh bodies of the current instant (valid where outbox[j].refresh):
  /// taken in open(), because the sender's own x̃ and θ change in its close.
  Scalar* refresh_x;  ///< N × n
  Scalar* refresh_theta;
  bool* refresh_guard;
  /// θ_j(k) of every agent after close(k), for the next check of the copies.
  Scalar* theta_row;
  /// Per link: the receiver's slot was live after the last close (recoveries).
  std::uint8_t* link_live;
  std::int64_t* link_recoveries;  ///< N × N [receiver, sender], or nullptr
  /// n as a compile-time constant where it is one (no load and multiplication
  /// per link for the sender's row offset j·n).
  static constexpr Eigen::Index kStateSize = AgentT::State::SizeAtCompileTime;
  Eigen::Index state_size() const noexcept { return kStateSize != Eigen::Dynamic ? kStateSize : n; }

  // Two passes over the agents per instant, each over a range [first, last)
  // (links are in receiver order, CSR, so a receiver's links are its own):
  //   open(k):  the copy check of instant k−1, then sample, observe, encode,
  //             transmit for instant k;
  //   close(k): deliveries to the agent, finish, record.
  // The work per agent is the same as in separate phases; fusing them reads
  // each Agent object twice per instant instead of five times, which is what
  // bounds this mode once the agents no longer fit in the cache (N = 10^4:
  // 4.6 MB of Agent objects).

  QCDOS_ALWAYS_INLINE Status deliver_one(AgentT& a, std::size_t slot, std::int64_t j, const std::int32_t* z_row) const {
    const PacketHeader& h = outbox[j];
    const std::int32_t* z = z_row + j * state_size();
    if (!h.refresh) return a.receive_from_slot(slot, h, z);
    const RefreshView<Scalar> body = refresh_of(j);
    return a.receive_from_slot(slot, h, z, &body);
  }
  RefreshView<Scalar> refresh_of(std::int64_t j) const noexcept {
    return RefreshView<Scalar>{refresh_x + j * state_size(), refresh_theta[j], refresh_guard[j]};
  }

  /// The packets of every link into one receiver (Agent::receive_all's
  /// source): slot s's is the packet of sender senders[s].
  struct Round {
    const FaithfulLoop& loop;
    const std::int64_t* senders;
    const std::int32_t* z_row;
    const PacketHeader& header(std::size_t s) const noexcept { return loop.outbox[senders[s]]; }
    const std::int32_t* indices(std::size_t s) const noexcept { return z_row + senders[s] * loop.state_size(); }
    RefreshView<Scalar> refresh(std::size_t s) const noexcept { return loop.refresh_of(senders[s]); }
  };

  /// Instant k's deliveries to agent i: every link j → i in slot order, except
  /// the dropped ones (`drop`: the next drop of this instant at or after i's
  /// first link; advanced past i's). Returns ok when every link delivered
  /// and every packet stored its z (then the agent counted no verification
  /// failure and no refusal); otherwise close() takes the differences of the
  /// agent's counters.
  QCDOS_ALWAYS_INLINE Status deliver_to(std::int64_t i, const std::int32_t* z_row, const std::int64_t*& drop,
                                        const std::int64_t* drop_end) const {
    const std::int64_t begin = indptr[i], end = indptr[i + 1];
    AgentT& a = agents[i];
    const bool dropped_here = drop != drop_end && *drop < end;
    // The common case: every link delivers (header, indices). Slot s of
    // agent i is its link begin + s (Agent::configure took them in CSR order).
    if (!wire_bytes && !dropped_here) return a.receive_all(Round{*this, indices + begin, z_row});
    for (std::int64_t e = begin; e < end; ++e) {
      if (drop != drop_end && *drop == e) {
        ++drop;
        continue;
      }
      const std::int64_t j = indices[e];
      (void)(wire_bytes ? a.receive_packet(buffers + j * pkt, lengths[j])
                        : deliver_one(a, static_cast<std::size_t>(e - begin), j, z_row));
    }
    return Status::partial_delivery;  // not known to be ok: close() takes the counters' differences
  }

  /// Instant k−1's check for receivers in [first, last) (when `check_previous`:
  /// k ≥ 2; see check()), then instant k's sample, observe, encode, transmit.
  QCDOS_HOST_NOINLINE_NOCLONE PhaseError open(std::int64_t first, std::int64_t last, bool check_previous,
                                      const Scalar* xtilde_previous, Scalar theta0, std::int64_t& copies,
                                      std::int64_t& theta_mismatches, std::int64_t& refreshes, bool* overflow_row,
                                      std::int32_t* z_row, std::int64_t& failed_at) const {
    AgentT* const agents = this->agents;
    Plant* const plants = this->plants;
    PacketHeader* const outbox = this->outbox;
    const Eigen::Index n = this->n;
    const bool wire_bytes = this->wire_bytes;
    CopyCheck<FaithfulLoop> check(*this, xtilde_previous);
    std::int64_t mismatched_theta = 0;
    for (std::int64_t i = first; i < last; ++i) {
      AgentT& a = agents[i];
      if (check_previous) {
        mismatched_theta += a.theta() != theta0 ? 1 : 0;
        check.links(i);
      }
#ifdef QCDOS_TEST_FAULT_INJECTION
      // Two statuses, so that the report shows which agent's failure it kept.
      if ((i == test_fail_agents[0] || i == test_fail_agents[1]) && std::int64_t(a.step()) + 1 == test_fail_instant) {
        failed_at = i;
        return PhaseError{"prepare", i == test_fail_agents[0] ? Status::invalid_argument : Status::dimension_mismatch};
      }
#endif
      plants[i].step(a.input());
      Status s = a.measure(plants[i].output());
      if (s != Status::ok) {
        failed_at = i;  // only a failure reports its agent
        return PhaseError{"measure", s};
      }
      s = a.prepare();
      if (is_error(s)) {
        failed_at = i;  // only a failure reports its agent
        return PhaseError{"prepare", s};
      }
      overflow_row[i] = s == Status::quantizer_overflow;
      // Field by field: a copy of the whole struct makes GCC pack the four
      // one-byte fields into a word first (about ten instructions more).
      const PacketHeader h = a.outgoing_header();
      PacketHeader& out = outbox[i];
      out.sender = h.sender;
      out.step = h.step;
      out.epoch = h.epoch;
      out.age = h.age;
      out.request = h.request;
      out.refresh = h.refresh;
      if (h.refresh) {
        put(refresh_x + i * n, a.own_decoded());  // x̃_i(k−1): finish has not run yet
        refresh_theta[i] = a.theta();
        refresh_guard[i] = a.zoom().guard_engaged();
        ++refreshes;
      }
      put(z_row + i * n, a.outgoing_indices());  // z(k) is final once prepared
      if (wire_bytes) {
        s = a.write_packet(buffers + i * pkt, pkt, lengths[i]);
        if (s != Status::ok) {
          failed_at = i;  // only a failure reports its agent
          return PhaseError{"write_packet", s};
        }
      }
    }
    if (check_previous) {
      theta_mismatches += mismatched_theta;
      copies += check.mismatches(first, last);
    }
    return PhaseError{};
  }

  /// Instant k for agents in [first, last): deliveries (unless jammed; minus
  /// the drops in [drop, drop_end), sorted by link), finish, the protocol's
  /// counts, and the trace rows of instant k (`now`, row 0; z was recorded in open()).
  template <class Input>
  QCDOS_HOST_NOINLINE_NOCLONE PhaseError close(std::int64_t first, std::int64_t last, bool deliveries,
                                       const std::int64_t* drop, const std::int64_t* drop_end,
                                       const SimOutputs<Scalar>& now, Input& u_scratch, CloseCounts<Scalar>& counts,
                                       std::int64_t& rejected, std::int64_t& failed_at) const {
    AgentT* const agents = this->agents;
    Plant* const plants = this->plants;
    const Eigen::Index n = this->n, w = this->w;
    // Locals: stores to the output arrays could otherwise alias these pointers.
    Scalar* const out_x = now.x;
    Scalar* const out_xhat = now.xhat;
    Scalar* const out_xtilde = now.xtilde;
    Scalar* const out_u = now.u;
    const std::int32_t* const z_row = now.z;
    if (first >= last) return PhaseError{};
    drop = std::lower_bound(drop, drop_end, indptr[first]);
    std::int64_t sync = 0, partial = 0, stale = 0, adoptions = 0;
    // The extremes of θ_i(k) after each agent's finish: start from the empty
    // range (an agent's θ before its finish is θ_i(k−1), not a value of k).
    Scalar theta_max = counts.any ? counts.theta_max : -std::numeric_limits<Scalar>::infinity();
    Scalar theta_min = counts.any ? counts.theta_min : std::numeric_limits<Scalar>::infinity();
    for (std::int64_t i = first; i < last; ++i) {
      AgentT& a = agents[i];
      const std::size_t not_live_before = a.not_live_count();
      if (deliveries) {
        // Every sync_mismatch status counts once in the agent's counter, every
        // refusal once in its rejected counter (a phase error cannot occur here:
        // the agent was prepared in open()).
        const std::uint32_t sync_before = a.sync_mismatch_count(), rejected_before = a.rejected_count();
        if (deliver_to(i, z_row, drop, drop_end) != Status::ok) {
          sync += a.sync_mismatch_count() - sync_before;
          rejected += a.rejected_count() - rejected_before;
        }
      }
      const Status s = a.finish(u_scratch);
      if (s == Status::partial_delivery) ++partial;
      else if (is_error(s)) {
        failed_at = i;  // only a failure reports its agent
        return PhaseError{"finish", s};
      }
      const std::size_t not_live_after = a.not_live_count();
      stale += static_cast<std::int64_t>(not_live_after);
      if ((not_live_before | not_live_after) != 0) counts.recoveries += track_slots(i);
      adoptions += a.adopted() ? 1 : 0;
      const Scalar theta = a.theta();
      theta_row[i] = theta;
      theta_max = theta > theta_max ? theta : theta_max;
      theta_min = theta < theta_min ? theta : theta_min;
      put(out_x + i * n, plants[i].state());
      put(out_xhat + i * n, a.estimate());
      put(out_xtilde + i * n, a.own_decoded());
      put(out_u + i * w, a.input());
    }
    counts.sync += sync;
    counts.partial += partial;
    counts.stale += stale;
    counts.adoptions += adoptions;
    counts.theta_max = theta_max;
    counts.theta_min = theta_min;
    counts.any = true;
    return PhaseError{};
  }

  /// Receiver i's slots after its close: the recoveries (not live after the
  /// previous close, live now), per link too, and link_live for the next instant.
  std::int64_t track_slots(std::int64_t i) const {
    const AgentT& a = agents[i];
    std::int64_t recovered = 0;
    for (std::int64_t e = indptr[i]; e < indptr[i + 1]; ++e) {
      const bool live = a.neighbours_begin()[e - indptr[i]].state == SlotState::live;
      if (live && link_live[e] == 0) {
        ++recovered;
        if (link_recoveries != nullptr) ++link_recoveries[i * N + indices[e]];
      }
      link_live[e] = live ? 1 : 0;
    }
    return recovered;
  }

  /// The check of the last instant (no open() follows it).
  QCDOS_HOST_NOINLINE_NOCLONE void check(std::int64_t first, std::int64_t last, const Scalar* xtilde_row, Scalar theta0,
                                 std::int64_t& copies, std::int64_t& theta_mismatches) const {
    std::int64_t mismatched_theta = 0;
    for (std::int64_t i = first; i < last; ++i) mismatched_theta += agents[i].theta() != theta0 ? 1 : 0;
    theta_mismatches += mismatched_theta;
    CopyCheck<FaithfulLoop> check(*this, xtilde_row);
    for (std::int64_t i = first; i < last; ++i) check.links(i);
    copies += check.mismatches(first, last);
  }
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
  std::vector<Tally<Scalar>> tallies;
  Input u_template;  ///< a correctly sized input, copied per thread (finish writes u into it)

  struct Worker {
    FaithfulMode& mode;
    int t;
    std::int64_t first, last;
    Tally<Scalar>& tally;
    Input u_scratch;
    Scalar theta0;  ///< θ(k−1) as agent 0 holds it, for the check of instant k−1

    /// The check of instant k−1 (every live decoder copy must equal the
    /// sender's own, bit for bit; k ≥ 2), then sample, observe, encode, transmit for k.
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
                                      tally.theta_mismatches, tally.refreshes[k], now.overflow, now.z, at);
      err.agent = at;
      return err;
    }
    /// Deliveries (unless jammed), finish, record: the thread's own agents.
    PhaseError close(std::int64_t k) {
      const std::int64_t N = mode.loop.N;
      const SimOutputs<Scalar> now = mode.out.at(k, N, mode.loop.n, mode.loop.w);
      std::int64_t at = -1;
      const std::int64_t* drops = mode.loop.drop_link;
      PhaseError err = mode.loop.close(first, last, mode.jammed[k] == 0, drops + mode.loop.drop_begin[k],
                                       drops + mode.loop.drop_begin[k + 1], now, u_scratch, tally.closes[k],
                                       tally.rejected, at);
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
  const PacketFormat format{p.packet_profile, p.config_id};
  if (!packet_format_fits(format.profile, static_cast<std::size_t>(n), p.R))
    return failure(rep, SimStatus::packet_format_refused,
                   format.profile == PacketProfile::compact
                       ? "packet_profile='compact' needs n <= 16 and an index width of at most 16 bits (R <= 32767)"
                       : "packet_profile='full' needs n <= 255 and R <= 65535 (the header's one-byte n, two-byte R)");
  if (format.profile == PacketProfile::compact && N > 256)
    return failure(rep, SimStatus::packet_format_refused, "packet_profile='compact' carries one-byte sender ids: at most 256 agents");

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
                                         static_cast<std::size_t>(indptr[i + 1] - indptr[i]), format);
    if (s != Status::ok) return failure(rep, SimStatus::agent_refused, std::string("Agent::configure: ") + qcdos::to_string(s));
    if (plants[i].configure(model.A(), model.B(), model.C(), T::initial_state(p, i)) != Status::ok)
      return failure(rep, SimStatus::model_refused, "LinearPlant::configure refused the plant");
  }
  const std::size_t pkt =
      p.wire_bytes ? packet_size(static_cast<std::size_t>(n), p.R, format.profile, true, sizeof(Scalar)) : 0;
  std::vector<std::uint8_t> buffers(static_cast<std::size_t>(N) * pkt);
  std::vector<std::size_t> lengths(p.wire_bytes ? static_cast<std::size_t>(N) : 0);
  rep.bytes_per_agent = sizeof(AgentT) + sizeof(typename T::Plant) + sizeof(PacketHeader) + pkt +
                        (p.wire_bytes ? sizeof(std::size_t) : 0) + (n + 2) * sizeof(Scalar) + sizeof(bool);

  // The drops, as CSR link indices per instant (validate() checked them: sorted
  // by (k, receiver, sender), existing links, 1 <= k <= steps). Those at a
  // jammed instant change nothing (nothing is delivered) and are not losses.
  if (out.losses != nullptr) std::fill(out.losses, out.losses + steps + 1, std::int64_t{0});
  for (std::int64_t* perlink : {out.link_losses, out.link_recoveries})
    if (perlink != nullptr) std::fill(perlink, perlink + N * N, std::int64_t{0});
  std::vector<std::int64_t> drop_link(static_cast<std::size_t>(p.n_drops));
  std::vector<std::int64_t> drop_begin(static_cast<std::size_t>(steps) + 2, 0);
  for (std::int64_t d = 0; d < p.n_drops; ++d) {
    const std::int64_t k = p.drops[3 * d], j = p.drops[3 * d + 1], i = p.drops[3 * d + 2];
    const std::int64_t* at = std::lower_bound(indices + indptr[i], indices + indptr[i + 1], j);
    drop_link[d] = at - indices;
    ++drop_begin[k + 1];
    if (!plan.jammed[k]) {
      if (out.losses != nullptr) ++out.losses[k];
      if (out.link_losses != nullptr) ++out.link_losses[i * N + j];
    }
  }
  for (std::int64_t k = 1; k <= steps + 1; ++k) drop_begin[k] += drop_begin[k - 1];

  std::vector<Scalar> refresh_x(static_cast<std::size_t>(N * n)), refresh_theta(static_cast<std::size_t>(N)),
      theta_row(static_cast<std::size_t>(N));
  std::vector<char> refresh_guard_storage(static_cast<std::size_t>(N));  // bool storage without vector<bool>
  std::vector<std::uint8_t> link_live(static_cast<std::size_t>(nnz), 1);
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
    theta_row[i] = agents[i].theta();
  }
  out.theta[0] = agents[0].theta();
  record_zero_counters(out, 0);
  if (out.theta_max != nullptr) out.theta_max[0] = out.theta_min[0] = agents[0].theta();
  tally_latest(out, 0, 0, N, n);

  std::vector<PacketHeader> outbox(static_cast<std::size_t>(N));
  using Loop = FaithfulLoop<Scalar, AgentT, typename T::Plant>;
  const Loop loop{agents.data(), plants.data(), N, n, w, indptr, indices, p.wire_bytes, pkt, buffers.data(),
                  lengths.data(), drop_link.data(), drop_begin.data(), outbox.data(), refresh_x.data(),
                  refresh_theta.data(), reinterpret_cast<bool*>(refresh_guard_storage.data()), theta_row.data(),
                  link_live.data(), out.link_recoveries};

  // Threads: contiguous agent ranges, at least 512 agents each, two barriers
  // per instant (after transmit, whose packets the deliveries read; after
  // close, whose recorded x̃ row and θ the next transmit's check reads). Not
  // with summary recording (one reused row). The drops are a fixed list, so
  // the run does not depend on the thread count.
  int team = !out.latest_only ? team_size(p.threads, N) : 1;
  FaithfulMode<Scalar, AgentT, typename T::Plant> mode{loop, out, plan.jammed.data(), steps, agents.data(), rep,
                                                       std::vector<Tally<Scalar>>(static_cast<std::size_t>(team)),
                                                       u_scratch};
  for (Tally<Scalar>& t : mode.tallies) {
    t.copies.assign(static_cast<std::size_t>(steps) + 1, 0);
    t.refreshes.assign(static_cast<std::size_t>(steps) + 1, 0);
    t.closes.assign(static_cast<std::size_t>(steps) + 1, CloseCounts<Scalar>{});
  }
  const InstantFailure failed = run_instants(mode, steps, team);
  rep.threads = team;
  rep.dos_events = plan.dos_events;
  if (failed.failed())
    return failure(rep, SimStatus::firmware_error,
                   std::string(failed.error.what) + ": " + qcdos::to_string(failed.error.status), failed.instant);
  merge_tallies(mode.tallies, steps, out, rep);
  return rep;
}


#define QCDOS_HOST_FAITHFUL(Scalar, N_, W_, V_, Nb) \
  template SimReport run_faithful<Scalar, N_, W_, V_, Nb>(const SimProblem&, const SimOutputs<Scalar>&, \
                                                           const InstantPlan&, SimReport);
QCDOS_HOST_FAITHFUL_KERNELS(QCDOS_HOST_FAITHFUL)
#undef QCDOS_HOST_FAITHFUL

}  // namespace detail
}  // namespace qcdos::host
