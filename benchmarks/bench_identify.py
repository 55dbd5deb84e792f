"""servo-cli identify end to end (file to fitted model) on 10 kHz drive logs: samples/s and peak
RSS for the linear friction models (coulomb, the default, and asymmetric) on 1 min and 1 h of
log, the nonlinear ones (stribeck, --ripple, both; in passes over the log, issue 20) on 1 min,
10 min and 1 h, and the residual-periodicity check's share (in-process, with and without it).
Each row also gives the process's CPU time (user + sys, /usr/bin/time -v: less sensitive to
other jobs on a shared machine than the wall time).

The logs are what a drive records (`servo-cli simulate --scenario drive-10khz --log-topics drive`),
written once into $BENCH_DIR (default /tmp/servo-uio-bench; the same files as bench_replay.py):
1 min (0.6M samples), 10 min (6M samples, 0.26 GB) and 1 h (36M samples, ~1.5 GB). The drive
scenario's load makes the fitted b negative, so the model file is refused (`-o` exits 1): the
commands print the result with `--json` instead (the same fit, the same work). `--no-hour`: skip
the 1 h log; `--nonlinear-only`: only the nonlinear rows (10 min, and 1 h unless --no-hour)."""
from __future__ import annotations

import os
import subprocess
import sys
import time

from common import BENCH_DIR, machine, median_time, peak_rss_mb, run, simulated_log

os.makedirs(BENCH_DIR, exist_ok=True)
HOUR = "--no-hour" not in sys.argv
NONLINEAR_ONLY = "--nonlinear-only" in sys.argv
NONLINEAR = [["--friction", "stribeck"], ["--ripple"], ["--friction", "stribeck", "--ripple"]]


def command(path: str, args: list[str]) -> list[str]:
    return ["servo-cli", "identify", path, "-q", "--json", *args]


def time_v(cmd: list[str]) -> tuple[float, float, float]:
    """(wall s, CPU s = user + sys, peak RSS MB) of a child process, from /usr/bin/time -v."""
    p = subprocess.run(["/usr/bin/time", "-v", *cmd], capture_output=True, text=True, check=True)
    got = {}
    for line in p.stderr.splitlines():
        key, _, value = line.strip().rpartition(": ")
        got[key] = value
    h, m, sec = ([0, 0] + got["Elapsed (wall clock) time (h:mm:ss or m:ss)"].split(":"))[-3:]
    wall = 3600 * float(h) + 60 * float(m) + float(sec)
    cpu = float(got["User time (seconds)"]) + float(got["System time (seconds)"])
    return wall, cpu, int(got["Maximum resident set size (kbytes)"]) / 1024.0


def row(what: str, path: str, samples: int, args: list[str], repeat: int) -> None:
    cmd = command(path, args)
    if repeat == 1:  # long runs: one, timed by /usr/bin/time
        t, cpu, rss = time_v(cmd)
        print(f"| identify {' '.join(args) or '(coulomb)'}, {what} | {samples / t / 1e6:.2f} M samples/s | "
              f"{t:.2f} s (CPU {cpu:.2f} s) | peak RSS {rss:.0f} MB |")
        return
    t = median_time(lambda: run(cmd), repeat=repeat)
    rss = peak_rss_mb(cmd)
    print(f"| identify {' '.join(args) or '(coulomb)'}, {what} | {samples / t / 1e6:.2f} M samples/s | "
          f"{t:.2f} s | peak RSS {rss:.0f} MB |")


def check_share(path: str) -> None:
    """In-process: identify with and without the residual-periodicity check (the CLI always runs it)."""
    from servo_cli.identify.identify import IdentifyOptions, identify

    identify(path, IdentifyOptions(check_periodicity=False))  # warm the page cache and imports
    with_check = median_time(lambda: identify(path, IdentifyOptions()), repeat=5)
    without = median_time(lambda: identify(path, IdentifyOptions(check_periodicity=False)), repeat=5)
    print(f"| identify in-process, 1 min: with the periodicity check {with_check:.2f} s, without {without:.2f} s | "
          f"check {with_check - without:.2f} s |")


print("| what | rate | wall | memory |")
print("| --- | ---: | ---: | ---: |")
if not NONLINEAR_ONLY:
    minute = simulated_log("m1", 60)
    n_min = 600_000
    run(command(minute, []))  # page cache
    row("1 min of 10 kHz log (0.6M samples)", minute, n_min, [], 5)
    row("1 min", minute, n_min, ["--friction", "asymmetric"], 5)
    for args in NONLINEAR:
        row("1 min", minute, n_min, args, 3)
    check_share(minute)
ten = simulated_log("m10", 600)
n_ten = 6_000_000
run(command(ten, []))  # page cache
for args in NONLINEAR:
    row("10 min of 10 kHz log (6M samples)", ten, n_ten, args, 1)
if HOUR:
    hour = simulated_log("h1", 3600)
    n_hour = 36_000_000
    size = f"{os.path.getsize(hour) / 1e9:.2f} GB"
    if not NONLINEAR_ONLY:
        row(f"1 h of 10 kHz log (36M samples, {size})", hour, n_hour, [], 3)
        row("1 h", hour, n_hour, ["--friction", "asymmetric"], 3)
    for args in NONLINEAR:
        row(f"1 h of 10 kHz log (36M samples, {size})", hour, n_hour, args, 1)
print(machine(), time.strftime("%Y-%m-%d"))
