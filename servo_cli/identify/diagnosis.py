"""What a poor fit's residual correlates with: the force the model lacks.

A fit is **poor** (:func:`is_poor`) when ``b <= 0``, ``a > 0``, the 95 % interval of ``b`` or
``a`` is wider than ``WIDE_INTERVAL`` of the value, or the relative force error exceeds
``POOR_ERROR``. Then the residual ``e = H u - X theta`` (on the rows the periodicity check keeps)
is regressed on four families of candidate columns, each filtered like the model's columns
(interval means, ``H`` held) unless it is a filtered signal already:

- ``position``: Legendre polynomials ``P1..P3`` of the position scaled to [-1, 1] over the travel
  (gravity ``m g l sin(q + q0)``, a spring, a cable; a fast cogging is the periodicity check's);
- ``time``: ``P1..P3`` of the time over the rows (an external load varying slowly, a drift);
- ``velocity``: ``|v|`` and ``sign(v) exp(-(v / v_s)^2)`` (``v_s`` half the median speed): the
  friction model (per-direction slopes, a Stribeck effect);
- ``acceleration``: ``acc sign(v)`` and the jerk ``d acc / dt``. The residual of a least-squares
  fit is orthogonal to the acceleration column itself, so ``b``'s error cannot be seen there;
  it shows in what the rigid model cannot absorb: a mass that differs with the direction, a
  delay or a compliance between voltage and position (jerk).

Each family is tested **given the others** (its columns, with the model's and the other
families' columns partialled out, against the residual of the model plus the other families),
so a family that only stands in for another is not named. The statistic is the Wald statistic
of the family's coefficients with the block-robust (cluster sandwich) covariance, its p-value
by the wild cluster restricted bootstrap with sign flips of the blocks (:func:`wild_cluster_test`;
exact enumeration for few blocks): it respects the residual's correlation within a block and
stays calibrated with few blocks and the many nuisance columns (the model's and the other
families'), where flipping fixed block scores does not (measured in
tests/identify/test_identify_diagnosis.py). A family is named when
``p < LEVEL / 4`` (Bonferroni over the families) and its **unique share**, the drop in the
residual sum of squares when it is added last, is at least ``MIN_SHARE`` of the model's.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from servo_cli.identify.filters import filter_columns

#: A 95 % interval of b or a wider than this share of the value makes the fit poor.
WIDE_INTERVAL = 0.1
#: A relative force error above this makes the fit poor.
POOR_ERROR = 0.05
#: The family-wise false-alarm rate of the diagnosis on a residual the families do not explain.
LEVEL = 0.01
#: A family is named when it explains at least this share of the residual sum of squares.
MIN_SHARE = 0.05
#: Sign-flip patterns (all 2^(G-1) when fewer).
FLIPS = 1999

FAMILIES = ("position", "time", "velocity", "acceleration")

_WHAT = {"position": "position", "time": "time",
         "velocity": "sign of the velocity (|v|, sign(v) exp(-(v/v_s)^2))",
         "acceleration": "acceleration (acc sign(v), the jerk)"}

_ADVICE = {
    "position": "a position-dependent force the model lacks (gravity, a spring or cable, cogging): identify with "
                "--position-force PERIOD[:HARMONICS] (a rotary axis' gravity: --position-force 6.283185:1) or "
                "--position-force auto[:HARMONICS]",
    "time": "a force varying in time the model lacks (an external load, a drift): identify on a run without it",
    "velocity": "the friction model does not fit (per-direction levels or slopes, a Stribeck effect): try "
                "--friction asymmetric or --friction stribeck",
    "acceleration": "the inertia term does not fit (a mass that differs with the direction, a delay or a "
                    "compliance between voltage and position): b is not a rigid mass here",
}


@dataclass
class Cause:
    """A family the residual correlates with: its unique share, p-value and advice."""

    cause: str
    share: float
    p: float
    message: str

    def as_dict(self) -> dict:
        return {"cause": self.cause, "share": self.share, "p": self.p, "message": self.message}


def is_poor(values: dict, errors: dict, t: float, relative_error: float) -> bool:
    """Whether the fit is poor (see the module notes)."""
    if values["b"] <= 0 or values.get("a", -1.0) > 0 or relative_error > POOR_ERROR:
        return True
    for name in ("b", "a"):
        if name in values:
            half = t * errors.get(name, math.nan)
            if not math.isfinite(half) or half > WIDE_INTERVAL * abs(values[name]):
                return True
    return False


def _legendre(s: np.ndarray) -> np.ndarray:
    return np.column_stack([s, 1.5 * s**2 - 0.5, 2.5 * s**3 - 1.5 * s])


def _scaled(z: np.ndarray, used: np.ndarray) -> np.ndarray:
    lo, hi = float(np.min(z[used])), float(np.max(z[used]))
    return (2 * z - (lo + hi)) / (hi - lo) if hi > lo else np.zeros_like(z)


def family_columns(sig, k: float, dt: float) -> dict[str, np.ndarray]:
    """The candidate columns of each family on every row of ``sig`` (the module notes)."""
    used = sig.used
    xs = _scaled(sig.position, used)
    ts = _scaled(sig.time, used)
    speed = np.abs(sig.velocity[used])
    vs = max(0.5 * float(np.median(speed)), 1e-12) if len(speed) else 1.0
    H = lambda fn, z: filter_columns(fn, sig.velocity, z, sig.starts, k, dt)  # noqa: E731
    position = H(lambda v, x: _legendre(x), xs)
    time = H(lambda v, x: _legendre(x), ts)
    velocity = H(lambda v, x: np.column_stack([np.abs(v), np.sign(v) * np.exp(-(v / vs) ** 2)]), xs)
    jerk = np.zeros_like(sig.acc)
    edges = list(sig.starts) + [len(sig.acc)]
    for s0, s1 in zip(edges[:-1], edges[1:]):
        if s1 - s0 >= 3:
            jerk[s0:s1] = np.gradient(sig.acc[s0:s1], dt)
    acceleration = np.column_stack([sig.acc * np.sign(sig.velocity), jerk])
    return {"position": position, "time": time, "velocity": velocity, "acceleration": acceleration}


def _block_index(sig, block: float) -> tuple[np.ndarray, int]:
    ids = np.floor(sig.time[sig.used] / block).astype(np.int64)
    _, inverse = np.unique(ids, return_inverse=True)
    return inverse, int(inverse.max()) + 1 if len(inverse) else 0


def _lstsq(A: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Least squares through the normal equations (columns scaled; pseudo-inverse)."""
    return _pinv(A.T @ A) @ (A.T @ y)


def _pinv(A: np.ndarray) -> np.ndarray:
    """Pseudo-inverse of a symmetric matrix with its diagonal scaled to 1 (as the fit's)."""
    scale = np.sqrt(np.abs(np.diag(A)))
    scale[scale == 0] = 1
    return np.linalg.pinv(A / np.outer(scale, scale), rcond=1e-10, hermitian=True) / np.outer(scale, scale)


def _flips(G: int, seed: int) -> np.ndarray:
    """Sign patterns of G blocks, the observed one first: all 2^(G-1) (the first sign fixed:
    the statistics are even in the flips) when at most FLIPS, else FLIPS random ones."""
    if G - 1 <= math.log2(FLIPS):
        n = 2 ** (G - 1)
        bits = (np.arange(n)[:, None] >> np.arange(G - 1)[None, :]) & 1
        return np.hstack([np.ones((n, 1)), 1.0 - 2.0 * bits])
    eps = np.random.default_rng(seed).choice([-1.0, 1.0], size=(FLIPS + 1, G))
    eps[0] = 1.0
    return eps


def wild_cluster_test(D: np.ndarray, y: np.ndarray, tested: np.ndarray, blocks: np.ndarray, G: int,
                      seed: int = 0) -> float:
    """p-value of the block-robust Wald test of the columns ``tested`` (bool over ``D``'s) in the
    least squares of ``y`` on ``D``, by the wild cluster restricted bootstrap with sign flips
    (Cameron, Gelbach, Miller 2008): the restricted residual ``r`` (the fit without the tested
    columns) flipped block by block, refitted, and the refit's Wald statistic with its own
    block covariance. From the per-block sums ``M_b = D_b^T D_b``, ``c_b = D_b^T r_b``:
    ``beta* = A^-1 sum_b eps_b c_b``, scores ``s*_b = eps_b c_b - M_b beta*``."""
    W = D[:, ~tested]
    r = y - W @ (_pinv(W.T @ W) @ (W.T @ y))
    pf = D.shape[1]
    order = np.argsort(blocks, kind="stable")  # the rows of each block together
    bounds = np.searchsorted(blocks[order], np.arange(G + 1))
    Ds, rs = D[order], r[order]
    M = np.stack([Ds[a:b].T @ Ds[a:b] for a, b in zip(bounds[:-1], bounds[1:])])
    c = np.stack([Ds[a:b].T @ rs[a:b] for a, b in zip(bounds[:-1], bounds[1:])])
    Ainv = _pinv(M.sum(axis=0))
    L = Ainv[tested]  # the tested coefficients' rows of A^-1
    eps = _flips(G, seed)
    q = int(tested.sum())
    Mflat = M.transpose(2, 0, 1).reshape(pf, G * pf)  # beta @ Mflat = (M_g beta)_g (M_g symmetric)
    stats = []  # einsum: no BLAS threads (many small products)
    for lo in range(0, len(eps), 256):
        e = eps[lo:lo + 256]
        beta = np.einsum("bi,ij->bj", np.einsum("bg,gi->bi", e, c), Ainv)  # (B, pf): A symmetric
        s = e[:, :, None] * c[None] - np.einsum("bj,jk->bk", beta, Mflat).reshape(len(e), G, pf)  # (B, G, pf)
        t = np.einsum("bgi,qi->bgq", s, L)  # (B, G, q)
        V = G / (G - 1) * np.einsum("bgq,bgr->bqr", t, t) + 1e-300 * np.eye(q)
        bt = beta[:, tested]
        stats.append(np.einsum("bq,bq->b", bt, np.linalg.solve(V, bt[..., None])[..., 0]))
    stats = np.concatenate(stats)
    return float(np.mean(stats >= stats[0] * (1 - 1e-12)))


def diagnose(X: np.ndarray, y: np.ndarray, columns: dict[str, np.ndarray], blocks: np.ndarray, G: int,
             seed: int = 0) -> list[Cause]:
    """The families (``columns``: name -> (n, q) on the used rows) that explain the residual of
    ``y`` on ``X`` (used rows), each given the others; ``blocks``: each row's block (0..G-1)."""
    e0 = y - X @ _lstsq(X, y)
    rss0 = float(e0 @ e0)
    names = [n for n in FAMILIES if n in columns]
    if rss0 <= 0 or not names:
        return []
    out = []
    for name in names:
        Z = columns[name]
        W = np.hstack([X] + [columns[n] for n in names if n != name])
        Zp = Z - W @ _lstsq(W, Z)  # the family with the model and the other families partialled out
        keep = np.linalg.norm(Zp, axis=0) > 1e-6 * np.maximum(np.linalg.norm(Z, axis=0), 1e-300)
        q = int(keep.sum())
        if q == 0 or G < q + 3:
            continue
        e = y - W @ _lstsq(W, y)  # the residual without this family
        Zk = Zp[:, keep]
        share = float((Zk.T @ e) @ _lstsq(Zk, e)) / rss0  # the drop in the RSS when it is added last
        if share < MIN_SHARE:
            continue
        D = np.hstack([W, Z[:, keep]])
        tested = np.r_[np.zeros(W.shape[1], bool), np.ones(q, bool)]
        p = wild_cluster_test(D, y, tested, blocks, G, seed)
        if p < LEVEL / len(FAMILIES):
            out.append(Cause(name, share, p, f"the residual correlates with the {_WHAT[name]}: {100 * share:.3g} % of "
                                             f"the residual sum of squares (p = {p:.2g}): {_ADVICE[name]}"))
    return sorted(out, key=lambda c: -c.share)


def diagnosis(model, sig, k: float, dt: float, block: float, sums_fn, seed: int = 0) -> list[Cause]:
    """The diagnosis of ``model``'s fit on the filtered rows ``sig`` (refitted on them)."""
    if sig is None or sig.used.sum() < 20:
        return []
    _, X = sums_fn(model, sig, k, dt, block)
    used = sig.used
    blocks, G = _block_index(sig, block)
    cols = {name: c[used] for name, c in family_columns(sig, k, dt).items()}
    return diagnose(X[used], sig.uf[used], cols, blocks, G, seed)
