# A minimal out-of-tree user of servo_uio, in one of two ways:
#   -DSERVO_UIO_CONSUMER_MODE=subdirectory -DSERVO_UIO_SOURCE_DIR=/path/to/servo-uio
#       add_subdirectory() of the source tree (Eigen found by it: cmeel-eigen or system);
#   -DSERVO_UIO_CONSUMER_MODE=package -DCMAKE_PREFIX_PATH="/install/prefix;/eigen/prefix"
#       find_package(servo_uio) of an installed copy (`cmake --install`).
# check.sh builds and runs both.
cmake_minimum_required(VERSION 3.21)
project(servo_uio_consumer LANGUAGES CXX)

set(SERVO_UIO_CONSUMER_MODE "package" CACHE STRING "subdirectory or package")
set_property(CACHE SERVO_UIO_CONSUMER_MODE PROPERTY STRINGS subdirectory package)

if(SERVO_UIO_CONSUMER_MODE STREQUAL "subdirectory")
  if(NOT SERVO_UIO_SOURCE_DIR)
    get_filename_component(SERVO_UIO_SOURCE_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../.." ABSOLUTE)
  endif()
  add_subdirectory("${SERVO_UIO_SOURCE_DIR}" servo_uio EXCLUDE_FROM_ALL)
elseif(SERVO_UIO_CONSUMER_MODE STREQUAL "package")
  find_package(servo_uio 0.1 CONFIG REQUIRED)
  message(STATUS "servo_uio ${servo_uio_VERSION} from ${servo_uio_DIR}")
else()
  message(FATAL_ERROR "SERVO_UIO_CONSUMER_MODE must be subdirectory or package")
endif()

if(NOT TARGET servo_uio::core)
  message(FATAL_ERROR "servo_uio::core is not defined")
endif()

add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE servo_uio::core)
target_compile_definitions(consumer PRIVATE SERVO_UIO_CONSUMER_MODE="${SERVO_UIO_CONSUMER_MODE}")
