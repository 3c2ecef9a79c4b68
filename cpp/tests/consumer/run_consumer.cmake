# Installs the qcdos build tree into a fresh prefix, then configures, builds
# and runs the consumer project against it with find_package(qcdos):
#   1. the C++ consumer and the C consumer of a generated C API must run;
#   2. gen_golden built by the consumer project (GCC defaults, -O2, -march=haswell
#      when the CPU has FMA) must write the same golden packets as the
#      reference build (-O2 -ffp-contract=off, as examples/firmware does);
#   3. control: the same generator compiled with -ffp-contract=fast (and FMA)
#      must NOT reproduce them, or step 2 would prove nothing. Skipped, with a
#      message, on CPUs without FMA.
#
#   cmake -DQCDOS_BUILD_DIR=… -DQCDOS_SOURCE_DIR=… -DCONSUMER_SOURCE_DIR=… -DWORK_DIR=…
#         -DEigen3_DIR=… -DEIGEN_INCLUDE_DIRS=… -DCXX_COMPILER=… -DC_COMPILER=… -P run_consumer.cmake
file(REMOVE_RECURSE ${WORK_DIR})
set(prefix ${WORK_DIR}/prefix)

function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    string(REPLACE ";" " " cmd "${ARGN}")
    message(FATAL_ERROR "failed (${rc}): ${cmd}")
  endif()
endfunction()

run(${CMAKE_COMMAND} --install ${QCDOS_BUILD_DIR} --prefix ${prefix})
foreach(installed include/qcdos/agent.hpp include/qcdos/capi/qcdos_agent_c.h share/qcdos/capi/qcdos_agent_c.cpp
                  lib/cmake/qcdos/qcdosConfig.cmake lib/cmake/qcdos/QcdosCApi.cmake
                  lib/cmake/qcdos/qcdos_c_api.h.in lib/cmake/qcdos/qcdos_c_api.cpp.in)
  if(NOT EXISTS ${prefix}/${installed})
    file(GLOB_RECURSE all RELATIVE ${prefix} ${prefix}/*)
    message(FATAL_ERROR "install prefix lacks ${installed}: ${all}")
  endif()
endforeach()

# FMA hardware: then the compiler may fuse a*b+c, and only -ffp-contract=off stops it.
set(march "")
if(EXISTS /proc/cpuinfo)
  file(READ /proc/cpuinfo cpuinfo)
  if(cpuinfo MATCHES "[ \t]fma[ \t\n]" AND cpuinfo MATCHES "[ \t]avx2[ \t\n]")
    set(march haswell)
  endif()
endif()

set(firmware ${QCDOS_SOURCE_DIR}/examples/firmware)
run(${CMAKE_COMMAND} -S ${CONSUMER_SOURCE_DIR} -B ${WORK_DIR}/build -DCMAKE_PREFIX_PATH=${prefix}
    -DEigen3_DIR=${Eigen3_DIR} -DCMAKE_CXX_COMPILER=${CXX_COMPILER} -DCMAKE_C_COMPILER=${C_COMPILER}
    -DQCDOS_FIRMWARE_DIR=${firmware} -DQCDOS_CONSUMER_MARCH=${march})
run(${CMAKE_COMMAND} --build ${WORK_DIR}/build)
run(${WORK_DIR}/build/consumer)
run(${WORK_DIR}/build/capi_consumer)
run(${WORK_DIR}/build/gen_golden ${WORK_DIR}/consumer_golden.h)

# The reference, and the control, compiled directly (no CMake, no qcdos::qcdos).
set(includes -I${firmware} -I${WORK_DIR}/build/golden_capi -I${prefix}/include)
foreach(dir IN LISTS EIGEN_INCLUDE_DIRS)
  list(APPEND includes -I${dir})
endforeach()
function(build_generator name)
  set(out ${WORK_DIR}/${name})
  run(${C_COMPILER} -std=c11 ${ARGN} ${includes} -c ${firmware}/c_agent.c -o ${out}_c_agent.o)
  run(${CXX_COMPILER} -std=c++17 ${ARGN} -DEIGEN_NO_MALLOC ${includes} ${firmware}/host/gen_golden.cpp
      ${WORK_DIR}/build/golden_capi/qcdos_agent_c.cpp ${out}_c_agent.o -o ${out})
endfunction()
build_generator(gen_golden_reference -O2 -ffp-contract=off)
run(${WORK_DIR}/gen_golden_reference ${WORK_DIR}/reference_golden.h)

execute_process(COMMAND ${CMAKE_COMMAND} -E compare_files ${WORK_DIR}/consumer_golden.h ${WORK_DIR}/reference_golden.h
                RESULT_VARIABLE differ)
if(differ)
  message(FATAL_ERROR "a consumer built with default flags (march='${march}') wrote other golden packets than the "
                      "-ffp-contract=off reference: qcdos::qcdos does not carry the flag")
endif()
message(STATUS "consumer with default flags (march='${march}'): golden packets identical to the reference")

if(march STREQUAL "")
  message(STATUS "control skipped: this CPU has no FMA, so contraction cannot change the packets here")
  return()
endif()
build_generator(gen_golden_fast -O2 -march=${march} -ffp-contract=fast)
execute_process(COMMAND ${WORK_DIR}/gen_golden_fast ${WORK_DIR}/fast_golden.h RESULT_VARIABLE fast_rc)
execute_process(COMMAND ${CMAKE_COMMAND} -E compare_files ${WORK_DIR}/fast_golden.h ${WORK_DIR}/reference_golden.h
                RESULT_VARIABLE fast_differs)
if(fast_rc EQUAL 0 AND NOT fast_differs)
  message(FATAL_ERROR "control failed: -ffp-contract=fast -march=${march} reproduced the reference packets, so the "
                      "comparison above cannot tell whether the flag was carried")
endif()
message(STATUS "control: -ffp-contract=fast -march=${march} changes the golden output (exit ${fast_rc}), as expected")
