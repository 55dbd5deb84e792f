"""``servo-cli replay``: a recorded log's position and voltage through any estimator, offline."""
from __future__ import annotations

import json

import click

from servo_cli.common import strict_json
from servo_cli.common.redact import base_name, display, escape, redact_text

from servo_cli.common.errors import ServoCliError
from servo_cli.common.model_file import read_model
from servo_cli.replay.many import expand_logs, fill_pattern, output_paths, replay_many
from servo_cli.common.outputs import check_output
from servo_cli.common.parallel import ParallelOptions
from servo_cli.common.progress import Progress
from servo_cli.replay.pipeline import ESTIMATORS, UIO_FORMS, ReplayOptions, ReplayParameters, replay
from servo_cli.replay.output import output_kind
from servo_cli.replay.online import DEFAULT_FORGETTING, FRICTIONS, OnlineIdentification
from servo_cli.replay.fleet import write_summary
from servo_cli.cli.options import (check_summary, fail_if_any_failed, parallel_options, parse_estimators, units_option,
                                   window_options)
from servo_cli.log.window import TimeWindow


@click.command(epilog="""\b
Examples:
  servo-cli replay drive.mcap --estimator uio
  servo-cli replay logs/emps.mcap --estimator uio -o emps_uio.csv
  servo-cli replay bag.mcap --position /joint_states:position[0] --voltage /motor/voltage:data \\
      --position-scale 1e-6 --a -123 --b 0.69 --k 1e-3 --estimator uio -o est.mcap
  servo-cli replay logs/*.mcap --estimator uio --workers 2
  servo-cli replay 'runs/*.mcap' -o 'est/{stem}.csv' --json
  servo-cli replay 's3://fleet/runs/*.mcap' -o 's3://fleet/est/{stem}.parquet' --summary s3://fleet/summary.parquet
  servo-cli replay drive.mcap --estimator uio --start 12.5 --end 20 -o part.csv

\b
Logs written by servo-cli need no options: topics and parameters come from the log's metadata;
the options override them. k: --k, else the log's metadata k, else chosen from the log by
identify's rule (its sample time, encoder resolution and position noise; the summary says
which and why: "k chosen from the log: ...", --json k_choice; docs/replay.md). Output by extension: .mcap, .csv (time, log_time_ns, one column
per estimator) or .parquet (the same, plus truth and errors when the log has the true F).
Logs and outputs may be URLs (s3://, gs://, az://, http(s)://, file://; pip install
"servo-uio[cloud]" for S3), globs included: 's3://bucket/runs/2026-*/*.mcap'.
--start/--end replay only the samples from START to END seconds after the log's start (its
first position sample; both included): the estimators start at the window's first sample,
the output's times stay the log's (docs/replay.md, "A time window").

\b
Several logs (paths or glob patterns) are replayed in parallel with the same options, one
summary row each (--json: a list); -o is then a pattern with {stem}, the log's name without
its extension; --summary writes the rows as a table (.parquet or .csv; also for one log).
Parallel runs use Dask (an embedded LocalCluster, or --scheduler ADDRESS) when installed
(pip install "servo-uio[dask]"), else a process pool; each worker reads its own logs.""")
@click.argument("logs", metavar="LOG...", nargs=-1, required=True, type=click.Path())
@click.option("--estimator", "estimator", default="all", show_default=True,
              help="uio, eso, ndo, smo, all, or a comma-separated list.")
@click.option("-o", "--output", type=click.Path(dir_okay=False), default=None,
              help="Write the estimates to OUT.mcap, OUT.csv or OUT.parquet (default: summary only); with several "
                   "logs a pattern with {stem}, e.g. 'est/{stem}.csv'.")
@click.option("--summary", type=click.Path(dir_okay=False), default=None,
              help="Also write the per-log summary table, one row per log, to FLEET.parquet or FLEET.csv "
                   "(a path or URL).")
@click.option("--force", is_flag=True, help="Overwrite an existing output file.")
@click.option("--position", "position", metavar="TOPIC:FIELD", default=None,
              help="Position signal, e.g. /joint_states:position[0] (default: from the log's metadata).")
@click.option("--voltage", "voltage", metavar="TOPIC:FIELD", default=None,
              help="Voltage signal, e.g. /motor/voltage:data (default: from the log's metadata).")
@click.option("--truth", "truth", metavar="TOPIC:FIELD", default=None,
              help="True F, to score the estimates (default: the log's truth topic, if any; "
                   "'none': no scoring, the truth topic is not read).")
@click.option("--position-scale", type=float, default=None, help="Metres per logged unit (e.g. per encoder count).")
@click.option("--voltage-gain", type=float, default=None, help="The plant's input is G times the logged voltage.")
@click.option("--model", "model_path", type=click.Path(dir_okay=False), default=None,
              help="Model file (servo-cli identify -o): a and b from its [plant] table (--a/--b override); "
                   "recorded in the output's metadata.")
@click.option("--compensate-model", is_flag=True,
              help="Subtract the model's force (its friction, ripple and [[position_force]]: F_model(x, v)) from the "
                   "voltage before the estimators: the estimates are then the residual, what the model does not "
                   "explain (docs/replay.md, needs --model; the true F is then not scored).")
@click.option("--a", "a", type=float, default=None, help="Plant a [N s/m].")
@click.option("--b", "b", type=float, default=None, help="Plant b, the moving mass [kg].")
@click.option("--k", "k", type=float, default=None,
              help="UIO filter constant [s] (default: the log's metadata k, else chosen from the log).")
@click.option("--p", "p", type=float, default=None, help="ESO pole [rad/s].")
@click.option("--L", "L", type=float, default=None, help="NDO gain [1/s].")
@click.option("--sigma", "sigma", type=float, default=None, help="SMO switching gain [N].")
@click.option("--smo-k", "smo_k", type=float, default=None, help="SMO filter constant [s] (default k).")
@click.option("--uio-form", type=click.Choice(UIO_FORMS), default="position", show_default=True,
              help="UIO from the position (second-order filters) or from the differenced velocity (5).")
@click.option("--smooth", is_flag=True,
              help="Also a zero-lag estimate of F for offline analysis, <estimator>_smooth beside each causal one: the "
                   "estimator's low-pass run again backward in time (zero phase; uio, eso, ndo; docs/replay.md).")
@click.option("--t-min", type=float, default=0.1, show_default=True,
              help="Statistics and metrics over t >= T_MIN after the estimators' start (the log's or the window's "
                   "first sample) [s].")
@click.option("--pair-tolerance", type=float, default=None,
              help="Max time between paired position and voltage samples [s] (default dt/4).")
@click.option("--max-position", type=float, default=None,
              help="A sample with |position| above this [m or rad] is bad: not fed, the estimate held, reported "
                   "(default 1e3 m on a linear axis, no bound on a rotary one: an angle accumulates over turns).")
@click.option("--max-voltage", type=float, default=1e6, show_default=True,
              help="A sample with |voltage| (after the gain) above this is bad, likewise.")
@window_options("Replay")
@units_option()
@click.option("--online-identify", is_flag=True,
              help="Also identify b, a, Coulomb friction and offset recursively (OnlineIdentifier, "
                   "docs/identify.md) over the replayed samples and print the final estimates (one log); with -o the "
                   "traces too (/online_identification, or the columns online_b, online_a, ...). k: --k, else identify's choice "
                   "from the log; min_speed: --min-speed, else identify's derivation from the log.")
@click.option("--forgetting", type=float, default=None, metavar="LAMBDA",
              help="--online-identify: the forgetting factor in (0, 1] (default 0.9999).")
@click.option("--online-friction", type=click.Choice(FRICTIONS), default=None,
              help="--online-identify: coulomb (with offset; default) or asymmetric (per-direction levels).")
@click.option("--min-speed", type=float, default=None,
              help="--online-identify: rows only above this speed [m/s or rad/s] (default: derived from the log "
                   "as identify's --min-speed auto).")
@click.option("--json", "as_json", is_flag=True,
              help="Print the summary as one JSON object (several logs: a list of them).")
@parallel_options("Several logs: ")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar.")
def replay_command(logs, estimator, output, summary, force, position, voltage, truth, position_scale, voltage_gain,
                   model_path, compensate_model, a, b, k, p, L, sigma, smo_k, uio_form, smooth, t_min, pair_tolerance, max_position, max_voltage, start, end,
                   units, online_identify, forgetting, online_friction, min_speed, as_json, workers, scheduler, backend, quiet):
    """Replay recorded logs' position and voltage through the estimators."""
    estimators = parse_estimators(estimator, ESTIMATORS)
    TimeWindow.of(start, end)  # checked before any log is read
    if compensate_model and model_path is None:
        raise ServoCliError("--compensate-model needs --model FILE (the model whose force is subtracted)")
    for name, value in (("--forgetting", forgetting), ("--online-friction", online_friction),
                        ("--min-speed", min_speed)):
        if value is not None and not online_identify:
            raise ServoCliError(f"{name} needs --online-identify")
    online = OnlineIdentification(DEFAULT_FORGETTING if forgetting is None else forgetting,
                                  online_friction or "coulomb", k=k, min_speed=min_speed) if online_identify else None
    paths = expand_logs(logs)
    if online is not None and (len(paths) > 1 or summary is not None):
        raise ServoCliError("--online-identify takes one log (no --summary)")
    model, a, b = _with_model(model_path, a, b)
    options = ReplayOptions(
        estimators=estimators, position=position, voltage=voltage, truth=truth,
        position_scale=position_scale, voltage_gain=voltage_gain,
        parameters=ReplayParameters(a=a, b=b, k=k, p=p, L=L, sigma=sigma, smo_k=smo_k),
        uio_form=uio_form, t_min=t_min, pair_tolerance=pair_tolerance,
        max_position=max_position, max_voltage=max_voltage, model=model, start=start, end=end, units=units,
        model_file=None if model_path is None else base_name(model_path), compensate_model=compensate_model,
        smooth=smooth,
    )
    if len(paths) > 1 or summary is not None:
        _replay_many(paths, options, output, force, ParallelOptions(workers, scheduler, backend), as_json, quiet, t_min,
                     summary)
        return
    log = paths[0]
    if output is not None:
        output = fill_pattern(output, log)  # {stem}, {parent} for one log too
        output_kind(output)
        check_output(output, force=force, inputs=(log,))
    bar = Progress(1000, "replay", enabled=not quiet and not as_json)
    try:
        result = replay(log, options, output=output, online=online, on_progress=lambda f: bar.update(int(f * 1000)))
    finally:
        bar.close()
    if result.assumed:
        click.echo(f"{display(log)}: assumed {_assumed(result.assumed)} (docs/replay.md: defaults)", err=True)
    if result.non_finite:
        click.echo(f"warning: {escape(result.non_finite_message())}", err=True)
    for text in (result.k_choice or {}).get("warnings", ()):
        click.echo(f"warning: {display(log)}: {escape(text)}", err=True)
    for text in (result.online_identification or {}).get("k_warnings", ()):
        click.echo(f"warning: {display(log)}: online identification: {escape(text)}", err=True)
    if as_json:
        click.echo(strict_json.dumps(result.as_dict()))
        return
    _print_result(result, t_min)
    if result.online_identification is not None:
        _print_online(result.online_identification, result.units)


def _print_online(o: dict, units) -> None:
    """The final estimates of --online-identify, with their units (the axis's)."""
    if not o["parameters"]:
        click.echo("online identification: no samples")
        return
    click.echo(f"online identification (friction {o['friction']}, forgetting {o['forgetting']:g}, k {o['k']:.6g} s, "
               f"min_speed {o['min_speed']:.3g} {units.velocity}, {o['updates']} rows"
               f"{', excited' if o['excited'] else ', NOT excited enough'}):")
    where = {"option": "given", "log": "chosen from the log"}
    click.echo(f"  k {where.get(o['k_source'], o['k_source'])}: {escape(o['k_reason'])}")
    click.echo(f"  min_speed {where.get(o['min_speed_source'], o['min_speed_source'])}: {escape(o['min_speed_reason'])}")
    for name, value in o["parameters"].items():
        click.echo(f"  {name:<26} {value:>14.6g} +- {o['stderr'][name]:<11.3g} {units.of_parameter(name)}".rstrip())


def _print_result(result, t_min: float) -> None:
    """The printed summary of one replay."""
    click.echo(f"{display(result.source)}: {result.samples} samples at {result.rate_hz:.6g} Hz ({result.duration:.6g} s)")
    if result.window is not None:
        w = result.window
        click.echo(f"window: {w['first']:.6g} s to {w['last']:.6g} s from the log's start (the estimators start at "
                   f"{w['first']:.6g} s)")
    click.echo(f"position {escape(result.position)}, voltage {escape(result.voltage)}")
    click.echo(f"estimators {', '.join(result.estimators)} (UIO from the {result.uio_form})")
    if result.k_choice is not None:
        click.echo(_k_line(result.k_choice))
    if result.compensated_model:
        click.echo(f"compensated model {escape(str(result.model_file))}: the estimates are the residual F - F_model "
                   f"(friction {result.model_force['friction']}, {result.model_force['position_force_terms']} position "
                   f"force term(s){', ripple' if result.model_force['ripple'] else ''} subtracted)")
    _print_timing_and_samples(result)
    _print_tables(result, t_min)
    if result.output:
        click.echo(f"wrote {display(result.output)}")


def _print_timing_and_samples(result) -> None:
    if result.gaps:
        missing = sum(g.missing for g in result.gaps)
        first = ", ".join(f"{g.time:.6g} s (+{g.missing})" for g in result.gaps[:5])
        click.echo(f"gaps: {len(result.gaps)} ({missing} samples missing; estimators restarted after each): {first}")
    if result.irregular_intervals:
        click.echo(f"irregular intervals (off dt by > 10 %): {result.irregular_intervals}")
    click.echo(_timing_line(result.dt, result.timing))
    if result.assumed:
        click.echo(f"assumed: {_assumed(result.assumed)}")
    if result.dropped_unpaired:
        click.echo(f"unpaired samples dropped at the ends: {result.dropped_unpaired}")
    if result.rejected:
        bad = sum(r["samples"] for r in result.rejected)
        click.echo(f"bad samples: {bad} in {len(result.rejected)} span(s) (not fed; estimate held; estimators "
                   f"restarted after each):")
        for r in result.rejected[:5]:
            click.echo(f"  {r['time']:.6g} s: {r['samples']} x {r['reason']}")
        if len(result.rejected) > 5:
            click.echo(f"  ... {len(result.rejected) - 5} more (see --json)")


def _print_tables(result, t_min: float) -> None:
    since = f"t >= {t_min:g} s" + (" after the window's start" if result.window is not None else "")
    f = result.units.force
    if result.estimate_stats:
        click.echo(f"estimates of F, {since}:")
        click.echo(f"{'estimator':<10} {f'mean [{f}]':>12} {f'rms [{f}]':>12} {f'min [{f}]':>12} {f'max [{f}]':>12}")
        for name, m in result.estimate_stats.items():
            click.echo(f"{name:<10} {m['mean']:>12.4f} {m['rms']:>12.4f} {m['min']:>12.4f} {m['max']:>12.4f}")
    if result.metrics:
        click.echo(f"against the true F ({result.truth}), {since}:")
        click.echo(f"{'estimator':<10} {f'rms(F-F_hat) [{f}]':>18} {f'max|F-F_hat| [{f}]':>18}")
        for name, m in result.metrics.items():
            click.echo(f"{name:<10} {m['rms']:>18.4f} {m['max']:>18.4f}")


def _k_line(choice: dict) -> str:
    """Which k, from where and why (docs/replay.md, "k from the log")."""
    where = {"option": "given", "metadata": "from the log's metadata", "log": "chosen from the log"}
    return f"k {where.get(choice['source'], choice['source'])}: {escape(choice['reason'])}"


def _assumed(assumed: dict) -> str:
    return ", ".join(f"{k} = {v:.6g}" for k, v in assumed.items())


def _timing_line(dt: float, timing: dict) -> str:
    path = timing.get("path", "fixed-dt")
    what = {"fixed-dt": "fixed-dt path (every interval within 0.1 % of dt)",
            "per-interval": "per-interval path (each interval its own exact step)",
            "mixed": (f"mixed: {timing.get('fixed_dt_samples')} samples stepped as dt (within 0.1 %), "
                      f"{timing.get('per_interval_samples')} with their own interval")}[path]
    return f"timing: dt = {dt:.9g} s, {what}"


def _with_model(model_path, a, b):
    """``--model FILE``: its tables, and a, b from its [plant] unless --a/--b are given."""
    if model_path is None:
        return None, a, b
    model = read_model(model_path)
    return model, model["plant"]["a"] if a is None else a, model["plant"]["b"] if b is None else b


def _replay_many(paths, options, output, force, parallel, as_json, quiet, t_min, summary=None):
    outputs = output_paths(output, paths, force=force)
    for out in outputs:
        if out is not None:
            output_kind(out)
    check_summary(summary, paths, force=force, outputs=outputs)
    bar = Progress(len(paths), "replay", enabled=not quiet and not as_json)
    try:
        results, info = replay_many(paths, options, outputs, parallel, on_done=bar.update)
    finally:
        bar.close()
    if summary is not None:
        write_summary(results, summary)
    if as_json:
        click.echo(strict_json.dumps(results))
    else:
        _print_many(results, info, t_min)
        if summary is not None:
            click.echo(f"wrote {display(summary)}")
    fail_if_any_failed(results, as_json=as_json)


def _many_row(r: dict, width: int, widths: dict[str, int], scored: bool) -> str:
    """One log's row of the many-logs table: its error, or counts, rate, gaps and the rms of
    each estimator (of F - F_hat when scored, else of F_hat; '-' when absent)."""
    if "error" in r:
        return f"{display(r['source']):<{width}} error: {escape(redact_text(r['error']))}"
    line = f"{display(r['source']):<{width}} {r['samples']:>9} {r['rate_hz']:>10.6g} {r['duration']:>12.6g} {len(r['gaps']):>5}"
    table = r.get("metrics") if scored else r.get("estimate_stats")
    for n, w in widths.items():
        value = None if not table or n not in table else table[n]["rms"]
        line += f" {'-' if value is None else format(value, '.4f'):>{w}}"
    return line


def _print_many(results, info, t_min):
    ok = [r for r in results if "error" not in r]
    names = list(dict.fromkeys(e for r in ok for e in r["estimators"]))
    scored = any(r.get("metrics") for r in ok)
    width = max([len(display(r["source"])) for r in results] + [3])
    what = "rms(F-F_hat)" if scored else "rms(F_hat)"
    widths = {n: max(17, len(n) + len(what) + 1) for n in names}
    head = f"{'log':<{width}} {'samples':>9} {'rate [Hz]':>10} {'duration [s]':>12} {'gaps':>5}"
    head += "".join(f" {f'{n} {what}':>{widths[n]}}" for n in names)
    click.echo(f"replayed {len(results)} logs: {info.describe()}")
    forces = sorted({(r.get("units") or {}).get("force", "N") for r in ok}) or ["N"]
    click.echo(head + (f"   [{' or '.join(forces)}], t >= {t_min:g} s" if names else ""))
    for r in results:
        click.echo(_many_row(r, width, widths, scored))
    if scored and any(not r.get("metrics") for r in ok):
        click.echo("(-: the log has no true F)")
    for r in ok:
        if r.get("output"):
            click.echo(f"wrote {display(r['output'])}")


