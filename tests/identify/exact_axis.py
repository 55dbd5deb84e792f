"""An independent, exact simulator of the identified model for the identification tests.

The axis ``b x'' = a x' + u - Fc sign(x') - offset`` (Coulomb friction with sticking, a
constant force) under a voltage held over each sample interval is linear between the events
where the velocity reaches zero, so it is integrated **in closed form**, event by event (no
step size, no integrator of this project): with ``lam = a/b`` and ``s`` the sign of motion,

    v(t) = v_inf + (v0 - v_inf) e^{lam t},   v_inf = -(u - s Fc - offset) / a,
    x(t) = x0 + v_inf t + (v0 - v_inf) (e^{lam t} - 1) / lam,

the crossing of ``v = 0`` located exactly (``t* = ln(v_inf / (v_inf - v0)) / lam``); at rest the
axis sticks while ``|u - offset| <= Fc`` and starts in the direction of ``u - offset`` otherwise.

The voltage is a PD controller on the (optionally quantised and noisy) measured position,
tracking a sum of sines, plus a dither; it is computed at each sample from the measurement
there and held until the next sample (the design's convention: the log's voltage at ``t_n`` is
applied from ``t_n`` on). The sample times are ``t_n = t_{n-1} + dt (1 + jitter U(-1, 1))``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from servo_cli.log import LogWriter, topics


@dataclass
class Axis:
    b: float = 0.69  # kg
    a: float = -12.0  # N s/m (plant and viscous friction lumped)
    fc: float = 4.0  # N
    offset: float = 0.5  # N


@dataclass
class Run:
    time: np.ndarray  # s
    position: np.ndarray  # measured (quantised, noisy) [m]
    voltage: np.ndarray  # applied from each sample on [N]
    true_position: np.ndarray


def _advance(axis: Axis, x: float, v: float, u: float, h: float) -> tuple[float, float]:
    """Exact state after ``h`` seconds under the held input ``u``."""
    lam = axis.a / axis.b
    left = h
    for _ in range(8):  # a few events per interval at most
        if left <= 0:
            break
        if v == 0.0:
            net = u - axis.offset
            if abs(net) <= axis.fc:
                return x, 0.0  # sticks for the rest of the interval
            s = 1.0 if net > 0 else -1.0
        else:
            s = 1.0 if v > 0 else -1.0
        v_inf = -(u - s * axis.fc - axis.offset) / axis.a
        # does v reach 0 within `left`? (v moves monotonically from v towards v_inf)
        t_star = math.inf
        if v != 0.0 and v_inf * v < 0:
            t_star = math.log(v_inf / (v_inf - v)) / lam
        if t_star >= left:
            e = math.exp(lam * left)
            x += v_inf * left + (v - v_inf) * (e - 1.0) / lam
            v = v_inf + (v - v_inf) * e
            return x, v
        e = math.exp(lam * t_star)
        x += v_inf * t_star + (v - v_inf) * (e - 1.0) / lam
        v = 0.0
        left -= t_star
    return x, v


def simulate(axis: Axis, *, dt: float = 1e-3, duration: float = 6.0, jitter: float = 0.0, resolution: float = 0.0,
             noise: float = 0.0, seed: int = 0, amplitude: float = 0.05, frequencies=(0.7, 1.9, 4.3),
             kp: float = 2000.0, kd: float = 60.0, dither: float = 1.0) -> Run:
    """One run of the axis under the PD loop (see the module's docstring)."""
    rng = np.random.default_rng(seed)
    n = int(duration / dt)
    h = dt * (1 + jitter * rng.uniform(-1, 1, n))
    h[0] = 0.0
    t = np.cumsum(h)
    phases = rng.uniform(0, 2 * math.pi, len(frequencies))
    ref = sum(amplitude / (i + 1) * np.sin(2 * math.pi * f * t + p) for i, (f, p) in enumerate(zip(frequencies, phases)))
    dref = sum(amplitude / (i + 1) * 2 * math.pi * f * np.cos(2 * math.pi * f * t + p)
               for i, (f, p) in enumerate(zip(frequencies, phases)))
    wobble = dither * np.sin(2 * math.pi * 37.0 * t + rng.uniform(0, 6.3))
    xs, ys, us = np.empty(n), np.empty(n), np.empty(n)
    x = v = 0.0
    y_prev = 0.0
    for i in range(n):
        if i:
            x, v = _advance(axis, x, v, us[i - 1], h[i])
        y = x + (noise * rng.standard_normal() if noise else 0.0)
        if resolution:
            y = resolution * math.floor(y / resolution)
        vm = (y - y_prev) / h[i] if i else 0.0
        us[i] = kp * (ref[i] - y) + kd * (dref[i] - vm) + wobble[i]
        xs[i], ys[i] = x, y
        y_prev = y
    return Run(time=t, position=ys, voltage=us, true_position=xs)


def write(path, run: Run, *, t0_ns: int = 1_000_000_000, sample_time: float | None = None,
          times_ns: np.ndarray | None = None, **writer_options) -> None:
    """The run as a /drive log (position and voltage), with the metadata a drive would write.
    ``times_ns``: the log times to stamp the samples with (default: the run's own, from
    ``t0_ns``); ``writer_options``: passed to LogWriter (e.g. ``chunk_size``)."""
    times = t0_ns + np.rint(run.time * 1e9).astype(np.int64) if times_ns is None else np.asarray(times_ns, np.int64)
    with LogWriter(str(path), **writer_options) as log:
        drive = log.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
        meta = {"position_topic": f"{topics.DRIVE_TOPIC}:position", "voltage_topic": f"{topics.DRIVE_TOPIC}:voltage"}
        if sample_time is not None:
            meta["sample_time"] = repr(sample_time)
        log.add_metadata(topics.METADATA_NAME, meta)
        log.write(times, {drive: {"encoder_counts": np.zeros(len(times), np.int64), "position": run.position,
                                  "voltage": run.voltage}})


def truth(axis: Axis) -> dict[str, float]:
    """The parameters identify should find (its names)."""
    return {"b": axis.b, "a": axis.a, "friction_coulomb": axis.fc, "offset": axis.offset}
