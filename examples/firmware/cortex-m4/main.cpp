/// @file main.cpp
/// @brief The drive-10khz scenario in float, as a drive firmware would run it: parameters
/// validated once at start-up, then one `step` per 100 us sample with no allocation, for
/// 20000 samples (2 s). The same source is built for the Cortex-M4F (run under QEMU, output
/// over semihosting) and for the host; run.sh compares the two outputs.
///
/// Three runs:
/// 1. drive-10khz with `servo_uio::ClosedLoop<float>` (plant, encoder, the four estimators,
///    controller; the UIO compensates);
/// 2. the same, the plant driven by an ISR-shaped controller built from the parts a firmware
///    links: Encoder + Uio/Eso/Ndo/Smo + TrackingController, `u_prev` carried between samples.
///    It must give run 1's bits: the ISR is exactly what ClosedLoop does for one sample;
/// 3. the ISR on a point-to-point move whose simulated world needs no libm result, so that
///    the MCU and the host must agree bit for bit even though newlib's and glibc's sinf, cosf,
///    expf differ in the last bit (runs 1-2 call them in the plant and the reference); with
///    a load step and two bursts of non-finite encoder readings (the ISR's bad-sample policy).
///
/// 4. the model exported by `servo-cli export-firmware` (`axis_model.hpp`, generated from
///    `axis_model.toml`: a rotary axis with gravity and three cogging harmonics): its position
///    force map over a sequence of positions;
/// 5. the UIO with the exported parameters on a rotary move (one turn and back) whose torque is
///    the exported model's: F_hat against F_model(x, v) = friction(v) + PositionForce(x).
///    Runs 4-5 call sinf/cosf (the map's phase), so the MCU and the host agree within
///    tolerances (compare.py), bit for bit with one libm (portable_libm.cpp).
///
/// Output: `name = value` lines (compared with the other platform), `#` lines (informative).

#include <cstdint>
#include <cstring>
#include <limits>

#include <servo_uio/servo_uio.hpp>

#include "axis_model.hpp"
#include "platform.hpp"
#include "report.hpp"

namespace {

using Loop = servo_uio::ClosedLoop<float>;
constexpr std::int64_t kSamples = 20000;  // 2 s at 10 kHz

/// The drive-10khz scenario: 10 kHz sampling, 10 RK4 substeps, 0.1 um encoder, 200 V limit,
/// the UIO compensating. Everything else at the defaults (docs/design.md).
Loop::Params drive_10khz() noexcept {
  Loop::Params p;
  p.plant.dt = 1e-4f;
  p.plant.substeps = 10;
  p.measurement = servo_uio::Measurement::encoder;
  p.encoder_resolution = 1e-7f;
  p.voltage_limit = 200.0f;
  p.compensation = servo_uio::EstimatorKind::uio;
  return p;
}

/// What the 10 kHz control interrupt of a drive does, built from the headers a firmware links:
/// the encoder difference, the four estimators (the UIO compensates; the others run alongside,
/// as in ClosedLoop), the controller and the saturation. No allocation; the one check is on
/// the measurement (bad samples, below), since the headers' `step`s check nothing.
class DriveIsr {
 public:
  explicit DriveIsr(const Loop::Params& p) noexcept
      : encoder_(Loop::encoder_of(p)),
        uio_(Loop::uio_of(p)),
        eso_(Loop::eso_of(p)),
        ndo_(Loop::ndo_of(p)),
        smo_(Loop::smo_of(p)),
        controller_(Loop::controller_of(p)),
        limit_(p.voltage_limit),
        reset_after_(static_cast<std::int32_t>(p.k / p.plant.dt + 0.5f)) {
    encoder_.reset(p.initial.position);
  }

  /// One sample at t_n: measure, estimate over the interval that ends now (with the voltage
  /// held over it, u_prev), control, saturate; returns u_n, held until the next sample.
  ///
  /// Bad samples: the headers check nothing in `step` (a NaN fed to an estimator stays in its
  /// filter states for good, and a NaN command passes the saturation below). So the ISR checks
  /// the measurement: a non-finite one is not fed, the previous voltage (and estimate) is held.
  /// The first good sample after a gap re-seeds the encoder's difference (a difference across
  /// the gap is no velocity) and holds the voltage once more; normal steps resume on the next
  /// sample. The estimators keep their states across a short gap (they are stale by the gap
  /// only) and are reset after a gap longer than their time constant (or if their estimate is
  /// no longer finite): a reset restarts F_hat from 0, which the controller then has to ride out.
  float step(float encoder_position, const servo_uio::ReferencePoint<float>& reference) noexcept {
    if (!servo_uio::is_finite(encoder_position)) {
      ++bad_samples;
      ++gap_;
      return u_prev_;
    }
    if (gap_ > 0) {
      encoder_.reset(encoder_position);
      if (gap_ > reset_after_ || !servo_uio::is_finite(uio)) {
        uio_.reset();
        eso_.reset();
        ndo_.reset();
        smo_.reset();
        ++resets;
      }
      gap_ = 0;
      return u_prev_;
    }
    const servo_uio::EncoderReading<float> m = encoder_.step(encoder_position);
    const servo_uio::Sample<float> sample{m.position, m.velocity, u_prev_};
    uio = uio_.step(sample);
    eso = eso_.step(sample);
    ndo = ndo_.step(sample);
    smo = smo_.step(sample);
    const servo_uio::ControlTerms<float> c = controller_.step(m.position, m.velocity, reference, uio);
    const float u = c.command > limit_ ? limit_ : (c.command < -limit_ ? -limit_ : c.command);
    u_prev_ = u;
    tracking_error = c.tracking_error;
    return u;
  }

  float uio{0.0f}, eso{0.0f}, ndo{0.0f}, smo{0.0f}, tracking_error{0.0f};
  std::int32_t bad_samples{0}, resets{0};

 private:
  servo_uio::Encoder<float> encoder_;
  servo_uio::Uio<float> uio_;
  servo_uio::Eso<float> eso_;
  servo_uio::Ndo<float> ndo_;
  servo_uio::Smo<float> smo_;
  servo_uio::TrackingController<float> controller_;
  float limit_;
  std::int32_t reset_after_;  ///< gap [samples] after which the estimators restart: k / dt
  float u_prev_{0.0f};
  std::int32_t gap_{0};
};

struct Summary {
  std::uint64_t digest{0};
  servo_uio::PlantState<float> final_state{};
  float uio{0}, eso{0}, ndo{0}, smo{0}, voltage{0};
  float rms_tracking_error{0};
  float max_tracking_error{0};
  float rms_uio_error{0};
  bool finite{true};
  std::int32_t bad_samples{0}, resets{0};
};

float abs_of(float x) noexcept { return x < 0.0f ? -x : x; }

/// Run 1: the library's closed loop.
Summary run_closed_loop(const Loop::Params& p) noexcept {
  Loop loop(p);
  fw::Fnv1a64 hash;
  Summary s;
  float sum_e2 = 0.0f, sum_f2 = 0.0f;
  for (std::int64_t n = 0; n < kSamples; ++n) {
    const servo_uio::ClosedLoopRecord<float> r = loop.step();
    hash.add(r.state.position);
    hash.add(r.uio);
    hash.add(r.voltage);
    const float e = r.control.tracking_error;
    const float ef = r.force.total - r.uio;
    sum_e2 += e * e;
    sum_f2 += ef * ef;
    if (abs_of(e) > s.max_tracking_error) s.max_tracking_error = abs_of(e);
    s.finite = s.finite && servo_uio::is_finite(r.voltage) && servo_uio::is_finite(r.uio);
    s.uio = r.uio;
    s.eso = r.eso;
    s.ndo = r.ndo;
    s.smo = r.smo;
    s.voltage = r.voltage;
  }
  s.digest = hash.value();
  s.final_state = loop.plant().state();
  s.rms_tracking_error = std::sqrt(sum_e2 / static_cast<float>(kSamples));
  s.rms_uio_error = std::sqrt(sum_f2 / static_cast<float>(kSamples));
  return s;
}

/// Run 2: the same scenario, the plant (the "motor") driven by the ISR sample by sample.
Summary run_isr(const Loop::Params& p) noexcept {
  servo_uio::Plant<float> motor(p.plant);
  motor.reset(p.initial);
  DriveIsr isr(p);
  fw::Fnv1a64 hash;
  Summary s;
  for (std::int64_t n = 0; n < kSamples; ++n) {
    const float t = static_cast<float>(n) * p.plant.dt;
    const float x1 = motor.state().position;
    const float u = isr.step(x1, p.reference(t));  // the interrupt
    hash.add(x1);
    hash.add(isr.uio);
    hash.add(u);
    motor.step(u, t);  // the motor moves until the next interrupt
    s.voltage = u;
  }
  s.digest = hash.value();
  s.final_state = motor.state();
  s.uio = isr.uio;
  return s;
}

/// Quintic move 0 -> A in T, then back to 0 in T (+ - * only): position, velocity, acceleration.
servo_uio::ReferencePoint<float> quintic(float t, float A, float T) noexcept {
  const bool back = t >= T;
  const float tau = (back ? t - T : t) / T;
  const float t2 = tau * tau, t3 = t2 * tau;
  const float s = t3 * (10.0f - 15.0f * tau + 6.0f * t2);
  const float ds = 30.0f * t2 * (1.0f - 2.0f * tau + t2) / T;
  const float dds = 60.0f * tau * (1.0f - 3.0f * tau + 2.0f * t2) / (T * T);
  const float sign = back ? -1.0f : 1.0f;
  return {back ? A * (1.0f - s) : A * s, sign * A * ds, sign * A * dds};
}

/// The demo's point-to-point move: 0 -> 0.1 m in 1 s, then back.
servo_uio::ReferencePoint<float> quintic_move(float t) noexcept { return quintic(t, 0.1f, 1.0f); }

/// Run 3: a scenario whose simulated world calls no libm function whose result matters, so
/// that the host and the MCU must agree bit for bit (the core's float `step`s use + - * /
/// only): the quintic move, Coulomb + viscous friction (f_s = f_c: the Stribeck exp term is
/// multiplied by 0), no ripple, no sinusoidal load (amplitudes and frequencies 0), and a 30 N
/// load step from 0.5 s to 1.5 s applied to the motor (it enters like -F in u), and bursts of
/// 5 and 20 non-finite encoder readings at 0.75 s and 1.25 s (the ISR's bad-sample policy). All four estimators
/// are hashed.
Summary run_move(const Loop::Params& base) noexcept {
  Loop::Params p = base;
  p.plant.disturbance.friction.static_level = 10.0f;
  p.plant.disturbance.friction.coulomb_level = 10.0f;
  p.plant.disturbance.ripple = {0.0f, 0.0f, 0.0f};
  p.plant.disturbance.load = {0.0f, 0.0f, 0.0f};
  servo_uio::Plant<float> motor(p.plant);
  motor.reset(p.initial);
  DriveIsr isr(p);
  fw::Fnv1a64 hash;
  Summary s;
  float sum_e2 = 0.0f;
  for (std::int64_t n = 0; n < kSamples; ++n) {
    const float t = static_cast<float>(n) * p.plant.dt;
    const float x1 = motor.state().position;
    // Bad readings (a glitched encoder read, say): 5 samples mid-move (short: the estimators
    // carry on), 20 samples during the way back (longer than k: they are reset).
    const bool bad = (n >= 7500 && n < 7505) || (n >= 12500 && n < 12520);
    const float measured = bad ? std::numeric_limits<float>::quiet_NaN() : x1;
    const float u = isr.step(measured, quintic_move(t));
    hash.add(x1);
    hash.add(u);
    hash.add(isr.uio);
    hash.add(isr.eso);
    hash.add(isr.ndo);
    hash.add(isr.smo);
    sum_e2 += isr.tracking_error * isr.tracking_error;
    if (abs_of(isr.tracking_error) > s.max_tracking_error) s.max_tracking_error = abs_of(isr.tracking_error);
    const float load = (t >= 0.5f && t < 1.5f) ? 30.0f : 0.0f;
    motor.step(u - load, t);
    s.voltage = u;
  }
  s.digest = hash.value();
  s.final_state = motor.state();
  s.uio = isr.uio;
  s.eso = isr.eso;
  s.ndo = isr.ndo;
  s.smo = isr.smo;
  s.rms_tracking_error = std::sqrt(sum_e2 / static_cast<float>(kSamples));
  s.bad_samples = isr.bad_samples;
  s.resets = isr.resets;
  s.finite = servo_uio::is_finite(s.voltage) && servo_uio::is_finite(s.uio);
  return s;
}

/// Run 4: the exported position force F_p(x) at 1001 positions from -20 to 20 rad (a little over
/// three turns each way: every phase of the gravity and of the 24 cogging periods a turn).
constexpr int kMapPoints = 1001;
constexpr int kMapPrintEvery = 125;  // 9 values printed; all of them hashed

struct MapSummary {
  std::uint64_t digest{0};
  float printed[kMapPoints / kMapPrintEvery + 1]{};
  float max_abs{0};
};

float map_position(int i) noexcept { return -20.0f + 40.0f * static_cast<float>(i) / static_cast<float>(kMapPoints - 1); }

MapSummary run_map(const axis_model::PositionForce& pf) noexcept {
  MapSummary s;
  fw::Fnv1a64 hash;
  for (int i = 0; i < kMapPoints; ++i) {
    const float f = pf(map_position(i));
    hash.add(f);
    if (i % kMapPrintEvery == 0) s.printed[i / kMapPrintEvery] = f;
    if (abs_of(f) > s.max_abs) s.max_abs = abs_of(f);
  }
  s.digest = hash.value();
  return s;
}


struct RotarySummary {
  std::uint64_t digest{0};
  float final_uio{0}, rms_error{0}, max_error{0}, rms_force{0};
  servo_uio::Status status{};
};

/// Run 5: the UIO with the exported Params on one turn (2 pi rad in 1 s) and back, the torque
/// the axis needs computed from the exported model by inverse dynamics: over each interval the
/// held input u = b x'' - a x' + F_model(x, x') at the interval's midpoint (b x'' = a x' + u - F
/// with F = F_model). The UIO estimates F/(ks+1): F_hat - F_model is the lag of that filter
/// (scored after the start, t >= 10 k).
RotarySummary run_rotary(const axis_model::PositionForce& pf) noexcept {
  constexpr float kTurn = 6.28318548f, kT = 1.0f;
  const servo_uio::Uio<float>::Params p = axis_model::uio_params;
  RotarySummary s;
  servo_uio::Uio<float> uio;
  s.status = uio.set_params(p);
  if (!s.status) return s;
  fw::Fnv1a64 hash;
  float sum_e2 = 0.0f, sum_f2 = 0.0f;
  std::int64_t scored = 0;
  for (std::int64_t n = 1; n <= kSamples; ++n) {
    const float t = static_cast<float>(n) * p.dt;
    const servo_uio::ReferencePoint<float> mid = quintic(t - 0.5f * p.dt, kTurn, kT);
    const float u = p.b * mid.acceleration - p.a * mid.velocity + axis_model::model_force(pf, mid.position, mid.velocity);
    const servo_uio::ReferencePoint<float> now = quintic(t, kTurn, kT);
    const float estimate = uio.step({now.position, now.velocity, u});
    const float truth = axis_model::model_force(pf, now.position, now.velocity);
    const float e = estimate - truth;
    hash.add(estimate);
    s.final_uio = estimate;
    if (t < 10.0f * p.k) continue;  // the start from F_hat = 0 (it decays as exp(-t/k)): not scored
    sum_e2 += e * e;
    sum_f2 += truth * truth;
    ++scored;
    if (abs_of(e) > s.max_error) s.max_error = abs_of(e);
  }
  s.digest = hash.value();
  s.rms_error = std::sqrt(sum_e2 / static_cast<float>(scored));
  s.rms_force = std::sqrt(sum_f2 / static_cast<float>(scored));
  return s;
}

void print_status(const char* what, const servo_uio::Status& st) noexcept {
  fw::Line l;
  l.text(what).text(st ? "ok" : "invalid ");
  if (!st) l.text(st.parameter).text(" (").text(st.requirement).text(")");
  l.print();
}

}  // namespace

int main() {
  fw::write("# servo_uio firmware demo: drive-10khz in float, 20000 samples at 10 kHz\n");
#if defined(__arm__)
  fw::write("# platform: arm-none-eabi (Cortex-M4F), newlib libm\n");
#else
  fw::write("# platform: host\n");
#endif

  // Start-up: validate once; `step` never checks.
  const Loop::Params params = drive_10khz();
  const servo_uio::Status status = Loop::validate(params);
  print_status("params = ", status);
  if (!status) return 2;

  // The validation names the offending parameter (self-test with a bad filter constant).
  Loop::Params bad = params;
  bad.k = 0.0f;
  const servo_uio::Status rejected = Loop::validate(bad);
  print_status("self_test.k0 = ", rejected);
  if (rejected || std::strcmp(rejected.parameter, "k") != 0) return 2;

  const Summary a = run_closed_loop(params);
  const Summary b = run_isr(params);
  const Summary c = run_move(params);

  // The exported model: validated once at start-up, like everything else.
  axis_model::PositionForce position_force;
  const servo_uio::Status map_status = position_force.set_params();
  print_status("axis_model.position_force = ", map_status);
  print_status("axis_model.uio_params = ", servo_uio::Uio<float>::validate(axis_model::uio_params));
  if (!map_status) return 2;
  const MapSummary m = run_map(position_force);
  const RotarySummary r = run_rotary(position_force);

  fw::Line l;
  l.text("samples = ").dec(kSamples).print();
  l.text("digest.closed_loop = ").hex(a.digest, 16).print();
  l.text("digest.isr = ").hex(b.digest, 16).print();
  l.value("final.position", a.final_state.position).print();
  l.value("final.velocity", a.final_state.velocity).print();
  l.value("final.voltage", a.voltage).print();
  l.value("final.uio", a.uio).print();
  l.value("final.eso", a.eso).print();
  l.value("final.ndo", a.ndo).print();
  l.value("final.smo", a.smo).print();
  l.value("rms.tracking_error", a.rms_tracking_error).print();
  l.value("max.tracking_error", a.max_tracking_error).print();
  l.value("rms.uio_error", a.rms_uio_error).print();
  l.text("digest.move = ").hex(c.digest, 16).print();
  l.value("move.final.position", c.final_state.position).print();
  l.value("move.final.voltage", c.voltage).print();
  l.value("move.final.uio", c.uio).print();
  l.value("move.final.eso", c.eso).print();
  l.value("move.final.ndo", c.ndo).print();
  l.value("move.final.smo", c.smo).print();
  l.value("move.rms.tracking_error", c.rms_tracking_error).print();
  l.value("move.max.tracking_error", c.max_tracking_error).print();
  l.text("move.bad_samples = ").dec(c.bad_samples).print();
  l.text("move.estimator_resets = ").dec(c.resets).print();
  l.text("map.digest = ").hex(m.digest, 16).print();
  for (int i = 0; i < kMapPoints; i += kMapPrintEvery) {
    char name[16] = "map.x";
    name[5] = static_cast<char>('0' + i / kMapPrintEvery);
    name[6] = '\0';
    l.text("# map position ").text(name).text(" = ").sci(map_position(i)).print();
    l.value(name, m.printed[i / kMapPrintEvery]).print();
  }
  l.value("map.max_abs", m.max_abs).print();
  l.text("rotary.digest = ").hex(r.digest, 16).print();
  l.value("rotary.final.uio", r.final_uio).print();
  l.value("rotary.rms.error", r.rms_error).print();
  l.value("rotary.max.error", r.max_error).print();
  l.value("rotary.rms.force", r.rms_force).print();
  l.text("# sizeof ClosedLoop<float> = ").dec(static_cast<std::int64_t>(sizeof(Loop))).print();
  l.text("# sizeof DriveIsr (encoder, 4 estimators, controller) = ").dec(static_cast<std::int64_t>(sizeof(DriveIsr))).print();
  const unsigned long stack = fw::stack_used();
  if (stack != 0) l.text("# stack high-water mark = ").dec(static_cast<std::int64_t>(stack)).text(" bytes").print();

  // Self-checks (the exit status): the ISR is the closed loop, bit for bit; the loop tracks.
  int failures = 0;
  if (a.digest != b.digest || fw::bits(a.final_state.position) != fw::bits(b.final_state.position)) {
    fw::write("check: FAIL isr digest differs from the closed loop\n");
    ++failures;
  }
  if (!a.finite || !c.finite || c.bad_samples != 25 || c.resets != 1) {
    fw::write("check: FAIL non-finite voltage or estimate\n");
    ++failures;
  }
  if (!(a.rms_tracking_error < 1e-3f) || !(a.rms_uio_error < 5.0f) || !(c.max_tracking_error < 1e-3f)) {
    fw::write("check: FAIL tracking or estimation error out of bounds\n");
    ++failures;
  }
  // The exported UIO follows the exported model's torque within its filter's lag: rms error
  // after the start below 5 % of the rms torque, every estimate finite.
  if (!r.status || !servo_uio::is_finite(r.rms_error) || !(r.rms_error < 0.05f * r.rms_force) || !(m.max_abs > 0.3f)) {
    fw::write("check: FAIL exported model (map or UIO)\n");
    ++failures;
  }
  fw::write(failures == 0 ? "result = PASS\n" : "result = FAIL\n");
  return failures == 0 ? 0 : 1;
}
