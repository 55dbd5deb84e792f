"""``servo-cli identify``: the axis model (a, b, friction, ripple) from a log's position and voltage."""
from __future__ import annotations

import json
import math

import click

from servo_cli.common import strict_json
from servo_cli.common.redact import display, escape, redact, redact_text

from servo_cli.cli.options import (check_distinct_outputs, check_summary, fail_if_any_failed, parallel_options,
                                   units_option, window_options)
from servo_cli.common.errors import ServoCliError
from servo_cli.common.outputs import atomic_file, check_output
from servo_cli.common.parallel import ParallelOptions
from servo_cli.common.progress import Progress
from servo_cli.identify.fleet import identify_many, identify_record, write_parameter_table
from servo_cli.identify.identify import IdentifyOptions, identify
from servo_cli.identify.model_output import model_text
from servo_cli.identify.models import FRICTION_MODELS
from servo_cli.identify.position_force import specs_of
from servo_cli.log.window import TimeWindow
from servo_cli.replay.many import expand_logs, fill_pattern, output_paths


@click.command(epilog="""\b
Examples:
  servo-cli identify logs/emps.mcap -o emps-model.toml
  servo-cli identify logs/emps.mcap --friction asymmetric --validate pulses.mcap --json
  servo-cli identify drive.mcap --friction stribeck --ripple --k 3e-3 --plot identify.png
  servo-cli identify run1.mcap run2.mcap --combine --position-force 6.283185:1 --position-force 0.785398:3
  servo-cli replay logs/emps.mcap --model emps-model.toml --estimator uio
  servo-cli identify 's3://fleet/runs/*.mcap' -o 's3://fleet/models/{stem}.toml' --summary fleet.parquet

\b
Fits b x'' = a x' + u - F_model(x, x') to the log's position and voltage (never a truth topic),
through the filters H = 1/(ks+1)^2 (nothing differentiated); a lumps the plant's and the
friction's viscous terms. Standard errors are block-robust (valid for correlated residuals).
The model file's [plant] table uses simulate's parameter names (simulate --config, replay
--model, import --model read it). See docs/identify.md.
--start/--end fit only the samples from START to END seconds after the log's start (its first
position sample; both included), the filters started at the window's first sample; the same
window applies to the --validate logs and to each log of a fleet.

\b
Several logs (paths, URLs or glob patterns; docs/scale.md) are identified in parallel with the
same options: one model file each (-o is then a pattern with {stem}), one row each in the
printed table and in --summary (a .parquet or .csv table of the parameters across the fleet,
sorted by the logs' start times); a log that fails is a row with its error.""")
@click.argument("logs", metavar="LOG...", nargs=-1, required=True, type=click.Path())
@click.option("-o", "--output", type=click.Path(dir_okay=False), default=None,
              help="Model file to write (TOML); with several logs a pattern with {stem}.")
@click.option("--summary", type=click.Path(dir_okay=False), default=None,
              help="Several logs: the table of their parameters (.parquet or .csv; also for one log).")
@click.option("--force", is_flag=True, help="Overwrite existing output files.")
@click.option("--friction", type=click.Choice(FRICTION_MODELS), default="coulomb", show_default=True,
              help="coulomb: Fc sign(v) + offset; asymmetric: level and slope per direction; stribeck: (26).")
@click.option("--ripple", is_flag=True, help="Add the force ripple A_r sin(omega x + phi), omega found from the data.")
@click.option("--position-force", "position_force", multiple=True, metavar="PERIOD[:HARMONICS]",
              help="Add a force periodic in the position, sum_n A_n sin(n 2 pi x / PERIOD + phi_n), n = 1 .. "
                   "HARMONICS (default 1), linear in its coefficients (repeatable: one term each). Gravity of a "
                   "rotary axis 6.283185:1, cogging of an 8-pole-pair motor 0.785398:3, a linear motor's "
                   "ripple 0.02:2; auto[:HARMONICS] searches the period (from one period over the travel up).")
@click.option("--validate", "validate", multiple=True, type=click.Path(), metavar="OTHER_LOG",
              help="Cross-validate on another log (repeatable): the same figures with the identified parameters.")
@click.option("--k", "k", type=float, default=None,
              help="Filter constant of H = 1/(ks+1)^2 [s] (default: chosen from the log: the smallest of 10 dt "
                   "x 2^(j/4) whose predicted bias of b from the position noise is <= 0.2 %).")
@click.option("--combine", is_flag=True,
              help="Several logs are runs of one axis: fit one model to all (each run's filters started anew, "
                   "the block-robust covariance over the blocks of all).")
@click.option("--min-speed", "min_speed", default="auto", show_default=True, metavar="SPEED|auto",
              help="Speed below which the friction model is invalid [m/s, rad/s] (see --max-low-weight); auto: "
                   "max(0.1 % of the 99th-percentile speed, 3 x the velocity estimate's noise), from the log.")
@click.option("--max-low-weight", type=float, default=0.1, show_default=True,
              help="A filtered sample with more than this share of its weight from input slower than "
                   "--min-speed is left out.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              help="Image of the fit (.png, .pdf, .svg); needs matplotlib.")
@click.option("--position", "position", metavar="TOPIC:FIELD", default=None,
              help="Position signal (default: from the log's metadata).")
@click.option("--voltage", "voltage", metavar="TOPIC:FIELD", default=None,
              help="Voltage signal (default: from the log's metadata).")
@click.option("--position-scale", type=float, default=None, help="Metres per logged unit.")
@click.option("--voltage-gain", type=float, default=None, help="The plant's input is G times the logged voltage.")
@window_options("Identify from")
@units_option()
@click.option("--json", "as_json", is_flag=True, help="Print the result as one JSON object.")
@parallel_options("Several logs: ")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar.")
@click.option("--refine", type=click.Choice(["output-error"]), default=None,
              help="Then minimise the simulation error from the estimate (servo_cli.twin.refine: the closed-loop "
                   "output error where the log has a reference and loop gains, else open-loop multiple shooting over "
                   "0.5 s segments); the model file holds the refined values (docs/twin.md).")
@click.option("--refine-loop", type=click.Choice(["auto", "open", "closed"]), default="auto", show_default=True,
              help="--refine: the closed-loop output error (needs the log's reference and loop gains), open-loop "
                   "multiple shooting, or auto (closed where the log has them).")
def identify_command(logs, output, summary, force, friction, ripple, position_force, validate, k, combine, min_speed,
                     max_low_weight, plot_path, position, voltage, position_scale, voltage_gain, start, end, units, as_json,
                     workers, scheduler, backend, quiet, refine, refine_loop):
    """Identify the axis model from a log: b, a, friction (and ripple), with uncertainty."""
    TimeWindow.of(start, end)  # checked before any log is read
    specs = specs_of(position_force)  # one-line errors before any log is read
    paths = expand_logs(logs)
    options = IdentifyOptions(friction=friction, ripple=ripple, k=k, min_speed=_min_speed(min_speed), units=units,
                              max_low_weight=max_low_weight, position=position,
                              voltage=voltage, position_scale=position_scale, voltage_gain=voltage_gain,
                              keep_signals=plot_path is not None, start=start, end=end, position_force=specs)
    if combine and summary is not None:
        raise click.UsageError("--combine fits one model: --summary is for one model per log")
    if len(paths) > 1 and not combine or summary is not None:
        if validate or plot_path is not None:
            raise click.UsageError("--validate and --plot take a single log (without --summary)")
        _identify_many(paths, options, output, summary, force, ParallelOptions(workers, scheduler, backend),
                       as_json, quiet)
        return
    log, others = paths[0], tuple(paths[1:])
    if refine is not None and (others or any(v is not None for v in (position, voltage, position_scale, voltage_gain,
                                                                      start, end))):
        raise click.UsageError("--refine takes one log with its own signals (no --combine, --position, --voltage, "
                               "--position-scale, --voltage-gain, --start, --end)")
    if output is not None:
        output = fill_pattern(output, log)  # {stem}, {parent} for one log too
    check_distinct_outputs([("-o", output), ("--plot", plot_path)])
    for path in (output, plot_path):
        if path is not None:
            check_output(path, force=force, inputs=(*paths, *validate))
    fmt = None
    if plot_path is not None:
        from servo_cli.cli.plot import _image_format

        fmt = _image_format(plot_path)
    bar = Progress(1000, "identify", enabled=not quiet and not as_json)
    try:
        result = identify(log, options, validate=tuple(validate), combine=others,
                          on_progress=lambda f: bar.update(int(f * 1000)))
    finally:
        bar.close()
    try:
        text = None if output is None and refine is None else model_text(result)
    except ServoCliError:  # not a model a reader would accept: show the fit and its warnings, then fail
        _show(result, options, as_json, None, None)
        raise
    refinement = None
    if refine is not None:
        from servo_cli.twin.refine import refine_model_text

        text, refinement = refine_model_text(log, text, log, refine, refine_loop)
        if output is None:
            text = None
    if text is not None:
        with atomic_file(output, "w") as fh:
            fh.write(text)
    if plot_path is not None:
        import matplotlib

        from servo_cli.identify.plot import plot_identification

        with atomic_file(plot_path) as fh, matplotlib.rc_context({"savefig.format": fmt}):
            plot_identification(result, fh)
    if refinement is not None and as_json:
        click.echo(strict_json.dumps({**identify_record(result, options), "refine": refinement.as_dict()}))
        return
    _show(result, options, as_json, output, plot_path)
    if refinement is not None:
        r = refinement
        click.echo(f"refined ({r.method}; {r.evaluations} evaluations, {r.seconds:.1f} s): rms residual "
                   f"{r.cost_start:.4g} -> {r.cost:.4g}")
        for name, value, err in zip(r.names, r.values, r.stderr):
            click.echo(f"  {name} = {value:.6g} +- {1.96 * err:.3g} (95 %)")


def _min_speed(value: str) -> float | None:
    """``--min-speed``: a number, or ``auto`` (None: derived from the log)."""
    if value.strip().lower() == "auto":
        return None
    try:
        return float(value)
    except ValueError:
        raise ServoCliError(f"invalid --min-speed {value!r}: a speed (e.g. 5e-4) or auto") from None


def _show(result, options, as_json: bool, output, plot_path) -> None:
    if as_json:
        click.echo(strict_json.dumps(identify_record(result, options)))
    else:
        _print(result, output, plot_path, TimeWindow.of(options.start, options.end))


def _print(result, output, plot_path, window=None) -> None:
    runs = result.runs or [result.source]
    source = result.source if len(runs) == 1 else f"{len(runs)} runs ({', '.join(redact(r) for r in runs)})"
    click.echo(f"{display(source)}: {result.samples} samples, {result.samples_used} used in {result.blocks} blocks "
               f"(dt = {result.dt:g} s, {_timing(result.timing)})")
    if window is not None:
        click.echo(f"window: {window.describe()} (seconds from the log's start; the filters start at its first sample)")
    if result.k_choice is not None:
        click.echo(f"filter: {result.k_choice.reason}")
    else:
        click.echo(f"filter: k = {result.k:g} s")
    u = result.units
    if result.min_speed_choice is not None:
        click.echo(f"selection: {result.min_speed_choice.reason}")
    terms = len(result.position_force)
    pf = f" + position force ({terms} term{'s' if terms > 1 else ''})" if terms else ""
    click.echo(f"model: b x'' = a x' + u - F_model, friction {result.friction}{' + ripple' if result.ripple else ''}{pf} "
               f"({u.kind} axis: x [{u.position}], u and F [{u.force}], b [{u.inertia}])")
    click.echo(f"{'parameter':<28} {'value':>14} {'stderr':>11} {'systematic':>11} {'95 % interval (total)':>32}  unit")
    systematic = result.uncertainty.systematic if result.uncertainty is not None else {}
    for name, value in result.parameters.items():
        lo, hi = result.interval95[name]
        se = result.stderr[name]
        interval = f"[{lo:.6g}, {hi:.6g}]" if math.isfinite(se) else "-"
        click.echo(f"{name:<28} {value:>14.6g} {se:>11.3g} {systematic.get(name, 0.0):>11.3g} {interval:>32}  "
                   f"{u.of_parameter(name) or '-'}")
    click.echo("  (total = t_0.975 stderr + systematic: the refits at 2 k, with the velocity estimate at 2 k_v and "
               "on a stricter selection near zero velocity, and the predicted noise bias of b; docs/identify.md)")
    _print_position_force(result)
    click.echo(f"relative {u.force_name} error {100 * result.relative_force_error:.4g} %, residual rms "
               f"{result.residual_rms:.4g} {u.force}, condition {result.condition:.4g}")
    for v in result.validation:
        click.echo(f"validation on {display(v.log)}: relative {u.force_name} error {100 * v.relative_force_error:.4g} %, "
                   f"residual rms {v.residual_rms:.4g} {u.force} ({v.samples} samples)")
    for w in result.warnings:
        click.echo(f"warning: {escape(redact_text(w))}")
    for path in (output, plot_path):
        if path is not None:
            click.echo(f"wrote {display(path)}")


def _print_position_force(result) -> None:
    """The --position-force terms: per harmonic A_n, phi_n with their standard errors and total intervals."""
    for i, term in enumerate(result.position_force):
        extra = term.extra
        searched = f" (searched, stderr {extra.get('period_stderr', math.nan):.3g})" if extra.get("auto") else ""
        click.echo(f"position force {i + 1}: F_p = sum_n A_n sin(n 2 pi x / P + phi_n), P = {term.period:.7g}"
                   f"{searched}, covered periods {extra['covered_periods']:.3g}")
        click.echo(f"  {'n':>3} {'A_n':>12} {'stderr':>10} {'95 % interval of A_n (total)':>30} {'phi_n [rad]':>12} "
                   f"{'stderr':>10} {'95 % interval of phi_n':>26}")
        for h in term.harmonics:
            lo, hi = h.extra["amplitude_interval95"]
            plo, phi = h.extra["phase_interval95"]
            click.echo(f"  {h.n:>3} {h.amplitude:>12.6g} {h.extra['amplitude_stderr']:>10.3g} "
                       f"{f'[{lo:.6g}, {hi:.6g}]':>30} {h.phase:>12.5g} {h.extra['phase_stderr']:>10.3g} "
                       f"{f'[{plo:.5g}, {phi:.5g}]':>26}")


def _timing(timing: dict) -> str:
    path = timing.get("path", "fixed-dt")
    if path == "fixed-dt":
        return "regular sampling: fixed-dt filters"
    if path == "per-interval":
        return "irregular sampling: filters discretised per interval"
    return (f"filters per interval on {timing['per_interval_samples']} of "
            f"{timing['per_interval_samples'] + timing['fixed_dt_samples']} samples (irregular there)")


def _identify_many(paths, options, output, summary, force, parallel, as_json, quiet) -> None:
    """Several logs: one model file each, a row each (printed, and in the --summary table)."""
    outputs = output_paths(output, paths, force=force)
    check_summary(summary, paths, force=force, outputs=outputs)
    bar = Progress(len(paths), "identify", enabled=not quiet and not as_json)
    try:
        rows, info = identify_many(paths, options, outputs, parallel, on_done=bar.update)
    finally:
        bar.close()
    if summary is not None:
        write_parameter_table(rows, summary)
    if as_json:
        click.echo(strict_json.dumps(rows))
    else:
        _print_many(rows, info)
        if summary is not None:
            click.echo(f"wrote {display(summary)}")
    fail_if_any_failed(rows, as_json=as_json)


def _print_many(rows, info) -> None:
    """One line per log: its parameters (value +- stderr) and fit, or its error."""
    click.echo(f"identified {len(rows)} logs: {info.describe()}")
    width = max([len(display(r["source"])) for r in rows] + [3])
    for r in rows:
        if r.get("error") is not None:
            click.echo(f"{display(r['source']):<{width}} error: {escape(redact_text(r['error']))}")
            continue
        values = ", ".join(f"{name} {value:.6g} +- {r['stderr'][name]:.2g}" for name, value in r["parameters"].items())
        click.echo(f"{display(r['source']):<{width}} {values}; relative force error "
                   f"{100 * r['fit']['relative_force_error']:.4g} %")
    for r in rows:
        if r.get("output"):
            click.echo(f"wrote {display(r['output'])}")
