# Bare-metal firmware self-test for a Cortex-M4F (QEMU mps2-an386).
#
#   cmake -S examples/firmware -B build-mcu -DCMAKE_TOOLCHAIN_FILE=$PWD/cmake/arm-none-eabi-cortex-m4f.cmake
#   cmake --build build-mcu
#   qemu-system-arm -M mps2-an386 -nographic -semihosting-config enable=on,target=native \
#                   -kernel build-mcu/qcdos_firmware.elf ; echo $?
#
# The build first compiles examples/firmware/host/gen_golden with the HOST
# compilers (QCDOS_HOST_CXX / QCDOS_HOST_CC) and runs it to produce
# golden_packets.h; the ELF checks itself against it.
cmake_minimum_required(VERSION 3.18)
project(qcdos_firmware LANGUAGES C CXX)

if(NOT CMAKE_CROSSCOMPILING)
  message(WARNING "examples/firmware is meant to be cross-compiled: pass "
                  "-DCMAKE_TOOLCHAIN_FILE=<repo>/cmake/arm-none-eabi-cortex-m4f.cmake")
endif()

get_filename_component(QCDOS_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/../.." ABSOLUTE)
option(QCDOS_FIRMWARE_PERTURB "Change K(0,0) 4.2 -> 4.21 on the MCU side only (mismatch self-test)" OFF)
# Only for demonstrating why it must be off: "fast" lets the MCU build use VFMA.
set(QCDOS_FIRMWARE_FP_CONTRACT off CACHE STRING "-ffp-contract= for the MCU build (the host generator always uses off)")
set_property(CACHE QCDOS_FIRMWARE_FP_CONTRACT PROPERTY STRINGS off fast on)

# ---- Eigen (header-only; the host's copy serves the target) -------------------
find_path(QCDOS_EIGEN_INCLUDE_DIR signature_of_eigen3_matrix_library
  PATHS /usr/include /usr/local/include /opt/homebrew/include
  PATH_SUFFIXES eigen3 NO_CMAKE_FIND_ROOT_PATH)
if(NOT QCDOS_EIGEN_INCLUDE_DIR)
  message(FATAL_ERROR "Eigen 3 headers not found: set QCDOS_EIGEN_INCLUDE_DIR")
endif()

set(FW_DIR ${CMAKE_CURRENT_SOURCE_DIR})
# The default C API (Agent<float, 2, 2, 1, 4>), generated as the package does.
include(${QCDOS_ROOT}/cmake/QcdosCApi.cmake)
qcdos_generate_c_api(PREFIX qcdos_ SCALAR float STATES 2 INPUTS 2 OUTPUTS 1 MAX_NEIGHBOURS 4
  HEADER_NAME qcdos_agent_c.h MODEL_STORAGE_BYTES 128 AGENT_STORAGE_BYTES 416
  OUTPUT_DIR ${CMAKE_CURRENT_BINARY_DIR}/capi HEADER_VAR FW_CAPI_HEADER SOURCE_VAR FW_CAPI_SOURCE)
set(FW_INCLUDES ${FW_DIR} ${CMAKE_CURRENT_BINARY_DIR}/capi ${QCDOS_ROOT}/cpp/include ${QCDOS_EIGEN_INCLUDE_DIR})
file(GLOB FW_QCDOS_HEADERS CONFIGURE_DEPENDS ${QCDOS_ROOT}/cpp/include/qcdos/*.hpp)
set(FW_SCENARIO_SOURCES
  ${FW_DIR}/scenario.hpp ${FW_DIR}/scenario_params.h ${FW_DIR}/c_agent.h ${FW_DIR}/c_agent.c
  ${FW_CAPI_HEADER} ${FW_CAPI_SOURCE} ${FW_QCDOS_HEADERS})

# ---- golden vectors from the host ---------------------------------------------
find_program(QCDOS_HOST_CXX NAMES c++ g++ clang++ NO_CMAKE_FIND_ROOT_PATH)
find_program(QCDOS_HOST_CC NAMES cc gcc clang NO_CMAKE_FIND_ROOT_PATH)
if(NOT QCDOS_HOST_CXX OR NOT QCDOS_HOST_CC)
  message(FATAL_ERROR "host C/C++ compilers not found (set QCDOS_HOST_CC / QCDOS_HOST_CXX): "
                      "they build the golden-vector generator")
endif()
# Same arithmetic as the M4F: IEEE binary32 with every multiply and add
# rounded separately. -ffp-contract=off stops a*b+c becoming an FMA (x86 FMA3
# with -march=haswell+, or the M4F's VFMA); on 32-bit x86, SSE2 replaces the
# x87 unit, whose 80-bit registers would add excess precision.
set(_host_fp_flags -O2 -ffp-contract=off)
if(CMAKE_HOST_SYSTEM_PROCESSOR MATCHES "^(i[3-6]86|x86)$")
  list(APPEND _host_fp_flags -msse2 -mfpmath=sse)
endif()
set(_host_includes)
foreach(dir IN LISTS FW_INCLUDES)
  list(APPEND _host_includes -I${dir})
endforeach()
set(GOLDEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/golden)
set(GOLDEN_HEADER ${GOLDEN_DIR}/golden_packets.h)
set(GEN_GOLDEN ${GOLDEN_DIR}/gen_golden${CMAKE_HOST_EXECUTABLE_SUFFIX})
add_custom_command(
  OUTPUT ${GOLDEN_HEADER}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${GOLDEN_DIR}
  COMMAND ${QCDOS_HOST_CC} -std=c11 ${_host_fp_flags} ${_host_includes} -c ${FW_DIR}/c_agent.c -o ${GOLDEN_DIR}/c_agent.o
  COMMAND ${QCDOS_HOST_CXX} -std=c++17 ${_host_fp_flags} -DEIGEN_NO_MALLOC ${_host_includes}
          ${FW_DIR}/host/gen_golden.cpp ${FW_CAPI_SOURCE} ${GOLDEN_DIR}/c_agent.o -o ${GEN_GOLDEN}
  COMMAND ${GEN_GOLDEN} ${GOLDEN_HEADER}
  DEPENDS ${FW_DIR}/host/gen_golden.cpp ${FW_SCENARIO_SOURCES}
  COMMENT "Host: building gen_golden and generating golden_packets.h"
  VERBATIM)
add_custom_target(golden_vectors DEPENDS ${GOLDEN_HEADER})

# ---- the firmware ELF -----------------------------------------------------------
set(FW_LINKER_SCRIPT ${FW_DIR}/mps2_an386.ld)
add_executable(qcdos_firmware
  main.cpp startup.c semihost.c c_agent.c ${FW_CAPI_SOURCE} ${GOLDEN_HEADER})
set_target_properties(qcdos_firmware PROPERTIES SUFFIX ".elf" LINK_DEPENDS ${FW_LINKER_SCRIPT})
add_dependencies(qcdos_firmware golden_vectors)
target_include_directories(qcdos_firmware PRIVATE ${FW_INCLUDES} ${GOLDEN_DIR})
target_compile_features(qcdos_firmware PRIVATE cxx_std_17 c_std_11)
# Last on the command line, so they win over any CMAKE_<LANG>_FLAGS_<CONFIG>.
# -UNDEBUG: Eigen's asserts (incl. EIGEN_NO_MALLOC's) stay on even in Release.
target_compile_options(qcdos_firmware PRIVATE
  -O2 -ffp-contract=${QCDOS_FIRMWARE_FP_CONTRACT} -UNDEBUG -Wall -Wextra
  $<$<COMPILE_LANGUAGE:CXX>:-fno-exceptions -fno-rtti>)
target_compile_definitions(qcdos_firmware PRIVATE EIGEN_NO_MALLOC
  $<$<BOOL:${QCDOS_FIRMWARE_PERTURB}>:QCDOS_FIRMWARE_PERTURB=1>)
target_link_options(qcdos_firmware PRIVATE
  -T${FW_LINKER_SCRIPT} -Wl,-Map=$<TARGET_FILE_DIR:qcdos_firmware>/qcdos_firmware.map -Wl,--print-memory-usage)
# No heap may be linked in: fail the build if malloc & co. appear in the ELF.
add_custom_command(TARGET qcdos_firmware POST_BUILD
  COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM} -DELF=$<TARGET_FILE:qcdos_firmware>
          -P ${FW_DIR}/check_no_heap.cmake
  COMMAND ${CMAKE_SIZE} $<TARGET_FILE:qcdos_firmware>
  VERBATIM)
