"""Coverage of identify's 95 % intervals (statistical and total) on simulated logs.

The coulomb logs come from tests/identify/exact_axis.py: the axis ``b x'' = a x' + u - Fc sign(x') -
offset`` integrated in closed form event by event (sticking at rest included), under a PD loop
tracking a random sum of sines, at sample times with optional jitter, an optional encoder
quantisation and optional Gaussian noise. For each condition and seed, ``identify`` (default
options, k chosen from the log) is run and each parameter's truth is checked against the printed
interval (``interval95``: total) and against the random part alone (``t stderr``).

The nonlinear models (stribeck + ripple) on this project's closed loop (tests/identify/identify_logs.py),
the reference's frequency and amplitude varied.

    python docs/scripts/identify_coverage.py [--seeds 20] [--nonlinear-seeds 10]
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "tests", "identify"))

import exact_axis as ea  # noqa: E402
import numpy as np  # noqa: E402

from servo_cli.identify.identify import IdentifyOptions, identify  # noqa: E402

CONDITIONS = {
    "1 kHz, noise-free": dict(dt=1e-3),
    "1 kHz, jitter +-30 %": dict(dt=1e-3, jitter=0.3),
    "1 kHz, 1 um noise": dict(dt=1e-3, noise=1e-6),
    "10 kHz, noise-free": dict(dt=1e-4, duration=4.0),
    "10 kHz, 1 um encoder": dict(dt=1e-4, duration=4.0, resolution=1e-6),
    "10 kHz, 1 um encoder, jitter +-30 %": dict(dt=1e-4, duration=4.0, resolution=1e-6, jitter=0.3),
}
#: Alternated over the seeds: Coulomb levels from 1 to 10 N against peak forces of ~100 N.
AXES = [ea.Axis(), ea.Axis(b=2.0, a=-30.0, fc=10.0, offset=-1.0), ea.Axis(fc=1.0, offset=0.2)]


#: The nonlinear models on this project's closed loop (Stribeck friction and a ripple, the
#: NOTES.md values; identify_logs.BASE: 10 kHz, a 0.1 um encoder), the reference varied by seed.
NONLINEAR_TRUTH = {"b": 0.69, "a": -133.0, "friction_coulomb": 10.0, "friction_static": 20.0,
                   "stribeck_velocity": 0.1, "ripple_amplitude": 5.0, "ripple_omega": 314.0}


def run_nonlinear(seeds: int, tmp: str) -> dict:
    from identify_logs import make_log

    hits, stat_hits, errors, widths = {}, {}, {}, {}
    t0 = time.time()
    for seed in range(seeds):
        path = os.path.join(tmp, "nl.mcap")
        if os.path.exists(path):
            os.remove(path)
        make_log(path, reference_frequency=1.5 + 0.25 * seed, reference_amplitude=0.04 + 0.005 * (seed % 4))
        r = identify(path, IdentifyOptions(friction="stribeck", ripple=True))
        stat = r.statistical_interval95()
        for p, true in NONLINEAR_TRUTH.items():
            lo, hi = r.interval95[p]
            hits.setdefault(p, []).append(int(lo <= true <= hi))
            stat_hits.setdefault(p, []).append(int(stat[p][0] <= true <= stat[p][1]))
            errors.setdefault(p, []).append(abs(r.parameters[p] / true - 1))
            widths.setdefault(p, []).append((hi - lo) / 2 / abs(true))
    return {"condition": "stribeck + ripple, 10 kHz, 0.1 um encoder", "seeds": seeds, "seconds": time.time() - t0,
            "total": {p: sum(v) / len(v) for p, v in hits.items()},
            "statistical": {p: sum(v) / len(v) for p, v in stat_hits.items()},
            "max_error": {p: max(v) for p, v in errors.items()},
            "median_width": {p: float(np.median(v)) for p, v in widths.items()}}


def table(rows: list[dict], title: str) -> None:
    params = list(rows[0]["total"])
    print(f"{title}, total (statistical alone):\n")
    print("| condition | " + " | ".join(f"`{p}`" for p in params) + " |")
    print("| --- | " + " | ".join("---:" for _ in params) + " |")
    for r in rows:
        cells = [f"{100 * r['total'][p]:.0f} % ({100 * r['statistical'][p]:.0f} %)" for p in params]
        print(f"| {r['condition']} | " + " | ".join(cells) + " |")
    print("\nLargest relative error / median relative half-width of the total interval:\n")
    print("| condition | " + " | ".join(f"`{p}`" for p in params) + " |")
    print("| --- | " + " | ".join("---:" for _ in params) + " |")
    for r in rows:
        cells = [f"{100 * r['max_error'][p]:.2g} % / {100 * r['median_width'][p]:.2g} %" for p in params]
        print(f"| {r['condition']} | " + " | ".join(cells) + " |")
    print()


def run(seeds: int) -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, cond in CONDITIONS.items():
            hits: dict[str, list[int]] = {}
            stat_hits: dict[str, list[int]] = {}
            errors: dict[str, list[float]] = {}
            widths: dict[str, list[float]] = {}
            t0 = time.time()
            for seed in range(seeds):
                axis = AXES[seed % len(AXES)]
                path = os.path.join(tmp, "log.mcap")
                ea.write(path, ea.simulate(axis, seed=seed, **{"duration": 6.0, **cond}))
                r = identify(path, IdentifyOptions())
                stat = r.statistical_interval95()
                for p, true in ea.truth(axis).items():
                    lo, hi = r.interval95[p]
                    slo, shi = stat[p]
                    hits.setdefault(p, []).append(int(lo <= true <= hi))
                    stat_hits.setdefault(p, []).append(int(slo <= true <= shi))
                    errors.setdefault(p, []).append(abs(r.parameters[p] / true - 1))
                    widths.setdefault(p, []).append((hi - lo) / 2 / abs(true))
            rows.append({"condition": name, "seeds": seeds, "seconds": time.time() - t0,
                         "total": {p: sum(v) / len(v) for p, v in hits.items()},
                         "statistical": {p: sum(v) / len(v) for p, v in stat_hits.items()},
                         "max_error": {p: max(v) for p, v in errors.items()},
                         "median_width": {p: float(np.median(v)) for p, v in widths.items()}})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--nonlinear-seeds", type=int, default=10)
    args = ap.parse_args()
    table(run(args.seeds), f"Coverage of the truth by the 95 % intervals, coulomb, {args.seeds} seeds each")
    if args.nonlinear_seeds:
        with tempfile.TemporaryDirectory() as tmp:
            table([run_nonlinear(args.nonlinear_seeds, tmp)],
                  f"The nonlinear models, --friction stribeck --ripple, {args.nonlinear_seeds} trajectories")


if __name__ == "__main__":
    main()
