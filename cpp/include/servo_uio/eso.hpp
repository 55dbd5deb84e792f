#pragma once
/// @file eso.hpp
/// @brief Extended state observer, eq. (12) of the paper in the corrected form of docs/paper.md
/// (erratum 3; the printed form is unstable for positive gains).
///
/// @f[ z_1' = (a x_2 + u - z_2)/b - \beta_1 (z_1 - x_2), \qquad z_2' = b \beta_2 (z_1 - x_2) @f]
/// z1 -> x2, z2 = F_hat -> F, with beta1 = 2p, beta2 = p^2 so that the error poles are the
/// roots of s^2 + beta1 s + beta2 = (s + p)^2 and F_hat/F = p^2/(s + p)^2.
///
/// Discretisation: the observer is linear, z' = A z + B_v x2 + B_u u with
/// A = [[-beta1, -1/b], [b beta2, 0]] (double eigenvalue -p), so it is discretised exactly for
/// the voltage held over each sample (ZOH) and the velocity linear between samples (FOH):
/// Phi = exp(A dt) = e^{-p dt} (I + (A + p I) dt), input matrices from M = int_0^dt e^{A s} ds
/// and Q = int_0^dt s e^{A s} ds (double_pole.hpp), computed once in double.
/// Discrete error poles are exp(-p dt) (double). Requires p dt <= 1.
/// `step(sample, dt)` does the same over an interval of its own length (irregular sampling),
/// the coefficients recomputed for it (fixed-size Eigen types: no heap).

#include <Eigen/Core>

#include "double_pole.hpp"
#include "model.hpp"
#include "sample.hpp"

namespace servo_uio {

/// @brief Extended state observer (12), corrected (erratum 3):
/// z1' = (a x2 + u - z2)/b - 2p (z1 - x2), z2' = b p^2 (z1 - x2), F_hat = z2 [N], so that
/// F_hat/F = p^2/(s + p)^2; one parameter, the double observer pole p [rad/s].
template <typename Scalar>
class Eso {
 public:
  using Matrix2 = Eigen::Matrix<Scalar, 2, 2>;
  using Vector2 = Eigen::Matrix<Scalar, 2, 1>;

  struct Params {
    Scalar a{Scalar(-123)};   ///< viscous coefficient of the model [N s/m]
    Scalar b{Scalar(0.69)};   ///< mass of the model [kg]
    Scalar p{Scalar(1000)};   ///< observer pole (double) [rad/s]
    Scalar dt{Scalar(1e-5)};  ///< sample time [s]
  };

  static Status validate(const Params& prm) noexcept {
    const Status m = validate_model(prm.a, prm.b, prm.dt);
    if (!m) return m;
    if (!is_positive(prm.p)) return Status::invalid("p", "finite and > 0");
    if (prm.p * prm.dt > Scalar(1)) return Status::invalid("dt", "<= 1/p (the observer must span at least one sample)");
    return Status::success();
  }

  explicit Eso(const Params& prm = Params{}) noexcept { set_params(prm); }

  Status set_params(const Params& prm) noexcept {
    const Status s = validate(prm);
    if (!s) return s;
    params_ = prm;
    const Coefficients c = Coefficients::make(prm, prm.dt);
    transition_ = c.transition;
    velocity_previous_ = c.velocity_previous;
    velocity_current_ = c.velocity_current;
    voltage_ = c.voltage;
    reset();
    return s;
  }

  void reset() noexcept {
    state_.setZero();
    previous_velocity_ = Scalar(0);
  }

  Scalar step(const Sample<Scalar>& s) noexcept {
    state_ = transition_ * state_ + velocity_previous_ * previous_velocity_ + velocity_current_ * s.velocity +
             voltage_ * s.voltage;
    previous_velocity_ = s.velocity;
    return state_(1);
  }

  /// Advances over an interval of length `dt` (its own exact discretisation, recomputed: exp
  /// and the moment series, no heap); F_hat is `estimate()`. Refused (state unchanged, Status
  /// naming "dt") unless 0 < dt <= max_interval() = 1/p.
  Status step(const Sample<Scalar>& s, Scalar dt) noexcept {
    const Status st = check_interval(dt);
    if (!st) return st;
    const Coefficients c = Coefficients::make(params_, dt);
    state_ = c.transition * state_ + c.velocity_previous * previous_velocity_ + c.velocity_current * s.velocity +
             c.voltage * s.voltage;
    previous_velocity_ = s.velocity;
    return st;
  }

  Status check_interval(Scalar dt) const noexcept {
    if (!is_positive(dt)) return Status::invalid("dt", "finite and > 0");
    // against max_interval() itself, not p dt <= 1: one ulp past 1/p can round to p dt = 1 and
    // would be accepted, beyond "the longest interval accepted"
    if (dt > max_interval()) return Status::invalid("dt", "<= 1/p (split a longer interval)");
    return Status::success();
  }
  /// The longest interval `step(sample, dt)` accepts: 1/p.
  Scalar max_interval() const noexcept { return Scalar(1) / params_.p; }

  Scalar estimate() const noexcept { return state_(1); }
  /// z1, the observer's estimate of the velocity x2.
  Scalar velocity_estimate() const noexcept { return state_(0); }
  /// The discrete transition matrix Phi = exp(A dt) (eigenvalues exp(-p dt)).
  const Matrix2& transition() const noexcept { return transition_; }
  const Params& params() const noexcept { return params_; }

 private:
  /// The discretisation over one interval dt (in double, rounded once).
  struct Coefficients {
    Matrix2 transition;
    Vector2 velocity_previous;
    Vector2 velocity_current;
    Vector2 voltage;

    static Coefficients make(const Params& prm, Scalar dt_s) noexcept {
      const double a = static_cast<double>(prm.a);
      const double b = static_cast<double>(prm.b);
      const double p = static_cast<double>(prm.p);
      const double dt = static_cast<double>(dt_s);
      const double beta1 = 2.0 * p;
      const double beta2 = p * p;
      // A = [[-beta1, -1/b], [b beta2, 0]]; N = A + p I.
      const double n[2][2] = {{p - beta1, -1.0 / b}, {b * beta2, p}};
      const DoublePoleDiscretisation d = DoublePoleDiscretisation::make(n, p, dt);
      const double bv[2] = {a / b + beta1, -b * beta2};  // velocity column of B
      const double bu[2] = {1.0 / b, 0.0};               // voltage column of B
      double vp[2], vc[2], vu[2];
      d.ramp(bv, vp, vc);
      d.held(bu, vu);
      Coefficients c;
      for (int i = 0; i < 2; ++i) {
        for (int j = 0; j < 2; ++j) c.transition(i, j) = static_cast<Scalar>(d.phi[i][j]);
        c.velocity_previous(i) = static_cast<Scalar>(vp[i]);
        c.velocity_current(i) = static_cast<Scalar>(vc[i]);
        c.voltage(i) = static_cast<Scalar>(vu[i]);
      }
      return c;
    }
  };

  Params params_{};
  Matrix2 transition_{Matrix2::Zero()};
  Vector2 velocity_previous_{Vector2::Zero()};
  Vector2 velocity_current_{Vector2::Zero()};
  Vector2 voltage_{Vector2::Zero()};
  Vector2 state_{Vector2::Zero()};
  Scalar previous_velocity_{0};
};

}  // namespace servo_uio
