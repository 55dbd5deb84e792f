// SMO (16)+(18), corrected form: reaches the sliding band sigma dt / b and recovers F through
// its filter; the printed sign drives the error away from the surface.
#include <algorithm>
#include <cmath>

#include "check.hpp"
#include "signals.hpp"

using namespace servo_uio;
using servo_uio_test::Trace;

int main() {
  Smo<double>::Params prm;  // sigma = 100, k = 1e-3, dt = 1e-5
  Smo<double> smo(prm);
  const Trace tr = servo_uio_test::open_loop(30.0, 0.0, 1.5707963267948966, prm.dt, 4000);
  double band = 0;
  std::vector<double> f;
  for (std::size_t i = 0; i < tr.time.size(); ++i) {
    f.push_back(smo.step(Sample<double>{tr.position[i], tr.velocity[i], tr.voltage[i]}));
    if (tr.time[i] > 0.005) band = std::max(band, std::fabs(tr.velocity[i] - smo.velocity_estimate()));
  }
  // Sampled sliding mode: |x2 - x2_hat| stays within about sigma dt / b (here 1.45e-3 m/s).
  CHECK(band <= 2 * prm.sigma * prm.dt / prm.b);
  CHECK(band > 0.0);
  // Its filtered equivalent injection recovers F = 30 N within the residual switching ripple.
  double late = 0;
  for (std::size_t i = 0; i < f.size(); ++i)
    if (tr.time[i] > 0.02) late = std::max(late, std::fabs(f[i] - 30.0));
  CHECK(late < 0.05 * 30.0);

  // The printed form b x2h' = a x2 + u - sigma sign(x2 - x2h): the error grows without bound.
  double x2h = 0, err = 0;
  for (std::size_t i = 0; i < tr.time.size(); ++i) {
    const double e = tr.velocity[i] - x2h;
    x2h += prm.dt / prm.b * (prm.a * tr.velocity[i] + tr.voltage[i] - prm.sigma * sign(e));
    err = std::fabs(tr.velocity[i] - x2h);
  }
  // After 40 ms, |e| ~ (sigma - F) t / b ~ 4 m/s, i.e. thousands of times the sliding band.
  CHECK(err > 1000 * band);
  return servo_uio_test::finish("test_smo");
}
