#!/usr/bin/env python3
"""The false-alarm rates and detection figures of docs/identify.md's residual checks.

Run from the repository root (each part prints one line; minutes on a shared 2-core machine):

    python docs/scripts/identify_checks.py null 600        # periodicity: synthetic residuals
    python docs/scripts/identify_checks.py null 200 --blocks 10   # the same, 10 blocks each
    python docs/scripts/identify_checks.py sims 48 --seed 7 # periodicity: simulated logs, no ripple
    python docs/scripts/identify_checks.py power 20         # periodicity: a ripple under noise
    python docs/scripts/identify_checks.py diagnosis 300    # diagnosis: residuals without structure
    python docs/scripts/identify_checks.py axes 1           # diagnosis: axes with a known missing force
    python docs/scripts/identify_checks.py pendulum 1       # diagnosis: the XL330 pendulum (shared data)

``null``: regressions in memory through identify's filters (a two-sine trajectory, 5-15 s at
1 kHz, k = 10 ms, the filtered input exactly ``X theta + e``, ``e`` AR(1) with rho in
0.9-0.998, 6 to 50 blocks): the scan-max p-value's distribution and the warnings.
``sims``: closed-loop simulations without ripple (0.1 or 1 kHz, random reference, friction,
encoder, AR(1) voltage noise of 0, 0.3 or 1 N), identified with coulomb or stribeck; the
warnings of the check and of the former rule (a chi^2 Wald at ``2 ln(100 M)``, the direction
agreement, no speed agreement; re-implemented here from the block fit).
``power``: a ripple of 0.4, 0.8, 1.6 N (omega 314 rad/m) in the ``null`` regressions (1 N AR(1)
noise, rho 0.95, 20 blocks).
``diagnosis``: the ``null`` regressions (rho 0.9-0.95, 8-40 blocks): how often the diagnosis
names a family, and its test alone (no share threshold).
``axes``: the simulated axes of tests/identify/test_identify_diagnosis.py (a rigid axis under a
PD loop, 12 s at 1 kHz): what identify reports, and what the diagnosis says when forced (on a
fit that is not poor).
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile

import numpy as np
from scipy.signal import lfilter

from servo_cli.identify import diagnosis, ripple
from servo_cli.identify.filters import SignalFilters, filter_columns
from servo_cli.identify.identify import IdentifyOptions, _Signals, _sums_from_signals, identify
from servo_cli.identify.models import FrictionModel
from servo_cli.identify.regression import solve

THETA = np.array([0.69, 133.0, 10.0, 0.3])
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "tests", "identify"))  # the test's simulated axes


def regression(rng, duration, ripple_amplitude=0.0, rho=None, rho_max=0.998, sd=1.0, dt=1e-3, k=1e-2):
    t = np.arange(int(duration / dt)) * dt
    f, A = rng.uniform(0.3, 2.0), rng.uniform(0.02, 0.1)
    f2, A2 = rng.uniform(0.1, 3.0), rng.uniform(0, 0.3) * A
    x = A * np.sin(2 * np.pi * f * t) + A2 * np.sin(2 * np.pi * f2 * t + rng.uniform(0, 2 * np.pi))
    model = FrictionModel("coulomb")
    rows = SignalFilters(model, k=k, dt=dt, min_speed=5e-4).push(t, x, np.zeros_like(t))
    sig = _Signals.concat([rows])
    rho = rng.uniform(0.9, rho_max) if rho is None else rho
    e = lfilter([1.0], [1.0, -rho], rng.normal(size=len(sig.time)) * sd * math.sqrt(1 - rho**2),
                zi=[rng.normal() * sd * rho])[0]
    if ripple_amplitude:
        e = e + ripple_amplitude * filter_columns(lambda v, xx: np.sin(314.0 * xx)[:, None], sig.velocity,
                                                  sig.position, sig.starts, k, dt)[:, 0]
    sig.uf = np.column_stack([sig.acc, sig.vel, rows.columns]) @ THETA + e
    return model, sig, rows, k, dt


def old_rule(model, sig, k, dt, block, test) -> bool:
    """The former rule on the same scan: chi^2_2 Wald of the ripple at the refined omega with the
    block covariance above 2 ln(100 M), share >= 1 %, direction agreement."""
    with_ripple = FrictionModel(model.kind, model.stribeck_velocity, test["omega"])
    fit = solve(_sums_from_signals(with_ripple, sig, k, dt, block, design=False)[0])
    c, cov = fit.theta[-2:], fit.cov[-2:, -2:]
    wald = float(c @ np.linalg.solve(cov, c))
    return (wald > 2 * math.log(100 * test["grid"]) and test["share"] >= ripple.MIN_SHARE
            and ripple._agree(test["forward"], test["backward"], ripple.DIRECTION_AGREEMENT))


def null(n, seed, blocks=None):
    rng = np.random.default_rng(seed)
    ps, new, old = [], 0, 0
    for i in range(n):
        model, sig, _, k, dt = regression(rng, rng.uniform(5, 15))
        block = sig.time[-1] / (blocks or (6, 8, 10, 12, 16, 20, 30, 40, 50)[i % 9]) * 1.0001
        test = ripple.periodicity_test(model, sig, k, dt, block, _sums_from_signals)
        ps.append(test["p"])
        new += ripple.warning_from(test) is not None
        old += old_rule(model, sig, k, dt, block, test)
    ps = np.array(ps)
    where = f", {blocks} blocks" if blocks else ""
    print(f"null, {n} realisations{where}: P(p < 0.01) = {np.mean(ps < 0.01):.3f}, "
          f"P(p < 0.05) = {np.mean(ps < 0.05):.3f}, "
          f"P(p < 0.1) = {np.mean(ps < 0.1):.3f}, P(p < 0.5) = {np.mean(ps < 0.5):.3f}; warnings {new} "
          f"({100 * new / n:.2g} %), former rule {old} ({100 * old / n:.2g} %)")


def sims(n, seed):
    from servo_cli.log.importers import import_arrays
    from servo_cli.sim.scenario import Scenario
    from servo_cli.sim.simulation import simulate

    rng = np.random.default_rng(seed)
    new = old = 0
    seen = {}
    original = ripple.periodicity_test

    def spy(*args):
        seen["args"], seen["test"] = args, original(*args)
        return seen["test"]

    ripple.periodicity_test = spy
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(n):
            dt = (1e-4, 1e-3)[i % 2]
            fs = float(rng.choice([10.0, 20.0]))
            s = Scenario(reference_frequency=float(rng.uniform(0.5, 3)),
                         reference_amplitude=float(rng.uniform(0.02, 0.1)),
                         load_amplitude=0.0, k=2e-3, smo_k=2e-3, p=1000.0, L=1000.0, measurement="encoder",
                         encoder_resolution=float(rng.choice([1e-7, 1e-6])), dt=dt, substeps=2 if dt < 5e-4 else 10,
                         duration=float(rng.uniform(2, 4) if dt < 5e-4 else rng.uniform(4, 12)), friction_static=fs,
                         friction_coulomb=float(rng.uniform(5, 10)), ripple_amplitude=0.0,
                         friction_viscous=float(rng.uniform(0, 20)))
            run = simulate(s)
            sd, rho = float(rng.choice([0.0, 0.3, 1.0])), float(rng.uniform(0.9, 0.99))
            e = lfilter([1.0], [1.0, -rho], rng.normal(size=len(run.time)) * sd * math.sqrt(1 - rho**2)) if sd else 0.0
            path = os.path.join(tmp, f"null{i}.mcap")
            import_arrays(run.time, run.measured_position, run.voltage + e, path)
            friction = "stribeck" if (fs > 10 and rng.uniform() < 0.5) else "coulomb"
            r = identify(path, IdentifyOptions(friction=friction))
            new += any("periodic" in w for w in r.warnings)
            model, sig, k, dtt, block, _ = seen["args"]
            old += old_rule(model, sig, k, dtt, block, seen["test"])
    ripple.periodicity_test = original
    print(f"sims, {n} logs without ripple (seed {seed}): warnings {new}, former rule {old}")


def power(n, seed):
    for amplitude in (0.4, 0.8, 1.6):
        rng = np.random.default_rng(seed)
        new = old = 0
        for _ in range(n):
            model, sig, _, k, dt = regression(rng, 10.0, ripple_amplitude=amplitude, rho=0.95)
            block = sig.time[-1] / 20 * 1.0001
            test = ripple.periodicity_test(model, sig, k, dt, block, _sums_from_signals)
            new += ripple.warning_from(test) is not None
            old += old_rule(model, sig, k, dt, block, test)
        print(f"power, ripple {amplitude} N, 1 N AR(1) noise, 20 blocks: warns {new}/{n}, former rule {old}/{n}")


def diagnosis_null(n, seed):
    rng = np.random.default_rng(seed)
    named = tested = 0
    for i in range(n):
        model, sig, rows, k, dt = regression(rng, rng.uniform(5, 15), rho_max=0.95)
        used = sig.used
        X = np.column_stack([sig.acc, sig.vel, rows.columns])[used]
        blocks, G = diagnosis._block_index(sig, sig.time[-1] / (8, 10, 12, 16, 20, 30, 40)[i % 7] * 1.0001)
        cols = {name: c[used] for name, c in diagnosis.family_columns(sig, k, dt).items()}
        y = sig.uf[used]
        named += bool(diagnosis.diagnose(X, y, cols, blocks, G, seed=i))
        share, diagnosis.MIN_SHARE = diagnosis.MIN_SHARE, -1.0
        tested += bool(diagnosis.diagnose(X, y, cols, blocks, G, seed=i))
        diagnosis.MIN_SHARE = share
    print(f"diagnosis, {n} realisations without structure: a family named {named} ({100 * named / n:.2g} %), "
          f"by the test alone {tested} ({100 * tested / n:.2g} %)")


def axes(n, seed):
    import test_identify_diagnosis as T

    from servo_cli.identify import diagnosis as D

    cases = {"clean": dict(T.RIGID), "pendulum (gravity 7.08 V)": dict(T.PENDULUM),
             "slow load (15 N, 0.08 Hz)": dict(T.RIGID, force=lambda t, x, v: 15.0 * math.sin(2 * math.pi * 0.08 * t)),
             "asymmetric friction (+60 N s/m, +4 N forward)": dict(T.RIGID, force=lambda t, x, v: 60.0 * max(v, 0.0)
                                                                   + 4.0 * (v > 0)),
             "mass 30 % larger forward": dict(T.RIGID, mass_forward=0.3),
             "voltage applied 3 ms late": dict(T.RIGID, lag=3),
             "20 V voltage noise": dict(T.RIGID, noise=20.0, seed=1)}
    print("| axis | b | force error | poor | diagnosis | forced diagnosis |")
    print("| --- | ---: | ---: | --- | --- | --- |")
    with tempfile.TemporaryDirectory() as tmp:
        for name, kw in cases.items():
            path = os.path.join(tmp, "axis.mcap")
            T._axis_log(path, **kw)
            r = identify(path)
            poor = D.is_poor(r.parameters, r.stderr, solve_t(r), r.relative_force_error)
            is_poor, D.is_poor = D.is_poor, (lambda *a: True)
            forced = identify(path).diagnosis
            D.is_poor = is_poor
            fmt = lambda d: ", ".join(f"{c['cause']} {100 * c['share']:.3g} %" for c in d) or "-"  # noqa: E731
            print(f"| {name} | {r.parameters['b']:.4g} | {100 * r.relative_force_error:.3g} % "
                  f"| {'yes' if poor else 'no'} "
                  f"| {fmt(r.diagnosis)} | {fmt(forced)} |")


def pendulum(n, seed):
    """The XL330 pendulum recordings (not in the repository), concatenated with 1 s gaps, as CSV,
    imported and identified; then with BAM's published gravity subtracted from the voltage."""
    import glob
    import json
    import subprocess

    real = os.environ.get("SERVO_UIO_REAL", os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..",
                                                         "shared", "real"))
    files = sorted(glob.glob(os.path.join(real, "xl330_pendulum", "2026-*.json")))
    if not files:
        print(f"pendulum: {real}/xl330_pendulum/ not found (set SERVO_UIO_REAL)")
        return
    T, Q, U, t0 = [], [], [], 0.0
    for f in files:
        e = json.load(open(f))["entries"]
        t = np.array([x["timestamp"] for x in e])
        load = np.array([x["load"] for x in e], dtype=np.int64)
        load = np.where(load > 32767, load - 65536, load)  # raw uint16, two's complement
        T.append(t - t[0] + t0)
        Q.append(np.array([x["position"] for x in e]))
        U.append(load / 885.0 * np.array([x["input_volts"] for x in e]))
        t0 = T[-1][-1] + 1.0
    T, Q, U = map(np.concatenate, (T, Q, U))
    with tempfile.TemporaryDirectory() as tmp:
        for name, u in (("as recorded", U), ("gravity subtracted", U - 7.0822 * np.sin(Q + 0.017953))):
            csv, log = os.path.join(tmp, "p.csv"), os.path.join(tmp, "p.mcap")
            np.savetxt(csv, np.column_stack([T, Q, u]), delimiter=",", header="t,q,u", comments="")
            subprocess.run([sys.executable, "-m", "servo_cli", "import", csv, "--time", "t", "--position", "q",
                            "--voltage", "u", "-o", log, "--force"], check=True, capture_output=True)
            r = identify(log)
            p = r.parameters
            causes = ", ".join(f"{d['cause']} {100 * d['share']:.3g} % (p = {d['p']:.2g})" for d in r.diagnosis)
            print(f"pendulum, {name}: b = {p['b']:.4g}, a = {p['a']:.4g}, force error "
                  f"{100 * r.relative_force_error:.3g} %, {r.blocks} blocks; diagnosis: {causes or '-'}")


def solve_t(r) -> float:
    from servo_cli.identify.regression import t_quantile_975

    return t_quantile_975(r.blocks - 1)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("part", choices=("null", "sims", "power", "diagnosis", "axes", "pendulum"))
    parser.add_argument("n", type=int)
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--blocks", type=int, default=None, help="null: this many blocks (default 6-50)")
    args = parser.parse_args(argv)
    seeds = {"null": 2026, "sims": 7, "power": 99, "diagnosis": 2, "axes": 0, "pendulum": 0}
    seed = args.seed if args.seed is not None else seeds[args.part]
    if args.part == "null":
        null(args.n, seed, args.blocks)
    else:
        {"sims": sims, "power": power, "diagnosis": diagnosis_null, "axes": axes,
         "pendulum": pendulum}[args.part](args.n, seed)


if __name__ == "__main__":
    sys.exit(main())
