#pragma once
/// @file ndo.hpp
/// @brief Nonlinear disturbance observer, eq. (14) of the paper.
///
/// @f[ z' = -L z + L (a x_2 + u + L b x_2), \qquad \hat F = z - L b x_2 @f]
/// Error dynamics (15): e_F' = -L e_F + F', i.e. F_hat = F/(s/L + 1): with L = 1/k the
/// response is the UIO's.
///
/// Discretisation: exact, pole exp(-L dt), for the voltage held over each sample (ZOH) and the
/// velocity linear between samples (FOH), as the UIO. Requires L dt <= 1.
///
/// Irregular sampling: `step(sample, dt)` advances over an interval of its own length with the
/// same closed forms recomputed; refused (state unchanged, Status naming "dt") unless
/// 0 < dt <= max_interval() = 1/L.

#include "first_order_filter.hpp"
#include "model.hpp"
#include "sample.hpp"

namespace servo_uio {

/// @brief Nonlinear disturbance observer (14): z' = -L z + L (a x2 + u + L b x2),
/// F_hat = z - L b x2 [N]; error dynamics (15) e_F' = -L e_F + F', i.e. F_hat = F/(s/L + 1);
/// one parameter, the gain L [1/s] (L = 1/k gives the UIO's response).
template <typename Scalar>
class Ndo {
 public:
  struct Params {
    Scalar a{Scalar(-123)};   ///< viscous coefficient of the model [N s/m]
    Scalar b{Scalar(0.69)};   ///< mass of the model [kg]
    Scalar L{Scalar(1000)};   ///< observer gain [1/s]
    Scalar dt{Scalar(1e-5)};  ///< sample time [s]
  };

  static Status validate(const Params& p) noexcept {
    const Status m = validate_model(p.a, p.b, p.dt);
    if (!m) return m;
    if (!is_positive(p.L)) return Status::invalid("L", "finite and > 0");
    if (p.L * p.dt > Scalar(1)) return Status::invalid("dt", "<= 1/L (the observer must span at least one sample)");
    return Status::success();
  }

  explicit Ndo(const Params& p = Params{}) noexcept { set_params(p); }

  Status set_params(const Params& p) noexcept {
    const Status s = validate(p);
    if (!s) return s;
    params_ = p;
    filter_.set_parameters(p.dt, Scalar(1) / p.L);
    lb_ = p.L * p.b;
    gain_ = p.a + lb_;
    reset();
    return s;
  }

  void reset() noexcept {
    filter_.reset();
    previous_velocity_ = Scalar(0);
    estimate_ = Scalar(0);
  }

  Scalar step(const Sample<Scalar>& s) noexcept {
    // z filters (a + L b) x2 (a ramp between samples) plus u (held).
    const Scalar z = filter_.update(gain_ * previous_velocity_, gain_ * s.velocity, s.voltage);
    previous_velocity_ = s.velocity;
    estimate_ = z - lb_ * s.velocity;
    return estimate_;
  }

  /// Advances over an interval of length `dt` ending at this sample; F_hat is `estimate()`.
  Status step(const Sample<Scalar>& s, Scalar dt) noexcept {
    const Status st = check_interval(dt);
    if (!st) return st;
    const typename FirstOrderFilter<Scalar>::Coefficients c =
        FirstOrderFilter<Scalar>::Coefficients::make(dt, Scalar(1) / params_.L);
    const Scalar z = filter_.update(gain_ * previous_velocity_, gain_ * s.velocity, s.voltage, c);
    previous_velocity_ = s.velocity;
    estimate_ = z - lb_ * s.velocity;
    return st;
  }

  Status check_interval(Scalar dt) const noexcept {
    if (!is_positive(dt)) return Status::invalid("dt", "finite and > 0");
    // against max_interval() itself, not L dt <= 1: one ulp past 1/L can round to L dt = 1 and
    // would be accepted, beyond "the longest interval accepted"
    if (dt > max_interval()) return Status::invalid("dt", "<= 1/L (split a longer interval)");
    return Status::success();
  }
  /// The longest interval `step(sample, dt)` accepts: 1/L.
  Scalar max_interval() const noexcept { return Scalar(1) / params_.L; }

  Scalar estimate() const noexcept { return estimate_; }
  /// The auxiliary variable z = F_hat + L b x2.
  Scalar auxiliary() const noexcept { return filter_.output(); }
  const Params& params() const noexcept { return params_; }

 private:
  Params params_{};
  FirstOrderFilter<Scalar> filter_{};
  Scalar lb_{0};
  Scalar gain_{0};
  Scalar previous_velocity_{0};
  Scalar estimate_{0};
};

}  // namespace servo_uio
