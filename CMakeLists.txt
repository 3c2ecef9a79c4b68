cmake_minimum_required(VERSION 3.18)

# scikit-build-core passes the project name; plain CMake users get "qcdos".
if(DEFINED SKBUILD_PROJECT_NAME)
  set(_qcdos_project_name ${SKBUILD_PROJECT_NAME})
else()
  set(_qcdos_project_name qcdos)
endif()
project(${_qcdos_project_name} VERSION 0.1.0 LANGUAGES CXX)

string(COMPARE EQUAL "${CMAKE_SOURCE_DIR}" "${PROJECT_SOURCE_DIR}" QCDOS_IS_TOP_LEVEL)
if(QCDOS_IS_TOP_LEVEL AND NOT SKBUILD)
  set(_qcdos_tests_default ON)
else()
  set(_qcdos_tests_default OFF)
endif()
option(QCDOS_BUILD_TESTS "Build the C++ tests (CTest)" ${_qcdos_tests_default})
option(QCDOS_BUILD_PYTHON "Build the Python extension qcdos._core" ${SKBUILD})
option(QCDOS_SANITIZE "Build C++ tests with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(QCDOS_INSTALL "Install headers and the CMake package" ${QCDOS_IS_TOP_LEVEL})
# As a subproject (add_subdirectory) only the firmware INTERFACE target is made.
option(QCDOS_BUILD_HOST "Build the host simulator library qcdos_host (cpp/src)" ${QCDOS_IS_TOP_LEVEL})
option(QCDOS_BUILD_FUZZERS "Build the libFuzzer targets of cpp/fuzz (Clang only)" OFF)

list(APPEND CMAKE_MODULE_PATH ${PROJECT_SOURCE_DIR}/cmake)
include(QcdosFindEigen)

# ---- the firmware: header-only INTERFACE target -------------------------------
add_library(qcdos INTERFACE)
add_library(qcdos::qcdos ALIAS qcdos)
target_include_directories(qcdos INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/cpp/include>
  $<INSTALL_INTERFACE:include>)
target_compile_features(qcdos INTERFACE cxx_std_17)
target_link_libraries(qcdos INTERFACE Eigen3::Eigen)

# Bit-identical float results across builds (firmware vs. host golden vectors,
# C++ vs. NumPy) need contraction of a*b+c into FMA switched off. GCC's default
# is -ffp-contract=fast, so the exported target carries it to every consumer
# (INTERFACE), C and C++ translation units alike.
set(QCDOS_FP_FLAGS "$<$<CXX_COMPILER_ID:GNU,Clang,AppleClang>:-ffp-contract=off>")
target_compile_options(qcdos INTERFACE
  "$<$<COMPILE_LANG_AND_ID:CXX,GNU,Clang,AppleClang>:-ffp-contract=off>"
  "$<$<COMPILE_LANG_AND_ID:C,GNU,Clang,AppleClang>:-ffp-contract=off>")

# qcdos_add_c_api(): C APIs for other agent sizes (installed with the package).
include(QcdosCApi)
# The default C API, qcdos::Agent<float, 2, 2, 1, 4> (what examples/firmware uses).
set(QCDOS_DEFAULT_CAPI_ARGS PREFIX qcdos_ SCALAR float STATES 2 INPUTS 2 OUTPUTS 1 MAX_NEIGHBOURS 4
    HEADER_NAME qcdos_agent_c.h MODEL_STORAGE_BYTES 128 AGENT_STORAGE_BYTES 416)
qcdos_generate_c_api(${QCDOS_DEFAULT_CAPI_ARGS} OUTPUT_DIR ${PROJECT_BINARY_DIR}/capi
  HEADER_VAR QCDOS_DEFAULT_CAPI_HEADER SOURCE_VAR QCDOS_DEFAULT_CAPI_SOURCE)

# ---- host-only C++ (simulator, DoS timeline) ----------------------------------
if(QCDOS_BUILD_HOST OR QCDOS_BUILD_PYTHON)
  add_subdirectory(cpp/src)
endif()

if(QCDOS_BUILD_PYTHON)
  add_subdirectory(bindings)
endif()

if(QCDOS_BUILD_TESTS)
  enable_testing()
  add_subdirectory(cpp/tests)
endif()

# Fuzz targets: with QCDOS_BUILD_FUZZERS (Clang) real libFuzzer binaries; with
# the tests alone, replay programs that run the seed corpus and regressions.
if(QCDOS_BUILD_FUZZERS OR QCDOS_BUILD_TESTS)
  add_subdirectory(cpp/fuzz)
endif()

# ---- install + export so that find_package(qcdos) works -----------------------
if(QCDOS_INSTALL AND NOT SKBUILD)
  include(GNUInstallDirs)
  include(CMakePackageConfigHelpers)
  install(TARGETS qcdos EXPORT qcdosTargets)
  install(DIRECTORY cpp/include/qcdos DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  # The default C API: its header, and its source for builds without CMake.
  install(FILES ${QCDOS_DEFAULT_CAPI_HEADER} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/qcdos/capi)
  install(FILES ${QCDOS_DEFAULT_CAPI_SOURCE} DESTINATION ${CMAKE_INSTALL_DATADIR}/qcdos/capi)
  # qcdos_add_c_api() and its templates, included by qcdosConfig.cmake.
  install(FILES cmake/QcdosCApi.cmake cpp/capi/qcdos_c_api.h.in cpp/capi/qcdos_c_api.cpp.in
          DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/qcdos)
  install(EXPORT qcdosTargets NAMESPACE qcdos:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/qcdos)
  configure_package_config_file(cmake/qcdosConfig.cmake.in
    ${PROJECT_BINARY_DIR}/qcdosConfig.cmake
    INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/qcdos)
  write_basic_package_version_file(${PROJECT_BINARY_DIR}/qcdosConfigVersion.cmake
    COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
  install(FILES ${PROJECT_BINARY_DIR}/qcdosConfig.cmake ${PROJECT_BINARY_DIR}/qcdosConfigVersion.cmake
    DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/qcdos)
endif()
