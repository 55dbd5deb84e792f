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
    const double k = static_cast<double>(p.k);
    // y' = A y + B x with A = [[-1/k, 0], [1/k, -1/k]], B = [1/k, 0]: N = A + I/k.
    const double n[2][2] = {{0.0, 0.0}, {1.0 / k, 0.0}};
    const DoublePoleDiscretisation d = DoublePoleDiscretisation::make(n, 1.0 / k, static_cast<double>(p.dt));
    const double bx[2] = {1.0 / k, 0.0};
    double gp[2], gc[2], gh[2];
    d.ramp(bx, gp, gc);
    d.held(bx, gh);
    for (int i = 0; i < 2; ++i) {
      for (int j = 0; j < 2; ++j) phi_[i][j] = static_cast<Scalar>(d.phi[i][j]);
      if (p.hold == Hold::linear) {
        previous_gain_[i] = static_cast<Scalar>(gp[i]);
        current_gain_[i] = static_cast<Scalar>(gc[i]);
      } else {  // held: the whole interval sees the sample's input
        previous_gain_[i] = Scalar(0);
        current_gain_[i] = static_cast<Scalar>(gh[i]);
      }
    }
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
  void step(Scalar x) noexcept {
    const Scalar y0 = phi_[0][0] * y_[0] + phi_[0][1] * y_[1] + previous_gain_[0] * previous_ + current_gain_[0] * x;
    const Scalar y1 = phi_[1][0] * y_[0] + phi_[1][1] * y_[1] + previous_gain_[1] * previous_ + current_gain_[1] * x;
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
  Scalar transition(int i, int j) const noexcept { return phi_[i][j]; }
  Scalar previous_gain(int i) const noexcept { return previous_gain_[i]; }
  Scalar current_gain(int i) const noexcept { return current_gain_[i]; }

 private:
  Params params_{};
  Scalar phi_[2][2]{};
  Scalar previous_gain_[2]{};
  Scalar current_gain_[2]{};
  Scalar y_[2]{};
  Scalar previous_{0};
};

}  // namespace servo_uio
