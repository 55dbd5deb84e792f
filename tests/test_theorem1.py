"""Theorem 1 of the paper, through the Python API: for the UIO (5),
``|e_F(t)| <= sqrt(e_F(0)^2 exp(-t/k) + k^2 hbar^2)`` with ``hbar >= sup |F'|``.

Signals: the analytic open-loop plant of conftest.py (u = 0, ``b x2' = a x2 - F(t)``,
``x2(0) = 0``) under ``F = c0 + sum A_i sin(w_i t + phi_i)``, so ``hbar = sum |A_i| w_i``.

Discretisation margin (why the sampled UIO may exceed the continuous bound, and by how much).
With ``u = 0`` the UIO's voltage filter stays 0 and ``F_hat_n = (a + b/k) x2f_n - (b/k) x2_n``.
Its velocity filter is the exact solution of ``k x2f' + x2f = x~2`` where ``x~2`` is the chord
(piecewise-linear interpolant) of the samples (first-order hold, docs/design.md). The
continuous UIO, fed the true ``x2``, gives exactly ``F_f = F/(ks+1)`` (proof of Theorem 1;
exact here because ``x2(0) = 0``). On each interval ``|x~2 - x2| <= dt^2 sup|x2''| / 8`` (the
linear-interpolation error), and ``1/(ks+1)`` has a positive impulse response of unit area,
so ``|x2f_disc - x2f| <= dt^2 sup|x2''| / 8`` and
``|F_hat_disc(t_n) - F_f(t_n)| <= |a + b/k| dt^2 sup|x2''| / 8``            (chord margin).
Rounding: each filter step adds a few ulps of ``max|x2|``, which the filter accumulates over
its memory ``1/(1 - e^{-dt/k}) ~ k/dt`` samples; the coefficients (from ``expm1``, ``c - pole``,
``1 - c``) carry absolute errors of a few ulps, i.e. a DC-gain error of ``~ 4 eps k/dt``. Hence
``|delta x2f| <~ 10 eps (k/dt) max|x2|`` and, with a factor 2 of safety,
``rounding <= 20 eps (k/dt) (|a| + b/k) max|x2| + 10 eps max|F|``        (rounding margin).
"""
from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from servo_cli import Uio

EPS = np.finfo(float).eps


def _margins(plant, k: float, dt: float, sig: dict) -> float:
    chord = abs(plant.a + plant.b / k) * dt * dt * plant.sup_velocity_derivative(2) / 8
    rounding = 20 * EPS * (k / dt) * (abs(plant.a) + plant.b / k) * np.max(np.abs(sig["velocity"])) + 10 * EPS * np.max(
        np.abs(sig["force"])
    )
    return chord + rounding


def _theorem1_excess(plant, k: float, dt: float, n: int):
    """max_n (|e_F(t_n)| - bound(t_n) - margin), the error e_F, and the steady bound k hbar."""
    sig = plant.samples(dt, n)
    f_hat = Uio(a=plant.a, b=plant.b, k=k, dt=dt).run(sig["position"], sig["velocity"], sig["voltage"])
    e_f = sig["force"] - f_hat
    e0 = sig["force"][0]  # F_hat(0) = 0: x2f(0) = uf(0) = 0 and x2(0) = 0
    hbar = plant.hbar()
    # sqrt(e0^2 e^{-t/k} + k^2 hbar^2), written with hypot so that a tiny e0 cannot underflow
    bound = np.hypot(e0 * np.exp(-sig["time"] / (2 * k)), k * hbar)
    return float(np.max(np.abs(e_f) - bound - _margins(plant, k, dt, sig))), e_f, sig, k * hbar


def test_analytic_plant_solves_its_ode(open_loop):
    """The test signal itself: x1' = x2 and b x2' = a x2 - F, by central differences (error
    <= h^2/6 sup|y'''| + 2 eps max|y| / h), and x1(0) = x2(0) = 0."""
    plant = open_loop(-123.0, 0.69, 12.0, [(30.0, 250.0, 0.3), (-5.0, 40.0, 2.0)])
    h = 1e-5
    t = np.linspace(0.0, 0.05, 501)[1:]
    x1, x2 = plant.position, plant.velocity
    assert abs(x2(np.array([0.0]))[0]) < 1e-15 and x1(np.array([0.0]))[0] == 0.0
    tol1 = h * h / 6 * plant.sup_velocity_derivative(2) + 2 * EPS * np.max(np.abs(x1(t))) / h
    tol2 = h * h / 6 * plant.sup_velocity_derivative(3) + 2 * EPS * np.max(np.abs(x2(t))) / h
    np.testing.assert_allclose((x1(t + h) - x1(t - h)) / (2 * h), x2(t), rtol=0, atol=tol1)
    accel = (plant.a * x2(t) - plant.force(t)) / plant.b
    np.testing.assert_allclose((x2(t + h) - x2(t - h)) / (2 * h), accel, rtol=0, atol=tol2)
    # ...and the check fails for a slightly different plant.
    wrong = (x2(t + h) - x2(t - h)) / (2 * h) - (1.01 * plant.a * x2(t) - plant.force(t)) / plant.b
    assert np.max(np.abs(wrong)) > 100 * tol2


def _force(limit: float):
    """Amplitudes in [-limit, limit] N, with |x| < 1e-6 N taken as 0: physically meaningful
    magnitudes (hypothesis otherwise finds 5e-324, where the signals are subnormal and every
    product loses its relative precision)."""
    return st.floats(-limit, limit).map(lambda x: 0.0 if abs(x) < 1e-6 else x)


_term = st.tuples(
    _force(40.0),  # A_i [N]
    st.floats(1.0, 3000.0),  # w_i [rad/s]
    st.floats(0.0, 2 * math.pi),  # phi_i
)


@settings(max_examples=60)
@given(
    a=st.floats(-300.0, -10.0),
    b=st.floats(0.2, 3.0),
    c0=_force(50.0),
    terms=st.lists(_term, min_size=0, max_size=3),
    k=st.floats(2e-4, 5e-3),
    samples_per_k=st.integers(10, 100),  # dt = k / samples_per_k <= k / 10
)
def test_theorem1_bound_holds_for_random_disturbances(open_loop, a, b, c0, terms, k, samples_per_k):
    plant = open_loop(a, b, c0, terms)
    dt = k / samples_per_k
    excess, _, _, _ = _theorem1_excess(plant, k, dt, n=40 * samples_per_k)  # 40 k: the transient and well after
    assert excess <= 0.0


def test_theorem1_bound_is_not_vacuous(open_loop):
    """A single sinusoid with w k = 0.05: (8) gives a steady error amplitude
    A w k / sqrt(1 + (wk)^2) = k hbar / sqrt(1.0025), i.e. 99.88 % of the bound's steady part."""
    k, dt = 1e-3, 1e-5
    w = 0.05 / k
    plant = open_loop(-123.0, 0.69, 0.0, [(50.0, w, 0.7)])
    n = int(round((20 * k + 2 * 2 * math.pi / w) / dt))  # transient, then two full periods
    excess, e_f, sig, steady = _theorem1_excess(plant, k, dt, n)
    assert excess <= 0.0
    late = np.max(np.abs(e_f[sig["time"] > 20 * k]))
    assert late >= 0.995 * steady
    assert late <= steady * (1 + 1e-6)


def test_theorem1_error_decays_for_a_constant_disturbance(open_loop):
    """hbar = 0: the bound's steady part vanishes and e_F -> 0 (continuous: e_F = F0 e^{-t/k});
    the sampled UIO follows that exponential within the chord margin."""
    k, dt = 1e-3, 1e-5
    plant = open_loop(-123.0, 0.69, 30.0, [])
    sig = plant.samples(dt, 3000)
    f_hat = Uio(a=plant.a, b=plant.b, k=k, dt=dt).run(sig["position"], sig["velocity"], sig["voltage"])
    e_f = sig["force"] - f_hat
    margin = _margins(plant, k, dt, sig)
    np.testing.assert_allclose(e_f, 30.0 * np.exp(-sig["time"] / k), rtol=0, atol=margin)
    assert abs(e_f[-1]) < 1e-9 * 30.0 + margin
