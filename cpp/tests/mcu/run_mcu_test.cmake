# cmake -DQCDOS_ROOT=… -DBUILD_DIR=… -DARM_GXX=… -DARM_GCC=… -DQEMU=… -DPERTURB=ON|OFF
#       -DEXPECT=<exit code> [-DQEMU_TIMEOUT=60] -P run_mcu_test.cmake
#
# Configures + builds examples/firmware with the arm-none-eabi toolchain file
# in BUILD_DIR, runs the ELF on qemu-system-arm -M mps2-an386 with semihosting,
# and passes iff QEMU's exit status equals EXPECT. Exits 77 (CTest skip) when a
# tool is missing.
cmake_minimum_required(VERSION 3.18)

function(finish code)
  if(code EQUAL 0)
    return()
  endif()
  if(CMAKE_VERSION VERSION_GREATER_EQUAL 3.29)
    cmake_language(EXIT ${code})
  endif()
  message(FATAL_ERROR "exit ${code}")  # older CMake: exit 1 (skip is still seen via the regex)
endfunction()

function(skip reason)
  message("MCU-TEST SKIPPED: ${reason}")
  finish(77)
endfunction()

foreach(tool ARM_GXX ARM_GCC QEMU)
  if(NOT ${tool} OR NOT EXISTS "${${tool}}")
    if(tool STREQUAL "QEMU")
      skip("qemu-system-arm not found")
    else()
      skip("arm-none-eabi-g++/arm-none-eabi-gcc not found")
    endif()
    return()
  endif()
endforeach()
if(NOT QEMU_TIMEOUT)
  set(QEMU_TIMEOUT 60)
endif()
get_filename_component(ARM_DIR "${ARM_GXX}" DIRECTORY)

execute_process(
  COMMAND ${CMAKE_COMMAND} -S ${QCDOS_ROOT}/examples/firmware -B ${BUILD_DIR}
          -DCMAKE_TOOLCHAIN_FILE=${QCDOS_ROOT}/cmake/arm-none-eabi-cortex-m4f.cmake
          -DARM_TOOLCHAIN_DIR=${ARM_DIR} -DQCDOS_FIRMWARE_PERTURB=${PERTURB}
  RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "configuring examples/firmware failed (${rc})")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} --build ${BUILD_DIR} RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "building examples/firmware failed (${rc})")
endif()

set(ELF ${BUILD_DIR}/qcdos_firmware.elf)
message(STATUS "running ${QEMU} -M mps2-an386 … -kernel ${ELF} (timeout ${QEMU_TIMEOUT} s)")
execute_process(
  COMMAND ${QEMU} -M mps2-an386 -nographic -monitor none -serial none
          -semihosting-config enable=on,target=native -kernel ${ELF}
  TIMEOUT ${QEMU_TIMEOUT}
  RESULT_VARIABLE qrc
  OUTPUT_VARIABLE qout
  ERROR_VARIABLE qout)  # QEMU writes semihosting console output to stderr
message("${qout}")
if(NOT qrc MATCHES "^[0-9]+$")
  message(FATAL_ERROR "QEMU did not exit normally: ${qrc}")
endif()
if(NOT qrc EQUAL EXPECT)
  message(FATAL_ERROR "QEMU exit status ${qrc}, expected ${EXPECT} "
                      "(0 pass, 1 packet mismatch, 2 digest mismatch, 3 firmware error, 100+ fault)")
endif()
message(STATUS "QEMU exit status ${qrc} as expected")
