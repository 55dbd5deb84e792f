"""``identify --position-force PERIOD[:HARMONICS]``: a force periodic in the position (gravity of
a rotary axis, cogging, a linear motor's ripple) as Fourier series in ``x`` (issue 22).

Each requested term ``i`` (period ``P``, ``H`` harmonics, ``w = 2 pi / P``) adds the columns
``sin(n w x)``, ``cos(n w x)``, ``n = 1 .. H`` to ``F_model`` (:class:`.models.FrictionModel`,
``position_force``): linear for a fixed period, so the term works in the streaming linear fit,
with ``--combine`` and in the nonlinear models' passes. Reported per harmonic as
``A_n sin(n w x + phi_n)`` (``A_n cos phi_n``, ``A_n sin phi_n`` the fitted coefficients; the
standard errors of ``A_n`` and ``phi_n`` by the delta method, their intervals with the
systematic part of :mod:`.uncertainty`).

This module holds what is particular to the term:

- :func:`search_period` (``auto``): the base period by variable projection, the residual sum
  of squares of the whole fit (every other column and all ``H`` harmonics refitted) over a grid
  of base frequencies from one period over the travel (``2 pi / travel``) to where the highest
  harmonic reaches the lower of the motion's spatial Nyquist frequency and the filter's reach
  (the ripple grid's bounds, :func:`.ripple.omega_grid_from`, divided by ``H``), in steps of
  ``2 pi / (4 H travel)``, then golden section; on the log's head (signals in memory), with the
  period's block-robust standard error there (:func:`period_stderr`);
- :func:`check_terms`: the harmonic bound (the highest harmonic's spatial period ``P/H`` must
  hold at least ``MIN_SAMPLES_PER_HARMONIC`` samples at the median speed: a one-line error), a
  harmonic beyond the filter's reach (``n w v_50 k > FILTER_LIMIT``: a warning) and the covered
  periods (``travel / P < 1``: the coefficients are not separable from the offset and the
  rest: a warning);
- :func:`terms_of`: the identified terms (:class:`servo_cli.common.position_force.PositionForceTerm`)
  with their intervals, for ``--json`` and the model file.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from servo_cli.common.errors import ServoCliError
from servo_cli.common.position_force import Harmonic, PositionForceSpec, PositionForceTerm, parse_spec
from servo_cli.identify.filters import filter_columns
from servo_cli.identify.golden import golden_minimum
from servo_cli.identify.models import FrictionModel
from servo_cli.identify.ripple import FILTER_LIMIT, MAX_GRID

#: The highest harmonic's spatial period must hold at least this many samples at the median speed.
MIN_SAMPLES_PER_HARMONIC = 2.0


def specs_of(values) -> tuple[PositionForceSpec, ...]:
    """The ``--position-force`` requests (texts or :class:`PositionForceSpec`), parsed."""
    return tuple(v if isinstance(v, PositionForceSpec) else parse_spec(v) for v in values or ())


def spec_text(spec: PositionForceSpec) -> str:
    return f"{'auto' if spec.auto else f'{spec.period:g}'}:{spec.harmonics}"


def check_terms(specs, terms: tuple[tuple[float, int], ...], travel: float, v50: float, dt: float,
                k: float, velocity_unit: str = "per s") -> list[str]:
    """The harmonic bound (raises :class:`ServoCliError`) and the warnings of the terms: a
    harmonic beyond the filter's reach, a log covering less than one period."""
    warnings = []
    for spec, (period, harmonics) in zip(specs, terms):
        text = spec_text(spec)
        per_period = period / max(v50 * dt, 1e-300)  # samples per period at the median speed
        need = MIN_SAMPLES_PER_HARMONIC * harmonics
        if per_period < need:
            most = int(per_period // MIN_SAMPLES_PER_HARMONIC)
            advice = (f"use at most {most} harmonic{'s' if most > 1 else ''}" if most >= 1 else
                      "the period is too short for this log's speed and sample rate")
            raise ServoCliError(
                f"--position-force {text}: {harmonics} harmonic{'s need' if harmonics > 1 else ' needs'} at least "
                f"{need:g} samples per period; the log has {per_period:.3g} (median speed {v50:.3g} {velocity_unit}, "
                f"dt {dt:g} s; the highest harmonic's period {period / harmonics:.4g} must hold "
                f"{MIN_SAMPLES_PER_HARMONIC:g} samples): {advice}")
        omega = 2 * math.pi / period
        beyond = [n for n in range(1, harmonics + 1) if n * omega * v50 * k > FILTER_LIMIT]
        if beyond:
            warnings.append(
                f"--position-force {text}: harmonic{'s' if len(beyond) > 1 else ''} {_ranges(beyond)} beyond the "
                f"filter's reach (n w v_50 k > {FILTER_LIMIT:g} at the median speed {v50:.3g} {velocity_unit}, k = {k:g} s: "
                f"H passes under a tenth of it; only the slow samples carry it): a smaller --k reaches further")
        covered = travel / period
        if covered < 1:
            warnings.append(
                f"--position-force {text}: the log covers {covered:.3g} of the period {period:.6g} (travel "
                f"{travel:.4g}): less than one period, so its coefficients are not identifiable separately from "
                f"the offset and the other columns (a polynomial in x over the travel fits as well); the "
                f"intervals say how little is known")
    return warnings


def _ranges(ns: list[int]) -> str:
    return f"{ns[0]}" if len(ns) == 1 else f"{ns[0]}..{ns[-1]}" if ns == list(range(ns[0], ns[-1] + 1)) else \
        ", ".join(map(str, ns))


def period_grid(travel: float, v50: float, v99: float, dt: float, k: float, harmonics: int) -> np.ndarray:
    """Base spatial frequencies of the ``auto`` search: from ``2 pi / travel`` to the ripple
    grid's upper bound over ``harmonics``, in steps of ``2 pi / (4 harmonics travel)``."""
    if not travel > 0:
        return np.empty(0)
    lo = 2 * math.pi / travel
    hi = min(math.pi / max(v99 * dt, 1e-12), FILTER_LIMIT / max(k * v50, 1e-12)) / harmonics
    step = 2 * math.pi / travel / (4 * harmonics)
    if hi <= lo:
        return np.empty(0)
    n = min(int((hi - lo) / step) + 1, MAX_GRID)
    return np.linspace(lo, hi, max(n, 2))


class _Projection:
    """RSS of the fit with one more position-force term of base frequency ``w`` (its ``H``
    harmonics refitted with every other column), the other columns' sums computed once."""

    def __init__(self, model: FrictionModel, sig, k, dt, block, sums_fn, harmonics: int) -> None:
        self.sig, self.k, self.dt, self.harmonics = sig, k, dt, harmonics
        _, X = sums_fn(model, sig, k, dt, block)
        m = sig.used
        self.X0, self.y = X[m], sig.uf[m]
        self.A0, self.b0, self.yty = self.X0.T @ self.X0, self.X0.T @ self.y, float(self.y @ self.y)

    def columns(self, omega: float) -> np.ndarray:
        term = FrictionModel("coulomb", position_force=((2 * math.pi / omega, self.harmonics),))
        # the term's columns only (the coulomb ones dropped), filtered as the identification's
        return filter_columns(term, self.sig.velocity, self.sig.position, self.sig.starts, self.k, self.dt,
                              self.sig.time)[:, 2:]

    def rss(self, omega: float) -> float:
        R = self.columns(omega)[self.sig.used]
        p, r = self.X0.shape[1], R.shape[1]
        A = np.empty((p + r, p + r))
        A[:p, :p] = self.A0
        A[:p, p:] = self.X0.T @ R
        A[p:, :p] = A[:p, p:].T
        A[p:, p:] = R.T @ R
        b = np.concatenate([self.b0, R.T @ self.y])
        scale = np.sqrt(np.diag(A))
        scale[scale == 0] = 1
        sol = np.linalg.pinv(A / np.outer(scale, scale), rcond=1e-12, hermitian=True) @ (b / scale) / scale
        return float(self.yty - sol @ b)


def search_period(model: FrictionModel, sig, k, dt, block, sums_fn, harmonics: int, grid: np.ndarray) -> float:
    """The base period [m or rad] that minimises the fit's residual with ``harmonics`` harmonics
    (variable projection on the signals ``sig``: the grid, then golden section between the best
    point's neighbours)."""
    proj = _Projection(model, sig, k, dt, block, sums_fn, harmonics)
    values = np.array([proj.rss(w) for w in grid])
    i = int(np.argmin(values))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    return 2 * math.pi / golden_minimum(proj.rss, lo, hi, atol=1e-7, rtol=1e-7)


#: Relative step of the central difference of the columns in the base frequency.
_DIFF_STEP = 1e-5


def period_stderr(model: FrictionModel, sig, k, dt, block, sums_fn, period: float, harmonics: int) -> float:
    """The block-robust standard error of a searched period on the rows it was searched on: the
    sandwich of ``[X0, R(w), J]`` (``J = sum_n c_n dS_n/dw + s_n dC_n/dw``, the prediction's
    derivative in the base frequency, the columns' derivative by a central difference), blocks
    as the fit's; ``se(P) = 2 pi / w^2 se(w)``. NaN with fewer than 3 blocks."""
    proj = _Projection(model, sig, k, dt, block, sums_fn, harmonics)
    w = 2 * math.pi / period
    R = proj.columns(w)[sig.used]
    dR = (proj.columns(w * (1 + _DIFF_STEP)) - proj.columns(w * (1 - _DIFF_STEP)))[sig.used] / (2 * w * _DIFF_STEP)
    X = np.hstack([proj.X0, R])
    theta = np.linalg.lstsq(X, proj.y, rcond=None)[0]
    coef = theta[proj.X0.shape[1]:]
    # S_n (sin column) carries c_n, C_n (cos column) s_n: the columns alternate sin, cos
    J = dR @ coef
    Z = np.hstack([X, J[:, None]])
    e = proj.y - X @ theta
    ids = np.floor(sig.time[sig.used] / block).astype(np.int64)
    _, inverse = np.unique(ids, return_inverse=True)
    G = int(inverse.max()) + 1 if len(inverse) else 0
    if G < 3:
        return math.nan
    scores = np.zeros((G, Z.shape[1]))
    np.add.at(scores, inverse, Z * e[:, None])
    scale = np.sqrt(np.sum(Z * Z, axis=0))
    scale[scale == 0] = 1
    Ainv = np.linalg.pinv((Z.T @ Z) / np.outer(scale, scale), hermitian=True) / np.outer(scale, scale)
    cov = G / (G - 1) * Ainv @ (scores.T @ scores) @ Ainv
    return float(2 * math.pi / w**2 * math.sqrt(max(cov[-1, -1], 0.0)))


def resolve_auto(specs, base: FrictionModel, sig, k, dt, block, sums_fn, travel: float, v50: float,
                 v99: float, errors: dict | None = None) -> tuple[PositionForceSpec, ...]:
    """The specs with every ``auto`` period found (:func:`search_period`, one term after the other,
    each with the fixed terms and the terms found before it in the fit); ``errors`` (when
    given) gets each found term's index -> :func:`period_stderr`."""
    fixed = [(s.period, s.harmonics) for s in specs if not s.auto]
    out = []
    for s in specs:
        if not s.auto:
            out.append(s)
            continue
        grid = period_grid(travel, v50, v99, dt, k, s.harmonics)
        if len(grid) < 2:
            raise ServoCliError(f"--position-force {spec_text(s)}: the motion covers too little travel "
                                f"({travel:.4g}) to search a period")
        model = dataclasses.replace(base, position_force=tuple(fixed))
        period = search_period(model, sig, k, dt, block, sums_fn, s.harmonics, grid)
        if errors is not None:
            errors[len(out)] = period_stderr(model, sig, k, dt, block, sums_fn, period, s.harmonics)
        fixed.append((period, s.harmonics))
        out.append(dataclasses.replace(s, period=period))
    return tuple(out)


def terms_of(specs, model: FrictionModel, values: dict, errors: dict, intervals: dict,
             travel: float, period_errors: dict | None = None) -> list[PositionForceTerm]:
    """The identified terms, each harmonic with its standard errors and total 95 % intervals
    (``Harmonic.extra``), each term with ``covered_periods`` (and ``auto`` when searched)."""
    out = []
    for i, (spec, (period, harmonics)) in enumerate(zip(specs, model.position_force)):
        hs = []
        for n in range(1, harmonics + 1):
            key = f"position_force_{i + 1}_{n}"
            amp, phase = values[f"{key}_amplitude"], values[f"{key}_phase"]
            lo, hi = intervals[f"{key}_amplitude"]
            plo, phi = intervals[f"{key}_phase"]
            hs.append(Harmonic(n, amp, phase, {
                "amplitude_interval95": [max(lo, 0.0), hi], "phase_interval95": [plo, phi],
                "amplitude_stderr": errors[f"{key}_amplitude"], "phase_stderr": errors[f"{key}_phase"]}))
        extra = {"covered_periods": travel / period}
        if spec.auto:
            extra["auto"] = True
            extra["period_stderr"] = (period_errors or {}).get(i, math.nan)
        out.append(PositionForceTerm(period, tuple(hs), extra))
    return out
