// DoublePoleChain (identification_filters.hpp) against closed forms: the chain H = 1/(ks+1)^2
// with a ramp x = t (linear hold is exact for it) and a held unit step.
//   H t = t - 2k + (t + 2k) e^{-t/k},  s H t = 1 - (1 + t/k) e^{-t/k},  s^2 H t = (t/k^2) e^{-t/k},
//   H 1(t) = 1 - (1 + t/k) e^{-t/k}.
// Also on an irregular clock (discretise + step(x, interval)).
#include <cmath>

#include <servo_uio/identification_filters.hpp>

#include "check.hpp"

using servo_uio::DoublePoleChain;

template <typename Scalar>
void ramp_and_step(double tol) {
  const double k = 2e-3, dt = 1e-4;
  using Chain = DoublePoleChain<Scalar>;
  Chain ramp({Scalar(k), Scalar(dt), Chain::Hold::linear});
  Chain step({Scalar(k), Scalar(dt), Chain::Hold::zero});
  ramp.reset(Scalar(0));
  step.reset(Scalar(0));
  for (int n = 1; n <= 200; ++n) {
    const double t = n * dt, e = std::exp(-t / k);
    ramp.step(static_cast<Scalar>(t));
    step.step(Scalar(1));
    CHECK_NEAR(ramp.second(), t - 2 * k + (t + 2 * k) * e, tol * k);
    CHECK_NEAR(ramp.derivative(), 1 - (1 + t / k) * e, tol);
    CHECK_NEAR(ramp.second_derivative(), t / (k * k) * e, tol / k);
    CHECK_NEAR(step.second(), 1 - (1 + t / k) * e, tol);
  }
  // the state carries: a rest at 3 stays at 3, with zero derivatives
  Chain rest({Scalar(k), Scalar(dt), Chain::Hold::linear});
  rest.reset(Scalar(3));
  for (int n = 0; n < 50; ++n) rest.step(Scalar(3));
  CHECK_NEAR(rest.second(), 3.0, 10 * tol);
  CHECK_NEAR(rest.derivative(), 0.0, 10 * tol / k);
}

// The same closed forms on an irregular clock: each interval its own discretisation
// (discretise + step(x, interval)), intervals from 0.3 k to the limit 2 k; and a constant
// interval reproduces the fixed-dt chain bit for bit.
template <typename Scalar>
void irregular_ramp_and_step(double tol) {
  const double k = 2e-3;
  using Chain = DoublePoleChain<Scalar>;
  Chain ramp({Scalar(k), Scalar(k), Chain::Hold::linear});
  Chain step({Scalar(k), Scalar(k), Chain::Hold::zero});
  ramp.reset(Scalar(0));
  step.reset(Scalar(0));
  double t = 0.0;
  typename Chain::Interval linear, held;
  for (int n = 1; n <= 300; ++n) {
    const double h = k * (n % 7 == 0 ? Chain::kMaxIntervalRatio : 0.3 + 0.25 * (n % 5));  // 0.3 k .. 2 k
    CHECK(Chain::interval_ok(Scalar(k), Scalar(h)));
    t += static_cast<double>(static_cast<Scalar>(h));
    Chain::discretise(Scalar(k), Scalar(h), linear, held);
    ramp.step(static_cast<Scalar>(t), linear);
    step.step(Scalar(1), held);
    const double e = std::exp(-t / k);
    CHECK_NEAR(ramp.second(), t - 2 * k + (t + 2 * k) * e, tol * k);
    CHECK_NEAR(ramp.derivative(), 1 - (1 + t / k) * e, tol);
    CHECK_NEAR(ramp.second_derivative(), t / (k * k) * e, tol / k);
    CHECK_NEAR(step.second(), 1 - (1 + t / k) * e, tol);
  }
  CHECK(!Chain::interval_ok(Scalar(k), Scalar(k * Chain::kMaxIntervalRatio * 1.001)));
  CHECK(!Chain::interval_ok(Scalar(k), Scalar(0)));
  CHECK(!Chain::interval_ok(Scalar(k), Scalar(-k)));
  // a constant interval: the fixed-dt chain, bit for bit
  const double dt = 1e-4;
  Chain fixed({Scalar(k), Scalar(dt), Chain::Hold::linear}), varying({Scalar(k), Scalar(dt), Chain::Hold::linear});
  Chain::discretise(Scalar(k), Scalar(dt), linear, held);
  for (int n = 1; n <= 50; ++n) {
    const Scalar x = static_cast<Scalar>(std::sin(0.1 * n));
    fixed.step(x);
    varying.step(x, linear);
    CHECK(fixed.first() == varying.first() && fixed.second() == varying.second());
  }
}

int main() {
  ramp_and_step<double>(1e-12);
  ramp_and_step<float>(2e-4);
  irregular_ramp_and_step<double>(1e-12);
  irregular_ramp_and_step<float>(2e-4);
  using Chain = DoublePoleChain<double>;
  CHECK(!Chain::validate({1e-4, 1e-3, Chain::Hold::linear}));  // dt > k
  CHECK(!Chain::validate({0.0, 1e-3, Chain::Hold::linear}));
  CHECK(!Chain::validate({1e-3, -1.0, Chain::Hold::zero}));
  CHECK(static_cast<bool>(Chain::validate({1e-3, 1e-3, Chain::Hold::zero})));
  return servo_uio_test::finish("test_identification_filters");
}
