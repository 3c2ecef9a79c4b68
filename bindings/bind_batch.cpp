// Binding of the batch runner (cpp/src/batch.cpp): converts a list of run
// dicts to SimProblems (keeping the NumPy inputs alive), optionally allocates
// one set of NumPy output arrays per run (summary=False), releases the GIL and
// runs everything on worker threads. Argument validation with user-facing
// messages lives in python/qcdos/batch.py; the checks here protect C++.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "common.hpp"
#include "sim_common.hpp"
#include "qcdos/uniform_quantizer.hpp"
#include "qcdos_host/batch.hpp"

namespace py = pybind11;
using qcdos::bindings::as_array;
using qcdos::bindings::CArray;
using qcdos::bindings::raise_config;

namespace {

struct Keep {
  std::vector<py::object> arrays;  // keeps every converted input alive during the run
  /// as_array(obj, name, ndim), kept alive with the others.
  template <class T>
  CArray<T> add(py::handle obj, const std::string& name, py::ssize_t ndim) {
    CArray<T> a = as_array<T>(obj, name, ndim);
    arrays.push_back(a);
    return a;
  }
};

/// The `mode` argument of both batch calls.
qcdos::host::SimMode mode_of(const std::string& mode) {
  if (mode == "faithful") return qcdos::host::SimMode::faithful;
  if (mode == "shared") return qcdos::host::SimMode::shared;
  if (mode == "unquantized") return qcdos::host::SimMode::unquantized;
  raise_config("mode", "expected 'faithful', 'shared' or 'unquantized'");
}

/// The summary fields of every run as NumPy arrays (keys as RunSummary's members).
py::dict summary_dict(const std::vector<qcdos::host::RunSummary>& sums) {
  const py::ssize_t R = static_cast<py::ssize_t>(sums.size());
  py::array_t<double> d0(R), df(R), ratio(R), tmin(R), tmax(R), dres(R);
  py::array_t<std::int64_t> mx(R), ov(R), ovfirst(R), lostfrom(R), lastres(R), nonfin(R);
  py::array_t<bool> cons(R), lostfinal(R), every(R);
  for (std::size_t r = 0; r < sums.size(); ++r) {
    const auto& s = sums[r];
    d0.mutable_data()[r] = s.disagreement0;
    df.mutable_data()[r] = s.disagreement_final;
    ratio.mutable_data()[r] = s.ratio;
    tmin.mutable_data()[r] = s.theta_min;
    tmax.mutable_data()[r] = s.theta_max;
    mx.mutable_data()[r] = s.max_index;
    ov.mutable_data()[r] = s.overflow_count;
    cons.mutable_data()[r] = s.consensus;
    ovfirst.mutable_data()[r] = s.overflow_first;
    lostfrom.mutable_data()[r] = s.resolution_lost_from;
    lostfinal.mutable_data()[r] = s.resolution_lost_final;
    lastres.mutable_data()[r] = s.last_resolved;
    dres.mutable_data()[r] = s.disagreement_resolved;
    nonfin.mutable_data()[r] = s.nonfinite_from;
    every.mutable_data()[r] = s.every_instant;
  }
  py::dict sd;
  sd["disagreement0"] = d0;
  sd["disagreement_final"] = df;
  sd["ratio"] = ratio;
  sd["max_index"] = mx;
  sd["overflow_count"] = ov;
  sd["theta_min"] = tmin;
  sd["theta_max"] = tmax;
  sd["consensus"] = cons;
  sd["overflow_first"] = ovfirst;
  sd["resolution_lost_from"] = lostfrom;
  sd["resolution_lost_final"] = lostfinal;
  sd["last_resolved"] = lastres;
  sd["disagreement_resolved"] = dres;
  sd["nonfinite_from"] = nonfin;
  sd["every_instant"] = every;
  return sd;
}

template <class Scalar>
py::dict run(std::vector<qcdos::host::SimProblem>& problems, bool summary, unsigned threads, double threshold,
             const qcdos::bindings::RecordFields& record) {
  const std::size_t runs = problems.size();
  std::vector<qcdos::host::SimOutputs<Scalar>> outs;
  py::list traces, scratch;  // scratch: the two-row buffers of the arrays not recorded
  if (!summary) {
    outs.resize(runs);
    for (std::size_t r = 0; r < runs; ++r) {
      traces.append(qcdos::bindings::allocate_trace(problems[r], outs[r], record, scratch, /*recovery=*/true));
    }
  }
  std::vector<qcdos::host::SimReport> reports;
  std::vector<qcdos::host::RunSummary> sums;
  {
    py::gil_scoped_release release;
    qcdos::host::run_batch(problems, outs, reports, sums, threads, threshold);
  }
  for (std::size_t r = 0; r < runs; ++r)
    if (reports[r].status != qcdos::host::SimStatus::ok)
      qcdos::bindings::raise_status(reports[r], "scenarios", "scenarios", "run " + std::to_string(r) + ": ");
  py::list metas;
  for (std::size_t r = 0; r < runs; ++r) metas.append(qcdos::bindings::meta_of(reports[r]));
  py::dict sd = summary_dict(sums);
  py::dict result;
  result["summary"] = sd;
  result["meta"] = metas;
  result["traces"] = summary ? py::object(py::none()) : py::object(traces);
  return result;
}

/// One run's problem from its dict (the keys simulate_many's tasks have); the
/// converted arrays are kept alive by `keep`.
qcdos::host::SimProblem problem_of(py::dict d, Keep& keep, std::size_t r, qcdos::host::SimMode m, double link_loss,
                                   bool wire_bytes, bool force_dynamic) {
  qcdos::host::SimProblem p;
  const auto A = keep.add<double>(d["A"], "A", 2), B = keep.add<double>(d["B"], "B", 2),
             C = keep.add<double>(d["C"], "C", 2), K = keep.add<double>(d["K"], "K", 2);
  p.n = static_cast<int>(A.shape(0));
  p.w = static_cast<int>(B.shape(1));
  p.v = static_cast<int>(C.shape(0));
  if (A.shape(1) != p.n || B.shape(0) != p.n || C.shape(1) != p.n || K.shape(0) != p.w || K.shape(1) != p.n)
    raise_config("scenarios", "run " + std::to_string(r) + ": inconsistent matrix shapes");
  p.A = A.data();
  p.B = B.data();
  p.C = C.data();
  p.K = K.data();
  if (!d["F"].is_none()) {
    const auto F = keep.add<double>(d["F"], "F", 2);
    if (F.shape(0) != p.n || F.shape(1) != p.v) raise_config("scenarios", "F has the wrong shape");
    p.F = F.data();
  }
  p.gamma1 = d["gamma1"].cast<double>();
  p.gamma2 = d["gamma2"].cast<double>();
  p.theta0 = d["theta0"].cast<double>();
  p.sigma = d["sigma"].cast<double>();
  const long long R = d["R"].cast<long long>();
  if (R < 1 || R > qcdos::kMaxQuantizerR) raise_config("scenarios", "R out of range");
  p.R = static_cast<std::int32_t>(R);
  const auto indptr = keep.add<std::int64_t>(d["indptr"], "indptr", 1);
  p.N = indptr.shape(0) - 1;
  if (p.N < 1) raise_config("scenarios", "expected N >= 1 agents");
  const auto indices = keep.add<std::int64_t>(d["indices"], "indices", 1);
  const auto weights = keep.add<double>(d["weights"], "weights", 1);
  const std::int64_t nnz = indptr.data()[p.N];
  if (indices.shape(0) != nnz || weights.shape(0) != nnz) raise_config("scenarios", "indices/weights must have indptr[-1] entries");
  p.indptr = indptr.data();
  p.indices = indices.data();
  p.weights = weights.data();
  const auto x0 = keep.add<double>(d["x0"], "x0", 2);
  if (x0.shape(0) != p.N || x0.shape(1) != p.n) raise_config("scenarios", "x0 has the wrong shape");
  p.x0 = x0.data();
  p.steps = d["steps"].cast<long long>();
  if (p.steps < 0) raise_config("steps", "expected an integer >= 0");
  const auto jammed = keep.add<bool>(d["jammed"], "dos", 1);
  if (jammed.shape(0) != p.steps + 1) raise_config("dos", "mask must have steps + 1 entries");
  p.jammed = jammed.data();
  const auto intervals = keep.add<double>(d["intervals"], "dos", 2);
  if (intervals.shape(1) != 2) raise_config("dos", "intervals must have shape (Q, 2)");
  p.intervals = intervals.data();
  p.n_intervals = intervals.shape(0);
  p.delta_t = d["delta_t"].cast<double>();
  p.seed = d["seed"].cast<unsigned long long>();
  if (d.contains("drops")) {  // this run's lost packets (qcdos.batch realises them per run, as qcdos.simulate)
    const auto drops = qcdos::bindings::drops_array(d["drops"]);
    p.drops = drops.data();
    p.n_drops = drops.shape(0);
    keep.arrays.push_back(drops);
  }
  p.mode = m;
  p.link_loss = link_loss;
  p.wire_bytes = wire_bytes;
  p.force_dynamic = force_dynamic;
  p.simd_baseline = qcdos::bindings::simd_baseline_requested();
  return p;
}

py::dict simulate_batch(py::list runs, const std::string& mode, double link_loss, bool wire_bytes,
                        const std::string& dtype, bool force_dynamic, bool summary, unsigned threads,
                        double threshold, py::object record_o) {
  const qcdos::bindings::RecordFields record = qcdos::bindings::record_fields(record_o);
  Keep keep;
  std::vector<qcdos::host::SimProblem> problems;
  problems.reserve(runs.size());
  const qcdos::host::SimMode m = mode_of(mode);
  for (std::size_t r = 0; r < runs.size(); ++r)
    problems.push_back(problem_of(runs[r].cast<py::dict>(), keep, r, m, link_loss, wire_bytes, force_dynamic));
  if (dtype == "float64") return run<double>(problems, summary, threads, threshold, record);
  if (dtype == "float32") return run<float>(problems, summary, threads, threshold, record);
  raise_config("dtype", "expected 'float64' or 'float32'");
}

/// Runs of one problem (`base`, a run dict) under many masks (rows of `masks`,
/// runs × (steps+1) bool, or None) and/or seeds (`seeds`, runs uint64, or
/// None): summaries only, as arrays; the per-run meta as arrays too (kernel,
/// simd and threads are the same for every run: those of run 0).
py::dict simulate_batch_masks(py::dict base, py::object masks_o, py::object seeds_o, std::size_t runs,
                              const std::string& mode, double link_loss, bool wire_bytes, const std::string& dtype,
                              bool force_dynamic, unsigned threads, double threshold) {
  const qcdos::host::SimMode m = mode_of(mode);
  if (dtype != "float64" && dtype != "float32") raise_config("dtype", "expected 'float64' or 'float32'");
  Keep keep;
  const qcdos::host::SimProblem p = problem_of(base, keep, 0, m, link_loss, wire_bytes, force_dynamic);
  const bool* masks = nullptr;
  if (!masks_o.is_none()) {
    const auto a = keep.add<bool>(masks_o, "dos", 2);
    if (static_cast<std::size_t>(a.shape(0)) != runs || a.shape(1) != p.steps + 1)
      raise_config("dos", "masks must have shape (runs, steps + 1)");
    masks = a.data();
  }
  const std::uint64_t* seeds = nullptr;
  if (!seeds_o.is_none()) {
    const auto a = keep.add<std::uint64_t>(seeds_o, "seeds", 1);
    if (static_cast<std::size_t>(a.shape(0)) != runs) raise_config("seeds", "seeds must have one entry per run");
    seeds = a.data();
  }
  qcdos::host::BatchReport report;
  std::vector<qcdos::host::RunSummary> sums;
  {
    py::gil_scoped_release release;
    qcdos::host::run_batch_masks(p, masks, seeds, runs, dtype == "float32", report, sums, threads, threshold);
  }
  if (report.failed_run >= 0)
    qcdos::bindings::raise_status(report.failure, "scenarios", "scenarios",
                                  "run " + std::to_string(report.failed_run) + ": ");
  const py::ssize_t R = static_cast<py::ssize_t>(runs);
  py::array_t<std::int64_t> events(R), guard(R), rejected(R), theta_mm(R);
  for (std::size_t r = 0; r < runs; ++r) {
    const qcdos::host::RunCounts& c = report.runs[r];
    events.mutable_data()[r] = static_cast<std::int64_t>(c.dos_events);
    guard.mutable_data()[r] = c.zoom_guard_from;
    rejected.mutable_data()[r] = c.rejected_packets;
    theta_mm.mutable_data()[r] = c.theta_mismatches;
  }
  py::dict meta;
  if (runs > 0) meta = qcdos::bindings::meta_of(report.first);
  meta["dos_events"] = events;
  meta["zoom_guard"] = guard;
  meta["rejected_packets"] = rejected;
  meta["theta_mismatches"] = theta_mm;
  py::dict result;
  result["summary"] = summary_dict(sums);
  result["meta"] = meta;
  return result;
}

/// simulate_many's per-run meta list from simulate_batch_masks' arrays: run r's
/// dict is a copy of `common` followed by its dos_events, zoom_guard (None if
/// negative), rejected_packets and theta_mismatches (one dict per run, built
/// here rather than by a Python loop over the runs).
py::list per_run_meta(py::dict common, py::array_t<std::int64_t, py::array::c_style | py::array::forcecast> events,
                      py::array_t<std::int64_t, py::array::c_style | py::array::forcecast> guard,
                      py::array_t<std::int64_t, py::array::c_style | py::array::forcecast> rejected,
                      py::array_t<std::int64_t, py::array::c_style | py::array::forcecast> theta_mm) {
  const py::ssize_t R = events.size();
  if (events.ndim() != 1 || guard.ndim() != 1 || rejected.ndim() != 1 || theta_mm.ndim() != 1 || guard.size() != R ||
      rejected.size() != R || theta_mm.size() != R)
    raise_config("meta", "expected four 1-D arrays of one entry per run");
  py::list out(R);
  const std::int64_t *e = events.data(), *g = guard.data(), *rp = rejected.data(), *tm = theta_mm.data();
  // The copies are made of a template that has the run's four keys already
  // (in their place, after the common ones): each run then replaces four
  // values, where adding four keys to a copy of `common` made every copy
  // grow its table (about half of this function's time).
  py::dict with_keys = py::reinterpret_steal<py::dict>(PyDict_Copy(common.ptr()));
  if (!with_keys) throw py::error_already_set();
  with_keys[QCDOS_KEY("dos_events")] = py::none();
  with_keys[QCDOS_KEY("zoom_guard")] = py::none();
  with_keys[QCDOS_KEY("rejected_packets")] = py::none();
  with_keys[QCDOS_KEY("theta_mismatches")] = py::none();
  for (py::ssize_t r = 0; r < R; ++r) {
    py::dict m = py::reinterpret_steal<py::dict>(PyDict_Copy(with_keys.ptr()));
    if (!m) throw py::error_already_set();
    m[QCDOS_KEY("dos_events")] = py::int_(e[r]);
    m[QCDOS_KEY("zoom_guard")] = g[r] < 0 ? py::object(py::none()) : py::object(py::int_(g[r]));
    m[QCDOS_KEY("rejected_packets")] = py::int_(rp[r]);
    m[QCDOS_KEY("theta_mismatches")] = py::int_(tm[r]);
    PyList_SET_ITEM(out.ptr(), r, m.release().ptr());
  }
  return out;
}

/// mask_intervals as a NumPy (Q, 2) array: the intervals of DosSchedule.from_steps(mask, delta_t).
py::array_t<double> mask_intervals(py::object mask_o, double delta_t) {
  auto mask = as_array<bool>(mask_o, "dos", 1);
  if (mask.shape(0) < 1) raise_config("dos", "a mask needs at least instant 0");
  std::vector<double> iv;
  qcdos::host::mask_intervals(mask.data(), mask.shape(0) - 1, delta_t, iv);
  py::array_t<double> out({static_cast<py::ssize_t>(iv.size() / 2), py::ssize_t{2}});
  std::copy(iv.begin(), iv.end(), out.mutable_data());
  return out;
}

/// Trace.resolution_lost from the per-instant moments of x (hi, lo, mean: (S, n)
/// each, as simulate_network returns them): the formula of
/// qcdos.trace.resolution_lost (ulps = 64) in the working type, the same bits,
/// without the dozen NumPy calls that formula costs on a short run.
template <class Scalar>
py::array_t<bool> resolution_from_moments(py::array_t<Scalar, py::array::c_style | py::array::forcecast> hi,
                                          py::array_t<Scalar, py::array::c_style | py::array::forcecast> lo,
                                          py::array_t<Scalar, py::array::c_style | py::array::forcecast> mean) {
  if (hi.ndim() != 2 || lo.ndim() != 2 || mean.ndim() != 2 || lo.shape(0) != hi.shape(0) ||
      mean.shape(0) != hi.shape(0) || lo.shape(1) != hi.shape(1) || mean.shape(1) != hi.shape(1))
    raise_config("moments", "expected three (steps + 1, n) arrays");
  const py::ssize_t S = hi.shape(0), n = hi.shape(1);
  py::array_t<bool> lost(S);
  qcdos::bindings::resolution_from_moments(hi.data(), lo.data(), mean.data(), S, n, lost.mutable_data());
  return lost;
}

}  // namespace

void bind_batch(py::module_& m) {
  m.def("simulate_batch", &simulate_batch, py::arg("runs"), py::arg("mode") = "faithful", py::arg("link_loss") = 0.0,
        py::arg("wire_bytes") = false, py::arg("dtype") = "float64", py::arg("force_dynamic") = false,
        py::arg("summary") = true, py::arg("threads") = 0, py::arg("threshold") = 1e-2,
        py::arg("record") = py::make_tuple("xhat", "xtilde", "u", "z"),
        "Run many simulator problems on worker threads with the GIL released. Use qcdos.batch.simulate_many().");
  m.def("simulate_batch_masks", &simulate_batch_masks, py::arg("base"), py::arg("masks"), py::arg("seeds"),
        py::arg("runs"), py::arg("mode") = "faithful", py::arg("link_loss") = 0.0, py::arg("wire_bytes") = false,
        py::arg("dtype") = "float64", py::arg("force_dynamic") = false, py::arg("threads") = 0,
        py::arg("threshold") = 1e-2,
        "Summaries of one problem under many DoS masks and/or seeds (arrays in, arrays out). Use "
        "qcdos.batch.simulate_runs().");
  m.def(
      "resolution_from_moments",
      [](py::array hi, py::array lo, py::array mean) {
        // Dispatch on the dtype of x's moments (no cast: float32 flags must be computed in float32).
        if (hi.dtype().is(py::dtype::of<float>())) return resolution_from_moments<float>(hi, lo, mean);
        if (hi.dtype().is(py::dtype::of<double>())) return resolution_from_moments<double>(hi, lo, mean);
        raise_config("moments", "expected float32 or float64 moments");
      },
      py::arg("hi"), py::arg("lo"), py::arg("mean"),
      "Trace.resolution_lost from the per-instant max, min and mean of x (qcdos.trace.resolution_lost).");
  m.def("per_run_meta", &per_run_meta, py::arg("common"), py::arg("dos_events"), py::arg("zoom_guard"),
        py::arg("rejected_packets"), py::arg("theta_mismatches"),
        "simulate_many's list of per-run meta dicts from simulate_batch_masks' per-run arrays. Use "
        "qcdos.batch.simulate_many().");
  m.def("mask_intervals", &mask_intervals, py::arg("mask"), py::arg("delta_t"),
        "The (start, length) intervals of the runs of jammed instants of a mask (DosSchedule.from_steps).");
}
