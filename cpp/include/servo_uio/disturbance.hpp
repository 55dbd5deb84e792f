#pragma once
/// @file disturbance.hpp
/// @brief The lumped unknown dynamics F = f_f + f_r + f_p + f_l of eq. (1)-(2), with its
/// components: friction (26), ripple (25), a position force f_p (position_force_map.hpp) and
/// the load.

#include "friction.hpp"
#include "load.hpp"
#include "position_force_map.hpp"
#include "ripple.hpp"

namespace servo_uio {

/// Capacity of the plant's PositionForce: terms, and harmonics per term (gravity at 2 pi and a
/// cogging of a few harmonics at 2 pi / (pole pairs) fit with room to spare). Fixed, no heap:
/// the closed loop holds three copies (the plant's, its parameters', the feed-forward's), 560
/// bytes each in float, so that ClosedLoop<float> stays within a small MCU stack. A model file
/// may hold more (servo_cli.common.position_force: 8 terms of 64 harmonics): `replay
/// --compensate-model` evaluates any (the bindings' map holds 64), `simulate` refuses a model
/// beyond this capacity with a one-line error. Evaluation costs what a term uses (its highest
/// harmonic), not the capacity.
constexpr int kPositionForceTerms = 4;
constexpr int kPositionForceHarmonics = 8;

/// @brief A sum of position-force maps, f_p(x) = sum_{j < terms} F_j(x) [N or N m]: gravity at
/// the period 2 pi and cogging at 2 pi / (pole pairs) are two terms. `terms` = 0: no force.
/// Each map validates its own parameters when set (`set_term`), so the stored maps are always
/// valid; `validate` checks the count.
template <typename Scalar, int Terms = kPositionForceTerms, int Harmonics = kPositionForceHarmonics>
struct PositionForce {
  static_assert(Terms >= 1, "PositionForce needs room for at least one term");
  using Map = PositionForceMap<Scalar, Harmonics>;
  static constexpr int max_terms = Terms;
  static constexpr int max_harmonics = Harmonics;

  Map map[Terms]{};
  int terms{0};  ///< maps used, 0 .. Terms

  Status validate() const noexcept {
    if (terms < 0 || terms > Terms) return Status::invalid("position_force", "0 .. max_terms terms (the capacity)");
    return Status::success();
  }

  /// Sets term `index` (0-based; `terms` grows to cover it); on failure nothing changes.
  Status set_term(int index, const typename Map::Params& p) noexcept {
    if (index < 0 || index >= Terms) return Status::invalid("position_force", "0 .. max_terms terms (the capacity)");
    const Status s = map[index].set_params(p);
    if (s && index >= terms) terms = index + 1;
    return s;
  }

  void clear() noexcept { terms = 0; }

  Scalar operator()(Scalar position) const noexcept {
    Scalar sum = Scalar(0);
    for (int j = 0; j < terms; ++j) sum += map[j](position);
    return sum;
  }
};

template <typename Scalar>
struct DisturbanceComponents {
  Scalar friction{0};
  Scalar ripple{0};
  Scalar position_force{0};
  Scalar load{0};
  Scalar total{0};
};

/// @brief The lumped unknown dynamics of (2): F = f_f + f_r + f_p + f_l [N] (friction (26),
/// ripple (25), the position force, load). Without a position force (`position_force.terms`
/// = 0, the default) F is what it always was: f_p = 0 is added exactly.
template <typename Scalar>
struct Disturbance {
  StribeckFriction<Scalar> friction{};
  ForceRipple<Scalar> ripple{};
  SinusoidalLoad<Scalar> load{};
  PositionForce<Scalar> position_force{};

  Status validate() const noexcept {
    return first_error(friction.validate(), ripple.validate(), load.validate(), position_force.validate());
  }

  DisturbanceComponents<Scalar> components(Scalar position, Scalar velocity, Scalar t) const noexcept {
    DisturbanceComponents<Scalar> c;
    c.friction = friction(velocity);
    c.ripple = ripple(position);
    c.position_force = position_force(position);
    c.load = load(t);
    c.total = c.friction + c.ripple + c.position_force + c.load;
    return c;
  }

  /// F at (x, v) with the load's value given (the RK4 stages share the midpoint's load).
  Scalar with_load(Scalar position, Scalar velocity, Scalar load_value) const noexcept {
    return friction(velocity) + ripple(position) + position_force(position) + load_value;
  }

  Scalar operator()(Scalar position, Scalar velocity, Scalar t) const noexcept {
    return with_load(position, velocity, load(t));
  }
};

}  // namespace servo_uio
