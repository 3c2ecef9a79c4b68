// AgentModel / Agent / LinearPlant bindings, instantiated for run-time sizes
// (Eigen::Dynamic) and for the fixed sizes (n, w, v) = (1, 1, 1) and (2, 2, 1):
// the same template code, so tests can show both give identical results.
#include <pybind11/stl.h>

#include <limits>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "common.hpp"
#include "strict_args.hpp"
#include "qcdos/agent.hpp"
#include "qcdos/linear_plant.hpp"
#include "qcdos/state_coder.hpp"

namespace py = pybind11;
using namespace qcdos;
using qcdos::bindings::raise_config;
using qcdos::bindings::raise_error;
using qcdos::bindings::strict_integer;
using qcdos::bindings::strict_items;
using qcdos::bindings::strict_real;
// Every matrix argument: real entries only (complex, bool, text refused), then shape-checked.
inline Eigen::MatrixXd to_matrix(py::handle obj, const char* name, Eigen::Index rows, Eigen::Index cols) {
  return qcdos::bindings::real_matrix<double>(obj, name, rows, cols);
}
using qcdos::bindings::to_numpy;

namespace {

constexpr int kFixedMaxNeighbours = 16;

[[noreturn]] void raise_state(Status s, const std::string& what) {
  raise_error("AgentStateError", what + ": " + to_string(s), s);
}

void check_config_status(Status s) {
  if (s == Status::ok) return;
  switch (s) {
    case Status::invalid_argument: raise_config("model", "a parameter is outside its domain (gamma, theta0, sigma, R or C)");
    case Status::dimension_mismatch: raise_config("model", "matrix sizes do not agree");
    case Status::non_finite: raise_config("model", "a matrix contains NaN or Inf");
    default: raise_config("model", to_string(s));
  }
}

template <int N, int W, int V>
struct Family {
  using Model = AgentModel<double, N, W, V>;
  using AgentT = Agent<double, N, W, V, (N == Eigen::Dynamic ? kDynamic : kFixedMaxNeighbours)>;
  using Plant = LinearPlant<double, N, W, V>;

  // Python object holding the model; agents keep it alive (py::keep_alive).
  struct PyModel {
    Model model;
  };

  static Eigen::Index fixed_or(Eigen::Index fixed, Eigen::Index runtime) { return fixed == Eigen::Dynamic ? runtime : fixed; }

  static PyModel make_model(py::object A_o, py::object B_o, py::object C_o, py::object K_o, py::object F_o,
                            py::object gamma1_o, py::object gamma2_o, py::object theta0_o, py::object sigma_o,
                            py::object R_o) {
    const double gamma1 = strict_real(gamma1_o, "gamma1"), gamma2 = strict_real(gamma2_o, "gamma2");
    const double theta0 = strict_real(theta0_o, "theta0"), sigma = strict_real(sigma_o, "sigma");
    const long long R = strict_integer(R_o, "R", 1, kMaxQuantizerR,
                                       "expected an integer in [1, " + std::to_string(kMaxQuantizerR) + "]");
    auto A = to_matrix(A_o, "A", fixed_or(N, -1), fixed_or(N, -1));
    if (A.rows() != A.cols()) raise_config("A", "expected a square matrix, got " + bindings::shape_text(A.rows(), A.cols()));
    const Eigen::Index n = A.rows();
    auto B = to_matrix(B_o, "B", n, fixed_or(W, -1));
    auto C = to_matrix(C_o, "C", fixed_or(V, -1), n);
    const Eigen::Index w = B.cols(), v = C.rows();
    auto K = to_matrix(K_o, "K", w, n);
    ObserverKind kind = ObserverKind::luenberger;
    Eigen::MatrixXd F;
    if (F_o.is_none()) {
      kind = ObserverKind::measured_state;
      if (v != n || !C.isIdentity(0.0)) raise_config("C", "with F=None the state is measured, so C must be the identity");
      F = Eigen::MatrixXd::Zero(n, v);
    } else {
      F = to_matrix(F_o, "F", n, v);
    }
    if (!(gamma1 > 0 && gamma1 < 1)) raise_config("gamma1", "must satisfy 0 < gamma1 < 1");
    if (!(gamma2 > 0) || !std::isfinite(gamma2)) raise_config("gamma2", "must be finite and > 0");
    if (!(theta0 > 0) || !std::isfinite(theta0)) raise_config("theta0", "must be finite and > 0");
    if (!(sigma > 0) || !std::isfinite(sigma)) raise_config("sigma", "must be finite and > 0");
    if (R < 1 || R > kMaxQuantizerR) raise_config("R", "expected an integer in [1, " + std::to_string(kMaxQuantizerR) + "]");
    // The domains AgentModel::configure checks, named here (it answers only
    // invalid_argument): σ a normal double with (2R+1)σ finite, θ0 within θ's clamps.
    using Zoom = qcdos::ZoomParameter<double>;
    if (!(sigma >= std::numeric_limits<double>::min()) || !std::isfinite(double(2 * R + 1) * sigma))
      raise_config("sigma", "must be a normal double with (2R+1)*sigma finite");
    const double upper = Zoom::upper_clamp_for(static_cast<std::int32_t>(R), sigma);
    if (!(theta0 >= Zoom::min_theta() && theta0 <= upper)) {
      std::ostringstream why;
      why.precision(std::numeric_limits<double>::max_digits10);  // bounds that can be copied back exactly
      why << "must lie in [" << Zoom::min_theta() << ", " << upper << "] (theta's clamps for R = " << R
          << " and sigma = " << sigma << ")";
      raise_config("theta0", why.str());
    }
    PyModel pm;
    check_config_status(pm.model.configure(A, B, C, F, K, kind, gamma1, gamma2, theta0, sigma, static_cast<std::int32_t>(R)));
    return pm;
  }

  static void bind(py::module_& m, const std::string& suffix) {
    py::class_<PyModel>(m, ("AgentModel" + suffix).c_str(), "Shared configuration of the agents (matrices, gains, quantizer, zoom).")
        .def(py::init(&make_model), py::arg("A"), py::arg("B"), py::arg("C"), py::arg("K"), py::arg("F"), py::arg("gamma1"),
             py::arg("gamma2"), py::arg("theta0"), py::arg("sigma"), py::arg("R"))
        .def_property_readonly("n", [](const PyModel& p) { return p.model.state_size(); })
        .def_property_readonly("w", [](const PyModel& p) { return p.model.input_size(); })
        .def_property_readonly("v", [](const PyModel& p) { return p.model.output_size(); })
        .def_property_readonly("R", [](const PyModel& p) { return p.model.quantizer().R(); })
        .def_property_readonly("sigma", [](const PyModel& p) { return p.model.quantizer().sigma(); })
        .def_property_readonly("measured_state", [](const PyModel& p) { return p.model.observer_kind() == ObserverKind::measured_state; })
        .def_property_readonly_static("fixed_size", [](py::object) { return N != Eigen::Dynamic; });

    py::class_<AgentT>(m, ("Agent" + suffix).c_str(),
                       "One network node: observer, encoder, neighbour decoders, zoom scale and controller.")
        .def(py::init([](const PyModel& pm, py::object id_o, py::object neighbours_o, py::object weights_o,
                         const std::string& profile, py::object config_o) {
               PacketFormat format;
               if (profile == "full") format.profile = PacketProfile::full;
               else if (profile == "compact") format.profile = PacketProfile::compact;
               else raise_config("profile", "expected 'full' or 'compact', got '" + profile + "'");
               const bool compact = format.profile == PacketProfile::compact;
               const long long id_max = compact ? 255 : 0xFFFF;
               const std::string id_range = "expected an id in [0, " + std::to_string(id_max) + "]" + (compact ? " (compact profile)" : "");
               const long long id = strict_integer(id_o, "id", 0, id_max, id_range);
               format.config_id = static_cast<std::uint16_t>(strict_integer(
                   config_o, "config_id", 0, compact ? 15 : 65535,
                   compact ? "expected an integer in [0, 15] (compact profile)" : "expected an integer in [0, 65535]"));
               std::vector<std::uint16_t> ids;
               for (const py::object& j : strict_items(neighbours_o, "neighbours"))
                 ids.push_back(static_cast<std::uint16_t>(strict_integer(j, "neighbours", 0, id_max, "expected ids in [0, " + std::to_string(id_max) + "]")));
               std::vector<double> weights;
               for (const py::object& a : strict_items(weights_o, "weights")) weights.push_back(strict_real(a, "weights"));
               if (ids.size() != weights.size()) raise_config("weights", "expected one weight per neighbour");
               if (!packet_format_fits(format.profile, static_cast<std::size_t>(pm.model.state_size()), pm.model.quantizer().R()))
                 raise_config("profile", compact ? "the compact profile needs n <= 16 and R <= 32767"
                                                 : "the full profile needs n <= 255 and R <= 65535");
               AgentT a;
               const Status s = a.configure(&pm.model, static_cast<std::uint16_t>(id), ids.data(), weights.data(), ids.size(), format);
               if (s == Status::too_many_neighbours)
                 raise_config("neighbours", "more than " + std::to_string(kFixedMaxNeighbours) + " neighbours for a fixed-size agent");
               if (s != Status::ok) raise_config("neighbours", std::string("refused: ") + to_string(s) +
                                                                   " (weights must be > 0, ids distinct and not the agent's own)");
               return a;
             }),
             py::arg("model"), py::arg("id"), py::arg("neighbours"), py::arg("weights"), py::kw_only(),
             py::arg("profile") = "full", py::arg("config_id") = 0, py::keep_alive<1, 2>())
        .def("start", [](AgentT& a, py::object y0) {
               const Status s = a.start(to_matrix(y0, "y0", a.model().output_size(), 1).col(0));
               if (s != Status::ok) raise_state(s, "start");
             }, py::arg("y0"), "Instant 0: reset all state; y0 = y(0).")
        .def("measure", [](AgentT& a, py::object y) {
               const Status s = a.measure(to_matrix(y, "y", a.model().output_size(), 1).col(0));
               if (s != Status::ok) raise_state(s, "measure");
             }, py::arg("y"))
        .def("prepare", [](AgentT& a) {
               const Status s = a.prepare();
               if (is_error(s)) raise_state(s, "prepare");
               return std::string(to_string(s));
             }, "Advance observer and encoder to the next instant; returns 'ok' or 'quantizer_overflow'.")
        .def("packet", [](const AgentT& a) {
               if (a.phase() != AgentT::Phase::prepared) raise_state(Status::wrong_phase, "packet");
               std::vector<std::uint8_t> buf(a.packet_bytes());
               std::size_t written = 0;
               const Status s = a.write_packet(buf.data(), buf.size(), written);
               if (s != Status::ok) raise_state(s, "packet");
               return py::bytes(reinterpret_cast<const char*>(buf.data()), written);
             }, "Bytes of the packet prepared for the current instant.")
        .def_property_readonly("outgoing_indices", [](const AgentT& a) { return to_numpy(a.outgoing_indices()); })
        .def("receive", [](AgentT& a, py::bytes data) {
               const std::string raw = data;
               const Status s = a.receive_packet(reinterpret_cast<const std::uint8_t*>(raw.data()), raw.size());
               if (s == Status::wrong_phase || s == Status::not_configured) raise_state(s, "receive");
               if (is_error(s)) raise_error("PacketError", std::string("packet rejected: ") + to_string(s), s);
               return std::string(to_string(s));
             }, py::arg("data"),
             "Admit a neighbour's packet bytes. Returns 'ok' (z stored), 'slot_stale' (heard; the slot waits for a "
             "refresh) or 'packet_sync_mismatch' (heard; verification failed, the slot is now stale); raises "
             "PacketError naming the failed check for a refused packet.")
        .def("finish", [](AgentT& a) {
               typename AgentT::Input u;
               u.setZero(a.model().input_size());
               const Status s = a.finish(u);
               if (is_error(s)) raise_state(s, "finish");
               return std::make_pair(std::string(to_string(s)), to_numpy(u));
             }, "Close the instant: returns (outcome, u) with outcome 'ok', 'jammed' or 'partial_delivery'.")
        .def_property_readonly("id", &AgentT::id)
        .def_property_readonly("step", &AgentT::step)
        .def_property_readonly("theta", &AgentT::theta)
        .def_property_readonly("estimate", [](const AgentT& a) { return to_numpy(a.estimate()); })
        .def_property_readonly("own_decoded", [](const AgentT& a) { return to_numpy(a.own_decoded()); })
        .def_property_readonly("neighbour_ids", [](const AgentT& a) {
               std::vector<int> ids;
               for (std::size_t s = 0; s < a.neighbour_count(); ++s) ids.push_back(a.neighbour(s)->id);
               return ids;
             })
        .def("decoded", [](const AgentT& a, py::object id_o) {
               const long long id = strict_integer(id_o, "id", 0, 0xFFFF, "expected an id in [0, 65535]");
               for (std::size_t s = 0; s < a.neighbour_count(); ++s)
                 if (a.neighbour(s)->id == id) return to_numpy(a.neighbour(s)->decoder.value());
               raise_config("id", "not a neighbour of this agent");
             }, py::arg("id"), "This agent's decoded copy x~_j of neighbour j's state.")
        .def_property_readonly("zoom_guard_engaged", [](const AgentT& a) { return a.zoom().guard_engaged(); })
        .def_property_readonly("sync_byte", [](const AgentT& a) { return a.zoom().sync_byte(); })
        .def_property_readonly("overflowed", &AgentT::overflowed)
        .def_property_readonly("overflow_count", &AgentT::overflow_count)
        .def_property_readonly("partial_count", &AgentT::partial_count)
        .def_property_readonly("sync_mismatch_count", &AgentT::sync_mismatch_count)
        .def_property_readonly("rejected_count", &AgentT::rejected_count)
        .def_property_readonly("profile", [](const AgentT& a) {
               return std::string(a.format().profile == PacketProfile::full ? "full" : "compact");
             })
        .def_property_readonly("config_id", [](const AgentT& a) { return a.format().config_id; })
        .def_property_readonly("verification_window", &AgentT::verification_window)
        .def_property_readonly("epoch", &AgentT::epoch)
        .def_property_readonly("last_success", &AgentT::last_success)
        .def_property_readonly("refresh_due", &AgentT::refresh_due)
        .def_property_readonly("adopted", &AgentT::adopted)
        .def_property_readonly("not_live_count", &AgentT::not_live_count)
        .def_property_readonly("refresh_sent_count", &AgentT::refresh_sent_count)
        .def_property_readonly("refresh_received_count", &AgentT::refresh_received_count)
        .def_property_readonly("adoption_count", &AgentT::adoption_count)
        .def_property_readonly("slot_states", [](const AgentT& a) {
               std::vector<std::string> states;
               for (std::size_t s = 0; s < a.neighbour_count(); ++s) states.emplace_back(to_string(a.neighbour(s)->state));
               return states;
             }, "Each neighbour slot's state, in neighbour order: 'live', 'doubtful' or 'stale'.")
        .def_property_readonly("neighbour_thetas", [](const AgentT& a) {
               std::vector<double> thetas;
               for (std::size_t s = 0; s < a.neighbour_count(); ++s) thetas.push_back(a.neighbour(s)->theta);
               return thetas;
             }, "This agent's copies theta_j of its neighbours' scales, in neighbour order.")
        .def_property_readonly_static("fixed_size", [](py::object) { return N != Eigen::Dynamic; });

    py::class_<Plant>(m, ("LinearPlant" + suffix).c_str(), "x(k) = A x(k-1) + B u(k-1), y = C x.")
        .def(py::init([](py::object A_o, py::object B_o, py::object C_o, py::object x0_o) {
               auto A = to_matrix(A_o, "A", fixed_or(N, -1), fixed_or(N, -1));
               if (A.rows() != A.cols()) raise_config("A", "expected a square matrix");
               auto B = to_matrix(B_o, "B", A.rows(), fixed_or(W, -1));
               auto C = to_matrix(C_o, "C", fixed_or(V, -1), A.rows());
               auto x0 = to_matrix(x0_o, "x0", A.rows(), 1);
               Plant p;
               check_config_status(p.configure(A, B, C, x0.col(0)));
               return p;
             }),
             py::arg("A"), py::arg("B"), py::arg("C"), py::arg("x0"))
        .def("step", [](Plant& p, py::object u) {
               const Eigen::Index w = fixed_or(W, -1);
               auto U = to_matrix(u, "u", w, 1);
               p.step(U.col(0));
             }, py::arg("u"))
        .def_property_readonly("state", [](const Plant& p) { return to_numpy(p.state()); })
        .def_property_readonly("output", [](const Plant& p) { return to_numpy(p.output()); });
  }
};


// The parts of an agent (run-time sizes, double), for experiments and for
// tests that check each equation on its own.
struct PyObserver {
  using Fam = Family<Eigen::Dynamic, Eigen::Dynamic, Eigen::Dynamic>;
  Observer<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::Dynamic> observer;
  const Fam::Model* model = nullptr;  // kept alive by py::keep_alive
};

void bind_parts(py::module_& m) {
  using Decoder = StateDecoder<double, Eigen::Dynamic>;
  using Encoder = StateEncoder<double, Eigen::Dynamic>;
  using DynModel = PyObserver::Fam::PyModel;
  auto square = [](py::object A, Eigen::Index n) { return Eigen::MatrixXd(to_matrix(A, "A", n, n)); };
  auto indices = [](py::object z, Eigen::Index n) {
    // Integer values only (1.7 and True are refused, not truncated), within the int32 wire range.
    const auto idx = qcdos::bindings::to_integer_array(z, "z");
    if (idx.shape.size() != 1 || static_cast<Eigen::Index>(idx.values.size()) != n)
      raise_config("z", "expected " + std::to_string(n) + " integer indices");
    Eigen::Matrix<std::int32_t, Eigen::Dynamic, 1> out(n);
    for (Eigen::Index c = 0; c < n; ++c) {
      const long long v = idx.values[static_cast<std::size_t>(c)];
      if (v < -kMaxQuantizerR || v > kMaxQuantizerR)
        raise_config("z", "index " + std::to_string(v) + " is outside [-2^23 + 1, 2^23 - 1]");
      out(c) = static_cast<std::int32_t>(v);
    }
    return out;
  };
  auto sized = [](py::object n) {
    return static_cast<Eigen::Index>(strict_integer(n, "n", 1, 1 << 20, "expected a state size in [1, 2^20]"));
  };

  py::class_<Decoder>(m, "StateDecoder", "Decoder of one state stream: x~(k) = A x~(k-1) [+ theta(k-1) 2 sigma z(k)].")
      .def(py::init([sized](py::object n) {
             Decoder d;
             d.resize(sized(n));
             return d;
           }), py::arg("n"))
      .def("update", [square, indices](Decoder& d, py::object A, py::object step, py::object z) {
             const Eigen::Index n = d.value().size();
             d.update(square(A, n), strict_real(step, "step"), indices(z, n));
           }, py::arg("A"), py::arg("step"), py::arg("z"), "Successful instant; step = theta(k-1) * 2 sigma.")
      .def("predict", [square](Decoder& d, py::object A) { d.predict(square(A, d.value().size())); }, py::arg("A"),
           "Jammed instant: open-loop prediction.")
      .def_property_readonly("value", [](const Decoder& d) { return to_numpy(d.value()); });

  py::class_<Encoder>(m, "StateEncoder", "Encoder = decoder + quantization of (x^(k) - A x~(k-1)) / theta(k-1).")
      .def(py::init([sized](py::object n) {
             Encoder e;
             e.resize(sized(n));
             return e;
           }), py::arg("n"))
      .def("encode", [square](Encoder& e, py::object A, py::object xhat, py::object theta_prev_o,
                              const UniformQuantizer<double>& q) {
             const Eigen::Index n = e.value().size();
             const double theta_prev = strict_real(theta_prev_o, "theta_prev");
             if (!(theta_prev > 0) || !std::isfinite(theta_prev)) raise_config("theta_prev", "must be finite and > 0");
             const Eigen::VectorXd x = to_matrix(xhat, "xhat", n, 1).col(0);
             return e.encode(square(A, n), x, theta_prev, q);
           }, py::arg("A"), py::arg("xhat"), py::arg("theta_prev"), py::arg("quantizer"),
           "Compute z(k) into .indices; returns True on quantizer overflow.")
      .def("update", [square](Encoder& e, py::object A, py::object step) {
             e.update(square(A, e.value().size()), strict_real(step, "step"));
           },
           py::arg("A"), py::arg("step"), "Successful instant: advance the encoder's own decoder copy with z(k).")
      .def("predict", [square](Encoder& e, py::object A) { e.predict(square(A, e.value().size())); }, py::arg("A"))
      .def_property_readonly("indices", [](const Encoder& e) { return to_numpy(e.indices()); })
      .def_property_readonly("value", [](const Encoder& e) { return to_numpy(e.value()); });

  py::class_<PyObserver>(m, "Observer", "x^(k) = A x^(k-1) + B u(k-1) + F (y(k-1) - C x^(k-1)), or x^ = y when F=None.")
      .def(py::init([](const DynModel& pm) {
             PyObserver o;
             o.model = &pm.model;
             o.observer.resize(pm.model.state_size(), pm.model.output_size());
             return o;
           }), py::arg("model"), py::keep_alive<1, 2>(), "model: a run-time-size AgentModel (storage='dynamic').")
      .def("start", [](PyObserver& o, py::object y0) {
             o.observer.start(*o.model, to_matrix(y0, "y0", o.model->output_size(), 1).col(0));
           }, py::arg("y0"), "Instant 0: x^(0) = 0 (or y(0) for a measured state); remembers y(0).")
      .def("advance", [](PyObserver& o, py::object y, py::object u_prev) {
             const Eigen::VectorXd yv = to_matrix(y, "y", o.model->output_size(), 1).col(0);
             const Eigen::VectorXd uv = to_matrix(u_prev, "u_prev", o.model->input_size(), 1).col(0);
             o.observer.advance(*o.model, yv, uv);
           }, py::arg("y"), py::arg("u_prev"), "Instant k: y = y(k) just measured, u_prev = u(k-1).")
      .def_property_readonly("estimate", [](const PyObserver& o) { return to_numpy(o.observer.estimate()); });
}

}  // namespace

void bind_agent(py::module_& m) {
  Family<Eigen::Dynamic, Eigen::Dynamic, Eigen::Dynamic>::bind(m, "Dynamic");
  Family<1, 1, 1>::bind(m, "_1_1_1");
  Family<2, 2, 1>::bind(m, "_2_2_1");
  bind_parts(m);
  m.attr("FIXED_MAX_NEIGHBOURS") = kFixedMaxNeighbours;
}
