// ReverseFilter (reverse_filter.hpp), the backward pass of replay --smooth, against the closed
// form of the anti-causal 1/(1 - tau s) on a ramp f = t started at rest at the record's end T:
//   -tau y' + y = t, y(T) = T  =>  y(t) = t + tau - tau e^{(t - T)/tau}
// (the first-order hold is exact for a ramp), on a regular and an irregular clock; a constant
// passes unchanged through two stages; the parameters are validated.
#include <cmath>

#include <servo_uio/reverse_filter.hpp>

#include "check.hpp"

using servo_uio::ReverseFilter;

template <typename Scalar>
void ramp(bool irregular, double tol) {
  const double tau = 1e-3;
  ReverseFilter<Scalar> f({Scalar(tau), 1});
  double t[400];
  t[0] = 0.0;
  for (int n = 1; n < 400; ++n) t[n] = t[n - 1] + 1e-4 * (irregular ? 1.0 + 0.4 * std::sin(1.7 * n) : 1.0);
  const double end = t[399];
  double h = 0.0;
  for (int n = 399; n >= 0; --n) {
    const Scalar y = f.step(static_cast<Scalar>(t[n]), static_cast<Scalar>(h));
    CHECK_NEAR(y, t[n] + tau - tau * std::exp((t[n] - end) / tau), tol);
    if (n > 0) h = t[n] - t[n - 1];
  }
}

template <typename Scalar>
void constant_two_stages(double tol) {
  ReverseFilter<Scalar> f({Scalar(2e-3), 2});
  for (int n = 0; n < 100; ++n) CHECK_NEAR(f.step(Scalar(3.5), Scalar(1e-4)), 3.5, tol);
  f.reset();
  CHECK(!f.started());
  CHECK_NEAR(f.step(Scalar(-1), Scalar(1e-4)), -1.0, 0.0);  // restarts at rest at the new value
}

int main() {
  ramp<double>(false, 1e-12);
  ramp<double>(true, 1e-12);
  ramp<float>(true, 2e-6);
  constant_two_stages<double>(1e-12);
  constant_two_stages<float>(1e-5);
  using P = ReverseFilter<double>::Params;
  CHECK(ReverseFilter<double>::validate(P{1e-3, 1}));
  CHECK(!ReverseFilter<double>::validate(P{0.0, 1}));
  CHECK(!ReverseFilter<double>::validate(P{1e-3, 3}));
  CHECK(!ReverseFilter<double>::validate(P{1e-3, 0}));
  return servo_uio_test::finish("test_reverse_filter");
}
