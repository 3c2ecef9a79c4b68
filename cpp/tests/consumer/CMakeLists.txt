# A separate project that uses an installed qcdos through find_package.
#
#   consumer        C++: a two-agent scalar network with the installed headers
#   capi_consumer   C: the same network through a C API of another size
#                   (double, n = w = v = 1, 2 neighbours) generated here by
#                   qcdos_add_c_api()
#   gen_golden      examples/firmware's golden-vector generator, compiled with
#                   this project's flags only (GCC defaults, -O2, and FMA
#                   hardware when QCDOS_CONSUMER_MARCH says so): qcdos::qcdos
#                   must carry -ffp-contract=off for its packets to be the
#                   reference build's (run_consumer.cmake compares them)
cmake_minimum_required(VERSION 3.18)
project(qcdos_consumer LANGUAGES C CXX)
find_package(qcdos 0.1 CONFIG REQUIRED)
set(QCDOS_CONSUMER_MARCH "" CACHE STRING "e.g. haswell: lets the compiler use FMA instructions")

add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE qcdos::qcdos)

qcdos_add_c_api(TARGET scalar_capi PREFIX scalar_ SCALAR double STATES 1 INPUTS 1 OUTPUTS 1 MAX_NEIGHBOURS 2)
add_executable(capi_consumer capi_main.c)
target_link_libraries(capi_consumer PRIVATE scalar_capi)

if(QCDOS_FIRMWARE_DIR)
  qcdos_add_c_api(TARGET golden_capi PREFIX qcdos_ SCALAR float STATES 2 INPUTS 2 OUTPUTS 1 MAX_NEIGHBOURS 4
    HEADER_NAME qcdos_agent_c.h MODEL_STORAGE_BYTES 128 AGENT_STORAGE_BYTES 416)
  add_executable(gen_golden ${QCDOS_FIRMWARE_DIR}/host/gen_golden.cpp ${QCDOS_FIRMWARE_DIR}/c_agent.c)
  target_include_directories(gen_golden PRIVATE ${QCDOS_FIRMWARE_DIR})
  target_compile_definitions(gen_golden PRIVATE EIGEN_NO_MALLOC)
  target_link_libraries(gen_golden PRIVATE golden_capi qcdos::qcdos)
  foreach(target gen_golden golden_capi)
    # No -ffp-contract here on purpose: only qcdos::qcdos may supply it.
    target_compile_options(${target} PRIVATE -O2 $<$<BOOL:${QCDOS_CONSUMER_MARCH}>:-march=${QCDOS_CONSUMER_MARCH}>)
  endforeach()
endif()
