// qcdos._core: the firmware classes (and the host simulator) for Python.
#include <pybind11/pybind11.h>

namespace py = pybind11;

void bind_quantizer(py::module_& m);
void bind_packet(py::module_& m);
void bind_agent(py::module_& m);
void bind_simulator(py::module_& m);
void bind_batch(py::module_& m);
void bind_dos_families(py::module_& m);

PYBIND11_MODULE(_core, m) {
  m.doc() = "qcdos compiled core: firmware classes and the network simulator";
  bind_quantizer(m);
  bind_packet(m);
  bind_agent(m);
  bind_simulator(m);
  bind_batch(m);
  bind_dos_families(m);
}
