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


class BlockSums:
    """Normal equations accumulated block by block (``X`` has ``p`` columns): per block
    ``X_b^T X_b``, ``X_b^T y_b``, ``y_b^T y_b`` and the count, in arrays that grow by doubling
    (``xtx`` (G, p, p), ``xty`` (G, p), ``yty`` (G,), ``count`` (G,): 22 doubles a block for
    p = 4, a few MB for an hour of log); the sums of a chunk are formed in C++
    (``_core.block_sums``)."""

    def __init__(self, p: int) -> None:
        self.p = p
        self._n = 0
        self._xtx = np.zeros((16, p, p))
        self._xty = np.zeros((16, p))
        self._yty = np.zeros(16)
        self._count = np.zeros(16, np.int64)
        self._open: int | None = None  # id of the block being filled

    def add(self, block_ids: np.ndarray, X: np.ndarray, y: np.ndarray) -> None:
        """Adds rows (already masked) with their block ids (non-decreasing)."""
        if not len(y):
            return
        ids = np.ascontiguousarray(block_ids, dtype=np.int64)
        xtx, xty, yty, count = _core.block_sums(ids, X, y)
        first = 0
        if int(ids[0]) == self._open:  # the block continues from the previous rows
            last = self._n - 1
            self._xtx[last] += xtx[0]
            self._xty[last] += xty[0]
            self._yty[last] += yty[0]
            self._count[last] += count[0]
            first = 1
        new = len(count) - first
        if self._n + new > len(self._count):
            size = max(2 * len(self._count), self._n + new)
            for name in ("_xtx", "_xty", "_yty", "_count"):
                old = getattr(self, name)
                grown = np.zeros((size,) + old.shape[1:], old.dtype)
                grown[:self._n] = old[:self._n]
                setattr(self, name, grown)
        sl = slice(self._n, self._n + new)
        self._xtx[sl], self._xty[sl], self._yty[sl], self._count[sl] = xtx[first:], xty[first:], yty[first:], count[first:]
        self._n += new
        self._open = int(ids[-1])

    @property
    def xtx(self) -> np.ndarray:
        """``X_b^T X_b`` per block, (G, p, p)."""
        return self._xtx[:self._n]

    @property
    def xty(self) -> np.ndarray:
        """``X_b^T y_b`` per block, (G, p)."""
        return self._xty[:self._n]

    @property
    def yty(self) -> np.ndarray:
        """``y_b^T y_b`` per block, (G,)."""
        return self._yty[:self._n]

    @property
    def count(self) -> np.ndarray:
        """Rows per block, (G,)."""
        return self._count[:self._n]

    @property
    def blocks(self) -> int:
        return self._n

    @property
    def samples(self) -> int:
        return int(self.count.sum())

    def totals(self) -> tuple[np.ndarray, np.ndarray, float]:
        return self.xtx.sum(axis=0), self.xty.sum(axis=0), float(self.yty.sum())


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


def solve(sums: BlockSums) -> Fit:
    """The least-squares estimate and its block sandwich covariance."""
    A, b, yty = sums.totals()
    cond = condition_number(A)
    scale = np.sqrt(np.diag(A))
    scale[scale == 0] = 1.0
    An = A / np.outer(scale, scale)
    rank_deficient = not np.isfinite(cond) or cond > 1e8
    Ainv_n = np.linalg.pinv(An, rcond=1e-12, hermitian=True)
    Ainv = Ainv_n / np.outer(scale, scale)
    theta = Ainv @ b
    rss = float(yty - 2 * theta @ b + theta @ A @ theta)
    G = sums.blocks
    s = sums.xty - np.einsum("gij,j->gi", sums.xtx, theta)  # the block scores X_b^T e_b, (G, p)
    meat = np.einsum("gi,gj->ij", s, s)  # sum_b s_b s_b^T (einsum: no BLAS threads)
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
