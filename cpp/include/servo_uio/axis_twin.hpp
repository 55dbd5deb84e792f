#pragma once
/// @file axis_twin.hpp
/// @brief The identified axis simulated from a state: the digital twin of `servo-cli twin`.
///
/// The model of `servo-cli identify` (docs/identify.md):
/// @f[ b x'' = a x' + u - F_f(x') - F_p(x) @f]
/// with the friction, per direction s = sign(x'),
/// @f[ F_f(v) = s \left[F_{c,s} + \Delta_s e^{-(v/v_s)^2}\right] + B_s v + \mathrm{offset} @f]
/// (coulomb: F_c+ = F_c- = F_c, Delta = 0, B = 0; stribeck: Delta = F_s - F_c; asymmetric:
/// F_c+/-, B_s = Fv_s + a, offset 0; servo_cli.common.model_force mirrors it) and the position
/// force F_p(x), a sum of PositionForceMap terms (the model file's ripple is one such term).
///
/// Friction at standstill: event-located reversals with a stick phase (no chattering). Between
/// events the direction s is fixed, so the right-hand side is smooth and RK4 keeps its order:
/// - moving (s = +-1): an RK4 step of length h; if the velocity ends on the other side of 0
///   (s v <= 0), the instant tau in (0, h] where the RK4 step of length tau ends at v = 0 is
///   located (Illinois regula falsi on v(tau), to |v| <= velocity_tolerance or 60 iterations),
///   the state is taken there with v = 0 exactly, and the step goes on from stick;
/// - stuck (v = 0): the applied force less the position force, u_net = u - F_p(x) - offset,
///   is held by static friction while -F_s- <= u_net <= F_s+ (F_s = F_c + Delta, the breakaway
///   level per direction): then x is held and v stays 0 to the end of the step (u is constant
///   over a step and x does not move, so stick cannot end within it); otherwise the axis slips
///   in the direction of u_net.
/// At most `max_events` (4) direction changes per RK4 step; a step needing more (not seen at
/// physical parameters) ends stuck. The input is held over each interval (zero-order hold);
/// each interval's length is given (a log's own intervals), split into `substeps` RK4 steps.
///
/// Closed loop: the EMPS drive's cascaded P-P loop, `voltage = kv (kp (r - x) - x')`, the plant
/// input `u = gain voltage`, evaluated at each sample from the simulated state and held over
/// the interval (`pp_voltage`); the paper's controller (22) is `TrackingController`
/// (controller.hpp), composed with the twin by the bindings' `simulate_tracking`.

#include <cmath>
#include <cstdint>

#include "disturbance.hpp"
#include "scalar.hpp"
#include "status.hpp"

namespace servo_uio {

/// The axis state: position [m or rad], velocity [m/s or rad/s].
template <typename Scalar>
struct TwinState {
  Scalar position{0};
  Scalar velocity{0};
};

/// @brief The identified axis (plant, friction with stick, position force), integrated from a
/// state with the input held over each interval. Params are validated once (`set_params`);
/// `step` is noexcept, no heap.
template <typename Scalar, int Terms = kPositionForceTerms, int Harmonics = kPositionForceHarmonics>
class AxisTwin {
 public:
  using Force = PositionForce<Scalar, Terms, Harmonics>;

  struct Params {
    Scalar a{Scalar(0)};                  ///< [N s/m], the plant's viscous term (a <= 0 damps)
    Scalar b{Scalar(1)};                  ///< [kg or kg m^2], > 0
    Scalar coulomb_positive{Scalar(0)};   ///< F_c+ [N], >= 0
    Scalar coulomb_negative{Scalar(0)};   ///< F_c- [N], >= 0
    Scalar static_excess{Scalar(0)};      ///< Delta = F_s - F_c [N] (Stribeck), F_c+- + Delta >= 0
    Scalar stribeck_velocity{Scalar(1)};  ///< v_s [m/s], > 0
    Scalar viscous_positive{Scalar(0)};   ///< B+ [N s/m], in F for v > 0
    Scalar viscous_negative{Scalar(0)};   ///< B- [N s/m], in F for v < 0
    Scalar offset{Scalar(0)};             ///< [N], in F at every velocity
    Force position_force{};               ///< F_p(x)
    std::int32_t substeps{1};             ///< RK4 steps per interval, 1 .. 100000
    Scalar velocity_tolerance{Scalar(1e-12)};  ///< |v| at a located reversal [m/s], > 0
  };

  static constexpr int max_events = 4;

  static Status validate(const Params& p) noexcept {
    if (!is_finite(p.a)) return Status::invalid("a", "finite");
    if (!is_positive(p.b)) return Status::invalid("b", "finite and > 0");
    if (!is_finite(p.coulomb_positive) || p.coulomb_positive < Scalar(0))
      return Status::invalid("coulomb_positive", "finite and >= 0");
    if (!is_finite(p.coulomb_negative) || p.coulomb_negative < Scalar(0))
      return Status::invalid("coulomb_negative", "finite and >= 0");
    if (!is_finite(p.static_excess) || p.coulomb_positive + p.static_excess < Scalar(0) ||
        p.coulomb_negative + p.static_excess < Scalar(0))
      return Status::invalid("static_excess", "finite, with F_c + Delta >= 0 in both directions");
    if (!is_positive(p.stribeck_velocity)) return Status::invalid("stribeck_velocity", "finite and > 0");
    if (!is_finite(p.viscous_positive)) return Status::invalid("viscous_positive", "finite");
    if (!is_finite(p.viscous_negative)) return Status::invalid("viscous_negative", "finite");
    if (!is_finite(p.offset)) return Status::invalid("offset", "finite");
    if (p.substeps < 1 || p.substeps > 100000) return Status::invalid("substeps", "an integer in [1, 100000]");
    if (!is_positive(p.velocity_tolerance)) return Status::invalid("velocity_tolerance", "finite and > 0");
    return p.position_force.validate();
  }

  AxisTwin() noexcept = default;
  explicit AxisTwin(const Params& p) noexcept { set_params(p); }

  /// Validates and stores `p`; on failure the twin keeps its old parameters.
  Status set_params(const Params& p) noexcept {
    const Status s = validate(p);
    if (s) params_ = p;
    return s;
  }

  void reset(const TwinState<Scalar>& x = TwinState<Scalar>{}) noexcept { state_ = x; }

  /// The friction F_f(v) (sign(0) = 0: the offset only at standstill).
  Scalar friction(Scalar v) const noexcept { return v > Scalar(0) ? branch(v, 1) : v < Scalar(0) ? branch(v, -1) : params_.offset; }

  /// F(x, v) = F_f(v) + F_p(x), the model's force.
  Scalar force(Scalar x, Scalar v) const noexcept { return friction(v) + params_.position_force(x); }

  /// Integrates over an interval of length dt > 0 with the plant input u held.
  const TwinState<Scalar>& step(Scalar u, Scalar dt) noexcept {
    const Scalar h = dt / static_cast<Scalar>(params_.substeps);
    for (std::int32_t i = 0; i < params_.substeps; ++i) substep(u, h);
    return state_;
  }

  /// The P-P loop's voltage at the current state: kv (kp (r - x) - x').
  Scalar pp_voltage(Scalar reference, Scalar kp, Scalar kv) const noexcept {
    return kv * (kp * (reference - state_.position) - state_.velocity);
  }

  const TwinState<Scalar>& state() const noexcept { return state_; }
  const Params& params() const noexcept { return params_; }

 private:
  Scalar branch(Scalar v, int s) const noexcept {
    const Params& p = params_;
    const Scalar r = v / p.stribeck_velocity;
    const Scalar level = (s > 0 ? p.coulomb_positive : p.coulomb_negative) +
                         (p.static_excess != Scalar(0) ? p.static_excess * std::exp(-r * r) : Scalar(0));
    return (s > 0 ? level : -level) + (s > 0 ? p.viscous_positive : p.viscous_negative) * v + p.offset;
  }

  Scalar accel(Scalar x, Scalar v, Scalar u, int s) const noexcept {
    return (params_.a * v + u - branch(v, s) - params_.position_force(x)) / params_.b;
  }

  /// One RK4 step of length h with the friction branch s fixed.
  TwinState<Scalar> rk4(const TwinState<Scalar>& x, Scalar u, Scalar h, int s) const noexcept {
    const Scalar half = Scalar(0.5) * h;
    const Scalar k1x = x.velocity, k1v = accel(x.position, x.velocity, u, s);
    const Scalar k2x = x.velocity + half * k1v, k2v = accel(x.position + half * k1x, k2x, u, s);
    const Scalar k3x = x.velocity + half * k2v, k3v = accel(x.position + half * k2x, k3x, u, s);
    const Scalar k4x = x.velocity + h * k3v, k4v = accel(x.position + h * k3x, k4x, u, s);
    return {x.position + h / Scalar(6) * (k1x + Scalar(2) * k2x + Scalar(2) * k3x + k4x),
            x.velocity + h / Scalar(6) * (k1v + Scalar(2) * k2v + Scalar(2) * k3v + k4v)};
  }

  /// From standstill: the slip direction (0: stuck) under u at x.
  int slip_direction(Scalar x, Scalar u) const noexcept {
    const Params& p = params_;
    const Scalar net = u - p.position_force(x) - p.offset;
    if (net > p.coulomb_positive + p.static_excess) return 1;
    if (net < -(p.coulomb_negative + p.static_excess)) return -1;
    return 0;
  }

  void substep(Scalar u, Scalar h) noexcept {
    TwinState<Scalar> x = state_;
    Scalar left = h;
    for (int event = 0; event <= max_events && left > Scalar(0); ++event) {
      int s = x.velocity > Scalar(0) ? 1 : x.velocity < Scalar(0) ? -1 : 0;
      if (s == 0) {
        s = slip_direction(x.position, u);
        if (s == 0 || event == max_events) {  // stuck to the end of the step
          x.velocity = Scalar(0);
          break;
        }
      }
      const TwinState<Scalar> end = rk4(x, u, left, s);
      if (Scalar(s) * end.velocity > Scalar(0)) {
        x = end;
        break;
      }
      // A reversal (or a stop) within the step: locate v(tau) = 0 on (0, left].
      Scalar lo = Scalar(0), hi = left;
      Scalar v_lo = x.velocity, v_hi = end.velocity;
      TwinState<Scalar> at = end;
      int side = 0;
      for (int it = 0; it < 60; ++it) {
        Scalar tau = (lo * v_hi - hi * v_lo) / (v_hi - v_lo);
        if (!(tau > lo && tau < hi)) tau = Scalar(0.5) * (lo + hi);
        at = rk4(x, u, tau, s);
        const Scalar v = at.velocity;
        if (std::fabs(v) <= params_.velocity_tolerance || hi - lo <= left * Scalar(1e-14)) {
          hi = tau;
          break;
        }
        if (Scalar(s) * v > Scalar(0)) {
          lo = tau;
          v_lo = v;
          if (side == 1) v_hi *= Scalar(0.5);  // Illinois: halve the stale end
          side = 1;
        } else {
          hi = tau;
          v_hi = v;
          if (side == -1) v_lo *= Scalar(0.5);
          side = -1;
        }
      }
      x.position = at.position;
      x.velocity = Scalar(0);
      left -= hi;
    }
    state_ = x;
  }

  Params params_{};
  TwinState<Scalar> state_{};
};

}  // namespace servo_uio
