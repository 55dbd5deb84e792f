"""servo-cli replay from S3 vs from the local disk: the same log, the same replay, samples/s.

The S3 server is moto's (``python -m moto.server``) in a separate process on 127.0.0.1 (no
network latency or bandwidth limit: what is measured is the cost of the HTTP range requests,
of the S3 client and of moto itself). The log is the 1 min 10 kHz drive log of
bench_replay.py (0.6M samples), in $BENCH_DIR (default /tmp/servo-uio-bench). For the remote
reads, fsspec's cache type and block size are varied; the range requests of one replay and the
bytes they fetch are counted (``S3File._fetch_range``). Every timing follows one untimed warm-up
replay (connection set-up, imports).

    python benchmarks/bench_remote.py [--seconds 60] [--repeat 5]

Prints a markdown table (docs/scale.md).
"""
from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import time

from common import machine, median_time, simulated_log

CACHES = [("readahead", 1 << 20), ("readahead", 4 << 20), ("readahead", 8 << 20), ("readahead", 16 << 20),
          ("none", 1 << 20), ("blockcache", 4 << 20), ("background", 4 << 20), ("bytes", 4 << 20)]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def drive_log(seconds: float) -> str:
    return simulated_log(f"remote_{seconds:g}s", seconds)


def start_moto() -> tuple[subprocess.Popen, str]:
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p", str(port)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    end = time.monotonic() + 30
    while time.monotonic() < end:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return proc, f"http://127.0.0.1:{port}"
        time.sleep(0.1)
    proc.kill()
    raise SystemExit("moto did not start")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    path = drive_log(args.seconds)
    proc, endpoint = start_moto()
    os.environ.update({"AWS_ACCESS_KEY_ID": "bench", "AWS_SECRET_ACCESS_KEY": "bench", "AWS_DEFAULT_REGION": "us-east-1",
                       "AWS_ENDPOINT_URL": endpoint})
    try:
        import boto3

        from servo_cli.common import storage
        from servo_cli.log import LogReader
        from servo_cli.replay.pipeline import ReplayOptions, replay

        boto3.client("s3").create_bucket(Bucket="bench")
        boto3.client("s3").upload_file(path, "bench", "runs/drive.mcap")
        url = "s3://bench/runs/drive.mcap"
        size = os.path.getsize(path)
        opts = ReplayOptions(estimators=("uio",))
        samples = replay(path, opts).samples

        import s3fs.core

        counted = {"requests": 0, "bytes": 0}
        fetch = s3fs.core.S3File._fetch_range

        def counting_fetch(self, start, end):
            counted["requests"] += 1
            counted["bytes"] += end - start
            return fetch(self, start, end)

        s3fs.core.S3File._fetch_range = counting_fetch

        def rate(src):
            replay(src, opts)  # warm-up
            return samples / median_time(lambda: replay(src, opts), repeat=args.repeat)

        def one_replay(src):
            counted.update(requests=0, bytes=0)
            replay(src, opts)
            return counted["requests"], counted["bytes"]

        local = rate(path)
        print(f"machine: {machine()}")
        print(f"log: {args.seconds:g} s of 10 kHz drive log, {samples} samples, {size / 1e6:.1f} MB, "
              f"{LogReader(path).chunk_count} chunks; replay --estimator uio; median of {args.repeat}\n")
        print("| source | cache_type | block | samples/s | MB/s | vs local | requests | fetched/size |")
        print("| --- | --- | --- | ---: | ---: | ---: | ---: | ---: |")
        print(f"| local file | - | - | {local:.3g} | {local * size / samples / 1e6:.0f} | 1 | - | - |")
        for cache, block in CACHES:
            storage.READ_CACHE, storage.READ_BLOCK = cache, block
            r = rate(url)
            requests, fetched = one_replay(url)
            print(f"| s3 (moto, loopback) | {cache} | {block >> 20} MiB | {r:.3g} | {r * size / samples / 1e6:.0f} | "
                  f"{r / local:.2f} | {requests} | {fetched / size:.2f} |")
    finally:
        proc.terminate()
        proc.wait(timeout=10)


if __name__ == "__main__":
    main()
