#pragma once
/// @file plant.hpp
/// @brief The servo of eq. (1): x1' = x2, b x2' = a x2 + u - F(x1, x2, t), integrated with a
/// fixed-step RK4 with the voltage held over each sample (`substeps` RK4 steps per sample).

#include <cstdint>

#include "disturbance.hpp"
#include "model.hpp"

namespace servo_uio {

template <typename Scalar>
struct PlantState {
  Scalar position{0};  ///< x1 [m]
  Scalar velocity{0};  ///< x2 [m/s]
};

/// @brief The servo (1): x1' = x2, b x2' = a x2 + u - F(x1, x2, t) with F = f_f + f_r + f_p + f_l,
/// integrated by fixed-step RK4 with the voltage u [V] held over each sample; a [N s/m],
/// b [kg], x1 [m], x2 [m/s].
template <typename Scalar>
class Plant {
 public:
  struct Params {
    Scalar a{Scalar(-123)};  ///< [N s/m]
    Scalar b{Scalar(0.69)};  ///< [kg]
    Disturbance<Scalar> disturbance{};
    Scalar dt{Scalar(1e-5)};     ///< sample time (voltage held over it) [s]
    std::int32_t substeps{1};    ///< RK4 steps per sample
  };

  static Status validate(const Params& p) noexcept {
    const Status m = validate_model(p.a, p.b, p.dt);
    if (!m) return m;
    if (p.substeps < 1 || p.substeps > 100000) return Status::invalid("substeps", "an integer in [1, 100000]");
    return p.disturbance.validate();
  }

  explicit Plant(const Params& p = Params{}) noexcept { set_params(p); }

  Status set_params(const Params& p) noexcept {
    const Status s = validate(p);
    if (!s) return s;
    params_ = p;
    h_ = p.dt / static_cast<Scalar>(p.substeps);
    return s;
  }

  void reset(const PlantState<Scalar>& x = PlantState<Scalar>{}) noexcept { state_ = x; }

  /// Acceleration x2' at (x, t) under voltage u.
  Scalar acceleration(const PlantState<Scalar>& x, Scalar u, Scalar t) const noexcept {
    return accelerate(x.velocity, u, params_.disturbance(x.position, x.velocity, t));
  }

  /// Integrates from t to t + dt with u held.
  const PlantState<Scalar>& step(Scalar u, Scalar t) noexcept {
    return step(u, t, params_.disturbance(state_.position, state_.velocity, t));
  }

  /// The same, given F at the start (x(t), t), e.g. already evaluated for a log: the first RK4
  /// stage reuses it. The result is bit-identical to step(u, t).
  const PlantState<Scalar>& step(Scalar u, Scalar t, Scalar force_at_start) noexcept {
    const Disturbance<Scalar>& d = params_.disturbance;
    const Scalar h = h_;
    const Scalar half = Scalar(0.5) * h;
    PlantState<Scalar> x = state_;
    for (std::int32_t i = 0; i < params_.substeps; ++i) {
      const Scalar ti = t + static_cast<Scalar>(i) * h;
      const Scalar f1 = i == 0 ? force_at_start : d(x.position, x.velocity, ti);
      const Scalar k1x = x.velocity;
      const Scalar k1v = accelerate(x.velocity, u, f1);
      const Scalar load_mid = d.load(ti + half);  // the same for the second and third stages
      const PlantState<Scalar> x2{x.position + half * k1x, x.velocity + half * k1v};
      const Scalar k2x = x2.velocity;
      const Scalar k2v = accelerate(x2.velocity, u, d.with_load(x2.position, x2.velocity, load_mid));
      const PlantState<Scalar> x3{x.position + half * k2x, x.velocity + half * k2v};
      const Scalar k3x = x3.velocity;
      const Scalar k3v = accelerate(x3.velocity, u, d.with_load(x3.position, x3.velocity, load_mid));
      const PlantState<Scalar> x4{x.position + h * k3x, x.velocity + h * k3v};
      const Scalar k4x = x4.velocity;
      const Scalar k4v = acceleration(x4, u, ti + h);
      x.position += h / Scalar(6) * (k1x + Scalar(2) * k2x + Scalar(2) * k3x + k4x);
      x.velocity += h / Scalar(6) * (k1v + Scalar(2) * k2v + Scalar(2) * k3v + k4v);
    }
    state_ = x;
    return state_;
  }

  const PlantState<Scalar>& state() const noexcept { return state_; }
  const Params& params() const noexcept { return params_; }

 private:
  Scalar accelerate(Scalar velocity, Scalar u, Scalar force) const noexcept {
    return (params_.a * velocity + u - force) / params_.b;
  }

  Params params_{};
  Scalar h_{0};
  PlantState<Scalar> state_{};
};

}  // namespace servo_uio
