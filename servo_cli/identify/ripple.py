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
residual and warns when a sinusoid in position explains a significant share of it, at a stated
false-alarm rate ``FALSE_ALARM`` (1 %) on residuals without ripple:

- the test: for every grid frequency, the restricted (no-ripple) scores of the two ripple
  coefficients per block, ``u_b = (R_b - X0_b Gamma)^T e0_b`` (:func:`_block_scores`), the
  self-normalised statistic ``T = S^T V^-1 S`` (``S = sum_b u_b``, ``V = sum_b u_b u_b^T``),
  its maximum over the grid, and the p-value of that maximum under sign flips of the blocks
  (:func:`scan_max_test`; all ``2^(G-1)`` patterns for few blocks). Under the null (blocks
  independent, scores symmetric) the flips leave the distribution unchanged, so the level holds
  for any number of blocks and frequencies. (The former rule, a chi^2_2 Wald threshold
  ``2 ln(100 M)`` with the block covariance, is anti-conservative with few blocks: that
  covariance is an average of G outer products, and at the tail the Bonferroni level asks for,
  1e-5, its noise dominates: 7 % false alarms at 10 blocks.)
- at least ``MIN_SHARE`` of the residual sum of squares;
- a function of the position alone: the sinusoid fitted separately to the samples moving forward
  and backward agrees (``|c+ - c-| <= DIRECTION_AGREEMENT |c+ + c-| / 2``), and so do the fits on
  the samples faster and slower than the median speed (``SPEED_AGREEMENT``). On a repeated
  trajectory (a sine) any function of the speed is a function of x; the residual of the
  reversals (a few samples each at 1 kHz, deterministic, the same in every period) is
  significant and periodic-looking, but lives in the slow samples only.
"""
from __future__ import annotations

import dataclasses
import math

import numpy as np

from servo_cli import _core
from servo_cli.common.units import LINEAR, AxisUnits
from servo_cli.identify.filters import filter_columns
from servo_cli.identify.golden import golden_minimum
from servo_cli.identify.models import FrictionModel

MAX_GRID = 2000
#: The grid stops where H passes a tenth of the ripple at the median speed: omega v k = 3.
FILTER_LIMIT = 3.0
MIN_SHARE = 0.01
#: The forward and backward fits of a ripple must agree within this share of its amplitude.
DIRECTION_AGREEMENT = 0.5
#: The fits on the samples faster and slower than the median speed must agree within this
#: (looser: the filter attenuates a ripple at speed, the fast samples' fit is the noisier).
SPEED_AGREEMENT = 1.0
#: The check's false-alarm rate on a residual without ripple (the scan-max test's level).
FALSE_ALARM = 0.01
#: Sign-flip patterns of the scan-max null (all 2^(G-1) of them when fewer).
FLIPS = 1999
#: Each block's ripple scores are scanned from this many k before its first row.
WARMUP_K_SCORES = 16.0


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
        base = dataclasses.replace(model, ripple_omega=None)  # the position-force columns kept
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

    def solve_split(self, omega: float, rows: np.ndarray) -> np.ndarray:
        """The ripple coefficients at ``omega`` fitted separately on two sets of the used rows
        (``rows`` True / False; the filtered columns split, so a ripple gives the same
        coefficients on both): (cos_true, sin_true, cos_false, sin_false)."""
        R = self._columns(omega)[self.sig.used]
        sel = rows[self.sig.used][:, None]
        R = np.hstack([R * sel, R * ~sel])
        return self._solve_sums((self.X0.T @ R)[None], (R.T @ R)[None], (R.T @ self.y)[None])[1][0]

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
    return golden_minimum(scan.rss, lo, hi, atol=1e-7, rtol=1e-7)


def find_omega(model: FrictionModel, sig, k, dt, block, omega_range, sums_fn) -> float:
    """The ripple's spatial frequency [rad/m] that minimises the fit's residual."""
    from servo_cli.common.errors import ServoCliError

    grid = omega_grid(sig, dt, k, omega_range)
    if len(grid) < 2:
        raise ServoCliError("--ripple: the motion covers too little travel to find a spatial frequency")
    return _search(_Scan(model, sig, k, dt, block, sums_fn), grid)


def _block_scores(scan: _Scan, grid: np.ndarray, block: float) -> np.ndarray:
    """The restricted (no-ripple) score of the two ripple coefficients per block and grid
    frequency, the base columns partialled out: ``u_b(omega) = (R_b - X0_b Gamma)^T e0_b``
    with ``e0`` the base fit's residual and ``Gamma = A0^+ X0^T R``; shape (G, M, 2).

    ``R_b^T e0_b`` comes from ``_core.ripple_scan`` on each block's rows and the ``WARMUP_K_SCORES k``
    before them (the filter's start-up there has decayed below 1e-6 by the block's first row)."""
    sig, k, dt = scan.sig, scan.k, scan.dt
    used = np.flatnonzero(sig.used)
    ids = np.floor(sig.time[used] / block).astype(np.int64)
    _, first, inverse = np.unique(ids, return_index=True, return_inverse=True)
    G, M = len(first), len(grid)
    step = (grid[-1] - grid[0]) / (M - 1) if M > 1 else 0.0
    theta0 = np.linalg.lstsq(scan.X0, scan.y, rcond=None)[0]
    e0 = np.zeros(len(sig.time))
    e0[used] = scan.y - scan.X0 @ theta0
    q = np.zeros((G, scan.X0.shape[1]))
    np.add.at(q, inverse, scan.X0 * e0[used][:, None])  # X0_b^T e0_b
    C = scan.sums(grid[0], step, M)[0]  # X0^T R (M, p, 2)
    scale = np.sqrt(np.diag(scan.A0))
    scale[scale == 0] = 1
    A0inv = np.linalg.pinv(scan.A0 / np.outer(scale, scale), hermitian=True) / np.outer(scale, scale)
    gamma = np.einsum("pq,mqj->mpj", A0inv, C)
    r = np.empty((G, M, 2))
    warm = int(math.ceil(WARMUP_K_SCORES * k / dt))
    starts = np.asarray(sig.starts, dtype=np.int64)
    bounds = np.r_[first, len(used)]
    for g in range(G):
        i0, i1 = used[bounds[g]], used[bounds[g + 1] - 1] + 1  # the block's rows
        s0 = max(i0 - warm, 0)
        inner = starts[(starts > s0) & (starts < i1)] - s0
        mask = np.zeros(i1 - s0, np.uint8)
        mask[used[bounds[g]:bounds[g + 1]] - s0] = 1
        col = np.ascontiguousarray(e0[s0:i1])
        r[g] = _core.ripple_scan(np.ascontiguousarray(sig.position[s0:i1]), np.r_[0, inner].astype(np.int64), mask,
                                 col[:, None], col, k, dt, float(grid[0]), float(step), M)[2]
    return r - np.einsum("mpj,gp->gmj", gamma, q)


def scan_max_test(scores: np.ndarray, flips: int = FLIPS, seed: int = 0) -> tuple[float, int]:
    """p-value of the scan maximum of the self-normalised block score statistic
    ``T(omega) = S^T V^-1 S``, ``S = sum_b u_b(omega)``, ``V = sum_b u_b u_b^T``, under sign
    flips of the blocks (the null: independent blocks with scores symmetric about 0; ``V`` is
    invariant under flips). All ``2^(G-1)`` patterns (``T`` is even in the flips) when they
    are at most ``flips``, else ``flips`` random ones. Returns ``(p, index of the maximum)``."""
    G, M, _ = scores.shape
    V = np.einsum("gmi,gmj->mij", scores, scores)
    tr = np.einsum("mii->m", V)
    det = V[:, 0, 0] * V[:, 1, 1] - V[:, 0, 1] ** 2
    ok = (tr > 0) & (det > 1e-12 * tr**2)
    if not ok.any():
        return 1.0, 0
    # z_b = V^{-1/2} u_b (Cholesky factor), T = ||sum_b eps_b z_b||^2
    L = np.linalg.cholesky(np.where(ok[:, None, None], V, np.eye(2)))
    z = np.linalg.solve(L[None], scores[..., None])[..., 0] * ok[None, :, None]
    Z = z.reshape(G, 2 * M)
    observed = np.sum(Z.sum(axis=0).reshape(M, 2) ** 2, axis=1)
    t_obs, at = float(observed.max()), int(np.argmax(observed))
    if G - 1 <= math.log2(flips):  # every pattern, the first sign fixed
        n = 2 ** (G - 1)
        bits = (np.arange(n)[:, None] >> np.arange(G - 1)[None, :]) & 1
        eps = np.hstack([np.ones((n, 1)), 1.0 - 2.0 * bits])
        exceed, total = 0, 0
    else:
        eps = np.random.default_rng(seed).choice([-1.0, 1.0], size=(flips, G))
        exceed, total = 1, 1  # the observed pattern counts (a valid randomisation test)
    for lo in range(0, len(eps), 256):
        S = eps[lo:lo + 256] @ Z
        t = np.max(np.sum(S.reshape(len(S), M, 2) ** 2, axis=2), axis=1)
        exceed += int(np.sum(t >= t_obs * (1 - 1e-12)))
        total += len(S)
    return exceed / total, at


def periodicity_test(model: FrictionModel, sig, k, dt, block, sums_fn) -> dict | None:
    """The check's numbers: the scan-max p-value, the refined omega, its share of the residual
    sum of squares, the ripple coefficients and the forward/backward ones (``None``: no grid)."""
    grid = omega_grid(sig, dt, k)
    if len(grid) < 2 or sig.used.sum() < 10:
        return None
    scan = _Scan(model, sig, k, dt, block, sums_fn)
    p, _ = scan_max_test(_block_scores(scan, grid, block))
    omega = _search(scan, grid)
    rss, c = scan.solve(omega)
    share = 1 - rss / scan.rss0 if scan.rss0 > 0 else 0.0
    per = scan.solve(omega, per_direction=True)[1]
    speed = np.abs(sig.velocity)
    split = scan.solve_split(omega, speed > np.median(speed[sig.used]))
    return {"p": p, "omega": omega, "share": share, "coef": c, "forward": per[:2], "backward": per[2:],
            "fast": split[:2], "slow": split[2:], "grid": len(grid)}


def _agree(one: np.ndarray, other: np.ndarray, tolerance: float) -> bool:
    """``|one - other| <= tolerance |one + other| / 2``."""
    return bool(np.linalg.norm(one - other) <= tolerance * 0.5 * np.linalg.norm(one + other))


def periodicity_warning(model: FrictionModel, sig, k, dt, block, fit, sums_fn, units: AxisUnits = LINEAR) -> str | None:
    """A warning when the residual of ``fit`` is periodic in position (see the module notes)."""
    return warning_from(periodicity_test(model, sig, k, dt, block, sums_fn), units)


def warning_from(test: dict | None, units: AxisUnits = LINEAR) -> str | None:
    """The warning of :func:`periodicity_test`'s numbers, or ``None``."""
    if test is None or not (test["p"] < FALSE_ALARM and test["share"] >= MIN_SHARE):
        return None
    # A ripple is a function of the position alone: fitted separately on the samples moving
    # forward and backward, and on the samples faster and slower than the median speed, it must
    # agree. A residual tied to the motion (the reversals, a repeated trajectory, on which any
    # function of the speed is one of x) that happens to look periodic in x does not.
    if not (_agree(test["forward"], test["backward"], DIRECTION_AGREEMENT)
            and _agree(test["fast"], test["slow"], SPEED_AGREEMENT)):
        return None
    omega, amp, share = test["omega"], math.hypot(*test["coef"]), test["share"]
    period = 2 * math.pi / omega
    period_text = f"{period * 1e3:.4g} mm" if units.kind == "linear" else f"{period:.4g} rad"
    return (f"the residual is periodic in position: omega = {omega:.6g} {units.spatial_frequency} (period {period_text}), "
            f"amplitude {amp:.3g} {units.force}, {100 * share:.3g} % of the residual sum of squares (p = {test['p']:.2g}, "
            f"scan maximum under sign flips of the blocks); identify with --position-force {period:.6g} "
            f"(a term of that period: add harmonics as PERIOD:HARMONICS) or --ripple")
