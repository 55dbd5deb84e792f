"""Issue 15: replay against the bare read + decompress of the same file, measured side by side.

Rows (Markdown, one run; the files' runs interleaved, medians of --repeat):
1. the 1 h `/drive` log (36M samples): bare read + zstd + CRC of its chunks in one thread (the
   floor of one core), `LogReader.iter_blocks` (decoded to arrays, prefetch thread), and
   `servo-cli replay LOG -q --json` end to end (all four estimators), with the ratios;
2. `/drive` from a full simulation log (all topics, chunk groups) against a `/drive`-only log of
   the same duration: replay as it runs (scoring against `/truth/force`, which it then reads
   too) and with `--truth none`;
3. eight 5 min logs replayed as one command on 1 and on 2 workers (process pool and Dask);
4. peak RSS of replay on 1 min and 1 h.

Logs are written once into $BENCH_DIR (default /tmp/servo-uio-bench): `h1` (1 h, `/drive`,
1.5 GB), `m1` (1 min), `d5` and `full5` (5 min, `/drive` only and all topics), `fleet/` (8
copies of `d5`). Usage: python benchmarks/bench_decompression_limit.py [--repeat N] [--parts hour,full,fleet,rss]
"""
from __future__ import annotations

import argparse
import glob
import os
import shutil
import statistics
import time

from common import BENCH_DIR, machine, peak_rss_mb, run, simulated_log


def bare_read(path: str, topics: list[str]) -> tuple[float, int, int]:
    """Seconds to read, decompress and CRC-check every chunk holding ``topics`` in one thread;
    chunks; decompressed bytes."""
    from servo_cli.log import LogReader

    with LogReader(path, prefetch=False) as reader:
        f = reader._files[0]
        wanted = {reader.channel(t).id for t in topics}
        segments = [s for s in f.segments if wanted & set(s.message_index_offsets)]
        t0 = time.perf_counter()
        size = sum(len(f.load(s)) for s in segments)
        return time.perf_counter() - t0, len(segments), size


def iter_blocks(path: str, topics: list[str]) -> float:
    from servo_cli.log import LogReader

    t0 = time.perf_counter()
    with LogReader(path) as reader:
        for _ in reader.iter_blocks(topics):
            pass
    return time.perf_counter() - t0


def timed(cmd: list[str], env: dict | None = None) -> float:
    t0 = time.perf_counter()
    run(cmd, env=None if env is None else {**os.environ, **env})
    return time.perf_counter() - t0


def interleaved(fns: dict[str, callable], repeat: int) -> dict[str, float]:
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeat):
        for k, fn in fns.items():
            times[k].append(fn())
    return {k: statistics.median(v) for k, v in times.items()}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-fleet", action="store_true", help="the same as leaving fleet out of --parts")
    ap.add_argument("--parts", default="hour,full,fleet,rss", help="comma-separated: hour, full, fleet, rss")
    args = ap.parse_args()
    os.makedirs(BENCH_DIR, exist_ok=True)
    print(machine())
    print(f"load average before: {os.getloadavg()}")

    parts = set(args.parts.split(","))
    hour = simulated_log("h1", 3600)
    if "hour" in parts:
        hour_rows(hour, args.repeat)
    if "full" in parts:
        full_rows(args.repeat)
    if "fleet" in parts and not args.skip_fleet:
        fleet_rows(args.repeat)
    if "rss" in parts:
        minute = simulated_log("m1", 60)
        rss_min = peak_rss_mb(["servo-cli", "replay", minute, "-q", "--json"])
        rss_hour = peak_rss_mb(["servo-cli", "replay", hour, "-q", "--json"])
        print(f"\n| replay peak RSS | 1 min: {rss_min:.0f} MB | 1 h: {rss_hour:.0f} MB |")
    print(f"load average after: {os.getloadavg()}")


def hour_rows(hour: str, repeat: int) -> None:
    """1. the 1 h /drive log"""
    n = 36_000_000
    replay = ["servo-cli", "replay", hour, "-q", "--json"]
    t = interleaved({"bare": lambda: bare_read(hour, ["/drive"])[0], "blocks": lambda: iter_blocks(hour, ["/drive"]),
                     "replay": lambda: timed(replay)}, repeat)
    _, chunks, size = bare_read(hour, ["/drive"])
    print("\n| 1 h /drive log, 36M samples | time [s] | M samples/s | vs bare |\n| --- | ---: | ---: | ---: |")
    print(f"| bare read + zstd + CRC, one thread ({chunks} chunks, {size / 1e9:.2f} GB decompressed) "
          f"| {t['bare']:.2f} | {n / t['bare'] / 1e6:.1f} | 1.00 |")
    print(f"| `LogReader.iter_blocks` (decoded to arrays, prefetch thread) | {t['blocks']:.2f} | "
          f"{n / t['blocks'] / 1e6:.1f} | {t['blocks'] / t['bare']:.2f} |")
    print(f"| `{' '.join(replay[:2])} h1.mcap -q --json` (4 estimators, end to end) | {t['replay']:.2f} | "
          f"{n / t['replay'] / 1e6:.1f} | {t['replay'] / t['bare']:.2f} |")


def full_rows(repeat: int) -> None:
    """2. /drive from a full simulation log"""
    d5, full5 = simulated_log("d5", 300), simulated_log("full5", 300, None)
    n5 = 3_000_000
    fns = {
        "d5": lambda: timed(["servo-cli", "replay", d5, "-q", "--json"]),
        "full5": lambda: timed(["servo-cli", "replay", full5, "-q", "--json"]),
        "full5-none": lambda: timed(["servo-cli", "replay", full5, "-q", "--json", "--truth", "none"]),
        "read-d5": lambda: bare_read(d5, ["/drive"])[0],
        "read-full5": lambda: bare_read(full5, ["/drive"])[0],
        "read-full5-truth": lambda: bare_read(full5, ["/drive", "/truth/force"])[0],
    }
    t = interleaved(fns, repeat)
    print("\n| 5 min log (3M samples) | replay end to end | % of /drive-only | bare read [s] |\n"
          "| --- | ---: | ---: | ---: |")
    print(f"| /drive only ({os.path.getsize(d5) / 1e9:.2f} GB) | {n5 / t['d5'] / 1e6:.2f} M/s | 100 % | "
          f"{t['read-d5']:.3f} |")
    print(f"| all topics ({os.path.getsize(full5) / 1e9:.2f} GB), scored against /truth/force (read too) | "
          f"{n5 / t['full5'] / 1e6:.2f} M/s | {100 * t['d5'] / t['full5']:.0f} % | {t['read-full5-truth']:.3f} |")
    print(f"| all topics, `--truth none` | {n5 / t['full5-none'] / 1e6:.2f} M/s | "
          f"{100 * t['d5'] / t['full5-none']:.0f} % | {t['read-full5']:.3f} |")


def fleet_rows(repeat: int) -> None:
    """3. eight logs on 1 and 2 workers"""
    d5 = simulated_log("d5", 300)
    fleet = os.path.join(BENCH_DIR, "fleet")
    os.makedirs(fleet, exist_ok=True)
    for i in range(8):
        dst = os.path.join(fleet, f"log{i}.mcap")
        if not os.path.exists(dst):
            shutil.copyfile(d5, dst)
    pattern = os.path.join(fleet, "*.mcap")
    assert len(glob.glob(pattern)) == 8
    fns = {}
    for backend in ("processes", "dask"):
        for w in (1, 2):
            cmd = ["servo-cli", "replay", pattern, "-q", "--json", "--workers", str(w), "--backend", backend]
            fns[(backend, w)] = (lambda c=cmd: timed(c))
    one_core = ["servo-cli", "replay", pattern, "-q", "--json", "--workers", "1", "--backend", "processes"]
    fns[("processes-1core", 1)] = lambda: timed(one_core, {"SERVO_UIO_TASK_CORES": "1"})
    t = interleaved(fns, repeat)
    print("\n| 8 logs of 5 min (24M samples), one command | 1 worker [s] | 2 workers [s] | speed-up |\n"
          "| --- | ---: | ---: | ---: |")
    for backend in ("processes", "dask"):
        one, two = t[(backend, 1)], t[(backend, 2)]
        print(f"| `--backend {backend}` (1 worker: its read-ahead thread on the second core) | {one:.2f} | "
              f"{two:.2f} | {one / two:.2f}x |")
    one = t[("processes-1core", 1)]
    print(f"| `--backend processes`, 1 worker on one core (`SERVO_UIO_TASK_CORES=1`) | {one:.2f} | "
          f"{t[('processes', 2)]:.2f} | {one / t[('processes', 2)]:.2f}x |")


if __name__ == "__main__":
    main()
