"""``servo-cli simulate``: run a scenario, write its MCAP log, print the metrics."""
from __future__ import annotations

import os

import click

from servo_cli.common import strict_json
from servo_cli.common.redact import display

from servo_cli.sim.metrics import Metrics
from servo_cli.common.outputs import check_output
from servo_cli.common.progress import Progress
from servo_cli.sim.scenario import SCENARIOS, Scenario, parameter_info, scenario_by_name
from servo_cli.sim.simulation_log import simulate_to_log
from servo_cli.common.config import load_config
from servo_cli.common.model_file import model_json, read_model
from servo_cli.common.position_force import TABLE as POSITION_FORCE_TABLE
from servo_cli.common.position_force import from_toml
from servo_cli.common.units import KINDS, LINEAR, AxisUnits, axis_units

_CHOICES = {"estimator": ["uio", "eso", "ndo", "smo", "none"], "measurement": ["ideal", "encoder"],
            "units": list(KINDS)}


def _parameter_options(func):
    """One ``--name`` option per scenario parameter, with its unit and paper-fig1 default."""
    drive = SCENARIOS["drive-10khz"]
    for name, unit, doc, default in reversed(parameter_info()):
        flag = "--" + name.replace("_", "-")
        kind = _CHOICES.get(name)
        if kind is not None:
            ptype = click.Choice(kind)
        elif isinstance(default, int) and not isinstance(default, bool):
            ptype = click.INT
        elif isinstance(default, str):
            ptype = click.STRING
        else:
            ptype = click.FLOAT
        unit_text = f" [{unit}]" if unit else ""
        other = getattr(drive, name)
        drive_text = f"; drive-10khz: {other}" if other != default else ""
        if isinstance(default, bool):  # a flag pair, unset (None) unless given
            func = click.option(f"{flag}/--no-{flag[2:]}", name, default=None,
                                help=f"{doc} (default {'on' if default else 'off'})")(func)
            continue
        func = click.option(
            flag, name, type=ptype, default=None, show_default=False,
            help=f"{doc}{unit_text} (default {default}{drive_text})",
        )(func)
    return func


def print_metrics(metrics: Metrics, units: AxisUnits = LINEAR) -> None:
    click.echo(f"metrics for t >= {metrics.t_min:g} s ({metrics.samples} samples)")
    if metrics.samples == 0:
        click.echo("  (no samples in the window: the run ends before --t-min)")
        return
    f = units.force
    click.echo(f"{'estimator':<10} {f'rms(F-F_hat) [{f}]':>20} {f'max|F-F_hat| [{f}]':>20}")
    for name, m in metrics.estimators.items():
        click.echo(f"{name:<10} {m.rms:>20.4f} {m.max:>20.4f}")
    if metrics.tracking_rms == metrics.tracking_rms:
        x = units.position
        click.echo(f"tracking error: rms {metrics.tracking_rms:.4e} {x}, max {metrics.tracking_max:.4e} {x}")


@click.command(
    epilog="""\b
Examples:
  servo-cli simulate
  servo-cli simulate --scenario drive-10khz -o drive.mcap --estimator ndo
  servo-cli simulate --config my-axis.toml --k 5e-4 --json
  servo-cli simulate --model axis-model.toml --dt 1e-3 -o my-axis.mcap
  servo-cli simulate --no-log --duration 0.5

A TOML config holds parameter names as keys (optionally `scenario = "drive-10khz"`) and
optionally [[position_force]] tables (the model file's format: period, harmonics n, amplitude,
phase), the position force added to F; options given on the command line override it. A model
file of servo-cli identify is a config too: its [plant] table and its [[position_force]] are
read, its [identification] table (offset, per-direction friction, the fit) is skipped: the
simulated plant has no place for those. --position-force-feedforward feeds the position force
forward in the controller (22) (docs/design.md, "Position force")."""
)
@click.option("--scenario", "scenario_name", type=click.Choice(sorted(SCENARIOS)), default=None,
              help="Named scenario to start from (default paper-fig1, the docs/paper.md defaults).")
@click.option("--config", "config_path", type=click.Path(dir_okay=False), default=None,
              help="TOML file of parameters (flat keys; see --help of each option for names).")
@click.option("--model", "model_path", type=click.Path(dir_okay=False), default=None,
              help="Model file (servo-cli identify -o): its [plant] parameters over the config, under the "
                   "options; recorded in the log's metadata.")
@click.option("-o", "--output", type=click.Path(dir_okay=False), default=None,
              help="MCAP log to write (default: <scenario>.mcap in the current folder).")
@click.option("--no-log", is_flag=True, help="Do not write a log; only print the metrics.")
@click.option("--log-topics", type=click.Choice(["all", "drive"]), default="all", show_default=True,
              help="Every topic, or only /drive (what a drive records: position, counts, voltage).")
@click.option("--force", is_flag=True, help="Overwrite an existing output file.")
@click.option("--t-min", type=float, default=0.1, show_default=True, help="Metrics window start [s].")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object instead of the table.")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar.")
@_parameter_options
def simulate(scenario_name, config_path, model_path, output, no_log, log_topics, force, t_min, as_json, quiet, **overrides):
    """Simulate the closed loop, with all four estimators side by side, and log it."""
    base_name = scenario_name
    file_params: dict = {}
    if config_path is not None:
        file_params = load_config(config_path)
        base_name = base_name or file_params.pop("scenario", None)
        file_params.pop("scenario", None)
        if POSITION_FORCE_TABLE in file_params:  # checked here, so that an error names the file
            file_params[POSITION_FORCE_TABLE] = from_toml(file_params[POSITION_FORCE_TABLE], config_path)
    scenario = scenario_by_name(base_name or "paper-fig1")
    scenario = Scenario.from_mapping(file_params, scenario)
    extra = None
    if model_path is not None:
        model = read_model(model_path)
        scenario = Scenario.from_mapping(model["plant"], scenario)
        if model[POSITION_FORCE_TABLE]:
            scenario = scenario.replace(position_force=model[POSITION_FORCE_TABLE])
        extra = {"model": model_json(model), "model_file": os.path.basename(model_path)}
    scenario = Scenario.from_mapping({k: v for k, v in overrides.items() if v is not None}, scenario)
    scenario.validate()
    if t_min != t_min:  # NaN: no sample would be in the metrics window
        raise click.BadParameter("must be a number of seconds, not nan", param_hint="'--t-min'")
    path = None
    if not no_log:
        path = output or f"{scenario.name}.mcap"
        check_output(path, force=force)
    bar = Progress(scenario.samples, "simulate", enabled=not quiet and not as_json)
    try:
        result = simulate_to_log(scenario, path, on_progress=bar.update, log_topics=log_topics, keep=False,
                                 t_min=t_min, extra_metadata=extra)
    finally:
        bar.close()
    metrics = result.metrics(t_min)
    diverged = [n for n, m in metrics.estimators.items() if metrics.samples and not (m.rms == m.rms and m.max == m.max)]
    if diverged:  # NaN metrics are reported as such (null in --json), never as an error of 0 (issue 21)
        click.echo(f"warning: estimates are not finite (NaN or infinite: the estimator diverged; check the parameters) "
                   f"for {', '.join(diverged)}: their metrics are NaN", err=True)
    if as_json:
        doc = {"output": None if path is None else os.fspath(path), "metrics": metrics.as_dict(),
               "units": axis_units(scenario.units).as_dict()}
        if diverged:
            doc["non_finite_estimates"] = {"estimators": diverged, "reason": "the estimates are not finite (NaN or "
                                           "infinite: the estimator diverged): its metrics are null"}
        click.echo(strict_json.dumps(doc))
        return
    click.echo(f"scenario {scenario.name}: {scenario.samples} samples at {1 / scenario.dt:g} Hz, "
               f"compensating with {scenario.estimator}")
    if scenario.position_force:
        click.echo(f"position force: {len(scenario.position_force)} term(s)"
                   f"{', fed forward in the controller' if scenario.position_force_feedforward else ''}")
    print_metrics(metrics, axis_units(scenario.units))
    if path is not None:
        click.echo(f"wrote {display(path)}")
