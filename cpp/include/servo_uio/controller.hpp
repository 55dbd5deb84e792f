#pragma once
/// @file controller.hpp
/// @brief Tracking controller (22) with the errata 1-2 of docs/paper.md.
///
/// e = x1 - x1d, e' = x2 - x1d', p = e' + k2 e (20, corrected), and
/// @f[ u = -k_1 p + \hat F - a x_2 - b (k_2 \dot e - \ddot x_{1d}) @f]
/// so that b p' = -k1 p - e_F with e_F = F - F_hat (23). The estimate may come from any
/// estimator, or be 0 (no compensation).
///
/// Optional position feed-forward: a known position force F_ff(x) (gravity, cogging: a
/// PositionForce map evaluated at the measured position) is added to the input like the
/// estimate, u += F_ff(x1), so that e_F = F - F_hat - F_ff. The estimator must then estimate
/// F - F_ff, the rest: ClosedLoop feeds it the voltage less the feed-forward (u - F_ff), as
/// `servo-cli replay --compensate-model` does. 0 (the default) changes nothing: the sum is the
/// same to the bit.

#include "model.hpp"
#include "reference.hpp"

namespace servo_uio {

/// The terms of (22), for logging: command = feedback + compensation + position_feedforward +
/// damping + feedforward.
template <typename Scalar>
struct ControlTerms {
  Scalar tracking_error{0};    ///< e = x1 - x1d [m]
  Scalar sliding_variable{0};  ///< p = e' + k2 e [m/s]
  Scalar feedback{0};          ///< -k1 p [V]
  Scalar compensation{0};      ///< F_hat [V]
  Scalar position_feedforward{0};  ///< F_ff(x1), the known position force fed forward [V] (0 without)
  Scalar damping{0};           ///< -a x2 [V]
  Scalar feedforward{0};       ///< -b (k2 e' - x1d'') [V]
  Scalar command{0};           ///< u [V]
};

/// @brief Tracking controller (22) with errata 1-2: e = x1 - x1d, p = e' + k2 e (20),
/// u = -k1 p + F_hat - a x2 - b (k2 e' - x1d'') [V], which leaves b p' = -k1 p - e_F (23);
/// gains k1 [V s/m] and k2 [1/s].
template <typename Scalar>
class TrackingController {
 public:
  struct Params {
    Scalar a{Scalar(-123)};  ///< model [N s/m]
    Scalar b{Scalar(0.69)};  ///< model [kg]
    Scalar k1{Scalar(2)};    ///< feedback gain [V s/m]
    Scalar k2{Scalar(500)};  ///< error-surface gain [1/s]
  };

  static Status validate(const Params& p) noexcept {
    if (!is_finite(p.a)) return Status::invalid("a", "finite");
    if (!is_positive(p.b)) return Status::invalid("b", "finite and > 0 (the moving mass)");
    if (!is_positive(p.k1)) return Status::invalid("k1", "finite and > 0");
    if (!is_positive(p.k2)) return Status::invalid("k2", "finite and > 0");
    return Status::success();
  }

  explicit TrackingController(const Params& p = Params{}) noexcept { set_params(p); }

  Status set_params(const Params& p) noexcept {
    const Status s = validate(p);
    if (s) params_ = p;
    return s;
  }

  /// Control law (22) at one sample: measured position and velocity, the reference, F_hat and
  /// the position feed-forward F_ff(x1) (0: none).
  ControlTerms<Scalar> step(Scalar position, Scalar velocity, const ReferencePoint<Scalar>& ref,
                            Scalar force_estimate, Scalar position_feedforward = Scalar(0)) const noexcept {
    ControlTerms<Scalar> t;
    const Scalar e = position - ref.position;
    const Scalar de = velocity - ref.velocity;
    t.tracking_error = e;
    t.sliding_variable = de + params_.k2 * e;
    t.feedback = -params_.k1 * t.sliding_variable;
    t.compensation = force_estimate;
    t.position_feedforward = position_feedforward;
    t.damping = -params_.a * velocity;
    t.feedforward = -params_.b * (params_.k2 * de - ref.acceleration);
    t.command = t.feedback + t.compensation + t.position_feedforward + t.damping + t.feedforward;
    return t;
  }

  const Params& params() const noexcept { return params_; }

 private:
  Params params_{};
};

}  // namespace servo_uio
