"""What a recorded position says about its own measurement: the encoder's resolution and the
noise on the position, from the samples alone (used to choose filter constants from a log).

- **Resolution** ``q``: the log's ``encoder_resolution`` metadata when it has one; else found
  from the samples: the smallest of the few smallest distinct non-zero steps on whose lattice
  nearly every sample lies (``x/q`` within :data:`LATTICE_TOLERANCE` of an integer plus a
  common offset for at least :data:`LATTICE_SHARE` of the samples). A position that is not
  quantised has ``q = 0``.
- **Noise** ``sigma``: the robust spread (median absolute deviation) of the third and of the
  fourth divided differences of the samples, each normalised to the noise's own gain, so that
  white noise of standard deviation sigma gives sigma (on a regular clock: ``Delta^3 x /
  sqrt(20)`` and ``Delta^4 x / sqrt(70)``); divided differences annul polynomials of degree 2
  (3), so the motion enters only through its third (fourth) derivative times ``dt^3``
  (``dt^4``). The smaller of the two is taken (the motion can only add to either). With a
  quantised position the noise is at least the quantisation's, ``q / sqrt(12)``.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

#: A sample is on the lattice when (x - x0)/q is within this of an integer.
LATTICE_TOLERANCE = 1e-3
#: The share of samples that must be on the lattice for the position to count as quantised.
LATTICE_SHARE = 0.99
#: The smallest distinct steps tried as the resolution.
LATTICE_CANDIDATES = 5
#: MAD / this = the standard deviation of a normal distribution.
MAD_NORMAL = 0.6744897501960817


@dataclass(frozen=True)
class PositionNoise:
    """The measurement of a position signal."""

    resolution: float  # encoder resolution q [position unit]; 0 when not quantised
    resolution_source: str  # "metadata", "samples" or "none"
    noise: float  # standard deviation of the noise on a sample [position unit]
    samples: int  # samples analysed

    def describe(self, unit: str = "m") -> str:
        parts = []
        if self.resolution > 0:
            how = "the log's metadata" if self.resolution_source == "metadata" else "found in the samples"
            parts.append(f"encoder resolution {self.resolution:.3g} {unit} ({how})")
        else:
            parts.append("no encoder quantisation found")
        parts.append(f"position noise {self.noise:.3g} {unit} rms")
        return ", ".join(parts)


def lattice_resolution(x: np.ndarray) -> float:
    """The encoder resolution the samples lie on, or 0 when they lie on none: the smallest of
    the few smallest distinct non-zero steps on whose lattice (any offset) at least
    LATTICE_SHARE of the samples lie (a stray sample off the lattice makes a step that is no
    resolution, and moves no origin)."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if len(x) < 3:
        return 0.0
    d = np.abs(np.diff(x))
    d = np.unique(d[d > 0])
    for q in d[:LATTICE_CANDIDATES]:
        q = float(q)
        span = float(np.max(np.abs(x - x[0])))
        if not (q > 0 and math.isfinite(span)) or span / q > 2 ** 40:
            continue
        phase = 2 * np.pi * ((x - x[0]) / q)
        origin = float(np.angle(np.mean(np.exp(1j * phase))))  # the lattice's offset (circular mean)
        off = np.abs(np.angle(np.exp(1j * (phase - origin)))) / (2 * np.pi)
        if float(np.mean(off <= LATTICE_TOLERANCE)) >= LATTICE_SHARE:
            return q
    return 0.0


def divided_difference_noise(t: np.ndarray, x: np.ndarray, order: int) -> float:
    """Robust standard deviation of the noise on ``x`` from its ``order``-th divided differences
    over consecutive samples at times ``t`` (each normalised by the root sum of squares of its
    coefficients, so white noise of standard deviation sigma gives sigma); NaN when too short."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    m = len(x) - order
    if m < 8:
        return math.nan
    # coefficient of x_{i+j} in the divided difference over t_i .. t_{i+order}: 1/prod_{l != j}(t_j - t_l)
    coef = np.ones((m, order + 1))
    for j in range(order + 1):
        for l in range(order + 1):
            if l != j:
                coef[:, j] /= t[j:j + m] - t[l:l + m]
    value = sum(coef[:, j] * x[j:j + m] for j in range(order + 1))
    z = value / np.sqrt(np.sum(coef * coef, axis=1))
    z = z[np.isfinite(z)]
    if len(z) < 8:
        return math.nan
    return float(np.median(np.abs(z - np.median(z)))) / MAD_NORMAL


def measure(t: np.ndarray, x: np.ndarray, resolution: float | None = None,
            resolution_source: str = "metadata") -> PositionNoise:
    """The resolution (given, or found on the samples) and the noise of a position sampled at
    times ``t`` [s] (one segment: no gaps)."""
    x = np.asarray(x, dtype=float)
    if resolution is None or not (math.isfinite(resolution) and resolution >= 0):
        resolution, resolution_source = lattice_resolution(x), "samples"
    if resolution == 0:
        resolution_source = "none"
    estimates = [divided_difference_noise(t, x, order) for order in (3, 4)]
    estimates = [e for e in estimates if math.isfinite(e)]
    sigma = min(estimates) if estimates else 0.0
    sigma = max(sigma, resolution / math.sqrt(12.0))
    return PositionNoise(resolution=float(resolution), resolution_source=resolution_source, noise=float(sigma),
                         samples=int(len(x)))


def stated_resolution(meta: dict) -> float | None:
    """The encoder resolution a log's ``servo_uio`` metadata states (``encoder_resolution``, or
    the simulated scenario's: its ``encoder_resolution`` when it measured with an encoder, 0 when
    ideal), in the log's position units; None when it states none."""
    if "encoder_resolution" in meta:
        try:
            q = float(meta["encoder_resolution"])
        except (TypeError, ValueError):
            return None
        return q if math.isfinite(q) and q >= 0 else None
    if "parameters" in meta:
        try:
            p = json.loads(meta["parameters"])
        except (TypeError, ValueError):
            return None
        if not isinstance(p, dict):
            return None
        if p.get("measurement") == "encoder":
            try:
                return float(p.get("encoder_resolution", 0.0))
            except (TypeError, ValueError):
                return None
        if p.get("measurement") == "ideal":
            return 0.0
    return None
