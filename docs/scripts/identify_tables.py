#!/usr/bin/env python3
"""The tables of docs/identify.md, computed with the library (as `servo-cli identify` does).

Run from the repository root (a minute; writes its logs into a temporary folder):

    python docs/scripts/identify_tables.py

Prints Markdown: the EMPS estimation recording against the published IDIM-LS values (symmetric
and sec. 4.2 asymmetric), the cross-validation on the pulses recording, the replay with the
identified model against docs/emps.md, and the simulated axis.
"""
from __future__ import annotations

import os
import tempfile

import numpy as np
import scipy.io

from servo_cli.identify.friction_fit import fit_coulomb_offset, position_uio_estimate
from servo_cli.identify.identify import IdentifyOptions, identify, parameters_error
from servo_cli.log.importers import EMPS, import_arrays, import_mat
from servo_cli.sim.scenario import Scenario
from servo_cli.sim.simulation_log import simulate_to_log

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DATA = os.path.join(ROOT, "data", "emps")
PUBLISHED = {"b": 95.1089, "a": -203.5034, "friction_coulomb": 20.3935, "offset": -3.1648}
ASYM = {"b": 95.1540, "friction_viscous_positive": 166.7061, "friction_coulomb_positive": 20.1440,
        "friction_viscous_negative": 240.4236, "friction_coulomb_negative": 20.6277}
ASYM["a"] = -(ASYM["friction_viscous_positive"] + ASYM["friction_viscous_negative"]) / 2
SIM = dict(reference_frequency=2.0, reference_amplitude=0.05, load_amplitude=0.0, k=2e-3, smo_k=2e-3, p=1000.0,
           L=1000.0, measurement="encoder", encoder_resolution=1e-7)


def row(name, value, stderr, ref, unit=""):
    diff = f"{100 * (value / ref - 1):+.2f} %" if ref else f"{value - ref:+.4f}"
    return f"| `{name}` | {value:.4f} | {stderr:.3g} | {ref:.4f} | {diff} |"


def emps(tmp):
    est, pul = os.path.join(tmp, "emps.mcap"), os.path.join(tmp, "pulses.mcap")
    import_mat(os.path.join(DATA, "DATA_EMPS.mat"), est, **EMPS)
    d = scipy.io.loadmat(os.path.join(DATA, "DATA_EMPS_PULSES.mat"))
    import_arrays(d["t"].ravel(), d["qm"].ravel(), d["vir"].ravel(), pul, voltage_gain=float(d["gtau"].item()))
    print("### EMPS, coulomb\n\n| parameter | identified | stderr | published | difference |\n| --- | ---: | ---: | ---: | ---: |")
    r = identify(est, IdentifyOptions(), validate=(pul,))
    for name, ref in PUBLISHED.items():
        print(row(name, r.parameters[name], r.stderr[name], ref))
    print(f"\nfit: relative force error {100 * r.relative_force_error:.3f} %, residual {r.residual_rms:.3f} N rms, "
          f"condition {r.condition:.3g}, {r.samples_used} of {r.samples} samples, {r.blocks} blocks\n")
    print("### EMPS, asymmetric\n\n| parameter | identified | stderr | sec. 4.2 | difference |\n| --- | ---: | ---: | ---: | ---: |")
    ra = identify(est, IdentifyOptions(friction="asymmetric"), validate=(pul,))
    for name, ref in ASYM.items():
        print(row(name, ra.parameters[name], ra.stderr[name], ref))
    print(f"\nfit: relative force error {100 * ra.relative_force_error:.3f} %, residual {ra.residual_rms:.3f} N rms\n")
    print("### Relative force error, same filters and samples\n\n| model | parameters | DATA_EMPS (estimation) | "
          "DATA_EMPS_PULSES (validation) |\n| --- | --- | ---: | ---: |")
    for kind, ours, pub in (("coulomb", r, PUBLISHED), ("asymmetric", ra, ASYM)):
        pe, pp = (parameters_error(f, kind, pub, IdentifyOptions(), k=ours.k) for f in (est, pul))
        print(f"| {kind} | identified | {100 * ours.relative_force_error:.3f} % | "
              f"{100 * ours.validation[0].relative_force_error:.3f} % |")
        print(f"| {kind} | published | {100 * pe.relative_force_error:.3f} % | {100 * pp.relative_force_error:.3f} % |")
    m = scipy.io.loadmat(os.path.join(DATA, "DATA_EMPS.mat"))
    q, v, g = m["qm"].ravel(), m["vir"].ravel(), float(m["gtau"].item())
    t = np.arange(q.size) * 1e-3
    print("\n### Replay with the identified model (docs/emps.md's fit: UIO k = 10 ms, |v_f| >= 0.01 m/s)\n\n"
          "| a, b | Fc [N] | offset [N] | residual rms [N] |\n| --- | ---: | ---: | ---: |")
    for label, a, b in (("published", PUBLISHED["a"], PUBLISHED["b"]), ("identified (coulomb)", r.parameters["a"], r.parameters["b"])):
        f, vf = position_uio_estimate(q, v, a=a, b=b, k=0.01, dt=1e-3, voltage_gain=g)
        fit = fit_coulomb_offset(vf, f, min_speed=0.01, mask=t >= 0.1)
        print(f"| {label} | {fit.fc:.4f} | {fit.offset:.4f} | {fit.residual_rms:.4f} |")
    print("\n### EMPS, coulomb: sensitivity to the near-zero-velocity handling\n\n| --min-speed | --max-low-weight |"
          " b | a | friction_coulomb | offset |\n| ---: | ---: | ---: | ---: | ---: | ---: |")
    for ms, w in ((None, 0.1), (5e-4, 0.1), (2e-3, 0.1), (5e-4, 0.02), (2e-3, 0.02)):
        fit = identify(est, IdentifyOptions(min_speed=ms, max_low_weight=w, check_periodicity=False))
        p = fit.parameters
        label = f"auto ({fit.min_speed:.3g})" if ms is None else f"{ms:g}"
        print(f"| {label} | {w:g} | {p['b']:.3f} | {p['a']:.2f} | {p['friction_coulomb']:.3f} | {p['offset']:.3f} |")


def simulated(tmp):
    print("\n### Simulated axis (Stribeck + ripple, no load), --friction stribeck --ripple\n\n"
          "| parameter | true | 10 kHz, --k 3e-3 | 1 kHz, --k 2e-3 |\n| --- | ---: | ---: | ---: |")
    runs = {}
    for name, dt, sub, dur, k in (("10k", 1e-4, 2, 2.0, 3e-3), ("1k", 1e-3, 10, 4.0, 2e-3)):
        s = Scenario(dt=dt, substeps=sub, duration=dur, **SIM)
        path = os.path.join(tmp, f"axis{name}.mcap")
        simulate_to_log(s, path, keep=False, log_topics="drive")
        runs[name] = identify(path, IdentifyOptions(friction="stribeck", ripple=True, k=k)).parameters
    s = Scenario(**SIM)
    truth = {"b": s.b, "a": s.a - s.friction_viscous, "friction_coulomb": s.friction_coulomb,
             "friction_static": s.friction_static, "stribeck_velocity": s.stribeck_velocity,
             "ripple_amplitude": s.ripple_amplitude, "ripple_omega": s.ripple_omega, "ripple_phase": s.ripple_phase}
    for name, value in truth.items():
        cells = " | ".join(f"{runs[n][name]:.4f} ({100 * (runs[n][name] / value - 1):+.2f} %)" for n in ("10k", "1k"))
        print(f"| `{name}` | {value:.4f} | {cells} |")


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:
        emps(tmp)
        simulated(tmp)
