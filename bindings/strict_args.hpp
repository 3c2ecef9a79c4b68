// Strict conversion of Python arguments for the Quantizer, Agent and packet
// bindings. pybind11's default casters take True as 1 (bool is an int
// subclass), drop the imaginary part of complex arrays under forcecast, and
// answer an int beyond 64 bits with a RuntimeError; at this boundary every such
// value is a ConfigError naming the argument instead. NumPy integer and float
// scalars are accepted wherever Python ints and floats are.
#pragma once

#include <Python.h>

#include <string>
#include <vector>

#include "common.hpp"

namespace qcdos::bindings {

inline std::string repr_text(py::handle obj) {
  std::string text = py::repr(obj);
  if (text.size() > 80) text = text.substr(0, 77) + "...";
  return text;
}

/// True for Python bools and NumPy bools (numpy.bool_ is not an int subclass).
inline bool is_boolean(py::handle obj) {
  if (PyBool_Check(obj.ptr())) return true;
  static const py::handle numpy_bool = py::object(py::module_::import("numpy").attr("bool_")).release();
  return py::isinstance(obj, numpy_bool);
}

/// True for Python complex numbers and NumPy complex scalars.
inline bool is_complex(py::handle obj) {
  if (PyComplex_Check(obj.ptr())) return true;
  static const py::handle numpy_complex = py::object(py::module_::import("numpy").attr("complexfloating")).release();
  return py::isinstance(obj, numpy_complex);
}

/// An integer argument in [lo, hi]: a Python int or a NumPy integer (anything
/// with __index__ that is not a bool). Floats (even 5.0), bools, strings, None
/// and ints outside [lo, hi] (of any size) raise ConfigError(field, expected + got).
inline long long strict_integer(py::handle obj, const char* field, long long lo, long long hi,
                                const std::string& expected) {
  if (obj.is_none() || is_boolean(obj) || !PyIndex_Check(obj.ptr()))
    raise_config(field, expected + ", got " + repr_text(obj));
  PyObject* index = PyNumber_Index(obj.ptr());
  if (index == nullptr) {
    PyErr_Clear();
    raise_config(field, expected + ", got " + repr_text(obj));
  }
  int overflow = 0;
  const long long v = PyLong_AsLongLongAndOverflow(index, &overflow);
  Py_DECREF(index);
  if (overflow != 0 || (v == -1 && PyErr_Occurred()) || v < lo || v > hi) {
    PyErr_Clear();
    raise_config(field, expected + ", got " + repr_text(obj));
  }
  return v;
}

/// A real scalar argument as double: a Python float or int, or a NumPy float
/// or integer scalar. Bools, complex numbers, strings, None, other objects and
/// ints beyond the double range raise ConfigError(field). The value itself
/// (NaN, sign, range) is the caller's to check.
inline double strict_real(py::handle obj, const char* field) {
  if (obj.is_none() || is_boolean(obj) || is_complex(obj) || PyUnicode_Check(obj.ptr()) || PyBytes_Check(obj.ptr()))
    raise_config(field, "expected a real number, got " + repr_text(obj));
  if (PyFloat_Check(obj.ptr())) return PyFloat_AsDouble(obj.ptr());
  static const py::handle numbers_real = py::object(py::module_::import("numbers").attr("Real")).release();
  if (!PyLong_Check(obj.ptr()) && !py::isinstance(obj, numbers_real))
    raise_config(field, "expected a real number, got " + repr_text(obj));
  const double v = PyLong_Check(obj.ptr()) ? PyLong_AsDouble(obj.ptr()) : PyFloat_AsDouble(obj.ptr());
  if (v == -1.0 && PyErr_Occurred()) {
    PyErr_Clear();
    raise_config(field, "expected a real number within the double range, got " + repr_text(obj));
  }
  return v;
}

/// Refuses arrays (or array-likes) whose entries are not integers or floats:
/// bool, complex (a cast would drop the imaginary part), strings, objects
/// (None, ragged rows, ints beyond 64 bits). Call before to_matrix / forcecast.
inline void require_real_array(py::handle obj, const char* field) {
  if (obj.is_none() || is_boolean(obj) || PyUnicode_Check(obj.ptr()) || PyBytes_Check(obj.ptr()))
    raise_config(field, "expected a real array, got " + repr_text(obj));
  py::array arr;
  try {
    arr = py::module_::import("numpy").attr("asarray")(obj);
  } catch (py::error_already_set&) {
    raise_config(field, "expected a real array, got " + repr_text(obj));
  }
  const char kind = arr.dtype().kind();
  if (kind != 'i' && kind != 'u' && kind != 'f') {
    const std::string what = kind == 'b' ? "booleans" : kind == 'c' ? "complex numbers" : kind == 'O' ? "objects"
                             : (kind == 'U' || kind == 'S') ? "strings" : "dtype " + std::string(py::str(arr.dtype()));
    raise_config(field, "expected a real array, got " + what);
  }
}

/// to_matrix after require_real_array: the shape-checked dense matrix of a real array.
template <class Scalar = double>
Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> real_matrix(py::handle obj, const char* name, Eigen::Index rows,
                                                                  Eigen::Index cols) {
  require_real_array(obj, name);
  return to_matrix<Scalar>(obj, name, rows, cols);
}

/// A sequence argument (list, tuple, 1-D array) as a list of its items; strings,
/// bytes, None and non-iterables raise ConfigError(field).
inline std::vector<py::object> strict_items(py::handle obj, const char* field) {
  if (obj.is_none() || PyUnicode_Check(obj.ptr()) || PyBytes_Check(obj.ptr()) || !py::isinstance<py::iterable>(obj))
    raise_config(field, "expected a sequence, got " + repr_text(obj));
  std::vector<py::object> items;
  for (py::handle item : obj) items.push_back(py::reinterpret_borrow<py::object>(item));
  return items;
}

/// A bytes-like packet argument (bytes, bytearray, memoryview) as a string of raw bytes.
inline std::string strict_bytes(py::handle obj, const char* field) {
  if (PyBytes_Check(obj.ptr())) return py::reinterpret_borrow<py::bytes>(obj);
  if (PyByteArray_Check(obj.ptr()) || PyMemoryView_Check(obj.ptr())) {
    PyObject* raw = PyBytes_FromObject(obj.ptr());
    if (raw != nullptr) {
      std::string out(PyBytes_AS_STRING(raw), static_cast<std::size_t>(PyBytes_GET_SIZE(raw)));
      Py_DECREF(raw);
      return out;
    }
    PyErr_Clear();
  }
  raise_config(field, "expected bytes, got " + repr_text(obj));
}

}  // namespace qcdos::bindings
