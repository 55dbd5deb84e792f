"""Batch UIO over 10M samples from Python (C++ loop) vs scipy.signal.lfilter computing the same
F_hat: x2f and uf are IIR filters (FOH on the velocity, ZOH on the voltage), then
F_hat = uf + (a + b/k) x2f - (b/k) x2."""
from __future__ import annotations

import math
import sys

import numpy as np
from scipy.signal import lfilter

from common import machine, median_time

import servo_cli as su

N = int(sys.argv[1]) if len(sys.argv) > 1 else 10_000_000
a, b, k, dt = -123.0, 0.69, 1e-3, 1e-5
rng = np.random.default_rng(1)
t = np.arange(N) * dt
velocity = 0.6 * np.cos(2 * np.pi * t) + 1e-3 * rng.standard_normal(N)
voltage = 100 * np.sin(2 * np.pi * t) + rng.standard_normal(N)
position = np.zeros(N)
# the sample convention: the voltage held over the interval ending at n
u_prev = np.concatenate([[0.0], voltage[:-1]])

r = dt / k
pole = math.exp(-r)
c = -math.expm1(-r) / r


def scipy_uio():
    x2f = lfilter([1 - c, c - pole], [1, -pole], velocity)
    uf = lfilter([-math.expm1(-r)], [1, -pole], u_prev)
    return uf + (a + b / k) * x2f - (b / k) * velocity


def ours():
    return su.Uio(a=a, b=b, k=k, dt=dt).run(position, velocity, u_prev)


ref, mine = scipy_uio(), ours()
err = float(np.max(np.abs(ref - mine)))
t_scipy = median_time(scipy_uio)
t_ours = median_time(ours)
print(f"N = {N}, max |difference| = {err:.3g} N")
print(f"| batch UIO, {N / 1e6:g}M samples | servo_uio {t_ours * 1e3:.1f} ms ({N / t_ours / 1e6:.0f} M/s) | "
      f"scipy.signal.lfilter {t_scipy * 1e3:.1f} ms | {t_scipy / t_ours:.1f}x |")
print(machine())
