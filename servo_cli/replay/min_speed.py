"""identify's ``--min-speed auto``: the speed below which the friction model is left out, from the log.

It lives in the replay stage, below identify, so that replay's online identification
(:mod:`.online`, ``replay --online-identify``) derives its threshold by the same rule
(docs/architecture.md).

The friction models are invalid near zero velocity (stiction, presliding, the dwell of a
reversal), and there ``sign(v)`` of the velocity estimate is decided by its noise. The default
threshold is derived from the log's head (the samples :mod:`.choose_k` weighs), with no
constant in m/s, so a rotary axis in rad/s (or a log in mm) gets the same selection as a
linear one in m/s:

    min_speed = max(SPEED_FRACTION v_99, NOISE_FACTOR sigma_v)

- ``v_99``: the 99th percentile of ``|v|``, ``v`` the identification's velocity estimate
  (``s/(k_v s+1)^2 x``, ``k_v = dt``, each segment's intervals as they come) on the head's
  gap-free segments after their first ``VELOCITY_WARMUP`` samples: the scale of the motion.
  ``SPEED_FRACTION`` = 0.1 % of it is a speed at which the axis spends, on a sine, a share
  ``2/pi asin(1e-3)`` = 0.06 % of its time: the threshold only removes the reversals.
- ``sigma_v = sigma_x sqrt(G_v)``: the standard deviation of that velocity estimate from the
  position noise ``sigma_x`` (:func:`servo_cli.log.position_noise.measure`: at least the
  quantisation's ``q / sqrt(12)``), ``G_v = sum h_v^2`` the gain of its discrete impulse
  response at ``dt`` (``0.103 / dt^2``). ``NOISE_FACTOR`` = 3: at ``3 sigma_v`` the sign of the
  estimate is the sign of the velocity for 99.87 % of the samples (normal noise).

On the logs of this project (docs/identify.md, "Near zero velocity"; the former constant was
5e-4 m/s): EMPS (1 kHz, 50 nm encoder, |v| up to 0.125 m/s) gets 1.25e-4 m/s (the fraction;
the noise floor 3 sigma_v is 1.9e-5 m/s), the simulated 10 kHz drives with a 0.1 um encoder
(|v| up to 0.63 m/s) 6.3e-4 m/s (the floor 3.2e-4), the UR10e joint (94 Hz, a 1e-4 rad
lattice, |v| up to 0.97 rad/s) 3.7e-3 rad/s (the noise floor: its velocity estimate from
1e-4 rad steps every 10 ms is that noisy).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from servo_cli import _core
from servo_cli.log.position_noise import PositionNoise, measure
from servo_cli.replay.timing import regular_or_intervals

#: The velocity estimate's filter constant ``k_v``, in sample times: ``s/(k_v s+1)^2 x`` (identify's
#: filters, servo_cli.identify.filters, and the OnlineIdentifier's short chain use the same).
VELOCITY_K_SAMPLES = 1

#: The threshold is at least this share of the 99th percentile of the speed.
SPEED_FRACTION = 1e-3
#: ... and at least this many standard deviations of the velocity estimate's noise.
NOISE_FACTOR = 3.0
#: Samples at a segment's start left out of the speed percentile (the estimate settling: 10 k_v).
VELOCITY_WARMUP = 10 * VELOCITY_K_SAMPLES
#: The noise is measured on at most this many samples of the head's longest segment (as choose_k).
NOISE_SAMPLES = 100_000


@dataclass(frozen=True)
class MinSpeedChoice:
    """The speed threshold and how it was chosen."""

    min_speed: float
    source: str  # "option" (--min-speed) or "log" (derived here)
    reason: str
    v99: float = math.nan
    noise_speed: float = math.nan  # sigma_v of the velocity estimate

    def as_dict(self) -> dict:
        out = {"min_speed": self.min_speed, "min_speed_source": self.source, "min_speed_reason": self.reason}
        if self.source == "log":
            out.update({"speed_p99": self.v99, "velocity_noise": self.noise_speed,
                        "speed_fraction": SPEED_FRACTION, "noise_factor": NOISE_FACTOR})
        return out


def given(min_speed: float, unit: str = "m/s") -> MinSpeedChoice:
    """The choice of ``--min-speed VALUE``."""
    return MinSpeedChoice(float(min_speed), "option", f"--min-speed {min_speed:g} {unit}")


def velocity_noise_gain(dt: float) -> float:
    """``sum h_v^2`` of the velocity estimate's response to a unit impulse in the position at ``dt``."""
    n = 64 * VELOCITY_K_SAMPLES + 4
    chains = _core.IdentificationChains(10 * dt, dt, 1, VELOCITY_K_SAMPLES * dt)
    chains.reset_position(0.0)
    x = np.zeros(n)
    x[1] = 1.0
    v = chains.front(x, np.zeros(n), None)[3]
    return float(np.sum(v * v))


def speed_percentile(segments: list[tuple[np.ndarray, np.ndarray]], dt: float, q: float = 99.0) -> float:
    """The ``q``-th percentile of ``|v|`` of the velocity estimate over the segments (``(time [s],
    position)`` each, gap-free), after each one's first VELOCITY_WARMUP samples; NaN when none."""
    speeds = []
    for t, x in segments:
        if len(x) <= VELOCITY_WARMUP + 2:
            continue
        chains = _core.IdentificationChains(10 * dt, dt, 1, VELOCITY_K_SAMPLES * dt)
        chains.reset_position(float(x[0]))
        d = np.diff(t, prepend=t[0] - dt)
        d[0] = dt
        v = chains.front(np.ascontiguousarray(x, dtype=np.float64), np.zeros(len(x)), regular_or_intervals(d, dt))[3]
        speeds.append(np.abs(v[VELOCITY_WARMUP:]))
    if not speeds:
        return math.nan
    return float(np.percentile(np.concatenate(speeds), q))


def derive(segments: list[tuple[np.ndarray, np.ndarray]], dt: float, noise: PositionNoise | None = None,
           resolution: float | None = None, unit: str = "m/s") -> MinSpeedChoice | None:
    """``min_speed`` from the head ``segments`` (module notes); ``noise``: the position noise
    when already measured (choose_k's), else measured here (``resolution``: the log's stated
    encoder resolution). ``None`` when the head holds no usable motion."""
    v99 = speed_percentile(segments, dt)
    if noise is None and segments:
        t, x = max(segments, key=lambda s: len(s[1]))
        if len(x) >= 16:
            noise = measure(t[:NOISE_SAMPLES], x[:NOISE_SAMPLES], resolution,
                            "metadata" if resolution is not None else "samples")
    sigma_v = noise.noise * math.sqrt(velocity_noise_gain(dt)) if noise is not None else 0.0
    if not (math.isfinite(v99) and v99 > 0):
        return None
    by_speed, by_noise = SPEED_FRACTION * v99, NOISE_FACTOR * sigma_v
    value = max(by_speed, by_noise)
    which = (f"{100 * SPEED_FRACTION:g} % of the 99th-percentile speed {v99:.4g} {unit}" if by_speed >= by_noise else
             f"{NOISE_FACTOR:g} x the velocity estimate's noise {sigma_v:.3g} {unit} rms (from the position noise; "
             f"{100 * SPEED_FRACTION:g} % of the 99th-percentile speed {v99:.4g} {unit} is lower)")
    return MinSpeedChoice(value, "log", f"--min-speed auto: {value:.3g} {unit} = {which}", v99, sigma_v)
