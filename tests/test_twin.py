"""The digital twin (servo_cli.twin, axis_twin.hpp) against an independent simulation of the
same model: scipy's solve_ivp with events on the velocity's zero crossings and an explicit stick
phase (the hybrid model written again here, from docs/twin.md), open and closed loop; the stick
model against a closed form; the metrics against a hand computation; the CLI's JSON and errors.
"""
from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

from servo_cli import _core
from servo_cli.common.errors import ServoCliError
from servo_cli.log.importers import import_arrays
from servo_cli.twin import fit_percent, relative_error, rmse
from servo_cli.twin.twin import read_recording, run_twin, twin_of_model
from servo_cli.common.model_file import read_model

solve_ivp = pytest.importorskip("scipy.integrate").solve_ivp


# ------------------------------------------------------------------ the independent simulation

class Hybrid:
    """b v' = a v + u - F_f(v) - F_p(x), F_f per direction s: s (Fc_s + D exp(-(v/vs)^2)) + B_s v
    + offset; stuck (v = 0) while -(Fc- + D) <= u - F_p(x) - offset <= Fc+ + D."""

    def __init__(self, a, b, fcp, fcn, d=0.0, vs=1.0, bp=0.0, bn=0.0, offset=0.0, ripple=None):
        self.a, self.b, self.fcp, self.fcn, self.d, self.vs = a, b, fcp, fcn, d, vs
        self.bp, self.bn, self.offset, self.ripple = bp, bn, offset, ripple

    def fp(self, x):
        if self.ripple is None:
            return 0.0
        amp, period, phase = self.ripple
        return amp * math.sin(2 * math.pi * x / period + phase)

    def rhs(self, s):
        def f(t, y, u):
            x, v = y
            level = (self.fcp if s > 0 else self.fcn) + self.d * math.exp(-(v / self.vs) ** 2)
            ff = s * level + (self.bp if s > 0 else self.bn) * v + self.offset
            return [v, (self.a * v + u - ff - self.fp(x)) / self.b]
        return f

    def interval(self, y, u, dt):
        t = 0.0
        y = list(y)
        for _ in range(10):
            s = 1 if y[1] > 0 else -1 if y[1] < 0 else 0
            if s == 0:
                net = u - self.fp(y[0]) - self.offset
                if net > self.fcp + self.d:
                    s = 1
                elif net < -(self.fcn + self.d):
                    s = -1
                else:
                    return [y[0], 0.0]
            event = lambda t, y, u: y[1]  # noqa: E731
            event.terminal = True
            event.direction = -s
            sol = solve_ivp(self.rhs(s), (t, dt), y, args=(u,), events=event, rtol=1e-11, atol=1e-13,
                            method="DOP853")
            if sol.status == 1:
                t = float(sol.t_events[0][0])
                y = [float(sol.y_events[0][0][0]), 0.0]
                if dt - t < 1e-15:
                    return y
                continue
            return [float(sol.y[0, -1]), float(sol.y[1, -1])]
        return y

    def open_loop(self, x0, v0, u, dt):
        xs, vs = [x0], [v0]
        y = [x0, v0]
        for i in range(len(dt)):
            y = self.interval(y, u[i], dt[i])
            xs.append(y[0]), vs.append(y[1])
        return np.array(xs), np.array(vs)

    def pp_loop(self, x0, v0, r, dt, kp, kv, gain, injection=None):
        y = [x0, v0]
        xs, volts = [], []
        for i in range(len(r)):
            xs.append(y[0])
            volts.append(kv * (kp * (r[i] - y[0]) - y[1]) + (0.0 if injection is None else injection[i]))
            if i < len(dt):
                y = self.interval(y, gain * volts[-1], dt[i])
        return np.array(xs), np.array(volts)

    def twin(self, substeps=8):
        kw = {}
        if self.ripple is not None:
            amp, period, phase = self.ripple
            kw = {"periods": [period], "n": [[1]], "amplitude": [[amp]], "phase": [[phase]]}
        return _core.AxisTwin(a=self.a, b=self.b, coulomb_positive=self.fcp, coulomb_negative=self.fcn,
                              static_excess=self.d, stribeck_velocity=self.vs, viscous_positive=self.bp,
                              viscous_negative=self.bn, offset=self.offset, substeps=substeps, **kw)


def _jittered_intervals(n, dt=1e-3, seed=3):
    rng = np.random.default_rng(seed)
    return dt * (1 + 0.2 * rng.uniform(-1, 1, n))


MODELS = {
    "coulomb+offset+position force": Hybrid(-20.0, 2.0, 8.0, 8.0, offset=-1.5, ripple=(3.0, 0.05, 0.4)),
    "asymmetric": Hybrid(-20.0, 2.0, 6.0, 10.0, bp=5.0, bn=-4.0),
    "stribeck": Hybrid(-20.0, 2.0, 6.0, 6.0, d=4.0, vs=0.02, offset=0.5),
}


@pytest.mark.parametrize("name", list(MODELS))
def test_open_loop_matches_solve_ivp_with_stick_and_reversals(name):
    """An input that sweeps through the breakaway levels: the axis sticks, slips, reverses; the
    C++ twin follows the independent hybrid integration (per-interval dt, jittered)."""
    m = MODELS[name]
    n = 400
    dt = _jittered_intervals(n - 1)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    u = 14.0 * np.sin(2 * math.pi * 2.5 * t) + 2.0
    x_ref, v_ref = m.open_loop(0.01, 0.0, u, dt)
    x, v = m.twin().simulate_open(0.01, 0.0, u, dt)
    span = np.ptp(x_ref)
    assert span > 0.01  # it moves
    assert np.sum(v_ref == 0.0) > 10  # and sticks (the premise)
    np.testing.assert_allclose(x, x_ref, atol=1e-8 * span + 1e-12)
    np.testing.assert_allclose(v, v_ref, atol=1e-6 * np.max(np.abs(v_ref)))
    # the stuck samples are exactly stuck in both (no chattering around 0)
    assert np.array_equal(v == 0.0, v_ref == 0.0)


def test_closed_loop_pp_matches_solve_ivp():
    """The P-P loop voltage = kv (kp (r - x) - x') at each sample, gain * voltage held."""
    m = MODELS["coulomb+offset+position force"]
    n = 500
    dt = _jittered_intervals(n - 1, seed=5)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    r = 0.02 * np.sin(2 * math.pi * 1.0 * t) + 0.01 * (t > 0.2)
    kp, kv, gain = 100.0, 50.0, 2.0
    x_ref, volt_ref = m.pp_loop(0.0, 0.0, r, dt, kp, kv, gain)
    x, v, volt = m.twin().simulate_pp(0.0, 0.0, r, dt, kp, kv, gain)
    np.testing.assert_allclose(x, x_ref, atol=1e-8 * np.ptp(x_ref))
    np.testing.assert_allclose(volt, volt_ref, atol=1e-6 * np.max(np.abs(volt_ref)))
    assert fit_percent(r, x) > 50  # the loop tracks (the premise)


def test_closed_loop_pp_with_an_injected_voltage_matches_solve_ivp():
    """voltage = kv (kp (r - x) - x') + j: a pulse train j added to the loop's output (as the
    EMPS PULSES recording does); against the same loop without it, to show it matters."""
    m = MODELS["asymmetric"]
    n = 500
    dt = _jittered_intervals(n - 1, seed=9)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    r = 0.02 * np.sin(2 * math.pi * 1.0 * t)
    j = np.where((t % 0.1) < 0.05, 0.8, 0.0)
    kp, kv, gain = 100.0, 50.0, 2.0
    x_ref, volt_ref = m.pp_loop(0.0, 0.0, r, dt, kp, kv, gain, injection=j)
    x, v, volt = m.twin().simulate_pp(0.0, 0.0, r, dt, kp, kv, gain, j)
    np.testing.assert_allclose(x, x_ref, atol=1e-8 * np.ptp(x_ref))
    np.testing.assert_allclose(volt, volt_ref, atol=1e-6 * np.max(np.abs(volt_ref)))
    _, _, plain = m.twin().simulate_pp(0.0, 0.0, r, dt, kp, kv, gain)
    assert np.max(np.abs(plain - volt_ref)) > 0.3
    with pytest.raises(ValueError, match="injection"):
        m.twin().simulate_pp(0.0, 0.0, r, dt, kp, kv, gain, j[:-1])


def test_twin_adds_the_logs_loop_injection(tmp_path):
    """import_arrays(injection=...) writes /loop_injection; the closed-loop twin adds it to the
    loop's output and reproduces the log (the independent hybrid integration)."""
    m = MODELS["coulomb+offset+position force"]
    n = 600
    t = np.arange(n) * 1e-3
    r = 0.02 * np.sin(2 * math.pi * 1.0 * t)
    j = np.where((t % 0.2) < 0.1, 1.5, 0.0)
    kp, kv, gain = 100.0, 50.0, 2.0
    x, volt = m.pp_loop(0.0, 0.0, r, np.diff(t), kp, kv, gain, injection=j)
    log = tmp_path / "injected.mcap"
    import_arrays(t, x, volt, log, voltage_gain=gain, reference=r, loop={"kp": kp, "kv": kv}, injection=j)
    rec = read_recording(os.fspath(log))
    np.testing.assert_array_equal(rec.injection, j)
    model = tmp_path / "model.toml"
    model.write_text(MODEL_TOML.format(omega=2 * math.pi / 0.05))
    res = run_twin(rec, read_model(model), "model", "closed")
    assert res.fit_percent > 99.9 and res.force_relative_error < 1e-2
    import dataclasses
    blind = run_twin(dataclasses.replace(rec, injection=None), read_model(model), "model", "closed")
    assert blind.force_relative_error > 10 * res.force_relative_error
    with pytest.raises(ServoCliError, match="needs the loop"):
        import_arrays(t, x, volt, tmp_path / "never.mcap", injection=j)


def test_stop_under_coulomb_friction_is_exact_and_stays_stopped():
    """a = 0, u = 0, Coulomb Fc: from v0 the axis decelerates at Fc/b and stops at t* = b v0/Fc,
    x* = x0 + v0 t*/2 (closed form; RK4 is exact on this quadratic), then stays at rest with
    v = 0 exactly, instead of chattering around 0 as an integration of sign(v) would."""
    b, fc, v0 = 2.0, 8.0, 0.3
    twin = _core.AxisTwin(a=0.0, b=b, coulomb_positive=fc, coulomb_negative=fc, substeps=1)
    n = 200
    dt = np.full(n - 1, 1e-3)
    x, v = twin.simulate_open(0.0, v0, np.zeros(n), dt)
    t_stop = b * v0 / fc  # 75 ms
    x_stop = v0 * t_stop / 2
    assert x[-1] == pytest.approx(x_stop, rel=1e-12)
    assert np.all(v[80:] == 0.0) and np.all(x[80:] == x[-1])
    assert np.all(v[:75] > 0)


def test_stop_time_matches_solve_ivp_events_with_viscous_damping():
    """With viscous damping the stop is where v(t) = 0 of the exponential decay: the twin's
    position at rest against solve_ivp's event location, and the velocity never changes sign."""
    m = Hybrid(-30.0, 2.0, 5.0, 5.0, offset=0.7)
    n = 120
    dt = np.full(n - 1, 1e-3)
    x, v = m.twin(substeps=2).simulate_open(0.0, -0.4, np.zeros(n), dt)
    event = lambda t, y, u: y[1]  # noqa: E731
    event.terminal = True
    sol = solve_ivp(m.rhs(-1), (0, 1), [0.0, -0.4], args=(0.0,), events=event, rtol=1e-12, atol=1e-14)
    x_stop = float(sol.y_events[0][0][0])
    assert x[-1] == pytest.approx(x_stop, rel=1e-9)
    assert np.all(v <= 0) and v[-1] == 0.0
    # at rest, |u_net| = |0 - offset| = 0.7 <= Fc: stays


def test_force_matches_the_model_file_friction():
    """AxisTwin.force is servo_cli.common.model_force's F_model (a second implementation)."""
    from servo_cli.common.model_force import friction_force

    v = np.linspace(-0.2, 0.2, 41)
    x = np.linspace(0, 0.1, 41)
    p = {"a": -20.0, "friction_coulomb": 6.0, "friction_static": 10.0, "stribeck_velocity": 0.02, "offset": 0.5}
    expected = friction_force("stribeck", p, v)
    twin = MODELS["stribeck"].twin()
    np.testing.assert_allclose(twin.force(x, v), expected, rtol=1e-13, atol=1e-13)


# ------------------------------------------------------------------ metrics

def test_metrics_by_hand():
    y = np.array([1.0, 2.0, 3.0, 4.0])
    ys = np.array([1.0, 2.0, 3.0, 5.0])
    # ||y - ys|| = 1, ||y - mean|| = sqrt(1.5^2 + 0.5^2 + 0.5^2 + 1.5^2) = sqrt(5)
    assert fit_percent(y, ys) == pytest.approx(100 * (1 - 1 / math.sqrt(5)), rel=1e-14)
    assert rmse(y, ys) == pytest.approx(0.5, rel=1e-14)
    assert relative_error(y, ys) == pytest.approx(1 / math.sqrt(30), rel=1e-14)


# ------------------------------------------------------------------ the pipeline and the CLI

MODEL_TOML = """[plant]
a = -20.0
b = 2.0
friction_coulomb = 8.0
ripple_amplitude = 3.0
ripple_omega = {omega!r}
ripple_phase = 0.4

[identification]
friction = "coulomb"
offset = -1.5
"""


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """A log of the hybrid model under the P-P loop (reference, gains) and one without."""
    d = tmp_path_factory.mktemp("twin")
    m = MODELS["coulomb+offset+position force"]
    n = 600
    dt = np.full(n - 1, 1e-3)
    t = np.arange(n) * 1e-3
    r = 0.02 * np.sin(2 * math.pi * 1.0 * t) + 0.01 * (t > 0.2)
    kp, kv, gain = 100.0, 50.0, 2.0
    x, volt = m.pp_loop(0.0, 0.0, r, dt, kp, kv, gain)
    model = d / "model.toml"
    model.write_text(MODEL_TOML.format(omega=2 * math.pi / 0.05))
    closed = d / "closed.mcap"
    import_arrays(t, x, volt, closed, voltage_gain=gain, reference=r, loop={"kp": kp, "kv": kv})
    plain = d / "plain.mcap"
    import_arrays(t, x, volt, plain, voltage_gain=gain)
    return {"closed": closed, "plain": plain, "model": model, "x": x, "volt": volt, "gain": gain, "dir": d}


def test_run_twin_closed_loop_reproduces_the_log(logs):
    rec = read_recording(os.fspath(logs["closed"]))
    res = run_twin(rec, read_model(logs["model"]), "model", "closed")
    # the log starts at rest; the twin's initial velocity is estimated from the first positions
    assert res.fit_percent > 99.9
    assert res.force_relative_error < 1e-2
    np.testing.assert_allclose(res.force, logs["gain"] * logs["volt"], atol=0.05 * np.max(np.abs(res.force)))


def test_run_twin_open_loop_reproduces_the_log(logs):
    rec = read_recording(os.fspath(logs["plain"]))
    res = run_twin(rec, read_model(logs["model"]), "model", "open")
    assert res.fit_percent > 99.9
    np.testing.assert_allclose(res.position, logs["x"], atol=1e-4 * np.ptp(logs["x"]))


def test_cli_json_and_overlay(logs, capsys):
    from servo_cli import cli
    from servo_cli.log.reader import LogReader

    out = logs["dir"] / "overlay.mcap"
    assert cli.main(["twin", os.fspath(logs["closed"]), "--model", os.fspath(logs["model"]), "--loop", "closed",
                     "--json", "-o", os.fspath(out), "--force"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["loop"] == "closed"
    assert set(doc["position"]) >= {"fit_percent", "rmse"} and set(doc["force"]) >= {"relative_error"}
    assert doc["position"]["unit"] == "m" and doc["force"]["unit"] == "N"
    with LogReader(out) as r:
        assert {"/drive", "/reference", "/twin"} <= set(r.topics)
        tw = r.read_all(["/twin"])["/twin"]
        drive = r.read_all(["/drive"])["/drive"]
    np.testing.assert_array_equal(tw["log_time"], drive["log_time"])
    assert 100 * (1 - np.linalg.norm(drive["position"] - tw["position"]) /
                  np.linalg.norm(drive["position"] - drive["position"].mean())) == pytest.approx(
        doc["position"]["fit_percent"], rel=1e-12)


def test_cli_errors(logs, capsys):
    from servo_cli import cli

    assert cli.main(["twin", os.fspath(logs["plain"]), "--model", os.fspath(logs["model"]), "--loop", "closed"]) == 1
    err = capsys.readouterr().err
    assert "no reference topic" in err and len(err.strip().splitlines()) == 1
    # a reference but no gains
    t = np.arange(10) * 1e-3
    nogain = logs["dir"] / "nogain.mcap"
    import_arrays(t, np.zeros(10), np.zeros(10), nogain, reference=np.zeros(10))
    assert cli.main(["twin", os.fspath(nogain), "--model", os.fspath(logs["model"]), "--loop", "closed"]) == 1
    assert "no loop gains" in capsys.readouterr().err
    bad = logs["dir"] / "bad.toml"
    bad.write_text('[plant]\na = -1.0\nb = 1.0\nfriction_coulomb = -3.0\n[identification]\nfriction = "coulomb"\n')
    out = logs["dir"] / "never.mcap"
    assert cli.main(["twin", os.fspath(logs["plain"]), "--model", os.fspath(bad), "-o", os.fspath(out)]) == 1
    err = capsys.readouterr().err
    assert "bad.toml" in err and "coulomb" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_twin_refuses_a_bad_kernel_input():
    twin = MODELS["asymmetric"].twin()
    with pytest.raises(ValueError, match="interval 1"):
        twin.simulate_open(0.0, 0.0, np.zeros(3), np.array([1e-3, 0.0]))
    with pytest.raises(ValueError, match="b"):
        _core.AxisTwin(a=0.0, b=0.0)
    with pytest.raises(ServoCliError, match="stribeck_velocity"):
        twin_of_model({"plant": {"a": 0.0, "b": 1.0, "friction_coulomb": 1.0, "friction_static": 2.0},
                       "identification": {"friction": "stribeck"}}, "m.toml")


# ------------------------------------------------------------------ output-error refinement

TRUE = {"b": 2.0, "a": -20.0, "friction_coulomb": 8.0, "offset": -1.5}


def _perturbed(path):
    model = read_model(path)
    model["plant"].update(b=2.3, a=-17.0, friction_coulomb=7.0, friction_static=7.0)
    model["identification"]["offset"] = -1.0
    return model


@pytest.mark.parametrize("which, method", [("closed", "closed-loop output error"),
                                           ("plain", "open-loop multiple shooting")])
def test_refinement_recovers_the_parameters_of_a_simulated_log(logs, which, method):
    """The log simulated by the independent hybrid integration (scipy) under the P-P loop; from a
    start 10-30 % off, the refinement lands on the true b, a, Fc, offset (the closed-loop output
    error with the log's reference; multiple shooting on the same log without one), and the
    intervals from the Jacobian cover them."""
    from servo_cli.twin.refine import refine_output_error

    rec = read_recording(os.fspath(logs[which]))
    r = refine_output_error(rec, _perturbed(logs["model"]), "model", horizon=0.2)
    assert r.method.startswith(method)
    got = dict(zip(r.names, r.values))
    err = dict(zip(r.names, r.stderr))
    for name, true in TRUE.items():
        assert got[name] == pytest.approx(true, rel=2e-3, abs=2e-3), name
        assert abs(got[name] - true) <= 1.96 * err[name] + 1e-3 * abs(true), name
    assert r.cost < 1e-2 * r.cost_start


def test_cli_identify_refine_writes_the_refined_model(logs, tmp_path, capsys):
    from servo_cli import cli

    # identify needs >= 2 s of motion: a longer log of the same loop (here the plumbing is under test)
    n = 3000
    t = np.arange(n) * 1e-3
    r = 0.02 * np.sin(2 * math.pi * 1.0 * t) + 0.01 * (t > 0.2)
    x, _, volt = MODELS["coulomb+offset+position force"].twin().simulate_pp(0.0, 0.0, r, np.full(n - 1, 1e-3),
                                                                             100.0, 50.0, 2.0)
    log = tmp_path / "long.mcap"
    import_arrays(t, x, volt, log, voltage_gain=2.0, reference=r, loop={"kp": 100.0, "kv": 50.0})
    out = tmp_path / "refined.toml"
    code = cli.main(["identify", os.fspath(log), "--friction", "coulomb", "--refine", "output-error",
                     "-o", os.fspath(out), "--json", "-q"])
    doc = json.loads(capsys.readouterr().out)
    assert code == 0
    assert doc["refine"]["method"] == "closed-loop output error"
    model = read_model(out)
    assert model["identification"]["refine"] == "closed-loop output error"
    assert model["plant"]["b"] == pytest.approx(doc["refine"]["parameters"]["b"], rel=1e-12)
    assert set(model["identification"]["refine_interval95"]) == {"b", "a", "friction_coulomb", "offset"}


def test_closed_loop_tracking_controller_22_matches_solve_ivp():
    """The paper's controller (22): e = x - xd, p = e' + k2 e, u = -k1 p + F_hat - a x' -
    b (k2 e' - xd''), saturated, held; F_hat given per sample (a simulate log's recorded one)."""
    m = MODELS["coulomb+offset+position force"]
    n = 400
    dt = _jittered_intervals(n - 1, seed=7)
    t = np.concatenate([[0.0], np.cumsum(dt)])
    w = 2 * math.pi * 2.0
    xd, vd, ad = 0.02 * np.sin(w * t), 0.02 * w * np.cos(w * t), -0.02 * w * w * np.sin(w * t)
    fhat = 8.0 * np.tanh(vd / 0.01) - 1.5
    a_c, b_c, k1, k2, limit = -20.0, 2.0, 40.0, 60.0, 40.0

    y = [0.0, 0.0]
    x_ref, u_ref = [], []
    for i in range(n):
        e, de = y[0] - xd[i], y[1] - vd[i]
        u = -k1 * (de + k2 * e) + fhat[i] - a_c * y[1] - b_c * (k2 * de - ad[i])
        u = min(max(u, -limit), limit)
        x_ref.append(y[0]), u_ref.append(u)
        if i < n - 1:
            y = m.interval(y, u, dt[i])
    x, v, volt = m.twin().simulate_tracking(0.0, 0.0, xd, vd, ad, fhat, dt, a_c, b_c, k1, k2, limit, 1.0)
    np.testing.assert_allclose(x, x_ref, atol=1e-8 * np.ptp(x_ref))
    np.testing.assert_allclose(volt, u_ref, atol=1e-6 * limit)
    assert np.any(np.abs(volt) == limit)  # the saturation is exercised
    assert fit_percent(xd, x) > 90


def test_twin_closed_loop_on_a_simulate_log(tmp_path):
    """A servo-cli simulate log (logs/drive-10khz.mcap): --loop closed runs controller (22) with the
    scenario's gains, limit and the recorded compensation. With the scenario's plant as the model
    and the recorded F_hat less the load the model does not have (the log's /truth/force:load),
    the twin retraces the recorded position: (22) and the plant as the simulation ran them."""
    import dataclasses
    from pathlib import Path

    from servo_cli.log.reader import LogReader

    log = Path(__file__).resolve().parents[1] / "logs" / "drive-10khz.mcap"
    model = tmp_path / "plant.toml"
    model.write_text("[plant]\na = -123.0\nb = 0.69\nfriction_coulomb = 10.0\nfriction_static = 20.0\n"
                     "stribeck_velocity = 0.1\nfriction_viscous = 10.0\nripple_amplitude = 5.0\n"
                     "ripple_omega = 314.0\nripple_phase = 0.15707963267948966\n")
    rec = read_recording(os.fspath(log))
    assert rec.loop["controller"] == "tracking-22" and rec.loop["k1"] == 2.0 and rec.loop["k2"] == 500.0
    with LogReader(log) as reader:
        load = reader.read_all(["/truth/force"])["/truth/force"]["load"]
    loop = dict(rec.loop, compensation=rec.loop["compensation"] - load)
    res = run_twin(dataclasses.replace(rec, loop=loop), read_model(model), "plant.toml", "closed")
    assert res.fit_percent > 99.9
    # as recorded, F_hat holds the load too, which the twin's plant lacks: a worse fit
    assert run_twin(rec, read_model(model), "plant.toml", "closed").fit_percent < res.fit_percent - 5


def test_cluster_robust_errors_match_the_spread_of_estimates_with_correlated_residuals():
    """Monte Carlo, independent of the refinement: a straight-line fit whose noise is an AR(1)
    process (rho 0.95) within clusters of 50 samples and independent between them. Over 400
    draws the sandwich standard error matches the estimates' spread within 15 %; the textbook
    (J^T J)^-1 s^2 is several times too small (the failure the refinement's intervals avoid)."""
    from servo_cli.twin.refine import cluster_robust_stderr

    rng = np.random.default_rng(11)
    size, count, rho = 50, 40, 0.95
    x = np.linspace(-1, 1, size * count)
    jac = np.column_stack([np.ones_like(x), x])
    clusters = [(i * size, (i + 1) * size) for i in range(count)]
    estimates, robust, textbook = [], [], []
    for _ in range(400):
        e = np.empty_like(x)
        for s, stop in clusters:
            w = rng.standard_normal(size)
            e[s] = w[0]
            for i in range(s + 1, stop):
                e[i] = rho * e[i - 1] + np.sqrt(1 - rho ** 2) * w[i - s]
        y = 1.0 + 2.0 * x + e
        beta, *_ = np.linalg.lstsq(jac, y, rcond=None)
        res = y - jac @ beta
        estimates.append(beta)
        robust.append(cluster_robust_stderr(jac, res, clusters))
        textbook.append(np.sqrt(np.diag(np.linalg.inv(jac.T @ jac)) * (res @ res) / (res.size - 2)))
    spread = np.std(estimates, axis=0)
    np.testing.assert_allclose(np.mean(robust, axis=0), spread, rtol=0.15)
    assert np.all(np.mean(textbook, axis=0) < 0.4 * spread)


@pytest.mark.parametrize("direction", [1, -1])
def test_breakaway_at_the_static_level_of_each_direction(direction):
    """From standstill the axis slips only when the net force u - F_p(x) - offset passes the
    static level of its direction, F_c+ + Delta forward and F_c- + Delta backward (different
    here): 0.5 % below it stays stuck exactly; 0.5 % above it moves, in that direction, with the
    acceleration of the hybrid model's first instant."""
    m = Hybrid(-20.0, 2.0, 6.0, 10.0, d=1.5, vs=0.02, offset=0.7)
    level = (m.fcp if direction > 0 else m.fcn) + m.d
    twin = m.twin()
    dt = np.full(20, 1e-3)
    for factor, moves in ((0.995, False), (1.005, True)):
        u = np.full(21, m.offset + direction * factor * level)
        x, v = twin.simulate_open(0.0, 0.0, u, dt)
        x_ref, v_ref = m.open_loop(0.0, 0.0, u, dt)
        if not moves:
            assert np.all(v == 0.0) and np.all(x == 0.0)
        else:
            assert np.all(direction * v[1:] > 0)
            np.testing.assert_allclose(x, x_ref, atol=1e-9 * np.max(np.abs(x_ref)))
