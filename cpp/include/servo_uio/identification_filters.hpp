#pragma once
/// @file identification_filters.hpp
/// @brief The double-pole filter chain of the position-form UIO, on its own, for
/// identification: y1 = x/(ks+1), y2 = y1/(ks+1), from which
///   H x = y2,   s H x = (y1 - y2)/k,   s^2 H x = (x - 2 y1 + y2)/k^2,   H = 1/(ks+1)^2,
/// exactly: nothing is differentiated (identification by filtering, docs/identify.md).
///
/// Discretisation: exact (double_pole.hpp); the input is either taken linear between samples
/// (`Hold::linear`, first-order hold: positions, regressors evaluated at the samples) or held
/// over the interval that ends at the sample (`Hold::zero`, zero-order hold: the voltage
/// u_{n-1}, docs/design.md). The state carries across calls to `step`, so a log is filtered in
/// chunks. Requires dt <= k (p dt <= 1 of the series in double_pole.hpp).
///
/// Irregular sampling: `discretise(k, dt)` gives the exact coefficients of one interval of its
/// own length (both holds from one discretisation) and `step(x, interval)` advances over it, so
/// a chain follows a jittered clock exactly (the position linear, the voltage held over each
/// interval, as the estimators' `step(sample, dt)`). Intervals up to `kMaxIntervalRatio` k are
/// accepted there: the moment series of double_pole.hpp converges for any p dt, and for
/// p dt <= 2 its 24 terms are exact to rounding (the last term is below 2^24/24! = 3e-17).

#include "double_pole.hpp"
#include "scalar.hpp"
#include "status.hpp"

namespace servo_uio {

template <typename Scalar>
class DoublePoleChain {
 public:
  enum class Hold { linear, zero };

  struct Params {
    Scalar k{Scalar(1e-3)};   ///< filter constant [s]
    Scalar dt{Scalar(1e-4)};  ///< sample time [s]
    Hold hold{Hold::linear};
  };

  /// The exact transition and input gains of one interval (zero hold: previous gain 0).
  struct Interval {
    Scalar phi[2][2]{};
    Scalar previous_gain[2]{};
    Scalar current_gain[2]{};
  };

  /// The longest interval, in units of k, that `discretise` and `step(x, interval)` accept.
  static constexpr double kMaxIntervalRatio = 2.0;

  /// True when `dt` is an interval `discretise(k, dt)` accepts: 0 < dt <= kMaxIntervalRatio k.
  static bool interval_ok(Scalar k, Scalar dt) noexcept {
    return is_positive(dt) && static_cast<double>(dt) <= kMaxIntervalRatio * static_cast<double>(k);
  }

  /// The coefficients over an interval of length `dt` for both holds, from one discretisation
  /// (in double, rounded once). Requires `interval_ok(k, dt)` (not checked here: no branch in
  /// the per-sample loop; callers check once per array).
  static void discretise(Scalar k_s, Scalar dt, Interval& linear, Interval& held) noexcept {
    const double k = static_cast<double>(k_s);
    // y' = A y + B x with A = [[-1/k, 0], [1/k, -1/k]], B = [1/k, 0]: N = A + I/k.
    const double n[2][2] = {{0.0, 0.0}, {1.0 / k, 0.0}};
    const DoublePoleDiscretisation d = DoublePoleDiscretisation::make(n, 1.0 / k, static_cast<double>(dt));
    const double bx[2] = {1.0 / k, 0.0};
    double gp[2], gc[2], gh[2];
    d.ramp(bx, gp, gc);
    d.held(bx, gh);
    for (int i = 0; i < 2; ++i) {
      for (int j = 0; j < 2; ++j) linear.phi[i][j] = held.phi[i][j] = static_cast<Scalar>(d.phi[i][j]);
      linear.previous_gain[i] = static_cast<Scalar>(gp[i]);
      linear.current_gain[i] = static_cast<Scalar>(gc[i]);
      held.previous_gain[i] = Scalar(0);
      held.current_gain[i] = static_cast<Scalar>(gh[i]);
    }
  }

  static Status validate(const Params& p) noexcept {
    if (!is_positive(p.dt)) return Status::invalid("dt", "finite and > 0");
    if (!is_positive(p.k)) return Status::invalid("k", "finite and > 0");
    if (p.dt > p.k) return Status::invalid("k", ">= dt");
    return Status::success();
  }

  explicit DoublePoleChain(const Params& p = Params{}) noexcept { set_params(p); }

  Status set_params(const Params& p) noexcept {
    const Status s = validate(p);
    if (!s) return s;
    params_ = p;
    Interval linear, held;
    discretise(p.k, p.dt, linear, held);
    fixed_ = p.hold == Hold::linear ? linear : held;
    reset(Scalar(0));
    return s;
  }

  /// The state of a filter whose input has rested at `value` (y1 = y2 = value).
  void reset(Scalar value) noexcept {
    y_[0] = y_[1] = value;
    previous_ = value;
  }

  /// Advances one sample with the input `x` at this sample (linear hold: the input ramps from
  /// the previous sample's value to `x`; zero hold: `x` was held over the interval).
  void step(Scalar x) noexcept { step(x, fixed_); }

  /// Advances over an interval of its own length: `interval` from `discretise(k, dt)` (the
  /// `linear` or the `held` one, as the chain's hold).
  void step(Scalar x, const Interval& c) noexcept {
    const Scalar y0 = c.phi[0][0] * y_[0] + c.phi[0][1] * y_[1] + c.previous_gain[0] * previous_ + c.current_gain[0] * x;
    const Scalar y1 = c.phi[1][0] * y_[0] + c.phi[1][1] * y_[1] + c.previous_gain[1] * previous_ + c.current_gain[1] * x;
    y_[0] = y0;
    y_[1] = y1;
    previous_ = x;
  }

  /// y1 = x/(ks+1) and y2 = x/(ks+1)^2 after the last step.
  Scalar first() const noexcept { return y_[0]; }
  Scalar second() const noexcept { return y_[1]; }
  /// s/(ks+1)^2 x = (y1 - y2)/k.
  Scalar derivative() const noexcept { return (y_[0] - y_[1]) / params_.k; }
  /// s^2/(ks+1)^2 x = (x - 2 y1 + y2)/k^2, as ((x - y1) - (y1 - y2))/k^2 (differences of close
  /// numbers first).
  Scalar second_derivative() const noexcept {
    return ((previous_ - y_[0]) - (y_[0] - y_[1])) / (params_.k * params_.k);
  }
  const Params& params() const noexcept { return params_; }
  /// The discrete transition phi (2x2) and the input gains of the previous and the current
  /// sample (zero hold: previous = 0), for batch kernels that run many chains at once.
  Scalar transition(int i, int j) const noexcept { return fixed_.phi[i][j]; }
  Scalar previous_gain(int i) const noexcept { return fixed_.previous_gain[i]; }
  Scalar current_gain(int i) const noexcept { return fixed_.current_gain[i]; }

 private:
  Params params_{};
  Interval fixed_{};  ///< the coefficients of params_.dt
  Scalar y_[2]{};
  Scalar previous_{0};
};

}  // namespace servo_uio
