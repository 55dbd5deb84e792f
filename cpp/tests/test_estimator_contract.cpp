// The contract every estimator shares, checked once for {Uio, Eso, Ndo, Smo} x {float, double}:
// parameters validated (each bad value named), reset restores the initial behaviour, invalid
// parameters never replace valid ones, and a constant disturbance is recovered.
#include <cmath>
#include <cstring>
#include <limits>

#include "check.hpp"
#include "signals.hpp"

using namespace servo_uio;
using servo_uio_test::Trace;

template <class E> struct Traits;
template <class S> struct Traits<Uio<S>> {
  static constexpr const char* name = "uio";
  static constexpr const char* gain = "k";
  static void set_gain(typename Uio<S>::Params& p, S v) { p.k = v; }
  static S largest_dt(const typename Uio<S>::Params& p) { return p.k; }
};
template <class S> struct Traits<Ndo<S>> {
  static constexpr const char* name = "ndo";
  static constexpr const char* gain = "L";
  static void set_gain(typename Ndo<S>::Params& p, S v) { p.L = v; }
  static S largest_dt(const typename Ndo<S>::Params& p) { return S(1) / p.L; }
};
template <class S> struct Traits<Eso<S>> {
  static constexpr const char* name = "eso";
  static constexpr const char* gain = "p";
  static void set_gain(typename Eso<S>::Params& p, S v) { p.p = v; }
  static S largest_dt(const typename Eso<S>::Params& p) { return S(1) / p.p; }
};
template <class S> struct Traits<Smo<S>> {
  static constexpr const char* name = "smo";
  static constexpr const char* gain = "sigma";
  static void set_gain(typename Smo<S>::Params& p, S v) { p.sigma = v; }
  static S largest_dt(const typename Smo<S>::Params& p) { return p.k; }
};

static bool names(const Status& s, const char* parameter) {
  return !s.ok() && std::strcmp(s.parameter, parameter) == 0 && std::strlen(s.requirement) > 0;
}

template <class E, class S>
void check_contract() {
  using P = typename E::Params;
  using T = Traits<E>;
  const P good{};
  CHECK(E::validate(good).ok());
  const S nan = std::numeric_limits<S>::quiet_NaN();
  const S inf = std::numeric_limits<S>::infinity();
  for (S bad : {S(0), S(-1), nan, inf}) {
    P p = good;
    p.b = bad;
    CHECK(names(E::validate(p), "b"));
    p = good;
    p.dt = bad;
    CHECK(names(E::validate(p), "dt"));
    p = good;
    T::set_gain(p, bad);
    CHECK(names(E::validate(p), T::gain));
  }
  {
    P p = good;
    p.a = nan;
    CHECK(names(E::validate(p), "a"));
    p = good;
    p.dt = T::largest_dt(good);
    CHECK(E::validate(p).ok());
    p.dt = T::largest_dt(good) * S(1.01);
    CHECK(names(E::validate(p), "dt"));
  }

  // A constant force F0 = 30 N on the open-loop plant (u = 0) is recovered within 0.1 % on
  // average over the last 10 ms (the SMO's estimate keeps a switching ripple, see test_smo).
  const double dt = static_cast<double>(good.dt);
  const Trace tr = servo_uio_test::open_loop(30.0, 0.0, 1.5707963267948966, dt, 4000);
  E est(good);
  const std::vector<double> f = servo_uio_test::run<E, S>(est, tr);
  double mean = 0;
  for (std::size_t i = f.size() - 1000; i < f.size(); ++i) mean += f[i] / 1000.0;
  CHECK_NEAR(mean, 30.0, 0.03);
  CHECK_NEAR(static_cast<double>(est.estimate()), f.back(), 0.0);

  // reset() restores the initial behaviour exactly; an invalid set_params changes nothing.
  P bad = good;
  bad.b = S(0);
  CHECK(!est.set_params(bad).ok());
  est.reset();
  CHECK(static_cast<double>(est.estimate()) == 0.0);
  const std::vector<double> again = servo_uio_test::run<E, S>(est, tr);
  CHECK(again == f);
}

int main() {
  check_contract<Uio<double>, double>();
  check_contract<Uio<float>, float>();
  check_contract<Ndo<double>, double>();
  check_contract<Ndo<float>, float>();
  check_contract<Eso<double>, double>();
  check_contract<Eso<float>, float>();
  check_contract<Smo<double>, double>();
  check_contract<Smo<float>, float>();
  return servo_uio_test::finish("test_estimator_contract");
}
