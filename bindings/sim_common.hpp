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
/// Interned, so that it is the very object Python's attribute names and the
/// key templates below use (dict lookups then match by identity).
#define QCDOS_KEY(text)                                                                      \
  ([]() -> py::handle {                                                                      \
    static const py::handle key = py::reinterpret_steal<py::str>(PyUnicode_InternFromString(text)).release(); \
    return key;                                                                              \
  }())

/// A new, uninitialised C-order NumPy array of T with `nd` dimensions `dims`,
/// made by NumPy's C API directly: pybind11's array_t constructor builds its
/// shape and stride vectors on the heap and looks the dtype up on every call,
/// which for the two dozen arrays of a short simulate() call cost about as
/// much as NumPy's own allocation (docs/performance.md, per-call overhead).
/// NumPy's descriptor of T, looked up once (a new reference per call: the
/// array constructors steal one).
template <class T>
PyObject* descr_of() {
  static PyObject* const descr = py::dtype::of<T>().release().ptr();  // kept for the process
  Py_INCREF(descr);
  return descr;
}

template <class T>
py::array_t<T> fresh_array(int nd, const py::ssize_t* dims) {
  auto& api = py::detail::npy_api::get();
  PyObject* const descr = descr_of<T>();
  PyObject* a = api.PyArray_NewFromDescr_(api.PyArray_Type_, descr, nd, dims, nullptr, nullptr, 0, nullptr);
  if (a == nullptr) throw py::error_already_set();
  return py::reinterpret_steal<py::array_t<T>>(a);
}
template <class T>
py::array_t<T> fresh_array(std::initializer_list<py::ssize_t> shape) {
  return fresh_array<T>(static_cast<int>(shape.size()), shape.begin());
}
/// The data of an array made by fresh_array (writable, C order: no checks).
template <class T>
T* data_of(const py::array_t<T>& a) {
  return reinterpret_cast<T*>(py::detail::array_proxy(a.ptr())->data);
}
/// data_of for an array held as a plain object (a default-constructed
/// py::array_t is an allocated empty array, so optional ones are held so).
template <class T>
T* data_of(py::handle a) {
  return reinterpret_cast<T*>(py::detail::array_proxy(a.ptr())->data);
}

// Each array of a trace is its own allocation (fresh_array). Views into one
// buffer per trace saved a little per call, but then an array kept from a
// short run (say theta, from each of many runs) kept that run's whole trace
// alive: about 48 times the memory on the paper's example.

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
  py::array_t<Scalar> x = fresh_array<Scalar>({S, N, n}), xhat = fresh_array<Scalar>({rows(record.xhat), N, n}),
                      xtilde = fresh_array<Scalar>({rows(record.xtilde), N, n}),
                      u = fresh_array<Scalar>({rows(record.u), N, w}), theta = fresh_array<Scalar>({S});
  py::array_t<std::int32_t> z = fresh_array<std::int32_t>({rows(record.z), N, n});
  py::array_t<bool> jammed = fresh_array<bool>({S}), overflow = fresh_array<bool>({S, N});
  py::array_t<std::int64_t> partial = fresh_array<std::int64_t>({S}), sync = fresh_array<std::int64_t>({S}),
                            copies = fresh_array<std::int64_t>({S});
  // The recovery protocol's counts exist only with `recovery` (else None).
  py::object losses, stale, recoveries, refreshes, adoptions, theta_max, theta_min;
  if (recovery) {
    losses = fresh_array<std::int64_t>({S});
    stale = fresh_array<std::int64_t>({S});
    recoveries = fresh_array<std::int64_t>({S});
    refreshes = fresh_array<std::int64_t>({S});
    adoptions = fresh_array<std::int64_t>({S});
    theta_max = fresh_array<Scalar>({S});
    theta_min = fresh_array<Scalar>({S});
  }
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
    py::array_t<std::int64_t> ll = fresh_array<std::int64_t>({N, N}), lr = fresh_array<std::int64_t>({N, N});
    std::fill_n(data_of(ll), N * N, std::int64_t{0});
    std::fill_n(data_of(lr), N * N, std::int64_t{0});
    out.link_losses = data_of(ll);
    out.link_recoveries = data_of(lr);
    link_losses = ll;
    link_recoveries = lr;
  }
  out.x = data_of(x);
  out.xhat = data_of(xhat);
  out.xtilde = data_of(xtilde);
  out.u = data_of(u);
  out.theta = data_of(theta);
  out.z = data_of(z);
  out.jammed = data_of(jammed);
  out.overflow = data_of(overflow);
  out.partial_deliveries = data_of(partial);
  out.sync_mismatches = data_of(sync);
  out.copy_mismatches = data_of(copies);
  if (recovery) {
    // Modes without the protocol leave these as they are: no loss, no
    // recovery, and (unquantized mode, which has no θ) NaN extremes.
    for (const py::object* a : {&losses, &stale, &recoveries, &refreshes, &adoptions})
      std::fill_n(data_of<std::int64_t>(*a), S, std::int64_t{0});
    std::fill_n(data_of<Scalar>(theta_max), S, std::numeric_limits<Scalar>::quiet_NaN());
    std::fill_n(data_of<Scalar>(theta_min), S, std::numeric_limits<Scalar>::quiet_NaN());
    out.losses = data_of<std::int64_t>(losses);
    out.stale_links = data_of<std::int64_t>(stale);
    out.recoveries = data_of<std::int64_t>(recoveries);
    out.refreshes = data_of<std::int64_t>(refreshes);
    out.adoptions = data_of<std::int64_t>(adoptions);
    out.theta_max = data_of<Scalar>(theta_max);
    out.theta_min = data_of<Scalar>(theta_min);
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

/// A new dict with the keys (and values) of `tmpl`, in its order: one copy of
/// its table instead of a dict grown key by key (two resizes and a rehash
/// each for the two dozen keys of a trace), so that setting the keys after it
/// replaces values in place.
inline py::dict dict_like(const py::dict& tmpl) {
  PyObject* d = PyDict_Copy(tmpl.ptr());
  if (d == nullptr) throw py::error_already_set();
  return py::reinterpret_steal<py::dict>(d);
}

/// d[key] = value (a borrowed key, e.g. QCDOS_KEY).
inline void set_item(const py::dict& d, py::handle key, py::handle value) {
  if (PyDict_SetItem(d.ptr(), key.ptr(), value.ptr()) != 0) throw py::error_already_set();
}

/// The keys of meta_of, in its order.
#define QCDOS_META_KEYS                                                                                       \
  "kernel", "simd", "threads", "dos_events", "zoom_guard", "rejected_packets", "theta_mismatches", \
      "wire_id_colours", "short_addresses", "bytes_per_agent"

/// A dict of the given keys (values None), in their order, for dict_like.
inline py::dict key_template(std::initializer_list<const char*> keys) {
  py::dict d;
  for (const char* k : keys) {
    const py::object key = py::reinterpret_steal<py::object>(PyUnicode_InternFromString(k));
    if (!key) throw py::error_already_set();
    set_item(d, key, py::none());
  }
  return d;
}

/// The Python text of a report string, cached per call site's last value
/// (a run's kernel and SIMD names repeat from call to call).
struct CachedText {
  std::string text;
  py::object value;
  py::handle of(const std::string& s) {
    if (!value || s != text) {
      text = s;
      value = py::str(s);
    }
    return value;
  }
};

/// The run report as the Trace's meta dict: the keys of QCDOS_META_KEYS, in
/// that order, set in `meta` (a copy of a template that has them first, or
/// empty: then made from one).
inline py::dict meta_of(const host::SimReport& rep, py::dict meta = py::dict()) {
  static const py::dict* const tmpl = new py::dict(key_template({QCDOS_META_KEYS}));
  static CachedText* const kernel = new CachedText, * const simd = new CachedText;
  if (PyDict_GET_SIZE(meta.ptr()) == 0) meta = dict_like(*tmpl);
  set_item(meta, QCDOS_KEY("kernel"), kernel->of(rep.kernel));
  set_item(meta, QCDOS_KEY("simd"), simd->of(rep.simd));
  set_item(meta, QCDOS_KEY("threads"), py::int_(rep.threads));
  set_item(meta, QCDOS_KEY("dos_events"), py::int_(rep.dos_events));
  set_item(meta, QCDOS_KEY("zoom_guard"),
           rep.zoom_guard_from < 0 ? py::object(py::none()) : py::object(py::int_(rep.zoom_guard_from)));
  set_item(meta, QCDOS_KEY("rejected_packets"), py::int_(rep.rejected_packets));
  set_item(meta, QCDOS_KEY("theta_mismatches"), py::int_(rep.theta_mismatches));
  set_item(meta, QCDOS_KEY("wire_id_colours"), py::int_(rep.wire_id_colours));
  set_item(meta, QCDOS_KEY("short_addresses"), py::bool_(rep.short_addresses));
  set_item(meta, QCDOS_KEY("bytes_per_agent"), py::int_(rep.bytes_per_agent));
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
