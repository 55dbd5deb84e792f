"""The per-interval step at its limit (issue 26): ``step(sample, dt)`` of each estimator (the
bindings' ``step_interval`` and ``run(..., dt)``) accepts ``0 < dt <= max_interval()``: k for
the UIO (both forms) and the SMO (their rule ``dt <= k``), 1/p for the ESO, 1/L for the NDO
(cpp/include/servo_uio/*.hpp). At exactly k / max_interval() the step is accepted and is the
exact discretisation over that interval (scipy: the transfer functions discretised with
``cont2discrete``, tests/independent/scipy_reference.py; the SMO: its closed form, smo.hpp);
one ulp past it is refused, naming dt, with the state unchanged. The replay's splitting of long
intervals (servo_cli/replay/timing.py) uses the same limit: an interval of exactly the limit is
one step, one of n limits n steps."""
from __future__ import annotations

import math

import numpy as np
import pytest

from scipy_reference import A, B, reference, signals
from servo_cli import Eso, Ndo, Smo, Uio, UioPosition
from servo_cli.replay.timing import interval_limit, split_long_intervals

#: Limits including ones where 1/p * p rounds below 1 (49, 1e3/7): there one ulp past 1/p
#: gives p dt = 1 exactly, which a rule "p dt <= 1" would accept beyond max_interval().
LIMIT_PARAMETERS = [1000.0, 49.0, 1e3 / 7, 3.0, 1234.5678]


def make(name: str, value: float):
    """The estimator whose limit parameter is ``value`` (k = 1/value for the k-limited ones),
    built at a sample time of a tenth of its limit."""
    k = 1.0 / value
    if name == "uio":
        return Uio(a=A, b=B, k=k, dt=k / 10)
    if name == "uio-position":
        return UioPosition(a=A, b=B, k=k, dt=k / 10)
    if name == "smo":
        return Smo(a=A, b=B, sigma=100.0, k=k, dt=k / 10)
    if name == "ndo":
        return Ndo(a=A, b=B, L=value, dt=k / 10)
    return Eso(a=A, b=B, p=value, dt=k / 10)


def limit_of(name: str, value: float) -> float:
    """The documented limit: k for the UIO and SMO, 1/p and 1/L (as the headers compute them)."""
    return 1.0 / value


NAMES = ["uio", "uio-position", "ndo", "eso", "smo"]


def reference_kwargs(name, value):
    return {"uio": {"k": 1 / value}, "uio-position": {"k": 1 / value}, "ndo": {"L": value}, "eso": {"p": value}}[name]


@pytest.mark.parametrize("value", LIMIT_PARAMETERS)
@pytest.mark.parametrize("name", NAMES)
def test_max_interval_is_the_documented_limit_and_replays_split_limit(name, value):
    est = make(name, value)
    assert est.max_interval == limit_of(name, value)  # k exactly (UIO, SMO), 1/p, 1/L
    key = {"uio": "k", "uio-position": "k", "smo": "smo_k", "ndo": "L", "eso": "p"}[name]
    given = 1 / value if key in ("k", "smo_k") else value
    assert interval_limit([name.split("-")[0]], {key: given}) == est.max_interval  # replay splits at the same limit


@pytest.mark.parametrize("value", LIMIT_PARAMETERS)
@pytest.mark.parametrize("name", ["uio", "uio-position", "ndo", "eso"])
def test_steps_of_exactly_max_interval_are_the_exact_discretisation(name, value):
    """Three steps of exactly max_interval() (= k for the UIO: the edge of its dt <= k rule)
    from rest, against scipy's exact discretisation of the transfer function at that interval."""
    est = make(name, value)
    h = est.max_interval
    sig = signals(4, h, seed=int(value) % 97)
    if name == "uio-position":
        est.reset(sig["position"][0])
    else:
        est.reset()
    got = [est.step_interval(float(sig["position"][n]), float(sig["velocity"][n]), float(sig["voltage"][n]), h)
           for n in range(1, 4)]
    want = reference(name, sig, h, **reference_kwargs(name, value))[1:]
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * float(np.max(np.abs(want))))


@pytest.mark.parametrize("value", LIMIT_PARAMETERS)
def test_smo_steps_of_exactly_k_follow_its_closed_form(value):
    """The SMO over two intervals of exactly k from rest (smo.hpp): no injection over the first
    (sign 0 at rest), x2_hat by the trapezoid of the affine right-hand side, then the
    injection -sigma sign(v1 - x2_hat) through the filter's exact ZOH step: (1 - e^-1) of it."""
    sigma, k = 100.0, 1.0 / value
    est = make("smo", value)
    v1, v2, u1, u2 = 0.3, 0.5, 2.0, -1.0
    assert est.step_interval(0.0, v1, u1, k) == 0.0
    x2_hat = (k / B) * (A * 0.5 * v1 + u1)
    assert est.velocity_estimate == pytest.approx(x2_hat, rel=1e-14)
    s1 = math.copysign(1.0, v1 - x2_hat)
    got = est.step_interval(0.0, v2, u2, k)
    assert got == pytest.approx(-(1.0 - math.exp(-1.0)) * sigma * s1, rel=1e-14)
    assert est.velocity_estimate == pytest.approx(x2_hat + (k / B) * (A * 0.5 * (v1 + v2) + u2 + sigma * s1), rel=1e-13)


@pytest.mark.parametrize("value", LIMIT_PARAMETERS)
@pytest.mark.parametrize("name", NAMES)
def test_one_ulp_past_max_interval_is_refused_and_the_state_kept(name, value):
    est, twin = make(name, value), make(name, value)
    h = est.max_interval
    past = float(np.nextafter(h, np.inf))
    for e in (est, twin):
        e.step_interval(1e-4, 0.2, 3.0, h)
    before = est.estimate
    with pytest.raises(ValueError, match="dt"):
        est.step_interval(2e-4, 0.25, 1.0, past)
    assert est.estimate == before
    # a run with that interval: refused naming the sample, nothing of the run kept
    x, v, u = np.array([2e-4, 3e-4]), np.array([0.25, 0.3]), np.array([1.0, 1.0])
    with pytest.raises(ValueError, match=r"dt\[1\]"):
        est.run(x, v, u, np.array([h, past]))
    # the state is the twin's, which never saw the refused steps: the same next estimates, bit for bit
    assert np.array_equal(est.run(x, v, u, np.array([h, h])), twin.run(x, v, u, np.array([h, h])))
    # just below the limit: accepted
    est.step_interval(4e-4, 0.3, 1.0, float(np.nextafter(h, 0.0)))


@pytest.mark.parametrize("limit", [1e-3, 1 / 49, 1e-3 / 7, 0.3])
def test_replay_splits_only_intervals_longer_than_the_limit(limit):
    """docs/replay.md, Timing: an interval longer than the limit is stepped as equal
    sub-intervals. Exactly the limit: one step (it used to be split in two); 2 and 4 limits (exact
    products): 2 and 4 steps; one ulp more: one step more; in general the fewest equal parts
    each within the limit (accepted by the estimators)."""
    d = np.array([limit, float(np.nextafter(limit, 0.0)), float(np.nextafter(limit, np.inf)), 2 * limit, 4 * limit,
                  float(np.nextafter(2 * limit, np.inf)), 3 * limit, 7 * limit, 0.5 * limit])
    n = len(d)
    x, v, u = np.arange(1.0, n + 1), np.arange(n) * 0.1, np.ones(n)
    xs, vs, us, ds, take = split_long_intervals(x, v, u, d, 0.0, 0.0, limit)
    parts = np.diff(np.concatenate([[-1], take]))
    fewest = [next(m for m in range(1, 100) if di / m <= limit) for di in d]
    assert parts.tolist() == fewest
    assert fewest[:6] == [1, 1, 2, 2, 4, 3] and fewest[-1] == 1
    assert np.all(ds <= limit)
    assert np.array_equal(xs[take], x) and np.array_equal(ds[take[:2]], d[:2])
    est = Uio(a=A, b=B, k=limit, dt=limit / 10)  # every part is accepted
    est.run(xs, vs, us, ds)
    single = split_long_intervals(x[:1], v[:1], u[:1], d[:1], 0.0, 0.0, limit)
    assert single[4] is None  # nothing split: the arrays as given


@pytest.mark.parametrize("limit", [0.01, 0.0123, 0.1, 2e-4])
def test_splitting_where_the_division_rounds_down(limit):
    """Intervals a few ulps above m limits (m = 1..200): where d / limit rounds down to the
    integer m, m parts would each be an ulp over the limit: the split must take m + 1 (the
    fewest within it, found by search here), and 2 m limits in 2 m parts, not fewer."""
    d = []
    for m in range(1, 201):
        d += [float(np.nextafter(m * limit, np.inf)), float(np.nextafter(np.nextafter(m * limit, np.inf), np.inf))]
    d = np.array(d)
    rounds_down = d / np.maximum(np.ceil(d / limit), 1) > limit
    assert rounds_down.sum() >= 5  # the premise: such intervals exist for this limit
    n = len(d)
    x, v, u = np.arange(1.0, n + 1), np.zeros(n), np.ones(n)
    _, _, _, ds, take = split_long_intervals(x, v, u, d, 0.0, 0.0, limit)
    parts = np.diff(np.concatenate([[-1], take]))
    fewest = [next(m for m in range(1, 1000) if di / m <= limit) for di in d]
    assert parts.tolist() == fewest
    assert np.all(ds <= limit)
