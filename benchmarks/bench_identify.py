"""servo-cli identify end to end (file to fitted model) on 10 kHz drive logs: samples/s and peak
RSS for the linear friction models (coulomb, the default, and asymmetric) on 1 min and 1 h of
log, the nonlinear ones (stribeck, --ripple) on 1 min, and the residual-periodicity check's
share (in-process, with and without it).

The logs are what a drive records (`servo-cli simulate --scenario drive-10khz --log-topics drive`),
written once into $BENCH_DIR (default /tmp/servo-uio-bench; the same files as bench_replay.py):
1 min (0.6M samples) and 1 h (36M samples, ~1.5 GB). The drive scenario's load makes the fitted
b negative, so the model file is refused (`-o` exits 1): the commands print the result with
`--json` instead (the same fit, the same work). `--no-hour`: skip the 1 h log."""
from __future__ import annotations

import os
import sys
import time

from common import BENCH_DIR, machine, median_time, peak_rss_mb, run, simulated_log

os.makedirs(BENCH_DIR, exist_ok=True)
HOUR = "--no-hour" not in sys.argv


def command(path: str, args: list[str]) -> list[str]:
    return ["servo-cli", "identify", path, "-q", "--json", *args]


def row(what: str, path: str, samples: int, args: list[str], repeat: int) -> None:
    cmd = command(path, args)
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


minute = simulated_log("m1", 60)
n_min = 600_000
run(command(minute, []))  # page cache
print("| what | rate | wall | memory |")
print("| --- | ---: | ---: | ---: |")
row("1 min of 10 kHz log (0.6M samples)", minute, n_min, [], 5)
row("1 min", minute, n_min, ["--friction", "asymmetric"], 5)
row("1 min", minute, n_min, ["--friction", "stribeck"], 3)
row("1 min", minute, n_min, ["--ripple"], 3)
check_share(minute)
if HOUR:
    hour = simulated_log("h1", 3600)
    n_hour = 36_000_000
    size = f"{os.path.getsize(hour) / 1e9:.2f} GB"
    row(f"1 h of 10 kHz log (36M samples, {size})", hour, n_hour, [], 3)
    row("1 h", hour, n_hour, ["--friction", "asymmetric"], 3)
print(machine(), time.strftime("%Y-%m-%d"))
