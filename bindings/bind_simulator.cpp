// Binding of the host network simulator (cpp/src): allocates the NumPy output
// arrays, hands their buffers to qcdos::host::run_network (no copies), and
// releases the GIL for the run. Argument validation with user-facing messages
// lives in python/qcdos/simulate.py; the checks here protect the C++ side.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <algorithm>
#include <memory>
#include <mutex>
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

/// What one run hands back: the trace arrays (as allocate_trace names them),
/// the resolution flags, the moments of x (only when asked for: simulate_network
/// returns them; qcdos.simulate's call does not) and the report's meta.
struct RunResult {
  qcdos::bindings::TraceArrays arrays;
  py::array_t<bool> lost;
  py::object moments;
  py::dict meta;
};

template <class Scalar>
RunResult run_trace(qcdos::host::SimProblem& p, const qcdos::bindings::RecordFields& record,
                    qcdos::host::NetworkRunner<Scalar>* runner, bool moments_array, const py::dict* meta_template) {
  qcdos::host::SimOutputs<Scalar> out;
  py::list scratch;  // the two-row buffers of the arrays not recorded, alive until the run is over
  qcdos::bindings::TraceArrays d = qcdos::bindings::allocate_trace_arrays(p, out, record, scratch, /*recovery=*/true);
  const py::ssize_t rows = py::ssize_t(p.steps + 1);
  // The moments of x for Trace.resolution_lost (see state_moments): shared
  // mode fills them during the run. One buffer for the three (hi, lo, mean):
  // the flags are set here from them. A NumPy array only when the caller
  // returns it (simulate_network's x_moments).
  py::object moments;
  std::vector<Scalar> moments_buffer;
  if (moments_array) {
    moments = qcdos::bindings::fresh_array<Scalar>({py::ssize_t(3), rows, py::ssize_t(p.n)});
    out.moments_hi = qcdos::bindings::data_of<Scalar>(moments);
  } else {
    moments_buffer.resize(static_cast<std::size_t>(3 * rows * p.n));
    out.moments_hi = moments_buffer.data();
  }
  out.moments_lo = out.moments_hi + rows * p.n;
  out.moments_mean = out.moments_lo + rows * p.n;
  py::array_t<bool> lost = qcdos::bindings::fresh_array<bool>({rows});
  qcdos::host::SimReport rep;
  {
    py::gil_scoped_release release;
    qcdos::host::prefault(out, p.steps + 1, p.N, p.n, p.w, p.threads);  // fresh NumPy memory, mapped in parallel
    if (runner != nullptr) {
      // run_network's order: every check of the problem first, then the
      // runner (the setup of this scenario, kept from an earlier call).
      rep = qcdos::host::check_problem(p);
      if (rep.status == qcdos::host::SimStatus::ok) rep = runner->run(p, out);
    } else {
      rep = qcdos::host::run_network(p, out);
    }
    if (rep.status == qcdos::host::SimStatus::ok && !rep.moments_filled)
      qcdos::host::state_moments(out.x, p.steps + 1, p.N, p.n, out.moments_hi, out.moments_lo, out.moments_mean,
                                 p.threads);
    if (rep.status == qcdos::host::SimStatus::ok)
      qcdos::bindings::resolution_from_moments(out.moments_hi, out.moments_lo, out.moments_mean, rows,
                                               py::ssize_t(p.n), qcdos::bindings::data_of(lost));
  }
  if (rep.status != qcdos::host::SimStatus::ok) qcdos::bindings::raise_status(rep, "scenario", "laplacian");
  return RunResult{d, lost, moments,
                   qcdos::bindings::meta_of(rep, meta_template ? qcdos::bindings::dict_like(*meta_template) : py::dict())};
}

/// The scenario's part of a SimProblem (matrices, zoom and quantizer, graph,
/// x0), converted and shape-checked once. qcdos.simulate keeps one per
/// Scenario object (PreparedNetwork), so that a loop of short runs of one
/// scenario converts nothing again; simulate_network makes one per call.
class PreparedNetwork {
 public:
  PreparedNetwork(py::object A_o, py::object B_o, py::object C_o, py::object F_o, py::object K_o, double gamma1,
                  double gamma2, double theta0, double sigma, long long R, py::object indptr_o, py::object indices_o,
                  py::object weights_o, py::object x0_o) {
    A_ = as_array<double>(A_o, "A", 2);
    const py::ssize_t n = A_.shape(0);
    check_shape(A_, "A", {n, n});
    B_ = as_array<double>(B_o, "B", 2);
    const py::ssize_t w = B_.shape(1);
    check_shape(B_, "B", {n, w});
    C_ = as_array<double>(C_o, "C", 2);
    const py::ssize_t v = C_.shape(0);
    check_shape(C_, "C", {v, n});
    K_ = as_array<double>(K_o, "K", 2);
    check_shape(K_, "K", {w, n});
    if (!F_o.is_none()) {
      F_ = as_array<double>(F_o, "F", 2);
      check_shape(F_, "F", {n, v});
    }
    indptr_ = as_array<std::int64_t>(indptr_o, "indptr", 1);
    const py::ssize_t N = indptr_.shape(0) - 1;
    if (N < 1) raise_config("indptr", "expected N + 1 >= 2 entries");
    indices_ = as_array<std::int64_t>(indices_o, "indices", 1);
    weights_ = as_array<double>(weights_o, "weights", 1);
    const std::int64_t nnz = indptr_.data()[N];
    if (indices_.shape(0) != nnz || weights_.shape(0) != nnz)
      raise_config("indices", "indices/weights must have indptr[-1] entries");
    x0_ = as_array<double>(x0_o, "x0", 2);
    check_shape(x0_, "x0", {N, n});
    if (R < 1 || R > qcdos::kMaxQuantizerR) raise_config("R", "out of range");
    base_.n = static_cast<int>(n);
    base_.w = static_cast<int>(w);
    base_.v = static_cast<int>(v);
    base_.N = N;
    base_.A = A_.data();
    base_.B = B_.data();
    base_.C = C_.data();
    base_.F = F_o.is_none() ? nullptr : F_.data();
    base_.K = K_.data();
    base_.gamma1 = gamma1;
    base_.gamma2 = gamma2;
    base_.theta0 = theta0;
    base_.sigma = sigma;
    base_.R = static_cast<std::int32_t>(R);
    base_.indptr = indptr_.data();
    base_.indices = indices_.data();
    base_.weights = weights_.data();
    base_.x0 = x0_.data();
  }

  /// One run (the arguments after the scenario's of simulate_network).
  /// `moments_array`: return the moments of x as a NumPy array too.
  RunResult run(long long steps, py::object jammed_o, py::object intervals_o, double delta_t, const std::string& mode,
                py::object drops_o, const std::string& packet_profile, py::object config_id_o, bool wire_bytes,
                const std::string& dtype, bool force_dynamic, int threads,
                const qcdos::bindings::RecordFields& record, bool moments_array = false,
                const py::dict* meta_template = nullptr) {
    if (steps < 0) raise_config("steps", "expected an integer >= 0");
    if (jammed_o.is_none() && intervals_o.is_none()) raise_config("jammed", "expected a mask, intervals or both");
    // A schedule's mask (jammed None): the events of its intervals at the
    // instants, DosSchedule.jammed's rule (DosTimeline::mask). A mask's intervals
    // (intervals None): its runs of jammed instants, those of
    // DosSchedule.from_steps (mask_intervals). run_network checks that the two agree.
    // The derived one lives in a C++ buffer for the run (no NumPy array).
    // The converted inputs are held as plain objects: a default-constructed
    // py::array_t is an (empty) array allocated for nothing.
    py::object intervals_keep, jammed_keep, drops_keep;
    const double* interval_data = nullptr;
    std::int64_t n_intervals = 0;
    if (!intervals_o.is_none()) {
      const CArray<double> intervals = as_array<double>(intervals_o, "intervals", 2);
      if (intervals.shape(1) != 2) raise_config("intervals", "expected shape (Q, 2)");
      interval_data = intervals.data();
      n_intervals = intervals.shape(0);
      intervals_keep = intervals;
    }
    const bool* mask = nullptr;
    std::unique_ptr<bool[]> derived_mask;
    if (!jammed_o.is_none()) {
      const CArray<bool> jammed = as_array<bool>(jammed_o, "jammed", 1);
      check_shape(jammed, "jammed", {py::ssize_t(steps + 1)});
      mask = jammed.data();
      jammed_keep = jammed;
    } else {
      derived_mask.reset(new bool[static_cast<std::size_t>(steps + 1)]);
      std::fill_n(derived_mask.get(), steps + 1, false);
      if (n_intervals > 0) {  // no intervals: no DoS, the mask stays all False
        qcdos::host::DosTimeline timeline;
        // Intervals the timeline refuses leave the mask empty; run_network then reports them.
        if (timeline.build(interval_data, n_intervals, delta_t, steps)) timeline.mask(steps, derived_mask.get());
      }
      mask = derived_mask.get();
    }
    std::vector<double> derived_intervals;
    if (intervals_o.is_none()) {
      qcdos::host::mask_intervals(mask, steps, delta_t, derived_intervals);
      interval_data = derived_intervals.data();
      n_intervals = static_cast<std::int64_t>(derived_intervals.size() / 2);
    }

    qcdos::host::SimProblem p = base_;
    p.steps = steps;
    p.delta_t = delta_t;
    p.jammed = mask;
    p.intervals = interval_data;
    p.n_intervals = n_intervals;
    if (mode == "faithful") p.mode = qcdos::host::SimMode::faithful;
    else if (mode == "shared") p.mode = qcdos::host::SimMode::shared;
    else if (mode == "unquantized") p.mode = qcdos::host::SimMode::unquantized;
    else raise_config("mode", "expected 'faithful', 'shared' or 'unquantized'");
    // No lost packets (qcdos.simulate's EMPTY_DROPS, a (0, 3) array): nothing to convert.
    static const std::int64_t kNoDrops[3] = {0, 0, 0};
    if (py::isinstance<py::array>(drops_o) && py::detail::array_proxy(drops_o.ptr())->nd == 2 &&
        py::detail::array_proxy(drops_o.ptr())->dimensions[0] == 0 &&
        py::detail::array_proxy(drops_o.ptr())->dimensions[1] == 3) {
      p.drops = kNoDrops;
      p.n_drops = 0;
    } else {
      const CArray<std::int64_t> drops = qcdos::bindings::drops_array(drops_o);
      p.drops = drops.data();
      p.n_drops = drops.shape(0);
      drops_keep = drops;
    }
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
    if (dtype == "float32") return run_trace<float>(p, record, nullptr, moments_array, meta_template);
    if (dtype != "float64") raise_config("dtype", "expected 'float64' or 'float32'");
    // Shared mode, double, small networks: the setup (model, links, storage)
    // is kept for the next run of this scenario (NetworkRunner: the same
    // trace and report as run_network). One run at a time uses it; a
    // concurrent call (another Python thread, GIL released) runs without.
    // Large networks set up anew each time: their setup is small beside the
    // run and would otherwise stay allocated as long as the scenario.
    if (p.mode != qcdos::host::SimMode::shared || p.N > kRunnerMaxAgents || p.n_drops > 0 || !keep_runner_)
      return run_trace<double>(p, record, nullptr, moments_array, meta_template);
    std::unique_lock<std::mutex> lock(runner_mutex_, std::try_to_lock);
    if (!lock.owns_lock()) return run_trace<double>(p, record, nullptr, moments_array, meta_template);
    const RunnerKey key{p.force_dynamic, p.simd_baseline};
    if (runner_ == nullptr || !(runner_key_ == key)) {
      if (qcdos::host::check_problem(p).status != qcdos::host::SimStatus::ok) return run_trace<double>(p, record, nullptr, moments_array, meta_template);
      runner_ = std::make_unique<qcdos::host::NetworkRunner<double>>(p);
      runner_key_ = key;
    }
    return run_trace<double>(p, record, runner_.get(), moments_array, meta_template);
  }

  /// simulate_network's result: the trace arrays, resolution_lost, x_moments and meta in one dict.
  py::dict run_dict(long long steps, py::object jammed_o, py::object intervals_o, double delta_t,
                    const std::string& mode, py::object drops_o, const std::string& packet_profile,
                    py::object config_id_o, bool wire_bytes, const std::string& dtype, bool force_dynamic, int threads,
                    const qcdos::bindings::RecordFields& record) {
    keep_runner_ = false;  // made for this one call
    RunResult r = run(steps, jammed_o, intervals_o, delta_t, mode, drops_o, packet_profile, config_id_o, wire_bytes,
                      dtype, force_dynamic, threads, record, /*moments_array=*/true);
    py::dict d = qcdos::bindings::trace_dict(r.arrays, /*recovery=*/true);
    d["resolution_lost"] = r.lost;
    d["x_moments"] = r.moments;
    d["meta"] = r.meta;
    return d;
  }

  /// qcdos.simulate's call: the attributes of the qcdos.trace.Trace, as the
  /// dict that becomes its __dict__ (qcdos.trace.trace_from_attributes), in
  /// the order of its fields (x, xhat, xtilde, u, theta, z, jammed, overflow,
  /// partial_deliveries, sync_mismatches, resolution_lost, delta_t, backend,
  /// mode, meta, copy_mismatches, then the recovery counters, theta_max,
  /// theta_min, link_losses, link_recoveries), complete as Trace.__post_init__
  /// would leave them: per-link counts that are all zero are the read-only
  /// zero view given to set_zero_link_counts. meta gets the keys simulate
  /// adds, in the order it adds them (dtype, wire, the first instants of lost
  /// resolution, packet_profile).
  py::dict trace_attributes(long long steps, py::object jammed_o, py::object intervals_o, double delta_t,
                            py::object mode_o, py::object drops_o, py::object packet_profile_o,
                            py::object config_id_o, py::object wire_o, py::object dtype_o, bool force_dynamic,
                            int threads, py::object record_o) {
    if (zero_link_counts_.is_none()) raise_config("link_losses", "set_zero_link_counts was not called");
    // The record argument is almost always the same tuple object (qcdos.trace.OPTIONAL_FIELDS):
    // converted once (a tuple of str cannot change).
    if (!record_o.is(last_record_o_)) {
      last_record_ = qcdos::bindings::record_fields(record_o);
      last_record_o_ = py::isinstance<py::tuple>(record_o) ? record_o : py::object();
    }
    const qcdos::bindings::RecordFields record = last_record_;
    const std::string mode = py::cast<std::string>(mode_o), wire = py::cast<std::string>(wire_o);
    if (wire != "indices" && wire != "bytes") raise_config("wire", "expected 'indices' or 'bytes'");
    // The dicts this call returns, copied from templates of their keys in order (see dict_like).
    static const py::dict* const meta_keys = new py::dict(qcdos::bindings::key_template(
        {QCDOS_META_KEYS, "dtype", "wire", "resolution_lost_from", "resolution_lost_for_good_from", "packet_profile"}));
    static const py::dict* const trace_keys = new py::dict(qcdos::bindings::key_template(
        {"x", "xhat", "xtilde", "u", "theta", "z", "jammed", "overflow", "partial_deliveries", "sync_mismatches",
         "resolution_lost", "delta_t", "backend", "mode", "meta", "copy_mismatches", "losses", "stale_links",
         "recoveries", "refreshes", "adoptions", "theta_max", "theta_min", "link_losses", "link_recoveries"}));
    RunResult r = run(steps, jammed_o, intervals_o, delta_t, mode, drops_o, py::cast<std::string>(packet_profile_o),
                      config_id_o, wire == "bytes", py::cast<std::string>(dtype_o), force_dynamic, threads, record,
                      /*moments_array=*/false, meta_keys);
    const auto set_meta = [&r](py::handle key, py::handle value) { qcdos::bindings::set_item(r.meta, key, value); };
    set_meta(QCDOS_KEY("dtype"), dtype_o);
    set_meta(QCDOS_KEY("wire"), wire_o);
    // Trace.__post_init__'s two keys, from the flags (it keeps keys that are there).
    const bool* lost = qcdos::bindings::data_of(r.lost);
    const std::int64_t S = steps + 1;
    std::int64_t first = -1, last_kept = -1;
    for (std::int64_t k = 0; k < S; ++k) {
      if (lost[k] && first < 0) first = k;
      if (!lost[k]) last_kept = k;
    }
    set_meta(QCDOS_KEY("resolution_lost_from"), first < 0 ? py::object(py::none()) : py::object(py::int_(first)));
    set_meta(QCDOS_KEY("resolution_lost_for_good_from"),
             !lost[S - 1] ? py::object(py::none()) : py::object(py::int_(last_kept >= 0 ? last_kept + 1 : 0)));
    set_meta(QCDOS_KEY("packet_profile"), packet_profile_o);
    const qcdos::bindings::TraceArrays& a = r.arrays;
    const py::dict d = qcdos::bindings::dict_like(*trace_keys);
    const auto set = [&d](py::handle key, py::handle value) { qcdos::bindings::set_item(d, key, value); };
    set(QCDOS_KEY("x"), a.x);
    set(QCDOS_KEY("xhat"), a.xhat);
    set(QCDOS_KEY("xtilde"), a.xtilde);
    set(QCDOS_KEY("u"), a.u);
    set(QCDOS_KEY("theta"), a.theta);
    set(QCDOS_KEY("z"), a.z);
    set(QCDOS_KEY("jammed"), a.jammed);
    set(QCDOS_KEY("overflow"), a.overflow);
    set(QCDOS_KEY("partial_deliveries"), a.partial_deliveries);
    set(QCDOS_KEY("sync_mismatches"), a.sync_mismatches);
    set(QCDOS_KEY("resolution_lost"), r.lost);
    set(QCDOS_KEY("delta_t"), py::float_(delta_t));
    set(QCDOS_KEY("backend"), QCDOS_KEY("cpp"));
    set(QCDOS_KEY("mode"), mode_o);
    set(QCDOS_KEY("meta"), r.meta);
    set(QCDOS_KEY("copy_mismatches"), a.copy_mismatches);
    set(QCDOS_KEY("losses"), a.losses);
    set(QCDOS_KEY("stale_links"), a.stale_links);
    set(QCDOS_KEY("recoveries"), a.recoveries);
    set(QCDOS_KEY("refreshes"), a.refreshes);
    set(QCDOS_KEY("adoptions"), a.adoptions);
    set(QCDOS_KEY("theta_max"), a.theta_max);
    set(QCDOS_KEY("theta_min"), a.theta_min);
    set(QCDOS_KEY("link_losses"), a.link_losses.is_none() ? zero_link_counts_ : a.link_losses);
    set(QCDOS_KEY("link_recoveries"), a.link_recoveries.is_none() ? zero_link_counts_ : a.link_recoveries);
    return d;
  }

  /// The read-only all-zero (N, N) view (qcdos.trace.no_link_counts(N)) that
  /// trace_attributes hands out for per-link counts nobody recorded.
  void set_zero_link_counts(py::object zeros) {
    py::array a = py::array::ensure(zeros);
    if (!a || a.ndim() != 2 || a.shape(0) != base_.N || a.shape(1) != base_.N)
      raise_config("link_losses", "expected an (N, N) array");
    zero_link_counts_ = zeros;
  }

 private:
  /// Largest network whose shared-mode setup is kept between runs.
  static constexpr std::int64_t kRunnerMaxAgents = 4096;
  struct RunnerKey {
    bool force_dynamic = false, simd_baseline = false;
    bool operator==(const RunnerKey& o) const { return force_dynamic == o.force_dynamic && simd_baseline == o.simd_baseline; }
  };
  CArray<double> A_, B_, C_, F_, K_, weights_, x0_;
  CArray<std::int64_t> indptr_, indices_;
  qcdos::host::SimProblem base_;
  bool keep_runner_ = true;
  std::mutex runner_mutex_;
  std::unique_ptr<qcdos::host::NetworkRunner<double>> runner_;
  RunnerKey runner_key_;
  py::object zero_link_counts_ = py::none();
  py::object last_record_o_;  ///< the record tuple last converted (null: none)
  qcdos::bindings::RecordFields last_record_;
};

py::dict simulate_network(py::object A_o, py::object B_o, py::object C_o, py::object F_o, py::object K_o, double gamma1,
                          double gamma2, double theta0, double sigma, long long R, py::object indptr_o,
                          py::object indices_o, py::object weights_o, py::object x0_o, long long steps,
                          py::object jammed_o, py::object intervals_o, double delta_t, const std::string& mode,
                          py::object drops_o, const std::string& packet_profile, py::object config_id_o,
                          bool wire_bytes, const std::string& dtype, bool force_dynamic, int threads,
                          py::object record_o) {
  const qcdos::bindings::RecordFields record = qcdos::bindings::record_fields(record_o);
  PreparedNetwork net(A_o, B_o, C_o, F_o, K_o, gamma1, gamma2, theta0, sigma, R, indptr_o, indices_o, weights_o, x0_o);
  return net.run_dict(steps, jammed_o, intervals_o, delta_t, mode, drops_o, packet_profile, config_id_o, wire_bytes,
                      dtype, force_dynamic, threads, record);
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
  py::class_<PreparedNetwork>(m, "PreparedNetwork",
                              "A scenario's arrays converted for the simulator once (qcdos.simulate keeps one per "
                              "Scenario); trace_attributes runs it.")
      .def(py::init<py::object, py::object, py::object, py::object, py::object, double, double, double, double,
                    long long, py::object, py::object, py::object, py::object>(),
           py::arg("A"), py::arg("B"), py::arg("C"), py::arg("F"), py::arg("K"), py::arg("gamma1"), py::arg("gamma2"),
           py::arg("theta0"), py::arg("sigma"), py::arg("R"), py::arg("indptr"), py::arg("indices"),
           py::arg("weights"), py::arg("x0"))
      .def("trace_attributes", &PreparedNetwork::trace_attributes, py::arg("steps"), py::arg("jammed"),
           py::arg("intervals"), py::arg("delta_t"), py::arg("mode"), py::arg("drops"), py::arg("packet_profile"),
           py::arg("config_id"), py::arg("wire"), py::arg("dtype"), py::arg("force_dynamic"), py::arg("threads"),
           py::arg("record"),
           "One run as the attributes of a qcdos.trace.Trace (qcdos.trace.trace_from_attributes; meta with dtype, "
           "wire, the resolution keys and packet_profile). Use qcdos.simulate.simulate().")
      .def("set_zero_link_counts", &PreparedNetwork::set_zero_link_counts, py::arg("zeros"),
           "The read-only (N, N) zero view trace_attributes returns for per-link counts not recorded "
           "(qcdos.trace.no_link_counts(N)).");
}
