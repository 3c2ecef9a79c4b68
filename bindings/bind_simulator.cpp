// Binding of the host network simulator (cpp/src): allocates the NumPy output
// arrays, hands their buffers to qcdos::host::run_network (no copies), and
// releases the GIL for the run. Argument validation with user-facing messages
// lives in python/qcdos/simulate.py; the checks here protect the C++ side.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <algorithm>
#include <string>
#include <vector>

#include "common.hpp"
#include "sim_common.hpp"
#include "strict_args.hpp"
#include "qcdos/packet.hpp"
#include "qcdos/uniform_quantizer.hpp"
#include "qcdos_host/batch.hpp"  // mask_intervals
#include "qcdos_host/dos_timeline.hpp"
#include "qcdos_host/simulator.hpp"

namespace py = pybind11;
using qcdos::bindings::as_array;
using qcdos::bindings::CArray;
using qcdos::bindings::raise_config;
using qcdos::bindings::drops_array;

namespace {

void check_shape(const py::array& a, const char* name, std::initializer_list<py::ssize_t> shape) {
  std::size_t d = 0;
  for (py::ssize_t s : shape) {
    if (a.shape(static_cast<py::ssize_t>(d)) != s)
      raise_config(name, "dimension " + std::to_string(d) + " is " + std::to_string(a.shape(static_cast<py::ssize_t>(d))) +
                             ", expected " + std::to_string(s));
    ++d;
  }
}

template <class Scalar>
py::dict run(qcdos::host::SimProblem& p, const qcdos::bindings::RecordFields& record) {
  qcdos::host::SimOutputs<Scalar> out;
  py::list scratch;  // the two-row buffers of the arrays not recorded, alive until the run is over
  py::dict d = qcdos::bindings::allocate_trace(p, out, record, scratch, /*recovery=*/true);
  const py::ssize_t rows = py::ssize_t(p.steps + 1);
  // The moments of x for Trace.resolution_lost (see state_moments): shared
  // mode fills them during the run. One array for the three (hi, lo, mean =
  // x_moments): the flags are set here from them.
  py::array_t<Scalar> moments({py::ssize_t(3), rows, py::ssize_t(p.n)});
  out.moments_hi = moments.mutable_data();
  out.moments_lo = out.moments_hi + rows * p.n;
  out.moments_mean = out.moments_lo + rows * p.n;
  py::array_t<bool> lost(rows);
  qcdos::host::SimReport rep;
  {
    py::gil_scoped_release release;
    qcdos::host::prefault(out, p.steps + 1, p.N, p.n, p.w, p.threads);  // fresh NumPy memory, mapped in parallel
    rep = qcdos::host::run_network(p, out);
    if (rep.status == qcdos::host::SimStatus::ok && !rep.moments_filled)
      qcdos::host::state_moments(out.x, p.steps + 1, p.N, p.n, out.moments_hi, out.moments_lo, out.moments_mean,
                                 p.threads);
    if (rep.status == qcdos::host::SimStatus::ok)
      qcdos::bindings::resolution_from_moments(out.moments_hi, out.moments_lo, out.moments_mean, rows,
                                               py::ssize_t(p.n), lost.mutable_data());
  }
  if (rep.status != qcdos::host::SimStatus::ok) qcdos::bindings::raise_status(rep, "scenario", "laplacian");
  d["resolution_lost"] = lost;
  d["x_moments"] = moments;
  d["meta"] = qcdos::bindings::meta_of(rep);
  return d;
}

py::dict simulate_network(py::object A_o, py::object B_o, py::object C_o, py::object F_o, py::object K_o, double gamma1,
                          double gamma2, double theta0, double sigma, long long R, py::object indptr_o,
                          py::object indices_o, py::object weights_o, py::object x0_o, long long steps,
                          py::object jammed_o, py::object intervals_o, double delta_t, const std::string& mode,
                          py::object drops_o, const std::string& packet_profile, py::object config_id_o,
                          bool wire_bytes, const std::string& dtype, bool force_dynamic, int threads,
                          py::object record_o) {
  const qcdos::bindings::RecordFields record = qcdos::bindings::record_fields(record_o);
  auto A = as_array<double>(A_o, "A", 2);
  const py::ssize_t n = A.shape(0);
  check_shape(A, "A", {n, n});
  auto B = as_array<double>(B_o, "B", 2);
  const py::ssize_t w = B.shape(1);
  check_shape(B, "B", {n, w});
  auto C = as_array<double>(C_o, "C", 2);
  const py::ssize_t v = C.shape(0);
  check_shape(C, "C", {v, n});
  auto K = as_array<double>(K_o, "K", 2);
  check_shape(K, "K", {w, n});
  CArray<double> F;
  if (!F_o.is_none()) {
    F = as_array<double>(F_o, "F", 2);
    check_shape(F, "F", {n, v});
  }
  auto indptr = as_array<std::int64_t>(indptr_o, "indptr", 1);
  const py::ssize_t N = indptr.shape(0) - 1;
  if (N < 1) raise_config("indptr", "expected N + 1 >= 2 entries");
  auto indices = as_array<std::int64_t>(indices_o, "indices", 1);
  auto weights = as_array<double>(weights_o, "weights", 1);
  const std::int64_t nnz = indptr.data()[N];
  if (indices.shape(0) != nnz || weights.shape(0) != nnz) raise_config("indices", "indices/weights must have indptr[-1] entries");
  auto x0 = as_array<double>(x0_o, "x0", 2);
  check_shape(x0, "x0", {N, n});
  if (steps < 0) raise_config("steps", "expected an integer >= 0");
  if (jammed_o.is_none() && intervals_o.is_none()) raise_config("jammed", "expected a mask, intervals or both");
  // A schedule's mask (jammed None): the events of its intervals at the
  // instants, DosSchedule.jammed's rule (DosTimeline::mask). A mask's intervals
  // (intervals None): its runs of jammed instants, those of
  // DosSchedule.from_steps (mask_intervals). run_network checks that the two agree.
  CArray<double> intervals;
  if (!intervals_o.is_none()) {
    intervals = as_array<double>(intervals_o, "intervals", 2);
    if (intervals.shape(1) != 2) raise_config("intervals", "expected shape (Q, 2)");
  }
  CArray<bool> jammed;
  if (!jammed_o.is_none()) {
    jammed = as_array<bool>(jammed_o, "jammed", 1);
    check_shape(jammed, "jammed", {py::ssize_t(steps + 1)});
  } else {
    jammed = CArray<bool>(py::ssize_t(steps + 1));
    bool* mask = jammed.mutable_data();
    std::fill_n(mask, steps + 1, false);
    qcdos::host::DosTimeline timeline;
    // Intervals the timeline refuses leave the mask empty; run_network then reports them.
    if (timeline.build(intervals.data(), intervals.shape(0), delta_t, steps)) timeline.mask(steps, mask);
  }
  if (intervals_o.is_none()) {
    std::vector<double> iv;
    qcdos::host::mask_intervals(jammed.data(), steps, delta_t, iv);
    intervals = CArray<double>({static_cast<py::ssize_t>(iv.size() / 2), py::ssize_t{2}});
    std::copy(iv.begin(), iv.end(), intervals.mutable_data());
  }

  qcdos::host::SimProblem p;
  p.n = static_cast<int>(n);
  p.w = static_cast<int>(w);
  p.v = static_cast<int>(v);
  p.N = N;
  p.A = A.data();
  p.B = B.data();
  p.C = C.data();
  p.F = F_o.is_none() ? nullptr : F.data();
  p.K = K.data();
  p.gamma1 = gamma1;
  p.gamma2 = gamma2;
  p.theta0 = theta0;
  p.sigma = sigma;
  if (R < 1 || R > qcdos::kMaxQuantizerR) raise_config("R", "out of range");
  p.R = static_cast<std::int32_t>(R);
  p.indptr = indptr.data();
  p.indices = indices.data();
  p.weights = weights.data();
  p.x0 = x0.data();
  p.steps = steps;
  p.delta_t = delta_t;
  p.jammed = jammed.data();
  p.intervals = intervals.data();
  p.n_intervals = intervals.shape(0);
  if (mode == "faithful") p.mode = qcdos::host::SimMode::faithful;
  else if (mode == "shared") p.mode = qcdos::host::SimMode::shared;
  else if (mode == "unquantized") p.mode = qcdos::host::SimMode::unquantized;
  else raise_config("mode", "expected 'faithful', 'shared' or 'unquantized'");
  const CArray<std::int64_t> drops = drops_array(drops_o);
  p.drops = drops.data();
  p.n_drops = drops.shape(0);
  if (packet_profile == "full") p.packet_profile = qcdos::PacketProfile::full;
  else if (packet_profile == "compact") p.packet_profile = qcdos::PacketProfile::compact;
  else raise_config("packet_profile", "expected 'full' or 'compact', got '" + packet_profile + "'");
  const long long config_limit = p.packet_profile == qcdos::PacketProfile::full ? 65535 : qcdos::kCompactMaxConfigId;
  p.config_id = static_cast<std::uint16_t>(qcdos::bindings::strict_integer(
      config_id_o, "config_id", 0, config_limit,
      "expected an integer in [0, " + std::to_string(config_limit) + "] for packet_profile='" + packet_profile + "'"));
  p.wire_bytes = wire_bytes;
  p.force_dynamic = force_dynamic;
  if (threads < 1) raise_config("threads", "expected an integer >= 1");
  p.threads = threads;
  p.simd_baseline = qcdos::bindings::simd_baseline_requested();
  if (dtype == "float64") return run<double>(p, record);
  if (dtype == "float32") return run<float>(p, record);
  raise_config("dtype", "expected 'float64' or 'float32'");
}

}  // namespace

void bind_simulator(py::module_& m) {
  m.def("simulate_network", &simulate_network, py::arg("A"), py::arg("B"), py::arg("C"), py::arg("F"), py::arg("K"),
        py::arg("gamma1"), py::arg("gamma2"), py::arg("theta0"), py::arg("sigma"), py::arg("R"), py::arg("indptr"),
        py::arg("indices"), py::arg("weights"), py::arg("x0"), py::arg("steps"), py::arg("jammed"),
        py::arg("intervals"), py::arg("delta_t"), py::arg("mode") = "faithful", py::arg("drops") = py::none(),
        py::arg("packet_profile") = "full", py::arg("config_id") = 0, py::arg("wire_bytes") = false,
        py::arg("dtype") = "float64",
        py::arg("force_dynamic") = false, py::arg("threads") = 1,
        py::arg("record") = py::make_tuple("xhat", "xtilde", "u", "z"),
        "Run the discrete-event network simulator; returns a dict of NumPy arrays and 'meta'. "
        "Use qcdos.simulate.simulate(), which validates the arguments and builds a Trace.");
}
