"""Where a replay's time goes, per thread (issue 15): the read-ahead thread (pread + zstd) and the
consumer (CRC, Message checks, field decoding, the estimators, the statistics), as CPU seconds per
million samples, with the consumer's top functions from cProfile.

Usage: python benchmarks/profile_replay_threads.py LOG [LOG ...] [--truth none]
"""
from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import servo_cli.log.reader as reader_mod
from servo_cli.replay.pipeline import ReplayOptions, replay


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("logs", nargs="+")
    ap.add_argument("--truth", default=None)
    ap.add_argument("--top", type=int, default=12)
    args = ap.parse_args()
    original = reader_mod.LogReader._load_batch
    loader = {"cpu": 0.0}

    def timed_load(self, batch):
        t0 = time.thread_time()
        try:
            return original(self, batch)
        finally:
            loader["cpu"] += time.thread_time() - t0

    reader_mod.LogReader._load_batch = timed_load
    options = ReplayOptions(truth=args.truth)
    print("| log | samples | wall [s] | consumer CPU [s/M samples] | read-ahead CPU [s/M samples] |\n"
          "| --- | ---: | ---: | ---: | ---: |")
    for path in args.logs:
        replay(path, options)  # warm the page cache
        loader["cpu"] = 0.0
        w0, c0 = time.perf_counter(), time.thread_time()
        result = replay(path, options)
        wall, cpu = time.perf_counter() - w0, time.thread_time() - c0
        m = result.samples / 1e6
        print(f"| {path} | {result.samples} | {wall:.3f} | {cpu / m:.4f} | {loader['cpu'] / m:.4f} |")
    prof = cProfile.Profile()
    prof.runcall(replay, args.logs[-1], options)
    print(f"\nconsumer thread of the last log, top {args.top} by own time (waits for the read-ahead "
          "thread show as 'acquire'):")
    pstats.Stats(prof).sort_stats("tottime").print_stats(args.top)


if __name__ == "__main__":
    main()
