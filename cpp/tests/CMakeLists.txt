set(SERVO_UIO_TESTS
  test_estimator_contract
  test_uio
  test_eso
  test_smo
  test_closed_loop
  test_float_double
  test_no_allocation
  test_sample_guard
  test_identification_filters
  test_nonlinear_scan
  test_position_force_columns
  test_per_interval
  test_estimators_independent
  test_plant_independent
  test_position_force_map
  test_axis_twin
  test_reverse_filter
  test_online_identifier
  test_self_commissioning
  test_validation_bounds)

foreach(name IN LISTS SERVO_UIO_TESTS)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE servo_uio::core)
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(${name} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wdouble-promotion -Werror)
    if(SERVO_UIO_SANITIZE)
      target_compile_options(${name} PRIVATE -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
      target_link_options(${name} PRIVATE -fsanitize=address,undefined)
    endif()
  endif()
  add_test(NAME ${name} COMMAND ${name})
endforeach()
