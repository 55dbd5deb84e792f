// ESO (12), corrected form: error poles at -p (discrete exp(-p dt), double), step response of
// F_hat/F = p^2/(s+p)^2, and the printed form of the paper diverging on the same signals.
#include <algorithm>
#include <cmath>

#include "check.hpp"
#include "signals.hpp"

using namespace servo_uio;
using servo_uio_test::Trace;

namespace {
// The ESO exactly as printed in (12): z1' = -[z2 - beta1 (z1 - x2)]/b + u/b + a x2/b,
// z2' = -beta2 (z1 - x2) (forward Euler, tiny steps).
double printed_eso_max(const Trace& tr, double a, double b, double p, double dt) {
  const double beta1 = 2 * p, beta2 = p * p;
  double z1 = 0, z2 = 0, worst = 0;
  for (std::size_t i = 0; i < tr.time.size(); ++i) {
    const double x2 = tr.velocity[i], u = tr.voltage[i];
    const double d1 = (-(z2 - beta1 * (z1 - x2)) + u + a * x2) / b;
    const double d2 = -beta2 * (z1 - x2);
    z1 += dt * d1;
    z2 += dt * d2;
    worst = std::max(worst, std::fabs(z2));
    if (!std::isfinite(z2) || worst > 1e12) return 1e12;
  }
  return worst;
}
}  // namespace

int main() {
  Eso<double>::Params prm;  // p = 1000, dt = 1e-5
  Eso<double> eso(prm);
  // Discrete error poles: Phi has the double eigenvalue exp(-p dt): trace 2e, determinant e^2.
  const double e = std::exp(-prm.p * prm.dt);
  const auto& phi = eso.transition();
  CHECK_NEAR(phi.trace(), 2 * e, 1e-14);
  CHECK_NEAR(phi(0, 0) * phi(1, 1) - phi(0, 1) * phi(1, 0), e * e, 1e-14);
  CHECK_NEAR((phi - e * Eigen::Matrix2d::Identity()).squaredNorm() > 0 ? 1.0 : 0.0, 1.0, 0.0);  // a Jordan block

  // Step in F of 30 N: F_hat(t) = 30 (1 - (1 + p t) e^{-p t}).
  const Trace tr = servo_uio_test::open_loop(30.0, 0.0, 1.5707963267948966, prm.dt, 2000);
  const std::vector<double> f = servo_uio_test::run(eso, tr);
  double worst = 0;
  for (std::size_t i = 0; i < f.size(); ++i) {
    const double t = tr.time[i];
    worst = std::max(worst, std::fabs(f[i] - 30.0 * (1 - (1 + prm.p * t) * std::exp(-prm.p * t))));
  }
  CHECK(worst < 0.3);  // 1 % of the step: the one-sample timing of the held velocity
  CHECK_NEAR(f.back(), 30.0, 1e-3);

  // The printed form diverges on the same signals; the corrected one stays within the step.
  const double printed = printed_eso_max(tr, prm.a, prm.b, prm.p, prm.dt);
  CHECK(printed > 1e6);
  CHECK(*std::max_element(f.begin(), f.end()) < 31.0);
  return servo_uio_test::finish("test_eso");
}
