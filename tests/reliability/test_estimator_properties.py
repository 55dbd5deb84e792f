"""Property tests: any finite input, in realistic and in extreme magnitudes, gives finite
estimates from every estimator (``Uio``, ``UioPosition``, ``Eso``, ``Ndo``, ``Smo``; ``run``).

The range that must stay finite (docs/errors.md, "Numerical range"): parameters in the box
``1e-6 <= b, |a|, sigma <= 1e6``, ``1e-7 s <= dt <= 0.1 s``, ``dt <= k <= 1e6 dt``,
``1e-3 <= p, L <= 1/dt``, and inputs ``|position|, |velocity|, |voltage| <= 1e200``. Every
estimator is a stable linear filter of its inputs (the SMO's switching term is bounded by
sigma), whose largest gain in that box is about ``b/k^2 <= 1e20`` (the position-input UIO's),
so its outputs stay below about 1e221, far from the overflow at 1.8e308. Inputs near 1e300
can overflow legitimately (gain times input beyond the largest double): not required.
"""
from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import servo_cli as su

MAX_INPUT = 1e200


def _log_uniform(lo, hi):
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda e: 10.0**e)


@st.composite
def parameters(draw, realistic: bool):
    if realistic:  # around the paper's axis and a drive's sampling
        dt = draw(_log_uniform(1e-6, 1e-3))
        a = -draw(_log_uniform(1.0, 1e3))
        b = draw(_log_uniform(0.1, 100.0))
        sigma = draw(_log_uniform(1.0, 1e3))
    else:
        dt = draw(_log_uniform(1e-7, 0.1))
        a = draw(st.sampled_from([-1.0, 1.0])) * draw(_log_uniform(1e-6, 1e6))
        b = draw(_log_uniform(1e-6, 1e6))
        sigma = draw(_log_uniform(1e-6, 1e6))
    k = dt * draw(_log_uniform(1.0, 1e6))
    p = min(draw(_log_uniform(1e-3, 1.0 / dt)), 1.0 / dt)
    L = min(draw(_log_uniform(1e-3, 1.0 / dt)), 1.0 / dt)
    return {"a": a, "b": b, "k": k, "p": p, "L": L, "sigma": sigma, "dt": dt}


def _estimators(q):
    return {
        "uio": su.Uio(a=q["a"], b=q["b"], k=q["k"], dt=q["dt"]),
        "uio_position": su.UioPosition(a=q["a"], b=q["b"], k=q["k"], dt=q["dt"]),
        "eso": su.Eso(a=q["a"], b=q["b"], p=q["p"], dt=q["dt"]),
        "ndo": su.Ndo(a=q["a"], b=q["b"], L=q["L"], dt=q["dt"]),
        "smo": su.Smo(a=q["a"], b=q["b"], sigma=q["sigma"], k=q["k"], dt=q["dt"]),
    }


def _signal(bound):
    return hnp.arrays(np.float64, st.integers(1, 64),
                      elements=st.floats(-bound, bound, allow_nan=False, allow_infinity=False, allow_subnormal=True))


def _check(q, x, v, u):
    n = min(len(x), len(v), len(u))
    x, v, u = x[:n], v[:n], u[:n]
    for name, est in _estimators(q).items():
        f = est.run(x, v, u)
        assert f.shape == (n,)
        assert np.all(np.isfinite(f)), (name, q, f[~np.isfinite(f)][:3])
        assert math.isfinite(est.estimate), name
        # and again from where it stopped: the state is finite too
        assert np.all(np.isfinite(est.run(x, v, u))), name


@settings(max_examples=60)
@given(q=parameters(realistic=True), x=_signal(10.0), v=_signal(100.0), u=_signal(1e3))
def test_finite_on_realistic_inputs(q, x, v, u):
    _check(q, x, v, u)


@settings(max_examples=60)
@given(q=parameters(realistic=False), x=_signal(MAX_INPUT), v=_signal(MAX_INPUT), u=_signal(MAX_INPUT))
def test_finite_on_extreme_inputs_and_parameters(q, x, v, u):
    _check(q, x, v, u)


@settings(max_examples=30)
@given(q=parameters(realistic=False), scale=st.sampled_from([1e-300, 5e-324, 1e-200, 1e100, MAX_INPUT]),
       seed=st.integers(0, 2**32 - 1))
def test_finite_on_long_random_runs(q, scale, seed):
    rng = np.random.default_rng(seed)
    n = 5000  # long enough for every filter to reach its steady state
    x, v, u = (rng.uniform(-1.0, 1.0, n) * scale for _ in range(3))
    _check(q, x, v, u)
