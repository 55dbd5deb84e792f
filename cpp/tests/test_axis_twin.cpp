// AxisTwin (axis_twin.hpp) in float and double: the closed-form stop under Coulomb friction,
// stick below the breakaway level, slip above it, the force per direction, validation, noexcept.
#include <servo_uio/axis_twin.hpp>

#include <type_traits>

#include "check.hpp"

using namespace servo_uio;

template <typename Scalar>
void stop_and_stick(double tol) {
  using Twin = AxisTwin<Scalar>;
  typename Twin::Params p;
  p.a = Scalar(0);
  p.b = Scalar(2);
  p.coulomb_positive = p.coulomb_negative = Scalar(8);
  Twin twin(p);
  static_assert(noexcept(twin.step(Scalar(0), Scalar(1e-3))), "step must be noexcept");
  static_assert(std::is_trivially_copyable<Twin>::value, "no heap, no virtuals: a plain value");
  // b v' = -Fc from v0 = 0.3: stops at t* = b v0 / Fc = 75 ms, x* = v0 t*/2 = 11.25 mm.
  twin.reset({Scalar(0), Scalar(0.3)});
  for (int i = 0; i < 200; ++i) twin.step(Scalar(0), Scalar(1e-3));
  CHECK_NEAR(twin.state().position, 0.01125, tol);
  CHECK(twin.state().velocity == Scalar(0));
  // below the breakaway level (|u| <= Fc): held, no creep, no chattering
  const Scalar x_rest = twin.state().position;
  for (int i = 0; i < 100; ++i) twin.step(Scalar(7.9), Scalar(1e-3));
  CHECK(twin.state().position == x_rest && twin.state().velocity == Scalar(0));
  // above it: slips with b v' = u - Fc, v(0.1 s) = 0.1 (10 - 8) / 2
  for (int i = 0; i < 100; ++i) twin.step(Scalar(10), Scalar(1e-3));
  CHECK_NEAR(twin.state().velocity, 0.1, 10 * tol);
  CHECK_NEAR(twin.state().position - x_rest, 0.5 * 1.0 * 0.01, tol);
}

template <typename Scalar>
void force_per_direction() {
  typename AxisTwin<Scalar>::Params p;
  p.coulomb_positive = Scalar(6);
  p.coulomb_negative = Scalar(10);
  p.viscous_positive = Scalar(5);
  p.viscous_negative = Scalar(-4);
  p.offset = Scalar(0.5);
  AxisTwin<Scalar> twin(p);
  CHECK_NEAR(twin.friction(Scalar(0.1)), 6 + 0.5 + 0.5, 1e-5);
  CHECK_NEAR(twin.friction(Scalar(-0.1)), -10 + 0.4 + 0.5, 1e-5);
  CHECK_NEAR(twin.friction(Scalar(0)), 0.5, 1e-6);
}

void validation() {
  AxisTwin<double>::Params p;
  p.b = 0;
  CHECK(!AxisTwin<double>::validate(p));
  p.b = 1;
  p.coulomb_positive = -1;
  CHECK(!AxisTwin<double>::validate(p));
  p.coulomb_positive = 1;
  p.static_excess = -2;  // F_s = F_c + Delta < 0
  CHECK(!AxisTwin<double>::validate(p));
  p.static_excess = 0;
  p.substeps = 0;
  CHECK(!AxisTwin<double>::validate(p));
  p.substeps = 4;
  CHECK(static_cast<bool>(AxisTwin<double>::validate(p)));
  AxisTwin<double> twin(p);
  AxisTwin<double>::Params bad = p;
  bad.b = -1;
  CHECK(!twin.set_params(bad));
  CHECK(twin.params().b == 1.0);  // kept
}

int main() {
  stop_and_stick<double>(1e-12);
  stop_and_stick<float>(2e-6);
  force_per_direction<double>();
  force_per_direction<float>();
  validation();
  return servo_uio_test::finish("test_axis_twin");
}
