// OnlineIdentifier (online_identifier.hpp) on a synthetic axis with known b, a, Fc, offset:
// the position in closed form (a sum of sines, its exact derivatives), the voltage from the
// model u = b x'' - a x' + Fc sign(x') + offset at the midpoint of each interval, applied from
// the interval's first sample on (held over it).
// Checks: convergence within 0.5 % (double and float, nominal and jittered clock), float vs
// double within 1 %, 10^7 float steps with long standstills (D > 0, finite, estimates hold),
// validation failures.
#include <cmath>
#include <cstdio>
#include <limits>
#include <string_view>
#include <vector>

#include <servo_uio/online_identifier.hpp>

#include "check.hpp"

using servo_uio::OnlineIdentifier;

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double B = 2.0, A = -3.0, FC = 0.8, OFFSET = 0.2;

struct Axis {
  // x = sum c_i sin(w_i t + p_i)
  double c[3] = {0.05, 0.02, 0.008}, w[3] = {2 * kPi * 1.3, 2 * kPi * 3.1, 2 * kPi * 7.3}, p[3] = {0.0, 0.7, 1.9};
  double x(double t) const {
    double r = 0;
    for (int i = 0; i < 3; ++i) r += c[i] * std::sin(w[i] * t + p[i]);
    return r;
  }
  double v(double t) const {
    double r = 0;
    for (int i = 0; i < 3; ++i) r += c[i] * w[i] * std::cos(w[i] * t + p[i]);
    return r;
  }
  double acc(double t) const {
    double r = 0;
    for (int i = 0; i < 3; ++i) r -= c[i] * w[i] * w[i] * std::sin(w[i] * t + p[i]);
    return r;
  }
  double u(double t, double b = B) const {
    const double vel = v(t);
    return b * acc(t) - A * vel + FC * (vel > 0 ? 1.0 : (vel < 0 ? -1.0 : 0.0)) + OFFSET;
  }
};

template <typename Scalar>
typename OnlineIdentifier<Scalar>::Estimates converge(bool jitter, double seconds, bool asymmetric = false) {
  typename OnlineIdentifier<Scalar>::Params p;
  if (asymmetric) {
    p.friction = OnlineIdentifier<Scalar>::Friction::asymmetric;
    p.offset = false;
  }
  const double dt = 1e-4;
  p.dt = Scalar(dt);
  p.k = Scalar(5e-3);
  OnlineIdentifier<Scalar> id(p);
  Axis axis;
  auto interval = [&](long i) {  // the interval that ends at sample i
    const double h = jitter ? dt * (1.0 + 0.3 * std::sin(0.37 * static_cast<double>(i)) * std::cos(1.3 * static_cast<double>(i))) : dt;
    return static_cast<double>(static_cast<Scalar>(h));
  };
  double t = 0;
  id.step(static_cast<Scalar>(axis.x(0)), static_cast<Scalar>(axis.u(0.5 * interval(1))));
  const long n = static_cast<long>(seconds / dt);
  for (long i = 1; i <= n; ++i) {
    const double h = interval(i);
    t += h;
    const double u_next = axis.u(t + 0.5 * interval(i + 1));  // applied from t on
    if (jitter) id.step(static_cast<Scalar>(axis.x(t)), static_cast<Scalar>(u_next), static_cast<Scalar>(h));
    else id.step(static_cast<Scalar>(axis.x(t)), static_cast<Scalar>(u_next));
  }
  CHECK(id.excited());
  const auto e = id.estimates();
  const auto se = id.standard_errors();
  std::printf("%s%s: b %.6g a %.6g Fc %.6g offset %.6g | se %.3g %.3g %.3g %.3g\n",
              sizeof(Scalar) == 4 ? "float" : "double", jitter ? " jitter" : "", static_cast<double>(e.b),
              static_cast<double>(e.a), static_cast<double>(e.friction_coulomb), static_cast<double>(e.offset),
              static_cast<double>(se.b), static_cast<double>(se.a), static_cast<double>(se.friction_coulomb),
              static_cast<double>(se.offset));
  CHECK_NEAR(e.b, B, 0.005 * std::fabs(B));
  CHECK_NEAR(e.a, A, 0.005 * std::fabs(A));
  if (asymmetric) {  // Fc sign(v) + offset: the levels Fc + offset (v > 0) and Fc - offset (v < 0)
    CHECK_NEAR(e.friction_coulomb_positive, FC + OFFSET, 0.005 * (FC + OFFSET));
    CHECK_NEAR(e.friction_coulomb_negative, FC - OFFSET, 0.005 * (FC - OFFSET));
    return e;
  }
  CHECK_NEAR(e.friction_coulomb, FC, 0.005 * FC);
  CHECK_NEAR(e.offset, OFFSET, 0.005 * OFFSET);
  return e;
}

// 10^7 float steps: 1 s of motion x = c1 (1 - cos w1 t) + c2 (1 - cos w2 t) (whole periods: it
// starts and ends at rest) then 4 s at rest (u = offset), repeated 200 times.
void long_run_with_standstills() {
  using Id = OnlineIdentifier<float>;
  Id::Params p;
  p.dt = 1e-4f;
  p.k = 5e-3f;
  Id id(p);
  const double dt = 1e-4, w1 = 2 * kPi * 2.0, w2 = 2 * kPi * 5.0, c1 = 0.04, c2 = 0.01;
  auto x = [&](double t) { return t >= 1.0 ? 0.0 : c1 * (1 - std::cos(w1 * t)) + c2 * (1 - std::cos(w2 * t)); };
  auto u = [&](double t) {  // wraps at the cycle's end (5 s) to its start
    if (t >= 1.0) return OFFSET;
    const double v = c1 * w1 * std::sin(w1 * t) + c2 * w2 * std::sin(w2 * t);
    const double acc = c1 * w1 * w1 * std::cos(w1 * t) + c2 * w2 * w2 * std::cos(w2 * t);
    return B * acc - A * v + FC * (v > 0 ? 1.0 : (v < 0 ? -1.0 : 0.0)) + OFFSET;
  };
  const long cycle = 50000;  // 5 s
  bool all_positive = true, all_finite = true, held = true;
  double max_trace = 0;
  Id::Estimates at_rest{};
  id.step(0.0f, static_cast<float>(u(0.5 * dt)));
  for (long n = 1; n <= 10000000L; ++n) {
    const long m = n % cycle;
    const double t = static_cast<double>(m) * dt;
    id.step(static_cast<float>(x(t)), static_cast<float>(u(t + 0.5 * dt >= 5.0 ? 0.0 : t + 0.5 * dt)));
    if (m == 15000) at_rest = id.estimates();  // 0.5 s into the standstill
    if (m == cycle - 1) {
      const auto e = id.estimates();
      held = held && e.b == at_rest.b && e.a == at_rest.a && e.friction_coulomb == at_rest.friction_coulomb &&
             e.offset == at_rest.offset;
      for (int i = 0; i < id.parameter_count(); ++i) all_positive = all_positive && id.ud_diagonal(i) > 0.0f;
      all_finite = all_finite && std::isfinite(e.b) && std::isfinite(e.a) && std::isfinite(e.friction_coulomb) &&
                   std::isfinite(e.offset);
      max_trace = std::fmax(max_trace, static_cast<double>(id.trace()));
    }
  }
  const auto e = id.estimates();
  std::printf("float 1e7 steps: b %.6g a %.6g Fc %.6g offset %.6g, updates %lld, max trace %.3g\n",
              static_cast<double>(e.b), static_cast<double>(e.a), static_cast<double>(e.friction_coulomb),
              static_cast<double>(e.offset), id.updates(), max_trace);
  CHECK(all_positive);
  CHECK(all_finite);
  CHECK(held);
  CHECK(max_trace <= static_cast<double>(p.trace_bound));
  CHECK_NEAR(e.b, B, 0.01 * std::fabs(B));
  CHECK_NEAR(e.a, A, 0.03 * std::fabs(A));
  CHECK_NEAR(e.friction_coulomb, FC, 0.03 * FC);
  CHECK_NEAR(e.offset, OFFSET, 0.03 * OFFSET);
}

// Constant velocity after a rich start: s^2 H x -> 0 and s H x, H[sign v], H[1] constant (collinear),
// so P grows as lambda^-n in the unexcited directions. With the bounded trace it stops at
// trace_bound / lambda (a step forgets only while trace <= bound); without it (bound huge) it
// grows by orders of magnitude. The estimates stay finite and near the truth either way.
void bounded_trace_at_constant_velocity() {
  using Id = OnlineIdentifier<double>;
  for (const bool bounded : {true, false}) {
    Id::Params p;
    p.dt = 1e-4;
    p.k = 5e-3;
    p.forgetting = 0.999;
    p.p0 = 1.0;
    p.trace_bound = bounded ? 10.0 : 1e300;  // >= n p0 = 4
    Id id(p);
    Axis axis;
    double t = 0;
    id.step(axis.x(0), axis.u(0.5e-4));
    for (long i = 1; i <= 20000; ++i) {  // 2 s of the sum of sines
      t += 1e-4;
      id.step(axis.x(t), axis.u(t + 0.5e-4));
    }
    // then a ramp at the velocity reached (continuous position and velocity: the model holds)
    const double x0 = axis.x(t), v0 = axis.v(t);
    const double u0 = -A * v0 + FC * (v0 > 0 ? 1.0 : -1.0) + OFFSET;
    double max_trace = 0;
    for (long i = 1; i <= 200000; ++i) {
      id.step(x0 + v0 * static_cast<double>(i) * 1e-4, u0);
      max_trace = std::fmax(max_trace, id.trace());
    }
    const auto e = id.estimates();
    std::printf("constant velocity, trace bound %g: max trace %.3g, b %.6g\n", p.trace_bound, max_trace, e.b);
    if (bounded) CHECK(max_trace <= p.trace_bound / p.forgetting * (1 + 1e-9));
    else CHECK(max_trace > 1e6);  // wound up
    for (int i = 0; i < id.parameter_count(); ++i) CHECK(id.ud_diagonal(i) > 0);
    CHECK(std::isfinite(e.b) && std::isfinite(e.a));
    if (bounded) CHECK_NEAR(e.b, B, 0.01 * B);
  }
}

void validation() {
  using Id = OnlineIdentifier<double>;
  auto fails = [](Id::Params p, const char* name) {
    const auto s = Id::validate(p);
    return !s.ok() && std::string_view(s.parameter) == name;
  };
  Id::Params p;
  CHECK(Id::validate(p).ok());
  Id::Params q = p;
  q.forgetting = 0;
  CHECK(fails(q, "forgetting"));
  q.forgetting = 1.01;
  CHECK(fails(q, "forgetting"));
  q.forgetting = std::nan("");
  CHECK(fails(q, "forgetting"));
  q = p;
  q.forgetting = 1.0;
  CHECK(Id::validate(q).ok());
  q = p;
  q.friction = Id::Friction::asymmetric;
  CHECK(fails(q, "offset"));
  q.offset = false;
  CHECK(Id::validate(q).ok());
  q = p;
  q.k = p.dt / 2;
  CHECK(fails(q, "k"));
  q = p;
  q.dt = 0;
  CHECK(fails(q, "dt"));
  q = p;
  q.p0 = -1;
  CHECK(fails(q, "p0"));
  q = p;
  q.trace_bound = p.p0;
  CHECK(fails(q, "trace_bound"));
  q = p;
  q.min_speed = -1;
  CHECK(fails(q, "min_speed"));
  q = p;
  q.excited_ratio = 1;
  CHECK(fails(q, "excited_ratio"));
  // an invalid set_params keeps the previous parameters
  Id id(p);
  q = p;
  q.forgetting = 2;
  CHECK(!id.set_params(q).ok());
  CHECK(id.params().forgetting == p.forgetting);
  // an interval outside (0, 2 dt] is refused and changes nothing
  CHECK(!id.step(0.0, 0.0, 0.0));
  CHECK(!id.step(0.0, 0.0, 3 * p.dt));
  // not excited before any data
  CHECK(!id.excited());
}
}  // namespace


// The selection's and the forgetting's bounds at their boundary, in float and double: a row
// whose |v| equals min_speed is not used, one whose low-speed weight equals max_low_weight is;
// a trace equal to trace_bound still forgets. Each pair of runs differs only in the bound, by
// one ulp, so their histories are bit for bit the same up to the boundary sample.
template <typename Scalar>
struct Run {
  std::vector<bool> used;
  std::vector<Scalar> v, w, trace_before, b;
};

template <typename Scalar>
Run<Scalar> run_axis(const typename OnlineIdentifier<Scalar>::Params& p, long n) {
  OnlineIdentifier<Scalar> id(p);
  Axis axis;
  Run<Scalar> r;
  const double dt = static_cast<double>(p.dt);
  for (long i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) * dt;
    r.trace_before.push_back(id.trace());
    r.used.push_back(id.step(static_cast<Scalar>(axis.x(t)), static_cast<Scalar>(axis.u(t + 0.5 * dt))));
    r.v.push_back(id.velocity());
    r.w.push_back(id.low_speed_weight());
    r.b.push_back(id.estimates().b);
  }
  return r;
}

template <typename Scalar>
void selection_bounds() {
  typename OnlineIdentifier<Scalar>::Params p;
  p.dt = Scalar(1e-4);
  p.k = Scalar(5e-3);
  p.min_speed = Scalar(1e-3);
  const long n = 6000;
  const Run<Scalar> probe = run_axis<Scalar>(p, n);
  // min_speed: a used sample late in the run; min_speed set to its |v| (B) and one ulp below (A)
  long at = -1;
  for (long i = n - 1; i > n / 2; --i)
    if (probe.used[static_cast<std::size_t>(i)]) { at = i; break; }
  CHECK(at > 0);
  const Scalar speed = std::fabs(probe.v[static_cast<std::size_t>(at)]);
  auto q = p;
  q.max_low_weight = std::nextafter(Scalar(1), Scalar(0));  // the weight never decides here
  q.min_speed = speed;
  const Run<Scalar> at_bound = run_axis<Scalar>(q, at + 2);
  q.min_speed = std::nextafter(speed, Scalar(0));
  const Run<Scalar> below = run_axis<Scalar>(q, at + 2);
  const auto last = static_cast<std::size_t>(at);
  CHECK(std::fabs(at_bound.v[last]) == speed && below.v[last] == at_bound.v[last]);
  CHECK(below.used[last] && !at_bound.used[last]);  // |v| > min_speed, strictly
  // and that |v| enters the low-speed weight at the next sample as low speed (|v| <= min_speed)
  CHECK(at_bound.w[last] == below.w[last] && at_bound.w[last + 1] > below.w[last + 1]);

  // max_low_weight: a used sample whose weight is strictly inside (0, 1); the bound set to it
  // (A: used) and one ulp below (B: not used)
  at = -1;
  for (long i = 1; i < n; ++i) {
    const auto j = static_cast<std::size_t>(i);
    if (probe.used[j] && probe.w[j] > Scalar(0) && probe.w[j] < Scalar(0.1)) { at = i; break; }
  }
  CHECK(at > 0);
  if (at > 0) {
    const auto j = static_cast<std::size_t>(at);
    q = p;
    q.max_low_weight = probe.w[j];
    const Run<Scalar> on = run_axis<Scalar>(q, at + 1);
    q.max_low_weight = std::nextafter(probe.w[j], Scalar(0));
    const Run<Scalar> off = run_axis<Scalar>(q, at + 1);
    CHECK(on.w[j] == probe.w[j] && off.w[j] == probe.w[j]);
    CHECK(on.used[j] && !off.used[j]);  // weight <= max_low_weight, inclusive
  }

  // trace_bound = n p0 (its least valid value): the first update starts at trace = n p0 and
  // still forgets, as with no bound at all (its lambda scales D, so a first update without
  // forgetting shows in every later estimate: mutant vb-oi-trace-runtime)
  q = p;
  q.trace_bound = Scalar(4) * q.p0;
  const Run<Scalar> bounded = run_axis<Scalar>(q, n);
  q.trace_bound = std::numeric_limits<Scalar>::max();
  const Run<Scalar> free_run = run_axis<Scalar>(q, n);
  long first = -1;
  for (long i = 0; i < n; ++i)
    if (bounded.used[static_cast<std::size_t>(i)]) { first = i; break; }
  CHECK(first > 0 && bounded.trace_before[static_cast<std::size_t>(first)] == Scalar(4) * q.p0);
  bool same = true;
  for (long i = 0; i < n; ++i) same = same && bounded.b[static_cast<std::size_t>(i)] == free_run.b[static_cast<std::size_t>(i)];
  CHECK(same);

}

int main() {
  const auto d = converge<double>(false, 20.0);
  const auto f = converge<float>(false, 20.0);
  converge<double>(true, 20.0);
  converge<double>(false, 20.0, true);
  CHECK_NEAR(f.b, d.b, 0.01 * std::fabs(d.b));
  CHECK_NEAR(f.a, d.a, 0.01 * std::fabs(d.a));
  CHECK_NEAR(f.friction_coulomb, d.friction_coulomb, 0.01 * std::fabs(d.friction_coulomb));
  CHECK_NEAR(f.offset, d.offset, 0.01 * std::fabs(d.offset));
  long_run_with_standstills();
  bounded_trace_at_constant_velocity();
  validation();
  selection_bounds<float>();
  selection_bounds<double>();
  return servo_uio_test::finish("test_online_identifier");
}
