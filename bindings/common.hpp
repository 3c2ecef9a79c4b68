// Helpers shared by the binding translation units: NumPy <-> Eigen conversion
// with shape checks that name the argument, and Status -> Python exceptions.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include "qcdos/status.hpp"

namespace qcdos::bindings {

namespace py = pybind11;

/// Raises `qcdos.errors.<cls>(message, status)` (ValueError subclasses).
[[noreturn]] inline void raise_error(const char* cls, const std::string& message, Status status) {
  py::object type = py::module_::import("qcdos.errors").attr(cls);
  py::object exc = type(message, to_string(status));
  PyErr_SetObject(type.ptr(), exc.ptr());
  throw py::error_already_set();
}

[[noreturn]] inline void raise_config(const char* field, const std::string& message) {
  py::object type = py::module_::import("qcdos.errors").attr("ConfigError");
  py::object exc = type(field, message);
  PyErr_SetObject(type.ptr(), exc.ptr());
  throw py::error_already_set();
}

/// Shortest round-trip text of a double (Python's repr), for error messages.
inline std::string number_text(double v) { return std::string(py::repr(py::float_(v))); }

/// A data value (chi) as float without undefined behaviour: `static_cast<float>`
/// of a double outside float's range is UB in C++, so magnitudes above FLT_MAX
/// saturate to +-inf (the quantizer then saturates to +-R and flags overflow,
/// which is what float firmware holding an overflowed value would see). NaN
/// stays NaN; everything else is rounded to nearest as usual.
inline float to_float_saturating(double v) noexcept {
  constexpr double kMax = static_cast<double>(std::numeric_limits<float>::max());
  if (std::isnan(v)) return std::numeric_limits<float>::quiet_NaN();
  if (v > kMax) return std::numeric_limits<float>::infinity();
  if (v < -kMax) return -std::numeric_limits<float>::infinity();
  return static_cast<float>(v);
}

/// A data value in the working type: identity for double, saturating for float.
template <class Scalar>
Scalar to_scalar_saturating(double v) noexcept {
  if constexpr (std::is_same_v<Scalar, float>)
    return to_float_saturating(v);
  else
    return static_cast<Scalar>(v);
}

/// A configuration value (sigma, theta0, gamma) in the working type. For float
/// it must be a finite normal float (FLT_MIN <= |v| <= FLT_MAX, or 0), else
/// ConfigError(field); a silent conversion to inf, a subnormal or 0 would be a
/// different configuration from the one asked for. Identity for double.
template <class Scalar>
Scalar to_config_scalar(double v, const char* field) {
  if constexpr (std::is_same_v<Scalar, float>) {
    const double a = std::fabs(v);
    if (!std::isfinite(v) || a > static_cast<double>(std::numeric_limits<float>::max()) ||
        (a != 0.0 && a < static_cast<double>(std::numeric_limits<float>::min())))
      raise_config(field, "expected a value representable as a finite normal float32 (magnitude in [" +
                              number_text(std::numeric_limits<float>::min()) + ", " +
                              number_text(std::numeric_limits<float>::max()) + "]), got " + number_text(v));
    return static_cast<float>(v);
  } else {
    return static_cast<Scalar>(v);
  }
}

/// Integer values of an index argument, flattened (C order), with its shape.
struct IntegerArray {
  std::vector<long long> values;
  std::vector<py::ssize_t> shape;
};

/// Converts `obj` (int, sequence or array) to integers without truncation:
/// integer dtypes are taken as they are; float entries must be finite and
/// integral (1.0 is accepted, 1.7 is not); bools, complex, strings and objects
/// (e.g. Python ints beyond int64) raise ConfigError(field). Range checks
/// against [-R, R] are the caller's.
inline IntegerArray to_integer_array(py::handle obj, const char* field) {
  if (py::isinstance<py::bool_>(obj))
    raise_config(field, "expected integers, got a bool");
  py::array arr;
  try {
    arr = py::module_::import("numpy").attr("asarray")(obj);
  } catch (py::error_already_set&) {
    raise_config(field, "expected an integer or an array of integers");
  }
  IntegerArray out;
  out.shape.assign(arr.shape(), arr.shape() + arr.ndim());
  const py::ssize_t size = arr.size();
  out.values.resize(static_cast<std::size_t>(size));
  const char kind = arr.dtype().kind();
  if (kind == 'i') {
    auto a = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(arr);
    for (py::ssize_t i = 0; i < size; ++i) out.values[static_cast<std::size_t>(i)] = a.data()[i];
  } else if (kind == 'u') {
    auto a = py::array_t<std::uint64_t, py::array::c_style | py::array::forcecast>::ensure(arr);
    for (py::ssize_t i = 0; i < size; ++i) {
      const std::uint64_t v = a.data()[i];
      if (v > static_cast<std::uint64_t>(std::numeric_limits<long long>::max()))
        raise_config(field, "value " + std::to_string(v) + " at position " + std::to_string(i) +
                                " is outside the int64 range");
      out.values[static_cast<std::size_t>(i)] = static_cast<long long>(v);
    }
  } else if (kind == 'f') {
    auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(arr);
    for (py::ssize_t i = 0; i < size; ++i) {
      const double v = a.data()[i];
      // [-2^63, 2^63): the doubles that convert to long long without UB.
      if (!std::isfinite(v) || std::floor(v) != v || v < -9223372036854775808.0 || v >= 9223372036854775808.0)
        raise_config(field, "expected integer values, got " + number_text(v) + " at position " + std::to_string(i) +
                                " (non-integer indices are refused, not truncated)");
      out.values[static_cast<std::size_t>(i)] = static_cast<long long>(v);
    }
  } else if (kind == 'b') {
    raise_config(field, "expected integers, got a bool array");
  } else {
    raise_config(field, "expected integers in the int64 range, got an array of dtype " +
                            std::string(py::str(arr.dtype())));
  }
  return out;
}

inline std::string shape_text(Eigen::Index rows, Eigen::Index cols) {
  auto dim = [](Eigen::Index d) { return d < 0 ? std::string("any") : std::to_string(d); };
  return "(" + dim(rows) + ", " + dim(cols) + ")";
}

/// Converts `obj` to a dense double matrix of the expected shape (-1 = any).
/// Scalars are 1x1; 1-D arrays are columns when cols == 1 (or rows when rows == 1).
template <class Scalar = double>
Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> to_matrix(py::handle obj, const char* name, Eigen::Index rows,
                                                                 Eigen::Index cols) {
  py::array_t<Scalar, py::array::c_style | py::array::forcecast> arr;
  try {
    arr = py::array_t<Scalar, py::array::c_style | py::array::forcecast>::ensure(obj);
  } catch (py::error_already_set&) {
    arr = py::array_t<Scalar, py::array::c_style | py::array::forcecast>();
  }
  if (!arr) {
    PyErr_Clear();
    raise_config(name, "expected a real array with shape " + shape_text(rows, cols));
  }
  Eigen::Index r = 0, c = 0;
  if (arr.ndim() == 0) {
    r = c = 1;
  } else if (arr.ndim() == 1) {
    if (cols == 1 || (cols < 0 && rows != 1)) {
      r = arr.shape(0);
      c = 1;
    } else {
      r = 1;
      c = arr.shape(0);
    }
  } else if (arr.ndim() == 2) {
    r = arr.shape(0);
    c = arr.shape(1);
  } else {
    raise_config(name, "expected shape " + shape_text(rows, cols) + ", got an array with " +
                           std::to_string(arr.ndim()) + " dimensions");
  }
  if ((rows >= 0 && r != rows) || (cols >= 0 && c != cols))
    raise_config(name, "expected shape " + shape_text(rows, cols) + ", got " + shape_text(r, c));
  Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> out(r, c);
  const Scalar* data = arr.data();
  for (Eigen::Index i = 0; i < r; ++i)
    for (Eigen::Index j = 0; j < c; ++j) out(i, j) = data[i * c + j];
  if (!out.allFinite()) raise_config(name, "contains NaN or Inf");
  return out;
}

/// Copies an Eigen vector into a new 1-D NumPy array.
template <class Derived>
py::array_t<typename Derived::Scalar> to_numpy(const Eigen::MatrixBase<Derived>& v) {
  py::array_t<typename Derived::Scalar> out(static_cast<py::ssize_t>(v.size()));
  auto* p = out.mutable_data();
  for (Eigen::Index i = 0; i < v.size(); ++i) p[i] = v(i);
  return out;
}

}  // namespace qcdos::bindings
