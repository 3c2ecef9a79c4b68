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
# C++ vs. NumPy) need contraction of a*b+c into FMA switched off.
set(QCDOS_FP_FLAGS "$<$<CXX_COMPILER_ID:GNU,Clang,AppleClang>:-ffp-contract=off>")

# ---- host-only C++ (simulator, DoS timeline) ----------------------------------
add_subdirectory(cpp/src)

if(QCDOS_BUILD_PYTHON)
  add_subdirectory(bindings)
endif()

if(QCDOS_BUILD_TESTS)
  enable_testing()
  add_subdirectory(cpp/tests)
endif()

# ---- install + export so that find_package(qcdos) works -----------------------
if(QCDOS_INSTALL AND NOT SKBUILD)
  include(GNUInstallDirs)
  include(CMakePackageConfigHelpers)
  install(TARGETS qcdos EXPORT qcdosTargets)
  install(DIRECTORY cpp/include/qcdos DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(EXPORT qcdosTargets NAMESPACE qcdos:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/qcdos)
  configure_package_config_file(cmake/qcdosConfig.cmake.in
    ${PROJECT_BINARY_DIR}/qcdosConfig.cmake
    INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/qcdos)
  write_basic_package_version_file(${PROJECT_BINARY_DIR}/qcdosConfigVersion.cmake
    COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
  install(FILES ${PROJECT_BINARY_DIR}/qcdosConfig.cmake ${PROJECT_BINARY_DIR}/qcdosConfigVersion.cmake
    DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/qcdos)
endif()
