// The MCAP Message decoding kernels of the `_core` module (log_decode.cpp).
#pragma once

#include <pybind11/pybind11.h>

namespace servo_cli_core {

void register_log_decode(pybind11::module_& m);

}  // namespace servo_cli_core
