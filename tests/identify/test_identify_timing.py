"""identify on irregular clocks: the filters discretised per interval (against scipy's exact
discretisation of each interval), the replay's timing rule, and the parameters of jittered logs
of an independently integrated axis (tests/identify/exact_axis.py); the first-order hold's
curvature correction on noise-free logs."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from servo_cli import _core
from servo_cli.identify.filters import SignalFilters
from servo_cli.identify.identify import IdentifyOptions, identify
from servo_cli.identify.models import FrictionModel

import exact_axis as ea

K, DT = 4e-3, 1e-3
A_CHAIN = np.array([[-1 / K, 0.0], [1 / K, -1 / K]])
B_CHAIN = np.array([1 / K, 0.0])


def _states(h, values, method, a_mat=A_CHAIN, b_vec=B_CHAIN, x0=0.0):
    """States of y' = A y + B w over intervals h (each discretised by scipy on its own): w linear
    between samples ('foh', from x0 at rest) or held over the interval ending at each sample
    ('zoh')."""
    eye, zero = np.eye(2), np.zeros((2, 1))
    y = np.full(2, x0) if method == "foh" else np.zeros(2)
    prev = x0
    out = np.empty((len(h), 2))
    for i, hi in enumerate(h):
        ad, bd, _, dd, _ = signal.cont2discrete((a_mat, b_vec[:, None], eye, zero), hi, method=method)
        if method == "foh":  # scipy's foh state: y_{k+1} = Ad (y_k - D w_k) + Bd w_k + D w_{k+1}
            y = ad @ (y - dd[:, 0] * prev) + bd[:, 0] * prev + dd[:, 0] * values[i]
        else:
            y = ad @ y + bd[:, 0] * values[i]
        prev = values[i]
        out[i] = y
    return out


@pytest.fixture(scope="module")
def jittered():
    rng = np.random.default_rng(3)
    n = 600
    h = DT * (1 + 0.3 * rng.uniform(-1, 1, n))
    h[0] = DT
    t = np.cumsum(h)
    x = 0.01 * np.sin(2 * np.pi * 3 * t) + 0.002 * np.sin(2 * np.pi * 41 * t)
    u = rng.normal(size=n)
    return h, t, x, u


def test_chains_per_interval_equal_scipy_per_interval(jittered):
    """IdentificationChains.front with the intervals: the voltage chain is scipy's ZOH of each
    interval, the position chain its FOH, plus the curvature correction (its own ZOH chain fed
    with (h^2/12) x'', x'' from the velocity estimate's chain); the velocity estimate the FOH
    chain with k_v = dt."""
    h, t, x, u = jittered
    chains = _core.IdentificationChains(K, DT, 1)
    chains.reset_position(float(x[0]))
    acc, vel, uf, vest = chains.front(x, u, h)
    y = _states(h, x, "foh", x0=float(x[0]))
    acc_foh = (x - 2 * y[:, 0] + y[:, 1]) / K ** 2
    av = np.array([[-1 / DT, 0.0], [1 / DT, -1 / DT]])
    yv = _states(h, x, "foh", a_mat=av, b_vec=np.array([1 / DT, 0.0]), x0=float(x[0]))
    c = _states(h, h * h / 12 * (x - 2 * yv[:, 0] + yv[:, 1]) / DT ** 2, "zoh")
    scale = np.max(np.abs(acc_foh))
    np.testing.assert_allclose(acc, acc_foh + (2 * c[:, 0] - c[:, 1]) / K ** 2, rtol=0, atol=1e-9 * scale)
    np.testing.assert_allclose(vel, (y[:, 0] - y[:, 1]) / K - (c[:, 0] - c[:, 1]) / K, rtol=0,
                               atol=1e-9 * np.max(np.abs(vel)))
    np.testing.assert_allclose(uf, _states(h, u, "zoh")[:, 1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(vest, (yv[:, 0] - yv[:, 1]) / DT, rtol=0, atol=1e-9 * np.max(np.abs(vest)))
    # the fixed-dt coefficients on the same samples are clearly wrong (the test can fail)
    fixed = _core.IdentificationChains(K, DT, 1)
    fixed.reset_position(float(x[0]))
    assert np.max(np.abs(fixed.front(x, u, None)[0] - acc)) > 0.05 * scale


def test_column_chains_per_interval_equal_scipy(jittered):
    """back(): the columns' chains held over each interval (ZOH), the low-speed weight linear
    (FOH), each interval discretised on its own."""
    h, t, x, u = jittered
    chains = _core.IdentificationChains(K, DT, 2)
    g = np.column_stack([np.sign(np.sin(7 * t)), np.cos(3 * t)])
    v = 0.02 * np.sin(5 * t)
    chains.reset_columns(np.zeros(2), 0.0)
    cols, w = chains.back(g, v, 0.01, h)
    for j in range(2):
        np.testing.assert_allclose(cols[:, j], _states(h, g[:, j], "zoh")[:, 1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(w, _states(h, (np.abs(v) < 0.01).astype(float), "foh")[:, 1], rtol=0, atol=1e-12)


def test_intervals_are_checked():
    chains = _core.IdentificationChains(K, DT, 1)
    with pytest.raises(ValueError, match="intervals must be"):
        chains.front(np.zeros(3), np.zeros(3), np.array([DT, 2.01 * DT, DT]))  # beyond 2 k_v (k_v = dt)
    with pytest.raises(ValueError, match="one per sample"):
        chains.front(np.zeros(3), np.zeros(3), np.array([DT, DT]))
    chains.front(np.zeros(3), np.zeros(3), np.array([DT, 2.0 * DT, DT]))  # at the limit: accepted


def test_signal_filters_take_the_replays_rule():
    """Regular within 0.1 %: the fixed-dt path (bit for bit the same rows as with no jitter at
    all); beyond: per interval, counted per sample."""
    n = 3000
    t = np.arange(n) * DT
    x = 0.01 * np.sin(2 * np.pi * 2 * t)
    u = np.sin(2 * np.pi * 5 * t)

    def rows(times):
        f = SignalFilters(FrictionModel("coulomb"), k=K, dt=DT, min_speed=1e-3)
        return f, f.push(times, x, u)

    f0, r0 = rows(t)
    tiny = t + DT * 4e-4 * np.sin(np.arange(n))  # intervals within 0.1 % of dt
    f1, r1 = rows(tiny)
    # counted per interval: the first sample has none
    assert f0.path_samples == {"fixed-dt": n - 1, "per-interval": 0} and f1.path_samples["per-interval"] == 0
    np.testing.assert_array_equal(r0.acc, r1.acc)
    jittered = t + DT * 2e-3 * np.sin(np.arange(n))
    f2, _ = rows(jittered)
    d = np.diff(jittered)
    off = int(np.count_nonzero(np.abs(d / DT - 1) > 1e-3))  # the first sample's interval counts as dt
    assert 0 < off < n - 1  # some within 0.1 %, some beyond: counted sample by sample
    assert f2.path_samples == {"fixed-dt": n - 1 - off, "per-interval": off}


def _rel(a, b):
    return abs(a / b - 1)


@pytest.mark.parametrize("jitter", [0.05, 0.3])
def test_jittered_logs_identify_b_within_one_percent(tmp_path, jitter):
    """The issue's target: b within 1 % on logs with up to +-30 % jitter (here 1 kHz, an axis
    integrated in closed form, with a Coulomb level small enough that the reversals, resolved
    by one sample at 1 kHz, bias b by less than that on a regular clock). The intervals'
    coverage is test_identify_intervals.py's."""
    axis = ea.Axis(fc=1.0)
    path = tmp_path / "jitter.mcap"
    for seed in (1, 2):
        ea.write(path, ea.simulate(axis, dt=1e-3, duration=6.0, jitter=jitter, seed=seed))
        r = identify(path, IdentifyOptions())
        assert r.timing["path"] in ("per-interval", "mixed")  # mixed: the odd interval within 0.1 % of dt
        assert r.timing["per_interval_samples"] > 0.95 * (r.timing["per_interval_samples"] + r.timing["fixed_dt_samples"])
        truth = ea.truth(axis)
        assert _rel(r.parameters["b"], truth["b"]) < 0.01
        assert _rel(r.parameters["a"], truth["a"]) < 0.01
        assert _rel(r.parameters["friction_coulomb"], truth["friction_coulomb"]) < 0.02


def test_noise_free_log_b_exact_with_the_curvature_correction(tmp_path):
    """A frictionless, noise-free 1 kHz log at k = 10 dt: without the correction b is
    (dt/k)^2/12 = +0.083 % high; with it within 0.01 %."""
    axis = ea.Axis(fc=0.0, offset=0.0)
    path = tmp_path / "clean.mcap"
    ea.write(path, ea.simulate(axis, dt=1e-3, duration=6.0, seed=4))
    r = identify(path, IdentifyOptions(k=1e-2))
    assert _rel(r.parameters["b"], axis.b) < 1e-4
    assert _rel(r.parameters["a"], axis.a) < 1e-3


def test_regular_log_reports_the_fixed_path(tmp_path):
    path = tmp_path / "regular.mcap"
    ea.write(path, ea.simulate(ea.Axis(), dt=1e-3, duration=6.0, seed=5), sample_time=1e-3)
    r = identify(path, IdentifyOptions())
    assert r.timing["path"] == "fixed-dt" and r.timing["dt_source"] == "metadata"
    assert r.as_dict()["timing"]["per_interval_samples"] == 0
