// Every ordering bound of the headers' parameter checks and sample checks, at the boundary value
// and one step past it (one ulp for a real, one for an integer), in float and double (issue 26):
// a `<` written for a `<=` (or the reverse), or a limit moved by one ulp, fails here.
//
// Real bounds: dt <= k (Uio, UioPosition, Smo: parameters and check_interval), k >= dt
// (DoublePoleChain), p dt <= 1 and L dt <= 1 (Eso, Ndo), and check_interval's dt <= 1/p, 1/L;
// the OnlineIdentifier's forgetting in (0, 1], min_speed >= 0, max_low_weight in [0, 1),
// trace_bound >= n p0, excited_ratio in (0, 1); AxisTwin's F_c+- >= 0 and F_c+- + Delta >= 0;
// resolution, friction levels and frequencies >= 0; voltage_limit > 0; is_positive (> 0); the
// sample guard's |x| <= limit. Integer bounds: substeps in [1, 100000], ReverseFilter order in
// [1, 2], PositionForceMap harmonics in [0, N], PositionForce terms in [0, Terms] and set_term's
// index in [0, Terms), ClosedLoop estimator kind <= 4, Guarded's bridge (a span of max_bridge
// samples is bridged, one more restarts).
#include <cmath>
#include <cstring>
#include <limits>

#include "check.hpp"
#include "servo_uio/servo_uio.hpp"

using namespace servo_uio;

namespace {

template <class S>
S up(S x) { return std::nextafter(x, std::numeric_limits<S>::infinity()); }
template <class S>
S down(S x) { return std::nextafter(x, -std::numeric_limits<S>::infinity()); }
template <class S>
S tiny() { return std::numeric_limits<S>::denorm_min(); }

bool names(const Status& s, const char* parameter) {
  return !s.ok() && std::strcmp(s.parameter, parameter) == 0;
}

// The largest p with p dt <= 1 as the headers compute it (p dt in S), from 1/dt.
template <class S>
S largest_rate(S dt) {
  S p = S(1) / dt;
  while (p * dt > S(1)) p = down(p);
  while (up(p) * dt <= S(1)) p = up(p);
  return p;
}

template <class S>
void filter_constants() {
  for (S k : {S(1e-3), S(5e-3), S(0.1), S(1) / S(3)}) {
    typename Uio<S>::Params p{};
    p.k = k;
    p.dt = k;
    CHECK(Uio<S>::validate(p).ok());
    CHECK(UioPosition<S>::validate(p).ok());
    p.dt = up(k);
    CHECK(names(Uio<S>::validate(p), "dt"));
    CHECK(names(UioPosition<S>::validate(p), "dt"));

    typename Smo<S>::Params m{};
    m.k = k;
    m.dt = k;
    CHECK(Smo<S>::validate(m).ok());
    m.dt = up(k);
    CHECK(names(Smo<S>::validate(m), "dt"));

    typename DoublePoleChain<S>::Params c{};
    c.k = k;
    c.dt = k;
    CHECK(DoublePoleChain<S>::validate(c).ok());
    c.k = down(k);
    CHECK(names(DoublePoleChain<S>::validate(c), "k"));

    // the per-interval limit of a running estimator: exactly k accepted, one ulp past refused
    typename Uio<S>::Params q{};
    q.k = k;
    q.dt = k / S(4);
    Uio<S> u(q);
    UioPosition<S> up_form(q);
    CHECK(u.check_interval(k).ok());
    CHECK(names(u.check_interval(up(k)), "dt"));
    CHECK(up_form.check_interval(k).ok());
    CHECK(names(up_form.check_interval(up(k)), "dt"));
    m.dt = k / S(4);
    Smo<S> smo(m);
    CHECK(smo.check_interval(k).ok());
    CHECK(names(smo.check_interval(up(k)), "dt"));
  }
}

template <class S>
void observer_rates() {
  for (S dt : {S(0.5), S(1e-4), S(1e-3), S(1) / S(94)}) {
    const S p = largest_rate(dt);
    typename Eso<S>::Params e{};
    e.dt = dt;
    e.p = p;
    CHECK(Eso<S>::validate(e).ok());
    e.p = up(p);
    CHECK(names(Eso<S>::validate(e), "dt"));
    typename Ndo<S>::Params n{};
    n.dt = dt;
    n.L = p;
    CHECK(Ndo<S>::validate(n).ok());
    n.L = up(p);
    CHECK(names(Ndo<S>::validate(n), "dt"));

    e.p = p;
    e.dt = dt / S(4);
    Eso<S> eso(e);
    CHECK(eso.check_interval(eso.max_interval()).ok());
    CHECK(names(eso.check_interval(up(eso.max_interval())), "dt"));
    n.L = p;
    n.dt = dt / S(4);
    Ndo<S> ndo(n);
    CHECK(ndo.check_interval(ndo.max_interval()).ok());
    CHECK(names(ndo.check_interval(up(ndo.max_interval())), "dt"));
  }
  // p dt exactly 1 (0.5 * 2): accepted
  typename Eso<S>::Params e{};
  e.dt = S(0.5);
  e.p = S(2);
  CHECK(Eso<S>::validate(e).ok());
}

template <class S>
void online_identifier() {
  using OI = OnlineIdentifier<S>;
  const typename OI::Params good{};
  CHECK(OI::validate(good).ok());
  auto with = [&](auto set) {
    typename OI::Params p = good;
    set(p);
    return OI::validate(p);
  };
  CHECK(with([](auto& p) { p.forgetting = S(1); }).ok());
  CHECK(names(with([](auto& p) { p.forgetting = up(S(1)); }), "forgetting"));
  CHECK(with([](auto& p) { p.forgetting = tiny<S>(); }).ok());
  CHECK(names(with([](auto& p) { p.forgetting = S(0); }), "forgetting"));
  CHECK(with([](auto& p) { p.min_speed = S(0); }).ok());
  CHECK(names(with([](auto& p) { p.min_speed = -tiny<S>(); }), "min_speed"));
  CHECK(with([](auto& p) { p.max_low_weight = S(0); }).ok());
  CHECK(names(with([](auto& p) { p.max_low_weight = -tiny<S>(); }), "max_low_weight"));
  CHECK(with([](auto& p) { p.max_low_weight = down(S(1)); }).ok());
  CHECK(names(with([](auto& p) { p.max_low_weight = S(1); }), "max_low_weight"));
  CHECK(with([](auto& p) { p.excited_ratio = down(S(1)); }).ok());
  CHECK(names(with([](auto& p) { p.excited_ratio = S(1); }), "excited_ratio"));
  CHECK(with([](auto& p) { p.excited_ratio = tiny<S>(); }).ok());
  CHECK(names(with([](auto& p) { p.excited_ratio = S(0); }), "excited_ratio"));
  // trace_bound >= n p0: n = 4 (b, a, F_c, offset) and 3 (b, a, F_c)
  CHECK(with([](auto& p) { p.trace_bound = S(4) * p.p0; }).ok());
  CHECK(names(with([](auto& p) { p.trace_bound = down(S(4) * p.p0); }), "trace_bound"));
  CHECK(with([](auto& p) { p.offset = false; p.trace_bound = S(3) * p.p0; }).ok());
  CHECK(names(with([](auto& p) { p.offset = false; p.trace_bound = down(S(3) * p.p0); }), "trace_bound"));
  // its chain: k >= dt
  CHECK(with([](auto& p) { p.k = p.dt; }).ok());
  CHECK(names(with([](auto& p) { p.k = down(p.dt); }), "k"));
}

template <class S>
void twin_and_plant() {
  using T = AxisTwin<S>;
  typename T::Params good{};
  good.coulomb_positive = S(3);
  good.coulomb_negative = S(5);
  CHECK(T::validate(good).ok());
  auto with = [&](auto set) {
    typename T::Params p = good;
    set(p);
    return T::validate(p);
  };
  CHECK(with([](auto& p) { p.coulomb_positive = S(0); p.static_excess = S(0); }).ok());
  CHECK(names(with([](auto& p) { p.coulomb_positive = -tiny<S>(); }), "coulomb_positive"));
  CHECK(with([](auto& p) { p.coulomb_negative = S(0); p.static_excess = S(0); }).ok());
  CHECK(names(with([](auto& p) { p.coulomb_negative = -tiny<S>(); }), "coulomb_negative"));
  // F_c + Delta >= 0 in both directions: the smaller level (3, forward) decides
  CHECK(with([](auto& p) { p.static_excess = S(-3); }).ok());
  CHECK(names(with([](auto& p) { p.static_excess = down(S(-3)); }), "static_excess"));
  CHECK(with([](auto& p) { p.coulomb_positive = S(5); p.coulomb_negative = S(3); p.static_excess = S(-3); }).ok());
  CHECK(names(with([](auto& p) { p.coulomb_positive = S(5); p.coulomb_negative = S(3); p.static_excess = down(S(-3)); }),
              "static_excess"));
  for (std::int32_t n : {1, 100000}) CHECK(with([n](auto& p) { p.substeps = n; }).ok());
  for (std::int32_t n : {0, 100001}) CHECK(names(with([n](auto& p) { p.substeps = n; }), "substeps"));
  CHECK(with([](auto& p) { p.velocity_tolerance = tiny<S>(); }).ok());
  CHECK(names(with([](auto& p) { p.velocity_tolerance = S(0); }), "velocity_tolerance"));

  typename Plant<S>::Params pl{};
  for (std::int32_t n : {1, 100000}) {
    pl.substeps = n;
    CHECK(Plant<S>::validate(pl).ok());
  }
  for (std::int32_t n : {0, 100001}) {
    pl.substeps = n;
    CHECK(names(Plant<S>::validate(pl), "substeps"));
  }
}

template <class S>
void levels_and_counts() {
  typename Encoder<S>::Params en{};
  en.resolution = S(0);
  CHECK(Encoder<S>::validate(en).ok());
  en.resolution = -tiny<S>();
  CHECK(names(Encoder<S>::validate(en), "encoder_resolution"));

  StribeckFriction<S> f{};
  f.static_level = S(0);
  f.coulomb_level = S(0);
  CHECK(f.validate().ok());
  f.static_level = -tiny<S>();
  CHECK(names(f.validate(), "friction_static"));
  f.static_level = S(0);
  f.coulomb_level = -tiny<S>();
  CHECK(names(f.validate(), "friction_coulomb"));

  SinusoidalLoad<S> load{};
  load.frequency = S(0);
  CHECK(load.validate().ok());
  load.frequency = -tiny<S>();
  CHECK(names(load.validate(), "load_frequency"));
  SineReference<S> ref{};
  ref.frequency = S(0);
  CHECK(ref.validate().ok());
  ref.frequency = -tiny<S>();
  CHECK(names(ref.validate(), "reference_frequency"));

  typename ReverseFilter<S>::Params rf{};
  for (int o : {1, 2}) {
    rf.order = o;
    CHECK(ReverseFilter<S>::validate(rf).ok());
  }
  for (int o : {0, 3}) {
    rf.order = o;
    CHECK(names(ReverseFilter<S>::validate(rf), "order"));
  }

  using Map = PositionForceMap<S, 4>;
  typename Map::Params mp{};
  for (int h : {0, 4}) {
    mp.harmonics = h;
    CHECK(Map::validate(mp).ok());
  }
  for (int h : {-1, 5}) {
    mp.harmonics = h;
    CHECK(names(Map::validate(mp), "harmonics"));
  }

  using Force = PositionForce<S, 3, 2>;
  Force force{};
  for (int t : {0, 3}) {
    force.terms = t;
    CHECK(force.validate().ok());
  }
  for (int t : {-1, 4}) {
    force.terms = t;
    CHECK(names(force.validate(), "position_force"));
  }
  Force grow{};
  typename Force::Map::Params term{};
  term.harmonics = 1;
  term.amplitude[0] = S(1);
  CHECK(grow.set_term(2, term).ok() && grow.terms == 3);
  CHECK(names(grow.set_term(3, term), "position_force") && grow.terms == 3);
  CHECK(names(grow.set_term(-1, term), "position_force"));

  typename ClosedLoop<S>::Params cl{};
  cl.voltage_limit = tiny<S>();
  CHECK(ClosedLoop<S>::validate(cl).ok());
  cl.voltage_limit = std::numeric_limits<S>::infinity();
  CHECK(ClosedLoop<S>::validate(cl).ok());
  cl.voltage_limit = S(0);
  CHECK(names(ClosedLoop<S>::validate(cl), "voltage_limit"));
  cl.voltage_limit = std::numeric_limits<S>::infinity();
  cl.compensation = static_cast<EstimatorKind>(4);
  CHECK(ClosedLoop<S>::validate(cl).ok());
  cl.compensation = static_cast<EstimatorKind>(5);
  CHECK(names(ClosedLoop<S>::validate(cl), "estimator"));

  CHECK(is_positive(tiny<S>()));
  CHECK(!is_positive(S(0)) && !is_positive(-tiny<S>()));
  CHECK(!is_positive(std::numeric_limits<S>::infinity()));
  CHECK(is_positive(std::numeric_limits<S>::max()));
}

template <class S>
void sample_guard() {
  SampleLimits<S> lim{};
  lim.position = S(2);
  lim.velocity = S(3);
  lim.voltage = S(5);
  CHECK(lim.validate().ok());
  Sample<S> s{};
  for (int field = 0; field < 3; ++field) {
    const S at = field == 0 ? lim.position : field == 1 ? lim.velocity : lim.voltage;
    for (S sign : {S(1), S(-1)}) {
      Sample<S> t = s;
      (field == 0 ? t.position : field == 1 ? t.velocity : t.voltage) = sign * at;
      CHECK(check_sample(t, lim) == SampleFault::none);
      (field == 0 ? t.position : field == 1 ? t.velocity : t.voltage) = sign * up(at);
      CHECK(check_sample(t, lim) == SampleFault::out_of_range);
    }
  }
  // a bad span of exactly max_bridge samples is bridged (no restart); one more restarts
  typename Uio<S>::Params p{};
  for (std::uint32_t bridge : {0u, 1u, 3u}) {
    for (std::uint32_t span : {bridge, bridge + 1}) {
      if (span == 0) continue;
      Guarded<Uio<S>> g(Uio<S>(p), lim, bridge);
      Sample<S> good{};
      good.velocity = S(0.1);
      good.voltage = S(1);
      for (int i = 0; i < 5; ++i) g.step(good);
      Sample<S> bad = good;
      bad.voltage = std::numeric_limits<S>::quiet_NaN();
      for (std::uint32_t i = 0; i < span; ++i) g.step(bad);
      g.step(good);
      CHECK(g.restarts() == (span > bridge ? 1u : 0u));
    }
  }
}

template <class S>
void all() {
  filter_constants<S>();
  observer_rates<S>();
  online_identifier<S>();
  twin_and_plant<S>();
  levels_and_counts<S>();
  sample_guard<S>();
}

}  // namespace

int main() {
  all<float>();
  all<double>();
  return servo_uio_test::finish("test_validation_bounds");
}
