# A parent project that vendors qcdos as a subdirectory (e.g. a git submodule).
cmake_minimum_required(VERSION 3.18)
project(qcdos_parent LANGUAGES CXX)
add_subdirectory(${QCDOS_SOURCE_DIR} qcdos)
add_executable(consumer ${CMAKE_CURRENT_SOURCE_DIR}/../consumer/main.cpp)
target_link_libraries(consumer PRIVATE qcdos::qcdos)
if(QCDOS_BUILD_TESTS)
  message(FATAL_ERROR "qcdos tests must default to OFF as a subproject")
endif()
# Only the firmware INTERFACE target: no host simulator, no fuzzers.
if(TARGET qcdos_host OR QCDOS_BUILD_HOST OR QCDOS_BUILD_FUZZERS)
  message(FATAL_ERROR "qcdos as a subproject must not build the host simulator (qcdos_host) or the fuzzers")
endif()
# The C API generator is available to the parent too (a size of its own, from C).
qcdos_add_c_api(TARGET parent_capi PREFIX parent_ SCALAR double STATES 1 INPUTS 1 OUTPUTS 1 MAX_NEIGHBOURS 2)
