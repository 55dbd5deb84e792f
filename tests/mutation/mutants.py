"""The mutants of tests/mutation/run.py (docs/testing.md).

Each mutant: ``id``, ``file`` (relative to the repository), ``old`` (an exact snippet that must
occur exactly once in the file), ``new`` (its replacement), ``description``, the tests that
should kill it (``ctest``: test program names; ``pytest``: files or node ids) and, when it is
equivalent (the same output, explained in docs/testing.md), ``equivalent``: the reason.
Snippets are kept small, so that a refactoring around them leaves them applicable.
"""
from __future__ import annotations

H = "cpp/include/servo_uio/"

# Test selections: the existing suite, and the independent tests (tests/independent, the new
# ctest programs). Each mutant names those that should catch it.
CT_EST = ["test_uio", "test_eso", "test_smo", "test_estimator_contract", "test_float_double", "test_sample_guard",
          "test_estimators_independent"]
CT_PLANT = ["test_closed_loop", "test_plant_independent"]
PY_EST = ["tests/test_estimators.py", "tests/test_theorem1.py", "tests/independent/test_estimators_scipy.py"]
PY_PLANT = ["tests/test_scenario.py", "tests/test_reference_closed_loop.py", "tests/independent/test_plant_controller.py"]
PY_REPLAY = ["tests/test_replay.py", "tests/test_bad_samples.py", "tests/independent/test_replay_independent.py"]
PY_TUNE = ["tests/test_bode.py", "tests/independent/test_tune_independent.py"]
PY_FIT = ["tests/test_emps.py", "tests/independent/test_tune_independent.py"]
PY_METRICS = ["tests/test_scenario.py", "tests/independent/test_replay_independent.py"]


def m(id, file, old, new, description, ctest=(), pytest=(), equivalent=None):
    return {"id": id, "file": file, "old": old, "new": new, "description": description, "ctest": list(ctest),
            "pytest": list(pytest), "equivalent": equivalent}


def est(id, file, old, new, description, **kw):
    return m(id, H + file, old, new, description, ctest=kw.pop("ctest", CT_EST), pytest=kw.pop("pytest", PY_EST), **kw)


def plant(id, file, old, new, description, **kw):
    return m(id, H + file, old, new, description, ctest=kw.pop("ctest", CT_PLANT), pytest=kw.pop("pytest", PY_PLANT), **kw)


MUTANTS = [
    # -- uio.hpp ---------------------------------------------------------------------------------
    est("uio-b-over-k", "uio.hpp", "b_over_k_ = p.b / p.k;", "b_over_k_ = p.b / p.k * Scalar(1.01);", "b/k +1 %"),
    est("uio-a-coef", "uio.hpp", "a_plus_b_over_k_ = p.a + b_over_k_;", "a_plus_b_over_k_ = Scalar(1.01) * p.a + b_over_k_;",
        "a +1 % in a x2f"),
    est("uio-voltage-coef", "uio.hpp", "return uf + a_plus_b_over_k_", "return Scalar(0.99) * uf + a_plus_b_over_k_",
        "voltage chain uf -1 %"),
    est("uio-velocity-held", "uio.hpp", "velocity_filter_.update_ramp(previous_velocity_, s.velocity)",
        "velocity_filter_.update_held(s.velocity)", "velocity filter held (ZOH) instead of linear (FOH)"),
    est("uio-k-half", "uio.hpp", "velocity_filter_.set_parameters(p.dt, p.k);",
        "velocity_filter_.set_parameters(p.dt, Scalar(0.5) * p.k);", "velocity filter constant halved"),
    est("uio-voltage-k", "uio.hpp", "voltage_filter_.set_parameters(p.dt, p.k);",
        "voltage_filter_.set_parameters(p.dt, Scalar(1.01) * p.k);", "voltage filter constant +1 %"),
    est("uio-prev-velocity", "uio.hpp", "previous_velocity_ = s.velocity;\n    return output",
        "previous_velocity_ = Scalar(0);\n    return output", "previous velocity never stored (ramp from 0)"),
    est("uio-sign", "uio.hpp", "- b_over_k_ * x2;", "+ b_over_k_ * x2;", "sign of b (x2 - x2f)/k"),
    # -- uio_position.hpp ------------------------------------------------------------------------
    est("uiop-voltage-10pct", "uio_position.hpp", "c.held[i] = static_cast<Scalar>(gh[i]);",
        "c.held[i] = static_cast<Scalar>(1.1 * gh[i]);", "voltage chain input gain +10 % (the audit's mutant)"),
    est("uiop-voltage-1pct", "uio_position.hpp", "c.held[1] * s.voltage;", "c.held[1] * Scalar(1.01) * s.voltage;",
        "voltage chain, second stage input +1 %"),
    est("uiop-b-over-k2", "uio_position.hpp", "static_cast<double>(p.b) / (k * k)", "1.01 * static_cast<double>(p.b) / (k * k)",
        "b/k^2 +1 %"),
    est("uiop-a-over-k", "uio_position.hpp", "static_cast<double>(p.a) / k)", "1.01 * static_cast<double>(p.a) / k)",
        "a/k +1 %"),
    est("uiop-position-held", "uio_position.hpp", "c.ramp_previous[0] * x0 + c.ramp_current[0] * x1;",
        "(c.ramp_previous[0] + c.ramp_current[0]) * x1;", "first position stage held instead of linear"),
    est("uiop-input-column", "uio_position.hpp", "const double bx[2] = {1.0 / k, 0.0};", "const double bx[2] = {1.01 / k, 0.0};",
        "input column 1/k +1 %"),
    est("uiop-coupling", "uio_position.hpp", "{1.0 / k, 0.0}};", "{1.01 / k, 0.0}};", "stage coupling 1/k +1 % (N matrix)"),
    est("uiop-index-w", "uio_position.hpp", "(y0n - y1n) + w1n;", "(y0n - y1n) + w0n;", "index: w1 -> w0 (1/(ks+1) u)"),
    est("uiop-reset-position", "uio_position.hpp", "y_[0] = y_[1] = position;", "y_[0] = y_[1] = Scalar(0);",
        "reset(position) rests at 0", pytest=PY_EST + PY_REPLAY),
    est("uiop-sign", "uio_position.hpp", "estimate_ = -b_over_k2_ *", "estimate_ = b_over_k2_ *", "sign of the b/k^2 term"),
    est("uiop-previous", "uio_position.hpp", "previous_position_ = x1;", "previous_position_ = x0;",
        "previous position never advanced (sample shift)"),
    # -- first_order_filter.hpp ------------------------------------------------------------------
    est("fof-c", "first_order_filter.hpp", "const double c = complement / r;", "const double c = 1.01 * complement / r;",
        "FOH coefficient c +1 %"),
    est("fof-ramp-prev", "first_order_filter.hpp", "static_cast<Scalar>(c - pole)",
        "static_cast<Scalar>(1.01 * (c - pole))", "FOH previous-input gain +1 %"),
    est("fof-hold-gain", "first_order_filter.hpp", "static_cast<Scalar>(complement)",
        "static_cast<Scalar>(1.01 * complement)", "ZOH gain 1 - pole +1 %"),
    est("fof-pole", "first_order_filter.hpp", "const double pole = std::exp(-r);", "const double pole = std::exp(-1.01 * r);",
        "pole exp(-dt/tau) -> exp(-1.01 dt/tau)"),
    est("fof-update-held", "first_order_filter.hpp", "c.ramp_previous * previous + c.ramp_current * current + c.hold_gain * held",
        "c.hold_gain * current + Scalar(0) * previous + c.hold_gain * held",
        "combined update: ramp part held (NDO velocity ZOH)"),
    est("fof-ramp-swap", "first_order_filter.hpp", "state_ = c.pole * state_ + c.ramp_previous * previous + c.ramp_current * current;",
        "state_ = c.pole * state_ + c.ramp_current * previous + c.ramp_previous * current;", "FOH coefficients swapped"),
    # -- double_pole.hpp -------------------------------------------------------------------------
    est("dp-phi", "double_pole.hpp", "d.phi[i][j] = e * (id + n[i][j] * dt);", "d.phi[i][j] = e * (id + 1.01 * n[i][j] * dt);",
        "Phi: N dt term +1 %"),
    est("dp-m", "double_pole.hpp", "d.m[i][j] = g0 * id + g1 * n[i][j];", "d.m[i][j] = g0 * id + 1.01 * g1 * n[i][j];",
        "M: g1 N +1 %"),
    est("dp-q", "double_pole.hpp", "d.q[i][j] = g1 * id + g2 * n[i][j];", "d.q[i][j] = g1 * id + 1.01 * g2 * n[i][j];",
        "Q: g2 N +1 %"),
    est("dp-ramp-swap", "double_pole.hpp", "previous[i] = qb;\n      current[i] = m[i][0] * b[0] + m[i][1] * b[1] - qb;",
        "current[i] = qb;\n      previous[i] = m[i][0] * b[0] + m[i][1] * b[1] - qb;", "FOH columns swapped"),
    est("dp-moment", "double_pole.hpp", "sum += term / static_cast<double>(order + j + 1);",
        "sum += term / static_cast<double>(order + j + 2);", "moment series denominator off by one"),
    est("dp-series-short", "double_pole.hpp", "for (int j = 0; j < 24; ++j)", "for (int j = 0; j < 2; ++j)",
        "moment series truncated to 2 terms"),
    est("dp-exp", "double_pole.hpp", "const double e = std::exp(-p * dt);", "const double e = std::exp(-1.01 * p * dt);",
        "Phi's exp(-p dt) +1 % in the exponent"),
    # -- eso.hpp ---------------------------------------------------------------------------------
    est("eso-beta1-half", "eso.hpp", "const double beta1 = 2.0 * p;", "const double beta1 = 1.0 * p;",
        "beta1 halved (the audit's mutant)"),
    est("eso-beta2", "eso.hpp", "const double beta2 = p * p;", "const double beta2 = 1.01 * p * p;", "beta2 +1 %"),
    est("eso-bv-a", "eso.hpp", "{a / b + beta1, -b * beta2}", "{1.01 * a / b + beta1, -b * beta2}", "velocity column a/b +1 %"),
    est("eso-bv-2", "eso.hpp", "{a / b + beta1, -b * beta2}", "{a / b + beta1, -1.01 * b * beta2}",
        "velocity column b beta2 +1 %"),
    est("eso-bu", "eso.hpp", "const double bu[2] = {1.0 / b, 0.0};", "const double bu[2] = {1.01 / b, 0.0};",
        "voltage column 1/b +1 %"),
    est("eso-index", "eso.hpp", "previous_velocity_ = s.velocity;\n    return state_(1);",
        "previous_velocity_ = s.velocity;\n    return state_(0);", "index: returns z1 instead of z2"),
    est("eso-n12", "eso.hpp", "{{p - beta1, -1.0 / b}", "{{p - beta1, -1.01 / b}", "A[0][1] = -1/b +1 %"),
    est("eso-velocity-held", "eso.hpp", "d.ramp(bv, vp, vc);", "d.held(bv, vc);\n    vp[0] = 0.0;\n    vp[1] = 0.0;",
        "velocity held (ZOH) instead of linear"),
    est("eso-shift", "eso.hpp", "velocity_current_ * s.velocity +", "velocity_current_ * previous_velocity_ +",
        "current velocity replaced by the previous one (sample shift)"),
    # -- ndo.hpp ---------------------------------------------------------------------------------
    est("ndo-lb", "ndo.hpp", "lb_ = p.L * p.b;", "lb_ = Scalar(1.01) * p.L * p.b;", "L b +1 %"),
    est("ndo-gain-a", "ndo.hpp", "gain_ = p.a + lb_;", "gain_ = Scalar(1.01) * p.a + lb_;", "a +1 % in (a + L b)"),
    est("ndo-pole", "ndo.hpp", "filter_.set_parameters(p.dt, Scalar(1) / p.L);",
        "filter_.set_parameters(p.dt, Scalar(1.01) / p.L);", "filter constant 1/L +1 %"),
    est("ndo-voltage", "ndo.hpp", "gain_ * s.velocity, s.voltage);", "gain_ * s.velocity, Scalar(1.01) * s.voltage);",
        "voltage +1 %"),
    est("ndo-sign", "ndo.hpp", "estimate_ = z - lb_ * s.velocity;\n    return estimate_;",
        "estimate_ = z + lb_ * s.velocity;\n    return estimate_;", "sign of L b x2"),
    # -- smo.hpp ---------------------------------------------------------------------------------
    est("smo-sign", "smo.hpp", "switching_ = sign(s.velocity - velocity_estimate_);\n    return estimate;",
        "switching_ = sign(velocity_estimate_ - s.velocity);\n    return estimate;", "switching sign flipped (the audit's mutant)"),
    est("smo-dt-over-b", "smo.hpp", "dt_over_b_ = p.dt / p.b;", "dt_over_b_ = Scalar(1.01) * p.dt / p.b;", "dt/b +1 %"),
    est("smo-velocity-held", "smo.hpp", "Scalar(0.5) * (previous_velocity_ + s.velocity);\n    velocity_estimate_ += dt_over_b_",
        "s.velocity;\n    velocity_estimate_ += dt_over_b_",
        "velocity held (end value) instead of linear (trapezoid)"),
    est("smo-a", "smo.hpp", "dt_over_b_ * (params_.a * mean_velocity", "dt_over_b_ * (Scalar(1.01) * params_.a * mean_velocity",
        "a +1 %"),
    est("smo-voltage", "smo.hpp", "dt_over_b_ * (params_.a * mean_velocity + s.voltage",
        "dt_over_b_ * (params_.a * mean_velocity + Scalar(1.01) * s.voltage",
        "voltage +1 %"),
    est("smo-filter-gain", "smo.hpp", "filter_.update_held(-injection)", "filter_.update_held(-Scalar(1.01) * injection)",
        "filtered injection +1 %"),
    est("smo-k", "smo.hpp", "filter_.set_parameters(p.dt, p.k);", "filter_.set_parameters(p.dt, Scalar(1.01) * p.k);",
        "output filter constant +1 %"),
    # -- controller.hpp --------------------------------------------------------------------------
    plant("ctl-no-k2e", "controller.hpp", "t.sliding_variable = de + params_.k2 * e;", "t.sliding_variable = de;",
          "+ k2 e removed from p (the audit's mutant)"),
    plant("ctl-k1", "controller.hpp", "t.feedback = -params_.k1 * t.sliding_variable;",
          "t.feedback = -Scalar(1.01) * params_.k1 * t.sliding_variable;", "k1 +1 %"),
    plant("ctl-damping", "controller.hpp", "t.damping = -params_.a * velocity;", "t.damping = -Scalar(1.01) * params_.a * velocity;",
          "damping a +1 %"),
    plant("ctl-ff-sign", "controller.hpp", "(params_.k2 * de - ref.acceleration)", "(params_.k2 * de + ref.acceleration)",
          "sign of x1d'' in the feedforward"),
    plant("ctl-ff-b", "controller.hpp", "t.feedforward = -params_.b *", "t.feedforward = -Scalar(1.01) * params_.b *",
          "feedforward b +1 %"),
    plant("ctl-de-sign", "controller.hpp", "const Scalar de = velocity - ref.velocity;", "const Scalar de = velocity + ref.velocity;",
          "sign of x1d' in e'"),
    plant("ctl-default-k2", "controller.hpp", "Scalar k2{Scalar(500)};", "Scalar k2{Scalar(505)};", "default k2 500 -> 505"),
    # -- friction.hpp, ripple.hpp, load.hpp ------------------------------------------------------
    plant("fric-exponent", "friction.hpp", "std::exp(-r * r)", "std::exp(-std::fabs(r))",
          "Stribeck exponent 2 -> 1 (the audit's mutant)"),
    plant("fric-fs-fc", "friction.hpp", "(static_level - coulomb_level)", "(static_level - Scalar(1.01) * coulomb_level)",
          "f_s - f_c: f_c +1 %"),
    plant("fric-viscous", "friction.hpp", "viscous * velocity;", "Scalar(1.01) * viscous * velocity;", "B +1 %"),
    plant("fric-xs", "friction.hpp", "velocity / stribeck_velocity;", "velocity / (Scalar(1.01) * stribeck_velocity);",
          "x_s +1 %"),
    plant("fric-default-fs", "friction.hpp", "static_level{Scalar(20)}", "static_level{Scalar(20.2)}", "default f_s 20 -> 20.2"),
    plant("fric-default-xs", "friction.hpp", "stribeck_velocity{Scalar(0.1)}", "stribeck_velocity{Scalar(0.101)}",
          "default x_s 0.1 -> 0.101"),
    plant("rip-phase-default", "ripple.hpp", "Scalar(0.05 * 3.14159265358979323846)", "Scalar(0.06 * 3.14159265358979323846)",
          "default ripple phase 0.05 pi -> 0.06 pi (the audit's mutant)"),
    plant("rip-phase-sign", "ripple.hpp", "spatial_frequency * position + phase", "spatial_frequency * position - phase",
          "sign of the ripple phase"),
    plant("rip-omega-default", "ripple.hpp", "spatial_frequency{Scalar(314)}", "spatial_frequency{Scalar(317)}",
          "default omega 314 -> 317"),
    plant("rip-amplitude", "ripple.hpp", "return amplitude * std::sin", "return Scalar(1.01) * amplitude * std::sin",
          "A_r +1 %"),
    plant("load-2pi", "load.hpp", "std::sin(Scalar(2 * 3.14159265358979323846) * frequency", "std::sin(Scalar(3.14159265358979323846) * frequency",
          "load angular frequency pi f instead of 2 pi f"),
    plant("load-default-amp", "load.hpp", "amplitude{Scalar(50)}", "amplitude{Scalar(50.5)}", "default load 50 -> 50.5 N"),
    plant("load-phase-sign", "load.hpp", "frequency * t + phase);", "frequency * t - phase);", "sign of the load phase"),
    # -- position_force_map.hpp, disturbance.hpp, the feed-forward (issue 22) --------------------
    m("pfm-recurrence", H + "position_force_map.hpp", "const Scalar s_next = two_c1 * s_n - s_prev;",
      "const Scalar s_next = two_c1 * s_n - Scalar(1.01) * s_prev;", "Chebyshev recurrence of sin(n theta): s_{n-1} +1 %",
      ctest=["test_position_force_map"], pytest=["tests/test_position_force_sim_replay.py"]),
    m("pfm-phase-coefficient", H + "position_force_map.hpp", "p.amplitude[i] * std::sin(p.phase[i])",
      "p.amplitude[i] * std::sin(Scalar(1.01) * p.phase[i])", "cos(n theta) coefficient: phase +1 %",
      ctest=["test_position_force_map"], pytest=["tests/test_position_force_sim_replay.py"]),
    m("pfm-floor-reduction", H + "position_force_map.hpp", "Scalar r = std::fmod(position, params_.period);",
      "Scalar r = (position * inverse_period_ - std::floor(position * inverse_period_)) * params_.period;",
      "phase reduced through x/P - floor(x/P) (float loses the fraction far from 0)",
      ctest=["test_position_force_map"]),
    m("dist-no-position-force-rk4", H + "disturbance.hpp",
      "return friction(velocity) + ripple(position) + position_force(position) + load_value;",
      "return friction(velocity) + ripple(position) + load_value;", "position force left out of the RK4 stages",
      ctest=["test_position_force_map"], pytest=["tests/test_position_force_sim_replay.py", "tests/test_reference_closed_loop.py"]),
    m("cl-feedforward-not-removed", H + "closed_loop.hpp", "previous_voltage_ - previous_known_",
      "previous_voltage_", "the estimators fed u, not u - F_ff (the known force counted twice)",
      ctest=[], pytest=["tests/test_position_force_sim_replay.py", "tests/test_reference_closed_loop.py"]),
    m("ctl-position-feedforward", H + "controller.hpp", "t.compensation + t.position_feedforward + t.damping",
      "t.compensation + Scalar(1.01) * t.position_feedforward + t.damping", "position feed-forward +1 %",
      ctest=["test_position_force_map"], pytest=["tests/test_position_force_sim_replay.py", "tests/test_reference_closed_loop.py"]),
    m("mf-stribeck-excess", "servo_cli/common/model_force.py", "level = level + excess * np.exp(",
      "level = level + 1.01 * excess * np.exp(", "model force: Stribeck excess +1 %",
      pytest=["tests/test_position_force_sim_replay.py"]),
    m("chain-midpoint", "servo_cli/replay/chain.py", "self.model_force.evaluate(x_prev + 0.5 * moved,",
      "self.model_force.evaluate(x,", "compensation at the sample, not the interval's midpoint",
      pytest=["tests/test_position_force_sim_replay.py"]),
    # -- plant.hpp -------------------------------------------------------------------------------
    plant("rk4-weight-x", "plant.hpp", "(k1x + Scalar(2) * k2x + Scalar(2) * k3x + k4x)", "(k1x + Scalar(2) * k2x + k3x + Scalar(2) * k4x)",
          "RK4 position weights 1-2-2-1 -> 1-2-1-2"),
    plant("rk4-index-v", "plant.hpp", "Scalar(2) * k3v + k4v);", "Scalar(2) * k3v + k3v + Scalar(0) * k4v);", "RK4: k4v -> k3v"),
    plant("rk4-load-mid", "plant.hpp", "const Scalar load_mid = d.load(ti + half);", "const Scalar load_mid = d.load(ti);",
          "midpoint load evaluated at the start"),
    plant("rk4-x4-half", "plant.hpp", "x.velocity + h * k3v};", "x.velocity + half * k3v};", "RK4 fourth stage: h -> h/2"),
    plant("plant-force-sign", "plant.hpp", "(params_.a * velocity + u - force)", "(params_.a * velocity + u + force)",
          "sign of F in b x2' = a x2 + u - F"),
    plant("rk4-substep-time", "plant.hpp", "const Scalar ti = t + static_cast<Scalar>(i) * h;", "const Scalar ti = t;",
          "substep time not advanced"),
    plant("plant-default-a", "plant.hpp", "Scalar a{Scalar(-123)};  ///< [N s/m]", "Scalar a{Scalar(-124)};  ///< [N s/m]",
          "default a -123 -> -124"),
    # -- closed_loop.hpp -------------------------------------------------------------------------
    plant("cl-unsaturated-estimators", "closed_loop.hpp", "previous_voltage_ = r.voltage;",
          "previous_voltage_ = r.control.command;", "estimators fed the command before saturation"),
    plant("cl-unsaturated-plant", "closed_loop.hpp", "plant_.step(r.voltage, r.time", "plant_.step(r.control.command, r.time",
          "plant driven by the command before saturation"),
    plant("cl-saturation-one-sided", "closed_loop.hpp", "(u > lim ? lim : (u < -lim ? -lim : u))", "(u > lim ? lim : u)",
          "saturation only on the positive side"),
    plant("cl-time-shift", "closed_loop.hpp", "r.time = static_cast<Scalar>(index_) * params_.plant.dt;",
          "r.time = static_cast<Scalar>(index_ + 1) * params_.plant.dt;", "sample time t_{n+1} instead of t_n"),
    plant("cl-compensation-eso", "closed_loop.hpp", "case EstimatorKind::eso: return r.eso;",
          "case EstimatorKind::eso: return r.ndo;", "--estimator eso compensates with the NDO"),
    plant("cl-default-k", "closed_loop.hpp", "Scalar k{Scalar(1e-3)};", "Scalar k{Scalar(1.1e-3)};", "default k 1e-3 -> 1.1e-3"),
    plant("cl-encoder-reset", "closed_loop.hpp", "encoder_.reset(params_.initial.position);", "encoder_.reset();",
          "encoder reset without the initial position",
          equivalent="the first reading then has velocity 0 by the 'not started' rule; reset(position) gives "
                     "(q(x0) - q(x0))/dt = 0 since the plant starts at the initial position: the same readings"),
    # -- encoder.hpp, sample_guard.hpp -----------------------------------------------------------
    plant("enc-unquantised-velocity", "encoder.hpp", "(r.position - last_.position) * inv_dt_",
          "(position - last_.position) * inv_dt_", "velocity from the unquantised position"),
    plant("enc-floor", "encoder.hpp", "std::lround(position / params_.resolution)",
          "static_cast<long>(std::floor(position / params_.resolution))", "quantiser floor instead of round"),
    plant("enc-inv-dt", "encoder.hpp", "inv_dt_ = Scalar(1) / p.dt;", "inv_dt_ = Scalar(1.01) / p.dt;", "1/dt +1 %"),
    est("guard-bridge-off-by-one", "sample_guard.hpp", "if (span_ > max_bridge_) {", "if (span_ >= max_bridge_) {",
        "a span of exactly max_bridge samples restarts", pytest=[]),
    est("guard-restart-position", "sample_guard.hpp", "estimator_.reset(s.position); }", "estimator_.reset(Scalar(0) * s.position); }",
        "position UIO restarts at 0 instead of the sample's position", pytest=[]),
    est("guard-voltage-limit", "sample_guard.hpp", "std::fabs(s.voltage) > lim.voltage", "std::fabs(s.voltage) > Scalar(10) * lim.voltage",
        "voltage limit 10x too lax", pytest=[]),
    est("guard-hold", "sample_guard.hpp", "++span_;\n      return held_;", "++span_;\n      return Scalar(0);",
        "a bad sample returns 0 instead of the held estimate", pytest=[]),
]

# -- Python: replay pipeline ---------------------------------------------------------------------
P = "servo_cli/replay/pipeline.py"
C = "servo_cli/replay/chain.py"
T = "servo_cli/replay/timing.py"
MUTANTS += [
    m("py-velocity-forward", C, "v = np.diff(x, prepend=self.last_x) / self.dt", "v = np.diff(x, append=x[-1]) / self.dt",
      "forward instead of backward velocity difference", pytest=PY_REPLAY),
    m("py-voltage-same-sample", C, "u_prev[1:] = u[:-1]", "u_prev[1:] = u[1:]", "voltage u[n] instead of u[n-1]", pytest=PY_REPLAY),
    m("py-voltage-block-reset", C, "u_prev[0] = self.last_u", "u_prev[0] = 0.0", "held voltage not carried across blocks",
      pytest=PY_REPLAY),
    m("py-last-u", C, "self.last_u = float(u[-1])", "self.last_u = float(u[0])", "wrong voltage carried to the next block",
      pytest=PY_REPLAY),
    m("py-metrics-strict", P, "w = (time >= self.t_min) & np.isfinite(truth)", "w = (time > self.t_min) & np.isfinite(truth)",
      "metrics window excludes t = t_min", pytest=PY_REPLAY),
    m("py-metrics-no-window", P, "w = (time >= self.t_min) & np.isfinite(truth)", "w = (time >= 0.0) & np.isfinite(truth)",
      "metrics window ignores t_min", pytest=PY_REPLAY),
    m("py-stats-strict", P, "w = time >= self.t_min\n", "w = time > self.t_min\n", "stats window excludes t = t_min",
      pytest=PY_REPLAY),
    m("py-stats-whole", P, "whole = bool(w[0])", "whole = bool(w[-1])", "stats: a block straddling t_min counted whole",
      pytest=PY_REPLAY),
    m("py-metrics-rms-n", P, "math.sqrt(self.sq[n] / self.n)", "math.sqrt(self.sq[n] / max(self.n - 1, 1))",
      "metrics rms divides by n - 1", pytest=PY_REPLAY),
    m("py-pair-tolerance", P, "else 0.25 * probe.dt", "else 0.5 * probe.dt", "default pairing tolerance dt/4 -> dt/2", pytest=PY_REPLAY),
    m("py-gap-threshold", T, "GAP_THRESHOLD = 1.5", "GAP_THRESHOLD = 2.5", "gap threshold 1.5 dt -> 2.5 dt", pytest=PY_REPLAY),
    m("py-gap-missing", P, "int(round(ratio[c])) - 1", "int(round(ratio[c]))", "missing samples of a gap off by one",
      pytest=PY_REPLAY),
    m("py-gap-no-restart", P, "if s0 in cuts or after_bad:", "if after_bad:", "no restart after a gap", pytest=PY_REPLAY),
    m("py-restart-zero", C, "est.reset(position)", "est.reset(0.0)", "position UIO restarts at 0, not at the position",
      pytest=PY_REPLAY),
    m("py-position-scale", P, "x = raw_x * self.scale", "x = raw_x * 1.0", "position scale ignored", pytest=PY_REPLAY),
    m("py-voltage-gain", P, "u = raw_u * self.gain", "u = raw_u * 1.0", "voltage gain ignored", pytest=PY_REPLAY),
    m("py-jitter", T, "JITTER_TOLERANCE = 0.1", "JITTER_TOLERANCE = 0.2", "jitter tolerance 10 % -> 20 %", pytest=PY_REPLAY),
    m("py-first-interval", P, "d[0] = int(round(self.dt_ns))", "d[0] = 0", "first interval counted as irregular",
      pytest=PY_REPLAY),
]

# -- Python: metrics -------------------------------------------------------------------------------
P = "servo_cli/sim/metrics.py"
MUTANTS += [
    m("met-window-strict", P, "window = time >= t_min", "window = time > t_min", "window excludes t = t_min", pytest=PY_METRICS),
    m("met-rms-std", P, "float(np.sqrt(np.mean(np.square(x))))", "float(np.std(x))", "rms replaced by the standard deviation",
      pytest=PY_METRICS),
    m("met-stream-strict", P, "w = np.asarray(block[\"time\"]) >= self.t_min", "w = np.asarray(block[\"time\"]) > self.t_min",
      "streaming window excludes t = t_min", pytest=PY_METRICS),
    m("met-stream-max-abs", P, "self._max[name] = worse(self._max[name], float(np.max(np.abs(e))))",
      "self._max[name] = worse(self._max[name], float(np.max(e)))", "streaming max without abs", pytest=PY_METRICS),
    m("met-tracking-window", P, "t_rms, t_max = _rms_max(np.asarray(tracking_error)[window])",
      "t_rms, t_max = _rms_max(np.asarray(tracking_error))", "tracking metrics ignore the window", pytest=PY_METRICS),
]

# -- Python: tune (k_model, bode) and identify (friction_fit) -----------------------------------
P = "servo_cli/tune/k_model.py"
MUTANTS += [
    m("km-uio-order", P, "Response(float(params[\"k\"]), 2 if uio_form == \"position\" else 1)", "Response(float(params[\"k\"]), 1)",
      "position-form UIO response of order 1", pytest=PY_TUNE),
    m("km-eso-tau", P, "Response(1.0 / float(params[\"p\"]), 2)", "Response(2.0 / float(params[\"p\"]), 2)",
      "ESO response tau 1/p -> 2/p", pytest=PY_TUNE),
    m("km-lowpass-sign", P, "y = filt.run(zeros, y, zeros) + y", "y = filt.run(zeros, y, zeros) - y", "lowpass sign",
      pytest=PY_TUNE),
    m("km-impulse-index", P, "x[1] = 1.0", "x[2] = 1.0", "impulse one sample later", pytest=PY_TUNE,
      equivalent="the estimators are time-invariant and start from rest at 0, so ||h||_2 of a later impulse is "
                 "the same sum (n = 40 tau/dt samples leave a tail below 1e-15 of the norm)"),
    m("km-noise-sqrt12", P, "truth.q / math.sqrt(12) * impulse", "truth.q / math.sqrt(6) * impulse",
      "quantisation noise q/sqrt(12) -> q/sqrt(6)", pytest=PY_TUNE),
    m("km-parabola", P, "frac = 0.5 * (c0 - c3) / den", "frac = (c0 - c3) / den", "delay parabola vertex x2", pytest=PY_TUNE),
    m("km-cf-s", P, "n, s, m, c = 2.0, 2.5, 2, b * sq", "n, s, m, c = 2.0, 2.0, 2, b * sq", "closed form s = 2.5 -> 2",
      pytest=PY_TUNE),
    m("km-cf-sqrt2", P, "c = 1.0, 1.0, 1, b * math.sqrt(2) * sq / truth.dt", "c = 1.0, 1.0, 1, b * sq / truth.dt",
      "closed form velocity noise without sqrt(2)", pytest=PY_TUNE),
    m("km-S", P, "S = float(np.sum(jumps ** 2) / (2 * T))", "S = float(np.sum(jumps ** 2) / T)", "S = sum J^2/(2T) -> /T",
      pytest=PY_TUNE),
    m("km-noise-def", P, "\"noise\": _rms((f_hat - hf)[window])", "\"noise\": _rms((f_hat - force)[window])",
      "noise measured against F instead of H F", pytest=PY_TUNE),
]
P = "servo_cli/tune/bode.py"
MUTANTS += [
    m("bode-eso", P, "params[\"p\"] ** 2 / (s + params[\"p\"]) ** 2", "params[\"p\"] / (s + params[\"p\"])",
      "analytic ESO first order", pytest=PY_TUNE),
    m("bode-smo-delay", P, "np.exp(-s * dt)", "np.exp(-s * 0.5 * dt)", "SMO delay dt -> dt/2", pytest=PY_TUNE),
    m("bode-open-loop-pole", P, "(1j * omega - lam)", "(1j * omega + lam)", "open-loop plant pole sign", pytest=PY_TUNE),
    m("bode-open-loop-transient", P, "+ C * np.expm1(lam * t) / lam", "", "position without the transient term",
      pytest=PY_TUNE),
    m("bode-fit-index", P, "complex(coef[1], coef[2])", "complex(coef[2], coef[1])", "sin/cos coefficients swapped",
      pytest=PY_TUNE),
]
P = "servo_cli/identify/friction_fit.py"
MUTANTS += [
    m("ff-fc", P, "fc = 0.5 * (mean_pos - mean_neg)", "fc = (mean_pos - mean_neg)", "Fc twice", pytest=PY_FIT),
    m("ff-offset", P, "offset = 0.5 * (mean_pos + mean_neg)", "offset = 0.5 * (mean_pos - mean_neg)", "offset sign",
      pytest=PY_FIT),
    m("ff-min-speed", P, "min_speed = 0.05 *", "min_speed = 0.5 *", "default min_speed 5 % -> 50 %", pytest=PY_FIT),
    m("ff-voltage-shift", P, "held[1:] = u[:-1]", "held[1:] = u[1:]", "voltage u[n] instead of u[n-1]", pytest=PY_FIT),
    m("ff-filtered-velocity-a", P, "for a in (1.0, 0.0):", "for a in (1.01, 0.0):", "filtered velocity 1 % off",
      pytest=PY_FIT),
]

# -- Issue 14 on the merged tree: the per-interval steps (`Status step(sample, dt)`, coefficients
# recomputed per interval), twins of the fixed-dt mutants whose code is duplicated there, the
# identification (identification_filters.hpp, servo_cli/identify/) and the replay's timing and
# chain. Per-interval mutants are caught by test_per_interval (RK4 per interval) and
# tests/test_irregular.py (scipy cont2discrete per interval).
CT_INT = ["test_per_interval"]
PY_INT = ["tests/test_irregular.py"]


def per_interval(id, file, old, new, description, **kw):
    return m(id, H + file, old, new, description, ctest=kw.pop("ctest", CT_INT), pytest=kw.pop("pytest", PY_INT), **kw)


MUTANTS += [
    # uio.hpp
    per_interval("uio-interval-fixed-dt", "uio.hpp", "Coefficients::make(dt, params_.k)", "Coefficients::make(params_.dt, params_.k)",
                 "per-interval step: coefficients of the fixed dt, not of the interval"),
    per_interval("uio-interval-k", "uio.hpp", "Coefficients::make(dt, params_.k)", "Coefficients::make(dt, Scalar(1.01) * params_.k)",
                 "per-interval step: filter constant +1 %"),
    per_interval("uio-interval-velocity-held", "uio.hpp", "velocity_filter_.update_ramp(previous_velocity_, s.velocity, c);",
                 "velocity_filter_.update_ramp(s.velocity, s.velocity, c);", "per-interval step: velocity held (ZOH) instead of linear"),
    per_interval("uio-interval-prev-velocity", "uio.hpp", "previous_velocity_ = s.velocity;\n    return st;",
                 "previous_velocity_ = Scalar(0);\n    return st;", "per-interval step: previous velocity never stored"),
    per_interval("uio-interval-limit", "uio.hpp", "if (dt > params_.k) return Status::invalid(\"dt\", \"<= k (split",
                 "if (dt > Scalar(2) * params_.k) return Status::invalid(\"dt\", \"<= k (split",
                 "per-interval step: interval limit k -> 2k"),
    # uio_position.hpp
    per_interval("uiop-interval-fixed-dt", "uio_position.hpp", "Coefficients::make(params_.k, dt)",
                 "Coefficients::make(params_.k, params_.dt)", "per-interval step: coefficients of the fixed dt"),
    per_interval("uiop-interval-k", "uio_position.hpp", "Coefficients::make(params_.k, dt)",
                 "Coefficients::make(Scalar(1.01) * params_.k, dt)", "per-interval step: k +1 % in the chain"),
    # eso.hpp
    per_interval("eso-interval-fixed-dt", "eso.hpp", "Coefficients::make(params_, dt)", "Coefficients::make(params_, params_.dt)",
                 "per-interval step: coefficients of the fixed dt"),
    per_interval("eso-interval-shift", "eso.hpp", "c.velocity_current * s.velocity +", "c.velocity_current * previous_velocity_ +",
                 "per-interval step: current velocity replaced by the previous one (sample shift)"),
    per_interval("eso-interval-voltage", "eso.hpp", "c.voltage * s.voltage;", "c.voltage * Scalar(1.01) * s.voltage;",
                 "per-interval step: voltage +1 %"),
    # ndo.hpp
    per_interval("ndo-interval-fixed-dt", "ndo.hpp", "Coefficients::make(dt, Scalar(1) / params_.L)",
                 "Coefficients::make(params_.dt, Scalar(1) / params_.L)", "per-interval step: coefficients of the fixed dt"),
    per_interval("ndo-interval-sign", "ndo.hpp", "estimate_ = z - lb_ * s.velocity;\n    return st;",
                 "estimate_ = z + lb_ * s.velocity;\n    return st;", "per-interval step: sign of L b x2 (twin of ndo-sign)"),
    per_interval("ndo-interval-voltage", "ndo.hpp", "gain_ * s.velocity, s.voltage, c);", "gain_ * s.velocity, Scalar(1.01) * s.voltage, c);",
                 "per-interval step: voltage +1 %"),
    # smo.hpp: twins of the fixed-dt mutants (the per-interval step repeats the code with dt / b)
    per_interval("smo-interval-sign", "smo.hpp", "switching_ = sign(s.velocity - velocity_estimate_);\n    return st;",
                 "switching_ = sign(velocity_estimate_ - s.velocity);\n    return st;", "per-interval step: switching sign flipped (twin of smo-sign)"),
    per_interval("smo-interval-dt-over-b", "smo.hpp", "velocity_estimate_ += (dt / params_.b) *",
                 "velocity_estimate_ += (Scalar(1.01) * dt / params_.b) *", "per-interval step: dt/b +1 % (twin of smo-dt-over-b)"),
    per_interval("smo-interval-velocity-held", "smo.hpp",
                 "Scalar(0.5) * (previous_velocity_ + s.velocity);\n    velocity_estimate_ += (dt / params_.b)",
                 "s.velocity;\n    velocity_estimate_ += (dt / params_.b)",
                 "per-interval step: velocity held instead of trapezoid (twin of smo-velocity-held)"),
    per_interval("smo-interval-a", "smo.hpp", "(dt / params_.b) * (params_.a * mean_velocity",
                 "(dt / params_.b) * (Scalar(1.01) * params_.a * mean_velocity", "per-interval step: a +1 % (twin of smo-a)"),
    per_interval("smo-interval-voltage", "smo.hpp", "(dt / params_.b) * (params_.a * mean_velocity + s.voltage",
                 "(dt / params_.b) * (params_.a * mean_velocity + Scalar(1.01) * s.voltage",
                 "per-interval step: voltage +1 % (twin of smo-voltage)"),
    per_interval("smo-interval-filter-gain", "smo.hpp", "filter_.update_held(-injection, ", "filter_.update_held(-Scalar(1.01) * injection, ",
                 "per-interval step: filtered injection +1 % (twin of smo-filter-gain)"),
    per_interval("smo-interval-k", "smo.hpp", "Coefficients::make(dt, params_.k)", "Coefficients::make(dt, Scalar(1.01) * params_.k)",
                 "per-interval step: output filter constant +1 % (twin of smo-k)"),
    per_interval("smo-interval-fixed-dt", "smo.hpp", "Coefficients::make(dt, params_.k)", "Coefficients::make(params_.dt, params_.k)",
                 "per-interval step: output filter of the fixed dt"),
]

# -- identification_filters.hpp (DoublePoleChain: H = 1/(ks+1)^2, s H, s^2 H) --------------------
CT_IDF = ["test_identification_filters"]
PY_IDF = ["tests/identify/test_identify_filters.py", "tests/identify/test_identify_columns.py"]


def idf(id, old, new, description, **kw):
    return m(id, H + "identification_filters.hpp", old, new, description, ctest=kw.pop("ctest", CT_IDF),
             pytest=kw.pop("pytest", PY_IDF), **kw)


MUTANTS += [
    idf("idf-coupling", "const double n[2][2] = {{0.0, 0.0}, {1.0 / k, 0.0}};", "const double n[2][2] = {{0.0, 0.0}, {1.01 / k, 0.0}};",
        "stage coupling 1/k +1 %"),
    idf("idf-input", "const double bx[2] = {1.0 / k, 0.0};", "const double bx[2] = {1.01 / k, 0.0};", "input column 1/k +1 %"),
    idf("idf-zero-hold-ramp", "held.current_gain[i] = static_cast<Scalar>(gh[i]);",
        "held.current_gain[i] = static_cast<Scalar>(gc[i]);",
        "zero hold: the FOH current-sample gain instead of the ZOH gain"),
    idf("idf-ramp-swap", "linear.previous_gain[i] = static_cast<Scalar>(gp[i]);\n      linear.current_gain[i] = static_cast<Scalar>(gc[i]);",
        "linear.previous_gain[i] = static_cast<Scalar>(gc[i]);\n      linear.current_gain[i] = static_cast<Scalar>(gp[i]);",
        "linear hold: previous/current gains swapped"),
    idf("idf-derivative-k", "return (y_[0] - y_[1]) / params_.k;", "return (y_[0] - y_[1]) / (Scalar(1.01) * params_.k);",
        "s H x: 1/k +1 %"),
    idf("idf-second-derivative-k", "/ (params_.k * params_.k);", "/ (Scalar(1.01) * params_.k * params_.k);", "s^2 H x: 1/k^2 +1 %"),
    idf("idf-second-derivative-index", "((previous_ - y_[0]) - (y_[0] - y_[1]))", "((previous_ - y_[1]) - (y_[0] - y_[1]))",
        "s^2 H x: y0 -> y1 in x - y0"),
    idf("idf-previous", "    previous_ = x;\n", "    previous_ = y_[0];\n", "previous input never stored (the filter's output instead)"),
    idf("idf-reset", "y_[0] = y_[1] = value;", "y_[0] = y_[1] = Scalar(0);", "reset(value) rests at 0",
        pytest=PY_IDF + ["tests/identify/test_identify_sim.py"]),
]

# -- servo_cli/identify ------------------------------------------------------------------------
PY_ID = ["tests/identify/test_identify_models.py", "tests/identify/test_identify_ripple.py", "tests/identify/test_identify_filters.py", "tests/identify/test_identify_columns.py",
         "tests/identify/test_identify_emps.py", "tests/identify/test_identify_kernels.py",
         "tests/identify/test_identify_regression.py", "tests/identify/test_identify_uncertainty.py",
         "tests/identify/test_identify_sim.py"]
P = "servo_cli/identify/filters.py"
MUTANTS += [
    m("idpy-lookahead", P, "self.lookahead = 2 * self.velocity_samples", "self.lookahead = self.velocity_samples",
      "velocity estimate read one sample early (group delay 2 k_v)", pytest=PY_ID),
    m("idpy-gl-weights", P, "np.array([5.0, 8.0, 5.0]) / 9.0", "np.array([5.0, 8.0, 5.0]) / 9.09", "Gauss-Legendre weights -1 %",
      pytest=PY_ID),
    m("idpy-gl-nodes", P, "0.0, math.sqrt(0.6)])", "0.0, math.sqrt(0.5)])", "Gauss-Legendre: last node sqrt(0.6) -> sqrt(0.5)",
      pytest=PY_ID),
    m("idpy-crossing", P, "theta = np.where(v0 * v1 < 0, v0 / (v0 - v1), 1.0)", "theta = np.where(v0 * v1 < 0, v1 / (v1 - v0), 1.0)",
      "sign change split at 1 - theta instead of theta", pytest=PY_ID),
    m("idpy-vfilt-k", "cpp/python/identify_kernels.cpp", "vel_({velocity_k, dt, Chain::Hold::linear})",
      "vel_({2 * velocity_k, dt, Chain::Hold::linear})",
      "velocity estimate filter k_v = dt -> 2 dt (misaligned with the look-ahead)", pytest=PY_ID),
    m("idpy-voltage-hold", "cpp/python/identify_kernels.cpp", "volt_({k, dt, Chain::Hold::zero})", "volt_({k, dt, Chain::Hold::linear})",
      "voltage filtered as linear between samples, not held", pytest=PY_ID),
    m("idpy-regressor-hold", "cpp/python/identify_kernels.cpp", "cols_(static_cast<std::size_t>(columns), Chain({k, dt, Chain::Hold::zero}))",
      "cols_(static_cast<std::size_t>(columns), Chain({k, dt, Chain::Hold::linear}))", "friction columns filtered linear, not held",
      pytest=PY_ID),
    m("idpy-position-filter-k", "cpp/python/identify_kernels.cpp", "pos_({k, dt, Chain::Hold::linear})",
      "pos_({1.01 * k, dt, Chain::Hold::linear})", "position filter k +1 % (H of x differs from H of u)", pytest=PY_ID),
    m("idpy-low-speed", "cpp/python/identify_kernels.cpp", "low.step(std::fabs(pv[i]) < min_speed ? 1.0 : 0.0);",
      "low.step(std::fabs(pv[i]) < 0.5 * min_speed ? 1.0 : 0.0);", "low-speed weight at half --min-speed", pytest=PY_ID),
]
P = "servo_cli/identify/regression.py"
MUTANTS += [
    m("reg-xty", P, "self._xty[last] += xty[0]", "self._xty[last] += 1.01 * xty[0]",
      "normal equations: X^T y of a block continued across chunks +1 %", pytest=PY_ID),
    m("reg-rss", P, "rss = float(yty - 2 * theta @ b + theta @ A @ theta)", "rss = float(yty - theta @ b + theta @ A @ theta)",
      "residual sum of squares: 2 theta^T b -> theta^T b", pytest=PY_ID),
    m("reg-score-sign", P, "s = c - np.einsum(\"gij,j->gi\", M, theta)", "s = c + np.einsum(\"gij,j->gi\", M, theta)",
      "block score X^T y + X^T X theta", pytest=PY_ID),
    m("reg-fold-cross-sign", P, "self._r1 - P - P.T +", "self._r1 - P + P.T +",
      "folded meat: sign of one cross term r_b (M_b d)^T", pytest=PY_ID),
    m("reg-fold-theta0", P, "r = c - np.einsum(\"gij,j->gi\", M, self._theta0)", "r = c - np.einsum(\"gij,j->gi\", M, 0 * self._theta0)",
      "folded moments about 0 while meat() expands about theta0", pytest=PY_ID),
    m("reg-fold-last", P, "        k = self._n - 1\n", "        k = self._n\n",
      "fold also the open block (its later rows lost from the moments)", pytest=PY_ID),
    m("reg-small-sample", P, "factor = G / (G - 1) if G > 1 else math.inf", "factor = 1.0 if G > 1 else math.inf",
      "covariance without the G/(G-1) correction", pytest=PY_ID),
    m("reg-meat-one-block", P, "meat = np.einsum(\"gi,gj->ij\", s, s)", "meat = np.outer(s[-1], s[-1])",
      "sandwich meat: only the last block", pytest=PY_ID),
    m("reg-t-dof", P, "return t_quantile_975(self.blocks - 1)", "return t_quantile_975(self.blocks)", "t quantile with G dof, not G - 1",
      pytest=PY_ID),
    m("reg-t-coef", P, "a + 96.36", "a + 97.36", "Hill's t quantile: 96.36 -> 97.36", pytest=PY_ID),
    m("reg-t-dof2", P, "return math.sqrt(2 / (P * (2 - P)) - 2)", "return math.sqrt(2 / (P * (2 - P)) - 1.9)",
      "t quantile for 2 dof off", pytest=PY_ID),
    m("reg-condition-sqrt", P, "return math.sqrt(w[-1] / w[0]) if w[0] > 0", "return (w[-1] / w[0]) if w[0] > 0",
      "condition number squared (of X^T X, not X)", pytest=PY_ID),
    m("reg-relative-error", P, "return math.sqrt(max(self.rss, 0.0) / self.yty) if", "return (max(self.rss, 0.0) / self.yty) if",
      "relative error without the square root", pytest=PY_ID),
]
P = "servo_cli/identify/models.py"
MUTANTS += [
    m("mod-coulomb-sign", P, "cols = [s, np.ones_like(v)]", "cols = [-s, np.ones_like(v)]", "Coulomb column -sign(v)",
      pytest=PY_ID),
    m("mod-stribeck-exponent", P, "np.exp(-((v / xs) ** 2)) * s", "np.exp(-np.abs(v / xs)) * s", "Stribeck exponent 2 -> 1",
      pytest=PY_ID),
    m("mod-stribeck-xs", P, "xs = float(self.stribeck_velocity)", "xs = 1.01 * float(self.stribeck_velocity)",
      "Stribeck velocity +1 % in the regressor", pytest=PY_ID),
    m("mod-asym-split", P, "cols = [v * pos, pos, v * neg, -neg]", "cols = [v * neg, pos, v * pos, -neg]",
      "asymmetric: viscous columns of the two directions swapped", pytest=PY_ID),
    m("mod-asym-sign", P, "cols = [v * pos, pos, v * neg, -neg]", "cols = [v * pos, pos, v * neg, neg]",
      "asymmetric: negative Coulomb column sign", pytest=PY_ID),
    m("mod-ripple-swap", P, "cols += [np.sin(phase), np.cos(phase)]", "cols += [np.cos(phase), np.sin(phase)]",
      "ripple columns swapped (phase reported as pi/2 - phi)", pytest=PY_ID),
    m("mod-a-sign", P, "put(\"a\", {\"minus_a\": -1.0})", "put(\"a\", {\"minus_a\": 1.0})", "a reported with the wrong sign",
      pytest=PY_ID),
    m("mod-asym-a", P, "{\"friction_viscous_positive\": -0.5, \"friction_viscous_negative\": -0.5}",
      "{\"friction_viscous_positive\": -1.0, \"friction_viscous_negative\": 0.0}", "asymmetric a from the positive slope only",
      pytest=PY_ID),
    m("mod-ripple-phase", P, "float(math.atan2(s, c))", "float(math.atan2(c, s))", "ripple phase atan2 arguments swapped",
      pytest=PY_ID),
]
P = "servo_cli/identify/ripple.py"
MUTANTS += [
    m("rippy-grid-step", P, "step = 2 * math.pi / travel / 4", "step = 2 * math.pi / travel * 4",
      "omega grid 16x coarser (a quarter of the resolution -> 4 resolutions)", pytest=PY_ID),
    m("rippy-rr-order", P, "RR = np.stack([rr[:, [0, 1]], rr[:, [1, 2]]], axis=1)", "RR = np.stack([rr[:, [2, 1]], rr[:, [1, 0]]], axis=1)",
      "scan refit: sum s^2 and sum c^2 swapped", pytest=PY_ID),
    m("rippy-scale", P, "An = A / (scale[:, :, None] * scale[:, None, :])", "An = A / (scale[:, :, None] * scale[:, :, None])",
      "scan refit: the normal equations scaled on one side only", pytest=PY_ID),
]

# -- identification_columns.hpp: the batch kernels (interval means, block sums, ripple scan) --
PY_IDK = ["tests/identify/test_identify_kernels.py", "tests/identify/test_identify_ripple.py",
          "tests/identify/test_identify_columns.py", "tests/identify/test_identify_sim.py"]


def idk(id, old, new, description, **kw):
    return m(id, H + "identification_columns.hpp", old, new, description, pytest=kw.pop("pytest", PY_IDK), **kw)


MUTANTS += [
    idk("idk-crossing", "const double theta = cross ? v0 / (v0 - v1) : 1.0;", "const double theta = cross ? v1 / (v1 - v0) : 1.0;",
        "interval means: sign change split at 1 - theta"),
    idk("idk-gl-weight", "const double w[3] = {5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0};", "const double w[3] = {5.0 / 9.0, 8.0 / 9.09, 5.0 / 9.0};",
        "interval means: middle Gauss-Legendre weight -1 %"),
    idk("idk-asym-sign", "out[i++] = -neg;", "out[i++] = neg;", "asymmetric: negative Coulomb column sign"),
    idk("idk-stribeck", "out[i++] = std::exp(-(t * t)) * s;", "out[i++] = std::exp(-std::fabs(t)) * s;", "Stribeck exponent 2 -> 1"),
    idk("idk-block-xty", "b[i] += xi * y;", "b[i] += 1.01 * xi * y;", "block sums: X^T y +1 %"),
    idk("idk-block-symmetric", "for (int j = 0; j < i; ++j) a[i * p + j] = a[j * p + i];", "for (int j = 0; j < i; ++j) a[i * p + j] = 0.0;",
        "block sums: lower triangle of X^T X left at 0"),
    idk("idk-scan-block-phase", "hi_r[a] = hi_r[a - 1] * w8r - hi_i[a - 1] * w8i;", "hi_r[a] = hi_r[a - 1] * wr - hi_i[a - 1] * w8i;",
        "scan: phases of lanes 8-63 from the wrong rotation"),
    idk("idk-scan-mean-sign", "mi[l] = (pre[l] - er[l]) * inv;", "mi[l] = (er[l] - pre[l]) * inv;",
        "scan: closed-form mean of sin(omega x): sign"),
    idk("idk-scan-mid", "mr[l] = er[l] + ei[l] * h;", "mr[l] = er[l];", "scan: mean below |omega dx| < 1e-6 at the end sample, not the middle"),
    idk("idk-scan-sin-at-end", "const double inv = inv_om[l] * inv_dx;", "const double inv = 0.0 * inv_om[l] * inv_dx;",
        "scan: interval means replaced by 0"),
    idk("idk-scan-chain", "const double b_r = f10 * ar[l] + f11 * br[l] + g1 * mr[l];",
        "const double b_r = f10 * ar[l] + f11 * br[l] + 1.01 * g1 * mr[l];", "scan: cos chain's second-stage input +1 %"),
    idk("idk-scan-restart", "ar[l] = br[l] = pre[l] = er[l];", "pre[l] = er[l];", "scan: the chains do not restart at a segment"),
    idk("idk-scan-cross", "as[l] += xq * bi[l];", "as[l] += xq * br[l];", "scan: X0^T R of the sin column from the cos column"),
]
P = "servo_cli/replay/timing.py"
MUTANTS += [
    m("tim-regular-tolerance", P, "REGULAR_TOLERANCE = 1e-3", "REGULAR_TOLERANCE = 2e-3", "regular tolerance 0.1 % -> 0.2 %",
      pytest=PY_INT + PY_REPLAY),
    m("tim-probe-median", P, "float(np.median(d)) * 1e-9", "float(np.mean(d)) * 1e-9", "dt probe: mean instead of median",
      pytest=PY_INT + PY_REPLAY),
    m("tim-probe-one-block", P, "        if n > PROBE_INTERVALS:\n            break", "        if n > 0:\n            break",
      "dt probe stops after the first block", pytest=PY_INT + PY_REPLAY),
    m("tim-probe-zero-intervals", P, "d = d[d > 0][:PROBE_INTERVALS]", "d = d[d >= 0][:PROBE_INTERVALS]",
      "dt probe counts zero intervals", pytest=PY_INT + PY_REPLAY),
    m("tim-split-count", P, "m = np.maximum(np.ceil(d / limit), 1).astype(np.int64)",
      "m = np.maximum(np.ceil(d / (2 * limit)), 1).astype(np.int64)",
      "long intervals split in half as many parts (sub-intervals above the limit)",
      pytest=PY_INT + PY_REPLAY + ["tests/independent/test_interval_limits.py"]),
    m("tim-split-fewest", P, "    m -= (m > 1) & (d / np.maximum(m - 1, 1) <= limit)", "",
      "no check for fewer parts (an interval of exactly the limit split in two when d / limit rounds up)",
      pytest=PY_INT + PY_REPLAY + ["tests/independent/test_interval_limits.py"]),
    m("tim-split-exceed", P, "    m += d / m > limit", "",
      "no extra part where d / m rounds above the limit (a part longer than the limit)",
      pytest=PY_INT + PY_REPLAY + ["tests/independent/test_interval_limits.py"]),
    m("tim-split-position-held", P, "xs = xp[idx] + (x - xp)[idx] * frac", "xs = x[idx] + 0.0 * frac",
      "split intervals: position held at the end value instead of linear", pytest=PY_INT + PY_REPLAY),
]
P = "servo_cli/replay/chain.py"
MUTANTS += [
    m("chain-default-p-L", P, "params[key] = 1.0 / k", "params[key] = 1.01 / k", "defaults p = L = 1/k -> 1.01/k",
      pytest=PY_INT + PY_REPLAY),
    m("chain-default-smo-k", P, "params[\"smo_k\"] = k  #", "params[\"smo_k\"] = 1.01 * k  #", "default smo_k = k -> 1.01 k",
      pytest=PY_INT + PY_REPLAY),
    m("chain-sigma-margin", P, "SIGMA_MARGIN = 1.5", "SIGMA_MARGIN = 1.6", "sigma margin 1.5 -> 1.6", pytest=PY_INT + PY_REPLAY),
    m("chain-sigma-peak", P, "peak = max(abs(f_min), abs(f_max))", "peak = abs(f_max)", "sigma from max F_hat only, not max abs F_hat",
      pytest=PY_INT + PY_REPLAY),
    m("chain-retime", P, "0.5 * (d - self.dt) * slope", "(d - self.dt) * slope", "velocity re-timed by a whole interval shift",
      pytest=PY_INT + PY_REPLAY),
    m("py-velocity-forward-interval", P, "raw = np.diff(x, prepend=self.last_x) / d", "raw = np.diff(x, append=x[-1]) / d",
      "per-interval path: forward instead of backward difference (twin of py-velocity-forward)", pytest=PY_INT + PY_REPLAY),
]
P = "servo_cli/replay/pipeline.py"
PY_BAD = PY_INT + PY_REPLAY + ["tests/reliability"]
MUTANTS += [  # issue 15: the clean-block shortcuts of _Run.process and the truth slice
    m("run-regular-shortcut-tolerance", P,
      "if abs(lo - 1) <= REGULAR_TOLERANCE and abs(hi - 1) <= REGULAR_TOLERANCE",
      "if abs(lo - 1) <= 1.5 * REGULAR_TOLERANCE and abs(hi - 1) <= 1.5 * REGULAR_TOLERANCE",
      "fixed-dt shortcut with a 1.5x wider regularity tolerance", pytest=PY_BAD),
    m("run-regular-shortcut-lo-only", P,
      "abs(lo - 1) <= REGULAR_TOLERANCE and abs(hi - 1) <= REGULAR_TOLERANCE", "abs(lo - 1) <= REGULAR_TOLERANCE",
      "fixed-dt shortcut from the shortest interval alone", pytest=PY_BAD),
    m("run-good-limit", P, "if float(np.abs(x).max()) <= opts.max_position and",
      "if float(np.abs(x).max()) <= 1.01 * opts.max_position and", "clean-block shortcut with the position limit +1 %",
      pytest=PY_BAD),
    m("run-good-voltage", P, " and float(np.abs(u).max()) <= opts.max_voltage:", ":",
      "clean-block shortcut ignores the voltage", pytest=PY_BAD),
    m("run-first-interval", P, "else int(t[0]) - self.last_t", "else int(t[0]) - self.last_t + 1000",
      "the interval from the previous block 1 us long", pytest=PY_BAD),
    m("run-late-block-start", P, "(self.last_t is not None and int(t[0]) <= self.last_t) or ", "",
      "a block starting at or before the last time is not checked", pytest=PY_BAD),
    m("run-restart-after-bad", P,
      "        if good is not None:  # None: every sample usable\n            restart[1:] |= ~good[:-1]", "        pass",
      "per-interval path: no restart interval after a bad span", pytest=PY_BAD),
    m("metrics-whole-count", P, "self.n += len(w) if whole else int(w.sum())",
      "self.n += len(w) + 1 if whole else int(w.sum())", "metrics of a whole block count one sample more", pytest=PY_BAD),
    m("truth-slice-shift", P, "out = self._truth_v[:n].copy()", "out = self._truth_v[1:n + 1].copy()",
      "truth at the same times taken one sample late", pytest=PY_BAD),
    m("truth-slice-not-advanced", P,
      "self._truth_t, self._truth_v = self._truth_t[n:], self._truth_v[n:]\n            return out", "return out",
      "truth buffer not advanced after the slice", pytest=PY_BAD,
      equivalent="the next block's first time then differs from the buffer's, so the searchsorted path runs and "
                 "trims the buffer itself: the same truth values, only slower"),
]

P = "cpp/python/identify_kernels.cpp"
PY_ID_T = ["tests/identify/test_identify_filters.py", "tests/identify/test_identify_timing.py"]
MUTANTS += [  # issue 20: identify per interval, the curvature correction, k from the log, the systematic part
    m("id-curvature-twelfth", P, "fixed_curv = dt_ * dt_ / 12.0", "fixed_curv = dt_ * dt_ / 12.12",
      "curvature correction h^2/12 -> h^2/12.12 (1 %)", pytest=PY_ID_T),
    m("id-curvature-interval-twelfth", P, "curv = pd[i] * pd[i] / 12.0;", "curv = pd[i] * pd[i] / 12.12;",
      "per-interval curvature correction 1 % smaller", pytest=PY_ID_T),
    m("id-curvature-acc-gain", P, "pa[i] = a + (2.0 * cu.first() - cu.second()) * inv_k2;",
      "pa[i] = a + (2.02 * cu.first() - cu.second()) * inv_k2;", "acc correction 2 c1 -> 2.02 c1", pytest=PY_ID_T),
    m("id-curvature-vel-sign", P, "pv[i] = pos.derivative() - (cu.first() - cu.second()) * inv_k;",
      "pv[i] = pos.derivative() + (cu.first() - cu.second()) * inv_k;", "vel correction with the wrong sign",
      pytest=PY_ID_T),
    m("id-curvature-x2-source", P, "cu.step(fixed_curv * ve.second_derivative());", "cu.step(fixed_curv * a);",
      "curvature correction fed with the filtered acc instead of the velocity chain's x''", pytest=PY_ID_T),
    m("id-interval-velocity-fixed", P, "Chain::discretise(kv_, pd[i], vlin, vheld);",
      "Chain::discretise(kv_, dt_, vlin, vheld);", "per-interval path: the velocity chain at the fixed dt",
      pytest=PY_ID_T),
    m("id-interval-columns-fixed", P, "          Chain::discretise(k_, pd[i], lin, held);\n          for (py::ssize_t j = 0;",
      "          Chain::discretise(k_, dt_, lin, held);\n          for (py::ssize_t j = 0;",
      "per-interval path: the column chains at the fixed dt", pytest=PY_ID_T),
    m("id-interval-limit", "cpp/include/servo_uio/identification_filters.hpp",
      "static constexpr double kMaxIntervalRatio = 2.0;", "static constexpr double kMaxIntervalRatio = 1.99;",
      "per-interval steps refused just below 2 k", ctest=["test_identification_filters"], pytest=PY_ID_T),
]
P = "servo_cli/identify/filters.py"
MUTANTS += [
    m("id-regular-tolerance", "servo_cli/replay/timing.py", "return np.abs(ratio - 1) <= REGULAR_TOLERANCE",
      "return np.abs(ratio - 1) <= 3 * REGULAR_TOLERANCE",
      "the per-sample rule: intervals up to 0.3 % off stepped as dt", pytest=PY_ID_T),
    m("id-first-interval", P, "            d[0] = self.dt  # the segment's first sample: the chains rest there",
      "            d[0] = 1.5 * self.dt", "a segment's first interval 1.5 dt", pytest=PY_ID_T),
    # (was marked equivalent: the first interval changes only rows in the warm-up, not the fit; but the rows'
    # H u is wrong from the first sample on, and test_signal_filters_hold_the_voltage_and_ramp_the_position
    # compares them with scipy from there: killed on 2e1c4cc)
]
P = "servo_cli/identify/uncertainty.py"
PY_UNC = ["tests/identify/test_identify_intervals.py"]
MUTANTS += [
    m("unc-selection-factor", P, "SELECTION_FACTOR = 2.0", "SELECTION_FACTOR = 2.02", "selection bound 2 -> 2.02 x",
      pytest=PY_UNC),
    m("unc-sum-to-max", P, "        systematic[n] = sum(parts)", "        systematic[n] = max(parts, default=0.0)",
      "the systematic part the largest source instead of the sum", pytest=PY_UNC),
    m("unc-noise-bias", P, 'sources["noise"] = {"b": abs(noise_bias * values["b"])}',
      'sources["noise"] = {"b": abs(1.01 * noise_bias * values["b"])}', "noise bias bound 1 % larger", pytest=PY_UNC),
    m("unc-disagreement-reach", P, "reach = t * (stderr.get(n, math.nan) + refit_stderr.get(n, math.nan))",
      "reach = t * stderr.get(n, math.nan)", "the k warning against the fit's interval only", pytest=PY_UNC),
]
P = "servo_cli/identify/identify.py"
MUTANTS += [
    m("id-combine-block-gap", P, "self._offset = (math.floor(self._last_time / self.block) + 2) * self.block",
      "self._offset = self._last_time", "--combine: a run's times right after the last, blocks shared",
      pytest=PY_UNC),
    m("id-combine-restart", P, "        self.last_t = None\n        self.t0 = None\n", "        self.t0 = None\n",
      "--combine: the next run's first interval taken from the last run (a gap, so a restart anyway)",
      pytest=PY_UNC, equivalent="the interval from the last run's last sample is far over 1.5 dt: a gap, which "
                                "restarts the filters as next_log does"),
]
P = "servo_cli/log/position_noise.py"
PY_K = ["tests/identify/test_choose_k.py"]
MUTANTS += [
    m("noise-dd-normalised", P, "z = value / np.sqrt(np.sum(coef * coef, axis=1))", "z = value / np.sum(np.abs(coef), axis=1)",
      "divided differences normalised by the sum of |coef| (not the noise gain)", pytest=PY_K),
    m("noise-quantisation-floor", P, "sigma = max(sigma, resolution / math.sqrt(12.0))", "sigma = max(sigma, resolution / 12.0)",
      "the quantisation noise q/12 instead of q/sqrt(12)", pytest=PY_K),
    m("noise-lattice-share", P, "LATTICE_SHARE = 0.99", "LATTICE_SHARE = 0.996", "lattice needs 99.6 % of samples",
      pytest=PY_K),
]
P = "servo_cli/replay/choose_k.py"
MUTANTS += [
    m("choosek-first-meeting", P, "        if math.isfinite(beta) and beta <= BIAS_BOUND:",
      "        if math.isfinite(beta) and beta <= 2 * BIAS_BOUND:", "k chosen at twice the bias bound", pytest=PY_K),
    m("choosek-noise-gain-impulse", P, "    x[1] = 1.0\n", "    x[1] = 1.01\n", "noise gain from an impulse of 1.01",
      pytest=PY_K),
]
PY_WINDOW = ["tests/test_window.py", "tests/identify/test_identify_window.py"]
P = "servo_cli/replay/pipeline.py"
MUTANTS += [  # issue 20: the time window (--start/--end) and the messages of an empty topic, a missing field
    m("window-start-strict", P, "keep = (t >= lo) & (t <= hi)", "keep = (t > lo) & (t <= hi)",
      "replay window: the sample at start left out", pytest=PY_WINDOW),
    m("window-end-strict", P, "keep = (t >= lo) & (t <= hi)", "keep = (t >= lo) & (t < hi)",
      "replay window: the sample at end left out", pytest=PY_WINDOW),
    m("window-t-min-from-log-start", P, "since = time if self.first_t == self.t0 else (t - self.first_t) * 1e-9",
      "since = time", "--t-min counted from the log's start, not the window's", pytest=PY_WINDOW),
    m("window-times-from-window", P, "                run.t0 = blocks.t0\n", "                pass\n",
      "output times from the window's first sample, not the log's", pytest=PY_WINDOW),
    m("window-stop-early", P, "                if last > hi:  # paired times do not decrease: every later sample is past the end\n"
      "                    return", "                pass", "the log read past the window's end", pytest=PY_WINDOW),
    m("window-bounds-rounding", "servo_cli/log/window.py", "lo = t0 + int(round((self.start or 0.0) * 1e9))",
      "lo = t0 + int((self.start or 0.0) * 1e9) + 1", "the start bound one nanosecond late", pytest=PY_WINDOW),
    m("window-import-end-inclusive", "servo_cli/log/importers/common.py", "past = np.flatnonzero(ns[i0:] > hi)",
      "past = np.flatnonzero(ns[i0:] >= hi)", "import window: the row at end left out", pytest=PY_WINDOW),
    m("window-import-line", "servo_cli/log/importers/common.py",
      "checks = checks or _Checks(spec, where, select.origin, select.skipped)",
      "checks = checks or _Checks(spec, where, select.origin, 0)", "import window: an error's line ignores the rows "
      "before the window", pytest=PY_WINDOW),
    m("window-import-origin", "servo_cli/log/importers/common.py",
      "checks = checks or _Checks(spec, where, select.origin, select.skipped)",
      "checks = checks or _Checks(spec, where, None, select.skipped)", "import window: the log's times from the "
      "window's first row", pytest=PY_WINDOW),
    m("window-identify-not-passed", "servo_cli/identify/identify.py", "start=options.start, end=options.end)", ")",
      "identify ignores the window", pytest=PY_WINDOW),
    m("window-plot-time-axis", "servo_cli/replay/plots.py", 'out["time"] = (out["log_time"] - blocks.t0) * 1e-9',
      'out["time"] = (out["log_time"] - out["log_time"][0]) * 1e-9', "plot: time axis from the window's start",
      pytest=PY_WINDOW),
    m("window-empty-check", P, "        if run.samples == 0 and blocks.window is not None and blocks.t0 is not None:",
      "        if False:", "an empty window reported as too few samples", pytest=PY_WINDOW),
    m("empty-topic-summary", "servo_cli/replay/signals.py", "    if reader.channel(topic).message_count == 0:",
      "    if False:", "an empty topic not found from the summary's counts", pytest=PY_WINDOW,
      equivalent="the reading finds it (the same message): only later"),
    m("empty-topic-reading", P, "            if count == 0:\n", "            if False:\n",
      "an empty topic not found while reading (a log without counts)", pytest=PY_WINDOW),
    m("field-error-offset", "servo_cli/log/reader.py", 'raise _in_context(f.path, err, f"topic {topic}") from None',
      "raise _in_context(f.path, err, where) from None", "a field error with the chunk's offset", pytest=PY_WINDOW),
]
# -- issue 20: the nonlinear models in passes (servo_cli/identify/nonlinear.py, nonlinear_scan.hpp)
PY_NL = ["tests/identify/test_identify_nonlinear.py", "tests/identify/test_identify_sim.py"]
P = "servo_cli/identify/nonlinear.py"
MUTANTS += [
    m("nl-newton-curvature", P, "H[p + l, p + l] -= theta[k] * r_d2[col]", "H[p + l, p + l] += theta[k] * r_d2[col]",
      "Newton: the second derivatives' term with the wrong sign", pytest=PY_NL),
    m("nl-jacobian-coefficients", P,
      'pairs += [(idx["ripple_cos"], c, m - 1), (idx["ripple_sin"], c + 1, m - 1)]',
      'pairs += [(idx["ripple_sin"], c, m - 1), (idx["ripple_cos"], c + 1, m - 1)]',
      "Jacobian: the ripple's derivative columns scaled by the other coefficient", pytest=PY_NL),
    m("nl-parabola-sign", P, "off = min(max(0.5 * (f0 - f2) / den, -0.5), 0.5)",
      "off = min(max(-0.5 * (f0 - f2) / den, -0.5), 0.5)", "grid refinement: the parabola's minimum mirrored",
      pytest=PY_NL),
    m("nl-percentile-bin", "servo_cli/identify/filters.py", "return lower * 10.0 ** (frac / SPEED_BINS_PER_DECADE)",
      "return lower * 10.0 ** ((frac + 1) / SPEED_BINS_PER_DECADE)", "speed percentiles one bin high", pytest=PY_NL),
    m("nl-meat-point", P, "cov_full = factor * (Ainv @ (Wf.T @ sums.meat(Wf @ z_gn) @ Wf) @ Ainv)",
      "cov_full = factor * (Ainv @ (Wf.T @ sums.meat(Wf @ z0) @ Wf) @ Ainv)",
      "sandwich about the pass's point (not the Gauss-Newton solution)", pytest=PY_NL),
]
MUTANTS += [
    m("nls-chain-rest", H + "nonlinear_scan.hpp", "for (std::size_t c = 0; c < q_; ++c) y1[c] = y2[c] = val[c];",
      "for (std::size_t c = 0; c < q_; ++c) y1[c] = y2[c] = 0.0;", "scanner: chains start at 0, not at rest",
      ctest=["test_nonlinear_scan"], pytest=PY_NL),
    m("nls-d2-stribeck", H + "nonlinear_scan.hpp", "e * u * u * (4.0 * u * u - 6.0) / (xs_[i] * xs_[i])",
      "e * u * u * (4.0 * u * u - 5.0) / (xs_[i] * xs_[i])", "scanner: second derivative in xs, 6 -> 5",
      ctest=["test_nonlinear_scan"], pytest=PY_NL),
    m("nls-dcos-sign", H + "nonlinear_scan.hpp", "value_[ns_ + 2 * j + 1] = -mi;  // d cos = -x sin",
      "value_[ns_ + 2 * j + 1] = mi;  // d cos = -x sin", "scanner: closed-form d cos/d omega sign",
      ctest=["test_nonlinear_scan"], pytest=PY_NL),
    m("nls-interval", H + "nonlinear_scan.hpp", "d = intervals[r] == dt_ ? &fixed_ : &local;", "d = &fixed_;",
      "scanner: per-sample intervals ignored", ctest=["test_nonlinear_scan"], pytest=PY_NL),
    m("nls-cross-sum", H + "nonlinear_scan.hpp", "for (std::size_t j = 0; j < 2 * no_; ++j) a[j] += si * rc[j];",
      "for (std::size_t j = 0; j < 2 * no_; ++j) a[j] += si * rc[j] * 1.01;", "scanner: S^T R sums +1 %",
      ctest=[], pytest=["tests/identify/test_identify_nonlinear.py"]),
]
# -- issue 22: the numerics of the position force in identify, --min-speed auto, export-firmware,
#    replay --compensate-model (docs/testing.md, "Issue 22 (the numerics of identify, export and replay)")
PY_PF = ["tests/identify/test_position_force.py"]
PY_UNITS = ["tests/test_axis_units.py"]
PY_FW = ["tests/test_export_firmware.py"]
PY_PFSR = ["tests/test_position_force_sim_replay.py"]
CT_PFC = ["test_position_force_columns"]
P = H + "identification_columns.hpp"
MUTANTS += [
    m("pfcol-sinc-argument", P, "const double z = a * h;", "const double z = 1.01 * a * h;",
      "position columns: sinc(a h) of a 1 % wider interval", ctest=CT_PFC, pytest=PY_PF),
    m("pfcol-column-order", P, "out[i++] = std::sin(phase) * sinc;\n        out[i++] = std::cos(phase) * sinc;",
      "out[i++] = std::cos(phase) * sinc;\n        out[i++] = std::sin(phase) * sinc;",
      "position columns: (cos, sin) instead of (sin, cos)", ctest=CT_PFC, pytest=PY_PF),
    m("pfcol-taylor-reach", P, "std::fabs(z) < 1e-4 ? 1.0 - z * z / 6.0", "std::fabs(z) < 1e-1 ? 1.0 - z * z / 6.0",
      "position columns: sinc's two-term series up to abs(z) < 0.1 (error z^4/120)", ctest=CT_PFC, pytest=PY_PF),
    m("pfcol-midpoint", P, "const double xm = 0.5 * (x0 + x1), h", "const double xm = x1, h",
      "position columns: phase at the interval's end, not its midpoint", ctest=CT_PFC, pytest=PY_PF),
]
P = H + "position_force_map.hpp"
CT_PFM = ["test_position_force_map"]
MUTANTS += [
    m("pfm-cos-recurrence", P, "const Scalar c_next = two_c1 * c_n - c_prev;",
      "const Scalar c_next = two_c1 * c_n - Scalar(1.01) * c_prev;", "Chebyshev recurrence of cos(n theta): c_{n-1} +1 %",
      ctest=CT_PFM, pytest=PY_PFSR),
    m("pfm-sin-coefficient", P, "p.amplitude[i] * std::cos(p.phase[i])", "Scalar(1.01) * p.amplitude[i] * std::cos(p.phase[i])",
      "sin(n theta) coefficient A_n cos(phi_n) +1 %", ctest=CT_PFM, pytest=PY_PFSR),
    m("pfm-last-harmonic", P, "for (int i = 1; i < h; ++i) {", "for (int i = 1; i < h - 1; ++i) {",
      "the highest harmonic left out (loop bound off by one)", ctest=CT_PFM, pytest=PY_PFSR),
    m("pfm-two-pi", P, "Scalar(6.283185307179586476925286766559L) * (r * inverse_period_)",
      "Scalar(6.346017160251382L) * (r * inverse_period_)", "phase theta = 2 pi r / P with 2 pi +1 %",
      ctest=CT_PFM, pytest=PY_PFSR),
    m("pfm-negative-wrap", P, "if (r < Scalar(0)) r += params_.period;", "",
      "negative remainder not shifted into [0, P)", ctest=CT_PFM, pytest=PY_PFSR,
      equivalent="sin and cos have period 2 pi: theta in (-2 pi, 0] gives the same values, and as fine a "
                 "resolution (abs(r) < P either way)"),
]
P = "servo_cli/identify/models.py"
MUTANTS += [
    m("pfmod-amplitude-gradient", P, "return (amp, math.atan2(s, c), float(math.sqrt(max(ga @ cov @ ga, 0.0))),",
      "return (amp, math.atan2(s, c), float(1.01 * math.sqrt(max(ga @ cov @ ga, 0.0))),",
      "delta method: the amplitude's standard error +1 %", pytest=PY_PF),
    m("pfmod-phase-gradient-sign", P, "gp = np.array([-s, c]) / amp**2\n        return (amp,",
      "gp = np.array([s, c]) / amp**2\n        return (amp,", "delta method: dphi/dc with the wrong sign", pytest=PY_PF),
    m("pfmod-phase-atan2", P, "return (amp, math.atan2(s, c), float(", "return (amp, math.atan2(c, s), float(",
      "the phase atan2(c, s) (sin and cos coefficients swapped)", pytest=PY_PF),
    m("pfmod-name-order", P, 'for n in range(1, harmonics + 1) for part in ("cos", "sin")]',
      'for n in range(1, harmonics + 1) for part in ("sin", "cos")]',
      "column names: _sin before _cos (the coefficients read swapped)", pytest=PY_PF),
    m("pfmod-regressor-order", P, "cols += [np.sin(n * omega * x), np.cos(n * omega * x)]",
      "cols += [np.cos(n * omega * x), np.sin(n * omega * x)]", "Python regressors: (cos, sin) instead of (sin, cos)",
      pytest=PY_PF + ["tests/identify/test_identify_models.py", "tests/identify/test_identify_columns.py"]),
]
P = "servo_cli/identify/position_force.py"
MUTANTS += [
    m("pfid-harmonic-bound-inclusive", P, "if per_period < need:", "if per_period <= need:",
      "harmonic bound: exactly 2 H samples per period refused", pytest=PY_PF),
    m("pfid-harmonic-bound-samples", P, "MIN_SAMPLES_PER_HARMONIC = 2.0", "MIN_SAMPLES_PER_HARMONIC = 2.02",
      "harmonic bound: 2.02 samples per highest harmonic", pytest=PY_PF),
    m("pfid-filter-reach", P, "if n * omega * v50 * k > FILTER_LIMIT]", "if n * omega * v50 * k > 1.01 * FILTER_LIMIT]",
      "filter-reach warning 1 % further", pytest=PY_PF),
    m("pfid-filter-reach-last", P, "beyond = [n for n in range(1, harmonics + 1) if", "beyond = [n for n in range(1, harmonics) if",
      "filter-reach warning: the highest harmonic not checked", pytest=PY_PF),
    m("pfid-covered-inclusive", P, "if covered < 1:", "if covered <= 1:",
      "covered-period warning also at exactly one period", pytest=PY_PF),
    m("pfid-grid-low", P, "lo = 2 * math.pi / travel", "lo = 2.02 * math.pi / travel",
      "auto grid from 1 % above one period over the travel", pytest=PY_PF),
    m("pfid-grid-step", P, "step = 2 * math.pi / travel / (4 * harmonics)", "step = 2 * math.pi / travel / (4.04 * harmonics)",
      "auto grid step 1 % finer", pytest=PY_PF),
    m("pfid-grid-nyquist", P, "hi = min(math.pi / max(v99 * dt, 1e-12),", "hi = min(1.01 * math.pi / max(v99 * dt, 1e-12),",
      "auto grid: the spatial Nyquist bound 1 % higher", pytest=PY_PF),
    m("pfid-period-stderr-jacobian", P, "return float(2 * math.pi / w**2 * math.sqrt(",
      "return float(2.02 * math.pi / w**2 * math.sqrt(", "period_stderr: se(P) = 2.02 pi / w^2 se(w)", pytest=PY_PF),
    m("pfid-period-stderr-small-sample", P, "cov = G / (G - 1) * Ainv @ (scores.T @ scores) @ Ainv",
      "cov = Ainv @ (scores.T @ scores) @ Ainv", "period_stderr: the sandwich without G/(G-1)", pytest=PY_PF),
]
P = "servo_cli/common/position_force.py"
MUTANTS += [
    m("pfc-harmonics-max", P, "if not 1 <= harmonics <= MAX_HARMONICS:", "if not 1 <= harmonics < MAX_HARMONICS:",
      "parse_spec: HARMONICS = 64 refused", pytest=PY_PF),
    m("pfc-period-positive", P, "if not (math.isfinite(period) and period > 0):",
      "if not (math.isfinite(period) and period >= 0):", "parse_spec: PERIOD = 0 accepted", pytest=PY_PF),
    m("pfc-evaluate-phase", P, "out += h.amplitude * np.sin(h.n * theta + h.phase)",
      "out += h.amplitude * np.sin(h.n * theta - h.phase)", "PositionForceTerm.evaluate: phase with the wrong sign",
      pytest=PY_PF + ["tests/test_rotary_axis_pipeline.py", "tests/test_reference_closed_loop.py"]),
]
P = "servo_cli/replay/min_speed.py"
MUTANTS += [
    m("ms-speed-fraction", P, "SPEED_FRACTION = 1e-3", "SPEED_FRACTION = 1.01e-3", "min speed: 0.101 % of v_99",
      pytest=PY_UNITS),
    m("ms-noise-factor", P, "NOISE_FACTOR = 3.0", "NOISE_FACTOR = 3.03", "min speed: 3.03 sigma_v", pytest=PY_UNITS),
    m("ms-noise-gain", P, "    x[1] = 1.0\n    v = chains.front", "    x[1] = 1.01\n    v = chains.front",
      "velocity noise gain from an impulse of 1.01 (sum h^2 2 % high)", pytest=PY_UNITS),
    m("ms-max-to-min", P, "value = max(by_speed, by_noise)", "value = min(by_speed, by_noise)",
      "min speed: the lower of the two bounds", pytest=PY_UNITS),
    m("units-default-kind", "servo_cli/common/units.py", "    if kind is None:\n        return LINEAR\n    if kind not in",
      "    if kind is None:\n        return ROTARY\n    if kind not in", "a log without axis_units read as rotary",
      pytest=PY_UNITS),
]
P = "servo_cli/export/firmware_header.py"
MUTANTS += [
    m("fw-literal-digits", P, 'text = "%.9g" % f', 'text = "%.8g" % f', "float literals with 8 significant digits",
      pytest=PY_FW),
    m("fw-phase-wrap", P, "return phase if abs(phase) <= math.pi else", "return phase if abs(phase) <= 2 * math.pi else",
      "phases up to 2 pi left unwrapped", pytest=PY_FW),
    m("fw-asymmetric-slope", P, '"viscous_positive": v["friction_viscous_positive"] + a + viscous,',
      '"viscous_positive": v["friction_viscous_positive"] - a + viscous,', "asymmetric slope B+ = Fv+ - a", pytest=PY_FW),
    m("fw-dt-k-double", P, 'if p["dt"] > p["k"]:', 'if values["dt"] > values["k"]:',
      "dt <= k compared in double, not on the float values", pytest=PY_FW),
    m("fw-ripple-negative-omega", P, "amplitude, phase, omega = -amplitude, -phase, -omega",
      "amplitude, phase, omega = amplitude, phase, -omega", "a ripple of negative omega exported as A sin(abs(w) x + phi)",
      pytest=PY_FW),
]
P = "servo_cli/common/model_force.py"
MUTANTS += [
    m("mf-asymmetric-a", P, '(p["friction_viscous_positive"] + a) * v', '(p["friction_viscous_positive"] - a) * v',
      "model force: asymmetric slope Fv+ - a", pytest=PY_PFSR),
    m("mf-asymmetric-negative-level", P, 'np.where(v < 0, -p["friction_coulomb_negative"]',
      'np.where(v < 0, p["friction_coulomb_negative"]', "model force: the level for v < 0 with the wrong sign",
      pytest=PY_PFSR),
    m("mf-viscous", P, "return f + viscous * v if", "return f + 1.01 * viscous * v if", "model force: B v +1 %",
      pytest=PY_PFSR),
]
P = "servo_cli/replay/chain.py"
MUTANTS += [
    m("chain-model-velocity-fixed-dt", P, "moved / (self.dt if intervals is None else intervals))", "moved / self.dt)",
      "compensation: the velocity over dt on the per-interval path (not the interval's own length)", pytest=PY_PFSR),
    m("chain-model-block-start", P, "x_prev[0] = self.last_x\n            x_prev[1:] = x[:-1]\n            moved",
      "x_prev[0] = x[0]\n            x_prev[1:] = x[:-1]\n            moved",
      "compensation: a block's first interval without motion (the last block's position dropped)", pytest=PY_PFSR),
]
P = "servo_cli/replay/pipeline.py"
MUTANTS += [
    m("pl-linear-max-position", P, "LINEAR_MAX_POSITION = 1e3", "LINEAR_MAX_POSITION = 1.01e3",
      "the linear axis' default position bound 1 % larger", pytest=PY_UNITS),
    m("pl-rotary-bounded", P, "max_position=LINEAR_MAX_POSITION if units.kind == \"linear\" else math.inf)",
      "max_position=LINEAR_MAX_POSITION)", "a rotary axis bounded like a linear one", pytest=PY_UNITS),
]
# -- axis_twin.hpp, the twin's bindings and Python side, the refinement's intervals ([4/7]) ----
PY_TWIN = ["tests/test_twin.py", "tests/test_twin_emps.py"]
P = H + "axis_twin.hpp"
MUTANTS += [
    m("twin-rk4-weight", P, "(k1v + Scalar(2) * k2v + Scalar(2) * k3v + k4v)",
      "(k1v + Scalar(2.02) * k2v + Scalar(2) * k3v + k4v)", "RK4: velocity weight of k2 +1 %", pytest=PY_TWIN),
    m("twin-rk4-half", P, "k2v = accel(x.position + half * k1x, k2x, u, s);",
      "k2v = accel(x.position + h * k1x, k2x, u, s);", "RK4: the second stage's position at h, not h/2",
      pytest=PY_TWIN),
    m("twin-stick-breakaway", P, "if (net > p.coulomb_positive + p.static_excess) return 1;",
      "if (net > Scalar(0.99) * p.coulomb_positive + p.static_excess) return 1;",
      "stick: forward breakaway at 99 % of F_c+", pytest=PY_TWIN),
    m("twin-stick-negative-level", P, "if (net < -(p.coulomb_negative + p.static_excess)) return -1;",
      "if (net < -(p.coulomb_positive + p.static_excess)) return -1;",
      "stick: backward breakaway at F_c+ (not F_c-)", pytest=PY_TWIN),
    m("twin-branch-viscous", P, "(s > 0 ? p.viscous_positive : p.viscous_negative) * v + p.offset;",
      "(s > 0 ? p.viscous_negative : p.viscous_positive) * v + p.offset;", "friction: the directions' slopes swapped",
      pytest=PY_TWIN),
    m("twin-pp-sign", P, "return kv * (kp * (reference - state_.position) - state_.velocity);",
      "return kv * (kp * (reference - state_.position) + state_.velocity);", "P-P loop: velocity feedback sign",
      pytest=PY_TWIN),
    m("twin-reversal-no-stop", P, "      x.position = at.position;\n      x.velocity = Scalar(0);",
      "      x.position = at.position;\n      x.velocity = at.velocity;",
      "a located reversal keeps the residual velocity (no exact stop)", pytest=PY_TWIN),
    m("twin-injection-sign", "cpp/python/twin.cpp", "return local.pp_voltage(pr[i], kp, kv) + (pj != nullptr",
      "return local.pp_voltage(pr[i], kp, kv) - (pj != nullptr", "closed loop: the injection subtracted",
      pytest=PY_TWIN),
    m("twin-injection-dropped", "servo_cli/twin/twin.py", 'lp["kp"], lp["kv"], r.voltage_gain, r.injection)',
      'lp["kp"], lp["kv"], r.voltage_gain)', "the twin ignores the log's loop injection", pytest=PY_TWIN),
    m("import-injection-zero", "servo_cli/log/importers/common.py", 'rows[injection] = {"voltage": j}',
      'rows[injection] = {"voltage": 0.0 * j}', "import writes a zero loop injection", pytest=PY_TWIN),
    m("refine-robust-per-row", "servo_cli/twin/refine.py",
      "scores = np.array([jac[s:e].T @ residual[s:e] for s, e in clusters])",
      "scores = jac * residual[:, None]", "intervals: per-row scores (heteroscedasticity-robust, not clustered)",
      pytest=["tests/test_twin.py"]),
    m("refine-robust-bread", "servo_cli/twin/refine.py", "cov = a_inv @ b @ a_inv", "cov = 1.5 * a_inv @ b @ a_inv",
      "intervals: sandwich covariance +50 % (standard errors +22 %)", pytest=["tests/test_twin.py"]),
]
# -- online_identifier.hpp ([5/7]) and reverse_filter.hpp / replay --smooth ([6/7]) -------------
PY_ONLINE = ["tests/identify/test_online_identifier.py"]
CT_ONLINE = ["test_online_identifier"]
P = H + "online_identifier.hpp"
MUTANTS += [
    m("oi-bierman-d", P, "d_[j] = d_[j] * previous / (beta * lambda);", "d_[j] = d_[j] * previous / beta;",
      "Bierman: D not divided by lambda (no forgetting in P)", ctest=CT_ONLINE, pytest=PY_ONLINE),
    m("oi-bierman-mu", P, "const Scalar mu = -f[j] / previous;", "const Scalar mu = f[j] / previous;",
      "Bierman: sign of mu (U update)", ctest=CT_ONLINE, pytest=PY_ONLINE),
    m("oi-gain", P, "theta_[i] += nu[i] / beta * e;", "theta_[i] += Scalar(1.01) * nu[i] / beta * e;",
      "RLS gain +1 %", ctest=CT_ONLINE, pytest=PY_ONLINE),
    m("oi-regressor-a-sign", P, "phi[1] = -position_.derivative();", "phi[1] = position_.derivative();",
      "regressor of a: sign", ctest=CT_ONLINE, pytest=PY_ONLINE),
    m("oi-trace-bound", P, "trace() <= params_.trace_bound ? params_.forgetting", "trace() >= params_.trace_bound ? params_.forgetting",
      "bounded trace inverted (forgets only above the bound)", ctest=CT_ONLINE, pytest=PY_ONLINE),
    m("oi-sigma2", P, "sigma2_ += (e * e - sigma2_) / weight_;", "sigma2_ += (e * e - sigma2_) / (weight_ + Scalar(1));",
      "residual variance: weight off by one", ctest=CT_ONLINE, pytest=PY_ONLINE),
    m("oi-min-speed", P, "if (!(std::fabs(velocity_.derivative()) > params_.min_speed &&",
      "if (!(std::fabs(velocity_.derivative()) >= Scalar(2) * params_.min_speed &&",
      "row selection at twice min_speed", ctest=CT_ONLINE, pytest=PY_ONLINE),
    m("oi-low-weight", P, "low_.second() <= params_.max_low_weight)) return false;",
      "low_.second() <= Scalar(2) * params_.max_low_weight)) return false;", "low-speed share allowed doubled",
      ctest=CT_ONLINE, pytest=PY_ONLINE),
    m("oi-asymmetric-negative", P, "(v < Scalar(0) ? Scalar(-1) : Scalar(0));", "(v < Scalar(0) ? Scalar(1) : Scalar(0));",
      "asymmetric: the negative level's regressor sign", ctest=CT_ONLINE, pytest=PY_ONLINE),
    m("oi-excited", P, "if (!(covariance_diagonal(i) < params_.excited_ratio * params_.p0)) return false;",
      "if (!(covariance_diagonal(i) < Scalar(10) * params_.excited_ratio * params_.p0)) return false;",
      "excited flag 10 times too lenient", ctest=CT_ONLINE, pytest=PY_ONLINE),
]
P = H + "reverse_filter.hpp"
PY_SMOOTH = ["tests/test_replay_smooth.py"]
CT_SMOOTH = ["test_reverse_filter"]
MUTANTS += [
    m("rf-ramp", P, "y_[i] = c_.pole * before + c_.ramp_previous * previous + c_.ramp_current * current;",
      "y_[i] = c_.pole * before + c_.ramp_current * previous + c_.ramp_previous * current;",
      "backward pass: the ramp's two input weights swapped", ctest=CT_SMOOTH, pytest=PY_SMOOTH),
    m("rf-cache", P, "if (!(h == h_)) {", "if (h_ < Scalar(0)) {",
      "coefficients computed once (the first interval's) on an irregular record", ctest=CT_SMOOTH, pytest=PY_SMOOTH),
    m("rf-start", P, "for (int i = 0; i < params_.order; ++i) y_[i] = f;", "for (int i = 0; i < params_.order; ++i) y_[i] = Scalar(0);",
      "a segment's backward pass starts from 0, not from its last sample", ctest=CT_SMOOTH, pytest=PY_SMOOTH),
]
P = "servo_cli/replay/smooth.py"
MUTANTS += [
    m("smooth-uio-order", P, 'out[name] = (float(params["k"]), 2 if uio_form == "position" else 1)',
      'out[name] = (float(params["k"]), 1)', "smooth: the position-form UIO's backward pass of order 1, not 2",
      pytest=PY_SMOOTH),
    m("smooth-eso-tau", P, 'out[name] = (1.0 / float(params["p"]), 2)', 'out[name] = (1.01 / float(params["p"]), 2)',
      "smooth: the ESO's backward time constant +1 %", pytest=PY_SMOOTH),
    m("smooth-ndo-tau", P, 'out[name] = (1.0 / float(params["L"]), 1)', 'out[name] = (1.0 / float(params["L"]), 2)',
      "smooth: the NDO's backward pass of order 2, not 1", pytest=PY_SMOOTH),
]
# -- derived parameters' standard errors (issue 26: the delta method against finite differences) --
P = "servo_cli/identify/models.py"
PY_DERIVED = ["tests/identify/test_derived_stderr.py"]
MUTANTS += [
    m("der-ripple-phase-gradient", P, "gp = np.array([-s, c]) / amp**2\n            errors[\"ripple_amplitude\"]",
      "gp = np.array([-s, c]) / amp\n            errors[\"ripple_amplitude\"]", "ripple phase's standard error: dphi/d(c, s) over A, not A^2",
      pytest=PY_DERIVED),
    m("der-asym-offset-se", P, 'put("offset", {"friction_coulomb_positive": 0.5, "friction_coulomb_negative": -0.5})',
      'put("offset", {"friction_coulomb_positive": 0.5, "friction_coulomb_negative": 0.5})',
      "asymmetric offset: (Fc+ + Fc-)/2 (value and error)", pytest=PY_DERIVED),
    m("der-static-se", P, 'put("friction_static", {"friction_coulomb": 1.0, "stribeck_excess": 1.0})',
      'put("friction_static", {"friction_coulomb": 1.0, "stribeck_excess": 0.99})',
      "friction_static: the excess weighed 0.99", pytest=PY_DERIVED),
    m("der-pf-phase-gradient", P, "gp = np.array([-s, c]) / amp**2\n        return (amp,",
      "gp = np.array([-s, c]) / (1.01 * amp**2)\n        return (amp,", "position-force phase's standard error -1 %",
      pytest=PY_DERIVED),
]
# -- parser bounds at their boundary (issue 26: tests/log/test_limit_boundaries.py) -------------
PY_BOUNDS = ["tests/log/test_limit_boundaries.py"]
MUTANTS += [
    m("bound-chunk-bytes", "servo_cli/log/limits.py", "if uncompressed_size > self.max_chunk_bytes:",
      "if uncompressed_size >= self.max_chunk_bytes:", "a chunk of exactly max_chunk_bytes refused", pytest=PY_BOUNDS),
    m("bound-ratio-free", "servo_cli/log/limits.py", "and uncompressed_size > RATIO_FREE_BYTES",
      "and uncompressed_size >= RATIO_FREE_BYTES", "a chunk of exactly RATIO_FREE_BYTES held to the ratio",
      pytest=PY_BOUNDS),
    m("bound-ratio", "servo_cli/log/limits.py", "and uncompressed_size > self.max_ratio * max(compressed_size, 1)",
      "and uncompressed_size >= self.max_ratio * max(compressed_size, 1)", "a ratio of exactly max_ratio refused",
      pytest=PY_BOUNDS),
    m("bound-yaml-depth", "servo_cli/log/rosbag2.py", "if self.depth > MAX_YAML_DEPTH:", "if self.depth >= MAX_YAML_DEPTH:",
      "YAML nested exactly MAX_YAML_DEPTH deep refused", pytest=PY_BOUNDS),
    m("bound-metadata-bytes", "servo_cli/log/rosbag2.py", "if len(data) > MAX_METADATA_BYTES:",
      "if len(data) >= MAX_METADATA_BYTES:", "metadata.yaml of exactly MAX_METADATA_BYTES refused", pytest=PY_BOUNDS),
    m("bound-cdr-padding", "cpp/python/log_decode.cpp", "l > payload_size + max_padding)",
      "l >= payload_size + max_padding)", "a payload with exactly max_padding trailing bytes refused",
      pytest=PY_BOUNDS),
]
# -- the per-sample timing rule (issue 26: tests/test_timing_rule.py, the sub-tolerance draws of
# tests/test_block_invariance.py) --------------------------------------------------------------
PY_RULE = ["tests/test_timing_rule.py", "tests/test_block_invariance.py"]
MUTANTS += [
    m("rule-no-snap", "servo_cli/replay/timing.py", "return np.where(regular(d / dt), dt, d)", "return d.copy()",
      "regular intervals in an irregular chunk stepped with their own length (the per-block rule)",
      pytest=PY_RULE + PY_ID_T),
    m("rule-tolerance-1pc", "servo_cli/replay/timing.py", "return np.abs(ratio - 1) <= REGULAR_TOLERANCE",
      "return np.abs(ratio - 1) <= 1.01 * REGULAR_TOLERANCE", "the per-sample tolerance 1 % wider",
      pytest=PY_RULE),
    m("rule-replay-no-snap", "servo_cli/replay/pipeline.py", "        out[snap] = self.dt  # regular",
      "        out[restart] = self.dt  # regular", "replay: regular intervals in an irregular block not set to dt",
      pytest=PY_RULE),
    m("rule-replay-forced-snaps", "servo_cli/replay/pipeline.py", "        if self.per_interval:  # dt beyond a limit",
      "        if False:  # dt beyond a limit", "dt beyond a limit (LIMIT_SLACK): regular intervals set to the clipped dt",
      pytest=PY_RULE + PY_INT),
    m("rule-chain-last-d", "servo_cli/replay/chain.py", "            self.last_d = self.dt  # the interval last stepped",
      "            pass  # the interval last stepped", "fixed-dt block: the last interval not set to dt (stale re-timing)",
      pytest=PY_RULE),
    m("rule-online-delay-line", "servo_cli/replay/online.py", "if iv is None and bool(np.any(self._recent != self.dt)):",
      "if False:", "online identifier: fixed step with an irregular interval still in its delay line",
      pytest=PY_RULE),
    m("rule-online-restart-seeds", "servo_cli/replay/online.py",
      "                self._recent = np.full(2, self.dt)  # the restart seeds", "                pass  # the restart seeds",
      "online identifier: the delay line's intervals not reset at a restart", pytest=PY_RULE,
      equivalent="harmless: after a restart the guard may pass all-dt intervals to a fixed-dt segment, which the "
                 "identifier steps bit for bit as the fixed step (tests/test_timing_rule.py's kernel equality)"),
    m("rule-count-gaps", "servo_cli/replay/timing.py", "    stepped = r <= GAP_THRESHOLD", "    stepped = r == r",
      "the samples after a gap counted as stepped with their own interval", pytest=PY_RULE),
    m("rule-count-first", "servo_cli/replay/timing.py", "np.asarray(ratio, np.float64)[1:] if skip_first else",
      "np.asarray(ratio, np.float64)[0:] if skip_first else", "the first sample counted as stepped as dt",
      pytest=PY_RULE + PY_ID_T),
]
# -- every ordering bound of the headers' checks at its boundary (issue 26:
# cpp/tests/test_validation_bounds.cpp; the mutant moves the boundary value to the other side) --
CT_VB = ["test_validation_bounds"]


def vb(id, file, old, new, description, **kw):
    return m(id, H + file, old, new, description, ctest=kw.pop("ctest", CT_VB), **kw)


MUTANTS += [
    vb("vb-uio-dt-k", "uio.hpp", "if (p.dt > p.k) return Status::invalid(\"dt\", \"<= k (the filter",
       "if (p.dt >= p.k) return Status::invalid(\"dt\", \"<= k (the filter", "UIO: dt = k refused"),
    vb("vb-uio-interval", "uio.hpp", "if (dt > params_.k) return Status::invalid(\"dt\", \"<= k (split",
       "if (dt >= params_.k) return Status::invalid(\"dt\", \"<= k (split", "UIO: an interval of exactly k refused"),
    vb("vb-uio-position-interval", "uio_position.hpp", "if (dt > params_.k) return",
       "if (dt >= params_.k) return", "position-form UIO: an interval of exactly k refused"),
    vb("vb-smo-dt-k", "smo.hpp", "if (p.dt > p.k) return", "if (p.dt >= p.k) return", "SMO: dt = k refused"),
    vb("vb-smo-interval", "smo.hpp", "if (dt > params_.k) return", "if (dt >= params_.k) return",
       "SMO: an interval of exactly k refused"),
    vb("vb-chain-k-dt", "identification_filters.hpp", "if (p.dt > p.k) return Status::invalid(\"k\", \">= dt\");",
       "if (p.dt >= p.k) return Status::invalid(\"k\", \">= dt\");", "identification chain: k = dt refused"),
    vb("vb-eso-pdt", "eso.hpp", "if (prm.p * prm.dt > Scalar(1))", "if (prm.p * prm.dt >= Scalar(1))",
       "ESO: p dt = 1 refused"),
    vb("vb-eso-interval", "eso.hpp", "if (dt > max_interval()) return", "if (dt >= max_interval()) return",
       "ESO: an interval of exactly 1/p refused"),
    vb("vb-ndo-ldt", "ndo.hpp", "if (p.L * p.dt > Scalar(1))", "if (p.L * p.dt >= Scalar(1))", "NDO: L dt = 1 refused"),
    vb("vb-ndo-interval", "ndo.hpp", "if (dt > max_interval()) return", "if (dt >= max_interval()) return",
       "NDO: an interval of exactly 1/L refused"),
    vb("vb-oi-forgetting", "online_identifier.hpp", "p.forgetting <= Scalar(1)))", "p.forgetting < Scalar(1)))",
       "online identifier: forgetting = 1 (none) refused"),
    vb("vb-oi-min-speed", "online_identifier.hpp", "p.min_speed >= Scalar(0)))", "p.min_speed > Scalar(0)))",
       "online identifier: min_speed = 0 refused"),
    vb("vb-oi-low-weight-zero", "online_identifier.hpp", "p.max_low_weight >= Scalar(0) &&",
       "p.max_low_weight > Scalar(0) &&", "online identifier: max_low_weight = 0 refused"),
    vb("vb-oi-low-weight-one", "online_identifier.hpp", "p.max_low_weight < Scalar(1)))",
       "p.max_low_weight <= Scalar(1)))", "online identifier: max_low_weight = 1 accepted"),
    vb("vb-oi-trace-bound", "online_identifier.hpp", "p.trace_bound >= Scalar(n) * p.p0))",
       "p.trace_bound > Scalar(n) * p.p0))", "online identifier: trace_bound = n p0 refused"),
    vb("vb-oi-excited-ratio", "online_identifier.hpp", "p.excited_ratio < Scalar(1)))",
       "p.excited_ratio <= Scalar(1)))", "online identifier: excited_ratio = 1 accepted"),
    vb("vb-twin-coulomb-positive", "axis_twin.hpp", "p.coulomb_positive < Scalar(0))\n",
       "p.coulomb_positive <= Scalar(0))\n", "twin: F_c+ = 0 refused"),
    vb("vb-twin-static-forward", "axis_twin.hpp", "p.coulomb_positive + p.static_excess < Scalar(0) ||",
       "p.coulomb_positive + p.static_excess <= Scalar(0) ||", "twin: F_c+ + Delta = 0 refused"),
    vb("vb-twin-static-backward", "axis_twin.hpp", "p.coulomb_negative + p.static_excess < Scalar(0))",
       "p.coulomb_negative + p.static_excess <= Scalar(0))", "twin: F_c- + Delta = 0 refused"),
    vb("vb-twin-substeps", "axis_twin.hpp", "p.substeps > 100000)", "p.substeps >= 100000)",
       "twin: 100000 substeps refused"),
    vb("vb-plant-substeps", "plant.hpp", "if (p.substeps < 1 ||", "if (p.substeps <= 1 ||", "plant: 1 substep refused"),
    vb("vb-encoder-resolution", "encoder.hpp", "p.resolution < Scalar(0)) return", "p.resolution <= Scalar(0)) return",
       "encoder: resolution 0 (ideal) refused"),
    vb("vb-friction-static", "friction.hpp", "static_level < Scalar(0)) return", "static_level <= Scalar(0)) return",
       "Stribeck friction: static level 0 refused"),
    vb("vb-load-frequency", "load.hpp", "frequency < Scalar(0)) return", "frequency <= Scalar(0)) return",
       "load: frequency 0 (a constant load) refused"),
    vb("vb-reference-frequency", "reference.hpp", "frequency < Scalar(0)) return", "frequency <= Scalar(0)) return",
       "reference: frequency 0 refused"),
    vb("vb-reverse-order", "reverse_filter.hpp", "p.order > max_order)", "p.order >= max_order)",
       "reverse filter: order 2 refused"),
    vb("vb-map-harmonics", "position_force_map.hpp", "p.harmonics > N)", "p.harmonics >= N)",
       "position-force map: N harmonics (its capacity) refused"),
    vb("vb-force-terms", "disturbance.hpp", "if (terms < 0 || terms > Terms)", "if (terms < 0 || terms >= Terms)",
       "position force: Terms terms (its capacity) refused"),
    vb("vb-force-index", "disturbance.hpp", "if (index < 0 || index >= Terms)", "if (index < 0 || index > Terms)",
       "position force: set_term at index Terms accepted (out of bounds)"),
    vb("vb-closed-loop-kind", "closed_loop.hpp", "static_cast<std::uint8_t>(p.compensation) > 4)",
       "static_cast<std::uint8_t>(p.compensation) >= 4)", "closed loop: the SMO (kind 4) refused"),
    vb("vb-voltage-limit", "closed_loop.hpp", "if (!(p.voltage_limit > Scalar(0)))", "if (!(p.voltage_limit >= Scalar(0)))",
       "closed loop: voltage_limit 0 accepted"),
    vb("vb-is-positive", "scalar.hpp", "return std::isfinite(x) && x > Scalar(0);", "return std::isfinite(x) && x >= Scalar(0);",
       "is_positive(0) true"),
    vb("vb-guard-limit", "sample_guard.hpp", "if (std::fabs(s.position) > lim.position ||",
       "if (std::fabs(s.position) >= lim.position ||", "sample guard: |x| = max_position rejected"),
    vb("vb-oi-min-speed-runtime", "online_identifier.hpp", "std::fabs(velocity_.derivative()) > params_.min_speed &&",
       "std::fabs(velocity_.derivative()) >= params_.min_speed &&", "online identifier: a row at |v| = min_speed used",
       ctest=["test_online_identifier"]),
    vb("vb-oi-low-input", "online_identifier.hpp", "std::fabs(v_start) > params_.min_speed ? Scalar(0) : Scalar(1);",
       "std::fabs(v_start) >= params_.min_speed ? Scalar(0) : Scalar(1);",
       "online identifier: |v| = min_speed not low speed in the weight", ctest=["test_online_identifier"]),
    vb("vb-oi-low-weight-runtime", "online_identifier.hpp", "low_.second() <= params_.max_low_weight)) return false;",
       "low_.second() < params_.max_low_weight)) return false;",
       "online identifier: a row whose low-speed weight = max_low_weight not used", ctest=["test_online_identifier"]),
    vb("vb-oi-trace-runtime", "online_identifier.hpp", "trace() <= params_.trace_bound ? params_.forgetting",
       "trace() < params_.trace_bound ? params_.forgetting", "online identifier: no forgetting at trace = trace_bound",
       ctest=["test_online_identifier"]),
    vb("vb-guard-bridge", "sample_guard.hpp", "if (span_ > max_bridge_) {", "if (span_ >= max_bridge_) {",
       "sample guard: a span of exactly max_bridge samples restarts"),
]
# -- the pipelines' runtime bounds at their boundary (issue 26: tests/test_timing_rule.py,
# tests/identify/test_identify_selection_bounds.py) ----------------------------------------------
PY_EDGE = ["tests/test_timing_rule.py", "tests/identify/test_identify_selection_bounds.py"]
MUTANTS += [
    m("edge-replay-gap", "servo_cli/replay/pipeline.py", "cuts = np.flatnonzero(ratio > GAP_THRESHOLD)",
      "cuts = np.flatnonzero(ratio >= GAP_THRESHOLD)", "replay: an interval of exactly 1.5 dt is a gap", pytest=PY_EDGE),
    m("edge-replay-position-limit", "servo_cli/replay/pipeline.py",
      "good = finite & (np.abs(x) <= opts.max_position) &", "good = finite & (np.abs(x) < opts.max_position) &",
      "replay: |x| = max_position rejected", pytest=PY_EDGE),
    m("edge-replay-voltage-limit", "servo_cli/replay/pipeline.py",
      "& (np.abs(u) <= opts.max_voltage)\n", "& (np.abs(u) < opts.max_voltage)\n",
      "replay: |u| = max_voltage rejected", pytest=PY_EDGE),
    m("edge-identify-gap", "servo_cli/identify/identify.py", "gap = np.diff(t, prepend=prev) > GAP_THRESHOLD * self.dt * 1e9",
      "gap = np.diff(t, prepend=prev) >= GAP_THRESHOLD * self.dt * 1e9", "identify: an interval of exactly 1.5 dt is a gap",
      pytest=PY_EDGE),
    m("edge-identify-low-weight", "servo_cli/identify/filters.py", "used = warm & (w <= self.max_low_weight)",
      "used = warm & (w < self.max_low_weight)", "identify: a row whose low-speed weight = max_low_weight not used",
      pytest=PY_EDGE),
    m("edge-online-interval", "servo_cli/replay/online.py", "(d <= MAX_INTERVAL * dt_ns))",
      "(d < MAX_INTERVAL * dt_ns))", "replay --online-identify: an interval of exactly 2 dt restarts", pytest=PY_EDGE),
    m("edge-chain-interval-ok", H + "identification_filters.hpp",
      "static_cast<double>(dt) <= kMaxIntervalRatio * static_cast<double>(k);",
      "static_cast<double>(dt) < kMaxIntervalRatio * static_cast<double>(k);",
      "identification chains: an interval of exactly 2 k_v refused", ctest=["test_identification_filters"],
      pytest=PY_EDGE + ["tests/identify/test_identify_timing.py"]),
    m("edge-identify-warmup", "servo_cli/identify/filters.py", "warm = index >= self.warmup",
      "warm = index > self.warmup", "identify: the first row after the warm-up not used", pytest=PY_EDGE),
]
