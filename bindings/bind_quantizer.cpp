// Quantizer and ZoomParameter bindings.
#include <cmath>
#include <optional>
#include <string>

#include <pybind11/stl.h>  // std::optional argument (upper)

#include "common.hpp"
#include "strict_args.hpp"
#include "qcdos/uniform_quantizer.hpp"
#include "qcdos/zoom_parameter.hpp"

namespace py = pybind11;
using namespace qcdos;
using qcdos::bindings::number_text;
using qcdos::bindings::raise_config;
using qcdos::bindings::strict_integer;
using qcdos::bindings::strict_real;
using qcdos::bindings::to_config_scalar;
using qcdos::bindings::to_scalar_saturating;

namespace {

std::string R_range_text() { return "expected an integer in [1, " + std::to_string(kMaxQuantizerR) + "]"; }

template <class Scalar>
UniformQuantizer<Scalar> make_quantizer(py::object R_obj, py::object sigma_obj) {
  const long long R = strict_integer(R_obj, "R", 1, kMaxQuantizerR, R_range_text());
  const double sigma = strict_real(sigma_obj, "sigma");
  if (!(sigma >= std::numeric_limits<double>::min()) || !std::isfinite(sigma))
    raise_config("sigma", "expected a finite normal value > 0 (not subnormal), got " + number_text(sigma));
  const Scalar s = to_config_scalar<Scalar>(sigma, "sigma");  // float: finite normal, else ConfigError
  UniformQuantizer<Scalar> q;
  if (q.configure(static_cast<std::int32_t>(R), s) != Status::ok)
    raise_config("sigma", "(2R+1)*sigma is not finite in this float type");
  return q;
}

/// chi as the working type: Python numbers and arrays go through double and
/// then to_scalar_saturating (float: |chi| > FLT_MAX becomes +-inf, never UB).
template <class Scalar>
Scalar chi_scalar(py::handle chi) {
  return to_scalar_saturating<Scalar>(strict_real(chi, "chi"));  // 10**400: ConfigError, not RuntimeError
}

/// Python floats and ints (not bools) take the scalar path and give a Python
/// int/bool; everything else goes through NumPy and must hold real numbers.
bool is_python_number(py::handle chi) {
  return PyFloat_Check(chi.ptr()) || (PyLong_Check(chi.ptr()) && !PyBool_Check(chi.ptr()));
}

template <class Scalar>
std::vector<Scalar> chi_values(py::handle chi, std::vector<py::ssize_t>& shape) {
  // None, "0.5", True, complex: refused (a forcecast would read them as NaN, 0.5, 1, the real part).
  qcdos::bindings::require_real_array(chi, "chi");
  auto arr = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(chi);
  if (!arr) {
    PyErr_Clear();
    raise_config("chi", "expected a float or an array of floats");
  }
  shape.assign(arr.shape(), arr.shape() + arr.ndim());
  std::vector<Scalar> out(static_cast<std::size_t>(arr.size()));
  for (py::ssize_t i = 0; i < arr.size(); ++i) out[static_cast<std::size_t>(i)] = to_scalar_saturating<Scalar>(arr.data()[i]);
  return out;
}

std::string range_text(std::int32_t R) {
  return "[-R, R] = [" + std::to_string(-static_cast<long long>(R)) + ", " + std::to_string(R) + "]";
}

template <class Scalar>
void bind_quantizer_type(py::module_& m, const char* name) {
  using Q = UniformQuantizer<Scalar>;
  py::class_<Q>(m, name, "The paper's uniform quantizer q_R with integer indices in [-R, R].")
      .def(py::init(&make_quantizer<Scalar>), py::arg("R"), py::arg("sigma"))
      .def_property_readonly("R", &Q::R)
      .def_property_readonly("sigma", &Q::sigma)
      .def_property_readonly("levels", &Q::levels, "2R + 1")
      .def_property_readonly("bits", &Q::bits, "ceil(log2(2R + 1)) bits per index")
      .def_property_readonly("range", &Q::range, "(2R + 1) * sigma: the unsaturated range")
      .def(
          "index",
          [](const Q& q, py::object chi) -> py::object {
            if (is_python_number(chi)) return py::int_(q.index(chi_scalar<Scalar>(chi)));
            std::vector<py::ssize_t> shape;
            const std::vector<Scalar> in = chi_values<Scalar>(chi, shape);
            py::array_t<std::int32_t> out(static_cast<py::ssize_t>(in.size()));
            auto o = out.mutable_unchecked<1>();
            for (std::size_t i = 0; i < in.size(); ++i) o(static_cast<py::ssize_t>(i)) = q.index(in[i]);
            return out.reshape(shape);
          },
          py::arg("chi"), "Index z of q_R(chi) (int for a scalar, int32 array for an array).")
      .def(
          "saturates",
          [](const Q& q, py::object chi) -> py::object {
            bool overflow = false;
            if (is_python_number(chi)) {
              q.index(chi_scalar<Scalar>(chi), overflow);
              return py::bool_(overflow);
            }
            std::vector<py::ssize_t> shape;
            const std::vector<Scalar> in = chi_values<Scalar>(chi, shape);
            py::array_t<bool> out(static_cast<py::ssize_t>(in.size()));
            auto o = out.mutable_unchecked<1>();
            for (std::size_t i = 0; i < in.size(); ++i) {
              q.index(in[i], overflow);
              o(static_cast<py::ssize_t>(i)) = overflow;
            }
            return out.reshape(shape);
          },
          py::arg("chi"), "True where |chi| > (2R+1) sigma or chi is NaN (overflow).")
      .def(
          "value",
          [](const Q& q, py::object z) -> py::object {
            if (py::isinstance<py::int_>(z) && !py::isinstance<py::bool_>(z)) {
              // Python int: any size; range-check before narrowing (2**40 must not
              // escape as a cast RuntimeError, 100 with R = 5 must not pass).
              int overflow = 0;
              const long long v = PyLong_AsLongLongAndOverflow(z.ptr(), &overflow);
              if (overflow != 0 || v < -q.R() || v > q.R())
                raise_config("z", "index " + std::string(py::str(z)) + " is outside " + range_text(q.R()));
              return py::float_(static_cast<double>(q.value(static_cast<std::int32_t>(v))));
            }
            // Arrays: integer values only (1.5 is refused, not truncated).
            const auto idx = qcdos::bindings::to_integer_array(z, "z");
            py::array_t<Scalar> out(static_cast<py::ssize_t>(idx.values.size()));
            auto o = out.template mutable_unchecked<1>();
            for (std::size_t i = 0; i < idx.values.size(); ++i) {
              const long long v = idx.values[i];
              if (v < -q.R() || v > q.R())
                raise_config("z", "index " + std::to_string(v) + " at position " + std::to_string(i) + " is outside " +
                                      range_text(q.R()));
              o(static_cast<py::ssize_t>(i)) = q.value(static_cast<std::int32_t>(v));
            }
            return out.reshape(idx.shape);
          },
          py::arg("z"), "q_R value 2 sigma z of an index (or array of indices).")
      .def("__repr__", [name](const Q& q) {
        return std::string(name) + "(R=" + std::to_string(q.R()) + ", sigma=" + std::to_string(q.sigma()) + ")";
      });
}

template <class Scalar>
void bind_zoom_type(py::module_& m, const char* name) {
  using Z = ZoomParameter<Scalar>;
  py::class_<Z>(m, name, "Zoom scale theta(k): gamma1 after success, gamma2 after a jammed instant, with guards.")
      .def(py::init([](py::object theta0_o, py::object gamma1_o, py::object gamma2_o, py::object upper_obj) {
             const double theta0 = strict_real(theta0_o, "theta0");
             const double gamma1 = strict_real(gamma1_o, "gamma1");
             const double gamma2 = strict_real(gamma2_o, "gamma2");
             const std::optional<double> upper_o =
                 upper_obj.is_none() ? std::nullopt : std::optional<double>(strict_real(upper_obj, "upper"));
             Z z;
             if (!(gamma1 > 0 && gamma1 < 1)) raise_config("gamma1", "must satisfy 0 < gamma1 < 1");
             if (!(gamma2 > 0) || !std::isfinite(gamma2)) raise_config("gamma2", "must be finite and > 0");
             // float: each must be a finite normal float32 (no UB cast, no silent 0/inf).
             const Scalar t0 = to_config_scalar<Scalar>(theta0, "theta0");
             const Scalar g1 = to_config_scalar<Scalar>(gamma1, "gamma1");
             const Scalar g2 = to_config_scalar<Scalar>(gamma2, "gamma2");
             if (Scalar(g1) >= Scalar(1)) raise_config("gamma1", "rounds to 1 in float32; must satisfy 0 < gamma1 < 1");
             Scalar upper = Z::max_theta();
             if (upper_o) {
               upper = to_config_scalar<Scalar>(*upper_o, "upper");
               if (!(upper >= Z::min_theta() && upper <= Z::max_theta()))
                 raise_config("upper", "must be within [min normal, 1/min normal]");
             }
             if (z.configure(t0, g1, g2, upper) != Status::ok)
               raise_config("theta0", "must be finite and within the guard range [min normal, upper]");
             return z;
           }),
           py::arg("theta0"), py::arg("gamma1"), py::arg("gamma2"), py::arg("upper") = py::none())
      .def_static("upper_clamp_for", [](py::object R_obj, py::object sigma_obj) {
             const long long R = strict_integer(R_obj, "R", 1, qcdos::kMaxQuantizerR, "must be in [1, 2^23 - 1]");
             const Scalar s = to_config_scalar<Scalar>(strict_real(sigma_obj, "sigma"), "sigma");
             return Z::upper_clamp_for(static_cast<std::int32_t>(R), s);
           }, py::arg("R"), py::arg("sigma"),
           "The upper clamp AgentModel gives theta: min(1/min normal, max / (2R+1) / (2 sigma)).")
      .def_property_readonly("upper_clamp", &Z::upper_clamp)
      .def("update", [](Z& z, py::object success_obj) {
             if (!qcdos::bindings::is_boolean(success_obj))
               raise_config("success", "expected True or False, got " + qcdos::bindings::repr_text(success_obj));
             const bool success = py::cast<bool>(success_obj);
             return z.update(success) == Status::zoom_guard;
           }, py::arg("success"),
           "Advance after an instant; returns True if a guard clamped theta.")
      .def("reset", &Z::reset)
      .def_property_readonly("theta", &Z::theta)
      .def_property_readonly("guard_engaged", &Z::guard_engaged)
      .def_property_readonly("successes", &Z::successes)
      .def_property_readonly("sync_byte", &Z::sync_byte)
      .def_property_readonly_static("min_theta", [](py::object) { return Z::min_theta(); })
      .def_property_readonly_static("max_theta", [](py::object) { return Z::max_theta(); });
}

}  // namespace

void bind_quantizer(py::module_& m) {
  bind_quantizer_type<double>(m, "Quantizer");
  bind_quantizer_type<float>(m, "QuantizerF32");
  bind_zoom_type<double>(m, "ZoomParameter");
  bind_zoom_type<float>(m, "ZoomParameterF32");
  m.def("index_bits", [](py::object R_obj) {
    const long long R = strict_integer(R_obj, "R", 1, kMaxQuantizerR, "must be an integer in [1, 2^23 - 1]");
    return index_bits(static_cast<std::int32_t>(R));
  }, py::arg("R"), "ceil(log2(2R + 1)) for R in [1, 2^23 - 1].");
  m.attr("MAX_R") = kMaxQuantizerR;
}
