#pragma once
/// @file position_force_map.hpp
/// @brief A force that depends on the position, as a Fourier series in the position:
/// gravity of a pendulum or a robot joint, the cogging of a rotary motor, the ripple of a linear
/// motor.
///
/// @f[ F_p(x) = \sum_{n=1}^{H} A_n \sin(n \omega x + \varphi_n), \quad \omega = 2\pi / P @f]
///
/// with the base period P [m or rad] and H <= N harmonics (N fixed at compile time: no heap).
/// `servo-cli identify --position-force P:H` fits A_n and phi_n (docs/identify.md); the model
/// file holds them, `servo-cli export-firmware` writes them as `constexpr` for this struct.
///
/// Evaluation: the phase theta = omega x is reduced to [0, 2 pi) through the position's
/// remainder r = fmod(x, P) (exact in IEEE arithmetic: no rounding however far x is from 0),
/// plus P when negative, and theta = 2 pi r / P, so that float keeps its resolution far from
/// 0 (x/P - floor(x/P) would lose the fraction's low bits to the product's rounding); then
/// one sin and one cos, and sin(n theta), cos(n theta) by the Chebyshev recurrence
/// s_{n+1} = 2 c_1 s_n - s_{n-1}, c_{n+1} = 2 c_1 c_n - c_{n-1}: 3 libm calls (fmod, sin, cos) and 4 H
/// multiply-adds per evaluation, whatever H. Each harmonic is held as the coefficients of
/// sin(n theta) and cos(n theta): A_n sin(n theta + phi_n) = A_n cos(phi_n) sin(n theta) +
/// A_n sin(phi_n) cos(n theta), computed once in `set_params`.

#include <cmath>

#include "scalar.hpp"
#include "status.hpp"

namespace servo_uio {

/// @brief F_p(x) = sum_{n=1..harmonics} A_n sin(n 2 pi x / P + phi_n) [N or N m]; up to N harmonics.
template <typename Scalar, int N>
class PositionForceMap {
  static_assert(N >= 1, "PositionForceMap needs room for at least one harmonic");

 public:
  static constexpr int capacity = N;

  struct Params {
    Scalar period{Scalar(1)};  ///< base period P [m or rad], > 0
    int harmonics{0};          ///< H, 0 .. N (0: no force)
    Scalar amplitude[N]{};     ///< A_n [N or N m], n = 1 .. H at index n - 1
    Scalar phase[N]{};         ///< phi_n [rad]
  };

  static Status validate(const Params& p) noexcept {
    if (!is_positive(p.period)) return Status::invalid("period", "finite and > 0");
    if (p.harmonics < 0 || p.harmonics > N) return Status::invalid("harmonics", "0 .. N (the map's capacity)");
    for (int i = 0; i < p.harmonics; ++i) {
      if (!is_finite(p.amplitude[i])) return Status::invalid("amplitude", "finite");
      if (!is_finite(p.phase[i])) return Status::invalid("phase", "finite");
    }
    return Status::success();
  }

  PositionForceMap() noexcept = default;
  explicit PositionForceMap(const Params& p) noexcept { set_params(p); }

  /// Validates and stores `p`; on failure the map keeps its old parameters.
  Status set_params(const Params& p) noexcept {
    const Status s = validate(p);
    if (!s) return s;
    params_ = p;
    inverse_period_ = Scalar(1) / p.period;
    for (int i = 0; i < N; ++i) {
      const bool used = i < p.harmonics;
      sin_coefficient_[i] = used ? p.amplitude[i] * std::cos(p.phase[i]) : Scalar(0);
      cos_coefficient_[i] = used ? p.amplitude[i] * std::sin(p.phase[i]) : Scalar(0);
    }
    return s;
  }

  /// The map has no state: `reset()` is there for the shape every component shares.
  void reset() noexcept {}

  /// F_p(x).
  Scalar operator()(Scalar position) const noexcept { return evaluate(position); }

  Scalar evaluate(Scalar position) const noexcept {
    const int h = params_.harmonics;
    if (h == 0) return Scalar(0);
    Scalar r = std::fmod(position, params_.period);  // exact: |r| < P, the sign of x
    if (r < Scalar(0)) r += params_.period;
    const Scalar theta = Scalar(6.283185307179586476925286766559L) * (r * inverse_period_);
    const Scalar s1 = std::sin(theta);
    const Scalar c1 = std::cos(theta);
    const Scalar two_c1 = c1 + c1;
    Scalar s_prev = Scalar(0), c_prev = Scalar(1);  // n = 0
    Scalar s_n = s1, c_n = c1;                       // n = 1
    Scalar sum = sin_coefficient_[0] * s_n + cos_coefficient_[0] * c_n;
    for (int i = 1; i < h; ++i) {
      const Scalar s_next = two_c1 * s_n - s_prev;
      const Scalar c_next = two_c1 * c_n - c_prev;
      s_prev = s_n;
      c_prev = c_n;
      s_n = s_next;
      c_n = c_next;
      sum += sin_coefficient_[i] * s_n + cos_coefficient_[i] * c_n;
    }
    return sum;
  }

  const Params& params() const noexcept { return params_; }
  int harmonics() const noexcept { return params_.harmonics; }
  Scalar period() const noexcept { return params_.period; }

 private:
  Params params_{};
  Scalar inverse_period_{Scalar(1)};
  Scalar sin_coefficient_[N]{};
  Scalar cos_coefficient_[N]{};
};

}  // namespace servo_uio
