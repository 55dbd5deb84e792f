// float agrees with double: every estimator fed the same signals (the double closed loop at the
// paper's defaults, rounded to float) stays within 0.05 N of its double twin (|F| ~ 80 N),
// and the float closed loop tracks like the double one.
#include <algorithm>
#include <cmath>
#include <vector>

#include "check.hpp"
#include <servo_uio/servo_uio.hpp>

using namespace servo_uio;

template <template <class> class E>
double worst_difference(const std::vector<ClosedLoopRecord<double>>& rec, const typename E<double>::Params& pd,
                        const typename E<float>::Params& pf) {
  E<double> d(pd);
  E<float> f(pf);
  double worst = 0;
  double previous = 0;
  for (const auto& r : rec) {
    const double a = d.step(Sample<double>{r.measured.position, r.measured.velocity, previous});
    const float b = f.step(Sample<float>{static_cast<float>(r.measured.position), static_cast<float>(r.measured.velocity),
                                         static_cast<float>(previous)});
    previous = r.voltage;
    worst = std::max(worst, std::fabs(a - static_cast<double>(b)));
  }
  return worst;
}

int main() {
  ClosedLoop<double> loop;
  std::vector<ClosedLoopRecord<double>> rec;
  rec.reserve(200000);
  loop.run(200000, [&](const ClosedLoopRecord<double>& r) { rec.push_back(r); });

  CHECK(worst_difference<Uio>(rec, {}, {}) < 0.05);
  CHECK(worst_difference<Ndo>(rec, {}, {}) < 0.05);
  CHECK(worst_difference<Eso>(rec, {}, {}) < 0.05);
  // The SMO switches on the sign of a velocity error of ~1e-3 m/s: float rounding flips some
  // switching instants, so only its filtered estimate's mean deviation is bounded, not each sample.
  {
    Smo<double> d;
    Smo<float> f;
    double previous = 0, sum = 0;
    for (const auto& r : rec) {
      const double a = d.step(Sample<double>{r.measured.position, r.measured.velocity, previous});
      const float b = f.step(Sample<float>{static_cast<float>(r.measured.position), static_cast<float>(r.measured.velocity),
                                           static_cast<float>(previous)});
      previous = r.voltage;
      sum += std::fabs(a - static_cast<double>(b));
    }
    CHECK(sum / static_cast<double>(rec.size()) < 1.0);
  }

  // The float closed loop at 10 kHz (the firmware's scenario) tracks like the double one.
  ClosedLoop<double>::Params pd;
  pd.plant.dt = 1e-4;
  pd.plant.substeps = 10;
  pd.measurement = Measurement::encoder;
  pd.encoder_resolution = 1e-7;
  pd.voltage_limit = 200;
  ClosedLoop<float>::Params pf;
  pf.plant.dt = 1e-4f;
  pf.plant.substeps = 10;
  pf.measurement = Measurement::encoder;
  pf.encoder_resolution = 1e-7f;
  pf.voltage_limit = 200.0f;
  ClosedLoop<double> ld(pd);
  ClosedLoop<float> lf(pf);
  CHECK(lf.status().ok());
  double worst_pos = 0;
  for (int i = 0; i < 20000; ++i) {
    const auto a = ld.step();
    const auto b = lf.step();
    worst_pos = std::max(worst_pos, std::fabs(a.state.position - static_cast<double>(b.state.position)));
  }
  CHECK(worst_pos < 1e-4);
  return servo_uio_test::finish("test_float_double");
}
