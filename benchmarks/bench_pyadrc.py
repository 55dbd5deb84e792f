"""pyadrc's ESO per step (the Python peer a user would pick) against this project's ESO per
step (a Python call into C++) and in batch (Eso.run, the loop in C++)."""
from __future__ import annotations

import numpy as np
import pyadrc

from common import machine, median_time

import servo_cli as su

N = 200_000
dt = 1e-4
rng = np.random.default_rng(2)
y = rng.standard_normal(N) * 1e-3
u = rng.standard_normal(N)
r = np.zeros(N)
yl, ul, rl = y.tolist(), u.tolist(), r.tolist()


def peer():
    adrc = pyadrc.StateSpace(order=1, delta=dt, b0=1 / 0.69, w_cl=100.0, k_eso=10.0)
    for i in range(N):
        adrc(yl[i], ul[i], rl[i])


def ours_step():
    eso = su.Eso(a=-123.0, b=0.69, p=1000.0, dt=dt)
    step = eso.step
    for i in range(N):
        step(0.0, yl[i], ul[i])


def ours_batch():
    su.Eso(a=-123.0, b=0.69, p=1000.0, dt=dt).run(np.zeros(N), y, u)


t_peer = median_time(peer, repeat=3) / N
t_step = median_time(ours_step, repeat=3) / N
t_batch = median_time(ours_batch, repeat=5) / N
print(f"| pyadrc StateSpace (first-order ADRC: ESO + control law) per step | {t_peer * 1e9:.0f} ns |")
print(f"| servo_uio Eso.step from Python, per step | {t_step * 1e9:.0f} ns | {t_peer / t_step:.0f}x faster |")
print(f"| servo_uio Eso.run (batch, loop in C++), per sample | {t_batch * 1e9:.1f} ns | {t_peer / t_batch:.0f}x faster |")
print(f"pyadrc {getattr(pyadrc, '__version__', '')}; {machine()}")
