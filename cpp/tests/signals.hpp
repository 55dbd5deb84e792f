#pragma once
// Test signals: the open-loop plant (u = 0) under a known disturbance, sampled the way every
// estimator expects (docs/design.md): sample n carries x1(t_n), x2(t_n) and u_{n-1}.
#include <cstdint>
#include <vector>

#include <servo_uio/servo_uio.hpp>

namespace servo_uio_test {

struct Trace {
  std::vector<double> time, position, velocity, voltage, force;
};

/// The plant with only a sinusoidal load A sin(2 pi f t + phase) (friction and ripple off),
/// driven by a constant voltage u0, integrated with `substeps` RK4 steps per sample.
/// f = 0 and phase = pi/2 give a constant force A.
inline Trace open_loop(double amplitude, double frequency, double phase, double dt, std::int64_t n,
                       int substeps = 10, double u0 = 0.0) {
  using namespace servo_uio;
  Plant<double>::Params p;
  p.dt = dt;
  p.substeps = substeps;
  p.disturbance.friction.static_level = 0;
  p.disturbance.friction.coulomb_level = 0;
  p.disturbance.friction.viscous = 0;
  p.disturbance.ripple.amplitude = 0;
  p.disturbance.load.amplitude = amplitude;
  p.disturbance.load.frequency = frequency;
  p.disturbance.load.phase = phase;
  Plant<double> plant(p);
  Trace tr;
  for (std::int64_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) * dt;
    const PlantState<double> x = plant.state();
    tr.time.push_back(t);
    tr.position.push_back(x.position);
    tr.velocity.push_back(x.velocity);
    tr.voltage.push_back(i == 0 ? 0.0 : u0);
    tr.force.push_back(p.disturbance(x.position, x.velocity, t));
    plant.step(u0, t);
  }
  return tr;
}

template <typename Estimator, typename Scalar = double>
std::vector<double> run(Estimator& est, const Trace& tr) {
  std::vector<double> out;
  out.reserve(tr.time.size());
  for (std::size_t i = 0; i < tr.time.size(); ++i) {
    const servo_uio::Sample<Scalar> s{static_cast<Scalar>(tr.position[i]), static_cast<Scalar>(tr.velocity[i]),
                                      static_cast<Scalar>(tr.voltage[i])};
    out.push_back(static_cast<double>(est.step(s)));
  }
  return out;
}

/// Least-squares fit of y ~ c sin(w t) + d cos(w t) + e over samples with t >= t0:
/// returns the amplitude and phase (rad) relative to sin(w t).
struct SineFit {
  double amplitude;
  double phase;
};
inline SineFit fit_sine(const std::vector<double>& t, const std::vector<double>& y, double w, double t0) {
  double s[3][3] = {{0}}, r[3] = {0};
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (t[i] < t0) continue;
    const double b[3] = {std::sin(w * t[i]), std::cos(w * t[i]), 1.0};
    for (int j = 0; j < 3; ++j) {
      r[j] += b[j] * y[i];
      for (int k = 0; k < 3; ++k) s[j][k] += b[j] * b[k];
    }
  }
  // Solve the 3x3 normal equations by Cramer's rule.
  auto det = [](double m[3][3]) {
    return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
           m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
  };
  const double d = det(s);
  double x[3];
  for (int c = 0; c < 3; ++c) {
    double m[3][3];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) m[i][j] = (j == c) ? r[i] : s[i][j];
    x[c] = det(m) / d;
  }
  return SineFit{std::hypot(x[0], x[1]), std::atan2(x[1], x[0])};
}

}  // namespace servo_uio_test
