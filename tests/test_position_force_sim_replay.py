"""The position force (issue 22) in the simulation, the controller's feed-forward and
``replay --compensate-model``, each against an independent computation:

- ``_core.PositionForceMap.evaluate`` against the direct sum in numpy long double;
- ``simulate --config`` with ``[[position_force]]`` against scipy's ``solve_ivp`` of the plant
  under the logged voltage, and the truth topic's ``position_force`` against the map at the
  logged position;
- the feed-forward of the right map lowers the tracking error;
- ``replay --compensate-model`` on a simulated rotary log (gravity + a cogging of 3 harmonics,
  Stribeck friction; the true model in a hand-written model file): rms(F_hat) drops by >= 80 %,
  and the compensated estimate is the uncompensated one less the estimator's own filter
  (its ZOH discretisation by scipy.signal) of F_model evaluated here in numpy.
"""
from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pytest
import scipy.signal as sg
from scipy.integrate import solve_ivp

from servo_cli import _core
from servo_cli.cli.app import main
from servo_cli.common.errors import ServoCliError
from servo_cli.common.model_file import read_model
from servo_cli.common.model_force import friction_force, model_force
from servo_cli.common.position_force import MAX_HARMONICS, MAX_TERMS, Harmonic, PositionForceTerm, from_toml
from servo_cli.log import LogReader, topics
from servo_cli.replay.pipeline import ReplayOptions, replay
from servo_cli.sim.scenario import Scenario
from servo_cli.sim.simulation import simulate
from servo_cli.sim.simulation_log import parameters_json, read_simulation_log, scenario_from_json

TWO_PI = 2 * math.pi
GRAVITY = PositionForceTerm(TWO_PI, (Harmonic(1, 3.0, 1.2),))  # m g l = 3 N m
COGGING = PositionForceTerm(TWO_PI / 8, (Harmonic(1, 0.3, 0.4), Harmonic(2, 0.15, -1.0), Harmonic(3, 0.08, 2.2)))
TERMS = (GRAVITY, COGGING)
# A rotary axis [rad, N m, kg m^2]: the plant, Stribeck friction (26), the controller and the estimators.
AXIS = dict(a=-0.2, b=0.05, friction_coulomb=0.5, friction_static=0.8, stribeck_velocity=0.05, friction_viscous=0.1)
LOOP = dict(dt=1e-4, ripple_amplitude=0.0, load_amplitude=0.0, reference_amplitude=1.5, reference_frequency=1.0,
            k1=20.0, k2=100.0, k=2e-3, p=500.0, L=500.0, sigma=10.0, smo_k=2e-3)


def invoke(args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def _terms_toml(terms) -> str:
    lines = []
    for t in terms:
        lines += ["[[position_force]]", f"period = {t.period!r}"]
        for h in t.harmonics:
            lines += ["[[position_force.harmonics]]", f"n = {h.n}", f"amplitude = {h.amplitude!r}",
                      f"phase = {h.phase!r}"]
    return "\n".join(lines) + "\n"


def _direct(terms, x) -> np.ndarray:
    """sum_terms sum_n A_n sin(n 2 pi x / P + phi_n) in long double."""
    x = np.asarray(x, dtype=np.longdouble)
    out = np.zeros_like(x)
    two_pi = np.longdouble(2) * np.arccos(np.longdouble(-1))
    for t in terms:
        for h in t.harmonics:
            out += np.longdouble(h.amplitude) * np.sin(h.n * two_pi * x / np.longdouble(t.period) + np.longdouble(h.phase))
    return out


# ---------------------------------------------------------------------------------------------
# The map

def test_core_map_matches_numpy_long_double():
    rng = np.random.default_rng(7)
    n = np.array([1, 2, 5, 17, 64])
    amplitude, phase = rng.uniform(-2, 2, len(n)), rng.uniform(-math.pi, math.pi, len(n))
    for period in (TWO_PI, 0.032, 2.5):
        m = _core.PositionForceMap(period, n.tolist(), amplitude.tolist(), phase.tolist())
        term = PositionForceTerm(period, tuple(Harmonic(int(k), float(A), float(p)) for k, A, p in zip(n, amplitude, phase)))
        # near 0, negative, and 1e4 periods away (the phase reduced exactly: no loss of the fraction)
        x = np.concatenate([rng.uniform(-3, 3, 500) * period, 1e4 * period + rng.uniform(0, period, 500)])
        got = m.evaluate(x)
        want = _direct((term,), x).astype(np.float64)
        assert got.shape == x.shape
        # 64 harmonics: the recurrence's rounding grows ~n^2 eps; 1e-11 of sum |A| is < 0.2 % of it
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-11 * np.abs(amplitude).sum())
        assert m(float(x[3])) == got[3]
        assert m.harmonics == 64 and m.period == period
        np.testing.assert_array_equal(m.evaluate(x.reshape(10, 100)), got.reshape(10, 100))


def test_core_map_capacity_is_the_model_files_and_rejects_bad_input():
    assert _core.PositionForceMap.capacity == MAX_HARMONICS  # replay evaluates any model file
    assert (_core.POSITION_FORCE_TERMS, _core.POSITION_FORCE_HARMONICS) == (4, 8)  # the simulated plant's
    assert MAX_TERMS >= 4
    with pytest.raises(ValueError, match="'period'"):
        _core.PositionForceMap(0.0, [1], [1.0], [0.0])
    with pytest.raises(ValueError, match="'period'"):
        _core.PositionForceMap(math.nan, [1], [1.0], [0.0])
    with pytest.raises(ValueError, match="'n'"):
        _core.PositionForceMap(1.0, [MAX_HARMONICS + 1], [1.0], [0.0])
    with pytest.raises(ValueError, match="twice"):
        _core.PositionForceMap(1.0, [2, 2], [1.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="'amplitude'"):
        _core.PositionForceMap(1.0, [1], [math.inf], [0.0])
    assert _core.PositionForceMap(1.0, [], [], []).evaluate(np.array([0.3, 7.0])).tolist() == [0.0, 0.0]
    params = _core.ClosedLoopParams()
    with pytest.raises(ValueError, match="'position_force': at most 4 terms of harmonics 1 .. 8"):
        params.position_force = [_core.PositionForceMap(1.0, [1], [1.0], [0.0])] * 5
    with pytest.raises(ValueError, match="'position_feedforward': term 2 has harmonic 9"):
        params.position_feedforward = [_core.PositionForceMap(1.0, [1], [1.0], [0.0]),
                                       _core.PositionForceMap(1.0, [9], [1.0], [0.0])]
    # what the plant holds reads back as it was set
    params.position_force = [_core.PositionForceMap(0.5, [2, 8], [1.5, -0.25], [0.1, 0.2])]
    (back,) = params.position_force
    assert back.period == 0.5 and back.harmonics == 8
    assert back.amplitude == [0.0, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0, -0.25] and back.phase[1] == 0.1


# ---------------------------------------------------------------------------------------------
# The simulation

def _plant_force(x, v):
    """F(x, v) of the plant below: viscous friction only (no sign: smooth for the ODE solver)
    plus the position force."""
    return 0.1 * v + float(_direct(TERMS, np.array([x]))[0])


def test_simulate_config_position_force_against_solve_ivp(tmp_path):
    cfg = tmp_path / "axis.toml"
    cfg.write_text("\n".join(f"{k} = {v!r}" for k, v in {
        **LOOP, **AXIS, "friction_coulomb": 0.0, "friction_static": 0.0, "duration": 0.05, "substeps": 10,
        "units": "rotary"}.items()).replace("'", '"') + "\n" + _terms_toml(TERMS))
    log = tmp_path / "axis.mcap"
    code, out, err = invoke(["simulate", "--config", cfg, "-o", log, "-q"])
    assert code == 0, err
    assert "position force: 2 term(s)" in out
    scenario, s = read_simulation_log(log)
    assert scenario.position_force == TERMS and scenario.units == "rotary"
    with LogReader(log) as r:
        assert r.metadata[topics.METADATA_NAME]["axis_units"] == "rotary"
    x, v = s["position"], s["velocity"]
    # the truth topic's component is the map at the logged position; the total its sum
    np.testing.assert_allclose(s["position_force"], _direct(TERMS, x).astype(float), rtol=0, atol=1e-12)
    np.testing.assert_allclose(s["force"], s["friction"] + s["ripple"] + s["position_force"] + s["load"], atol=1e-12)
    assert np.ptp(s["position_force"]) > 0.5
    # the plant b x'' = a v + u - F(x, v) under the logged voltage, held over each sample
    a, b, dt = AXIS["a"], AXIS["b"], LOOP["dt"]
    state = np.array([x[0], v[0]])
    worst_x = worst_v = 0.0
    for n in range(len(x) - 1):
        u = s["voltage"][n]
        sol = solve_ivp(lambda t, y: [y[1], (a * y[1] + u - _plant_force(y[0], y[1])) / b], (0.0, dt), state,
                        method="DOP853", rtol=1e-12, atol=1e-14)
        state = sol.y[:, -1]
        worst_x = max(worst_x, abs(state[0] - x[n + 1]))
        worst_v = max(worst_v, abs(state[1] - v[n + 1]))
    # RK4 at h = 1e-5 s against the adaptive solution: far below a 1 % change of any term
    print(f"solve_ivp: worst x {worst_x:.3g} rad of {np.ptp(x):.3g}, v {worst_v:.3g} rad/s of {np.ptp(v):.3g}")
    assert worst_x < 1e-11 * np.ptp(x) and worst_v < 1e-10 * np.ptp(v), (worst_x, worst_v)


def test_simulate_model_file_simulates_its_position_force(tmp_path):
    """A model file (with [identification] and [[position_force]]) as --config and as --model."""
    model = tmp_path / "model.toml"
    model.write_text("[plant]\n" + "\n".join(f"{k} = {v!r}" for k, v in AXIS.items()) +
                     '\n\n[identification]\nfriction = "stribeck"\noffset = 0.0\n\n' + _terms_toml(TERMS))
    for option in ("--config", "--model"):
        log = tmp_path / f"m{option}.mcap"
        code, _, err = invoke(["simulate", option, model, "--duration", "0.02", "-o", log, "-q"])
        assert code == 0, err
        scenario, s = read_simulation_log(log)
        assert scenario.position_force == TERMS
        np.testing.assert_allclose(s["position_force"], _direct(TERMS, s["position"]).astype(float), atol=1e-12)
    with LogReader(log) as r:  # --model: the model (with its position force) in the metadata
        meta = json.loads(r.metadata[topics.METADATA_NAME]["model"])
    assert from_toml(meta["position_force"], "metadata") == TERMS


def test_scenario_position_force_round_trips_and_bad_tables_are_one_line_errors(tmp_path):
    s = Scenario(**AXIS, position_force=TERMS, position_force_feedforward=True, units="rotary")
    back = scenario_from_json(parameters_json(s))
    assert back == s and back.position_force == TERMS and back.position_force_feedforward is True
    assert Scenario.from_mapping({"position_force": [t.as_dict() for t in TERMS]}).position_force == TERMS
    with pytest.raises(ValueError, match="position_force_feedforward"):
        Scenario(position_force_feedforward=True).validate()  # nothing to feed forward
    with pytest.raises(ValueError, match="'units'"):
        Scenario(units="angular").validate()
    with pytest.raises(ValueError, match="position_force_feedforward"):
        Scenario.from_mapping({"position_force_feedforward": 1})
    bad = tmp_path / "bad.toml"
    bad.write_text("[[position_force]]\nperiod = -1.0\n")
    code, out, err = invoke(["simulate", "--config", bad, "--no-log", "-q"])
    assert code != 0 and not out
    assert len(err.strip().splitlines()) == 1 and "bad.toml" in err and "period" in err
    # a model file may hold more harmonics than the simulated plant: one line naming the limit
    big = tmp_path / "big.toml"
    big.write_text(_terms_toml((PositionForceTerm(1.0, (Harmonic(12, 1.0, 0.0),)),)))
    code, out, err = invoke(["simulate", "--config", big, "--no-log", "-q"])
    assert code != 0 and not out
    assert len(err.strip().splitlines()) == 1 and "harmonic 12" in err and "1 .. 8" in err


def test_position_force_absent_changes_nothing():
    """No position force: the loop is bit-identical with and without an empty feed-forward list."""
    s = Scenario(duration=0.01)
    a = simulate(s).signals
    params = s.to_params()
    params.position_feedforward = []
    b = _core.ClosedLoop(params).run(s.samples)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    assert not np.any(a["position_force"]) and not np.any(a["position_feedforward"])


# ---------------------------------------------------------------------------------------------
# The controller's feed-forward

def test_feedforward_of_the_right_map_lowers_the_tracking_error():
    """Without friction the position force is what the UIO's lag leaves in e_F; fed forward (the
    estimator then sees u - F_ff and estimates the rest) the tracking error drops >= 2.5x, and the
    loop's estimate of F (F_hat + F_ff) is closer to F."""
    s = Scenario(**{**AXIS, **LOOP, "friction_coulomb": 0.0, "friction_static": 0.0}, duration=0.5,
                 position_force=TERMS)
    off = simulate(s)
    on = simulate(s.replace(position_force_feedforward=True))
    m_off, m_on = off.metrics(0.1), on.metrics(0.1)
    assert m_on.tracking_rms < m_off.tracking_rms / 2.5, (m_on.tracking_rms, m_off.tracking_rms)  # measured 3.4x
    assert m_on.estimators["uio"].rms < m_off.estimators["uio"].rms / 3
    # the feed-forward term is the map at the measured position, and the command its sum
    np.testing.assert_allclose(on.signals["position_feedforward"], _direct(TERMS, on.signals["measured_position"]).astype(float),
                               atol=1e-12)
    sig = on.signals
    np.testing.assert_allclose(sig["command"], sig["feedback"] + sig["compensation"] + sig["position_feedforward"]
                               + sig["damping"] + sig["feedforward"], rtol=0, atol=1e-9)
    assert not np.any(off.signals["position_feedforward"])


# ---------------------------------------------------------------------------------------------
# replay --compensate-model

@pytest.fixture(scope="module")
def rotary(tmp_path_factory):
    """A simulated rotary log (gravity + 3 cogging harmonics + Stribeck friction) and its true
    model in a hand-written model file."""
    root = tmp_path_factory.mktemp("rotary")
    s = Scenario(**AXIS, **LOOP, duration=0.6, position_force=TERMS, units="rotary")
    log = root / "rotary.mcap"
    from servo_cli.sim.simulation_log import simulate_to_log

    simulate_to_log(s, log, keep=False)
    model = root / "true-model.toml"
    model.write_text("# the true axis, by hand\n[plant]\n" + "\n".join(f"{k} = {v!r}" for k, v in AXIS.items()) +
                     '\n\n[identification]\nfriction = "stribeck"\noffset = 0.0\n\n' + _terms_toml(TERMS))
    return log, model


def _model_force_here(x: np.ndarray, dt: float) -> np.ndarray:
    """F_model per interval, computed here: Stribeck friction (26) at the backward difference,
    the position force at the interval's midpoint (the first interval: no motion)."""
    prev = np.concatenate([[x[0]], x[:-1]])
    v = (x - prev) / dt
    mid = 0.5 * (x + prev)
    fs, fc, xs, B = AXIS["friction_static"], AXIS["friction_coulomb"], AXIS["stribeck_velocity"], AXIS["friction_viscous"]
    return (fc + (fs - fc) * np.exp(-(v / xs) ** 2)) * np.sign(v) + B * v + _direct(TERMS, mid).astype(float)


@pytest.mark.parametrize("uio_form", ["position", "velocity"])
def test_compensate_model_is_the_estimate_less_the_filtered_model_force(rotary, uio_form):
    log, model_path = rotary
    model = read_model(model_path)
    base = dict(estimators=("uio", "eso", "ndo"), uio_form=uio_form, model=model, model_file=model_path.name)
    plain = replay(log, ReplayOptions(**base), keep=True)
    comp = replay(log, ReplayOptions(**base, compensate_model=True), keep=True)
    assert comp.compensated_model and comp.model_file == "true-model.toml" and comp.metrics is None
    x, dt = plain.signals["position"], plain.dt
    g = _model_force_here(x, dt)
    k, p, L = LOOP["k"], LOOP["p"], LOOP["L"]
    uio = ([1.0], np.polymul([k, 1.0], [k, 1.0])) if uio_form == "position" else ([1.0], [k, 1.0])
    for name, (num, den) in {"uio": uio, "eso": ([p * p], [1.0, 2 * p, p * p]), "ndo": ([L], [1.0, L])}.items():
        bd, ad, _ = sg.cont2discrete((num, den), dt, method="zoh")
        # the voltage of the interval ending at n reaches F_hat(t_n): the ZOH output one sample on
        filtered = sg.lfilter(np.ravel(bd), ad, np.append(g, 0.0))[1:]
        difference = plain.signals[name] - comp.signals[name]
        scale = np.max(np.abs(difference))
        assert scale > 1.0
        np.testing.assert_allclose(difference, filtered, rtol=0, atol=1e-11 * scale, err_msg=name)


def test_compensate_model_lowers_the_rms_of_the_estimate_by_80_percent(rotary, tmp_path):
    log, model = rotary
    code, out, err = invoke(["replay", log, "--estimator", "uio", "--model", model, "--json", "-q"])
    assert code == 0, err
    plain = json.loads(out)
    out_csv = tmp_path / "residual.mcap"
    code, out, err = invoke(["replay", log, "--estimator", "uio", "--model", model, "--compensate-model", "--json",
                             "-q", "-o", out_csv])
    assert code == 0, err
    comp = json.loads(out)
    assert plain["compensated_model"] is False and comp["compensated_model"] is True
    assert comp["model_file"] == "true-model.toml" and "residual" in comp["estimates_are"]
    assert comp["model_force"] == {"friction": "stribeck", "ripple": False, "position_force_terms": 2}
    before, after = plain["estimate_stats"]["uio"]["rms"], comp["estimate_stats"]["uio"]["rms"]
    assert after <= 0.2 * before, (before, after)  # the target: >= 80 % lower
    print(f"rms(F_hat) of the UIO: {before:.4g} N m without, {after:.4g} N m with --compensate-model "
          f"({100 * (1 - after / before):.2f} % lower)")
    from servo_cli.replay.fleet import summary_row

    assert summary_row(comp)["compensated_model"] is True and summary_row(comp)["model_file"] == "true-model.toml"
    assert summary_row(plain)["compensated_model"] is False
    with LogReader(out_csv) as r:
        meta = r.metadata[topics.METADATA_NAME]
    assert meta["compensated_model"] == "true" and meta["model_file"] == "true-model.toml"
    # printed: the residual named
    code, out, _ = invoke(["replay", log, "--estimator", "uio", "--model", model, "--compensate-model", "-q"])
    assert code == 0 and "the estimates are the residual F - F_model" in out


def test_compensate_model_without_model_is_one_line_error(rotary):
    log, _ = rotary
    code, out, err = invoke(["replay", log, "--compensate-model"])
    assert code != 0 and not out
    assert err.strip().splitlines() == [err.strip()] and "--compensate-model needs --model" in err
    with pytest.raises(ServoCliError, match="needs --model"):
        replay(log, ReplayOptions(compensate_model=True))


def test_model_force_friction_kinds_against_their_formulas():
    v = np.array([-2.0, -0.03, 0.0, 0.01, 1.5])
    p = {"a": -3.0, "friction_coulomb": 2.0, "friction_static": 2.5, "stribeck_velocity": 0.1, "offset": 0.4,
         "friction_viscous_positive": 5.0, "friction_coulomb_positive": 2.2, "friction_viscous_negative": 7.0,
         "friction_coulomb_negative": 1.8}
    sgn = np.sign(v)
    np.testing.assert_allclose(friction_force("coulomb", p, v), 2.0 * sgn + 0.4, rtol=1e-15)
    np.testing.assert_allclose(friction_force("stribeck", p, v),
                               (2.0 + 0.5 * np.exp(-(v / 0.1) ** 2)) * sgn + 0.4, rtol=1e-15)
    # asymmetric: u - b x'' = Fc+ + Fv+ v (v > 0), the plant's a v already in the estimators
    want = np.where(v > 0, 2.2 + 5.0 * v, np.where(v < 0, -1.8 + 7.0 * v, 0.0)) + (-3.0) * v
    np.testing.assert_allclose(friction_force("asymmetric", p, v), want, rtol=1e-14, atol=1e-14)
    # a model file without [identification] has the simulated plant's friction (26)
    f = model_force({"plant": {"a": -1.0, "b": 1.0, "friction_coulomb": 2.0, "friction_static": 3.0,
                               "stribeck_velocity": 0.2, "friction_viscous": 0.5, "ripple_amplitude": 1.5,
                               "ripple_omega": 10.0, "ripple_phase": 0.3}, "identification": {},
                     "position_force": TERMS}, "m.toml")
    x = np.array([0.1, -0.4, 2.0, 3.3, 1e3])
    want = ((2.0 + np.exp(-(v / 0.2) ** 2)) * sgn + 0.5 * v + 1.5 * np.sin(10.0 * x + 0.3)
            + _direct(TERMS, x).astype(float))
    np.testing.assert_allclose(f.evaluate(x, v), want, rtol=0, atol=1e-12)
    with pytest.raises(ServoCliError, match="m.toml.*friction_viscous_positive"):
        model_force({"plant": {"a": 1.0, "b": 1.0}, "identification": {"friction": "asymmetric"}}, "m.toml")
    with pytest.raises(ServoCliError, match="stribeck_velocity"):
        model_force({"plant": {"a": 1.0, "b": 1.0, "friction_static": 2.0}, "identification": {}}, "m.toml")


class _Spy:
    """A model force that records the (position, velocity) it is evaluated at and returns a
    known force, for the compensation's sampling rule."""

    def __init__(self):
        self.calls = []

    def evaluate(self, position, velocity):
        self.calls.append((np.array(position), np.array(velocity)))
        return 0.3 * np.asarray(position) + 0.01 * np.asarray(velocity)


def test_compensation_samples_the_interval_midpoint_and_its_own_length():
    """EstimatorChain with a model force on the per-interval path (jittered intervals): F_model
    is taken at the midpoint (x[n-1] + x[n])/2 and the velocity (x[n] - x[n-1])/d[n] over the
    interval's own length, written out here; across two blocks the first interval of the
    second block reaches back to the last position of the first, so the estimates do not
    depend on the block boundary."""
    from servo_cli.replay.chain import EstimatorChain, make_estimators

    rng = np.random.default_rng(4)
    dt, n = 1e-3, 400
    d = dt * (1 + rng.uniform(-0.3, 0.3, n))
    d[0] = dt
    x = np.cumsum(rng.normal(0, 1e-3, n)) + 0.5
    u = rng.normal(0, 1.0, n)
    params = {"a": -0.2, "b": 0.05, "k": 5e-3}

    def chain(spy):
        return EstimatorChain(make_estimators(("uio",), params, dt, "velocity"), dt, model_force=spy)

    spy = _Spy()
    whole = chain(spy).run(x, u, d)["uio"]
    pos, vel = spy.calls[0]
    prev = np.r_[x[0], x[:-1]]
    np.testing.assert_allclose(pos, 0.5 * (prev + x), rtol=0, atol=1e-15)
    np.testing.assert_allclose(vel, (x - prev) / d, rtol=1e-13, atol=0)
    spy2 = _Spy()
    c = chain(spy2)
    parts = np.concatenate([c.run(x[:150], u[:150], d[:150])["uio"], c.run(x[150:], u[150:], d[150:])["uio"]])
    np.testing.assert_allclose(spy2.calls[1][1][0], (x[150] - x[149]) / d[150], rtol=1e-13)
    np.testing.assert_allclose(parts, whole, rtol=0, atol=1e-12 * np.max(np.abs(whole)))
