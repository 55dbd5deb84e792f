"""Helpers shared by the benchmark scripts."""
from __future__ import annotations

import os
import platform
import statistics
import subprocess
import sys
import time

BENCH_DIR = os.environ.get("BENCH_DIR", "/tmp/servo-uio-bench")


def median_time(fn, repeat: int = 5) -> float:
    """Median wall time of ``fn()`` over ``repeat`` runs [s]."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, {platform.system()} {platform.release()}"


def simulated_log(name: str, seconds: float, topics: str | None = "drive") -> str:
    """``$BENCH_DIR/NAME.mcap``: ``seconds`` of the drive-10khz scenario (``--log-topics topics``;
    None: every topic), written once and reused."""
    os.makedirs(BENCH_DIR, exist_ok=True)
    path = os.path.join(BENCH_DIR, f"{name}.mcap")
    if not os.path.exists(path):
        print(f"writing {path} ({seconds:g} s of 10 kHz log, topics {topics or 'all'}) ...", file=sys.stderr)
        extra = ["--log-topics", topics] if topics else []
        run(["servo-cli", "simulate", "--scenario", "drive-10khz", "--duration", str(seconds), *extra, "-o", path, "-q"])
    return path


def run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, check=True, capture_output=True, text=True, **kw)


def peak_rss_mb(cmd: list[str]) -> float:
    """Peak resident set size of a child process [MB], from /usr/bin/time -v."""
    p = subprocess.run(["/usr/bin/time", "-v", *cmd], capture_output=True, text=True, check=True)
    for line in p.stderr.splitlines():
        if "Maximum resident set size" in line:
            return int(line.rsplit(":", 1)[1]) / 1024.0
    raise RuntimeError("no RSS in /usr/bin/time output")
