# MCU tests: cross-build examples/firmware for the Cortex-M4F (its own CMake
# project, so no host flags such as -fsanitize leak into it) and run it on
# QEMU's mps2-an386.
#
#   mcu_qemu_golden            the ELF must exit 0: packets byte-identical to the host's
#   mcu_qemu_detects_mismatch  the ELF built with QCDOS_FIRMWARE_PERTURB (K(0,0) 4.2 → 4.21)
#                              must exit 1 (the packet-mismatch code, not a crash)
#
# Both are SKIPPED (exit 77) when arm-none-eabi-g++/gcc or qemu-system-arm is missing.
get_filename_component(_qcdos_root "${CMAKE_CURRENT_SOURCE_DIR}/../../.." ABSOLUTE)

find_program(QCDOS_ARM_GXX arm-none-eabi-g++)
find_program(QCDOS_ARM_GCC arm-none-eabi-gcc)
find_program(QCDOS_QEMU_ARM qemu-system-arm)
set(QCDOS_MCU_QEMU_TIMEOUT 60 CACHE STRING "Seconds QEMU may run the firmware")

foreach(_case IN ITEMS golden detects_mismatch)
  if(_case STREQUAL "golden")
    set(_perturb OFF)
    set(_expect 0)
  else()
    set(_perturb ON)
    set(_expect 1)
  endif()
  add_test(NAME mcu_qemu_${_case}
    COMMAND ${CMAKE_COMMAND}
      -DQCDOS_ROOT=${_qcdos_root}
      -DBUILD_DIR=${CMAKE_CURRENT_BINARY_DIR}/firmware-${_case}
      -DARM_GXX=${QCDOS_ARM_GXX}
      -DARM_GCC=${QCDOS_ARM_GCC}
      -DQEMU=${QCDOS_QEMU_ARM}
      -DPERTURB=${_perturb}
      -DEXPECT=${_expect}
      -DQEMU_TIMEOUT=${QCDOS_MCU_QEMU_TIMEOUT}
      -P ${CMAKE_CURRENT_SOURCE_DIR}/run_mcu_test.cmake)
  set_tests_properties(mcu_qemu_${_case} PROPERTIES
    SKIP_RETURN_CODE 77
    SKIP_REGULAR_EXPRESSION "MCU-TEST SKIPPED"
    TIMEOUT 900
    LABELS "mcu;qemu")
endforeach()
