"""identify on the real recordings of ../shared/real, when they are there (they are not part of
the repository: each folder's SOURCE.md gives its origin, columns and published model).

- ``ur10e_joint1``: a UR10e joint (rotary, a header-less CSV, ~94 Hz with 10 and 12 ms
  intervals): b at several k against the published inertia, and which timing path ran;
- ``xl330_pendulum``: a Dynamixel servo swinging a pendulum (~188 Hz, irregular): the 12 runs
  fitted one by one and with --combine (the rigid model has no gravity term: the fit is poor,
  and says so).

Each recording is converted into a temporary /drive log (position and voltage as its SOURCE.md
says) and identified with the library, as ``servo-cli identify`` does:

    python docs/scripts/identify_real.py [--real ../shared/real]
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import sys
import tempfile

import numpy as np

from servo_cli.identify.identify import IdentifyOptions, identify
from servo_cli.log import LogWriter, topics

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def write_log(path: str, t: np.ndarray, x: np.ndarray, u: np.ndarray) -> None:
    times = 1_000_000_000 + np.rint((t - t[0]) * 1e9).astype(np.int64)
    with LogWriter(path) as log:
        drive = log.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
        log.add_metadata(topics.METADATA_NAME, {"position_topic": f"{topics.DRIVE_TOPIC}:position",
                                                "voltage_topic": f"{topics.DRIVE_TOPIC}:voltage"})
        log.write(times, {drive: {"encoder_counts": np.zeros(len(t), np.int64), "position": x, "voltage": u}})


def ur10e(folder: str, tmp: str) -> None:
    data = np.loadtxt(os.path.join(folder, "ur-20_01_22-joint_1.csv"), delimiter=",")
    t = data[:, 0] - data[0, 0]
    keep = t < 60.0  # the hard stop at 60.4 s and the standstill after it left out
    path = os.path.join(tmp, "ur10e.mcap")
    write_log(path, t[keep], data[keep, 1], 10.0 * data[keep, 13])  # u = 10 N m/A x current
    print("### UR10e joint 1 (published b = 4.735 kg m^2, a = -21.256, friction_coulomb = 12.548, offset 0.196)\n")
    print("| k | b | total 95 % interval of b | a | friction_coulomb | timing |")
    print("| --- | ---: | --- | ---: | ---: | --- |")
    for k in (None, 0.05, 0.1, 0.2):
        r = identify(path, IdentifyOptions(k=k, min_speed=5e-3))
        lo, hi = r.interval95["b"]
        p = r.parameters
        label = f"{r.k:g} s (from the log)" if k is None else f"{k:g} s"
        print(f"| {label} | {p['b']:.3f} | [{lo:.3f}, {hi:.3f}] | {p['a']:.2f} | {p['friction_coulomb']:.2f} | "
              f"{r.timing['path']} |")
    print()


def pendulum(folder: str, tmp: str) -> None:
    paths = []
    for name in sorted(glob.glob(os.path.join(folder, "2026-*.json"))):
        with open(name) as fh:
            log = json.load(fh)
        e = log["entries"]
        t = np.array([r["timestamp"] for r in e])
        x = np.array([r["position"] for r in e])
        load = np.array([r["load"] for r in e], dtype=np.int64)
        load = np.where(load > 32767, load - 65536, load)  # two's complement
        u = load / 885.0 * np.array([r["input_volts"] for r in e])
        path = os.path.join(tmp, os.path.basename(name).replace(".json", ".mcap"))
        write_log(path, t, x, u)
        paths.append(path)
    print("### XL330 pendulum (published, in V: b = 0.0964, a = -0.478, friction_coulomb = 0.103, "
          "gravity 7.08 V)\n")
    r = identify(paths[0], IdentifyOptions(min_speed=5e-3), combine=tuple(paths[1:]))
    p = r.parameters
    print(f"12 runs with --combine: b = {p['b']:.4g}, a = {p['a']:.4g}, friction_coulomb = "
          f"{p['friction_coulomb']:.4g}, relative force error {100 * r.relative_force_error:.3g} %, "
          f"timing {r.timing['path']}, k = {r.k:g} s\n")
    for w in r.warnings:
        print(f"- warning: {w}")
    print()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--real", default=os.path.join(ROOT, "..", "shared", "real"))
    args = ap.parse_args()
    if not os.path.isdir(args.real):
        print(f"{args.real}: no real recordings here; nothing to do")
        return
    with tempfile.TemporaryDirectory() as tmp:
        if os.path.isdir(os.path.join(args.real, "ur10e_joint1")):
            ur10e(os.path.join(args.real, "ur10e_joint1"), tmp)
        if os.path.isdir(os.path.join(args.real, "xl330_pendulum")):
            pendulum(os.path.join(args.real, "xl330_pendulum"), tmp)


if __name__ == "__main__":
    sys.exit(main())
