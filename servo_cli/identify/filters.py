"""The identification filters, streamed chunk by chunk: nothing is differentiated.

Per sample ``n`` of a log (position ``x``, voltage ``u[n-1]`` held over the interval ending at
``n``, docs/design.md), with ``H = 1/(ks+1)^2`` (the position UIO's double-pole chains,
``DoublePoleFilter`` in C++, exact discretisation):

- ``acc = s^2 H x``, ``vel = s H x`` (position linear between samples), ``uf = H u`` (held);
- a velocity estimate for the friction regressors, ``v = s/(k_v s+1)^2 x`` with ``k_v = dt``
  (a filter too; its group delay ``2 k_v`` is removed by reading it two samples later, so
  ``v[n]`` is the estimate at ``t_n``; the last two samples of a segment are dropped);
- the friction columns ``g(v, x)`` of the model as their means over each sample interval
  (v and x taken linear between samples; the interval is split where v changes sign, so the
  jump of ``sign(v)`` at a reversal lands where it happens; 3-point Gauss-Legendre on each
  part, exact for the piecewise-linear columns), filtered by ``H`` with the mean held over the
  interval (zero-order hold, as the voltage);
- the low-speed weight ``w = H[1(|v| < v_min)]``: the share of a filtered sample that comes from
  input where the friction model is invalid (near zero velocity; docs/identify.md).

A sample is used when it is at least ``8 k`` after the start of its segment (the filters start
at rest, the axis may not) and ``w <= max_low_weight``. A segment ends at a gap (interval over
1.5 dt) or a bad (non-finite) sample; the filters restart after it.

Timing (the rule of the replay, :mod:`servo_cli.replay.timing`, sample by sample): an interval
within ``REGULAR_TOLERANCE`` (0.1 %) of ``dt`` is filtered with the coefficients of ``dt``; any
other with its own (every chain discretised exactly over that interval, the position linear and
the voltage and the columns held across it, as the estimators' ``step(sample, dt)``). A chunk of
regular intervals only runs the fixed-dt path, any other the per-interval path with its regular
intervals set to ``dt`` (bit for bit the same steps), so the filters do not depend on how the log
is chunked. The interval of a segment's first sample carries no motion (the chains start at rest
there) and counts as ``dt``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from servo_cli import _core
from servo_cli.identify.models import FrictionModel
from servo_cli.replay.choose_k import WARMUP_K
from servo_cli.replay.min_speed import VELOCITY_K_SAMPLES
from servo_cli.replay.timing import REGULAR_TOLERANCE, count_intervals, regular_or_intervals  # noqa: F401 (identify's users import it here)

#: Samples of look-ahead that align the velocity estimate (group delay 2 k_v, k_v = dt: the
#: filter constant VELOCITY_K_SAMPLES of servo_cli.replay.min_speed, in sample times).
LOOKAHEAD = 2 * VELOCITY_K_SAMPLES
#: A segment's first WARMUP_K * k seconds are not used (filters settling): the constant of
#: :mod:`servo_cli.replay.choose_k` (which weighs the same filters).
#: A filtered sample is used when at most this share of its weight comes from low-speed input.
MAX_LOW_WEIGHT = 0.1


@dataclass
class Rows:
    """Filtered signals of consecutive samples (one segment's part of a chunk)."""

    time: np.ndarray  # s since the log's first sample
    position: np.ndarray  # x at the sample [m]
    velocity: np.ndarray  # the aligned velocity estimate v [m/s]
    acc: np.ndarray  # s^2 H x
    vel: np.ndarray  # s H x
    uf: np.ndarray  # H u
    columns: np.ndarray  # H g(v, x), shape (N, m)
    used: np.ndarray  # bool: enters the regression
    restart: bool  # True when these rows start a new segment
    used_strict: np.ndarray | None = None  # bool: enters the stricter selection (sensitivity check)
    intervals: np.ndarray | None = None  # [s] the interval ending at each row, when filtered per interval
    low_weight: np.ndarray | None = None  # H[1(|v| < v_min)]: the share of each row's weight from low speed

    def head(self, n: int) -> "Rows":
        """The first ``n`` rows."""
        return Rows(time=self.time[:n], position=self.position[:n], velocity=self.velocity[:n], acc=self.acc[:n],
                    vel=self.vel[:n], uf=self.uf[:n], columns=self.columns[:n], used=self.used[:n],
                    restart=self.restart, used_strict=None if self.used_strict is None else self.used_strict[:n],
                    intervals=None if self.intervals is None else self.intervals[:n],
                    low_weight=None if self.low_weight is None else self.low_weight[:n])


class SignalFilters:
    """Streams chunks of (time, position, held voltage) through the filters of one segment at a
    time; :meth:`push` returns the :class:`Rows` ready so far, :meth:`restart` ends a segment."""

    def __init__(self, model: FrictionModel, *, k: float, dt: float, min_speed: float,
                 max_low_weight: float = MAX_LOW_WEIGHT, strict: tuple[float, float] | None = None,
                 velocity_samples: int = VELOCITY_K_SAMPLES) -> None:
        self.model, self.k, self.dt = model, k, dt
        #: The velocity estimate's k_v = velocity_samples dt, aligned 2 velocity_samples later.
        self.velocity_samples = int(velocity_samples)
        self.lookahead = 2 * self.velocity_samples
        self.min_speed, self.max_low_weight = min_speed, max_low_weight
        #: (min_speed, max_low_weight) of a stricter selection, marked in ``Rows.used_strict``.
        self.strict = strict
        self.columns = len(model.friction_names())
        self.warmup = int(np.ceil(WARMUP_K * k / dt))
        self._new_segment = True
        #: Samples filtered on each timing path.
        self.path_samples = {"fixed-dt": 0, "per-interval": 0}
        self._make()

    def _make(self) -> None:
        # The chains (C++, _core.IdentificationChains, DoublePoleChain each): position x,
        # k, held linear (s H x, s^2 H x); velocity estimate x, k_v = dt, linear (s/(k_v s+1)^2 x);
        # voltage u, k, zero hold (H u); the columns g, k, zero hold (H g); the low-speed
        # weight, k, linear (H 1(|v| < v_min)).
        self.chains = _core.IdentificationChains(self.k, self.dt, self.columns, self.velocity_samples * self.dt)
        self._pending: dict[str, np.ndarray] | None = None
        self._since_start = 0
        self._first = True  # the regressor filters start at the first row
        self._started = False  # the position filters start at the first sample
        self._last_vx: tuple[float, float] | None = None
        self._last_time: float | None = None

    def restart(self) -> None:
        """Ends the segment: its last ``lookahead`` samples are dropped, the filters restart."""
        self._make()
        self._new_segment = True

    def push(self, time: np.ndarray, x: np.ndarray, u_held: np.ndarray) -> Rows | None:
        """Filters consecutive samples of one segment (``u_held[n]`` = voltage held over the
        interval ending at sample ``n``)."""
        if not len(x):
            return None
        if not self._started:  # at rest at the segment's first position
            self.chains.reset_position(float(x[0]))
            self._started = True
        d = np.diff(time, prepend=self.dt if self._last_time is None else self._last_time)
        first = self._last_time is None
        if first:
            d[0] = self.dt  # the segment's first sample: the chains rest there
        self._last_time = float(time[-1])
        intervals = self._intervals(d)
        fixed, varying = count_intervals(d / self.dt, first)  # per sample, whatever the chunks
        self.path_samples["fixed-dt"] += fixed
        self.path_samples["per-interval"] += varying
        acc, vel, uf, vest = self.chains.front(x, u_held, intervals)
        new = {"time": time, "x": x, "acc": acc, "vel": vel, "uf": uf, "v": vest, "d": d}
        if self._pending is not None:
            new = {key: np.concatenate([self._pending[key], val]) for key, val in new.items()}
        n = len(new["x"]) - self.lookahead
        if n <= 0:
            self._pending = new
            return None
        self._pending = {key: val[n:] for key, val in new.items()}
        v = new["v"][self.lookahead:self.lookahead + n]
        xs = new["x"][:n]
        v0, x0 = self._last_vx if self._last_vx is not None else (float(v[0]), float(xs[0]))
        g = model_interval_means(self.model, np.r_[v0, v], np.r_[x0, xs])
        self._last_vx = (float(v[-1]), float(xs[-1]))
        if self._first:
            self.chains.reset_columns(g[0], 1.0)  # the start counts as low speed: excluded until it decays
            self._first = False
        row_intervals = self._intervals(new["d"][:n])
        out = self.chains.back(g, v, self.min_speed, row_intervals, None if self.strict is None else self.strict[0])
        cols, w = out[0], out[1]
        index = self._since_start + np.arange(n)
        self._since_start += n
        warm = index >= self.warmup
        used = warm & (w <= self.max_low_weight)
        used_strict = None if self.strict is None else warm & (out[2] <= self.strict[1])
        restart, self._new_segment = self._new_segment, False
        return Rows(time=new["time"][:n], position=xs, velocity=v, acc=new["acc"][:n], vel=new["vel"][:n],
                    uf=new["uf"][:n], columns=cols.reshape(n, self.columns), used=used, restart=restart,
                    used_strict=used_strict, intervals=row_intervals, low_weight=w)


    def _intervals(self, d: np.ndarray) -> np.ndarray | None:
        """None (the fixed-dt path) when every interval is within REGULAR_TOLERANCE of dt,
        else the intervals, those within it set to dt (:func:`regular_or_intervals`)."""
        return regular_or_intervals(d, self.dt)


_GL_NODES = np.array([-math.sqrt(0.6), 0.0, math.sqrt(0.6)])
_GL_WEIGHTS = np.array([5.0, 8.0, 5.0]) / 9.0


def interval_means(fn: Callable[[np.ndarray, np.ndarray], np.ndarray], v: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Means of the columns ``fn(v, x)`` over the N intervals between N+1 samples, v and x linear
    in between; an interval where v changes sign is split at the crossing (sign(v) jumps
    there), each part integrated by 3-point Gauss-Legendre. Returns shape (N, m)."""
    v0, v1, x0, x1 = v[:-1], v[1:], x[:-1], x[1:]
    with np.errstate(invalid="ignore", divide="ignore"):
        theta = np.where(v0 * v1 < 0, v0 / (v0 - v1), 1.0)
    parts = []
    for lo, width in ((np.zeros_like(theta), theta), (theta, 1.0 - theta)):
        s = lo[:, None] + width[:, None] * (_GL_NODES + 1.0) / 2.0  # (N, 3) in [0, 1]
        vs = v0[:, None] + (v1 - v0)[:, None] * s
        xs = x0[:, None] + (x1 - x0)[:, None] * s
        g = fn(vs.ravel(), xs.ravel()).reshape(len(v0), 3, -1)
        parts.append(width[:, None] * np.einsum("j,njm->nm", _GL_WEIGHTS, g) / 2.0)
    return parts[0] + parts[1]


def model_interval_means(model: FrictionModel, v: np.ndarray, x: np.ndarray) -> np.ndarray:
    """``interval_means(model.regressors, v, x)``, computed in C++ (``_core.friction_interval_means``:
    the same arithmetic in the same order; tests/identify/test_identify_kernels.py), except the
    position-force columns, whose means are in closed form there (``sin(n w xm) sinc(n w dx/2)``,
    where Gauss-Legendre is within ``(n w dx)^6`` of it)."""
    xs = model.stribeck_velocity if model.kind == "stribeck" else 0.1
    return _core.friction_interval_means(model.kind, v, x, xs, model.ripple_omega,
                                         model.position_force_omegas() or None)


def filter_columns(fn: FrictionModel | Callable[[np.ndarray, np.ndarray], np.ndarray], v: np.ndarray,
                   x: np.ndarray, starts: np.ndarray, k: float, dt: float,
                   time: np.ndarray | None = None) -> np.ndarray:
    """``H`` of the interval means of ``fn(v, x)`` per segment (``starts``: first row of each
    segment), as :class:`SignalFilters` computes them: for in-memory refits. ``fn``: a
    :class:`FrictionModel` (its columns, means in C++) or any function of ``(v, x)``.
    ``time``: the rows' times [s], for the per-interval path of irregular logs (None: every
    interval ``dt``), by the per-sample rule of :class:`SignalFilters`."""
    means = ((lambda vv, xx: model_interval_means(fn, vv, xx)) if isinstance(fn, FrictionModel)
             else (lambda vv, xx: interval_means(fn, vv, xx)))
    out = None
    edges = list(starts) + [len(v)]
    for s0, s1 in zip(edges[:-1], edges[1:]):
        if s1 <= s0:
            continue
        g = means(np.r_[v[s0], v[s0:s1]], np.r_[x[s0], x[s0:s1]])
        if out is None:
            out = np.zeros((len(v), g.shape[1]))
        f = _core.IdentificationChains(k, dt, g.shape[1])  # its column chains: H, held
        f.reset_columns(g[0], 0.0)
        intervals = None
        if time is not None:
            d = np.diff(time[s0:s1], prepend=time[s0] - dt)
            intervals = regular_or_intervals(d, dt)
        out[s0:s1] = f.back(g, np.zeros(s1 - s0), 0.0, intervals)[0]
    return out


#: The speed histogram of the used rows: log10 bins.
SPEED_BINS_PER_DECADE = 1000
SPEED_DECADES = (-9, 3)


class SpeedHistogram:
    """Travel and speed percentiles of the used rows, streamed."""

    def __init__(self) -> None:
        self.lo, self.hi = SPEED_DECADES
        self.counts = np.zeros((self.hi - self.lo) * SPEED_BINS_PER_DECADE + 2, np.int64)
        self.x_min, self.x_max = math.inf, -math.inf

    def add(self, rows: Rows) -> None:
        m = rows.used
        if not m.any():
            return
        x = rows.position[m]
        self.x_min = min(self.x_min, float(np.min(x)))
        self.x_max = max(self.x_max, float(np.max(x)))
        s = np.abs(rows.velocity[m])
        with np.errstate(divide="ignore", invalid="ignore"):
            idx = np.floor((np.log10(s) - self.lo) * SPEED_BINS_PER_DECADE) + 1
        idx = np.clip(np.nan_to_num(idx, nan=0.0, neginf=0.0, posinf=len(self.counts) - 1), 0, len(self.counts) - 1)
        self.counts += np.bincount(idx.astype(np.int64), minlength=len(self.counts))

    @property
    def travel(self) -> float:
        return self.x_max - self.x_min if self.x_max >= self.x_min else 0.0

    def percentile(self, q: float) -> float:
        """``np.percentile``'s (linear) q-th percentile, to a bin (geometric within it)."""
        n = int(self.counts.sum())
        if n == 0:
            return 0.0
        rank = (n - 1) * q / 100.0
        c = np.cumsum(self.counts)
        i = int(np.searchsorted(c, rank, side="right"))
        i = min(i, len(c) - 1)
        below = int(c[i - 1]) if i > 0 else 0
        frac = min(max((rank - below + 0.5) / max(int(self.counts[i]), 1), 0.0), 1.0)
        if i == 0:
            return 0.0
        lower = 10.0 ** (self.lo + (i - 1) / SPEED_BINS_PER_DECADE)
        return lower * 10.0 ** (frac / SPEED_BINS_PER_DECADE)
