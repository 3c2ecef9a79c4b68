// Binding of the DoS family generators (cpp/src/dos_families.cpp): each
// returns a (len(seeds), steps + 1) boolean array, one mask per seed, built
// with the GIL released. Argument validation with user-facing messages lives
// in python/qcdos/dos_families.py; the checks in C++ protect the buffers.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <string>

#include "common.hpp"
#include "qcdos_host/dos_families.hpp"

namespace py = pybind11;
using qcdos::bindings::raise_config;

namespace {

using Seeds = py::array_t<std::uint64_t, py::array::c_style | py::array::forcecast>;

template <class Fill>
py::array_t<bool> masks(std::int64_t steps, const Seeds& seeds, Fill fill) {
  if (steps < 0) raise_config("steps", "expected an integer >= 0");
  if (seeds.ndim() != 1) raise_config("seeds", "expected a 1-D array of seeds");
  const py::ssize_t count = seeds.shape(0);
  py::array_t<bool> out({count, static_cast<py::ssize_t>(steps + 1)});
  std::string error;
  {
    py::gil_scoped_release release;
    error = fill(seeds.data(), static_cast<std::int64_t>(count), out.mutable_data());
  }
  if (!error.empty()) raise_config("dos", error);
  return out;
}

}  // namespace

void bind_dos_families(py::module_& m) {
  m.def(
      "composition_masks",
      [](std::int64_t steps, std::int64_t jammed, std::int64_t bursts, const Seeds& seeds) {
        return masks(steps, seeds, [&](const std::uint64_t* s, std::int64_t n, bool* out) {
          return qcdos::host::composition_masks(steps, jammed, bursts, s, n, out);
        });
      },
      py::arg("steps"), py::arg("jammed"), py::arg("bursts"), py::arg("seeds"),
      "Masks with exactly `jammed` jammed instants in `bursts` runs, uniform; one per seed. "
      "Use qcdos.dos_families.");
  m.def(
      "periodic_masks",
      [](std::int64_t steps, std::int64_t period, std::int64_t on, std::int64_t phase, const Seeds& seeds) {
        return masks(steps, seeds, [&](const std::uint64_t* s, std::int64_t n, bool* out) {
          return qcdos::host::periodic_masks(steps, period, on, phase, s, n, out);
        });
      },
      py::arg("steps"), py::arg("period"), py::arg("on"), py::arg("phase"), py::arg("seeds"),
      "Periodic masks in instants (phase < 0: a random phase per seed). Use qcdos.dos_families.");
  m.def(
      "budget_masks",
      [](std::int64_t steps, double eta, double tau_D, double kappa, double T, double delta_t, double p_start,
         double p_continue, const Seeds& seeds) {
        qcdos::host::DosBudget b;
        b.eta = eta;
        b.tau_D = tau_D;
        b.kappa = kappa;
        b.T = T;
        b.delta_t = delta_t;
        b.p_start = p_start;
        b.p_continue = p_continue;
        return masks(steps, seeds, [&](const std::uint64_t* s, std::int64_t n, bool* out) {
          return qcdos::host::budget_masks(steps, b, s, n, out);
        });
      },
      py::arg("steps"), py::arg("eta"), py::arg("tau_D"), py::arg("kappa"), py::arg("T"), py::arg("delta_t"),
      py::arg("p_start"), py::arg("p_continue"), py::arg("seeds"),
      "Random masks within the (eta, tau_D, kappa, T) budgets of Assumptions 1 and 2. Use qcdos.dos_families.");
}
