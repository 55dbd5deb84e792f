// The bad-sample policy: a NaN, Inf or absurd sample never reaches the estimator, the last good
// estimate is held, the estimator restarts after the span, and afterwards it behaves exactly as
// a fresh estimator started at that sample (nothing of the bad data survives).
#include <cmath>
#include <limits>
#include <vector>

#include "check.hpp"
#include "signals.hpp"

using namespace servo_uio;
using servo_uio_test::Trace;

template <class E>
void check_policy(const typename E::Params& p) {
  const Trace tr = servo_uio_test::open_loop(30.0, 5.0, 0.3, static_cast<double>(p.dt), 3000);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  Guarded<E> g{E(p)};
  std::vector<double> out;
  for (std::size_t i = 0; i < tr.time.size(); ++i) {
    Sample<double> s{tr.position[i], tr.velocity[i], tr.voltage[i]};
    if (i == 1000) s.velocity = nan;
    if (i == 1001) s.voltage = inf;
    if (i == 1002) s.position = 1e300;
    out.push_back(g.step(s));
    if (i == 1000) CHECK(g.last_fault() == SampleFault::non_finite);
    if (i == 1002) CHECK(g.last_fault() == SampleFault::out_of_range);
  }
  CHECK(g.rejected() == 3);
  CHECK(g.restarts() == 1);
  // held during the span
  CHECK(out[1000] == out[999] && out[1001] == out[999] && out[1002] == out[999]);
  // after it: identical to a fresh estimator started at sample 1003 (restart, no memory)
  E fresh(p);
  if constexpr (detail::has_position_reset<E, double>::value) fresh.reset(tr.position[1003]);
  bool same = true, finite = true;
  for (std::size_t i = 1003; i < tr.time.size(); ++i) {
    const double f = fresh.step(Sample<double>{tr.position[i], tr.velocity[i], tr.voltage[i]});
    same = same && f == out[i];
    finite = finite && std::isfinite(out[i]);
  }
  CHECK(same);
  CHECK(finite);

  // bridging: a one-sample hole with max_bridge = 1 keeps the state (no restart)
  Guarded<E> b{E(p), SampleLimits<double>{}, 1};
  for (std::size_t i = 0; i < 1500; ++i) {
    Sample<double> s{tr.position[i], tr.velocity[i], tr.voltage[i]};
    if (i == 700) s.position = nan;
    b.step(s);
  }
  CHECK(b.rejected() == 1 && b.restarts() == 0);
  CHECK(std::isfinite(b.estimate()));
}

int main() {
  check_policy<Uio<double>>({});
  check_policy<Ndo<double>>({});
  check_policy<Eso<double>>({});
  check_policy<Smo<double>>({});
  UioPosition<double>::Params up;
  up.dt = 1e-5;
  check_policy<UioPosition<double>>(up);
  // limits are validated like any parameter
  SampleLimits<double> bad;
  bad.voltage = -1;
  CHECK(!bad.validate().ok());
  // float, for the MCU
  Guarded<Uio<float>> gf{Uio<float>{}};
  const float fnan = std::numeric_limits<float>::quiet_NaN();
  gf.step(Sample<float>{0.0f, 0.1f, 1.0f});
  const float held = gf.estimate();
  CHECK(gf.step(Sample<float>{fnan, 0.1f, 1.0f}) == held);
  CHECK(std::isfinite(gf.step(Sample<float>{0.0f, 0.1f, 1.0f})));
  return servo_uio_test::finish("test_sample_guard");
}
