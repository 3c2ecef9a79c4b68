# CMake toolchain file: GNU Arm Embedded (arm-none-eabi) for a Cortex-M4F with
# the single-precision FPU in hard-float ABI.
#
#   cmake -S examples/firmware -B build-mcu \
#         -DCMAKE_TOOLCHAIN_FILE=$PWD/cmake/arm-none-eabi-cortex-m4f.cmake
#
# Set ARM_TOOLCHAIN_DIR (cache or environment) if arm-none-eabi-gcc is not on PATH.
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)

if(NOT ARM_TOOLCHAIN_DIR AND DEFINED ENV{ARM_TOOLCHAIN_DIR})
  set(ARM_TOOLCHAIN_DIR "$ENV{ARM_TOOLCHAIN_DIR}")
endif()
set(ARM_TOOLCHAIN_DIR "${ARM_TOOLCHAIN_DIR}" CACHE PATH "Directory holding arm-none-eabi-gcc (empty: search PATH)")
# try_compile projects re-read this file; pass the directory on to them.
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES ARM_TOOLCHAIN_DIR)

set(_arm_hints)
if(ARM_TOOLCHAIN_DIR)
  set(_arm_hints HINTS "${ARM_TOOLCHAIN_DIR}" "${ARM_TOOLCHAIN_DIR}/bin")
endif()
find_program(ARM_NONE_EABI_GCC arm-none-eabi-gcc ${_arm_hints} REQUIRED)
find_program(ARM_NONE_EABI_GXX arm-none-eabi-g++ ${_arm_hints} REQUIRED)
get_filename_component(_arm_bin "${ARM_NONE_EABI_GCC}" DIRECTORY)

set(CMAKE_C_COMPILER "${ARM_NONE_EABI_GCC}")
set(CMAKE_CXX_COMPILER "${ARM_NONE_EABI_GXX}")
set(CMAKE_ASM_COMPILER "${ARM_NONE_EABI_GCC}")
set(CMAKE_OBJCOPY "${_arm_bin}/arm-none-eabi-objcopy" CACHE FILEPATH "objcopy")
set(CMAKE_SIZE "${_arm_bin}/arm-none-eabi-size" CACHE FILEPATH "size")
set(CMAKE_NM "${_arm_bin}/arm-none-eabi-nm" CACHE FILEPATH "nm")

# The compiler cannot link a hosted executable without start-up code.
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

set(QCDOS_M4F_CPU_FLAGS "-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16")
set(CMAKE_C_FLAGS_INIT "${QCDOS_M4F_CPU_FLAGS} -ffunction-sections -fdata-sections")
set(CMAKE_CXX_FLAGS_INIT
    "${QCDOS_M4F_CPU_FLAGS} -ffunction-sections -fdata-sections -fno-exceptions -fno-rtti -fno-threadsafe-statics -fno-use-cxa-atexit")
set(CMAKE_ASM_FLAGS_INIT "${QCDOS_M4F_CPU_FLAGS}")
# newlib-nano; the application provides start-up code, vector table and linker script.
set(CMAKE_EXE_LINKER_FLAGS_INIT "${QCDOS_M4F_CPU_FLAGS} --specs=nano.specs -nostartfiles -Wl,--gc-sections")

# Programs (host tools) from the host; headers and packages from anywhere
# (Eigen is header-only and architecture-independent).
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
