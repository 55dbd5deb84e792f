"""Estimation and tracking metrics over a time window."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np



def sum_of_squares(x: np.ndarray) -> float:
    """``sum(x_i^2)`` of a 1-D array, single-threaded and so the same bits on every machine and
    worker (``np.dot`` hands long vectors to a multi-threaded BLAS: its last bit then depends on
    the thread count, and on a loaded machine the threads cost milliseconds per call)."""
    return float(np.einsum("i,i->", x, x))


@dataclass(frozen=True)
class EstimatorMetrics:
    """rms and max of ``F - F_hat`` over the window [N]."""

    rms: float
    max: float

    def as_dict(self) -> dict[str, float | None]:
        """JSON-ready: a value over an empty window is ``None``."""
        return {"rms": _finite_or_none(self.rms), "max": _finite_or_none(self.max)}


@dataclass(frozen=True)
class Metrics:
    """Metrics of a run over ``t >= t_min``.

    Attributes
    ----------
    tracking_rms, tracking_max : float
        rms and max of ``|x1 - x1d|`` [m] (absent, ``nan``, when the run has no reference).
    estimators : dict
        Estimator name -> :class:`EstimatorMetrics`.
    t_min : float
        Start of the window [s].
    samples : int
        Samples in the window.
    """

    tracking_rms: float
    tracking_max: float
    estimators: dict[str, EstimatorMetrics]
    t_min: float
    samples: int

    def as_dict(self) -> dict:
        """JSON-ready: ``tracking_rms``/``tracking_max`` of ``e = x1 - x1d`` [m] and, per
        estimator, ``rms``/``max`` of ``F - F_hat`` [N]; a value over an empty window is ``None``."""
        out: dict = {"tracking_rms": _finite_or_none(self.tracking_rms), "tracking_max": _finite_or_none(self.tracking_max)}
        for name, m in self.estimators.items():
            out[name] = m.as_dict()
        return out


def worse(a: float, b: float) -> float:
    """The larger of two errors, NaN if either is NaN: ``max(0.0, nan)`` is 0.0 in Python
    (``nan > 0.0`` is false), which once reported an all-NaN run's error as 0 (issue 21)."""
    return a if (a != a or a >= b) else b  # noqa: PLR0124 - a != a: NaN


def _finite_or_none(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _rms_max(x: np.ndarray) -> tuple[float, float]:
    if x.size == 0:
        return float("nan"), float("nan")
    return float(np.sqrt(np.mean(np.square(x)))), float(np.max(np.abs(x)))


def compute_metrics(
    time: np.ndarray,
    force: np.ndarray,
    estimates: Mapping[str, np.ndarray],
    tracking_error: np.ndarray | None = None,
    t_min: float = 0.1,
) -> Metrics:
    """rms and max of ``F - F_hat`` per estimator (and of the tracking error) for ``t >= t_min``."""
    time = np.asarray(time)
    window = time >= t_min
    est = {}
    for name, f_hat in estimates.items():
        est[name] = EstimatorMetrics(*_rms_max(np.asarray(force)[window] - np.asarray(f_hat)[window]))
    if tracking_error is None:
        t_rms = t_max = float("nan")
    else:
        t_rms, t_max = _rms_max(np.asarray(tracking_error)[window])
    return Metrics(t_rms, t_max, est, float(t_min), int(np.count_nonzero(window)))


class StreamingMetrics:
    """The same metrics as :func:`compute_metrics`, accumulated block by block (flat memory)."""

    def __init__(self, estimators, t_min: float = 0.1) -> None:
        self.t_min = float(t_min)
        self.names = tuple(estimators)
        self._sq = dict.fromkeys(self.names, 0.0)
        self._max = dict.fromkeys(self.names, 0.0)
        self._track_sq = 0.0
        self._track_max = 0.0
        self._n = 0

    def add(self, block: Mapping[str, np.ndarray]) -> None:
        w = np.asarray(block["time"]) >= self.t_min
        n = int(np.count_nonzero(w))
        if n == 0:
            return
        self._n += n
        force = np.asarray(block["force"])[w]
        for name in self.names:
            e = force - np.asarray(block[name])[w]
            self._sq[name] += sum_of_squares(e)
            self._max[name] = worse(self._max[name], float(np.max(np.abs(e))))
        te = np.asarray(block["tracking_error"])[w]
        self._track_sq += sum_of_squares(te)
        self._track_max = worse(self._track_max, float(np.max(np.abs(te))))

    def result(self) -> Metrics:
        if self._n == 0:
            nan = float("nan")
            return Metrics(nan, nan, {k: EstimatorMetrics(nan, nan) for k in self.names}, self.t_min, 0)
        est = {k: EstimatorMetrics(float(np.sqrt(self._sq[k] / self._n)), self._max[k]) for k in self.names}
        return Metrics(float(np.sqrt(self._track_sq / self._n)), self._track_max, est, self.t_min, self._n)
