#pragma once
/// @file reverse_filter.hpp
/// @brief The backward (anti-causal) pass of a zero-phase smoother: `order` cascaded first-order
/// low-passes 1/(tau s + 1) run from the end of the record to its start.
///
/// An estimator whose estimate is F/(tau s + 1)^order (the UIO (5): order 1, tau = k; the
/// position-form UIO: order 2; the NDO: order 1, tau = 1/L; the ESO: order 2, tau = 1/p), run
/// forward and then through this pass backward in time, gives F filtered by
/// |1/(j w tau + 1)|^(2 order): zero phase (docs/replay.md, "Zero-lag estimate: --smooth").
///
/// Each stage is the exact discretisation for an input linear between samples (first-order
/// hold, FirstOrderFilter::update_ramp) over each interval's own length: stepping from sample
/// n+1 back to n over h = t_{n+1} - t_n,
///   y_n = pole y_{n+1} + (c - pole) f_{n+1} + (1 - c) f_n,  pole = exp(-h/tau),
///   c = (tau/h)(1 - pole),
/// so irregular timing is handled per interval, and any interval length is exact for a linear
/// input (no limit on h). The pass starts (at the last sample of a segment) at rest at the
/// value there: y = f, for every stage (no start-up transient at the record's end).

#include "first_order_filter.hpp"
#include "status.hpp"

namespace servo_uio {

template <typename Scalar>
class ReverseFilter {
 public:
  static constexpr int max_order = 2;

  struct Params {
    Scalar tau{Scalar(1e-3)};  ///< time constant of each stage [s]
    int order{1};              ///< number of cascaded stages, 1 or 2
  };

  static Status validate(const Params& p) noexcept {
    if (!is_positive(p.tau)) return Status::invalid("tau", "finite and > 0");
    if (p.order < 1 || p.order > max_order) return Status::invalid("order", "1 or 2");
    return Status::success();
  }

  explicit ReverseFilter(const Params& p = Params{}) noexcept { set_params(p); }

  Status set_params(const Params& p) noexcept {
    const Status s = validate(p);
    if (!s) return s;
    params_ = p;
    reset();
    return s;
  }

  /// Forgets the state: the next sample starts a segment (the pass restarts at rest there).
  void reset() noexcept { started_ = false; }

  /// Steps back to a sample with value `f`; `h` is the interval from this sample to the one
  /// stepped before (the later one), ignored at the start of a segment. Returns the output.
  Scalar step(Scalar f, Scalar h) noexcept {
    if (!started_) {
      for (int i = 0; i < params_.order; ++i) y_[i] = f;
      input_ = f;
      started_ = true;
      return f;
    }
    if (!(h == h_)) {  // coefficients cached for a regular record: one exp per distinct interval
      c_ = FirstOrderFilter<Scalar>::Coefficients::make(h, params_.tau);
      h_ = h;
    }
    Scalar previous = input_, current = f;
    for (int i = 0; i < params_.order; ++i) {
      const Scalar before = y_[i];
      y_[i] = c_.pole * before + c_.ramp_previous * previous + c_.ramp_current * current;
      previous = before;
      current = y_[i];
    }
    input_ = f;
    return y_[params_.order - 1];
  }

  bool started() const noexcept { return started_; }
  const Params& params() const noexcept { return params_; }

 private:
  Params params_{};
  typename FirstOrderFilter<Scalar>::Coefficients c_{};
  Scalar h_{Scalar(-1)};
  Scalar y_[max_order]{};
  Scalar input_{0};
  bool started_{false};
};

}  // namespace servo_uio
