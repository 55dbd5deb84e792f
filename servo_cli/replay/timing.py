"""Replay timing: the sample time, the rule that picks the fixed-dt or the per-interval path,
gaps, and the timing limits of the estimators (with errors that print the measured values).

- **Sample time** ``dt``: the log's ``sample_time`` metadata, else the median of the first
  :data:`PROBE_INTERVALS` positive intervals of the position topic, gathered over as many
  blocks as it takes (a log with one message per chunk is probed like any other).
- **How each sample is stepped** (decided sample by sample, from its own interval alone): an
  interval within :data:`REGULAR_TOLERANCE` (0.1 %) of ``dt`` is stepped as ``dt`` (the
  coefficients of ``dt``, the velocity differenced over ``dt``); any other with its own length
  (``step(sample, dt_n)``, the exact discretisation over that interval, and the velocity
  differenced over it). A block whose intervals are all regular (restarts aside) runs the
  fixed-dt fast path (``step(sample)``); any other block the per-interval path, with its regular
  intervals set to ``dt`` exactly, which the kernels step bit for bit as the fixed-dt path
  (tests/test_timing_rule.py). So the estimates do not depend on how the log is cut into blocks. An interval above
  an estimator's limit (``k`` for the UIO/SMO, ``1/p``, ``1/L``) is stepped as equal
  sub-intervals, the voltage held and the position/velocity linear across them (for the linear
  estimators identical to one exact step over the whole interval).
- **Gaps**: an interval over :data:`GAP_THRESHOLD` ``dt`` restarts the estimators.
- **Limits**: ``dt <= k`` (UIO, SMO filter), ``p dt <= 1``, ``L dt <= 1``. A measured ``dt``
  above a limit by at most ``servo_cli.common.parameters.LIMIT_SLACK`` (1e-4 relative; ordinary logger jitter, e.g. a median of
  1.000001 ms with ``k = 1 ms``) is accepted: that log then takes the per-interval path throughout
  (exact; intervals above the limit are split), so nothing is rounded. Beyond that the error
  prints the measured ``dt`` and the valid range of the option.
"""
from __future__ import annotations

import math

import numpy as np

from servo_cli.common.errors import ServoCliError
from servo_cli.common.parameters import check_sample_time, check_values, format_interval

#: The parameters each estimator needs.
REQUIRED = {"uio": ("a", "b", "k"), "eso": ("a", "b", "p"), "ndo": ("a", "b", "L"),
            "smo": ("a", "b", "sigma", "smo_k")}

#: Intervals within this fraction of dt count as regular (the fixed-dt path).
REGULAR_TOLERANCE = 1e-3
#: Intervals off dt by more than this fraction are counted as irregular in the summary.
JITTER_TOLERANCE = 0.1
#: An interval above this many dt is a gap.
GAP_THRESHOLD = 1.5
#: Positive intervals the dt probe gathers (fewer if the log is shorter).
PROBE_INTERVALS = 1000


class DtProbe:
    """The measured sample time: median of the first positive intervals."""

    def __init__(self, dt: float, intervals: int, source: str) -> None:
        self.dt, self.intervals, self.source = dt, intervals, source

    def describe(self) -> str:
        if self.source == "metadata":
            return f"dt = {format_interval(self.dt)}, the log's sample_time metadata"
        return f"measured dt = {format_interval(self.dt)}, median of {self.intervals} intervals"


def probe_dt(blocks, path: str, topic: str) -> DtProbe:
    """Median positive interval over the first :data:`PROBE_INTERVALS` of ``blocks`` (an
    iterable of int64 log-time arrays), however they are chunked; sorted first (a topic written
    by several writers may step back across blocks)."""
    parts, n = [], 0
    for t in blocks:
        parts.append(np.asarray(t, np.int64))
        n += len(parts[-1])
        if n > PROBE_INTERVALS:
            break
    t = np.sort(np.concatenate(parts)) if parts else np.empty(0, np.int64)
    d = np.diff(t)
    d = d[d > 0][:PROBE_INTERVALS]
    if not len(t):
        raise ServoCliError(f"{path}: topic {topic} has no messages")
    if not len(d):
        raise ServoCliError(f"{path}: too few samples on {topic} to find the sample time "
                            f"({len(t)} sample(s) with {len(np.unique(t))} distinct time(s); need at least 2)")
    return DtProbe(float(np.median(d)) * 1e-9, int(len(d)), "probe")


#: The parameter that limits each estimator's interval, and the limit it gives.
_LIMITS = {"uio": ("k", lambda v: v), "smo": ("smo_k", lambda v: v), "eso": ("p", lambda v: 1.0 / v),
           "ndo": ("L", lambda v: 1.0 / v)}


def interval_limit(estimators, params: dict) -> float:
    """The longest interval every chosen estimator accepts in one step [s]."""
    out = math.inf
    for est in estimators:
        key, dt_max = _LIMITS[est]
        value = params.get(key)
        if value is not None and math.isfinite(value) and value > 0:
            out = min(out, dt_max(value))
    return out


def check_limits(estimators, params: dict, probe: DtProbe, path: str) -> bool:
    """The shared parameter rules (:mod:`servo_cli.common.parameters`) for the chosen
    estimators: their values, then against the sample time; raises naming the option, the
    measured dt and the valid range. Returns True when dt is beyond a limit within
    ``LIMIT_SLACK`` (the replay then takes the per-interval path throughout)."""
    used = {key: params.get(key) for est in estimators for key in REQUIRED[est]}
    check_values(used)
    how = "the log's sample_time metadata" if probe.source == "metadata" else f"median of {probe.intervals} intervals"
    return check_sample_time({_LIMITS[e][0]: params.get(_LIMITS[e][0]) for e in estimators}, probe.dt, how, path)


def split_long_intervals(x, v, u, d, x0: float, v0: float, limit: float):
    """Splits every interval of ``d`` [s] longer than ``limit`` into equal sub-intervals, the
    position and velocity linear across them (from ``x0``, ``v0`` before the first sample) and
    the voltage held. Returns (x, v, u, d, take) with ``take`` the indices of the original
    samples in the split arrays, or ``take = None`` when nothing needed splitting. Each interval
    in the fewest equal parts ``d / m <= limit`` (as computed, so every part is accepted): one of
    at most ``limit`` is not split (exactly ``limit`` included), one of ``2 limit`` in two."""
    m = np.maximum(np.ceil(d / limit), 1).astype(np.int64)  # d / limit may round either way:
    m += d / m > limit  # one part more where d / m rounds above the limit,
    m -= (m > 1) & (d / np.maximum(m - 1, 1) <= limit)  # one fewer where m - 1 parts are within it
    if int(m.max(initial=1)) == 1:
        return x, v, u, d, None
    ends = np.cumsum(m)
    idx = np.repeat(np.arange(len(x)), m)
    frac = (np.arange(int(ends[-1])) - (ends - m)[idx] + 1) / m[idx]
    xp = np.concatenate([[x0], x[:-1]])
    vp = np.concatenate([[v0], v[:-1]])
    xs = xp[idx] + (x - xp)[idx] * frac
    vs = vp[idx] + (v - vp)[idx] * frac
    take = ends - 1
    xs[take], vs[take] = x, v
    return xs, vs, u[idx], (d / m)[idx], take


def regular_or_intervals(d: np.ndarray, dt: float) -> np.ndarray | None:
    """The timing rule of the replay for the intervals ``d`` [s], sample by sample: None when
    every one is within ``REGULAR_TOLERANCE`` of ``dt`` (the fixed-dt path), else a copy of ``d``
    with each interval within it replaced by ``dt`` exactly (the per-interval path, which then
    steps those samples bit for bit as the fixed-dt path does). How a sample is stepped depends
    on its own interval only, never on the other samples of its block."""
    if not len(d):
        return None
    d = np.asarray(d, np.float64)
    lo, hi = float(np.min(d)) / dt, float(np.max(d)) / dt
    if abs(lo - 1) <= REGULAR_TOLERANCE and abs(hi - 1) <= REGULAR_TOLERANCE:
        return None
    return np.where(regular(d / dt), dt, d)


def count_intervals(ratio: np.ndarray, skip_first: bool, forced: bool = False) -> tuple[int, int]:
    """(regular, irregular): how many of the intervals (``ratio`` = interval / dt) are stepped as
    dt and how many with their own length; a gap (over ``GAP_THRESHOLD``) is neither (it is a
    restart, reported as a gap), nor is the first one when ``skip_first`` (the log's or a
    segment's first sample: no interval). ``forced``: every interval its own length (the
    per-interval path throughout)."""
    r = np.asarray(ratio, np.float64)[1:] if skip_first else np.asarray(ratio, np.float64)
    stepped = r <= GAP_THRESHOLD
    if forced:
        return 0, int(np.count_nonzero(stepped))
    reg = int(np.count_nonzero(regular(r) & stepped))
    return reg, int(np.count_nonzero(stepped)) - reg


def regular(ratio: np.ndarray) -> np.ndarray:
    """Which intervals are regular, from their ratio to dt: within ``REGULAR_TOLERANCE`` of 1."""
    return np.abs(ratio - 1) <= REGULAR_TOLERANCE
