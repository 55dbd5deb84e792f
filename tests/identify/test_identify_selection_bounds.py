"""identify's runtime bounds at their boundary (issue 26): which rows enter the regression and
where a segment restarts.

- A row is used when it is at least the warm-up (``ceil(WARMUP_K k / dt)`` samples) into its
  segment: the row at exactly that index is the first used one.
- ... and at most ``max_low_weight`` of its filtered weight comes from low speed: a row whose
  weight equals the bound is used, one ulp above it (the bound one ulp below) is not.
- An interval of exactly 1.5 dt (GAP_THRESHOLD) is not a gap: the filters run through it; one
  nanosecond longer is a gap, and the filters restart after it (a warm-up's rows fewer).
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from servo_cli.identify.filters import SignalFilters
from servo_cli.identify.identify import IdentifyOptions, identify
from servo_cli.identify.models import FrictionModel

sys.path.insert(0, str(Path(__file__).parent))
import exact_axis  # noqa: E402

K, DT = 5e-3, 1e-3
WARMUP_K = 8  # the warm-up in filter constants (docs/identify.md: "the first 8 k of a segment")


def signals(n: int = 3000):
    t = np.arange(n) * DT
    x = 0.01 * np.sin(2 * np.pi * 2 * t)  # reverses every 0.25 s: low-speed weights in (0, 1)
    u = np.sin(2 * np.pi * 5 * t)
    return t, x, u


def rows(max_low_weight: float):
    t, x, u = signals()
    f = SignalFilters(FrictionModel("coulomb"), k=K, dt=DT, min_speed=1e-3, max_low_weight=max_low_weight)
    return f.push(t, x, u)


def test_the_first_used_row_is_the_one_at_the_warm_up():
    r = rows(1.0)  # every weight passes: the warm-up alone decides
    first = int(np.flatnonzero(r.used)[0])
    assert first == math.ceil(WARMUP_K * K / DT) == 40


def test_a_row_whose_low_speed_weight_equals_the_bound_is_used():
    probe = rows(0.1)
    w = probe.low_weight
    warm = np.arange(len(w)) >= 40
    inside = np.flatnonzero(warm & (w > 0.01) & (w < 0.1))
    assert len(inside) > 10
    for j in inside[[0, len(inside) // 2, -1]]:
        at = rows(float(w[j]))
        below = rows(float(np.nextafter(w[j], 0.0)))
        assert at.low_weight[j] == w[j] == below.low_weight[j]  # the weights do not depend on the bound
        assert at.used[j] and not below.used[j]


@pytest.fixture(scope="module")
def axis():
    return exact_axis.simulate(exact_axis.Axis(), dt=DT, duration=4.0, resolution=1e-6, seed=2)


def _identify_with_interval(tmp_path, axis, interval_ns: int) -> dict:
    """identify on the axis's log with the interval before sample 2000 set to ``interval_ns``
    (the later times shifted; the samples are the same)."""
    d = np.full(len(axis.position), 1_000_000, np.int64)
    d[2000] = interval_ns
    times = 1_000_000_000 + np.concatenate([[0], np.cumsum(d[1:])])
    path = tmp_path / f"gap-{interval_ns}.mcap"
    exact_axis.write(path, axis, sample_time=1e-3, times_ns=times)
    return identify(path, IdentifyOptions(k=1e-2)).as_dict()


def test_an_interval_of_exactly_one_and_a_half_dt_is_not_a_gap(tmp_path, axis):
    at = _identify_with_interval(tmp_path, axis, 1_500_000)
    before = _identify_with_interval(tmp_path, axis, 1_499_999)
    past = _identify_with_interval(tmp_path, axis, 1_500_001)
    assert at["excluded"] == before["excluded"] == []
    assert at["fit"]["samples_used"] == before["fit"]["samples_used"]
    assert [e["reason"] for e in past["excluded"]] == ["gap (samples missing)"]
    # the restart: the new segment's warm-up (8 k = 80 samples) and the old one's last two
    # samples (the velocity look-ahead) are not used
    lost = at["fit"]["samples_used"] - past["fit"]["samples_used"]
    assert 80 <= lost <= 82 + 2
