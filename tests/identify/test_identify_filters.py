"""The identification filters against scipy's exact discretisations (cont2discrete + lfilter)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.signal import cont2discrete, lfilter

from servo_cli._core import DoublePoleFilter

K, DT = 4e-3, 1e-3
DEN = [K * K, 2 * K, 1.0]


def _scipy(num, x, method):
    b, a, _ = cont2discrete((num, DEN), DT, method=method)
    return lfilter(np.ravel(b), a, x)


@pytest.fixture(scope="module")
def signal():
    rng = np.random.default_rng(1)
    return np.cumsum(rng.normal(size=3000)) * 1e-3


@pytest.mark.parametrize("index, num", [(0, [1.0]), (1, [1.0, 0.0]), (2, [1.0, 0.0, 0.0])])
def test_linear_hold_matches_foh(signal, index, num):
    """H x, s H x and s^2 H x of an input linear between samples: scipy's FOH discretisation."""
    out = DoublePoleFilter(K, DT, "linear", 1).run(signal)[index]
    ref = _scipy(num, signal, "foh")
    assert np.max(np.abs(out - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_zero_hold_matches_zoh(signal):
    """Input held over the interval ending at the sample: scipy's ZOH, one sample earlier."""
    u = np.diff(signal, prepend=0.0) * 1e3
    h = DoublePoleFilter(K, DT, "zero", 1).run(u)[0]
    ref = _scipy([1.0], u, "zoh")
    assert np.max(np.abs(h[:-1] - ref[1:])) <= 1e-12 * np.max(np.abs(ref))


def test_columns_and_chunks_are_independent(signal):
    """Each column is its own chain; the state carries over between calls."""
    X = np.column_stack([signal, -2 * signal, np.ones_like(signal)])
    whole = DoublePoleFilter(K, DT, "linear", 3)
    whole.reset(X[0])
    ref = whole.run(X)
    parts = DoublePoleFilter(K, DT, "linear", 3)
    parts.reset(X[0])
    a, b = parts.run(X[:1234]), parts.run(X[1234:])
    for i in range(3):
        np.testing.assert_array_equal(np.vstack([a[i], b[i]]), ref[i])
    np.testing.assert_allclose(ref[0][:, 1], -2 * ref[0][:, 0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(ref[0][:, 2], 1.0, rtol=1e-12)  # at rest at 1: stays 1


def test_validation():
    with pytest.raises(ValueError, match="'k'"):
        DoublePoleFilter(1e-4, 1e-3)
    with pytest.raises(ValueError, match="hold"):
        DoublePoleFilter(K, DT, "cubic")
    with pytest.raises(ValueError, match="shape"):
        DoublePoleFilter(K, DT, "linear", 2).run(np.zeros(5))


def test_signal_filters_hold_the_voltage_and_ramp_the_position():
    """SignalFilters' rows: uf = H u with u held over the interval ending at each sample (scipy
    ZOH, one sample earlier), vel = s H x and acc = s^2 H x with x linear between samples (scipy
    FOH of x - x[0]: the filters start at rest at the first position), plus the first-order
    hold's curvature correction: the interpolant's excess mean (dt^2/12) x'', x'' taken as
    s^2/(dt s + 1)^2 x (FOH), held, through (2 k s + 1)/(k s + 1)^2 / k^2 (acc) and
    -k s/(k s + 1)^2 / k (vel) (scipy ZOH, one sample earlier)."""
    from servo_cli.identify.filters import SignalFilters
    from servo_cli.identify.models import FrictionModel

    rng = np.random.default_rng(4)
    n = 2000
    t = np.arange(n) * DT
    x = 0.02 * np.sin(2 * np.pi * 3 * t) + np.cumsum(rng.normal(size=n)) * 1e-5
    u = rng.normal(size=n)
    rows = SignalFilters(FrictionModel("coulomb"), k=K, dt=DT, min_speed=1e-3).push(t, x, u)
    m = len(rows.uf)
    ref_u = _scipy([1.0], u, "zoh")
    np.testing.assert_allclose(rows.uf[:-1], ref_u[1:m], rtol=0, atol=1e-12 * np.max(np.abs(ref_u)))
    acc_foh = _scipy([1.0, 0.0, 0.0], x - x[0], "foh")
    b, a, _ = cont2discrete(([1.0, 0.0, 0.0], [DT * DT, 2 * DT, 1.0]), DT, method="foh")
    curvature = DT * DT / 12 * lfilter(np.ravel(b), a, x - x[0])
    acc_ref = acc_foh + np.r_[_scipy([2 * K, 1.0], curvature, "zoh")[1:], 0.0] / K ** 2
    vel_ref = _scipy([1.0, 0.0], x - x[0], "foh") - np.r_[_scipy([K, 0.0], curvature, "zoh")[1:], 0.0] / K
    for got, ref in ((rows.vel, vel_ref[:m]), (rows.acc, acc_ref[:m])):
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9 * np.max(np.abs(ref)))
    # the correction is there: without it the columns differ by far more than the tolerance
    assert np.max(np.abs(rows.acc - acc_foh[:m])) > 1e-4 * np.max(np.abs(acc_foh))
