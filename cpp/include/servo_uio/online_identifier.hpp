#pragma once
/// @file online_identifier.hpp
/// @brief Recursive identification of `b`, `a`, the friction levels and the offset on the
/// drive: the regression of docs/identify.md,
///   H u = b s^2 H x - a s H x + Fc H[sign(v)] + offset H[1],   H = 1/(ks+1)^2,
/// solved by recursive least squares with exponential forgetting in Bierman's UD form.
///
/// Regressors: the double-pole chains of identification_filters.hpp (`DoublePoleChain`): the
/// position with the linear hold (s^2 H x, s H x), the voltage with the zero hold (H u; the
/// voltage passed to `step` is the one applied from this sample on, the logs' and the
/// estimators' convention, so the chain takes the previous sample's voltage), the
/// friction column(s) H[sign(v)] (zero hold) and H[1] (zero hold) for the offset. The velocity
/// v = s/(k_v s+1)^2 x comes from a short chain with k_v = dt, read two samples later (its group
/// delay 2 k_v), as in identify: the rows are those of the sample two back (a latency of 2 dt),
/// their friction inputs held over each interval at the velocity at its start.
///
/// Friction: `coulomb` (Fc sign(v), plus the offset when `offset` is on) or `asymmetric`
/// (per-direction levels Fc+ [v>0] - Fc- [v<0]; they carry the offset, so `offset` must be off:
/// the three columns would be collinear while the axis moves).
///
/// Covariance P = U D U^T (U unit upper triangular, D diagonal): Bierman's update with
/// forgetting (Ljung & Soederstroem 1983, sec. 6.2) keeps P symmetric by construction and
/// positive definite as long as D > 0, which the update preserves in any precision (each D_j is
/// multiplied by beta_{j-1}/(beta_j lambda) with 0 < beta_{j-1} <= beta_j). This is the float
/// remedy.
///
/// Anti-windup: two guards. (1) Rows are taken only while |v| > min_speed and at most
/// max_low_weight of the row's filtered weight H[|v| <= min_speed] comes from low speed
/// (identify's selection near zero velocity: the friction model is invalid there, sticking),
/// so at standstill nothing
/// is updated and the estimates hold exactly. (2) A bounded trace: a step forgets (lambda < 1)
/// only while trace(P) <= trace_bound; above it lambda = 1 for that step. Chosen over directional
/// forgetting because it is O(n^2) with n <= 5, needs no extra state, and gives a hard bound on
/// P (so on the gain after a long weakly exciting phase), which is what wind-up is.
///
/// Standard errors: sqrt(P_ii sigma^2), sigma^2 the running mean of the squared a-priori
/// prediction error with the same forgetting (weight w = lambda w + 1). `excited()`: every
/// P_ii has shrunk below `excited_ratio` times its initial value p0 (each parameter has been
/// informed by the data).

#include <cmath>

#include "identification_filters.hpp"
#include "scalar.hpp"
#include "status.hpp"

namespace servo_uio {

template <typename Scalar>
class OnlineIdentifier {
 public:
  using Chain = DoublePoleChain<Scalar>;
  enum class Friction { coulomb, asymmetric };
  static constexpr int kMaxParameters = 4;

  struct Params {
    Scalar k{Scalar(5e-3)};                ///< filter constant of H [s]
    Scalar dt{Scalar(1e-4)};               ///< nominal sample time [s] (also k_v)
    Scalar forgetting{Scalar(0.9999)};     ///< lambda in (0, 1]
    Friction friction{Friction::coulomb};
    bool offset{true};                     ///< offset column H[1] (coulomb only)
    Scalar min_speed{Scalar(1e-4)};        ///< rows only while |v| > min_speed (>= 0)
    Scalar max_low_weight{Scalar(0.1)};    ///< and H[|v| <= min_speed] <= this, in [0, 1) (identify's 0.1)
    Scalar p0{Scalar(1e6)};                ///< initial covariance P = p0 I (> 0)
    Scalar trace_bound{Scalar(1e8)};       ///< forget only while trace(P) <= bound (>= n p0)
    Scalar excited_ratio{Scalar(1e-3)};    ///< excited when every P_ii < ratio p0, in (0, 1)
  };

  /// The estimates, in identify's names; the unused ones are 0.
  struct Estimates {
    Scalar b{0}, a{0}, friction_coulomb{0}, offset{0};
    Scalar friction_coulomb_positive{0}, friction_coulomb_negative{0};
  };

  static Status validate(const Params& p) noexcept {
    const Status chain = Chain::validate(typename Chain::Params{p.k, p.dt, Chain::Hold::linear});
    if (!chain) return chain;
    if (!(is_positive(p.forgetting) && p.forgetting <= Scalar(1))) return Status::invalid("forgetting", "in (0, 1]");
    if (p.friction == Friction::asymmetric && p.offset)
      return Status::invalid("offset", "off with friction asymmetric (the levels carry it)");
    if (!(is_finite(p.min_speed) && p.min_speed >= Scalar(0))) return Status::invalid("min_speed", "finite and >= 0");
    if (!(p.max_low_weight >= Scalar(0) && p.max_low_weight < Scalar(1)))
      return Status::invalid("max_low_weight", "in [0, 1)");
    if (!is_positive(p.p0)) return Status::invalid("p0", "finite and > 0");
    const int n = parameter_count(p);
    if (!(is_finite(p.trace_bound) && p.trace_bound >= Scalar(n) * p.p0))
      return Status::invalid("trace_bound", "finite and >= n p0");
    if (!(is_positive(p.excited_ratio) && p.excited_ratio < Scalar(1)))
      return Status::invalid("excited_ratio", "in (0, 1)");
    return Status::success();
  }

  static int parameter_count(const Params& p) noexcept {
    return p.friction == Friction::asymmetric ? 4 : (p.offset ? 4 : 3);
  }

  explicit OnlineIdentifier(const Params& p = Params{}) noexcept { set_params(p); }

  Status set_params(const Params& p) noexcept {
    const Status s = validate(p);
    if (!s) return s;
    params_ = p;
    n_ = parameter_count(p);
    position_.set_params({p.k, p.dt, Chain::Hold::linear});
    voltage_.set_params({p.k, p.dt, Chain::Hold::zero});
    for (int j = 0; j < 2; ++j) friction_[j].set_params({p.k, p.dt, Chain::Hold::zero});
    low_.set_params({p.k, p.dt, Chain::Hold::zero});
    velocity_.set_params({p.dt, p.dt, Chain::Hold::linear});
    reset();
    return s;
  }

  /// Restarts: the first `step` seeds the chains at rest at its values (not a row); theta = 0,
  /// P = p0 I, no residual statistics.
  void reset() noexcept {
    for (int i = 0; i < kMaxParameters; ++i) {
      theta_[i] = Scalar(0);
      d_[i] = params_.p0;
      for (int j = 0; j < kMaxParameters; ++j) u_[i][j] = Scalar(0);
    }
    sigma2_ = Scalar(0);
    weight_ = Scalar(0);
    started_ = false;
    updates_ = 0;
  }

  /// Restarts the filters only (after a gap in the data: no chain state crosses it): the next
  /// `step` seeds them; the estimates, the covariance and the residual statistics are kept.
  void restart() noexcept { started_ = false; }

  /// One sample on the nominal clock: `position` at this sample, `voltage` applied from this
  /// sample on (held until the next). Returns true when a row was used.
  /// The rows lag two samples, so the position and voltage chains step the interval two back:
  /// this step takes it as the nominal dt. After `step(x, u, dt)` with a dt other than the
  /// nominal, the next two samples must also use `step(x, u, dt)` (with the nominal dt where it
  /// is: that is bit for bit this step) for the delayed intervals to be exact; a drive on its
  /// fixed clock never mixes the two.
  bool step(Scalar position, Scalar voltage) noexcept {
    if (!begin(position, voltage)) return false;
    const Scalar v_previous = velocity_.derivative();
    velocity_.step(position);
    push(position, voltage, params_.dt);
    position_.step(xd_[2]);
    voltage_.step(ud_[2]);
    advance_held(v_previous, nullptr);
    return update();
  }

  /// One sample after an interval `dt` of its own length (irregular timing): the chains are
  /// discretised exactly over it. Returns false (and changes nothing) when dt is not in
  /// (0, 2 k_v] (k_v = the nominal dt; DoublePoleChain::interval_ok).
  bool step(Scalar position, Scalar voltage, Scalar dt) noexcept {
    if (!Chain::interval_ok(params_.dt, dt)) return false;
    if (!begin(position, voltage)) return false;
    typename Chain::Interval linear, held, vlinear, vheld;
    Chain::discretise(params_.dt, dt, vlinear, vheld);
    const Scalar v_previous = velocity_.derivative();
    velocity_.step(position, vlinear);
    push(position, voltage, dt);
    Chain::discretise(params_.k, hd_[2], linear, held);
    position_.step(xd_[2], linear);
    voltage_.step(ud_[2], held);
    advance_held(v_previous, &held);
    return update();
  }

  Estimates estimates() const noexcept { return unpack(theta_); }

  /// Standard errors sqrt(P_ii sigma^2), same layout as `estimates()`.
  Estimates standard_errors() const noexcept {
    Scalar se[kMaxParameters]{};
    for (int i = 0; i < n_; ++i) se[i] = std::sqrt(covariance_diagonal(i) * sigma2_);
    return unpack(se);
  }

  bool excited() const noexcept {
    if (updates_ == 0) return false;
    for (int i = 0; i < n_; ++i)
      if (!(covariance_diagonal(i) < params_.excited_ratio * params_.p0)) return false;
    return true;
  }

  /// P_ii = sum_{j >= i} U_ij^2 D_j.
  Scalar covariance_diagonal(int i) const noexcept {
    Scalar p = d_[i];
    for (int j = i + 1; j < n_; ++j) p += u_[i][j] * u_[i][j] * d_[j];
    return p;
  }
  Scalar trace() const noexcept {
    Scalar t(0);
    for (int i = 0; i < n_; ++i) t += covariance_diagonal(i);
    return t;
  }
  /// The UD factor's diagonal (> 0 while P is positive definite).
  Scalar ud_diagonal(int i) const noexcept { return d_[i]; }
  Scalar residual_variance() const noexcept { return sigma2_; }
  long long updates() const noexcept { return updates_; }
  int parameter_count() const noexcept { return n_; }
  const Params& params() const noexcept { return params_; }
  /// The last velocity estimate s/(k_v s+1)^2 x.
  Scalar velocity() const noexcept { return velocity_.derivative(); }
  /// The current row's low-speed weight H[|v| <= min_speed] (a row is used only while it is
  /// <= max_low_weight); 1 at rest after seeding.
  Scalar low_speed_weight() const noexcept { return low_.second(); }

 private:
  // The first sample seeds the chains at rest at its values; it is not a row.
  bool begin(Scalar position, Scalar voltage) noexcept {
    if (started_) return true;
    position_.reset(position);
    velocity_.reset(position);
    voltage_.reset(voltage);
    for (int i = 0; i < 3; ++i) {
      xd_[i] = position;
      ud_[i] = voltage;
      hd_[i] = params_.dt;
    }
    friction_[0].reset(Scalar(0));
    friction_[1].reset(friction_input(1, Scalar(0)));  // the offset column at rest: 1 (coulomb)
    low_.reset(Scalar(1));                              // at rest before the first sample
    held_voltage_ = voltage;
    padding_ = 2;
    started_ = true;
    return false;
  }

  // The delay line: xd_[0] = x_n, xd_[1] = x_{n-1}, xd_[2] = x_{n-2}; ud_[i] the voltage held over
  // the interval ending at the sample of xd_[i] (u_{n-1}, u_{n-2}, u_{n-3}); hd_[i] its length.
  void push(Scalar position, Scalar voltage, Scalar dt) noexcept {
    xd_[2] = xd_[1];
    xd_[1] = xd_[0];
    xd_[0] = position;
    ud_[2] = ud_[1];
    ud_[1] = ud_[0];
    ud_[0] = held_voltage_;
    hd_[2] = hd_[1];
    hd_[1] = hd_[0];
    hd_[0] = dt;
    held_voltage_ = voltage;
  }

  // The friction and low-speed chains over the delayed interval (t_{n-3}, t_{n-2}], held at
  // their values at its start: the velocity estimate of the previous sample (read two samples
  // later, it estimates the velocity at t_{n-3}).
  // The first two steps after seeding are the delay line's rest padding: rest inputs (v = 0).
  void advance_held(Scalar v_measured, const typename Chain::Interval* held) noexcept {
    const Scalar v_start = padding_ > 0 ? Scalar(0) : v_measured;
    if (padding_ > 0) --padding_;
    const Scalar s0 = friction_input(0, v_start), s1 = friction_input(1, v_start);
    const Scalar low = std::fabs(v_start) > params_.min_speed ? Scalar(0) : Scalar(1);
    if (held) {
      friction_[0].step(s0, *held);
      friction_[1].step(s1, *held);
      low_.step(low, *held);
    } else {
      friction_[0].step(s0);
      friction_[1].step(s1);
      low_.step(low);
    }
  }

  // The held friction inputs: coulomb sign(v) and (offset) 1; asymmetric [v>0], -[v<0].
  Scalar friction_input(int j, Scalar v) const noexcept {
    if (params_.friction == Friction::coulomb) return j == 0 ? sign(v) : Scalar(1);
    return j == 0 ? (v > Scalar(0) ? Scalar(1) : Scalar(0)) : (v < Scalar(0) ? Scalar(-1) : Scalar(0));
  }

  bool update() noexcept {
    // identify's selection: the row at t_{n-2} (its velocity: the current estimate) only while
    // the axis moves and at most max_low_weight of its filtered weight comes from |v| <= min_speed.
    if (!(std::fabs(velocity_.derivative()) > params_.min_speed && low_.second() <= params_.max_low_weight)) return false;
    Scalar phi[kMaxParameters]{};
    phi[0] = position_.second_derivative();
    phi[1] = -position_.derivative();
    phi[2] = friction_[0].second();
    if (n_ > 3) phi[3] = friction_[1].second();
    const Scalar y = voltage_.second();
    Scalar e = y;
    for (int i = 0; i < n_; ++i) e -= phi[i] * theta_[i];

    const Scalar lambda = trace() <= params_.trace_bound ? params_.forgetting : Scalar(1);
    // Bierman: f = U^T phi, g = D f.
    Scalar f[kMaxParameters], g[kMaxParameters], nu[kMaxParameters];
    for (int j = 0; j < n_; ++j) {
      f[j] = phi[j];
      for (int i = 0; i < j; ++i) f[j] += u_[i][j] * phi[i];
      g[j] = d_[j] * f[j];
    }
    Scalar beta = lambda;
    for (int j = 0; j < n_; ++j) {
      const Scalar previous = beta;
      beta = previous + f[j] * g[j];
      d_[j] = d_[j] * previous / (beta * lambda);
      nu[j] = g[j];
      const Scalar mu = -f[j] / previous;
      for (int i = 0; i < j; ++i) {
        const Scalar old = u_[i][j];
        u_[i][j] = old + nu[i] * mu;
        nu[i] += old * g[j];
      }
    }
    for (int i = 0; i < n_; ++i) theta_[i] += nu[i] / beta * e;
    weight_ = lambda * weight_ + Scalar(1);
    sigma2_ += (e * e - sigma2_) / weight_;
    ++updates_;
    return true;
  }

  Estimates unpack(const Scalar* x) const noexcept {
    Estimates r;
    r.b = x[0];
    r.a = x[1];
    if (params_.friction == Friction::coulomb) {
      r.friction_coulomb = x[2];
      if (params_.offset) r.offset = x[3];
    } else {
      r.friction_coulomb_positive = x[2];
      r.friction_coulomb_negative = x[3];
    }
    return r;
  }

  Params params_{};
  int n_{4};
  DoublePoleChain<Scalar> position_, velocity_, voltage_;
  DoublePoleChain<Scalar> friction_[2];
  DoublePoleChain<Scalar> low_;  ///< H[|v| <= min_speed]: the share of a row's weight at low speed
  Scalar xd_[3]{}, ud_[3]{}, hd_[3]{};
  Scalar theta_[kMaxParameters]{};
  Scalar u_[kMaxParameters][kMaxParameters]{};
  Scalar d_[kMaxParameters]{};
  Scalar held_voltage_{0};
  Scalar sigma2_{0}, weight_{0};
  bool started_{false};
  int padding_{0};  ///< steps left whose delayed sample is still the seed (rest)
  long long updates_{0};
};

}  // namespace servo_uio
