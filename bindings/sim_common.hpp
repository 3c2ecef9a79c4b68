// Pieces shared by the simulator and batch bindings: input conversion, the
// NumPy trace arrays whose buffers the simulator writes into (no copies), the
// run report as a meta dict, and SimStatus -> Python exceptions.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <string>

#include "common.hpp"
#include "qcdos_host/simulator.hpp"

namespace qcdos::bindings {

template <class T>
using CArray = py::array_t<T, py::array::c_style | py::array::forcecast>;

template <class T>
CArray<T> as_array(py::handle obj, const std::string& name, py::ssize_t ndim) {
  CArray<T> arr = CArray<T>::ensure(obj);
  if (!arr) {
    PyErr_Clear();
    raise_config(name.c_str(), "expected a numeric array");
  }
  if (arr.ndim() != ndim) raise_config(name.c_str(), "expected a " + std::to_string(ndim) + "-D array");
  return arr;
}

/// Largest N for which a trace holds the N x N per-link loss and recovery counts.
inline constexpr py::ssize_t kMaxLinkMatrixAgents = 2048;

/// Which optional per-agent arrays a run records for every instant
/// (simulate(record=...)); x and overflow always are.
struct RecordFields {
  bool xhat = true, xtilde = true, u = true, z = true;
};

/// `record`: one name or a sequence of names among "xhat", "xtilde", "u", "z" (the
/// Python layer validates it first with a friendlier message).
inline RecordFields record_fields(py::handle record) {
  RecordFields r{false, false, false, false};
  if (!py::isinstance<py::str>(record) && !py::isinstance<py::iterable>(record))
    raise_config("record", "expected a field name or a sequence of names, got " +
                               std::string(py::str(py::type::of(record).attr("__name__"))));
  const py::tuple names = py::isinstance<py::str>(record) ? py::make_tuple(record)  // one name
                                                              : py::tuple(py::reinterpret_borrow<py::object>(record));
  for (py::handle item : names) {
    const std::string name = py::str(item);
    if (name == "xhat") r.xhat = true;
    else if (name == "xtilde") r.xtilde = true;
    else if (name == "u") r.u = true;
    else if (name == "z") r.z = true;
    else if (name != "x" && name != "overflow")  // always recorded, as qcdos.trace.record_fields accepts them
      raise_config("record", "unknown field '" + name + "' (expected 'x', 'xhat', 'xtilde', 'u', 'z', 'overflow')");
  }
  return r;
}

/// An interned Python string for a dict key, made once per call site: a key
/// made from a C string each time (pybind11's d["x"]) costs a UTF-8 decode and
/// a hash, a few dozen times per run of a short simulation.
#define QCDOS_KEY(text) ([]() -> py::handle { static const py::handle key = py::str(text).release(); return key; }())

/// The arrays of one run's trace (None where not recorded), as allocate_trace_arrays makes them.
struct TraceArrays {
  py::object x, xhat, xtilde, u, theta, z, jammed, overflow, partial_deliveries, sync_mismatches, copy_mismatches;
  /// With `recovery` only (else None): the loss-recovery protocol's counts.
  py::object losses, stale_links, recoveries, refreshes, adoptions, theta_max, theta_min, link_losses,
      link_recoveries;
};

/// Allocates the trace arrays of one run (instants 0..steps) and points `out`
/// at their buffers. An array not in `record` is None and `out` points at a
/// two-row scratch array (SimOutputs::keep_*), appended to `scratch`, which the
/// caller keeps alive for the run. With `recovery`, also the recovery
/// protocol's counts (losses, stale_links, recoveries, refreshes, adoptions,
/// theta_max, theta_min, link_losses, link_recoveries; see SimOutputs).
template <class Scalar>
TraceArrays allocate_trace_arrays(const host::SimProblem& p, host::SimOutputs<Scalar>& out, const RecordFields& record,
                                  py::list& scratch, bool recovery = false) {
  const py::ssize_t S = static_cast<py::ssize_t>(p.steps + 1), N = static_cast<py::ssize_t>(p.N);
  const py::ssize_t n = p.n, w = p.w;
  const auto rows = [S](bool keep) { return keep ? S : std::min<py::ssize_t>(S, 2); };
  py::array_t<Scalar> x({S, N, n}), xhat({rows(record.xhat), N, n}), xtilde({rows(record.xtilde), N, n}),
      u({rows(record.u), N, w}), theta(S);
  py::array_t<std::int32_t> z({rows(record.z), N, n});
  py::array_t<bool> jammed(S), overflow({S, N});
  py::array_t<std::int64_t> partial(S), sync(S), copies(S), losses(S), stale(S), recoveries(S), refreshes(S),
      adoptions(S);
  py::array_t<Scalar> theta_max(S), theta_min(S);
  // The per-link counts are N x N: recorded up to N = kMaxLinkMatrixAgents
  // (32 MiB each); None beyond (the per-instant counts are always there).
  // Only faithful mode can lose or recover a link: with drops, or after a
  // jammed run long enough to exceed a verification window (16 instants in the
  // compact profile, 256 in the full one: docs/recovery.md). Other runs get
  // None, which Trace turns into zero-memory zero arrays.
  bool links_can_change = p.mode == host::SimMode::faithful && p.n_drops > 0;
  if (p.mode == host::SimMode::faithful && !links_can_change && p.jammed != nullptr) {
    long long run = 0;
    for (long long k = 0; k <= p.steps && !links_can_change; ++k) {
      run = p.jammed[k] ? run + 1 : 0;
      links_can_change = run >= 15;
    }
  }
  const bool link_matrices = recovery && links_can_change && N <= kMaxLinkMatrixAgents;
  py::object link_losses = py::none(), link_recoveries = py::none();
  if (link_matrices) {
    py::array_t<std::int64_t> ll({N, N}), lr({N, N});
    std::fill_n(ll.mutable_data(), N * N, std::int64_t{0});
    std::fill_n(lr.mutable_data(), N * N, std::int64_t{0});
    out.link_losses = ll.mutable_data();
    out.link_recoveries = lr.mutable_data();
    link_losses = ll;
    link_recoveries = lr;
  }
  out.x = x.mutable_data();
  out.xhat = xhat.mutable_data();
  out.xtilde = xtilde.mutable_data();
  out.u = u.mutable_data();
  out.theta = theta.mutable_data();
  out.z = z.mutable_data();
  out.jammed = jammed.mutable_data();
  out.overflow = overflow.mutable_data();
  out.partial_deliveries = partial.mutable_data();
  out.sync_mismatches = sync.mutable_data();
  out.copy_mismatches = copies.mutable_data();
  if (recovery) {
    // Modes without the protocol leave these as they are: no loss, no
    // recovery, and (unquantized mode, which has no θ) NaN extremes.
    for (py::array_t<std::int64_t>* a : {&losses, &stale, &recoveries, &refreshes, &adoptions})
      std::fill_n(a->mutable_data(), S, std::int64_t{0});
    std::fill_n(theta_max.mutable_data(), S, std::numeric_limits<Scalar>::quiet_NaN());
    std::fill_n(theta_min.mutable_data(), S, std::numeric_limits<Scalar>::quiet_NaN());
    out.losses = losses.mutable_data();
    out.stale_links = stale.mutable_data();
    out.recoveries = recoveries.mutable_data();
    out.refreshes = refreshes.mutable_data();
    out.adoptions = adoptions.mutable_data();
    out.theta_max = theta_max.mutable_data();
    out.theta_min = theta_min.mutable_data();
  }
  out.keep_xhat = record.xhat;
  out.keep_xtilde = record.xtilde;
  out.keep_u = record.u;
  out.keep_z = record.z;
  const auto field = [&scratch](bool keep, py::object a) {
    if (keep) return a;
    scratch.append(a);
    return py::object(py::none());
  };
  TraceArrays t;
  t.x = x;
  t.xhat = field(record.xhat, xhat);
  t.xtilde = field(record.xtilde, xtilde);
  t.u = field(record.u, u);
  t.theta = theta;
  t.z = field(record.z, z);
  t.jammed = jammed;
  t.overflow = overflow;
  t.partial_deliveries = partial;
  t.sync_mismatches = sync;
  t.copy_mismatches = copies;
  if (recovery) {
    t.losses = losses;
    t.stale_links = stale;
    t.recoveries = recoveries;
    t.refreshes = refreshes;
    t.adoptions = adoptions;
    t.theta_max = theta_max;
    t.theta_min = theta_min;
    t.link_losses = link_losses;
    t.link_recoveries = link_recoveries;
  }
  return t;
}

/// The arrays as the dict that becomes a qcdos.Trace (keyword arguments).
inline py::dict trace_dict(const TraceArrays& t, bool recovery) {
  py::dict d;
  d[QCDOS_KEY("x")] = t.x;
  d[QCDOS_KEY("xhat")] = t.xhat;
  d[QCDOS_KEY("xtilde")] = t.xtilde;
  d[QCDOS_KEY("u")] = t.u;
  d[QCDOS_KEY("theta")] = t.theta;
  d[QCDOS_KEY("z")] = t.z;
  d[QCDOS_KEY("jammed")] = t.jammed;
  d[QCDOS_KEY("overflow")] = t.overflow;
  d[QCDOS_KEY("partial_deliveries")] = t.partial_deliveries;
  d[QCDOS_KEY("sync_mismatches")] = t.sync_mismatches;
  d[QCDOS_KEY("copy_mismatches")] = t.copy_mismatches;
  if (recovery) {
    d[QCDOS_KEY("losses")] = t.losses;
    d[QCDOS_KEY("stale_links")] = t.stale_links;
    d[QCDOS_KEY("recoveries")] = t.recoveries;
    d[QCDOS_KEY("refreshes")] = t.refreshes;
    d[QCDOS_KEY("adoptions")] = t.adoptions;
    d[QCDOS_KEY("theta_max")] = t.theta_max;
    d[QCDOS_KEY("theta_min")] = t.theta_min;
    d[QCDOS_KEY("link_losses")] = t.link_losses;
    d[QCDOS_KEY("link_recoveries")] = t.link_recoveries;
  }
  return d;
}

/// allocate_trace_arrays as the dict that becomes a qcdos.Trace.
template <class Scalar>
py::dict allocate_trace(const host::SimProblem& p, host::SimOutputs<Scalar>& out, const RecordFields& record,
                        py::list& scratch, bool recovery = false) {
  return trace_dict(allocate_trace_arrays(p, out, record, scratch, recovery), recovery);
}

/// Trace.resolution_lost from the per-instant moments of x (hi, lo, mean: S × n
/// each, row-major): the formula of qcdos.trace.resolution_lost (ulps = 64)
/// in the working type, the same bits, without the dozen NumPy calls that
/// formula costs on a short run.
template <class Scalar>
void resolution_from_moments(const Scalar* hi, const Scalar* lo, const Scalar* mean, py::ssize_t S, py::ssize_t n,
                             bool* lost) {
  const Scalar scale = Scalar(64) * std::numeric_limits<Scalar>::epsilon();
  auto nan_max = [](Scalar a, Scalar b) {  // np.maximum: NaN propagates
    if (std::isnan(a) || std::isnan(b)) return std::numeric_limits<Scalar>::quiet_NaN();
    return a < b ? b : a;
  };
  for (py::ssize_t k = 0; k < S; ++k) {
    Scalar mag = 0, dev = 0;
    for (py::ssize_t c = 0; c < n; ++c) {
      const py::ssize_t e = k * n + c;
      mag = nan_max(mag, nan_max(std::abs(hi[e]), std::abs(lo[e])));
      dev = nan_max(dev, nan_max(static_cast<Scalar>(hi[e] - mean[e]), static_cast<Scalar>(mean[e] - lo[e])));
    }
    lost[k] = (dev <= static_cast<Scalar>(scale * mag) && mag > 0) || !std::isfinite(mag);
  }
}

/// QCDOS_SIMD=baseline in the environment: run the SSE2 copy of the shared
/// loops (read here, with the GIL held, never by the simulator's threads).
inline bool simd_baseline_requested() {
  const char* v = std::getenv("QCDOS_SIMD");
  return v != nullptr && std::string(v) == "baseline";
}

/// The run report as the Trace's meta dict.
inline py::dict meta_of(const host::SimReport& rep) {
  py::dict meta;
  meta[QCDOS_KEY("kernel")] = py::str(rep.kernel);
  meta[QCDOS_KEY("simd")] = py::str(rep.simd);
  meta[QCDOS_KEY("threads")] = py::int_(rep.threads);
  meta[QCDOS_KEY("dos_events")] = py::int_(rep.dos_events);
  meta[QCDOS_KEY("zoom_guard")] =
      rep.zoom_guard_from < 0 ? py::object(py::none()) : py::object(py::int_(rep.zoom_guard_from));
  meta[QCDOS_KEY("rejected_packets")] = py::int_(rep.rejected_packets);
  meta[QCDOS_KEY("theta_mismatches")] = py::int_(rep.theta_mismatches);
  meta[QCDOS_KEY("wire_id_colours")] = py::int_(rep.wire_id_colours);
  meta[QCDOS_KEY("short_addresses")] = py::bool_(rep.short_addresses);
  meta[QCDOS_KEY("bytes_per_agent")] = py::int_(rep.bytes_per_agent);
  return meta;
}

/// Raises the Python error for a failed run; `scenario_field` and `graph_field`
/// name the arguments blamed for a refused model and a refused neighbour list,
/// `context` prefixes the message (e.g. "run 3: ").
[[noreturn]] inline void raise_status(const host::SimReport& rep, const char* scenario_field, const char* graph_field,
                                      const std::string& context = "") {
  using host::SimStatus;
  const std::string msg = context + rep.message;
  switch (rep.status) {
    case SimStatus::dos_mismatch: raise_config("dos", msg);
    case SimStatus::link_loss_shared: raise_config("link_loss", msg);
    case SimStatus::drops_invalid: raise_config("drops", msg);
    case SimStatus::packet_format_refused:
      raise_config(msg.find("config_id") != std::string::npos ? "config_id" : "packet_profile", msg);
    case SimStatus::too_many_agents: raise_config("mode", msg);
    case SimStatus::model_refused: raise_config(scenario_field, msg);
    case SimStatus::agent_refused: raise_config(graph_field, msg);
    case SimStatus::firmware_error:
      raise_error("AgentStateError", msg + " at instant " + std::to_string(rep.instant), Status::invalid_argument);
    default: raise_config("simulate", msg);
  }
}

// `drops`: an integer array of shape (M, 3), rows (k, sender, receiver). Only
// integer dtypes (a float array would be truncated silently); order and range
// are checked by the simulator (SimStatus::drops_invalid -> ConfigError("drops")).
inline CArray<std::int64_t> drops_array(py::handle obj) {
  if (obj.is_none()) return CArray<std::int64_t>(std::vector<py::ssize_t>{0, 3});
  py::array a = py::array::ensure(obj);
  if (!a) {
    PyErr_Clear();
    raise_config("drops", "expected an integer array of shape (M, 3): rows (instant, sender, receiver)");
  }
  const char kind = a.dtype().kind();
  if (a.size() > 0 && kind != 'i' && kind != 'u')
    raise_config("drops", std::string("expected an integer array, got dtype ") + std::string(py::str(a.dtype())));
  if (a.ndim() != 2 || a.shape(1) != 3)
    raise_config("drops", "expected shape (M, 3): rows (instant, sender, receiver), got ndim " + std::to_string(a.ndim()));
  return CArray<std::int64_t>::ensure(a);
}

}  // namespace qcdos::bindings
