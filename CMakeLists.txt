cmake_minimum_required(VERSION 3.21)
project(servo_uio VERSION 0.1.0 DESCRIPTION "Disturbance observers for servo motion control" LANGUAGES CXX)

# ---------------------------------------------------------------------------------------------
# Options. Configuring without Python builds only the header library, its tests and examples.
include(CMakeDependentOption)
option(SERVO_UIO_BUILD_TESTS "Build the C++ tests (ctest)" ${PROJECT_IS_TOP_LEVEL})
option(SERVO_UIO_BUILD_PYTHON "Build the pybind11 module servo_cli._core" ${SKBUILD})
option(SERVO_UIO_SANITIZE "Build the tests with AddressSanitizer and UBSan" OFF)

# ---------------------------------------------------------------------------------------------
# Eigen: given by the parent project (target Eigen3::Eigen), else the cmeel-eigen wheel's prefix
# (`python -m cmeel cmake`), else a system Eigen.
if(NOT TARGET Eigen3::Eigen)
  find_package(Python COMPONENTS Interpreter QUIET)
  if(Python_Interpreter_FOUND)
    execute_process(COMMAND "${Python_EXECUTABLE}" -m cmeel cmake
                    OUTPUT_VARIABLE _cmeel_prefix OUTPUT_STRIP_TRAILING_WHITESPACE
                    RESULT_VARIABLE _cmeel_result ERROR_QUIET)
    if(_cmeel_result EQUAL 0 AND EXISTS "${_cmeel_prefix}")
      list(APPEND CMAKE_PREFIX_PATH "${_cmeel_prefix}")
    endif()
  endif()
  find_package(Eigen3 3.3 CONFIG QUIET)
  if(NOT TARGET Eigen3::Eigen)
    find_path(EIGEN3_INCLUDE_DIR Eigen/Core PATH_SUFFIXES eigen3)
    if(NOT EIGEN3_INCLUDE_DIR)
      message(FATAL_ERROR "Eigen 3.3+ not found: pip install cmeel-eigen, apt-get install libeigen3-dev, "
                          "or define the target Eigen3::Eigen before add_subdirectory(servo_uio).")
    endif()
    add_library(Eigen3::Eigen INTERFACE IMPORTED)
    set_target_properties(Eigen3::Eigen PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${EIGEN3_INCLUDE_DIR}")
  endif()
endif()

# ---------------------------------------------------------------------------------------------
# The header-only core.
add_library(servo_uio_core INTERFACE)
add_library(servo_uio::core ALIAS servo_uio_core)
set_target_properties(servo_uio_core PROPERTIES EXPORT_NAME core)
target_include_directories(servo_uio_core INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/cpp/include>
  $<INSTALL_INTERFACE:include>)
target_compile_features(servo_uio_core INTERFACE cxx_std_17)
target_link_libraries(servo_uio_core INTERFACE Eigen3::Eigen)

if(PROJECT_IS_TOP_LEVEL AND NOT SKBUILD)
  include(GNUInstallDirs)
  include(CMakePackageConfigHelpers)
  install(DIRECTORY cpp/include/servo_uio DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(TARGETS servo_uio_core EXPORT servo_uioTargets)
  install(EXPORT servo_uioTargets NAMESPACE servo_uio:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/servo_uio)
  configure_package_config_file(cmake/servo_uioConfig.cmake.in
    ${CMAKE_CURRENT_BINARY_DIR}/servo_uioConfig.cmake
    INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/servo_uio)
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/servo_uioConfigVersion.cmake
    COMPATIBILITY SameMajorVersion ARCH_INDEPENDENT)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/servo_uioConfig.cmake
                ${CMAKE_CURRENT_BINARY_DIR}/servo_uioConfigVersion.cmake
          DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/servo_uio)
endif()

# ---------------------------------------------------------------------------------------------
if(SERVO_UIO_BUILD_TESTS)
  enable_testing()
  add_subdirectory(cpp/tests)
endif()

if(SERVO_UIO_BUILD_PYTHON)
  find_package(Python REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 CONFIG REQUIRED)
  pybind11_add_module(_core cpp/python/core.cpp cpp/python/log_decode.cpp cpp/python/identify_kernels.cpp cpp/python/twin.cpp cpp/python/online_identifier.cpp)
  target_link_libraries(_core PRIVATE servo_uio::core)
  target_compile_definitions(_core PRIVATE VERSION_INFO="${PROJECT_VERSION}")
  install(TARGETS _core DESTINATION servo_cli)
endif()
