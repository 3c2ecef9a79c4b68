// Helpers shared by the binding translation units: NumPy <-> Eigen conversion
// with shape checks that name the argument, and Status -> Python exceptions.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <Eigen/Core>
#include <string>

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
