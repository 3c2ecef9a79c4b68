# Host-only C++ (may allocate during setup): the network simulator and the DoS
# timeline. A static library so that the Python extension, benchmarks and C++
# tests share one build of the kernels.
# The simulator's sources (docs/architecture.md); the ThreadSanitizer test
# (cpp/tests) compiles the same list into itself.
set(QCDOS_SIMULATOR_SOURCES
  ${CMAKE_CURRENT_SOURCE_DIR}/dos_timeline.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/problem.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/faithful_mode.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/shared_mode.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/unquantized_mode.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/moments.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/recorder.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/simulator.cpp)
set(QCDOS_SIMULATOR_SOURCES ${QCDOS_SIMULATOR_SOURCES} PARENT_SCOPE)
add_library(qcdos_host STATIC
  ${QCDOS_SIMULATOR_SOURCES}
  batch.cpp
  summary.cpp
  dos_families.cpp)
target_include_directories(qcdos_host PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
find_package(Threads REQUIRED)  # std::thread: batch workers, threaded instant loops
target_link_libraries(qcdos_host PUBLIC qcdos::qcdos Threads::Threads)
# -ffp-contract=off: faithful and shared kernels, and the NumPy reference, must
# round identically (see the top-level CMakeLists.txt).
target_compile_options(qcdos_host PRIVATE ${QCDOS_FP_FLAGS})
set_target_properties(qcdos_host PROPERTIES POSITION_INDEPENDENT_CODE ON)
