"""The position-periodic force ripple ``A_r sin(omega x + phi)``: its spatial frequency from the data.

For a fixed ``omega`` the ripple is linear in ``(A_r cos phi, A_r sin phi)``, the columns
``H sin(omega x)`` and ``H cos(omega x)``. ``omega`` is found by variable projection: the
residual sum of squares of the whole fit (all other parameters refitted) is scanned over a grid
of spatial frequencies, then minimised by golden section around the best grid point. The
scan's sums (``X0^T R``, ``R^T R``, ``R^T y`` of the ripple columns ``R``) come for the whole
grid from one pass over the samples in C++ (``_core.ripple_scan``: interval means of
``exp(i omega x)`` in closed form, 64 frequencies side by side), the refits from them and the
base columns' sums (batched); the golden section evaluates single frequencies the same way.

Grid (unless given): from two periods over the travel, ``4 pi / (max x - min x)``, to the
spatial Nyquist frequency of the motion, ``pi / (v_99 dt)`` (``v_99``: the 99th percentile of
the speed: faster ripple aliases between samples), or where the filter passes a tenth of the
ripple at the median speed ``v_50``, ``omega = 3 / (k v_50)`` (beyond, only the slow samples
near reversals would carry it, and a sinusoid there fits any residual), whichever is lower; a
smaller ``--k`` reaches higher frequencies. Steps of a quarter of the travel's
resolution ``2 pi / (max x - min x)`` (at most ``MAX_GRID`` points).

Without ``--ripple``, :func:`periodicity_warning` runs the same scan on the fitted model's
residual and warns when a sinusoid in position explains a significant share of it: a Wald test
of the two ripple coefficients with the block-robust covariance, at a level corrected for the
number of frequencies scanned (Bonferroni: ``W > 2 ln(100 M)``, M grid points), at least
``MIN_SHARE`` of the residual sum of squares, and the same sinusoid when fitted separately to
the samples moving forward and backward (a ripple depends on the position only; a residual of
the reversals on a repeated trajectory can look periodic in x but differs between directions):
``|c+ - c-| <= DIRECTION_AGREEMENT |c+ + c-|/2``.
"""
from __future__ import annotations

import math

import numpy as np

from servo_cli import _core
from servo_cli.identify.filters import filter_columns
from servo_cli.identify.models import FrictionModel
from servo_cli.identify.regression import solve

MAX_GRID = 2000
#: The grid stops where H passes a tenth of the ripple at the median speed: omega v k = 3.
FILTER_LIMIT = 3.0
MIN_SHARE = 0.01
#: The forward and backward fits of a ripple must agree within this share of its amplitude.
DIRECTION_AGREEMENT = 0.5


def omega_grid(sig, dt: float, k: float, omega_range=None) -> np.ndarray:
    x = sig.position[sig.used]
    travel = float(np.ptp(x)) if len(x) else 0.0
    if travel <= 0:
        return np.empty(0)
    speed = np.abs(sig.velocity[sig.used])
    v99, v50 = (float(np.percentile(speed, 99)), float(np.median(speed))) if omega_range is None else (0.0, 0.0)
    return omega_grid_from(travel, v50, v99, dt, k, omega_range)


def omega_grid_from(travel: float, v50: float, v99: float, dt: float, k: float, omega_range=None) -> np.ndarray:
    """The grid of :func:`omega_grid` from its statistics: the travel of the used rows and the
    median and 99th percentile of their speed (streamed: servo_cli.identify.nonlinear)."""
    if not travel > 0:
        return np.empty(0)
    step = 2 * math.pi / travel / 4
    if omega_range is not None:
        lo, hi = map(float, omega_range)
    else:
        lo = 4 * math.pi / travel
        hi = min(math.pi / max(v99 * dt, 1e-12), FILTER_LIMIT / max(k * v50, 1e-12))
    if hi <= lo:
        return np.empty(0)
    n = min(int((hi - lo) / step) + 1, MAX_GRID)
    return np.linspace(lo, hi, max(n, 2))


class _Scan:
    """RSS of the model plus ripple at any omega, with the base columns' sums computed once;
    the ripple columns' sums for a whole grid of omegas in one pass in C++ (``_core.ripple_scan``)."""

    def __init__(self, model: FrictionModel, sig, k, dt, block, sums_fn) -> None:
        self.sig, self.k, self.dt = sig, k, dt
        base = FrictionModel(model.kind, model.stribeck_velocity, None)
        _, X = sums_fn(base, sig, k, dt, block)
        m = sig.used
        self.X0 = X[m]
        self.y = sig.uf[m]
        self.A0 = self.X0.T @ self.X0
        self.b0 = self.X0.T @ self.y
        self.yty = float(self.y @ self.y)
        theta = np.linalg.lstsq(self.X0, self.y, rcond=None)[0]
        self.rss0 = float(np.sum((self.y - self.X0 @ theta) ** 2))
        self._X = np.ascontiguousarray(X, dtype=np.float64)
        self._uf = np.ascontiguousarray(sig.uf, dtype=np.float64)
        self._used = np.ascontiguousarray(m, dtype=np.uint8)
        self._starts = np.asarray(sig.starts, dtype=np.int64)

    def sums(self, omega0: float, step: float, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``X0^T R`` (count, p, 2), ``R^T R`` (count, 2, 2) and ``R^T y`` (count, 2) of the ripple
        columns ``R = H[interval means of (sin, cos)(omega x)]`` for ``omega0 + j step``."""
        xr, rr, ry = _core.ripple_scan(self.sig.position, self._starts, self._used, self._X, self._uf,
                                       self.k, self.dt, float(omega0), float(step), int(count))
        RR = np.stack([rr[:, [0, 1]], rr[:, [1, 2]]], axis=1)
        return xr, RR, ry

    def _columns(self, omega: float) -> np.ndarray:
        """``H`` of the interval means of sin(omega x), cos(omega x), x linear between samples,
        in closed form (the same columns the model's quadrature gives, to (omega dx)^6), from the
        scan's kernel at one frequency (``_core.ripple_columns``)."""
        return _core.ripple_columns(self.sig.position, np.asarray(self.sig.starts, dtype=np.int64), self.k, self.dt,
                                    float(omega))

    def _solve_sums(self, C: np.ndarray, RR: np.ndarray, Ry: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """RSS and ripple coefficients of the refits for stacks of ripple sums (``C`` (M, p, r),
        ``RR`` (M, r, r), ``Ry`` (M, r)): the minimum-norm least squares of the normal equations
        with their columns scaled to unit diagonal (as ``lstsq``, batched through ``pinv``)."""
        M, p, r = C.shape
        A = np.empty((M, p + r, p + r))
        A[:, :p, :p] = self.A0
        A[:, :p, p:] = C
        A[:, p:, :p] = np.swapaxes(C, 1, 2)
        A[:, p:, p:] = RR
        b = np.concatenate([np.broadcast_to(self.b0, (M, p)), Ry], axis=1)
        scale = np.sqrt(np.einsum("mii->mi", A))
        scale[scale == 0] = 1
        An = A / (scale[:, :, None] * scale[:, None, :])
        pinv = np.linalg.pinv(An, rcond=np.finfo(float).eps * (p + r), hermitian=True)
        sol = np.einsum("mij,mj->mi", pinv, b / scale) / scale
        return self.yty - np.einsum("mi,mi->m", sol, b), sol[:, p:]

    def solve(self, omega: float, per_direction: bool = False) -> tuple[float, np.ndarray]:
        """RSS and the ripple coefficients (cos, sin) at ``omega``; ``per_direction``: separate
        coefficients for v > 0 and v < 0 (cos+, sin+, cos-, sin-)."""
        if not per_direction:
            rss, coef = self._solve_sums(*self.sums(omega, 0.0, 1))
            return float(rss[0]), coef[0]

        def columns(v, x):
            g = np.column_stack([np.sin(omega * x), np.cos(omega * x)])
            return np.hstack([g * (v > 0)[:, None], g * (v < 0)[:, None]])

        R = filter_columns(columns, self.sig.velocity, self.sig.position, self.sig.starts, self.k, self.dt)
        R = R[self.sig.used]
        rss, coef = self._solve_sums((self.X0.T @ R)[None], (R.T @ R)[None], (R.T @ self.y)[None])
        return float(rss[0]), coef[0]

    def rss(self, omega: float) -> float:
        return self.solve(omega)[0]

    def rss_grid(self, grid: np.ndarray) -> np.ndarray:
        """RSS at every omega of an equally spaced grid, one pass over the samples."""
        step = (grid[-1] - grid[0]) / (len(grid) - 1) if len(grid) > 1 else 0.0
        return self._solve_sums(*self.sums(grid[0], step, len(grid)))[0]


def _search(scan: _Scan, grid: np.ndarray) -> float:
    values = scan.rss_grid(grid)
    i = int(np.argmin(values))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    g = (math.sqrt(5) - 1) / 2
    a, b = lo, hi
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = scan.rss(c), scan.rss(d)
    while b - a > 1e-7 * max(abs(b), 1.0):
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = scan.rss(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = scan.rss(d)
    return 0.5 * (a + b)


def find_omega(model: FrictionModel, sig, k, dt, block, omega_range, sums_fn) -> float:
    """The ripple's spatial frequency [rad/m] that minimises the fit's residual."""
    from servo_cli.common.errors import ServoCliError

    grid = omega_grid(sig, dt, k, omega_range)
    if len(grid) < 2:
        raise ServoCliError("--ripple: the motion covers too little travel to find a spatial frequency")
    return _search(_Scan(model, sig, k, dt, block, sums_fn), grid)


def periodicity_warning(model: FrictionModel, sig, k, dt, block, fit, sums_fn) -> str | None:
    """A warning when the residual of ``fit`` is periodic in position (see the module notes)."""
    grid = omega_grid(sig, dt, k)
    if len(grid) < 2 or sig.used.sum() < 10:
        return None
    scan = _Scan(model, sig, k, dt, block, sums_fn)
    omega = _search(scan, grid)
    share = 1 - scan.rss(omega) / scan.rss0 if scan.rss0 > 0 else 0.0
    with_ripple = FrictionModel(model.kind, model.stribeck_velocity, omega)
    rfit = solve(sums_fn(with_ripple, sig, k, dt, block, design=False)[0])
    c = rfit.theta[-2:]
    cov = rfit.cov[-2:, -2:]
    try:
        wald = float(c @ np.linalg.solve(cov, c))
    except np.linalg.LinAlgError:
        return None
    if not (wald > 2 * math.log(100 * len(grid)) and share >= MIN_SHARE):
        return None
    # A ripple is a function of the position alone: fitted separately on the samples moving
    # forward and backward it must agree. A residual tied to the motion (reversals, a repeated
    # trajectory) that happens to look periodic in x does not.
    per = scan.solve(omega, per_direction=True)[1]
    forward, backward = per[:2], per[2:]
    if np.linalg.norm(forward - backward) > DIRECTION_AGREEMENT * 0.5 * np.linalg.norm(forward + backward):
        return None
    amp = math.hypot(*c)
    return (f"the residual is periodic in position: omega = {omega:.6g} rad/m (period {2 * math.pi / omega * 1e3:.4g} mm), "
            f"amplitude {amp:.3g} N, {100 * share:.3g} % of the residual sum of squares; identify with --ripple")
