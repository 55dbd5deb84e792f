// FrictionColumns' position-force columns (identification_columns.hpp, issue 22): the interval
// means of sin(n w x), cos(n w x) with x linear over the interval, against independent facts:
// the closed form of the integral, (cos(a x0) - cos(a x1)) / (a dx) and (sin(a x1) - sin(a x0)) /
// (a dx), in long double; a composite Simpson rule with 2000 panels (to 1e-9); the point value where
// dx = 0; the columns' order (velocity columns, ripple, then per term and harmonic sin, cos);
// and that the velocity columns are unchanged by adding terms.
#include <cmath>
#include <vector>

#include <servo_uio/identification_columns.hpp>

#include "check.hpp"

using servo_uio::FrictionColumns;

namespace {

long double closed_sin(long double a, long double x0, long double x1) {
  return (std::cos(a * x0) - std::cos(a * x1)) / (a * (x1 - x0));
}
long double closed_cos(long double a, long double x0, long double x1) {
  return (std::sin(a * x1) - std::sin(a * x0)) / (a * (x1 - x0));
}

double simpson(double a, double x0, double x1, bool sine) {
  const int m = 2000;
  const double h = (x1 - x0) / m;
  double s = 0.0;
  for (int i = 0; i <= m; ++i) {
    const double x = x0 + h * i;
    const double f = sine ? std::sin(a * x) : std::cos(a * x);
    s += f * (i == 0 || i == m ? 1.0 : (i % 2 ? 4.0 : 2.0));
  }
  return s * h / 3.0 / (x1 - x0);
}

}  // namespace

int main() {
  FrictionColumns c;
  c.kind = FrictionColumns::Kind::coulomb;
  c.ripple = true;
  c.ripple_omega = 50.0;
  c.terms = 2;
  c.term_omega[0] = 1.0;  // gravity of a rotary axis: period 2 pi
  c.term_harmonics[0] = 1;
  c.term_omega[1] = 8.0;  // cogging, 8 pole pairs
  c.term_harmonics[1] = 3;
  CHECK(c.point_count() == 4);
  CHECK(c.position_count() == 8);
  CHECK(c.count() == 12);

  // samples: large and small steps, a reversal (v changes sign), a repeated position
  const std::vector<double> x = {0.1, 0.35, 0.9, 0.9, 0.9 + 1e-9, 0.5, -2.0, -1.2};
  const std::vector<double> v = {1.0, 2.0, 0.5, 0.0, -0.5, -1.5, 0.7, 1.1};
  const std::size_t n = x.size() - 1;
  std::vector<double> out(n * static_cast<std::size_t>(c.count()));
  servo_uio::interval_means(c, v.data(), x.data(), n, out.data());

  FrictionColumns plain;
  plain.kind = FrictionColumns::Kind::coulomb;
  plain.ripple = true;
  plain.ripple_omega = 50.0;
  std::vector<double> ref(n * 4);
  servo_uio::interval_means(plain, v.data(), x.data(), n, ref.data());

  for (std::size_t i = 0; i < n; ++i) {
    const double* row = out.data() + i * 12;
    for (int j = 0; j < 4; ++j) CHECK(row[j] == ref[i * 4 + static_cast<std::size_t>(j)]);
    const double x0 = x[i], x1 = x[i + 1];
    int col = 4;
    for (int t = 0; t < 2; ++t) {
      for (int h = 1; h <= c.term_harmonics[t]; ++h) {
        const double a = h * c.term_omega[t];
        double es, ec;
        if (x1 == x0) {
          es = std::sin(a * x0);
          ec = std::cos(a * x0);
        } else if (std::fabs(a * (x1 - x0)) < 1e-6) {  // the closed form cancels: the midpoint
          es = std::sin(a * 0.5 * (x0 + x1));
          ec = std::cos(a * 0.5 * (x0 + x1));
        } else {
          es = static_cast<double>(closed_sin(a, x0, x1));
          ec = static_cast<double>(closed_cos(a, x0, x1));
          CHECK_NEAR(row[col], simpson(a, x0, x1, true), 1e-9);
          CHECK_NEAR(row[col + 1], simpson(a, x0, x1, false), 1e-9);
        }
        CHECK_NEAR(row[col], es, 1e-14);
        CHECK_NEAR(row[col + 1], ec, 1e-14);
        col += 2;
      }
    }
  }
  // a harmonic whose period is shorter than the interval: the mean over a whole period is 0
  FrictionColumns one;
  one.terms = 1;
  one.term_omega[0] = 2.0 * M_PI;  // period 1
  one.term_harmonics[0] = 2;
  const double xs[2] = {0.3, 1.3}, vs[2] = {1.0, 1.0};
  double g[6];
  servo_uio::interval_means(one, vs, xs, 1, g);
  for (int j = 2; j < 6; ++j) CHECK_NEAR(g[j], 0.0, 1e-15);
  return servo_uio_test::finish("test_position_force_columns");
}
