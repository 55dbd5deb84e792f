"""servo-cli replay end to end (file to estimates) on 10 kHz drive logs, against mcap's Python
reader message by message on the same file; the general (per-message) path on a JSON log; peak
RSS for 1 h vs 1 min of log.

The logs are what a drive records (`servo-cli simulate --scenario drive-10khz --log-topics drive`),
written once into $BENCH_DIR (default /tmp/servo-uio-bench): 1 min (0.6M samples) and 1 h
(36M samples, ~1.5 GB)."""
from __future__ import annotations

import json
import os
import struct
import sys
import time

from common import BENCH_DIR, machine, median_time, peak_rss_mb, run, simulated_log

os.makedirs(BENCH_DIR, exist_ok=True)
HOUR = "--no-hour" not in sys.argv


def replay_rate(path: str, samples: int, repeat: int) -> float:
    t = median_time(lambda: run(["servo-cli", "replay", path, "-q", "--json"]), repeat=repeat)
    return samples / t


def mcap_message_by_message(path: str) -> tuple[int, float]:
    """foxglove's mcap reader, one message at a time, decoding each payload with struct."""
    from mcap.reader import make_reader

    unpack = struct.Struct("<4xqdd").unpack_from  # CDR header, encoder_counts, position, voltage
    t0 = time.perf_counter()
    n = 0
    with open(path, "rb") as fh:
        for _schema, _channel, message in make_reader(fh).iter_messages(topics=["/drive"], log_time_order=False):
            unpack(message.data)
            n += 1
    return n, time.perf_counter() - t0


def json_log(src: str) -> str:
    """The 1 min log rewritten as JSON messages with mcap's writer (the general decode path)."""
    path = os.path.join(BENCH_DIR, "m1_json.mcap")
    if os.path.exists(path):
        return path
    from mcap.writer import Writer

    from servo_cli.log import LogReader

    with LogReader(src) as r:
        d = r.read_all(["/drive"])["/drive"]
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start()
        sid = w.register_schema("Drive", "jsonschema", b"{}")
        ch = w.register_channel("/drive", "json", sid)
        for t, x, u in zip(d["log_time"].tolist(), d["position"].tolist(), d["voltage"].tolist()):
            w.add_message(ch, t, json.dumps({"x": x, "u": u}).encode(), t)
        w.finish()
    return path


minute = simulated_log("m1", 60)
n_min = 600_000
rate_min = replay_rate(minute, n_min, 5)
n_mcap, t_mcap = mcap_message_by_message(minute)
assert n_mcap == n_min
rate_mcap = n_mcap / t_mcap
print(f"| replay, 1 min of 10 kHz log (0.6M samples), end to end | {rate_min / 1e6:.2f} M samples/s |")
print(f"| mcap's Python reader, message by message, same file (read + struct decode only) | {rate_mcap / 1e6:.3f} M/s | ratio {rate_min / rate_mcap:.0f}x |")
jl = json_log(minute)
t_json = median_time(lambda: run(["servo-cli", "replay", jl, "-q", "--json", "--position", "/drive:x", "--voltage", "/drive:u",
                                  "--a", "-123", "--b", "0.69", "--k", "1e-3", "--p", "1000", "--L", "1000", "--sigma", "100"]), repeat=3)
print(f"| replay, general path (JSON messages), 1 min | {n_min / t_json / 1e6:.3f} M samples/s |")
rss_min = peak_rss_mb(["servo-cli", "replay", minute, "-q", "--json"])
print(f"| replay peak RSS, 1 min | {rss_min:.0f} MB |")
if HOUR:
    hour = simulated_log("h1", 3600)
    n_hour = 36_000_000
    rate_hour = replay_rate(hour, n_hour, 3)
    rss_hour = peak_rss_mb(["servo-cli", "replay", hour, "-q", "--json"])
    print(f"| replay, 1 h of 10 kHz log (36M samples, {os.path.getsize(hour) / 1e9:.2f} GB), end to end | {rate_hour / 1e6:.2f} M samples/s | ratio to mcap {rate_hour / rate_mcap:.0f}x |")
    print(f"| replay peak RSS, 1 h | {rss_hour:.0f} MB |")
print(machine())
