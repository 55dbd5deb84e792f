"""The diagnosis of a poor fit: on simulated axes whose missing force is known, it names that
force's family and no other; a clean log gets none; its false-alarm rate on residuals without
structure, measured."""
from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pytest
from scipy.signal import lfilter

from servo_cli.cli.app import main
from servo_cli.identify import diagnosis
from servo_cli.identify.filters import SignalFilters
from servo_cli.identify.identify import _Signals, identify
from servo_cli.identify.models import FrictionModel
from servo_cli.log.importers import import_arrays


def _axis_log(path, *, b, a, fc, force=None, amp=0.05, dt=1e-3, duration=12.0, resolution=1e-7, noise=0.2, seed=0,
              mass_forward=0.0, lag=0):
    """A rigid axis ``b x'' = a x' + u - fc sign(x') - force(t, x, v)`` (sign smoothed over
    0.1 mm/s; RK4, 4 steps a sample; the mass ``(1 + mass_forward) b`` moving forward) under a
    discrete PD loop (``u[n]`` from ``x[n]``, held to ``t[n+1]``, the log's convention; applied
    ``lag`` samples late) tracking 0.7 Hz + 1.9 Hz sines; logged with 0.2 V noise."""
    rng = np.random.default_rng(seed)
    n = int(duration / dt)
    t = np.arange(n) * dt
    w1, w2 = 2 * np.pi * 0.7, 2 * np.pi * 1.9
    xr = amp * (np.sin(w1 * t) + 0.5 * np.sin(w2 * t + 1.0))
    vr = amp * (w1 * np.cos(w1 * t) + 0.5 * w2 * np.cos(w2 * t + 1.0))
    kp, kd = 4e4 * b, 400 * b
    force = force or (lambda tt, xx, vv: 0.0)

    def f(tt, s, uu):
        mass = b * (1 + mass_forward * (s[1] > 0))
        return np.array([s[1], (a * s[1] + uu - fc * math.tanh(s[1] / 1e-4) - force(tt, s[0], s[1])) / mass])

    x, u = np.zeros(n), np.zeros(n)
    s, h = np.array([xr[0], vr[0]]), dt / 4
    for i in range(n):
        x[i] = round(s[0] / resolution) * resolution
        u[i] = kp * (xr[i] - x[i]) + kd * (vr[i] - ((x[i] - x[i - 1]) / dt if i else vr[0]))
        tt, ua = t[i], (u[i - lag] if i >= lag else 0.0)
        for _ in range(4):
            k1 = f(tt, s, ua)
            k2 = f(tt + h / 2, s + h / 2 * k1, ua)
            k3 = f(tt + h / 2, s + h / 2 * k2, ua)
            k4 = f(tt + h, s + h * k3, ua)
            s, tt = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), tt + h
    import_arrays(t, x, u + noise * rng.normal(size=n), path)
    return t, x, u


def _gravity(t, q, v):  # the XL330 pendulum of ../shared/real in volts: m g l R / kt = 7.08 V
    return 7.08 * math.sin(q + 0.018)


PENDULUM = dict(b=0.0964, a=-0.478, fc=0.103, amp=0.8, resolution=1.53e-3, force=_gravity)
RIGID = dict(b=0.69, a=-133.0, fc=10.0)


def _causes(r):
    return [d["cause"] for d in r.as_dict()["diagnosis"]]


def test_clean_log_has_no_diagnosis(tmp_path):
    _axis_log(tmp_path / "clean.mcap", **RIGID)
    r = identify(tmp_path / "clean.mcap")
    assert abs(r.parameters["b"] / 0.69 - 1) < 0.03
    assert _causes(r) == [] and r.warnings == []


def test_pendulum_gravity_is_a_position_force(tmp_path):
    """Gravity missing from the model: the fit is poor (b 64 % low, 77 % force error), and the
    diagnosis names the position only, not 'constant velocity?'. The same log with the gravity
    subtracted from the voltage (computed from the logged position) is fitted well and gets
    no diagnosis: the diagnosis follows the missing force, not the trajectory."""
    t, x, u = _axis_log(tmp_path / "pendulum.mcap", **PENDULUM)
    r = identify(tmp_path / "pendulum.mcap")
    d = r.as_dict()["diagnosis"]
    assert [c["cause"] for c in d] == ["position"], d
    assert d[0]["share"] > 0.5 and set(d[0]) == {"cause", "share", "p", "message"}
    assert "--position-force" in d[0]["message"]
    assert not [w for w in r.warnings if "constant velocity" in w]
    assert any(w.startswith("b is not identifiable") and "position" in w for w in r.warnings)
    # the gravity removed (from the quantised position: what a user could do with a known m g l)
    import_arrays(t, x, u + 0.2 * np.random.default_rng(0).normal(size=len(t)) - 7.08 * np.sin(x + 0.018),
                  tmp_path / "compensated.mcap")
    ok = identify(tmp_path / "compensated.mcap")
    assert _causes(ok) == []
    assert abs(ok.parameters["b"] / 0.0964 - 1) < 0.05


def test_slow_external_load_is_a_time_force(tmp_path):
    """A 15 N load at 0.08 Hz (not synchronous with the 0.7/1.9 Hz motion): time, nothing else."""
    _axis_log(tmp_path / "load.mcap", **RIGID, force=lambda tt, xx, vv: 15.0 * math.sin(2 * math.pi * 0.08 * tt))
    r = identify(tmp_path / "load.mcap")
    assert _causes(r) == ["time"], r.diagnosis
    # the command: in --json as "diagnosis", in the text as a warning
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["identify", str(tmp_path / "load.mcap"), "--json", "-q"]) == 0
    d = json.loads(out.getvalue())["diagnosis"]
    assert [c["cause"] for c in d] == ["time"] and d[0]["share"] == pytest.approx(r.diagnosis[0]["share"])
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["identify", str(tmp_path / "load.mcap"), "-q"]) == 0
    assert "warning: poor fit: the residual correlates with the time" in out.getvalue()


def test_asymmetric_friction_fitted_as_coulomb_is_the_friction_model(tmp_path):
    """A viscous slope 60 N s/m larger moving forward (and 4 N more level): the coulomb model
    absorbs the levels' difference in its offset, not the slopes': the sign of the velocity is
    named, nothing else; the asymmetric model fits it and gets no diagnosis."""
    path = tmp_path / "asym.mcap"
    _axis_log(path, **RIGID, force=lambda tt, xx, vv: 60.0 * max(vv, 0.0) + 4.0 * (vv > 0))
    r = identify(path)
    assert _causes(r) == ["velocity"], r.diagnosis
    assert "--friction asymmetric" in r.diagnosis[0]["message"]
    from servo_cli.identify.identify import IdentifyOptions

    assert _causes(identify(path, IdentifyOptions(friction="asymmetric"))) == []


def test_a_mass_per_direction_is_the_acceleration(tmp_path, monkeypatch):
    """A mass 30 % larger moving forward: the rigid fit averages it (b between the two) and is
    not poor (force error 0.6 %), so identify reports no diagnosis; forced to diagnose, the
    diagnosis names the acceleration only (acc sign(v) carries the difference)."""
    path = tmp_path / "mass.mcap"
    _axis_log(path, **RIGID, mass_forward=0.3)
    r = identify(path)
    assert 0.69 < r.parameters["b"] < 0.69 * 1.3 and _causes(r) == []
    monkeypatch.setattr(diagnosis, "is_poor", lambda *args: True)
    assert _causes(identify(path)) == ["acceleration"]


def test_false_alarm_rate_on_unstructured_residuals(monkeypatch):
    """100 regressions whose residual is AR(1) noise only (rho 0.9-0.95, 8-40 blocks, 5-15 s at
    1 kHz; the columns of identify's filters): the diagnosis names no family, and its test
    alone (no share threshold) names one in at most 4 (family-wise level 1 %: P(>= 5) = 0.3 %;
    measured over 300 realisations: 5, 1.7 %)."""
    rng = np.random.default_rng(4)
    named, tested = 0, 0
    for i in range(100):
        dt, k, duration = 1e-3, 1e-2, rng.uniform(5, 15)
        t = np.arange(int(duration / dt)) * dt
        f, A = rng.uniform(0.3, 2.0), rng.uniform(0.02, 0.1)
        xpos = A * np.sin(2 * np.pi * f * t) + 0.3 * A * np.sin(2 * np.pi * rng.uniform(0.1, 3) * t + 1.0)
        rows = SignalFilters(FrictionModel("coulomb"), k=k, dt=dt, min_speed=5e-4).push(t, xpos, np.zeros_like(t))
        sig = _Signals.concat([rows])
        rho = rng.uniform(0.9, 0.95)
        e = lfilter([1.0], [1.0, -rho], rng.normal(size=len(sig.time)) * math.sqrt(1 - rho**2))
        used = sig.used
        X = np.column_stack([sig.acc, sig.vel, rows.columns])[used]
        blocks, G = diagnosis._block_index(sig, sig.time[-1] / (8, 10, 12, 16, 20, 30, 40)[i % 7] * 1.0001)
        cols = {n: c[used] for n, c in diagnosis.family_columns(sig, k, dt).items()}
        y = X @ np.array([0.69, 133.0, 10.0, 0.3]) + e[used]
        named += bool(diagnosis.diagnose(X, y, cols, blocks, G, seed=i))
        with monkeypatch.context() as m:
            m.setattr(diagnosis, "MIN_SHARE", -1.0)
            tested += bool(diagnosis.diagnose(X, y, cols, blocks, G, seed=i))
    assert named == 0
    assert tested <= 4


def test_wild_cluster_test_against_an_exact_case():
    """One tested column, no other: block-constant regressor and response (z_b, y_b), 7 blocks.
    The wild cluster restricted bootstrap written out by hand for every one of the 2^6 sign
    patterns (y*_b = eps_b y_b, beta* = sum z y* / sum z^2, block scores z_b (y*_b - z_b beta*),
    the cluster variance G/(G-1) sum s_b^2 / (sum z^2)^2): the share of patterns whose Wald
    statistic reaches the observed one is the function's p-value."""
    G, per = 7, 5
    rng = np.random.default_rng(3)
    z = np.repeat(rng.choice([-1.0, 1.0], G), per)
    r = np.repeat(rng.normal(size=G), per)
    y = 0.3 * z + r
    D = np.column_stack([z])
    blocks = np.repeat(np.arange(G), per)
    p = diagnosis.wild_cluster_test(D, y, np.array([True]), blocks, G)
    zb, rb = z[::per], y[::per]
    obs = None
    stats = []
    for m in range(2 ** (G - 1)):
        eps = np.r_[1.0, [1.0 - 2.0 * ((m >> j) & 1) for j in range(G - 1)]]
        ys = eps * rb
        beta = np.sum(zb * ys) / np.sum(zb * zb)
        s = per * zb * (ys - zb * beta)
        V = G / (G - 1) * np.sum(s**2) / (per * np.sum(zb * zb)) ** 2
        stats.append(beta**2 / V)
        obs = stats[0] if obs is None else obs
    assert p == pytest.approx(np.mean(np.array(stats) >= obs * (1 - 1e-12)))


def test_noise_alone_names_no_cause_and_no_lack_of_excitation(tmp_path):
    """The clean axis with 20 V of white noise on the voltage: b's interval is wide (the fit is
    poor), the diagnosis finds nothing, and the warning blames neither a force nor the
    excitation (the regression is well conditioned), unlike the constant-speed log of
    test_identify_uncertainty.py, which keeps 'constant velocity?'."""
    _axis_log(tmp_path / "noisy.mcap", **RIGID, noise=20.0, seed=1)
    r = identify(tmp_path / "noisy.mcap")
    assert _causes(r) == []
    b = [w for w in r.warnings if w.startswith("b is not identifiable")]
    assert len(b) == 1 and "constant velocity" not in b[0] and "the residual masks it" in b[0]
