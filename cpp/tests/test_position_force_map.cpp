// PositionForceMap<Scalar, N> against a direct sum of A_n sin(n 2 pi x / P + phi_n) in long
// double, for float, double and long double maps: harmonics 0, 1 and N, positions near 0,
// negative, and 1e4 periods away (where x/P - floor(x/P) in float would be off by 2 pi 1e-3 per
// harmonic: the fmod reduction keeps the error at a few ulp); the validation; noexcept; the
// PositionForce sum of several maps, the Disturbance's position_force component, and the
// controller's position feed-forward.
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "check.hpp"
#include <servo_uio/servo_uio.hpp>

using namespace servo_uio;

namespace {

constexpr int kN = 8;
const long double kTwoPi = 2.0L * std::acos(-1.0L);

// Deterministic "random" amplitudes and phases in [-1, 1] and [-pi, pi].
long double amplitude_of(int n) { return std::sin(1.7L * n + 0.3L) * (1.0L + 0.25L * n); }
long double phase_of(int n) { return 3.0L * std::sin(2.3L * n - 0.7L); }

template <typename Scalar>
typename PositionForceMap<Scalar, kN>::Params params_of(Scalar period, int harmonics) {
  typename PositionForceMap<Scalar, kN>::Params p;
  p.period = period;
  p.harmonics = harmonics;
  for (int i = 0; i < kN; ++i) {
    p.amplitude[i] = static_cast<Scalar>(amplitude_of(i + 1));
    p.phase[i] = static_cast<Scalar>(phase_of(i + 1));
  }
  return p;
}

// The direct sum in long double, of the map's own (rounded) parameters at the given position.
template <typename Scalar>
long double direct(const typename PositionForceMap<Scalar, kN>::Params& p, Scalar x) {
  long double sum = 0.0L;
  const long double theta = kTwoPi * static_cast<long double>(x) / static_cast<long double>(p.period);
  for (int i = 0; i < p.harmonics; ++i)
    sum += static_cast<long double>(p.amplitude[i]) *
           std::sin(static_cast<long double>(i + 1) * theta + static_cast<long double>(p.phase[i]));
  return sum;
}

template <typename Scalar>
void check_against_direct_sum(const char* name) {
  const long double eps = std::numeric_limits<Scalar>::epsilon();
  // the reference's own rounding: its phase n 2 pi x / P, up to 8 x 2 pi x 1.1e4 rad, is
  // rounded to long double (the long double map, reduced exactly, is below it).
  const long double ref_eps = std::numeric_limits<long double>::epsilon() * 4.0L * kN * kTwoPi * 1.1e4L;
  for (const Scalar period : {Scalar(2 * 3.14159265358979323846L), Scalar(0.032L), Scalar(0.7853981633974483L)}) {
    for (const int h : {0, 1, kN}) {
      const auto p = params_of<Scalar>(period, h);
      PositionForceMap<Scalar, kN> map;
      CHECK(map.set_params(p));
      long double amplitude_sum = 0.0L;
      for (int i = 0; i < h; ++i) amplitude_sum += std::fabs(static_cast<long double>(p.amplitude[i]));
      // phase error ~3 eps per harmonic n (the fraction, 2 pi), the recurrence's growth ~n^2 eps
      const long double tol = amplitude_sum * (16.0L * kN * kN * eps + ref_eps) + 4 * eps;
      double worst = 0;
      for (const long double turns : {0.0L, 0.013L, 0.25L, 0.5L, 0.999L, -0.3L, -1.75L, 3.6L, 1e4L + 0.37L,
                                      -1e4L - 0.61L, 1e4L}) {
        for (int j = 0; j < 7; ++j) {
          const Scalar x = static_cast<Scalar>(turns * static_cast<long double>(period) + 0.0011L * j * period);
          const long double want = direct<Scalar>(p, x);
          const long double got = static_cast<long double>(map.evaluate(x));
          CHECK(static_cast<long double>(map(x)) == got);
          const long double err = std::fabs(got - want);
          if (err > worst) worst = static_cast<double>(err);
          if (!(err <= tol))
            std::fprintf(stderr, "%s P=%g H=%d x=%.17Lg: got %.17Lg want %.17Lg\n", name, static_cast<double>(period), h,
                         static_cast<long double>(x), got, want);
          CHECK(err <= tol);
        }
      }
      if (h == 0) CHECK(worst == 0.0);
      std::printf("%s: P = %.6g, H = %d: worst |error| %.3g (tolerance %.3g)\n", name, static_cast<double>(period), h,
                  worst, static_cast<double>(tol));
    }
  }
}

template <typename Scalar>
void check_validation() {
  using Map = PositionForceMap<Scalar, kN>;
  const Scalar nan = std::numeric_limits<Scalar>::quiet_NaN();
  const Scalar inf = std::numeric_limits<Scalar>::infinity();
  CHECK(Map::validate(params_of<Scalar>(Scalar(1), kN)));
  CHECK(Map::validate(params_of<Scalar>(Scalar(1), 0)));
  for (const Scalar bad : {Scalar(0), Scalar(-1), nan, inf}) {
    const Status s = Map::validate(params_of<Scalar>(bad, 1));
    CHECK(!s);
    CHECK(std::string(s.parameter) == "period");
  }
  for (const int bad : {-1, kN + 1, 1000}) {
    const Status s = Map::validate(params_of<Scalar>(Scalar(1), bad));
    CHECK(!s);
    CHECK(std::string(s.parameter) == "harmonics");
  }
  auto p = params_of<Scalar>(Scalar(1), 3);
  p.amplitude[2] = nan;
  CHECK(std::string(Map::validate(p).parameter) == "amplitude");
  p.amplitude[2] = Scalar(1);
  p.phase[1] = inf;
  CHECK(std::string(Map::validate(p).parameter) == "phase");
  p.phase[1] = Scalar(0);
  p.amplitude[5] = nan;  // beyond the harmonics used: not read
  CHECK(Map::validate(p));
  // a refused set_params keeps the old parameters
  Map map(params_of<Scalar>(Scalar(2), 1));
  const Scalar before = map(Scalar(0.3));
  CHECK(!map.set_params(params_of<Scalar>(Scalar(-2), kN)));
  CHECK(map(Scalar(0.3)) == before);
  CHECK(map.period() == Scalar(2) && map.harmonics() == 1);
  map.reset();
  CHECK(map(Scalar(0.3)) == before);
}

template <typename Scalar>
void check_noexcept() {
  PositionForceMap<Scalar, kN> map;
  const typename PositionForceMap<Scalar, kN>::Params p{};
  static_assert(noexcept(map.evaluate(Scalar(1))), "evaluate is noexcept");
  static_assert(noexcept(map(Scalar(1))), "operator() is noexcept");
  static_assert(noexcept(map.set_params(p)), "set_params is noexcept");
  static_assert(noexcept(PositionForceMap<Scalar, kN>::validate(p)), "validate is noexcept");
  static_assert(noexcept(map.reset()), "reset is noexcept");
  PositionForce<Scalar> sum;
  static_assert(noexcept(sum(Scalar(1))), "PositionForce is noexcept");
  static_assert(noexcept(sum.set_term(0, typename PositionForce<Scalar>::Map::Params{})), "set_term is noexcept");
  Disturbance<Scalar> d;
  static_assert(noexcept(d.components(Scalar(0), Scalar(0), Scalar(0))), "components is noexcept");
  (void)map;
  (void)sum;
  (void)d;
}

void check_sum_and_components() {
  // gravity (period 2 pi, one harmonic) + cogging (period 2 pi / 4, three harmonics)
  PositionForce<double> f;
  CHECK(f(1.0) == 0.0);
  PositionForce<double>::Map::Params gravity;
  gravity.period = 2 * 3.14159265358979323846;
  gravity.harmonics = 1;
  gravity.amplitude[0] = 0.8;
  gravity.phase[0] = 1.5707963267948966;  // 0.8 cos(x)
  PositionForce<double>::Map::Params cogging;
  cogging.period = gravity.period / 4;
  cogging.harmonics = 3;
  cogging.amplitude[0] = 0.05;
  cogging.amplitude[2] = 0.02;  // harmonic 2 absent (amplitude 0)
  cogging.phase[0] = 0.3;
  cogging.phase[2] = -1.1;
  CHECK(f.set_term(0, gravity));
  CHECK(f.set_term(1, cogging));
  CHECK(f.terms == 2);
  CHECK(!f.set_term(8, gravity));
  CHECK(!f.set_term(-1, gravity));
  auto bad = cogging;
  bad.period = 0;
  CHECK(!f.set_term(2, bad));
  CHECK(f.terms == 2);
  for (const double x : {0.0, 0.4, -2.2, 7.9, 1e3}) {
    const double want = 0.8 * std::cos(x) + 0.05 * std::sin(4 * x + 0.3) + 0.02 * std::sin(12 * x - 1.1);
    CHECK_NEAR(f(x), want, 1e-12);
  }
  f.terms = 9;
  CHECK(!f.validate());
  f.terms = 2;
  CHECK(f.validate());

  Disturbance<double> d;
  d.position_force = f;
  CHECK(d.validate());
  const auto c = d.components(0.4, 0.2, 0.01);
  CHECK_NEAR(c.position_force, f(0.4), 0.0);
  CHECK_NEAR(c.total, c.friction + c.ripple + c.position_force + c.load, 1e-12);
  CHECK_NEAR(d(0.4, 0.2, 0.01), c.total, 1e-12);
  d.position_force.terms = 9;
  CHECK(std::string(d.validate().parameter) == "position_force");

  // without a position force, F is bit-identical to friction + ripple + load
  Disturbance<double> plain;
  const auto q = plain.components(0.4, 0.2, 0.01);
  CHECK(q.position_force == 0.0);
  CHECK(q.total == q.friction + q.ripple + q.load);

  // the controller adds the feed-forward to its input like the estimate
  TrackingController<double> ctl;
  const ReferencePoint<double> ref{0.01, 0.2, -3.0};
  const auto t0 = ctl.step(0.012, 0.19, ref, 4.0);
  const auto t1 = ctl.step(0.012, 0.19, ref, 4.0, 2.5);
  CHECK(t0.position_feedforward == 0.0);
  CHECK(t1.position_feedforward == 2.5);
  CHECK_NEAR(t1.command - t0.command, 2.5, 1e-12);
}

}  // namespace

int main() {
  check_against_direct_sum<float>("float");
  check_against_direct_sum<double>("double");
  check_against_direct_sum<long double>("long double");
  check_validation<float>();
  check_validation<double>();
  check_noexcept<float>();
  check_noexcept<double>();
  check_sum_and_components();
  return servo_uio_test::finish("test_position_force_map");
}
