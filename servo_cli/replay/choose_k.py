"""The filter constant ``k`` from the log, when ``--k`` is not given: identify's (the
identification filters') and replay's (the UIO's), by one rule.

It lives in the replay stage, below identify, so that both use it (docs/architecture.md).
For replay the rule weighs the same signal: the position-form UIO's estimate holds
``b s^2 H x`` with the same ``H = 1/(ks+1)^2`` (its double-pole chains), so ``beta(k)`` is the
share of that term's variance that is position noise (:func:`head_segments` cuts the log's head
into segments; docs/replay.md, "k from the log").

``k`` trades the noise on the acceleration column against bandwidth. The column is
``acc = s^2 H x`` with ``H = 1/(ks+1)^2``: white position noise of standard deviation sigma
(an encoder's quantisation, ``q/sqrt(12)``, or measurement noise,
:mod:`servo_cli.log.position_noise`) reaches it with the gain ``G(k) = sum_i h_i^2`` of the
discrete filter's impulse response (about ``1/k^4``), and noise on a regressor biases its
coefficient towards zero (errors in variables): to first order ``b`` comes out low by

    beta(k) = sigma^2 G(k) / var(acc_signal(k)),

where ``var(acc_signal)`` is the acceleration column's variance over the log less the noise's
share. ``beta`` falls steeply with ``k`` (about ``k^-4``). The chosen ``k`` is the smallest of
``10 dt 2^(j/4)``, ``j = 0, 1, ...`` (``10 dt``: the former default) whose ``beta`` is at most
:data:`BIAS_BOUND` (0.2 %), up to the largest that still leaves the log
:data:`MIN_BLOCKS` blocks of ``50 k``; when none meets the bound, the one with the smallest
``beta`` is taken and a warning says how large it is. ``beta`` is measured on the log's first
:data:`HEAD_SAMPLES` usable samples (their intervals as they come: the per-interval filters),
the noise on the first :data:`NOISE_SAMPLES` of the longest gap-free segment among them.
With ``--k`` given, the same ``beta`` is reported for that ``k``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from servo_cli import _core
from servo_cli.log.position_noise import PositionNoise, measure
from servo_cli.replay.timing import GAP_THRESHOLD, regular_or_intervals

#: A segment's first WARMUP_K * k seconds are not used (filters settling; identify.filters'
#: identification filters use the same warm-up and import it from here).
WARMUP_K = 8.0

#: The largest predicted relative bias of b from position noise that the chosen k allows.
BIAS_BOUND = 2e-3
#: Candidates: K_START dt 2^(j/4).
K_START = 10.0
K_STEPS_PER_OCTAVE = 4
#: The log must hold at least this many blocks (of 50 k) at the chosen k.
MIN_BLOCKS = 8
#: k is measured on at most this many samples from the log's start.
HEAD_SAMPLES = 400_000
#: The position noise is measured on at most this many samples (of the head's longest segment).
NOISE_SAMPLES = 100_000


@dataclass
class KChoice:
    """The filter constant and why."""

    k: float
    source: str  # "option" (--k) or "log" (chosen here)
    bias: float  # predicted relative bias of b from the position noise at k (beta), NaN if unknown
    noise: PositionNoise | None
    reason: str
    warnings: list[str] = field(default_factory=list)
    candidates: list[tuple[float, float]] = field(default_factory=list)  # (k, beta)

    def as_dict(self) -> dict:
        out = {"k": self.k, "source": self.source,
               "predicted_bias_b": self.bias if math.isfinite(self.bias) else None,  # None: unknown, or all noise
               "bias_bound": BIAS_BOUND, "reason": self.reason}
        if self.noise is not None:
            out.update({"encoder_resolution": self.noise.resolution,
                        "encoder_resolution_source": self.noise.resolution_source,
                        "position_noise": self.noise.noise})
        return out


def noise_gain(k: float, dt: float) -> float:
    """``sum h^2`` of the acceleration column's response to a unit impulse in the position (the
    filters of identify at a regular ``dt``)."""
    n = int(math.ceil(30 * k / dt)) + 2
    chains = _core.IdentificationChains(k, dt, 1)
    chains.reset_position(0.0)
    x = np.zeros(n)
    x[1] = 1.0
    acc = chains.front(x, np.zeros(n), None)[0]
    return float(np.sum(acc * acc))


def acceleration_variance(segments: list[tuple[np.ndarray, np.ndarray]], k: float, dt: float) -> tuple[float, int]:
    """Variance of ``acc = s^2 H x`` over the segments (after each one's warm-up of 8 k) and its
    number of samples; the intervals as they come (the per-interval path when irregular)."""
    total, square, count = 0.0, 0.0, 0
    warm = int(math.ceil(WARMUP_K * k / dt))
    for t, x in segments:
        if len(x) <= warm + 2:
            continue
        chains = _core.IdentificationChains(k, dt, 1)
        chains.reset_position(float(x[0]))
        d = np.diff(t, prepend=t[0] - dt)
        d[0] = dt
        acc = chains.front(x, np.zeros(len(x)), regular_or_intervals(d, dt))[0][warm:]
        total += float(np.sum(acc))
        square += float(np.sum(acc * acc))
        count += len(acc)
    if count < 2:
        return math.nan, count
    mean = total / count
    return max(square / count - mean * mean, 0.0), count


def predicted_bias(noise: PositionNoise, segments, k: float, dt: float) -> float:
    """``beta(k)``: the predicted relative bias of ``b`` (inf when the noise is all there is)."""
    var, count = acceleration_variance(segments, k, dt)
    if not math.isfinite(var) or count < 2:
        return math.nan
    var_noise = noise.noise ** 2 * noise_gain(k, dt)
    signal = var - var_noise
    if var_noise == 0:
        return 0.0
    return var_noise / signal if signal > 0 else math.inf


#: What beta is called in the reasons (identify's wording; replay passes its own).
BIAS_SUBJECT = "predicted bias of b from the position noise"


def choose_k(segments: list[tuple[np.ndarray, np.ndarray]], dt: float, duration: float, k_option: float | None,
             resolution: float | None = None, unit: str = "m", subject: str = BIAS_SUBJECT) -> KChoice:
    """The filter constant: ``k_option`` when given (with its predicted bias), else chosen from
    the head ``segments`` (``(time [s], position)`` per segment without gaps) of a log of
    ``duration`` seconds; ``resolution``: the log's stated encoder resolution (None: found);
    ``subject``: what ``beta`` is called in the reason."""
    longest = max(segments, key=lambda s: len(s[1])) if segments else (np.empty(0), np.empty(0))
    t_n, x_n = longest[0][:NOISE_SAMPLES], longest[1][:NOISE_SAMPLES]
    noise = measure(t_n, x_n, resolution, "metadata" if resolution is not None else "samples") \
        if len(x_n) >= 16 else None
    if k_option is not None:
        bias = predicted_bias(noise, segments, k_option, dt) if noise is not None else math.nan
        out = KChoice(k_option, "option", bias, noise, f"k = {_ms(k_option)} (--k)")
        if math.isfinite(bias) and bias > BIAS_BOUND or bias == math.inf:
            out.warnings.append(_bias_warning(bias, k_option, noise, unit))
        return out
    k_min = K_START * dt
    k_max = max(k_min, duration / (50.0 * MIN_BLOCKS))
    if noise is None or noise.noise == 0:
        why = "a noise-free position" if noise is not None else "too few samples to measure the noise"
        return KChoice(k_min, "log", 0.0 if noise is not None else math.nan, noise,
                       f"k = {_ms(k_min)} = {K_START:g} dt ({why}: the smallest candidate)")
    candidates = []
    j = 0
    while True:
        k = k_min * 2.0 ** (j / K_STEPS_PER_OCTAVE)
        if k > k_max * (1 + 1e-9):
            break
        beta = predicted_bias(noise, segments, k, dt)
        candidates.append((k, beta))
        if math.isfinite(beta) and beta <= BIAS_BOUND:
            reason = (f"k = {_ms(k)}: the smallest of {K_START:g} dt x 2^(j/{K_STEPS_PER_OCTAVE}) whose {subject} "
                      f"is <= {100 * BIAS_BOUND:g} % ({noise.describe(unit)}; "
                      f"predicted {100 * beta:.2g} %)")
            return KChoice(k, "log", beta, noise, reason, candidates=candidates)
        j += 1
    finite = [(k, b) for k, b in candidates if not math.isnan(b)]
    if not finite:
        return KChoice(k_min, "log", math.nan, noise, f"k = {_ms(k_min)} = {K_START:g} dt (the noise could not be "
                       f"weighed: too few samples)", candidates=candidates)
    k, beta = min(finite, key=lambda c: c[1])
    reason = (f"k = {_ms(k)}: the candidate with the smallest {subject} "
              f"({noise.describe(unit)}); none up to {_ms(k_max)} (the log's length allows no larger k) meets "
              f"{100 * BIAS_BOUND:g} %")
    return KChoice(k, "log", beta, noise, reason, warnings=[_bias_warning(beta, k, noise, unit)], candidates=candidates)


def _bias_warning(beta: float, k: float, noise: PositionNoise, unit: str) -> str:
    size = "the whole signal" if beta == math.inf else f"{100 * beta:.2g} %"
    return (f"the position noise ({noise.describe(unit)}) biases b low by about {size} at k = {_ms(k)} "
            f"(errors in the acceleration column); a larger --k lowers it")


def _ms(k: float) -> str:
    return f"{k * 1e3:.4g} ms"


def head_segments(t_ns: np.ndarray, x: np.ndarray, good: np.ndarray, dt: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """The good samples of a log's head (``t_ns`` [ns], position ``x``, ``good``: finite and
    usable) as segments without gaps (an interval over GAP_THRESHOLD dt) or bad samples, of at
    least 16 samples: ``(time [s] from the first sample, position)`` each, as identify cuts them."""
    if not len(t_ns):
        return []
    t_ns = np.asarray(t_ns, np.int64)
    cut = np.r_[True, np.diff(t_ns) > GAP_THRESHOLD * dt * 1e9] | ~good | np.r_[False, ~good[:-1]]
    edges = list(np.flatnonzero(cut)) + [len(t_ns)]
    out = []
    for s0, s1 in zip(edges[:-1], edges[1:]):
        if s1 - s0 >= 16 and good[s0:s1].all():
            out.append(((t_ns[s0:s1] - t_ns[0]) * 1e-9, np.asarray(x[s0:s1], np.float64)))
    return out
