# CMake toolchain file: bare-metal Cortex-M4F (ARMv7E-M, single-precision FPv4, hard-float ABI)
# with Debian's arm-none-eabi GCC and newlib.
#
#   cmake -S examples/firmware/cortex-m4 -B build/fw-m4 \
#         -DCMAKE_TOOLCHAIN_FILE=examples/firmware/cortex-m4/arm-none-eabi.cmake
#
# The same compile flags are used for the host build of the demo (see CMakeLists.txt), except
# the -m options, so that both run the same float arithmetic.
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)

set(SERVO_UIO_ARM_PREFIX "arm-none-eabi-" CACHE STRING "Prefix of the cross tools")
find_program(CMAKE_C_COMPILER ${SERVO_UIO_ARM_PREFIX}gcc REQUIRED)
find_program(CMAKE_CXX_COMPILER ${SERVO_UIO_ARM_PREFIX}g++ REQUIRED)
find_program(CMAKE_ASM_COMPILER ${SERVO_UIO_ARM_PREFIX}gcc REQUIRED)
find_program(CMAKE_OBJCOPY ${SERVO_UIO_ARM_PREFIX}objcopy)
find_program(CMAKE_SIZE ${SERVO_UIO_ARM_PREFIX}size)
find_program(SERVO_UIO_ARM_NM ${SERVO_UIO_ARM_PREFIX}nm)

# No hosted executable can be linked without our startup code and linker script.
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

# -std=c++17 -O2 -ffp-contract=off -fno-exceptions -fno-rtti -DEIGEN_NO_MALLOC and the warnings
# -Wall -Wextra -Werror -Wconversion -Wdouble-promotion: see flags.cmake.
include("${CMAKE_CURRENT_LIST_DIR}/flags.cmake")
set(SERVO_UIO_MCU_FLAGS "-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16")
set(CMAKE_C_FLAGS_INIT "${SERVO_UIO_MCU_FLAGS} ${SERVO_UIO_FW_C_FLAGS} ${SERVO_UIO_FW_WARNINGS} -ffunction-sections -fdata-sections")
set(CMAKE_CXX_FLAGS_INIT "${SERVO_UIO_MCU_FLAGS} ${SERVO_UIO_FW_CXX_FLAGS} ${SERVO_UIO_FW_WARNINGS} -ffunction-sections -fdata-sections -fno-threadsafe-statics -fno-use-cxa-atexit")
set(CMAKE_ASM_FLAGS_INIT "${SERVO_UIO_MCU_FLAGS}")
set(CMAKE_EXE_LINKER_FLAGS_INIT "${SERVO_UIO_MCU_FLAGS} -nostartfiles -Wl,--gc-sections")

# Tools run on the build machine; libraries come from the cross sysroot. Headers and CMake
# packages are searched on the host as well: Eigen and servo_uio are header-only and
# architecture-independent (Eigen from the cmeel-eigen wheel or /usr/include/eigen3).
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE BOTH)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)
