#pragma once
/// @file servo_uio.hpp
/// @brief Everything: plant, disturbances, the four estimators, the controller, the closed loop.
#include "axis_twin.hpp"
#include "closed_loop.hpp"
#include "controller.hpp"
#include "disturbance.hpp"
#include "encoder.hpp"
#include "eso.hpp"
#include "ndo.hpp"
#include "plant.hpp"
#include "position_force_map.hpp"
#include "reference.hpp"
#include "sample.hpp"
#include "sample_guard.hpp"
#include "smo.hpp"
#include "status.hpp"
#include "uio.hpp"
#include "uio_position.hpp"
