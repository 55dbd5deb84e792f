"""Runs every benchmark script of this folder in turn and prints their Markdown (by hand, not in
CI; about 15 minutes, most of it writing the long logs once into $BENCH_DIR).

Usage: python benchmarks/run_all.py [--skip NAME ...]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
SCRIPTS = ["bench_batch.py", "bench_closed_loop.py", "bench_simulate.py", "bench_replay.py",
           "bench_decompression_limit.py", "bench_identify.py", "bench_chunk_groups.py", "bench_remote.py",
           "bench_pyadrc.py", "sweep_speedup.py"]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--skip", nargs="*", default=[], help="script names to leave out")
    args = ap.parse_args()
    failed = []
    for name in SCRIPTS:
        if name in args.skip or not os.path.exists(os.path.join(HERE, name)):
            continue
        print(f"\n## {name}\n", flush=True)
        code = subprocess.call([sys.executable, name], cwd=HERE)
        if code:
            failed.append(name)
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
