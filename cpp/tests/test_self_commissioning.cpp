// Self-commissioning (docs/firmware.md, "Self-commissioning"): the plant (1) under the
// controller (22) compensating with the UIO (5), both with a model whose mass is 30 % high
// (b_m = 1.3 b, a_m = a; then a second run 30 % low, b_m = 0.7 b); the OnlineIdentifier runs on
// the same stream (the measured position, the voltage applied from this sample on). When the guard rule holds, a shadow UIO with the
// identified a, b is started and stepped beside the active one for kWarm samples (its reset
// transient decays as exp(-t/k)); then it replaces the active UIO and the controller takes the
// identified model too. Everything the loop does is the firmware sketch of docs/firmware.md.
//
// Checks (against theory computed here from the simulated truth, not from the UIO's code):
// - before the switch, F_hat - F equals the prediction of the model error,
//     e = (LPF[F] - F) + LPF[(a_m - a) x2 - (b_m - b) x2'],   LPF = 1/(ks+1),
//   x2' = (a x2 + u - F)/b from the plant's truth, LPF by its exact step response on the
//   interval averages (trapezoid of the end-point accelerations): the rms of the difference
//   <= 1 % of the rms error;
// - the guard holds (excited, enough updates, tight intervals) and the identified b, a are
//   within 1 % of the truth;
// - after the handover the rms error over as many whole reference periods (reversals masked)
//   is at most 1/10 of the one before, and it matches the same prediction with the identified
//   a, b (rms of the difference <= 20 % of the rms error after);
// - the handover is bumpless: F_hat steps by the predicted change of the model error;
// - the naive switch (set_params on the running UIO: a reset while moving) would start with
//   F_hat = -(b/k) x2 (1 + O(dt/k)) (its exact first step checked), the kick the shadow avoids;
// - the intervals alone were tight earlier, when b was still off by more than they claimed
//   (why the rule has a minimum number of updates).
// Truth: a -123 N s/m, b 0.69 kg, 10 kHz, RK4 x 4, Coulomb friction 10 N (no Stribeck, no
// viscous: the identifier's a would be a - B), an unmodelled load 3 N at 0.7 Hz, reference
// 0.05 m at 3 Hz, k1 2, k2 500, UIO k 1 ms, identifier k 5 ms, lambda 0.99999, ideal measurement.
// Prints the numbers docs/firmware.md quotes: `build/tests/cpp/tests/test_self_commissioning`.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <vector>

#include <servo_uio/controller.hpp>
#include <servo_uio/online_identifier.hpp>
#include <servo_uio/plant.hpp>
#include <servo_uio/reference.hpp>
#include <servo_uio/uio.hpp>

#include "check.hpp"

using namespace servo_uio;

namespace {
// The axis (truth) and the loop.
constexpr double kA = -123.0, kB = 0.69;        // plant: b x2' = a x2 + u - F
constexpr double kDt = 1e-4, kK = 1e-3;         // 10 kHz; UIO filter constant
constexpr double kFc = 10.0;                    // Coulomb friction [N] (no Stribeck, no viscous)
constexpr double kLoad = 3.0, kLoadHz = 0.7;    // an unmodelled load [N], [Hz]
constexpr double kRefAmp = 0.05, kRefHz = 3.0;  // reference [m], [Hz]
constexpr double kDuration = 7.0;               // [s]

// The guard rule (docs/firmware.md): the 95 % half-widths relative to the estimate.
constexpr double kRelB = 0.01, kRelA = 0.01;
constexpr long long kMinUpdates = 50000;        // 5 s of rows at 10 kHz (15 reference periods)
constexpr int kWarm = 150;                      // 15 k: the shadow's transient * exp(-15) = 3e-7

// The intervals part of the rule alone (for the record: when it first held).
bool tight(const OnlineIdentifier<double>& id) {
  const auto est = id.estimates();
  const auto se = id.standard_errors();
  return id.excited() && est.b > 0.0 && 1.96 * se.b <= kRelB * std::fabs(est.b) &&
         1.96 * se.a <= kRelA * std::fabs(est.a);
}

// The rule as docs/firmware.md writes it (templated: the float build is checked in main).
template <typename Scalar>
bool guard(const OnlineIdentifier<Scalar>& id) {
  if (!id.excited() || id.updates() < kMinUpdates) return false;
  const auto est = id.estimates();
  const auto se = id.standard_errors();
  return est.b > Scalar(0) && Scalar(1.96) * se.b <= Scalar(kRelB) * est.b &&
         Scalar(1.96) * se.a <= Scalar(kRelA) * std::fabs(est.a);  // est.b > 0 also rejects NaN
}

struct Trace {
  std::vector<double> x2, u, force, fhat, acc_start, acc_end;
};

// Exact 1/(ks+1) of a signal constant over each interval at w[i] (the interval (t_i, t_{i+1}]),
// from 0: y[i+1] = phi y[i] + (1 - phi) w[i]; y[0] = 0.
std::vector<double> lowpass(const std::vector<double>& w, double k, double dt) {
  const double phi = std::exp(-dt / k);
  std::vector<double> y(w.size(), 0.0);
  for (std::size_t i = 0; i + 1 < w.size(); ++i) y[i + 1] = phi * y[i] + (1.0 - phi) * w[i];
  return y;
}

// rms of e over [begin, end) outside the masked samples.
double rms(const std::vector<double>& e, const std::vector<bool>& keep, std::size_t begin, std::size_t end) {
  double s = 0.0;
  std::size_t n = 0;
  for (std::size_t i = begin; i < end; ++i)
    if (keep[i]) {
      s += e[i] * e[i];
      ++n;
    }
  return n ? std::sqrt(s / static_cast<double>(n)) : std::nan("");
}

// One run with the model's mass b_m = scale b: the checks, and the numbers printed.
void run(double scale) {
  const double kBModel = scale * kB;
  std::printf("b_m = %.2f b:\n", scale);
  Plant<double>::Params pp;
  pp.a = kA;
  pp.b = kB;
  pp.dt = kDt;
  pp.substeps = 4;
  pp.disturbance.friction.static_level = kFc;
  pp.disturbance.friction.coulomb_level = kFc;
  pp.disturbance.friction.viscous = 0.0;  // else the identifier's a is a - B (docs/firmware.md)
  pp.disturbance.ripple.amplitude = 0.0;
  pp.disturbance.load.amplitude = kLoad;
  pp.disturbance.load.frequency = kLoadHz;
  Plant<double> plant(pp);
  CHECK(Plant<double>::validate(pp).ok());
  SineReference<double> reference{kRefAmp, kRefHz};

  Uio<double>::Params model{kA, kBModel, kK, kDt};
  Uio<double> uio(model), shadow(model);
  TrackingController<double> controller({kA, kBModel, 2.0, 500.0});
  OnlineIdentifier<double>::Params ip;
  ip.k = 5e-3;
  ip.dt = kDt;
  ip.forgetting = 0.99999;  // memory 1/(1 - lambda) = 1e5 rows = 10 s
  OnlineIdentifier<double> id(ip);
  CHECK(OnlineIdentifier<double>::validate(ip).ok());

  const std::size_t n = static_cast<std::size_t>(std::llround(kDuration / kDt));
  Trace tr;
  for (auto* v : {&tr.x2, &tr.u, &tr.force, &tr.fhat, &tr.acc_start, &tr.acc_end}) v->assign(n, 0.0);
  double u_prev = 0.0;
  long long guard_at = -1, switch_at = -1, tight_at = -1;  // samples
  int warm = -1;                            // shadow steps left; -1: no shadow
  long long updates_at_guard = 0;
  double naive_first = std::nan(""), naive_theory = std::nan(""), naive_leading = std::nan("");
  OnlineIdentifier<double>::Estimates identified{}, identified_se{}, at_tight{};

  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) * kDt;
    const PlantState<double> x = plant.state();
    const double force = pp.disturbance(x.position, x.velocity, t);
    const Sample<double> sample{x.position, x.velocity, u_prev};
    double fhat = uio.step(sample);
    if (warm >= 0) {  // the shadow runs on the same samples
      const double f_shadow = shadow.step(sample);
      if (warm == 0) {  // the handover: the shadow's state and parameters, the controller's model
        uio = shadow;
        fhat = f_shadow;
        CHECK(controller.set_params({identified.a, identified.b, 2.0, 500.0}).ok());
        switch_at = static_cast<long long>(i);
      }
      --warm;
    }
    const double u = controller.step(x.position, x.velocity, reference(t), fhat).command;
    id.step(x.position, u);  // the voltage applied from this sample on
    plant.step(u, t, force);
    const PlantState<double> x_next = plant.state();
    tr.x2[i] = x.velocity;
    tr.u[i] = u;
    tr.force[i] = force;
    tr.fhat[i] = fhat;
    tr.acc_start[i] = (kA * x.velocity + u - force) / kB;  // x2' just after t_i (u_i applied)
    tr.acc_end[i] = (kA * x_next.velocity + u - pp.disturbance(x_next.position, x_next.velocity, t + kDt)) / kB;
    u_prev = u;
    if (tight_at < 0 && tight(id)) {
      tight_at = static_cast<long long>(i);
      at_tight = id.estimates();
    }
    if (guard_at < 0 && guard(id)) {
      guard_at = static_cast<long long>(i);
      identified = id.estimates();
      identified_se = id.standard_errors();
      updates_at_guard = id.updates();
      const Uio<double>::Params p{identified.a, identified.b, kK, kDt};
      CHECK(shadow.set_params(p).ok());  // validated; resets the shadow
      warm = kWarm;
      // The naive switch, for the record: the running UIO reset now (set_params) and stepped
      // on the next sample: F_hat = -(b/k) x2 (1 + O(dt/k)).
      Uio<double> naive = uio;
      CHECK(naive.set_params(p).ok());
      naive_first = naive.step({x_next.position, x_next.velocity, u});
      // Exact: from zero state, x2f = c x2 for the velocity ramp 0 -> x2 over dt, c = 1 - (k/dt)(1 - phi),
      // uf = (1 - phi) u, phi = exp(-dt/k); F_hat = uf + (a + b/k) x2f - (b/k) x2 ~ -(b/k) x2.
      const double phi = std::exp(-kDt / kK), c = 1.0 - (kK / kDt) * (1.0 - phi);
      naive_leading = -(identified.b / kK) * x_next.velocity;
      naive_theory = (1.0 - phi) * u + (identified.a + identified.b / kK) * c * x_next.velocity + naive_leading;
    }
  }

  CHECK(guard_at > 0);
  CHECK(switch_at == guard_at + kWarm + 1);  // kWarm + 1 shadow steps
  if (guard_at <= 0 || switch_at < 0) return;
  CHECK(std::fabs(identified.b / kB - 1.0) < 0.01);
  CHECK(std::fabs(identified.a / kA - 1.0) < 0.01);
  // Why the rule has a minimum number of updates: the intervals alone were tight much earlier,
  // when b was still off by more than the bound they claimed (the residuals are not white).
  CHECK(tight_at > 0 && tight_at < guard_at);
  CHECK(std::fabs(at_tight.b / kB - 1.0) > kRelB);
  CHECK_NEAR(naive_first, naive_theory, 1e-9 * std::fabs(naive_theory));

  // The truth, interval by interval: the mean acceleration over (t_i, t_{i+1}) (trapezoid of
  // its end points) and the mean force, each filtered exactly by 1/(ks+1).
  std::vector<double> acc(n), fmean(n), x2mean(n);
  for (std::size_t i = 0; i + 1 < n; ++i) {
    acc[i] = 0.5 * (tr.acc_start[i] + tr.acc_end[i]);
    fmean[i] = 0.5 * (tr.force[i] + tr.force[i + 1]);
    x2mean[i] = 0.5 * (tr.x2[i] + tr.x2[i + 1]);
  }
  const std::vector<double> lp_acc = lowpass(acc, kK, kDt), lp_force = lowpass(fmean, kK, kDt),
                            lp_x2 = lowpass(x2mean, kK, kDt);
  // Prediction of F_hat - F for a model (a_m, b_m).
  auto predict = [&](double am, double bm, std::size_t i) {
    return (lp_force[i] - tr.force[i]) + (am - kA) * lp_x2[i] - (bm - kB) * lp_acc[i];
  };

  // Windows: whole reference periods, the last kPeriods before the guard fired and the first
  // kPeriods starting 20 k after the handover; samples within 20 k after a reversal masked.
  const std::size_t period = static_cast<std::size_t>(std::llround(1.0 / (kRefHz * kDt)));
  constexpr std::size_t kPeriods = 3;
  const std::size_t mask = static_cast<std::size_t>(std::llround(20.0 * kK / kDt));
  std::vector<bool> keep(n, true);
  std::size_t last_reversal = 0;
  bool any = false;
  for (std::size_t i = 1; i < n; ++i) {
    if ((tr.x2[i] > 0.0) != (tr.x2[i - 1] > 0.0)) {
      last_reversal = i;
      any = true;
    }
    keep[i] = !any || i >= last_reversal + mask;
  }
  const std::size_t g = static_cast<std::size_t>(guard_at), s = static_cast<std::size_t>(switch_at);
  CHECK(g >= kPeriods * period);
  const std::size_t b0 = g - kPeriods * period, b1 = g;
  const std::size_t a0 = s + mask, a1 = a0 + kPeriods * period;
  CHECK(a1 <= n);
  if (a1 > n || g < kPeriods * period) return;

  std::vector<double> err(n), pred_before(n), pred_after(n), diff_before(n), diff_after(n);
  for (std::size_t i = 0; i < n; ++i) {
    err[i] = tr.fhat[i] - tr.force[i];
    pred_before[i] = predict(kA, kBModel, i);
    pred_after[i] = predict(identified.a, identified.b, i);
    diff_before[i] = err[i] - pred_before[i];
    diff_after[i] = err[i] - pred_after[i];
  }
  const double before = rms(err, keep, b0, b1), after = rms(err, keep, a0, a1);
  const double before_pred = rms(pred_before, keep, b0, b1), after_pred = rms(pred_after, keep, a0, a1);
  const double before_miss = rms(diff_before, keep, b0, b1), after_miss = rms(diff_after, keep, a0, a1);
  // The handover is bumpless: F_hat steps by the change of the model error (predicted F_hat with
  // the new model at s, with the old at s - 1), a few N, not by the naive switch's -(b/k) x2.
  const double jump = tr.fhat[s] - tr.fhat[s - 1];
  const double jump_theory = (tr.force[s] + pred_after[s]) - (tr.force[s - 1] + pred_before[s - 1]);
  CHECK_NEAR(jump, jump_theory, 0.05);
  std::printf("  F_hat at the handover steps by %.4g N (predicted %.4g N)\n", jump, jump_theory);
  const std::vector<bool> all(n, true);
  const double before_all = rms(err, all, b0, b1), after_all = rms(err, all, a0, a1);
  std::vector<double> lag(n);
  for (std::size_t i = 0; i < n; ++i) lag[i] = lp_force[i] - tr.force[i];
  const double lag_after = rms(lag, keep, a0, a1);

  std::printf("  intervals first tight at t = %.4f s: b = %.6g (%+.2f %%), a = %.6g (%+.2f %%)\n",
              static_cast<double>(tight_at) * kDt, at_tight.b, 100.0 * (at_tight.b / kB - 1.0), at_tight.a,
              100.0 * (at_tight.a / kA - 1.0));
  std::printf("  guard at t = %.4f s (updates %lld): b = %.6g (%+.2f %%; 1.96 se/|b| = %.2f %%), "
              "a = %.6g (%+.2f %%; 1.96 se/|a| = %.2f %%)\n",
              static_cast<double>(guard_at) * kDt, updates_at_guard, identified.b, 100.0 * (identified.b / kB - 1.0),
              100.0 * 1.96 * identified_se.b / identified.b, identified.a, 100.0 * (identified.a / kA - 1.0),
              100.0 * 1.96 * identified_se.a / std::fabs(identified.a));
  std::printf("  handover at t = %.4f s; naive set_params while moving: first F_hat = %.4g N (theory %.4g N; -(b/k) x2 = %.4g N)\n",
              static_cast<double>(switch_at) * kDt, naive_first, naive_theory, naive_leading);
  std::printf("  rms(F_hat - F), %zu periods, reversals masked: before %.4g N (predicted %.4g, miss %.3g), "
              "\n    after %.4g N (predicted %.4g, miss %.3g; lag part %.4g); ratio %.1f\n",
              kPeriods, before, before_pred, before_miss, after, after_pred, after_miss, lag_after, before / after);
  std::printf("  rms(F_hat - F), the same windows unmasked: before %.4g N, after %.4g N; ratio %.1f\n", before_all,
              after_all, before_all / after_all);

  CHECK(before_miss <= 0.01 * before);  // the model-error theory explains the error before
  CHECK(std::fabs(before / before_pred - 1.0) <= 0.01);
  CHECK(after <= 0.1 * before);         // much lower after the switch
  CHECK(after_miss <= 0.2 * after);     // and the same theory with the identified model
}
}  // namespace

int main() {
  const OnlineIdentifier<float> fresh{};
  CHECK(!guard(fresh));  // the float instantiation of the rule; nothing identified yet
  run(1.3);
  run(0.7);
  return servo_uio_test::finish("test_self_commissioning");
}
