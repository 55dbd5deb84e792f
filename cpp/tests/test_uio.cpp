// UIO (5) against theory: Theorem 1's bound, the transfer function 1/(ks+1), and the NDO (14)
// with L = 1/k giving the same estimate to rounding.
#include <algorithm>
#include <cmath>
#include <cstdio>

#include "check.hpp"
#include "signals.hpp"

using namespace servo_uio;
using servo_uio_test::Trace;

namespace {
constexpr double kPi = 3.14159265358979323846;

// Theorem 1: |e_F(t)| <= sqrt(e0^2 exp(-t/k) + k^2 hbar^2), plus the discretisation margin
// |a + b/k| dt^2 sup|x2''| / 8: the FOH velocity filter sees the chord of x2 between samples,
// which is within dt^2 sup|x2''| / 8 of x2, and the filter's DC gain is 1.
void theorem1(double amplitude, double frequency, double phase, double k, double dt) {
  const double duration = std::max(30 * k, 10 * k + 1.0 / frequency);  // a whole period after the transient
  const Trace tr = servo_uio_test::open_loop(amplitude, frequency, phase, dt, static_cast<std::int64_t>(duration / dt));
  Uio<double>::Params p;
  p.k = k;
  p.dt = dt;
  Uio<double> uio(p);
  const std::vector<double> f = servo_uio_test::run(uio, tr);
  const double hbar = std::fabs(amplitude) * 2 * kPi * frequency;
  double jerk = 0;  // sup |x2''| by second differences
  for (std::size_t i = 2; i < tr.velocity.size(); ++i)
    jerk = std::max(jerk, std::fabs(tr.velocity[i] - 2 * tr.velocity[i - 1] + tr.velocity[i - 2]) / (dt * dt));
  const double margin = std::fabs(p.a + p.b / k) * dt * dt * jerk / 8 + 1e-9 * std::fabs(amplitude);
  const double e0 = tr.force[0];
  double worst = -1e300;
  for (std::size_t i = 0; i < f.size(); ++i) {
    const double e = tr.force[i] - f[i];
    const double bound = std::sqrt(e0 * e0 * std::exp(-tr.time[i] / k) + k * k * hbar * hbar) + margin;
    worst = std::max(worst, std::fabs(e) - bound);
  }
  CHECK(worst <= 0.0);
  // Not vacuous: after the transient the error reaches the amplitude that (8), e_F = ks/(ks+1) F,
  // predicts for a sinusoid, |A| wk / sqrt(1 + (wk)^2), which is k hbar for wk << 1.
  const double wk = 2 * kPi * frequency * k;
  double late = 0;
  for (std::size_t i = 0; i < f.size(); ++i)
    if (tr.time[i] > 10 * k) late = std::max(late, std::fabs(tr.force[i] - f[i]));
  CHECK(late > 0.9 * std::fabs(amplitude) * wk / std::sqrt(1 + wk * wk));
}

// F_hat/F = 1/(ks+1): gain 1/sqrt(1 + (wk)^2), phase -atan(wk), measured on a sinusoid
// (exact discretisation: voltage ZOH, velocity FOH; tolerance 2e-4 in gain ratio and phase).
void transfer_function(double frequency) {
  const double k = 1e-3, dt = 1e-5;
  const double w = 2 * kPi * frequency;
  const Trace tr = servo_uio_test::open_loop(20.0, frequency, 0.0, dt, static_cast<std::int64_t>(0.1 / dt));
  Uio<double>::Params p;
  p.k = k;
  p.dt = dt;
  Uio<double> uio(p);
  const std::vector<double> f = servo_uio_test::run(uio, tr);
  const auto in = servo_uio_test::fit_sine(tr.time, tr.force, w, 0.02);
  const auto out = servo_uio_test::fit_sine(tr.time, f, w, 0.02);
  const double gain = out.amplitude / in.amplitude;
  const double phase = out.phase - in.phase;
  const double expected = 1.0 / std::sqrt(1.0 + w * w * k * k);
  CHECK_NEAR(gain / expected, 1.0, 2e-4);
  std::printf("f = %7.2f Hz: gain %.5f (1/(ks+1): %.5f), phase %.5f rad (%.5f)\n", frequency, gain, expected, phase, -std::atan(w * k));
  CHECK_NEAR(phase, -std::atan(w * k), 2e-4);
}

// The position-input UIO: F_hat/F = 1/(ks+1)^2, gain 1/(1 + (wk)^2), phase -2 atan(wk),
// from the position alone (no velocity in its input).
void position_form(double frequency) {
  const double k = 1e-3, dt = 1e-5;
  const double w = 2 * kPi * frequency;
  Trace tr = servo_uio_test::open_loop(20.0, frequency, 0.0, dt, static_cast<std::int64_t>(0.1 / dt));
  for (double& v : tr.velocity) v = 1e300;  // must not be used
  UioPosition<double>::Params p;
  p.k = k;
  p.dt = dt;
  UioPosition<double> uio(p);
  const std::vector<double> f = servo_uio_test::run(uio, tr);
  const auto in = servo_uio_test::fit_sine(tr.time, tr.force, w, 0.02);
  const auto out = servo_uio_test::fit_sine(tr.time, f, w, 0.02);
  CHECK_NEAR(out.amplitude / in.amplitude * (1 + w * w * k * k), 1.0, 2e-4);
  CHECK_NEAR(out.phase - in.phase, -2 * std::atan(w * k), 2e-4);
}
}  // namespace

int main() {
  position_form(50.0);
  position_form(1.0 / (2 * kPi * 1e-3));
  theorem1(50.0, 1.0, 0.0, 1e-3, 1e-5);
  theorem1(30.0, 40.0, 0.3, 1e-3, 1e-5);
  theorem1(10.0, 200.0, 1.0, 2e-3, 2e-5);
  theorem1(-25.0, 5.0, 2.0, 5e-3, 1e-4);
  transfer_function(1.0 / (2 * kPi * 1e-3));  // the corner: gain 1/sqrt(2), phase -45 deg
  transfer_function(50.0);
  transfer_function(500.0);

  // NDO with L = 1/k equals the UIO to rounding, on the paper's closed loop.
  ClosedLoop<double> loop;
  double worst = 0, scale = 0;
  loop.run(200000, [&](const ClosedLoopRecord<double>& r) {
    worst = std::max(worst, std::fabs(r.uio - r.ndo));
    scale = std::max(scale, std::fabs(r.uio));
  });
  CHECK(scale > 10.0);
  CHECK(worst <= 1e-10 * scale);
  return servo_uio_test::finish("test_uio");
}
