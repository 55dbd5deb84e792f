"""The streaming nonlinear fits (servo_cli/identify/nonlinear.py, issue 20).

- ``_core.NonlinearScan`` (nonlinear_scan.hpp) against independent computations: the interval
  means by numpy's Gauss-Legendre (``filters.interval_means`` on numpy functions), filtered by
  scipy's ZOH discretisation of ``1/(ks+1)^2`` (``cont2discrete`` + ``lfilter``, at rest at the
  first value of each segment); with per-sample intervals, by the matrix exponential of each
  interval (``scipy.linalg.expm``) stepped in numpy; the derivative columns against central
  differences of those references; the accumulated sums against numpy's dot products; chunks
  of any size give the same columns.
- ``identify`` (the passes) against the in-memory reference (tests/identify/nonlinear_reference.py:
  every row held, variable projection by golden sections to convergence, the Jacobian rows'
  sandwich): parameters within 0.01 standard errors (measured: 1e-3), standard errors within
  2 % (measured: 1.2 % for xs without the ripple in the model, 1e-5 with it).
- The parameters do not depend on the reader's chunk size (the replay's blocks re-cut into
  997- and 311-sample pieces): to 1e-9 of the standard errors.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.signal import cont2discrete, lfilter, lfilter_zi

from nonlinear_reference import identify_in_memory
from servo_cli import _core
from servo_cli.identify import identify as identify_mod
from servo_cli.identify.filters import interval_means
from servo_cli.identify.identify import IdentifyOptions, identify

K, DT = 4e-3, 1e-3


def _signals(n=3000, seed=3):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    x = 0.02 * np.sin(2 * np.pi * 4 * t) + 0.01 * t + rng.normal(0, 1e-6, n)
    v = np.gradient(x, DT) + rng.normal(0, 1e-3, n)
    v[rng.random(n) < 0.02] = 0.0
    return x, v


def _stribeck(xs):
    return lambda v, x: (np.exp(-((v / xs) ** 2)) * np.sign(v))[:, None]


def _ripple(omega):
    return lambda v, x: np.column_stack([np.sin(omega * x), np.cos(omega * x)])


def _filtered_zoh(g, starts):
    """H of the means held (scipy ZOH), per segment at rest at its first mean: the mean over
    the interval ending at sample n drives the step to n."""
    b, a, _ = cont2discrete(([1.0], [K * K, 2 * K, 1.0]), DT, method="zoh")
    b = np.ravel(b)
    out = np.empty_like(g)
    edges = list(starts) + [len(g)]
    for s0, s1 in zip(edges[:-1], edges[1:]):
        for c in range(g.shape[1]):
            seg = g[s0:s1, c]
            # scipy's ZOH output n sees the input of sample n-1 (held over (n-1, n]); here that
            # is the mean ending at n: the input is seg shifted by one, from rest at seg[0].
            zi = lfilter_zi(b, a) * seg[0]
            out[s0:s1, c] = lfilter(b, a, np.r_[seg[1:], seg[-1]], zi=zi)[0]
    return out


def _reference_columns(fn, x, v, starts):
    means = []
    edges = list(starts) + [len(x)]
    for s0, s1 in zip(edges[:-1], edges[1:]):
        means.append(interval_means(fn, np.r_[v[s0], v[s0:s1]], np.r_[x[s0], x[s0:s1]]))
    return _filtered_zoh(np.vstack(means), starts)


def _push(scan, x, v, starts, chunk, **kw):
    out = []
    edges = list(starts) + [len(x)]
    for s0, s1 in zip(edges[:-1], edges[1:]):
        for c0 in range(s0, s1, chunk):
            c1 = min(c0 + chunk, s1)
            extra = {key: (val[c0:c1] if isinstance(val, np.ndarray) else val) for key, val in kw.items()}
            out.append(scan.push(x[c0:c1], v[c0:c1], c0 == s0, columns=True, **extra))
    return np.vstack(out)


STARTS = np.array([0, 900, 1700])


def test_scan_columns_match_scipy():
    x, v = _signals()
    xs, omega0, step = [0.01, 0.05, 0.2], 250.0, 7.5
    scan = _core.NonlinearScan(K, DT, 0, xs, omega0, step, 5)
    got = _push(scan, x, v, STARTS, 10_000)
    assert np.sum(v[:-1] * v[1:] < 0) > 20  # sign changes inside intervals
    for i, value in enumerate(xs):
        ref = _reference_columns(_stribeck(value), x, v, STARTS)[:, 0]
        assert np.max(np.abs(got[:, i] - ref)) <= 1e-12 * np.max(np.abs(ref))
    for j in range(5):
        ref = _reference_columns(_ripple(omega0 + j * step), x, v, STARTS)
        # closed form against Gauss-Legendre: equal to (omega dx)^6 ~ 1e-12
        assert np.max(np.abs(got[:, 3 + 2 * j:5 + 2 * j] - ref)) <= 1e-9


def test_scan_chunks_give_the_same_columns():
    x, v = _signals()
    make = lambda: _core.NonlinearScan(K, DT, 0, [0.03], 300.0, 2.0, 3)  # noqa: E731
    whole = _push(make(), x, v, STARTS, 10_000)
    for chunk in (1, 7, 333):
        np.testing.assert_array_equal(_push(make(), x, v, STARTS, chunk), whole)


def test_scan_derivatives_match_central_differences():
    x, v = _signals()
    xs, omega = 0.04, 314.0
    got = _push(_core.NonlinearScan(K, DT, 0, [xs], omega, 0.0, 1, True), x, v, STARTS, 500)
    h = 1e-6 * xs
    ds = (_reference_columns(_stribeck(xs + h), x, v, STARTS) - _reference_columns(_stribeck(xs - h), x, v, STARTS)) / (2 * h)
    assert np.max(np.abs(got[:, 0] - ds[:, 0])) <= 1e-6 * np.max(np.abs(ds))
    h = 1e-4
    dr = (_reference_columns(_ripple(omega + h), x, v, STARTS) - _reference_columns(_ripple(omega - h), x, v, STARTS)) / (2 * h)
    assert np.max(np.abs(got[:, 1:] - dr)) <= 1e-6 * np.max(np.abs(dr))


def test_scan_sums_match_numpy():
    x, v = _signals()
    rng = np.random.default_rng(5)
    n = len(x)
    X0 = rng.normal(size=(n, 3))
    y = rng.normal(size=n)
    used = (rng.random(n) < 0.7).astype(np.uint8)
    xs, omega0, step, count = [0.02, 0.08], 280.0, 5.0, 4
    scan = _core.NonlinearScan(K, DT, 3, xs, omega0, step, count)
    cols = _push(scan, x, v, STARTS, 256, used=used, X0=X0, y=y)
    sums = scan.sums()
    m = used.astype(bool)
    S, R = cols[m, :2], cols[m, 2:].reshape(-1, count, 2)
    Xm, ym = X0[m], y[m]
    np.testing.assert_allclose(sums["xs"], S.T @ Xm, rtol=1e-12)
    np.testing.assert_allclose(sums["ss"], np.sum(S * S, axis=0), rtol=1e-12)
    np.testing.assert_allclose(sums["sy"], S.T @ ym, rtol=1e-12)
    np.testing.assert_allclose(sums["xr"], np.einsum("nq,njc->jqc", Xm, R), rtol=1e-12)
    rr = np.stack([np.sum(R[..., 0] ** 2, 0), np.sum(R[..., 0] * R[..., 1], 0), np.sum(R[..., 1] ** 2, 0)], 1)
    np.testing.assert_allclose(sums["rr"], rr, rtol=1e-12)
    np.testing.assert_allclose(sums["ry"], np.einsum("n,njc->jc", ym, R), rtol=1e-12)
    np.testing.assert_allclose(sums["sr"], np.einsum("ni,njc->ijc", S, R), rtol=1e-12)


def test_scan_per_sample_intervals_match_the_matrix_exponential():
    """Irregular intervals: each step by exp(A d_i) and its held-input integral (scipy.linalg.expm
    of the augmented matrix); d_i = dt gives the fixed-dt columns exactly."""
    x, v = _signals(1500)
    rng = np.random.default_rng(9)
    d = DT * rng.uniform(0.5, 1.0, len(x))
    xs, omega = 0.05, 300.0
    got = _push(_core.NonlinearScan(K, DT, 0, [xs], omega, 0.0, 1), x, v, [0], 200, intervals=d)
    g = np.hstack([interval_means(_stribeck(xs), np.r_[v[0], v], np.r_[x[0], x]),
                   interval_means(_ripple(omega), np.r_[v[0], v], np.r_[x[0], x])])
    A = np.array([[-1 / K, 0.0], [1 / K, -1 / K]])
    B = np.array([1 / K, 0.0])
    ref = np.empty_like(g)
    state = np.tile(g[0], (2, 1))  # (y1, y2) x columns, at rest
    for i in range(len(g)):
        if i:
            M = np.zeros((3, 3))
            M[:2, :2], M[:2, 2] = A * d[i], B * d[i]
            E = expm(M)
            state = E[:2, :2] @ state + np.outer(E[:2, 2], g[i])
        ref[i] = state[1]
    assert np.max(np.abs(got - ref)) <= 1e-9 * np.max(np.abs(ref))
    fixed = _push(_core.NonlinearScan(K, DT, 0, [xs], omega, 0.0, 1), x, v, [0], 200)
    same = _push(_core.NonlinearScan(K, DT, 0, [xs], omega, 0.0, 1), x, v, [0], 200, intervals=np.full(len(x), DT))
    np.testing.assert_array_equal(same, fixed)
    assert np.max(np.abs(got - fixed)) > 1e-3 * np.max(np.abs(fixed))  # the intervals matter


CASES = {"stribeck+ripple": IdentifyOptions(friction="stribeck", ripple=True, k=3e-3),
         "stribeck": IdentifyOptions(friction="stribeck", k=3e-3),
         "ripple": IdentifyOptions(ripple=True, k=3e-3)}


@pytest.mark.parametrize("case", list(CASES))
def test_streaming_fit_equals_the_in_memory_fit(stribeck_ripple_log, case):
    path, _ = stribeck_ripple_log
    options = CASES[case]
    ref, ref_err, _, ref_fit = identify_in_memory(path, options)
    r = identify(path, options)
    assert set(r.parameters) == set(ref)
    assert abs(r.relative_force_error / ref_fit.relative_error - 1) < 1e-6
    assert abs(r.residual_rms / ref_fit.residual_rms - 1) < 1e-6
    assert (r.samples_used, r.blocks) == (ref_fit.samples, ref_fit.blocks)
    for name, value in ref.items():
        assert abs(r.parameters[name] - value) <= 0.01 * ref_err[name], name
        # the sandwich is formed at the last pass's point (a Newton step of at most one standard
        # error before the result), the reference's at its minimum: 1.2 % apart on the
        # misspecified stribeck-without-ripple fit, 1e-5 on the others
        assert abs(r.stderr[name] / ref_err[name] - 1) <= 0.02, name


def _rechunked(size, seen):
    real = identify_mod.replay

    def replay(path, options, sink=None, **kw):
        def cut(blk):
            n = len(blk["log_time"])
            for s0 in range(0, n, size):
                piece = {key: (val[s0:s0 + size] if isinstance(val, np.ndarray) and len(val) == n else val)
                         for key, val in blk.items()}
                seen.append(len(piece["log_time"]))
                sink(piece)
        return real(path, options, sink=cut, **kw)
    return replay


def test_parameters_do_not_depend_on_the_chunk_size(stribeck_ripple_log, monkeypatch):
    path, _ = stribeck_ripple_log
    options = CASES["stribeck+ripple"]
    base = identify(path, options)
    for size in (997, 311):
        seen = []
        monkeypatch.setattr(identify_mod, "replay", _rechunked(size, seen))
        r = identify(path, options)
        assert max(seen) == size and len(seen) >= 3 * 20_000 // size  # every pass re-cut
        for name, value in base.parameters.items():
            assert abs(r.parameters[name] - value) <= 1e-9 * base.stderr[name], (size, name)
            assert math.isclose(r.stderr[name], base.stderr[name], rel_tol=1e-9), (size, name)


def test_scan_second_derivatives_match_central_differences():
    x, v = _signals()
    xs, omega = 0.04, 314.0
    got = _push(_core.NonlinearScan(K, DT, 0, [xs], omega, 0.0, 1, True, False, True), x, v, STARTS, 500)
    assert got.shape[1] == 6  # (dS, dR sin, dR cos), then their second derivatives

    def first(xs_, om_):
        return _push(_core.NonlinearScan(K, DT, 0, [xs_], om_, 0.0, 1, True), x, v, STARTS, 500)
    np.testing.assert_array_equal(got[:, :3], first(xs, omega))
    h = 1e-5 * xs
    d2s = (first(xs + h, omega)[:, 0] - first(xs - h, omega)[:, 0]) / (2 * h)
    assert np.max(np.abs(got[:, 3] - d2s)) <= 1e-5 * np.max(np.abs(d2s))
    h = 1e-3
    d2r = (first(xs, omega + h)[:, 1:] - first(xs, omega - h)[:, 1:]) / (2 * h)
    assert np.max(np.abs(got[:, 4:] - d2r)) <= 1e-5 * np.max(np.abs(d2r))


def test_speed_percentiles_and_travel_from_the_histogram():
    from types import SimpleNamespace

    from servo_cli.identify.nonlinear import _SpeedHistogram

    rng = np.random.default_rng(4)
    h = _SpeedHistogram()
    speeds, positions = [], []
    for _ in range(5):
        v = rng.lognormal(-1.5, 1.0, 20_000) * rng.choice([-1, 1], 20_000)
        v[:50] = 0.0
        x = rng.uniform(-0.2, 0.3, 20_000)
        used = rng.random(20_000) < 0.8
        h.add(SimpleNamespace(used=used, position=x, velocity=v))
        speeds.append(np.abs(v[used]))
        positions.append(x[used])
    s, x = np.concatenate(speeds), np.concatenate(positions)
    for q in (50, 99):
        assert abs(h.percentile(q) / np.percentile(s, q) - 1) <= 1.15e-3  # half a bin (10^(1/1000)): 2e-4 here
    assert h.travel == np.ptp(x)


def test_parabola_refines_the_grid_minimum():
    from servo_cli.identify.nonlinear import _parabola

    grid = np.linspace(1.0, 2.0, 11)
    values = (grid - 1.437) ** 2 + 3.0
    i = int(np.argmin(values))
    assert abs(_parabola(grid, values, i) - 1.437) < 1e-12
    assert _parabola(grid, values, 0) == grid[0]  # at an edge: the point itself
