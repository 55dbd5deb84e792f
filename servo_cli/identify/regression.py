"""Least squares from per-block normal equations, with a block (cluster) sandwich covariance.

The samples are never held: each block of consecutive samples (default 50 k: ten times the
filter's memory of ~5 k) adds ``X_b^T X_b``, ``X_b^T y_b``, ``y_b^T y_b`` and its sample count. Then

    theta = (sum_b X_b^T X_b)^{-1} sum_b X_b^T y_b,

and, with the block scores ``s_b = X_b^T y_b - X_b^T X_b theta = X_b^T e_b`` (exact from the
block sums), the covariance is the block-robust sandwich (Liang-Zeger / cluster-robust, a
Newey-West estimator with block kernel):

    Cov = G/(G-1) A^{-1} (sum_b s_b s_b^T) A^{-1},   A = sum_b X_b^T X_b,

valid for residuals correlated within a block (the filter H and the axis' unmodelled dynamics
make them so over a few k) and independent across blocks; 95 % intervals use Student's t with
G - 1 degrees of freedom (G blocks). Condition: of the regressor matrix with its columns scaled
to unit norm (the EMPS description's "condition number of the observation matrix").
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np

from servo_cli import _core


#: Blocks held one by one; beyond, the completed ones are folded into moment sums (below).
HOLD_BLOCKS = 4096


class BlockSums:
    """Normal equations accumulated block by block (``X`` has ``p`` columns), in memory flat in
    the number of blocks.

    Each block's ``X_b^T X_b`` (``M_b``), ``X_b^T y_b`` (``c_b``), ``y_b^T y_b`` and count are
    formed in C++ (``_core.block_sums``) and held, up to ``hold`` blocks. When the buffer is
    full, the completed blocks are folded: into the totals, and, for the sandwich's meat
    ``sum_b s_b s_b^T`` with ``s_b = c_b - M_b theta`` (``theta`` known only at the end), into
    moments about a preliminary estimate ``theta0`` (the least squares of the first blocks):
    ``r_b = c_b - M_b theta0``, ``sum r_b r_b^T``, ``sum r_b (x) M_b``, ``sum M_b (x) M_b``
    (p^4 numbers). With ``d = theta - theta0``, ``s_b = r_b - M_b d`` expands exactly into
    those sums (:meth:`meat`); ``theta0`` close to ``theta`` keeps the expansion free of
    cancellation (its terms are of the size of the scores). A log of up to ``hold`` blocks
    (default 4096: 200 s at 10 kHz with the default block) is never folded."""

    def __init__(self, p: int, hold: int | None = None) -> None:
        self.p = p
        self.hold = max(int(HOLD_BLOCKS if hold is None else hold), 2)
        self._n = 0  # blocks held
        self._xtx = np.zeros((self.hold, p, p))
        self._xty = np.zeros((self.hold, p))
        self._yty = np.zeros(self.hold)
        self._count = np.zeros(self.hold, np.int64)
        self._open: int | None = None  # id of the block being filled (always held)
        self._folded = 0
        self._f_count = 0
        self._f_xtx = np.zeros((p, p))
        self._f_xty = np.zeros(p)
        self._f_yty = 0.0
        self._theta0: np.ndarray | None = None
        self._r1 = np.zeros((p, p))
        self._r2 = np.zeros((p, p, p))
        self._r3 = np.zeros((p, p, p, p))

    def add(self, block_ids: np.ndarray, X: np.ndarray, y: np.ndarray) -> None:
        """Adds rows (already masked) with their block ids (non-decreasing)."""
        if not len(y):
            return
        ids = np.ascontiguousarray(block_ids, dtype=np.int64)
        xtx, xty, yty, count = _core.block_sums(ids, X, y)
        self._append(int(ids[0]), int(ids[-1]), xtx, xty, yty, count)

    def add_rows(self, time: np.ndarray, block: float, parts: list[np.ndarray], y: np.ndarray,
                 used: np.ndarray) -> None:
        """Adds the used rows of the design matrix ``[parts...]`` (each (N,) or (N, m), not
        assembled), block ids ``floor(time / block)`` (non-decreasing). A block the previous
        rows ended in is continued from its sums row by row (in C++), so the sums do not depend on
        how the rows were split between calls (the reader's chunks): bit for bit."""
        last = self._n - 1
        open_sums = None if self._open is None or self._n == 0 else (
            self._open, self._xtx[last], self._xty[last], float(self._yty[last]), int(self._count[last]))
        xtx, xty, yty, count, ids = _core.block_sums_rows(time, block, parts, y, np.asarray(used, dtype=np.uint8),
                                                          open_sums)
        if len(ids):
            self._append(int(ids[0]), int(ids[-1]), xtx, xty, yty, count, continued=open_sums is not None)

    def _append(self, first_id: int, last_id: int, xtx, xty, yty, count, continued: bool = False) -> None:
        """Runs of rows' sums (ids of the first and the last run); ``continued``: a first run of
        the open block already holds its earlier sums (replaces them)."""
        i = 0
        if first_id == self._open and continued:  # the kernel continued the open block's sums
            last = self._n - 1
            self._xtx[last], self._xty[last], self._yty[last], self._count[last] = xtx[0], xty[0], yty[0], count[0]
            i = 1
        elif first_id == self._open:  # the block continues from the previous rows
            last = self._n - 1
            self._xtx[last] += xtx[0]
            self._xty[last] += xty[0]
            self._yty[last] += yty[0]
            self._count[last] += count[0]
            i = 1
        while i < len(count):
            if self._n == self.hold:
                self._fold()
            take = min(self.hold - self._n, len(count) - i)
            sl, src = slice(self._n, self._n + take), slice(i, i + take)
            self._xtx[sl], self._xty[sl], self._yty[sl], self._count[sl] = xtx[src], xty[src], yty[src], count[src]
            self._n += take
            i += take
        self._open = last_id

    def _fold(self) -> None:
        """Folds the held blocks but the last (it may still grow) into totals and moments."""
        k = self._n - 1
        M, c = self._xtx[:k], self._xty[:k]
        if self._theta0 is None:
            self._theta0 = _estimate(M.sum(axis=0), c.sum(axis=0))[0]
        r = c - np.einsum("gij,j->gi", M, self._theta0)
        self._r1 += np.einsum("gi,gk->ik", r, r)
        self._r2 += np.einsum("gi,gkl->ikl", r, M)
        self._r3 += np.einsum("gij,gkl->ijkl", M, M)
        self._f_xtx += M.sum(axis=0)
        self._f_xty += c.sum(axis=0)
        self._f_yty += float(self._yty[:k].sum())
        self._f_count += int(self._count[:k].sum())
        self._folded += k
        for a in (self._xtx, self._xty, self._yty, self._count):
            a[0] = a[k]
        self._n = 1

    def meat(self, theta: np.ndarray) -> np.ndarray:
        """``sum_b s_b s_b^T`` over all blocks, ``s_b = X_b^T y_b - X_b^T X_b theta`` (the block
        scores ``X_b^T e_b``)."""
        M, c = self._xtx[:self._n], self._xty[:self._n]
        s = c - np.einsum("gij,j->gi", M, theta)
        meat = np.einsum("gi,gj->ij", s, s)  # einsum: no BLAS threads
        if self._folded:
            d = theta - self._theta0
            P = np.einsum("ikl,l->ik", self._r2, d)  # sum_b r_b (M_b d)^T
            meat = meat + self._r1 - P - P.T + np.einsum("ijkl,j,l->ik", self._r3, d, d)
        return meat

    @property
    def blocks(self) -> int:
        return self._folded + self._n

    @property
    def samples(self) -> int:
        return self._f_count + int(self._count[:self._n].sum())

    def totals(self) -> tuple[np.ndarray, np.ndarray, float]:
        A = self._xtx[:self._n].sum(axis=0)
        b = self._xty[:self._n].sum(axis=0)
        yty = float(self._yty[:self._n].sum())
        if self._folded:
            A, b, yty = A + self._f_xtx, b + self._f_xty, yty + self._f_yty
        return A, b, yty


@dataclass
class Fit:
    """A least-squares fit with its block-robust covariance."""

    theta: np.ndarray
    cov: np.ndarray
    rss: float
    yty: float
    samples: int
    blocks: int
    condition: float
    rank_deficient: bool

    @property
    def relative_error(self) -> float:
        """``||y - X theta|| / ||y||`` (eq. (11) of the EMPS description, as a fraction)."""
        return math.sqrt(max(self.rss, 0.0) / self.yty) if self.yty > 0 else math.nan

    @property
    def residual_rms(self) -> float:
        return math.sqrt(max(self.rss, 0.0) / self.samples) if self.samples else math.nan

    def stderr(self) -> np.ndarray:
        return np.sqrt(np.maximum(np.diag(self.cov), 0.0))

    def t95(self) -> float:
        """Two-sided 95 % quantile of Student's t with ``blocks - 1`` degrees of freedom."""
        return t_quantile_975(self.blocks - 1)


def t_quantile_975(dof: int) -> float:
    """0.975 quantile of Student's t with ``dof`` degrees of freedom (G. W. Hill, "Algorithm 396:
    Student's t-quantiles", CACM 13(10), 1970; the stdlib's normal quantile; no scipy import)."""
    if dof < 1:
        return math.inf
    P = 0.05  # two-sided
    n = float(dof)
    if dof == 1:
        return math.cos(P * math.pi / 2) / math.sin(P * math.pi / 2)
    if dof == 2:
        return math.sqrt(2 / (P * (2 - P)) - 2)
    a = 1 / (n - 0.5)
    b = 48 / a**2
    c = ((20700 * a / b - 98) * a - 16) * a + 96.36
    d = ((94.5 / (b + c) - 3) / b + 1) * math.sqrt(a * math.pi / 2) * n
    x = d * P
    y = x ** (2 / n)
    if y > 0.05 + a:
        x = NormalDist().inv_cdf(P * 0.5)
        y = x * x
        if dof < 5:
            c += 0.3 * (n - 4.5) * (x + 0.6)
        c = (((0.05 * d * x - 5) * x - 7) * x - 2) * x + b + c
        y = (((((0.4 * y + 6.3) * y + 36) * y + 94.5) / c - y - 3) / b + 1) * x
        y = math.expm1(a * y * y)
    else:
        y = ((1 / (((n + 6) / (n * y) - 0.089 * d - 0.822) * (n + 2) * 3) + 0.5 / (n + 4)) * y - 1) * (n + 1) / (n + 2) + 1 / y
    return math.sqrt(n * y)


def condition_number(xtx: np.ndarray) -> float:
    """Condition of the column-normalised regressor matrix, from ``X^T X``."""
    d = np.sqrt(np.diag(xtx))
    if np.any(d == 0):
        return math.inf
    c = xtx / np.outer(d, d)
    w = np.linalg.eigvalsh(c)
    return math.sqrt(w[-1] / w[0]) if w[0] > 0 else math.inf


def _estimate(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``theta = A^+ b`` (minimum norm, columns scaled to unit diagonal) and ``A^+``."""
    scale = np.sqrt(np.diag(A))
    scale[scale == 0] = 1.0
    An = A / np.outer(scale, scale)
    Ainv_n = np.linalg.pinv(An, rcond=1e-12, hermitian=True)
    Ainv = Ainv_n / np.outer(scale, scale)
    return Ainv @ b, Ainv


def solve(sums: BlockSums) -> Fit:
    """The least-squares estimate and its block sandwich covariance."""
    A, b, yty = sums.totals()
    cond = condition_number(A)
    rank_deficient = not np.isfinite(cond) or cond > 1e8
    theta, Ainv = _estimate(A, b)
    rss = float(yty - 2 * theta @ b + theta @ A @ theta)
    G = sums.blocks
    meat = sums.meat(theta)
    factor = G / (G - 1) if G > 1 else math.inf
    cov = factor * (Ainv @ meat @ Ainv)
    return Fit(theta=theta, cov=cov, rss=rss, yty=yty, samples=sums.samples, blocks=G, condition=cond,
               rank_deficient=rank_deficient)


def evaluate(sums: BlockSums, theta: np.ndarray) -> tuple[float, float, int]:
    """``(relative error, residual rms, samples)`` of a given ``theta`` on accumulated sums
    (cross-validation: the same figures as :class:`Fit` with parameters fitted elsewhere)."""
    A, b, yty = sums.totals()
    rss = max(float(yty - 2 * theta @ b + theta @ A @ theta), 0.0)
    n = sums.samples
    return (math.sqrt(rss / yty) if yty > 0 else math.nan, math.sqrt(rss / n) if n else math.nan, n)
