"""Speed-up of `servo-cli sweep` from 1 to 2 workers, with Dask and with the process pool.

Runs, for each backend and worker count, the docs/tuning.md command

    servo-cli sweep --scenario drive-10khz --k 1e-4:1e-2:40log --workers N --backend B --json -q

`--repeat` times in interleaved order, each run waiting for an idle machine first (other work
on the cores would be measured too), and prints the median wall time of the whole command and
of its parallel phase (the tasks; the cluster's or pool's start-up apart), and the speed-ups.

    python benchmarks/sweep_speedup.py [--repeat 5] [--points 40]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time


def cpu_busy(interval: float = 1.0) -> float:
    """Fraction of all CPUs busy over ``interval`` seconds (Linux /proc/stat)."""
    def read():
        with open("/proc/stat") as f:
            v = [int(x) for x in f.readline().split()[1:]]
        idle = v[3] + v[4]
        return idle, sum(v)
    i0, t0 = read()
    time.sleep(interval)
    i1, t1 = read()
    return 1.0 - (i1 - i0) / max(t1 - t0, 1)


def wait_idle(limit: float = 0.1, timeout: float = 300.0) -> float:
    start = time.monotonic()
    while True:
        busy = cpu_busy()
        if busy < limit or time.monotonic() - start > timeout:
            return busy


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--points", type=int, default=40)
    ap.add_argument("--scenario", default="drive-10khz")
    ap.add_argument("--cli", default=None, help="command to run servo-cli (default: servo-cli)")
    args = ap.parse_args()
    cli = args.cli.split() if args.cli else ["servo-cli"]
    configs = [("dask", 1), ("dask", 2), ("processes", 1), ("processes", 2), ("serial", 1)]
    runs: dict = {c: [] for c in configs}
    for rep in range(args.repeat):
        for backend, workers in configs:
            busy = wait_idle()
            cmd = cli + ["sweep", "--scenario", args.scenario, "--k", f"1e-4:1e-2:{args.points}log",
                         "--workers", str(workers), "--backend", backend, "--json", "-q"]
            t0 = time.perf_counter()
            out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
            wall = time.perf_counter() - t0
            run = json.loads(out)["run"]
            runs[(backend, workers)].append((wall, run["compute_s"], run["startup_s"], run["shutdown_s"], busy))
            print(f"{rep} {backend:<9} {workers}  wall {wall:6.3f} s  tasks {run['compute_s']:6.3f} s  "
                  f"start-up {run['startup_s']:6.3f} s  shut-down {run['shutdown_s']:6.3f} s  "
                  f"(cpu busy before: {busy:.0%})", file=sys.stderr)
    print(f"{args.scenario}, {args.points} points, median of {args.repeat}")
    print(f"{'backend':<10}{'workers':>8}{'wall [s]':>10}{'tasks [s]':>11}{'start-up [s]':>14}{'shut-down [s]':>15}")
    med = {}
    for c, r in runs.items():
        med[c] = tuple(statistics.median(x[i] for x in r) for i in range(4))
        print(f"{c[0]:<10}{c[1]:>8}{med[c][0]:>10.3f}{med[c][1]:>11.3f}{med[c][2]:>14.3f}{med[c][3]:>15.3f}")
    for b in ("dask", "processes"):
        print(f"{b}: 1 -> 2 workers speed-up: whole command x{med[(b, 1)][0] / med[(b, 2)][0]:.2f}, "
              f"tasks x{med[(b, 1)][1] / med[(b, 2)][1]:.2f}")
    print(f"cores: {os.cpu_count()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
