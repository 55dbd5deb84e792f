#pragma once
/// @file first_order_filter.hpp
/// @brief 1/(tau s + 1) discretised exactly, for a held input (ZOH) or for an input that is
/// linear between samples (first-order hold, FOH).
///
/// With pole = exp(-dt/tau) and c = (tau/dt)(1 - pole):
/// - held input x over the interval:  y_n = pole y_{n-1} + (1 - pole) x;
/// - input linear from x_{n-1} to x_n: y_n = pole y_{n-1} + (c - pole) x_{n-1} + (1 - c) x_n.
/// The voltage is held by the drive (ZOH is exact); a measured velocity is a continuous signal
/// (FOH is exact for a piecewise-linear one, and second-order accurate otherwise).

#include "scalar.hpp"

namespace servo_uio {

template <typename Scalar>
class FirstOrderFilter {
 public:
  FirstOrderFilter() noexcept = default;
  FirstOrderFilter(Scalar dt, Scalar tau) noexcept { set_parameters(dt, tau); }

  /// Computes the coefficients (in double, rounded once); the caller has validated dt, tau > 0.
  void set_parameters(Scalar dt, Scalar tau) noexcept {
    const double r = static_cast<double>(dt) / static_cast<double>(tau);
    const double pole = std::exp(-r);
    const double complement = -std::expm1(-r);  // 1 - pole without cancellation
    const double c = complement / r;            // (tau/dt)(1 - pole)
    pole_ = static_cast<Scalar>(pole);
    hold_gain_ = static_cast<Scalar>(complement);
    ramp_previous_ = static_cast<Scalar>(c - pole);
    ramp_current_ = static_cast<Scalar>(1.0 - c);
  }

  void reset(Scalar value = Scalar(0)) noexcept { state_ = value; }

  /// Advances one sample with `input` held over it (ZOH); returns the new output.
  Scalar update_held(Scalar input) noexcept {
    state_ = pole_ * state_ + hold_gain_ * input;
    return state_;
  }

  /// Advances one sample with the input going linearly from `previous` to `current` (FOH).
  Scalar update_ramp(Scalar previous, Scalar current) noexcept {
    state_ = pole_ * state_ + ramp_previous_ * previous + ramp_current_ * current;
    return state_;
  }

  /// Both at once, for a filter whose input is a ramp plus a held part (the NDO's a x2 + u).
  Scalar update(Scalar previous, Scalar current, Scalar held) noexcept {
    state_ = pole_ * state_ + ramp_previous_ * previous + ramp_current_ * current + hold_gain_ * held;
    return state_;
  }

  Scalar output() const noexcept { return state_; }
  Scalar pole() const noexcept { return pole_; }

 private:
  Scalar pole_{0};
  Scalar hold_gain_{1};
  Scalar ramp_previous_{0};
  Scalar ramp_current_{1};
  Scalar state_{0};
};

}  // namespace servo_uio
