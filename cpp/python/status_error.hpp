#pragma once
// A servo_uio::Status as Python's ValueError, "invalid parameter 'NAME': must be REQUIREMENT": the
// one translation every binding file (core, identify_kernels, twin, online_identifier) uses.
#include <pybind11/pybind11.h>

#include <string>

#include <servo_uio/status.hpp>

namespace servo_uio_python {

[[noreturn]] inline void raise_invalid(const servo_uio::Status& s) {
  throw pybind11::value_error(std::string("invalid parameter '") + s.parameter + "': must be " + s.requirement);
}

inline void check(const servo_uio::Status& s) {
  if (!s) raise_invalid(s);
}

}  // namespace servo_uio_python
