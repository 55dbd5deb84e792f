"""Throughput of LogWriter / LogReader on a simulation-shaped log (not a test).

Run: python tests/log/bench_log.py [samples] [block] [--random] [--dir=DIR] [--repeat=R]
     [--level=L] [--workers=W]
9 channels (the servo-cli simulate topics, 1-8 float64 fields each), written in blocks of
``block`` samples; prints messages/s for writing (assembly + compression + I/O, fsync and
rename included) and reading, best and median of R runs.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time

import numpy as np

from servo_cli.log import LogReader, LogWriter, topics


def make_data(n: int, random: bool) -> dict[str, dict[str, np.ndarray]]:
    rng = np.random.default_rng(1)
    t = np.arange(n) * 1e-4
    data: dict[str, dict[str, np.ndarray]] = {}
    for k, (topic, schema) in enumerate(topics.TOPIC_SCHEMAS.items()):
        cols = {}
        for j, (name, typ) in enumerate(schema.fields):
            if typ == "int64":
                cols[name] = np.round(0.1 * np.sin(2 * np.pi * t) / 1e-7).astype(np.int64)
            elif random:
                cols[name] = rng.standard_normal(n)
            else:  # smooth signals plus a little noise, like a simulation
                cols[name] = np.sin(2 * np.pi * (k + 1) * t + j) + 1e-6 * rng.standard_normal(n)
        data[topic] = cols
    return data


def main() -> None:
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    n = int(args[0]) if args else 1_000_000
    block = int(args[1]) if len(args) > 1 else 100_000
    random = "--random" in sys.argv
    data = make_data(n, random)
    times = np.round(np.arange(n) * 1e-4 * 1e9).astype(np.int64)
    n_msgs = n * len(data)
    opts = dict(a[2:].split("=", 1) for a in sys.argv[1:] if a.startswith("--") and "=" in a)
    repeat = int(opts.get("repeat", 3))
    level = int(opts["level"]) if "level" in opts else None
    workers = int(opts.get("workers", 2))
    results: dict[str, list[float]] = {"write": [], "iter_blocks": [], "read_all": []}
    with tempfile.TemporaryDirectory(dir=opts.get("dir")) as tmp:
        path = os.path.join(tmp, "bench.mcap")
        for _ in range(repeat):
            start = time.perf_counter()
            with LogWriter(path, compression_level=level, workers=workers) as log:
                ids = {
                    topic: log.add_channel(topic, schema)
                    for topic, schema in topics.TOPIC_SCHEMAS.items()
                }
                for a in range(0, n, block):
                    b = min(n, a + block)
                    log.write(
                        times[a:b],
                        {
                            ids[tp]: {f: c[a:b] for f, c in cols.items()}
                            for tp, cols in data.items()
                        },
                    )
            results["write"].append(time.perf_counter() - start)
            start = time.perf_counter()
            count = 0
            with LogReader(path) as log:
                for blk in log.iter_blocks(list(data)):
                    count += sum(arrays["log_time"].size for arrays in blk.values())
            results["iter_blocks"].append(time.perf_counter() - start)
            assert count == n_msgs
            start = time.perf_counter()
            with LogReader(path) as log:
                out = log.read_all(list(data))
            results["read_all"].append(time.perf_counter() - start)
            assert np.array_equal(out["/control"]["voltage"], data["/control"]["voltage"])
            del out
        size = os.path.getsize(path)
    print(
        f"{n_msgs:,} messages, {size / 1e6:.1f} MB ({size / n_msgs:.1f} B/msg), "
        f"best/median of {repeat}:"
    )
    for what, walls in results.items():
        best, median = min(walls), float(np.median(walls))
        print(f"  {what:12s} {n_msgs / best / 1e6:6.2f} / {n_msgs / median / 1e6:6.2f} M msg/s")


if __name__ == "__main__":
    main()
