"""The residual-periodicity check (``ripple.periodicity_warning``): its false-alarm rate on
residuals without ripple, measured on many realisations, its power on a ripple, and the
speed-agreement rule that rejects the deterministic residual of the reversals.

The synthetic realisations are regressions in memory: a trajectory through the identification
filters (:class:`SignalFilters`), the filtered input made exactly ``X theta + e`` with ``e`` an
AR(1) residual (no model error: the null of the check), so the check sees what identify gives it.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.signal import lfilter

from servo_cli.identify import ripple
from servo_cli.identify.filters import SignalFilters, filter_columns
from servo_cli.identify.identify import IdentifyOptions, _Signals, _sums_from_signals, identify
from servo_cli.identify.models import FrictionModel
from servo_cli.identify.regression import solve
from servo_cli.log.importers import import_arrays
from servo_cli.sim.scenario import Scenario
from servo_cli.sim.simulation import simulate

THETA = np.array([0.69, 133.0, 10.0, 0.3])  # b, -a, Fc, offset


def _regression(rng, duration, ripple_amplitude=0.0, omega=314.0, rho=None, sd=1.0, dt=1e-3, k=1e-2):
    """Filtered signals of a two-sine trajectory with ``uf = X theta + e (+ H ripple)``."""
    t = np.arange(int(duration / dt)) * dt
    f, A = rng.uniform(0.3, 2.0), rng.uniform(0.02, 0.1)
    f2, A2 = rng.uniform(0.1, 3.0), rng.uniform(0, 0.3) * A
    x = A * np.sin(2 * np.pi * f * t) + A2 * np.sin(2 * np.pi * f2 * t + rng.uniform(0, 2 * np.pi))
    model = FrictionModel("coulomb")
    rows = SignalFilters(model, k=k, dt=dt, min_speed=5e-4).push(t, x, np.zeros_like(t))
    sig = _Signals.concat([rows])
    rho = rng.uniform(0.9, 0.998) if rho is None else rho
    e = lfilter([1.0], [1.0, -rho], rng.normal(size=len(sig.time)) * sd * math.sqrt(1 - rho**2),
                zi=[rng.normal() * sd * rho])[0]
    if ripple_amplitude:
        e = e + ripple_amplitude * filter_columns(lambda v, xx: np.sin(omega * xx)[:, None], sig.velocity,
                                                  sig.position, sig.starts, k, dt)[:, 0]
    sig.uf = np.column_stack([sig.acc, sig.vel, rows.columns]) @ THETA + e
    return model, sig, k, dt


def _check(model, sig, k, dt, blocks):
    block = sig.time[-1] / blocks * 1.0001
    fit = solve(_sums_from_signals(model, sig, k, dt, block, design=False)[0])
    assert fit.blocks == blocks
    test = ripple.periodicity_test(model, sig, k, dt, block, _sums_from_signals)
    return test, ripple.warning_from(test)


def test_false_alarm_rate_without_ripple():
    """120 realisations (5-15 s at 1 kHz, 8 to 40 blocks, AR(1) residuals, rho 0.9-0.998): the
    scan-max p-value is calibrated (P(p < 0.1) = 0.1: 12 expected, the test takes 4-22, a
    binomial 0.2 % tail each side; the old chi^2 rule fired on 7 % at 10 blocks) and the
    warning fires on at most 4 (at a rate of 1 %: P(>= 5) = 0.7 %)."""
    rng = np.random.default_rng(20)
    ps, alarms = [], 0
    for i in range(120):
        model, sig, k, dt = _regression(rng, rng.uniform(5, 15))
        test, warning = _check(model, sig, k, dt, (8, 10, 12, 16, 20, 30, 40)[i % 7])
        ps.append(test["p"])
        alarms += warning is not None
    ps = np.array(ps)
    assert 4 <= np.sum(ps < 0.1) <= 22, np.sort(ps)[:30]
    assert np.sum(ps < ripple.FALSE_ALARM) <= 4
    assert alarms <= 4


def test_scan_max_test_exact_enumeration_and_bounds():
    """Few blocks: all 2^(G-1) sign patterns (the first fixed). Scores (c, 0) in half the blocks,
    (0, c) in the others: T = (S_A^2 + S_B^2) / (G/2) reaches its maximum G for the observed
    signs and for the half flipped, 2 of 2^(G-1) patterns: p = 2^(2-G); a zero score: p = 1."""
    G, M = 8, 3
    u = np.zeros((G, M, 2))
    u[: G // 2, :, 0] = 1.0
    u[G // 2:, :, 1] = 1.0
    u *= np.array([0.5, 1.0, 3.0])[None, :, None]
    p, _ = ripple.scan_max_test(u)
    assert p == 2 / 2 ** (G - 1)
    assert ripple.scan_max_test(np.zeros((G, M, 2)))[0] == 1.0


def test_power_on_a_ripple():
    """A 1.6 N ripple (omega 314 rad/m) under 1 N rms AR(1) noise, 20 blocks: every one of 8
    realisations warns, omega within 2 %."""
    rng = np.random.default_rng(99)
    for _ in range(8):
        model, sig, k, dt = _regression(rng, 10.0, ripple_amplitude=1.6, rho=0.95)
        test, warning = _check(model, sig, k, dt, 20)
        assert warning is not None, test
        assert abs(test["omega"] / 314.0 - 1) < 0.02


def test_the_reversals_residual_is_not_a_ripple(tmp_path):
    """A 1 kHz Coulomb axis without ripple (1.5 Hz, 6 cm sine, noise-free): the reversals (a
    few samples each) leave a deterministic residual that on a sine trajectory is a function of
    x, the same forward and backward; the scan finds it significant (p < 0.01, over 10 % of the
    residual), but the fit on the samples above the median speed has almost none of it, and the
    check does not warn."""
    s = Scenario(reference_frequency=1.5, reference_amplitude=0.06, load_amplitude=0.0, k=2e-3, smo_k=2e-3,
                 p=1000.0, L=1000.0, measurement="encoder", encoder_resolution=1e-7, dt=1e-3, substeps=10,
                 duration=8.0, friction_static=6.0, friction_coulomb=6.0, ripple_amplitude=0.0, friction_viscous=5.0)
    run = simulate(s)
    path = tmp_path / "reversals.mcap"
    import_arrays(run.time, run.measured_position, run.voltage, path)
    seen = {}
    original = ripple.periodicity_test

    def spy(*args):
        seen["test"] = original(*args)
        return seen["test"]

    ripple.periodicity_test = spy
    try:
        r = identify(path)
    finally:
        ripple.periodicity_test = original
    t = seen["test"]
    assert t["p"] < 0.01 and t["share"] > 0.1
    assert ripple._agree(t["forward"], t["backward"], ripple.DIRECTION_AGREEMENT)
    assert np.linalg.norm(t["fast"]) < 0.2 * np.linalg.norm(t["slow"])
    assert not [w for w in r.warnings if "periodic" in w]


def test_block_scores_match_a_direct_computation():
    """The per-block ripple scores from the sliced C++ scans (each block's rows and 16 k before
    them) against the direct computation: the ripple columns of the whole log (filter_columns,
    the interval means by quadrature), the base columns partialled out by least squares, the
    products with the base residual summed per block. Two segments (a gap restarts the filters
    mid-log), so a block's warm-up crosses a segment start."""
    rng = np.random.default_rng(8)
    dt, k = 1e-3, 1e-2
    model = FrictionModel("coulomb")
    filt = SignalFilters(model, k=k, dt=dt, min_speed=5e-4)
    parts = []
    for t0, n in ((0.0, 5000), (5.2, 4000)):
        t = t0 + np.arange(n) * dt
        x = 0.05 * np.sin(2 * np.pi * 0.9 * t) + 0.01 * np.sin(2 * np.pi * 2.3 * t)
        if t0:
            filt.restart()
        parts.append(filt.push(t, x, np.zeros_like(t)))
    sig = _Signals.concat(parts)
    assert len(sig.starts) == 2
    sig.uf = np.column_stack([sig.acc, sig.vel, np.vstack([p.columns for p in parts])]) @ THETA \
        + rng.normal(size=len(sig.time))
    block = 0.6
    scan = ripple._Scan(model, sig, k, dt, block, _sums_from_signals)
    full = ripple.omega_grid(sig, dt, k)
    grid = np.linspace(full[0], full[-1], 3)  # the lowest, a middle and the highest frequency
    u = ripple._block_scores(scan, grid, block)
    used = sig.used
    _, blocks = np.unique(np.floor(sig.time[used] / block), return_inverse=True)
    X0, y = scan.X0, scan.y
    e0 = y - X0 @ np.linalg.lstsq(X0, y, rcond=None)[0]
    for j, omega in enumerate(grid):
        R = filter_columns(lambda v, xx: np.column_stack([np.sin(omega * xx), np.cos(omega * xx)]), sig.velocity,
                           sig.position, sig.starts, k, dt)[used]
        Rp = R - X0 @ np.linalg.lstsq(X0, R, rcond=None)[0]
        ref = np.zeros((u.shape[0], 2))
        np.add.at(ref, blocks, Rp * e0[:, None])
        assert np.max(np.abs(u[:, j] - ref)) < 1e-5 * np.max(np.abs(ref))
