# The servo_uio firmware demo: the same sources built for a Cortex-M4F (with
# -DCMAKE_TOOLCHAIN_FILE=arm-none-eabi.cmake; run under QEMU mps2-an386) or for the host.
#
#   MCU:  cmake -S examples/firmware/cortex-m4 -B build/fw-m4 -DCMAKE_TOOLCHAIN_FILE=examples/firmware/cortex-m4/arm-none-eabi.cmake
#   host: cmake -S examples/firmware/cortex-m4 -B build/fw-host
#
# servo_uio comes from this repository by add_subdirectory (so the core's headers are built
# with the warning flags, not as system headers), or with -DSERVO_UIO_FW_FIND_PACKAGE=ON from
# an installed package (find_package(servo_uio)).
cmake_minimum_required(VERSION 3.21)
project(servo_uio_firmware LANGUAGES C CXX)

option(SERVO_UIO_FW_FIND_PACKAGE "Use an installed servo_uio (find_package) instead of the source tree" OFF)
option(SERVO_UIO_FW_PORTABLE_LIBM "Diagnostic: link portable_libm.cpp (own sinf/cosf/expf) into the demo on both platforms" OFF)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

include("${CMAKE_CURRENT_SOURCE_DIR}/flags.cmake")
if(NOT CMAKE_CROSSCOMPILING)
  # The host build: the firmware's flags without the -m options (arm-none-eabi.cmake sets them
  # for the MCU through CMAKE_CXX_FLAGS_INIT).
  string(APPEND CMAKE_CXX_FLAGS " ${SERVO_UIO_FW_CXX_FLAGS} ${SERVO_UIO_FW_WARNINGS}")
endif()

if(SERVO_UIO_FW_FIND_PACKAGE)
  find_package(servo_uio 0.1 CONFIG REQUIRED)
else()
  get_filename_component(_servo_uio_root "${CMAKE_CURRENT_SOURCE_DIR}/../../.." ABSOLUTE)
  add_subdirectory("${_servo_uio_root}" servo_uio EXCLUDE_FROM_ALL)
endif()

# ---------------------------------------------------------------------------------------------
# Every header on its own, and every template instantiated for float and double, with the
# warning flags: an object library, nothing is linked. Only from the source tree: an installed
# servo_uio::core is an imported target, whose headers the compiler treats as system headers
# (no warnings).
if(NOT SERVO_UIO_FW_FIND_PACKAGE)
  file(GLOB _servo_uio_headers CONFIGURE_DEPENDS "${_servo_uio_root}/cpp/include/servo_uio/*.hpp")
  set(_header_tus "")
  foreach(_h IN LISTS _servo_uio_headers)
    get_filename_component(_name "${_h}" NAME_WE)
    set(_tu "${CMAKE_CURRENT_BINARY_DIR}/header_check/${_name}.cpp")
    file(CONFIGURE OUTPUT "${_tu}" CONTENT "#include <servo_uio/${_name}.hpp>\n#include <servo_uio/${_name}.hpp>\n")
    list(APPEND _header_tus "${_tu}")
  endforeach()
  add_library(fw_header_check OBJECT header_check.cpp ${_header_tus})
  target_link_libraries(fw_header_check PRIVATE servo_uio::core)
endif()

set(_libm "")
if(SERVO_UIO_FW_PORTABLE_LIBM)
  set(_libm portable_libm.cpp)
endif()

if(CMAKE_CROSSCOMPILING)
  # -------------------------------------------------------------------------------------------
  # The MCU images for QEMU mps2-an386: the demo, and the libm comparison.
  set(_ld "${CMAKE_CURRENT_SOURCE_DIR}/mps2-an386.ld")
  add_executable(drive_demo main.cpp startup.cpp semihosting.cpp ${_libm})
  add_executable(libm_check libm_check.cpp startup.cpp semihosting.cpp)
  # The cost of one position force map evaluation (run under qemu -icount: run.sh).
  add_executable(map_bench map_bench.cpp startup.cpp semihosting.cpp)
  target_link_libraries(map_bench PRIVATE servo_uio::core)
  # The cost of one OnlineIdentifier<float>::step (issue 24; run.sh, qemu -icount), and its
  # final estimates for the host comparison.
  add_executable(online_bench online_bench.cpp startup.cpp semihosting.cpp)
  target_link_libraries(online_bench PRIVATE servo_uio::core)
  foreach(_t drive_demo libm_check map_bench online_bench)
    set_target_properties(${_t} PROPERTIES SUFFIX ".elf" LINK_DEPENDS "${_ld}")
    target_link_options(${_t} PRIVATE "-T${_ld}" "-Wl,-Map=$<TARGET_FILE_DIR:${_t}>/${_t}.map")
  endforeach()
  target_link_libraries(drive_demo PRIVATE servo_uio::core)
  target_link_options(drive_demo PRIVATE "-Wl,--print-memory-usage")
  if(CMAKE_SIZE)
    add_custom_command(TARGET drive_demo POST_BUILD COMMAND "${CMAKE_SIZE}" -A -x "$<TARGET_FILE:drive_demo>"
                       > "$<TARGET_FILE_DIR:drive_demo>/drive_demo.size" VERBATIM)
  endif()

  # One symbol per step, with -fstack-usage, for sizes.sh.
  add_library(fw_sizes OBJECT sizes.cpp)
  target_link_libraries(fw_sizes PRIVATE servo_uio::core)
  target_compile_options(fw_sizes PRIVATE -fstack-usage)
else()
  add_executable(drive_demo_host main.cpp host_platform.cpp ${_libm})
  target_link_libraries(drive_demo_host PRIVATE servo_uio::core)
  add_executable(libm_check_host libm_check.cpp host_platform.cpp)
  add_executable(online_bench_host online_bench.cpp host_platform.cpp)
  target_link_libraries(online_bench_host PRIVATE servo_uio::core)
endif()
