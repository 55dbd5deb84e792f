#pragma once
/// @file sample.hpp
/// @brief What every estimator receives once per sample.

namespace servo_uio {

/// One sample at t_n, the input of every estimator's `step` (see docs/design.md):
/// - `position`: x1(t_n) as measured [m];
/// - `velocity`: x2 at t_n as measured [m/s] (with an encoder, the backward difference of the
///   position, i.e. the mean velocity over the interval that ends at t_n);
/// - `voltage`: u_{n-1} [V], the voltage held on the motor over the interval (t_{n-1}, t_n]
///   that ends at this sample (0 before the first sample).
template <typename Scalar>
struct Sample {
  Scalar position{0};
  Scalar velocity{0};
  Scalar voltage{0};
};

}  // namespace servo_uio
