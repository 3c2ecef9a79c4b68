// Host-side discrete-event network simulator (issue "Network simulator").
//
// run_network() runs one scenario for instants 0..steps and writes every
// recorded quantity into caller-provided buffers (the Python binding hands it
// NumPy arrays; a C++ caller or a later "summary" recorder can pass its own).
// Everything that may allocate (agents, plants, neighbour tables, the DoS
// timeline, packet buffers) is set up before the instant loop; the loop itself
// allocates nothing for the fixed-size instantiations.
//
// Modes
//   faithful  every agent is a qcdos::Agent (the firmware class) with its own
//             decoder copies of its neighbours, driving a qcdos::LinearPlant;
//             packets are delivered with Agent::receive (header + indices) or,
//             with wire_bytes, serialised and parsed (receive_packet). After
//             every instant each decoder copy is compared bitwise with the
//             sender's own encoder copy (copy_mismatches).
//   shared    each agent's decoded state is computed once, by its own
//             StateEncoder, and read by all neighbours: valid only when every
//             copy is identical, i.e. under the paper's global DoS. Same
//             floating-point operations in the same order as faithful mode, so
//             the traces are bit-identical.
//
// Channels
//   global DoS      every transmission at a jammed instant fails (the paper).
//   dropped packets out of the paper's model, faithful mode only: an explicit
//                   list of (instant k, sender j, receiver i) rows, "the packet
//                   j → i of instant k is lost" (SimProblem::drops). The loss
//                   models that produce such lists live in Python (qcdos.loss);
//                   the simulator only applies them. The agents recover with
//                   the protocol of docs/recovery.md.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>

#include "qcdos/packet.hpp"  // PacketProfile

namespace qcdos::host {

/// faithful, shared: the quantized scheme (bit-identical to each other);
/// unquantized: the same controller and DoS with exact communication (no
/// quantizer, no θ), the baseline of unquantized_mode.cpp.
enum class SimMode : std::uint8_t { faithful, shared, unquantized };

enum class SimStatus : std::uint8_t {
  ok = 0,
  invalid_argument,   ///< a size, pointer or parameter is out of its domain
  model_refused,      ///< AgentModel::configure refused the matrices/parameters
  agent_refused,      ///< Agent::configure refused an agent's neighbour list
  dos_mismatch,       ///< the intervals and the per-instant mask disagree
  link_loss_shared,   ///< per-link loss requested in shared mode
  too_many_agents,    ///< faithful mode: no 16-bit wire addressing exists for this graph
  firmware_error,     ///< a firmware call returned an error status inside the loop
  drops_invalid,      ///< the drop list is malformed (shape, order, range, a link that does not exist), or given to shared mode
  packet_format_refused,  ///< the packet profile / configuration id cannot carry this network (n, R, N)
};

const char* to_string(SimStatus s) noexcept;

/// Everything a run needs. Matrices are row-major doubles (converted once to
/// the working Scalar, as the NumPy reference does with astype).
struct SimProblem {
  int n = 0, w = 0, v = 0;  ///< state, input, output sizes
  std::int64_t N = 0;       ///< number of agents
  const double* A = nullptr;  ///< n × n
  const double* B = nullptr;  ///< n × w
  const double* C = nullptr;  ///< v × n
  const double* F = nullptr;  ///< n × v, or nullptr: measured state (x̂ = y, C = I)
  const double* K = nullptr;  ///< w × n
  double gamma1 = 0.5, gamma2 = 2.0, theta0 = 1.0, sigma = 1.0;
  std::int32_t R = 1;
  // Graph: CSR neighbour lists sorted by j (Scenario.adjacency_lists()).
  const std::int64_t* indptr = nullptr;   ///< N + 1
  const std::int64_t* indices = nullptr;  ///< indptr[N]
  const double* weights = nullptr;        ///< a_ij > 0, indptr[N]
  const double* x0 = nullptr;             ///< N × n
  std::int64_t steps = 0;
  double delta_t = 0.1;
  const bool* jammed = nullptr;           ///< steps + 1, the schedule's mask (authoritative source: dos.py)
  const double* intervals = nullptr;      ///< n_intervals × 2 (start, length) in seconds
  std::int64_t n_intervals = 0;
  SimMode mode = SimMode::faithful;
  /// Lost packets: n_drops rows (k, sender j, receiver i), row-major int64,
  /// sorted by (k, i, j) without repeats, 1 <= k <= steps, j a neighbour of i.
  /// Faithful mode only. Drops at a jammed instant change nothing.
  const std::int64_t* drops = nullptr;
  std::int64_t n_drops = 0;
  /// Faithful mode: the packet format of every agent (docs/recovery.md): the
  /// verification window (256 full, 16 compact) and, with wire_bytes, the bytes.
  PacketProfile packet_profile = PacketProfile::full;
  std::uint16_t config_id = 0;  ///< 0..65535 (full), 0..15 (compact)
  /// Removed: per-link loss is an explicit drop list now. Kept so that callers
  /// compiled against the old field fail at run time with a clear message
  /// (run_network refuses link_loss > 0) instead of silently losing nothing.
  double link_loss = 0.0;
  std::uint64_t seed = 0;  ///< unused (the drop list is the realisation)
  bool wire_bytes = false;     ///< faithful: send serialised packets (encode/CRC/decode)
  bool force_dynamic = false;  ///< use the run-time-size instantiation even for a fixed size
  /// Shared mode: threads for the agents' loops (results are the same for any
  /// count). Used by the fixed-size double kernels with ≥ 512 agents per thread.
  int threads = 1;
  /// Shared mode: run the SSE2 baseline copy of the fixed-size loops even where
  /// the CPU has AVX2 (the bindings set it from QCDOS_SIMD=baseline, read while
  /// they hold the GIL: the simulator itself never reads the environment).
  bool simd_baseline = false;
};

/// Output buffers, C order, indexed by instant k = 0..steps first.
/// Shapes: x, xhat, xtilde, z: (steps+1, N, n); u: (steps+1, N, w);
/// theta, jammed, partial/sync/copy counters: (steps+1); overflow: (steps+1, N).
template <class Scalar>
struct SimOutputs {
  Scalar* x = nullptr;
  Scalar* xhat = nullptr;
  Scalar* xtilde = nullptr;  ///< each agent's own encoder copy x̃_i
  Scalar* u = nullptr;
  Scalar* theta = nullptr;   ///< θ of agent 0 (all agents agree under global DoS)
  std::int32_t* z = nullptr;
  bool* jammed = nullptr;
  bool* overflow = nullptr;
  std::int64_t* partial_deliveries = nullptr;
  std::int64_t* sync_mismatches = nullptr;
  std::int64_t* copy_mismatches = nullptr;
  /// The recovery protocol's counts (optional: nullptr = not recorded), per
  /// instant (steps + 1, entry 0 is 0 / θ0): drops applied at non-jammed
  /// instants; (receiver, slot) pairs not live after the close; pairs that
  /// became live again; agents whose packet was a refresh; agents that adopted
  /// a larger θ; max and min over agents of their own θ_i(k).
  std::int64_t* losses = nullptr;
  std::int64_t* stale_links = nullptr;
  std::int64_t* recoveries = nullptr;
  std::int64_t* refreshes = nullptr;
  std::int64_t* adoptions = nullptr;
  Scalar* theta_max = nullptr;
  Scalar* theta_min = nullptr;
  /// Per link over the run, N × N [receiver, sender] (optional): losses and recoveries.
  std::int64_t* link_losses = nullptr;
  std::int64_t* link_recoveries = nullptr;
  /// Summary recording (simulate_many(summary=True)): the per-agent arrays x,
  /// xhat, xtilde, u, z and overflow then hold two rows only, instant 0 and the
  /// latest instant (row min(k, 1)), so memory does not grow with the number of
  /// steps; the per-instant arrays keep steps + 1 entries, and the simulator
  /// fills z_max_abs[k] (max |z| over agents) and overflow_count[k] (saturated
  /// encoders) so that nothing a summary needs is lost.
  bool latest_only = false;
  std::int64_t* z_max_abs = nullptr;
  std::int64_t* overflow_count = nullptr;

  /// Optional, (steps + 1) × n each: the per-instant max, min and mean of x
  /// over the agents, as state_moments defines them. A kernel that can compute
  /// them while the rows are still in the cache (shared mode) does so and sets
  /// SimReport::moments_filled; otherwise the caller runs state_moments.
  /// nullptr: not wanted. Not used with latest_only (x rows are reused).
  Scalar* moments_hi = nullptr;
  Scalar* moments_lo = nullptr;
  Scalar* moments_mean = nullptr;

  /// Which of the per-agent arrays xhat, xtilde, u and z hold every instant
  /// (simulate(record=...)). A field not kept points at a two-row buffer that
  /// the simulator cycles through (row k % 2): the kernels still write and read
  /// it (control reads x̃(k), deliveries read z(k)), and no phase reads a row
  /// older than the previous instant's, so two rows are enough, also across
  /// threads (a row is rewritten two instants later, behind a barrier every
  /// thread has passed). x and overflow are always kept.
  bool keep_xhat = true, keep_xtilde = true, keep_u = true, keep_z = true;

  /// Row offset (in agents) of instant k in the kept per-agent arrays.
  std::int64_t row_of(std::int64_t k, std::int64_t N) const noexcept { return (latest_only && k > 1 ? 1 : k) * N; }

  /// The same buffers with every per-agent pointer moved to the row that holds
  /// instant k (kept arrays: row_of; the others: row k % 2); the per-instant
  /// arrays (theta, jammed, counters, z_max_abs, overflow_count) stay as they
  /// are. The simulator's phases take this view and write its row 0.
  SimOutputs at(std::int64_t k, std::int64_t N, std::int64_t n, std::int64_t w) const noexcept {
    SimOutputs r = *this;
    const std::int64_t kept = row_of(k, N), cycled = (k % 2) * N;
    r.x += kept * n;
    r.overflow += kept;
    r.xhat += (keep_xhat ? kept : cycled) * n;
    r.xtilde += (keep_xtilde ? kept : cycled) * n;
    r.u += (keep_u ? kept : cycled) * w;
    r.z += (keep_z ? kept : cycled) * n;
    return r;
  }
};

struct SimReport {
  SimStatus status = SimStatus::ok;
  std::string message;           ///< what went wrong (empty on success)
  std::int64_t instant = -1;     ///< instant of the failure / first disagreement, if any
  std::string kernel;            ///< instantiation used, e.g. "faithful<double,2,2,1,nb4>"
  std::string simd = "scalar";   ///< shared mode, fixed sizes: "avx2" or "sse2" copy of the loops ran
  int threads = 1;               ///< threads that ran the instant loop
  std::size_t dos_events = 0;    ///< on/off events processed within the horizon
  std::int64_t zoom_guard_from = -1;  ///< first instant θ was clamped (agent 0), -1 if never
  std::int64_t rejected_packets = 0;  ///< packets refused: bytes that do not decode, unknown sender, repeat, stale instant, index range, refresh body
  std::int64_t theta_mismatches = 0;  ///< agent-instants whose θ differed from agent 0's
  std::int64_t wire_id_colours = 0;   ///< faithful: distinct 16-bit wire ids in use
  bool short_addresses = false;       ///< faithful, N > 65536: ids from a distance-2 colouring
  bool moments_filled = false;        ///< SimOutputs::moments_* hold every instant's moments of x
  std::size_t bytes_per_agent = 0;    ///< state held per agent by the kernel (sizeof of its objects)
};

SimReport run_network(const SimProblem& problem, const SimOutputs<double>& out);
SimReport run_network(const SimProblem& problem, const SimOutputs<float>& out);

/// run_network for many runs of one problem that differ only in their DoS
/// (jammed, intervals, n_intervals) and seed: a batch worker's runs. The
/// constructor makes the checks of the problem and, in shared mode, the setup
/// that does not depend on the DoS (the model, the link tables, the agents'
/// storage); each run() then checks its DoS, resets the agents and runs the
/// instants. A shared-mode run with the fixed-size kernels allocates nothing
/// once the buffers have grown to the longest run. Other modes call
/// run_network per run. Every trace and report is what run_network gives for
/// the same problem. One runner per thread (it owns the run's scratch).
template <class Scalar>
class NetworkRunner {
 public:
  explicit NetworkRunner(const SimProblem& base);
  ~NetworkRunner();
  NetworkRunner(const NetworkRunner&) = delete;
  NetworkRunner& operator=(const NetworkRunner&) = delete;

  /// The checks of the base problem: status ok, or the failure every run reports.
  const SimReport& setup() const noexcept;
  /// One run: `p` is the base problem with its own jammed, intervals,
  /// n_intervals and seed (every other field as in the base problem). The
  /// report is valid until the next call.
  const SimReport& run(const SimProblem& p, const SimOutputs<Scalar>& out);
  /// run() for a `p` whose intervals the caller derived from its mask and
  /// checked instant range by instant range (DosTimeline::instant_range: each
  /// interval jams exactly its run of the mask), with `dos_events` on/off
  /// events within the horizon: the same trace and report as run(p, out),
  /// without rebuilding the timeline from the intervals and comparing it with
  /// the mask instant by instant (a batch's per-run DoS check).
  const SimReport& run_checked_mask(const SimProblem& p, const SimOutputs<Scalar>& out, std::size_t dos_events);

 private:
  /// run()'s resets of the report and its checks of the mask: false when the
  /// report is final (a failure).
  bool start_run(const SimProblem& p, const SimOutputs<Scalar>& out);
  struct State;
  std::unique_ptr<State> state_;
};

/// The argument checks run_network makes before it touches `out` (sizes, CSR
/// lists, steps, drops, packet format, mode): status ok, or invalid_argument /
/// link_loss_shared with the message run_network would return. For a caller
/// that sizes the outputs from the problem first (run_batch's scratch rows).
SimReport check_problem(const SimProblem& problem);

/// Touches one byte of every 4 KiB page of the per-agent output arrays of `out`
/// (rows 0..rows−1), each array split into `threads` contiguous parts, one per
/// thread: fresh memory (NumPy allocates every trace anew) is then mapped by
/// all threads at once, in disjoint (huge) pages, instead of inside the
/// kernel's loops, where threads writing neighbouring agents of one row fault
/// on the same pages in turn. The kernel overwrites every byte afterwards.
/// Arrays not kept (SimOutputs::keep_*) are left alone: two rows the kernel
/// touches itself. Does nothing for one thread or under 64 MiB of output.
template <class Scalar>
void prefault(const SimOutputs<Scalar>& out, std::int64_t rows, std::int64_t N, int n, int w, int threads);

/// Per instant k and state component c of a (rows, N, n) C-order array x:
/// hi[k·n + c] = max_i x[k][i][c] and lo[k·n + c] = min_i x[k][i][c], or NaN
/// for both if any of them is NaN (the values NumPy's max/min give: both are
/// exact, so they do not depend on the order), and mean[k·n + c] = the sum
/// x[k][0][c] + x[k][1][c] + … + x[k][N−1][c], left to right in Scalar,
/// divided by N (NumPy: np.cumsum(x[k, :, c])[-1] / N, the same bits).
/// Trace.resolution_lost needs them; computing them here, rows split over
/// `threads`, saves strided NumPy reductions over the whole trace.
void state_moments(const double* x, std::int64_t rows, std::int64_t N, int n, double* hi, double* lo, double* mean,
                   int threads);
void state_moments(const float* x, std::int64_t rows, std::int64_t N, int n, float* hi, float* lo, float* mean,
                   int threads);

/// 16-bit wire ids such that no agent shares its id with a neighbour and no two
/// neighbours of an agent share one (a greedy distance-2 colouring). Identity
/// when N ≤ 65536. Returns false if more than 65536 ids would be needed.
bool wire_ids(std::int64_t N, const std::int64_t* indptr, const std::int64_t* indices, std::uint16_t* ids,
              std::int64_t& colours);

}  // namespace qcdos::host
