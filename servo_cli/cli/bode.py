"""``servo-cli bode``: F_hat/F of each estimator, analytic and measured through the C++ classes."""
from __future__ import annotations

import json
import math
import os

import click

from servo_cli.common import strict_json
from servo_cli.common.redact import display
import numpy as np

from servo_cli.tune.bode import ESTIMATORS, VELOCITIES, bode
from servo_cli.common.errors import ServoCliError
from servo_cli.common.outputs import atomic_file, check_output
from servo_cli.sim.scenario import SCENARIOS, scenario_by_name
from servo_cli.cli.options import parse_estimators


@click.command(epilog="""\b
Examples:
  servo-cli bode
  servo-cli bode --scenario drive-10khz --k 5e-4 --plot docs/bode.png
  servo-cli bode --estimator uio,eso --f-min 10 --f-max 2000 --points 30 -o bode.csv
  servo-cli bode --velocity difference --scenario drive-10khz --json

\b
Analytic: UIO (5) 1/(ks+1), position-form UIO 1/(ks+1)^2, NDO 1/(s/L+1), ESO p^2/(s+p)^2;
the SMO is not linear: while it slides (|F| < sigma) its filtered injection is
e^(-s dt)/(smo_k s+1) (the sign held one sample), a describing function at the drive amplitude.
Measured: the open-loop plant b x2' = a x2 - F under F = A sin(2 pi f t), solved exactly and
sampled at dt, drives each C++ estimator from rest; a least-squares sine fit after the start-up
gives gain and phase (the response of the discretisations). Parameters default to the
scenario's; with --tie, a given k sets L = 1/k, p = 1/k and smo_k = k unless they are given.""")
@click.option("--scenario", "scenario_name", type=click.Choice(sorted(SCENARIOS)), default=None,
              help="Scenario whose parameters and dt to use (default paper-fig1).")
@click.option("--a", "a", type=float, default=None, help="Plant a [N s/m].")
@click.option("--b", "b", type=float, default=None, help="Plant b [kg].")
@click.option("--k", "k", type=float, default=None, help="UIO filter constant [s].")
@click.option("--p", "p", type=float, default=None, help="ESO pole [rad/s].")
@click.option("--L", "L", type=float, default=None, help="NDO gain [1/s].")
@click.option("--sigma", "sigma", type=float, default=None, help="SMO switching gain [N].")
@click.option("--smo-k", "smo_k", type=float, default=None, help="SMO filter constant [s].")
@click.option("--dt", "dt", type=float, default=None, help="Sample time [s].")
@click.option("--tie/--no-tie", default=True, show_default=True, help="L, p, smo_k follow a given --k.")
@click.option("--estimator", "estimator", default="all", show_default=True,
              help=f"{', '.join(ESTIMATORS)}, all, or a comma list.")
@click.option("--f-min", type=float, default=1.0, show_default=True, help="Lowest frequency [Hz].")
@click.option("--f-max", type=float, default=None, help="Highest frequency [Hz] (default 1/(10 dt)).")
@click.option("--points", type=click.IntRange(min=2), default=25, show_default=True, help="Frequencies, log-spaced.")
@click.option("--amplitude", type=float, default=None, help="Amplitude of F for the measurement [N] (default sigma/2).")
@click.option("--velocity", type=click.Choice(VELOCITIES), default="ideal", show_default=True,
              help="Velocity fed to the estimators: the true one, or the backward difference of the position.")
@click.option("--measured/--no-measured", default=True, show_default=True, help="Also measure by simulation.")
@click.option("-o", "--output", type=click.Path(dir_okay=False), default=None, help="Write OUT.csv or OUT.json.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              help="Draw gain and phase (.png, .pdf, .svg).")
@click.option("--force", is_flag=True, help="Overwrite existing output files.")
@click.option("--json", "as_json", is_flag=True, help="Print the result as one JSON object.")
def bode_command(scenario_name, a, b, k, p, L, sigma, smo_k, dt, tie, estimator, f_min, f_max, points, amplitude,
                 velocity, measured, output, plot_path, force, as_json):
    """Frequency response F_hat/F of each estimator: analytic and measured."""
    estimators = parse_estimators(estimator, ESTIMATORS)
    sc = scenario_by_name(scenario_name or "paper-fig1")
    params = _parameters(sc, tie, a=a, b=b, k=k, p=p, L=L, sigma=sigma, smo_k=smo_k)
    dt = sc.dt if dt is None else dt
    if not (math.isfinite(dt) and dt > 0):
        raise ServoCliError(f"invalid dt {dt!r}: must be finite and > 0")
    f_max = 0.1 / dt if f_max is None else f_max
    if not (0 < f_min < f_max):
        raise click.BadParameter(f"need 0 < --f-min < --f-max, got {f_min:g} and {f_max:g}", param_hint="--f-min")
    if output is not None and os.path.splitext(output)[1].lower() not in (".csv", ".json"):
        raise ServoCliError(f"{output}: unknown output type: use .csv or .json")
    for path in (output, plot_path):
        if path is not None:
            check_output(path, force=force)
    freqs = np.geomspace(f_min, f_max, points)
    result = bode(params, dt, freqs, estimators=estimators, amplitude=amplitude, velocity=velocity, measured=measured)
    if output is not None:
        _write(result, output)
    if plot_path is not None:
        from servo_cli.tune.plots import plot_bode

        plot_bode(result, plot_path)
    if as_json:
        click.echo(strict_json.dumps(result.as_dict()))
        return
    _print_table(result, params, dt, velocity, measured)
    if measured:
        _print_agreement(result, dt)
    for path in (output, plot_path):
        if path:
            click.echo(f"wrote {display(path)}")


def _parameters(sc, tie: bool, **given) -> dict[str, float]:
    """The estimators' parameters: the scenario's, L = p = 1/k and smo_k = k when k is given and
    tied, then each one given."""
    params = {"a": sc.a, "b": sc.b, "k": sc.k, "p": sc.p, "L": sc.L, "sigma": sc.sigma, "smo_k": sc.smo_k}
    k = given.get("k")
    if k is not None and tie:
        params.update(L=1.0 / k, p=1.0 / k, smo_k=k)
    params.update({name: value for name, value in given.items() if value is not None})
    return params


def _print_table(result, params: dict, dt: float, velocity: str, measured: bool) -> None:
    """One row per frequency and estimator: analytic (and measured) gain and phase."""
    click.echo(f"F_hat/F at {result.describe_parameters()}, a = {params['a']:g}, b = {params['b']:g}, dt = {dt:g} s"
               + (f"; measured with F = {result.amplitude:g} sin(2 pi f t), {velocity} velocity" if measured else ""))
    head = f"{'f [Hz]':>10} {'estimator':<13}{'analytic dB':>12}{'deg':>9}"
    if measured:
        head += f"{'measured dB':>13}{'deg':>9}"
    click.echo(head)
    for row in result.rows():
        line = f"{row['frequency_hz']:>10.4g} {row['estimator']:<13}{row['analytic_gain_db']:>12.3f}{row['analytic_phase_deg']:>9.2f}"
        if measured:
            line += f"{row['measured_gain_db']:>13.3f}{row['measured_phase_deg']:>9.2f}"
        click.echo(line)


def _print_agreement(result, dt: float) -> None:
    """The largest measured-versus-analytic differences, over all frequencies and up to 1/(50 dt)."""
    limit = 1 / (50 * dt)
    click.echo(f"measured against analytic, largest differences (all frequencies | up to 1/(50 dt) = {limit:g} Hz):")
    every, low = result.agreement(), result.agreement(limit)
    for name in every:
        e, lo = every[name], low.get(name)
        low_text = "-" if lo is None else f"{lo['max_gain_error_db']:.3f} dB, {lo['max_phase_error_deg']:.2f} deg"
        click.echo(f"  {name:<13} {e['max_gain_error_db']:.3f} dB, {e['max_phase_error_deg']:.2f} deg | {low_text}")


def _write(result, path: str) -> None:
    """The result as JSON, or as CSV (one row per frequency and estimator), written atomically."""
    with atomic_file(path, "w") as f:
        if path.lower().endswith(".json"):
            f.write(strict_json.dumps(result.as_dict(), indent=1))
            f.write("\n")
            return
        rows = result.rows()
        cols = list(rows[0])
        f.write(",".join(cols) + "\n")
        for row in rows:
            f.write(",".join("" if row[c] is None else (repr(row[c]) if isinstance(row[c], float) else str(row[c]))
                             for c in cols) + "\n")
