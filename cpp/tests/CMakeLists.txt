# C++ tests (CTest). With -DQCDOS_SANITIZE=ON every test program is built with
# AddressSanitizer + UndefinedBehaviorSanitizer (and aborts on the first report).
# qcdos::Status is [[nodiscard]]: with -Werror a dropped status fails the build.
set(QCDOS_TEST_FLAGS -Wall -Wextra -Werror ${QCDOS_FP_FLAGS})
if(QCDOS_SANITIZE)
  set(QCDOS_SAN_FLAGS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
endif()

function(qcdos_add_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE qcdos::qcdos)
  target_compile_options(${name} PRIVATE ${QCDOS_TEST_FLAGS} ${QCDOS_SAN_FLAGS})
  target_link_options(${name} PRIVATE ${QCDOS_SAN_FLAGS})
  add_test(NAME ${name} COMMAND ${name})
endfunction()

qcdos_add_test(test_quantizer test_quantizer.cpp)
qcdos_add_test(test_packet test_packet.cpp)
qcdos_add_test(test_packet_fuzz test_packet_fuzz.cpp)  # malformed radio input against a second parser
qcdos_add_test(test_agent test_agent.cpp)
qcdos_add_test(test_agent_receive_all test_agent_receive_all.cpp)  # receive_all = receive_from_slot per slot
if(TARGET qcdos_host)
  # Limits found in review: θ's upper clamp, index_bits/packet_size ranges, run_batch argument checks.
  qcdos_add_test(test_limits test_limits.cpp)
  target_link_libraries(test_limits PRIVATE qcdos_host)
  qcdos_add_test(test_dos_families test_dos_families.cpp)  # DoS family mask generators
  target_link_libraries(test_dos_families PRIVATE qcdos_host)
endif()

# benchmarks/faithful_floor.cpp measures a hand-written faithful loop; it exits
# with 1 unless its trace equals run_network's faithful trace bit for bit. Run
# here (small sizes) so that the benchmark cannot drift from the simulator
# unnoticed. Needs SSE2 (valgrind's header is optional: without it the run is
# uninstrumented).
if(TARGET qcdos_host AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  qcdos_add_test(faithful_floor ${PROJECT_SOURCE_DIR}/benchmarks/faithful_floor.cpp)
  target_include_directories(faithful_floor PRIVATE ${PROJECT_SOURCE_DIR}/benchmarks)
  target_link_libraries(faithful_floor PRIVATE qcdos_host)
  add_test(NAME faithful_floor_odd COMMAND faithful_floor 37 41)
endif()

# The default C API from C (uninitialised and garbage storage, init, refused
# and kept configurations, one instant).
enable_language(C)
add_executable(test_capi test_capi.c ${QCDOS_DEFAULT_CAPI_SOURCE})
target_include_directories(test_capi PRIVATE ${PROJECT_BINARY_DIR}/capi)
target_link_libraries(test_capi PRIVATE qcdos::qcdos)
set_source_files_properties(test_capi.c PROPERTIES COMPILE_OPTIONS "-std=c11")
target_compile_options(test_capi PRIVATE ${QCDOS_TEST_FLAGS} ${QCDOS_SAN_FLAGS})
target_link_options(test_capi PRIVATE ${QCDOS_SAN_FLAGS})
add_test(NAME test_capi COMMAND test_capi)

# run_network's instant loop allocates nothing (counting operator new, 10 vs 30 instants).
if(TARGET qcdos_host)
  qcdos_add_test(test_sim_no_heap test_sim_no_heap.cpp)
  target_include_directories(test_sim_no_heap PRIVATE ${PROJECT_SOURCE_DIR}/benchmarks)
  target_link_libraries(test_sim_no_heap PRIVATE qcdos_host)
endif()

# The no-heap proof: a counting global operator new (which takes precedence
# over the sanitizer's own) plus Eigen's run-time malloc check.
qcdos_add_test(test_no_heap test_no_heap.cpp)

# The firmware translation unit: the headers must compile under the strictest
# embedded flags, for float and for double.
foreach(scalar float double)
  add_executable(firmware_tu_${scalar} firmware_tu.cpp)
  target_link_libraries(firmware_tu_${scalar} PRIVATE qcdos::qcdos)
  target_compile_definitions(firmware_tu_${scalar} PRIVATE QCDOS_TU_SCALAR=${scalar} EIGEN_NO_MALLOC)
  target_compile_options(firmware_tu_${scalar} PRIVATE -std=c++17 -O2 -fno-exceptions -fno-rtti -Wall -Wextra -Werror
                         ${QCDOS_FP_FLAGS})
  add_test(NAME firmware_tu_${scalar} COMMAND firmware_tu_${scalar})
endforeach()

# find_package(qcdos) from a separate CMake project against an install prefix:
# a C++ program, a C API of another size generated there and used from C, and
# the golden-vector generator of examples/firmware built with GCC's default
# flags (plus FMA hardware where the host has it), whose packets must be
# byte-identical to the reference build's (the exported target carries
# -ffp-contract=off).
get_target_property(_qcdos_eigen_includes Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
add_test(NAME consumer_find_package
  COMMAND ${CMAKE_COMMAND}
    -DQCDOS_BUILD_DIR=${PROJECT_BINARY_DIR}
    -DQCDOS_SOURCE_DIR=${PROJECT_SOURCE_DIR}
    -DCONSUMER_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/consumer
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_work
    -DEigen3_DIR=${Eigen3_DIR}
    "-DEIGEN_INCLUDE_DIRS=${_qcdos_eigen_includes}"
    -DCXX_COMPILER=${CMAKE_CXX_COMPILER}
    -DC_COMPILER=${CMAKE_C_COMPILER}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer.cmake)
set_tests_properties(consumer_find_package PROPERTIES TIMEOUT 600)
# add_subdirectory(qcdos) from a parent project.
add_test(NAME consumer_add_subdirectory
  COMMAND ${CMAKE_COMMAND}
    -DQCDOS_SOURCE_DIR=${PROJECT_SOURCE_DIR}
    -DCONSUMER_SOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/subproject
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/subproject_work
    -DEigen3_DIR=${Eigen3_DIR}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/subproject/run_subproject.cmake)

# README.md's C++ section, extracted from the README and run as a user would:
# install to a prefix, find_package(qcdos), build, run, compare the printed line.
add_test(NAME readme_cpp_snippet
  COMMAND ${CMAKE_COMMAND}
    -DQCDOS_SOURCE_DIR=${PROJECT_SOURCE_DIR}
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/readme_work
    -DEigen3_DIR=${Eigen3_DIR}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/readme/run_readme.cmake)

# Eigen from the cmeel-eigen wheel when the system has none (what `pip install .`
# relies on), with the interpreter CMake finds (not whatever `python` is on
# PATH); reported as skipped (exit 77) when that interpreter lacks the wheel.
find_package(Python COMPONENTS Interpreter QUIET)
add_test(NAME eigen_fallback_cmeel
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/eigen_fallback/run.sh ${PROJECT_SOURCE_DIR}
          ${CMAKE_CURRENT_BINARY_DIR}/eigen_fallback_work "${Python_EXECUTABLE}" ${CMAKE_COMMAND})
set_tests_properties(eigen_fallback_cmeel PROPERTIES SKIP_RETURN_CODE 77)

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/mcu/CMakeLists.txt)
  add_subdirectory(mcu)
endif()

# The threaded instant loops under ThreadSanitizer (GCC/Clang on Linux): the
# simulator sources are compiled into the test itself with -fsanitize=thread
# (the qcdos_host library may carry the ASan flags, which do not mix with it).
find_package(Threads REQUIRED)
if(CMAKE_SYSTEM_NAME STREQUAL "Linux" AND CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang" AND TARGET qcdos_host)
  foreach(variant IN ITEMS "" "_no_simd")
    set(name test_threads${variant})
    add_executable(${name} test_threads.cpp ${QCDOS_SIMULATOR_SOURCES})
    target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/cpp/src/include)
    target_link_libraries(${name} PRIVATE qcdos::qcdos Threads::Threads)
    target_compile_options(${name} PRIVATE -O1 -g ${QCDOS_TEST_FLAGS} -fsanitize=thread)
    target_compile_definitions(${name} PRIVATE QCDOS_TEST_FAULT_INJECTION $<$<STREQUAL:${variant},_no_simd>:QCDOS_NO_SIMD>)
    target_link_options(${name} PRIVATE -fsanitize=thread)
    add_test(NAME ${name} COMMAND ${name})
    # TIMEOUT: a thread left waiting at a barrier would hang the run.
    set_tests_properties(${name} PROPERTIES ENVIRONMENT "TSAN_OPTIONS=halt_on_error=1:exitcode=66" TIMEOUT 120)
  endforeach()
endif()
