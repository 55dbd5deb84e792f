#pragma once
/// @file closed_loop.hpp
/// @brief The paper's simulation study: the plant (1) under the controller (22), with the four
/// estimators running side by side on the same measured signals and one of them (or none)
/// compensating F. Fixed step; no heap; one `step()` per control sample.

#include <cstdint>
#include <limits>

#include "controller.hpp"
#include "encoder.hpp"
#include "eso.hpp"
#include "ndo.hpp"
#include "plant.hpp"
#include "reference.hpp"
#include "smo.hpp"
#include "uio.hpp"

namespace servo_uio {

/// Which estimate the controller compensates with.
enum class EstimatorKind : std::uint8_t { none = 0, uio = 1, eso = 2, ndo = 3, smo = 4 };

/// What the controller and the estimators see.
enum class Measurement : std::uint8_t {
  ideal = 0,    ///< the true x1 and x2 (the paper's continuous-time study)
  encoder = 1,  ///< quantised position, velocity by backward difference (a drive)
};

template <typename Scalar>
struct ClosedLoopRecord {
  std::int64_t index{0};
  Scalar time{0};
  PlantState<Scalar> state{};                  ///< true x1, x2 at t_n
  DisturbanceComponents<Scalar> force{};       ///< true F and its components at t_n
  ReferencePoint<Scalar> reference{};
  EncoderReading<Scalar> measured{};           ///< what the drive measures at t_n
  Scalar uio{0}, eso{0}, ndo{0}, smo{0};       ///< estimates of F at t_n
  ControlTerms<Scalar> control{};
  Scalar voltage{0};                           ///< applied from t_n on (after saturation) [V]
};

/// @brief The paper's simulation study: the plant (1) under the controller (22), the UIO (5),
/// ESO (12), NDO (14) and SMO (16)+(18) side by side on the measured signals, one of them (or
/// none) compensating F; one step() per control sample of dt [s].
template <typename Scalar>
class ClosedLoop {
 public:
  struct Params {
    typename Plant<Scalar>::Params plant{};  ///< a, b, disturbance, dt, substeps
    SineReference<Scalar> reference{};
    Scalar k1{Scalar(2)};
    Scalar k2{Scalar(500)};
    Scalar k{Scalar(1e-3)};       ///< UIO filter constant [s]
    Scalar p{Scalar(1000)};       ///< ESO pole [rad/s]
    Scalar L{Scalar(1000)};       ///< NDO gain [1/s]
    Scalar sigma{Scalar(100)};    ///< SMO switching gain [N]
    Scalar smo_k{Scalar(1e-3)};   ///< SMO output filter constant [s]
    Measurement measurement{Measurement::ideal};
    Scalar encoder_resolution{Scalar(0)};  ///< [m/count], 0 = ideal position
    Scalar voltage_limit{std::numeric_limits<Scalar>::infinity()};  ///< |u| <= limit [V]
    EstimatorKind compensation{EstimatorKind::uio};
    PlantState<Scalar> initial{};
    /// The controller's known position force, fed forward at the measured position (22); no
    /// terms (the default): none.
    PositionForce<Scalar> position_feedforward{};
  };

  static typename Uio<Scalar>::Params uio_of(const Params& p) noexcept { return {p.plant.a, p.plant.b, p.k, p.plant.dt}; }
  static typename Eso<Scalar>::Params eso_of(const Params& p) noexcept { return {p.plant.a, p.plant.b, p.p, p.plant.dt}; }
  static typename Ndo<Scalar>::Params ndo_of(const Params& p) noexcept { return {p.plant.a, p.plant.b, p.L, p.plant.dt}; }
  static typename Smo<Scalar>::Params smo_of(const Params& p) noexcept { return {p.plant.a, p.plant.b, p.sigma, p.smo_k, p.plant.dt}; }
  static typename TrackingController<Scalar>::Params controller_of(const Params& p) noexcept { return {p.plant.a, p.plant.b, p.k1, p.k2}; }
  static typename Encoder<Scalar>::Params encoder_of(const Params& p) noexcept { return {p.encoder_resolution, p.plant.dt}; }

  static Status validate(const Params& p) noexcept {
    const Status plant = Plant<Scalar>::validate(p.plant);
    if (!plant) return plant;
    const Status ref = p.reference.validate();
    if (!ref) return ref;
    if (!(p.voltage_limit > Scalar(0))) return Status::invalid("voltage_limit", "> 0 (inf = no saturation)");
    if (p.measurement != Measurement::ideal && p.measurement != Measurement::encoder) return Status::invalid("measurement", "ideal or encoder");
    if (static_cast<std::uint8_t>(p.compensation) > 4) return Status::invalid("estimator", "none, uio, eso, ndo or smo");
    if (!is_finite(p.initial.position)) return Status::invalid("initial_position", "finite");
    if (!is_finite(p.initial.velocity)) return Status::invalid("initial_velocity", "finite");
    if (!p.position_feedforward.validate()) return Status::invalid("position_feedforward", "0 .. max_terms terms (the capacity)");
    const Status k = Uio<Scalar>::validate(uio_of(p));
    if (!k) return k;
    const Status e = Eso<Scalar>::validate(eso_of(p));
    if (!e) return e;
    const Status n = Ndo<Scalar>::validate(ndo_of(p));
    if (!n) return n;
    Status s = Smo<Scalar>::validate(smo_of(p));
    if (!s) {
      if (s.parameter[0] == 'k' && s.parameter[1] == '\0') s.parameter = "smo_k";
      return s;
    }
    const Status c = TrackingController<Scalar>::validate(controller_of(p));
    if (!c) return c;
    return Encoder<Scalar>::validate(encoder_of(p));
  }

  explicit ClosedLoop(const Params& p = Params{}) noexcept { status_ = set_params(p); }

  /// Validates and applies `p`, then resets; on failure nothing changes.
  Status set_params(const Params& p) noexcept {
    const Status s = validate(p);
    if (!s) return s;
    params_ = p;
    plant_.set_params(p.plant);
    uio_.set_params(uio_of(p));
    eso_.set_params(eso_of(p));
    ndo_.set_params(ndo_of(p));
    smo_.set_params(smo_of(p));
    controller_.set_params(controller_of(p));
    encoder_.set_params(encoder_of(p));
    status_ = s;
    reset();
    return s;
  }

  void reset() noexcept {
    plant_.reset(params_.initial);
    uio_.reset();
    eso_.reset();
    ndo_.reset();
    smo_.reset();
    encoder_.reset(params_.initial.position);
    previous_voltage_ = Scalar(0);
    previous_known_ = Scalar(0);
    index_ = 0;
  }

  /// One control sample: measure at t_n, estimate, control, then integrate to t_{n+1}.
  ClosedLoopRecord<Scalar> step() noexcept {
    ClosedLoopRecord<Scalar> r;
    r.index = index_;
    r.time = static_cast<Scalar>(index_) * params_.plant.dt;
    r.state = plant_.state();
    r.force = params_.plant.disturbance.components(r.state.position, r.state.velocity, r.time);
    r.reference = params_.reference(r.time);
    if (params_.measurement == Measurement::encoder) {
      r.measured = encoder_.step(r.state.position);
    } else {
      r.measured.position = r.state.position;
      r.measured.velocity = r.state.velocity;
    }
    // With a position feed-forward the estimators see the voltage less the feed-forward it held
    // (u - F_ff: the known part taken out), so they estimate the rest, F - F_ff; the controller
    // adds both, and the record holds F_hat + F_ff(x1), the loop's estimate of F.
    const bool feeds_forward = params_.position_feedforward.terms > 0;
    const Scalar known = feeds_forward ? params_.position_feedforward(r.measured.position) : Scalar(0);
    const Sample<Scalar> sample{r.measured.position, r.measured.velocity, previous_voltage_ - previous_known_};
    r.uio = uio_.step(sample);
    r.eso = eso_.step(sample);
    r.ndo = ndo_.step(sample);
    r.smo = smo_.step(sample);
    r.control = controller_.step(r.measured.position, r.measured.velocity, r.reference, compensation(r), known);
    if (feeds_forward) {
      r.uio += known;
      r.eso += known;
      r.ndo += known;
      r.smo += known;
    }
    previous_known_ = known;
    const Scalar lim = params_.voltage_limit;
    const Scalar u = r.control.command;
    // Saturate; a non-finite command (it cannot arise from validated parameters) applies 0 V.
    r.voltage = !is_finite(u) ? Scalar(0) : (u > lim ? lim : (u < -lim ? -lim : u));
    plant_.step(r.voltage, r.time, r.force.total);  // F at t_n is already known
    previous_voltage_ = r.voltage;
    ++index_;
    return r;
  }

  /// Runs `n` samples, handing each record to `sink(const ClosedLoopRecord&)`.
  template <typename Sink>
  void run(std::int64_t n, Sink&& sink) noexcept(noexcept(sink(std::declval<const ClosedLoopRecord<Scalar>&>()))) {
    for (std::int64_t i = 0; i < n; ++i) {
      const ClosedLoopRecord<Scalar> r = step();
      sink(r);
    }
  }

  Status status() const noexcept { return status_; }
  const Params& params() const noexcept { return params_; }
  const Plant<Scalar>& plant() const noexcept { return plant_; }
  const Uio<Scalar>& uio() const noexcept { return uio_; }
  const Eso<Scalar>& eso() const noexcept { return eso_; }
  const Ndo<Scalar>& ndo() const noexcept { return ndo_; }
  const Smo<Scalar>& smo() const noexcept { return smo_; }

 private:
  Scalar compensation(const ClosedLoopRecord<Scalar>& r) const noexcept {
    switch (params_.compensation) {
      case EstimatorKind::uio: return r.uio;
      case EstimatorKind::eso: return r.eso;
      case EstimatorKind::ndo: return r.ndo;
      case EstimatorKind::smo: return r.smo;
      case EstimatorKind::none: break;
    }
    return Scalar(0);
  }

  Params params_{};
  Status status_{};
  Plant<Scalar> plant_{};
  Uio<Scalar> uio_{};
  Eso<Scalar> eso_{};
  Ndo<Scalar> ndo_{};
  Smo<Scalar> smo_{};
  TrackingController<Scalar> controller_{};
  Encoder<Scalar> encoder_{};
  Scalar previous_voltage_{0};
  Scalar previous_known_{0};  ///< the feed-forward held with previous_voltage_
  std::int64_t index_{0};
};

}  // namespace servo_uio
