find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)

pybind11_add_module(_core MODULE
  module.cpp
  bind_quantizer.cpp
  bind_packet.cpp
  bind_agent.cpp
  bind_simulator.cpp
  bind_batch.cpp
  bind_dos_families.cpp)
target_link_libraries(_core PRIVATE qcdos::qcdos)
if(TARGET qcdos_host)
  target_link_libraries(_core PRIVATE qcdos_host)
endif()
target_compile_options(_core PRIVATE ${QCDOS_FP_FLAGS})
# Eigen's asserts would abort the interpreter; shapes are validated before
# Eigen sees them, so release builds keep NDEBUG (scikit-build-core's default).
install(TARGETS _core LIBRARY DESTINATION qcdos)
