"""The identification's C++ kernels (identification_columns.hpp) against independent numpy
computations: the friction columns' interval means (filters.interval_means on the Python
regressors), the per-block normal equations (numpy per block), the folding of old blocks into
moments (the sandwich from every block's own score), and the ripple scan's sums and RSS (the
columns through filters.filter_columns, numpy's lstsq on the stacked regressors)."""
from __future__ import annotations

import numpy as np
import pytest

from servo_cli import _core
from servo_cli.identify.filters import filter_columns, interval_means, model_interval_means
from servo_cli.identify.models import FrictionModel
from servo_cli.identify.regression import BlockSums, solve
from servo_cli.identify.ripple import _Scan

MODELS = [FrictionModel("coulomb"), FrictionModel("asymmetric"), FrictionModel("stribeck", 0.03),
          FrictionModel("coulomb", None, 250.0), FrictionModel("asymmetric", None, 90.0),
          FrictionModel("stribeck", 0.05, 314.0)]


def _velocity(rng, n):
    """Velocities with sign changes inside intervals, exact zeros at samples, repeated values."""
    v = 0.05 * np.sin(np.arange(n) * 0.05) + rng.normal(0, 0.01, n)
    v[rng.random(n) < 0.05] = 0.0
    v[1::17] = v[:-1:17]
    return v


@pytest.mark.parametrize("model", MODELS, ids=lambda m: f"{m.kind}-{m.ripple_omega}")
def test_interval_means_match_numpy(model):
    rng = np.random.default_rng(7)
    v = _velocity(rng, 5001)
    x = np.cumsum(rng.normal(0, 1e-4, 5001))
    assert np.sum(v[:-1] * v[1:] < 0) > 50  # many intervals split at a crossing
    got = model_interval_means(model, v, x)
    ref = interval_means(model.regressors, v, x)
    assert got.shape == ref.shape == (5000, len(model.friction_names()))
    np.testing.assert_allclose(got, ref, rtol=1e-14, atol=1e-15)


def test_interval_means_refuse_bad_input():
    with pytest.raises(ValueError, match="kind"):
        _core.friction_interval_means("viscous", np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="stribeck_velocity"):
        _core.friction_interval_means("stribeck", np.zeros(3), np.zeros(3), 0.0)
    with pytest.raises(ValueError, match="same length"):
        _core.friction_interval_means("coulomb", np.zeros(3), np.zeros(4))


def test_block_sums_match_numpy_per_block():
    rng = np.random.default_rng(3)
    ids = np.sort(rng.integers(0, 40, 3000))
    X = rng.normal(size=(3000, 5))
    y = rng.normal(size=3000)
    xtx, xty, yty, count = _core.block_sums(ids, X, y)
    blocks = np.unique(ids)
    assert len(count) == len(blocks) and count.sum() == 3000
    for b, g in enumerate(blocks):
        m = ids == g
        np.testing.assert_allclose(xtx[b], X[m].T @ X[m], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(xty[b], X[m].T @ y[m], rtol=1e-12, atol=1e-12)
        assert abs(yty[b] - y[m] @ y[m]) <= 1e-12 * (y[m] @ y[m])
        assert count[b] == m.sum()
    with pytest.raises(ValueError, match="non-decreasing"):
        _core.block_sums(ids[::-1].copy(), X, y)


def test_block_sums_of_rows_match_the_assembled_matrix():
    """The used rows of [acc, vel, columns] with ids floor(t / block), unassembled, as numpy on
    the assembled and masked matrix; a block continued across calls merges."""
    rng = np.random.default_rng(4)
    n = 2000
    t = np.sort(rng.uniform(0, 1, n))
    acc, vel, cols, y = rng.normal(size=n), rng.normal(size=n), rng.normal(size=(n, 3)), rng.normal(size=n)
    used = rng.random(n) > 0.25
    X = np.column_stack([acc, vel, cols])
    ref = BlockSums(5)
    ref.add(np.floor(t[used] / 0.03).astype(np.int64), X[used], y[used])
    got = BlockSums(5)
    for c in (slice(0, 777), slice(777, n)):
        got.add_rows(t[c], 0.03, [acc[c], vel[c], cols[c]], y[c], used[c])
    assert got.blocks == ref.blocks == len(np.unique(np.floor(t[used] / 0.03))) and got.samples == used.sum()
    for a, b in zip(got.totals(), ref.totals()):
        np.testing.assert_allclose(a, b, rtol=1e-13)
    theta = rng.normal(size=5)
    np.testing.assert_allclose(got.meat(theta), _rows_meat(X[used], y[used], np.floor(t[used] / 0.03), theta), rtol=1e-12)


def _rows_meat(X, y, ids, theta):
    """The sandwich's meat from each block's own score X_b^T (y_b - X_b theta)."""
    meat = np.zeros((X.shape[1], X.shape[1]))
    for g in np.unique(ids):
        m = ids == g
        s = X[m].T @ (y[m] - X[m] @ theta)
        meat += np.outer(s, s)
    return meat


@pytest.mark.parametrize("hold", [2, 3, 10_000])
def test_a_block_split_across_calls_has_the_sums_of_one_call_bit_for_bit(hold):
    """Rows of one block arriving in several calls (the reader's chunks) are summed on from the
    block's sums so far, row by row: the same rounding as one call, so identify's result does
    not depend on the chunking (issue 26; adding the partial sums differed in the last bits).
    Also with blocks folded (``hold``) and a call that holds no used row."""
    rng = np.random.default_rng(12)
    n = 3000
    t = np.sort(rng.uniform(0, 3, n))
    acc, vel, cols, y = rng.normal(size=n), rng.normal(size=n), rng.normal(size=(n, 2)), rng.normal(size=n)
    used = rng.random(n) > 0.2
    used[1000:1010] = False
    one = BlockSums(4, hold=hold)
    one.add_rows(t, 0.1, [acc, vel, cols], y, used)
    cut = BlockSums(4, hold=hold)
    edges = [0, 1, 2, 7, 500, 1000, 1010, 1011, 2999, n]
    for a, b in zip(edges[:-1], edges[1:]):
        cut.add_rows(t[a:b], 0.1, [acc[a:b], vel[a:b], cols[a:b]], y[a:b], used[a:b])
    assert cut.blocks == one.blocks and cut.samples == one.samples == used.sum()
    for got, want in zip(cut.totals(), one.totals()):
        assert np.array_equal(got, want)
    theta = rng.normal(size=4)
    assert np.array_equal(cut.meat(theta), one.meat(theta))
    # the sums themselves: numpy, row by row in order, per block
    ids = np.floor(t / 0.1).astype(np.int64)
    last = ids[used][-1]
    m = used & (ids == last)
    X = np.column_stack([acc, vel, cols])[m]
    ref = np.zeros((4, 4))
    for row in X:
        ref += np.outer(row, row)
    np.testing.assert_allclose(cut._xtx[cut._n - 1], ref, rtol=1e-13)


@pytest.mark.parametrize("hold", [2, 3, 7, 10_000])
def test_folded_blocks_give_the_same_fit(hold):
    """Blocks folded into moments (few held) give the estimate, the totals and the meat of the
    rows themselves (numpy per block), also when a block spans chunks and folds."""
    rng = np.random.default_rng(11)
    n = 6000
    t = np.arange(n) * 1e-3
    X = np.column_stack([np.sin(2 * np.pi * 1.3 * t), np.sign(np.sin(2 * np.pi * 0.7 * t)), np.ones(n),
                         rng.normal(size=n)])
    y = X @ np.array([2.0, -1.0, 0.5, 0.3]) + 0.05 * rng.normal(size=n)
    ids = np.floor(t / 0.1).astype(np.int64)
    sums = BlockSums(4, hold=hold)
    for c in range(0, n, 233):  # chunks that split blocks
        sums.add(ids[c:c + 233], X[c:c + 233], y[c:c + 233])
    assert sums.blocks == 60 and sums.samples == n
    fit = solve(sums)
    theta = np.linalg.lstsq(X, y, rcond=None)[0]
    np.testing.assert_allclose(fit.theta, theta, rtol=1e-10)
    A, b, yty = sums.totals()
    np.testing.assert_allclose(A, X.T @ X, rtol=1e-12)
    np.testing.assert_allclose(b, X.T @ y, rtol=1e-12)
    np.testing.assert_allclose(sums.meat(theta), _rows_meat(X, y, ids, theta), rtol=1e-9, atol=1e-9)
    other = theta + np.array([0.3, -0.2, 0.1, 0.05])  # the expansion holds for any theta
    np.testing.assert_allclose(sums.meat(other), _rows_meat(X, y, ids, other), rtol=1e-9)


def _scan_problem(n=6000, dt=1e-4, seed=5):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    x = 0.04 * np.sin(2 * np.pi * 3 * t) + 0.002 * t
    x = np.round(x / 1e-7) * 1e-7  # an encoder: steps of one count (small omega dx) and standstills
    v = np.gradient(x, dt)
    starts = np.array([0, 2500, 4100])
    used = rng.random(n) > 0.3
    X0 = np.column_stack([rng.normal(size=n), np.sign(v), np.ones(n)])
    y = rng.normal(size=n) + 0.7 * np.sin(300.0 * x)
    return x, v, starts, used, X0, y


def test_ripple_scan_sums_match_the_filtered_columns():
    """Sums for 150 frequencies (three blocks of the kernel: lanes 0, 63, 64, 149) against
    numpy on the columns of filter_columns (Gauss-Legendre means, the H filter per segment)."""
    x, v, starts, used, X0, y = _scan_problem()
    k, dt = 1e-3, 1e-4
    omegas = np.linspace(40.0, 2500.0, 150)
    step = (omegas[-1] - omegas[0]) / 149
    xr, rr, ry = _core.ripple_scan(x, starts, used.astype(np.uint8), X0, y, k, dt, omegas[0], step, 150)
    assert xr.shape == (150, 3, 2) and rr.shape == (150, 3) and ry.shape == (150, 2)
    for j in (0, 1, 63, 64, 100, 149):
        w = omegas[j]
        R = filter_columns(lambda vv, xx: np.column_stack([np.sin(w * xx), np.cos(w * xx)]), v, x, starts, k, dt)[used]
        scale = np.sqrt(np.sum(R**2))
        np.testing.assert_allclose(xr[j], X0[used].T @ R, rtol=0, atol=1e-9 * scale * np.sqrt(np.sum(X0**2)))
        np.testing.assert_allclose(rr[j], [R[:, 0] @ R[:, 0], R[:, 0] @ R[:, 1], R[:, 1] @ R[:, 1]], rtol=0,
                                   atol=1e-9 * scale**2)
        np.testing.assert_allclose(ry[j], R.T @ y[used], rtol=0, atol=1e-9 * scale * np.sqrt(y @ y))


def test_ripple_scan_refuses_bad_segments():
    x, v, starts, used, X0, y = _scan_problem(n=100)
    u8 = used.astype(np.uint8)
    with pytest.raises(ValueError, match="starts at 0"):
        _core.ripple_scan(x, np.array([5]), u8, X0, y, 1e-3, 1e-4, 100.0, 1.0, 3)
    with pytest.raises(ValueError, match="increasing"):
        _core.ripple_scan(x, np.array([0, 50, 50]), u8, X0, y, 1e-3, 1e-4, 100.0, 1.0, 3)
    with pytest.raises(ValueError, match="'k'"):
        _core.ripple_scan(x, np.array([0]), u8, X0, y, 1e-5, 1e-4, 100.0, 1.0, 3)
    with pytest.raises(ValueError, match="step"):
        _core.ripple_scan(x, np.array([0]), u8, X0, y, 1e-3, 1e-4, 100.0, -1.0, 3)


def test_scan_rss_is_the_least_squares_with_the_ripple_columns():
    """The scan's RSS over a grid (one kernel pass, batched refits) against numpy's lstsq of y
    on [X0, R(omega)] per frequency; its minimum near the sinusoid put in y."""
    from types import SimpleNamespace

    x, v, starts, used, X0, y = _scan_problem()
    k, dt = 1e-3, 1e-4
    sig = SimpleNamespace(position=x, velocity=v, used=used, starts=starts, uf=y)
    scan = _Scan(FrictionModel("coulomb"), sig, k, dt, 0.05, lambda model, s, *a: (None, X0))
    grid = np.linspace(100.0, 600.0, 41)
    got = scan.rss_grid(grid)
    for j in range(0, 41, 8):
        R = filter_columns(lambda vv, xx: np.column_stack([np.sin(grid[j] * xx), np.cos(grid[j] * xx)]), v, x,
                           starts, k, dt)[used]
        Z = np.hstack([X0[used], R])
        rss = np.sum((y[used] - Z @ np.linalg.lstsq(Z, y[used], rcond=None)[0]) ** 2)
        assert abs(got[j] - rss) <= 1e-9 * (y[used] @ y[used]), (j, got[j], rss)
        assert abs(scan.rss(grid[j]) - rss) <= 1e-9 * (y[used] @ y[used])
    assert abs(grid[np.argmin(got)] - 300.0) <= grid[1] - grid[0]
    assert got.min() < 0.9 * scan.rss0


def test_ripple_columns_with_steps_far_below_a_period():
    """Position steps with |omega dx| < 1e-6 (the kernel's mean at the interval's middle) and
    larger ones, one segment restart: the columns as filter_columns' quadrature computes them."""
    rng = np.random.default_rng(9)
    n, k, dt, omega = 3000, 2e-3, 1e-4, 300.0
    dx = np.where(rng.random(n) < 0.5, 1e-10, 2e-6) * rng.choice([-1.0, 1.0], n)
    dx[rng.random(n) < 0.2] = 0.0
    x = 0.01 + np.cumsum(dx)
    assert np.mean((np.abs(omega * dx) < 1e-6) & (dx != 0)) > 0.3
    starts = np.array([0, 1700])
    got = _core.ripple_columns(x, starts, k, dt, omega)
    ref = filter_columns(lambda vv, xx: np.column_stack([np.sin(omega * xx), np.cos(omega * xx)]), np.zeros(n), x,
                         starts, k, dt)
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)


def test_low_speed_weight_is_the_linear_filter_of_the_indicator():
    """back()'s low-speed weight H 1(|v| < min_speed) against scipy: the FOH discretisation of
    1/(ks+1)^2 applied to the indicator (strict <: |v| = min_speed is not low), from rest at 1;
    then at the speed threshold's boundary."""
    from scipy.signal import cont2discrete, lfilter

    k, dt, min_speed = 0.01, 1e-3, 0.05
    rng = np.random.default_rng(0)
    t = np.arange(3000) * dt
    v = 0.1 * np.sin(2 * np.pi * 1.3 * t) + 0.02 * rng.standard_normal(t.size)
    v[::7] = min_speed  # exactly at the threshold: not low
    chains = _core.IdentificationChains(k, dt, 1)
    chains.reset_columns(np.array([0.0]), 1.0)
    _, w = chains.back(np.zeros((t.size, 1)), v, min_speed)
    num, den, _ = cont2discrete(([1.0], [k * k, 2 * k, 1.0]), dt, method="foh")
    indicator = (np.abs(v) < min_speed).astype(float)
    np.testing.assert_allclose(w, lfilter(np.ravel(num), np.ravel(den), indicator - 1.0) + 1.0, rtol=0, atol=1e-12)
