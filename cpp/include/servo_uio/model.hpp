#pragma once
/// @file model.hpp
/// @brief Nominal model `b x2' = a x2 + u - F` shared by the estimators and the controller,
/// and the checks every estimator makes on it.

#include "scalar.hpp"
#include "status.hpp"

namespace servo_uio {

/// Checks the nominal parameters a (any finite value), b (> 0) and the sample time dt (> 0).
template <typename Scalar>
inline Status validate_model(Scalar a, Scalar b, Scalar dt) noexcept {
  if (!is_finite(a)) return Status::invalid("a", "finite");
  if (!is_positive(b)) return Status::invalid("b", "finite and > 0 (the moving mass)");
  if (!is_positive(dt)) return Status::invalid("dt", "finite and > 0");
  return Status::success();
}

}  // namespace servo_uio
