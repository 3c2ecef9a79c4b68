// Argument checks, status names and the wire-id colouring: everything about
// a SimProblem that does not depend on the kernel that runs it.
#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "problem.hpp"
#include "qcdos_host/simulator.hpp"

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
    case SimStatus::drops_invalid: return "drops_invalid";
    case SimStatus::packet_format_refused: return "packet_format_refused";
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


namespace detail {

namespace {

// The drop list's contract (simulator.hpp, SimProblem::drops).
SimReport validate_drops(const SimProblem& p) {
  SimReport rep;
  auto bad = [&](const std::string& what) { return failure(rep, SimStatus::drops_invalid, what); };
  if (p.n_drops < 0 || (p.n_drops > 0 && p.drops == nullptr)) return bad("drops: missing rows");
  if (p.n_drops > 0 && p.mode == SimMode::shared)
    return bad("drops need mode='faithful' (shared mode keeps one decoder copy per sender, valid only under global DoS)");
  for (std::int64_t d = 0; d < p.n_drops; ++d) {
    const std::int64_t* r = p.drops + 3 * d;
    const std::int64_t k = r[0], j = r[1], i = r[2];
    // The row's text only on failure: no allocation per row on the way.
    auto row = [&]() {
      return "drops row " + std::to_string(d) + " (" + std::to_string(k) + ", " + std::to_string(j) + ", " +
             std::to_string(i) + ")";
    };
    if (k < 1 || k > p.steps) return bad(row() + ": the instant must be in [1, steps]");
    if (i < 0 || i >= p.N || j < 0 || j >= p.N) return bad(row() + ": sender and receiver must be agents in [0, N)");
    if (!std::binary_search(p.indices + p.indptr[i], p.indices + p.indptr[i + 1], j))
      return bad(row() + ": no link from sender " + std::to_string(j) + " to receiver " + std::to_string(i));
    if (d > 0) {
      const std::int64_t* q = r - 3;
      const bool ascending = q[0] < k || (q[0] == k && (q[2] < i || (q[2] == i && q[1] < j)));
      if (!ascending) return bad(row() + ": rows must be sorted by (instant, receiver, sender) without repeats");
    }
  }
  return rep;
}

}  // namespace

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
  if (p.link_loss > 0.0)
    return failure(rep, SimStatus::link_loss_shared,
                   "the C++ simulator no longer draws per-link losses: pass the lost packets as an explicit drop "
                   "list (SimProblem::drops; qcdos.simulate(link_loss=p, seed=s) realises one in Python)");
  const SimReport drops = validate_drops(p);
  if (drops.status != SimStatus::ok) return drops;
  if (p.packet_profile != PacketProfile::full && p.packet_profile != PacketProfile::compact)
    return failure(rep, SimStatus::packet_format_refused, "packet_profile must be 'full' or 'compact'");
  if (p.packet_profile == PacketProfile::compact && p.config_id > kCompactMaxConfigId)
    return failure(rep, SimStatus::packet_format_refused,
                   "config_id must be in [0, 15] with packet_profile='compact' (a 4-bit field)");
  if (p.mode == SimMode::shared && p.wire_bytes) return bad("wire_bytes needs mode='faithful'");
  if (p.mode == SimMode::unquantized && (p.link_loss > 0.0 || p.wire_bytes))
    return bad("unquantized mode models the paper's global DoS with exact values: no link_loss, no wire_bytes");
  if (p.jammed[0]) return bad("jammed[0] must be False (no transmission at instant 0)");
  if (p.threads < 1) return bad("threads must be >= 1");
  return rep;
}

}  // namespace detail

SimReport check_problem(const SimProblem& problem) { return detail::validate(problem); }

}  // namespace qcdos::host
