"""servo-cli simulate: steps per second with and without the MCAP log (drive-10khz, 60 s)."""
from __future__ import annotations

import os

from common import BENCH_DIR, machine, median_time, run

os.makedirs(BENCH_DIR, exist_ok=True)
out = os.path.join(BENCH_DIR, "sim.mcap")
n = 600_000
base = ["servo-cli", "simulate", "--scenario", "drive-10khz", "--duration", "60", "-q"]
t_none = median_time(lambda: run(base + ["--no-log"]), repeat=3)
t_drive = median_time(lambda: run(base + ["--log-topics", "drive", "-o", out, "--force"]), repeat=3)
t_all = median_time(lambda: run(base + ["-o", out, "--force"]), repeat=3)
size = os.path.getsize(out)
print(f"| simulate drive-10khz 60 s, no log | {n / t_none / 1e3:.0f} k steps/s |")
print(f"| simulate, log /drive only | {n / t_drive / 1e3:.0f} k steps/s |")
print(f"| simulate, log all 9 topics ({size / 1e6:.0f} MB, {9 * n / t_all / 1e6:.1f} M messages/s) | {n / t_all / 1e3:.0f} k steps/s |")
print(machine())
