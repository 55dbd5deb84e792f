#pragma once
/// @file double_pole.hpp
/// @brief Exact discretisation of a 2-state linear system whose matrix A has the double
/// eigenvalue -p (so N = A + p I is nilpotent, N^2 = 0), shared by the ESO and the
/// position-input UIO.
///
/// exp(A s) = e^{-p s} (I + N s), hence over one sample dt:
/// - Phi = exp(A dt) = e^{-p dt} (I + N dt);
/// - M = int_0^dt exp(A s) ds = g0 I + g1 N   (input held over the sample: x += M B u);
/// - Q = int_0^dt s exp(A s) ds = g1 I + g2 N (input linear over the sample: the previous
///   sample's input enters through (Q/dt) B, the current one's through (M - Q/dt) B);
/// with g_m = int_0^dt s^m e^{-p s} ds = dt^{m+1} sum_j (-p dt)^j / (j! (m + j + 1)), summed as
/// a series (p dt <= 1), which avoids the cancellation of the closed forms. All in double, at
/// set-up only.

#include <cmath>

namespace servo_uio {

struct DoublePoleDiscretisation {
  double phi[2][2];
  double m[2][2];
  double q[2][2];
  double dt;

  /// `n` is N = A + p I (nilpotent); requires p dt <= 1.
  static DoublePoleDiscretisation make(const double (&n)[2][2], double p, double dt) noexcept {
    DoublePoleDiscretisation d{};
    const double e = std::exp(-p * dt);
    const double g0 = moment(0, p, dt), g1 = moment(1, p, dt), g2 = moment(2, p, dt);
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j) {
        const double id = (i == j) ? 1.0 : 0.0;
        d.phi[i][j] = e * (id + n[i][j] * dt);
        d.m[i][j] = g0 * id + g1 * n[i][j];
        d.q[i][j] = g1 * id + g2 * n[i][j];
      }
    d.dt = dt;
    return d;
  }

  /// Input column for an input held over the sample: M b.
  void held(const double (&b)[2], double (&out)[2]) const noexcept {
    for (int i = 0; i < 2; ++i) out[i] = m[i][0] * b[0] + m[i][1] * b[1];
  }

  /// Input columns for an input linear over the sample: (Q/dt) b and (M - Q/dt) b.
  void ramp(const double (&b)[2], double (&previous)[2], double (&current)[2]) const noexcept {
    for (int i = 0; i < 2; ++i) {
      const double qb = (q[i][0] * b[0] + q[i][1] * b[1]) / dt;
      previous[i] = qb;
      current[i] = m[i][0] * b[0] + m[i][1] * b[1] - qb;
    }
  }

  static double moment(int order, double p, double dt) noexcept {
    const double x = p * dt;
    double term = 1.0, sum = 0.0;
    for (int j = 0; j < 24; ++j) {
      sum += term / static_cast<double>(order + j + 1);
      term *= -x / static_cast<double>(j + 1);
    }
    double scale = dt;
    for (int i = 0; i < order; ++i) scale *= dt;
    return scale * sum;
  }
};

}  // namespace servo_uio
