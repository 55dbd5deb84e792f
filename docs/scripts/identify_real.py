"""identify on the real recordings of ../shared/real, when they are there (they are not part of
the repository: each folder's SOURCE.md gives its origin, columns and published model).

- ``ur10e_joint1``: a UR10e joint (rotary, a header-less CSV, ~94 Hz with 10 and 12 ms
  intervals): b at several k against the published inertia, and which timing path ran;
- ``xl330_pendulum``: a Dynamixel servo swinging a pendulum (~188 Hz, irregular): the 12 runs
  with --combine without a gravity term (the fit is poor, and says so); then the issue-22
  evaluation: one model from the kp 100/400 runs (``--combine``) with the gravity term
  ``--position-force 6.283185:1``, validated on the kp 200/800 runs (``--validate``), and the
  split the other way round: the gravity against the published ``m g l`` (in V, BAM m1's
  ``R/kt``), the relative force error on the held-out runs (target <= 35 %).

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

from servo_cli.identify.identify import IdentifyOptions, identify, parameters_error
from servo_cli.log import LogWriter, topics

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def write_log(path: str, t: np.ndarray, x: np.ndarray, u: np.ndarray) -> None:
    times = 1_000_000_000 + np.rint((t - t[0]) * 1e9).astype(np.int64)
    with LogWriter(path) as log:
        drive = log.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
        log.add_metadata(topics.METADATA_NAME, {"position_topic": f"{topics.DRIVE_TOPIC}:position",
                                                "voltage_topic": f"{topics.DRIVE_TOPIC}:voltage",
                                                "axis_units": "rotary"})  # both recordings are of rotary axes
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


#: BAM m1 in V (SOURCE.md): b, a, friction_coulomb, gravity amplitude m g l R/kt and phase q_offset.
PENDULUM_PUBLISHED = {"b": 0.096437, "a": -0.47789, "friction_coulomb": 0.10267, "gravity": 7.0822,
                      "phase": 0.017953}


def pooled_error(validation) -> float:
    """The relative force error of the held-out runs together: ||r|| / ||H u|| over all their samples."""
    rr = sum(v.residual_rms ** 2 * v.samples for v in validation)
    yy = sum(v.residual_rms ** 2 * v.samples / v.relative_force_error ** 2 for v in validation)
    return float(np.sqrt(rr / yy))


def pendulum_gravity(runs: dict[str, int]) -> None:
    """Issue 22: the gravity term, fitted on some runs and validated on the others."""
    pub = PENDULUM_PUBLISHED
    print("#### With the gravity term: `--combine --position-force 6.283185:1`, validated on the other runs\n")
    print(f"Published (BAM m1, in V): b = {pub['b']}, a = {pub['a']}, friction_coulomb = {pub['friction_coulomb']}, "
          f"gravity m g l R/kt = {pub['gravity']} V (m g l = 0.49 x 9.81 x 0.1 = 0.4807 N m) at phase "
          f"{pub['phase']} rad.\n")
    print("| fit on (kp) | validated on (kp) | b | a | friction_coulomb | offset | gravity A [total 95 %] | "
          "phase [total 95 %] | covered periods | fit error | held-out errors (each) | held-out, pooled |")
    print("| --- | --- | ---: | ---: | ---: | ---: | --- | --- | ---: | ---: | --- | ---: |")
    for fit_kp, val_kp in (((100, 400), (200, 800)), ((200, 800), (100, 400))):
        fit = [p for p, kp in runs.items() if kp in fit_kp]
        val = [p for p, kp in runs.items() if kp in val_kp]
        r = identify(fit[0], IdentifyOptions(min_speed=5e-3, position_force=("6.283185:1",)), combine=tuple(fit[1:]),
                     validate=tuple(val))
        p = r.parameters
        term = r.position_force[0]
        h = term.harmonics[0]
        lo, hi = h.extra["amplitude_interval95"]
        plo, phi = h.extra["phase_interval95"]
        each = ", ".join(f"{100 * v.relative_force_error:.3g}" for v in r.validation)
        print(f"| {'/'.join(map(str, fit_kp))} | {'/'.join(map(str, val_kp))} | {p['b']:.4g} | {p['a']:.4g} | "
              f"{p['friction_coulomb']:.3g} | {p['offset']:.3g} | {h.amplitude:.3g} [{lo:.3g}, {hi:.3g}] "
              f"({100 * (h.amplitude / pub['gravity'] - 1):+.3g} %) | {h.phase:.3g} [{plo:.3g}, {phi:.3g}] | "
              f"{term.extra['covered_periods']:.3g} | {100 * r.relative_force_error:.3g} % | {each} % | "
              f"{100 * pooled_error(r.validation):.3g} % |")
    # the published model on the same held-out runs, the same filters and selection (k of the last fit)
    published = {"b": pub["b"], "a": pub["a"], "friction_coulomb": pub["friction_coulomb"], "offset": 0.0,
                 "position_force_1_1_amplitude": pub["gravity"], "position_force_1_1_phase": pub["phase"]}
    for val_kp in ((200, 800), (100, 400)):
        val = [p for p, kp in runs.items() if kp in val_kp]
        checks = [parameters_error(v, "coulomb", published, IdentifyOptions(min_speed=5e-3), k=r.k,
                                   position_force=((2 * np.pi, 1),)) for v in val]
        print(f"Published model (m1, its gravity) on the kp {'/'.join(map(str, val_kp))} runs, the same filters "
              f"(k = {r.k:.3g} s): relative force error {', '.join(f'{100 * c.relative_force_error:.3g}' for c in checks)} "
              f"%, pooled {100 * pooled_error(checks):.3g} %.")
    print()


def pendulum(folder: str, tmp: str) -> None:
    paths = []
    runs: dict[str, int] = {}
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
        runs[path] = int(log["kp"])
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
    pendulum_gravity(runs)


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
