"""``servo-cli sweep``: a scenario (or a log's replay) over a grid of parameters, in parallel."""
from __future__ import annotations

import json
import math

import click

from servo_cli.common import strict_json
from servo_cli.common.redact import display

from servo_cli.cli.options import check_distinct_outputs
from servo_cli.common.outputs import check_output
from servo_cli.common.parallel import ParallelOptions
from servo_cli.common.progress import Progress
from servo_cli.replay.pipeline import UIO_FORMS, ReplayOptions, ReplayParameters
from servo_cli.sim.scenario import SCENARIOS, Scenario, scenario_by_name
from servo_cli.sim.simulation import ESTIMATORS
from servo_cli.tune.sweep import GridError, SweepSpec, output_kind, parameter_kind, parse_grid, sweep
from servo_cli.common.config import load_config
from servo_cli.cli.options import parallel_options, parse_estimators

#: The named grid options: (option, parameter, help).
_GRID_OPTIONS = [
    ("--k", "k", "UIO filter constant [s] (tied: L = 1/k, p = 1/k, smo_k = k)"),
    ("--p", "p", "ESO pole [rad/s]"),
    ("--L", "L", "NDO gain [1/s]"),
    ("--sigma", "sigma", "SMO switching gain [N]"),
    ("--smo-k", "smo_k", "SMO filter constant [s]"),
    ("--k1", "k1", "controller gain k1 [V s/m]"),
    ("--k2", "k2", "controller gain k2 [1/s]"),
    ("--reference-amplitude", "reference_amplitude", "reference amplitude [m]"),
    ("--encoder-resolution", "encoder_resolution",
     "encoder resolution [m] (a replay sweep: the q of the model, one value; default the log's)"),
]


def _grid_options(func):
    for flag, name, text in reversed(_GRID_OPTIONS):
        func = click.option(flag, name, metavar="GRID", default=None, help=f"{text}.")(func)
    return func


@click.command(epilog="""\b
Examples:
  servo-cli sweep --scenario drive-10khz --k 1e-4:1e-2:40log --workers 2 --plot docs/sweep_k.png
  servo-cli sweep --scenario drive-10khz --k 1e-4:1e-2:20log --encoder-resolution 1e-7,1e-6 -o sweep.csv
  servo-cli sweep --sigma 60:200:8lin --estimator smo --duration 0.5 --json
  servo-cli sweep --param k2=10,30,100 --k 5e-4,1e-3 --scenario drive-10khz
  servo-cli sweep logs/drive-10khz.mcap --k 1e-4:1e-2:20log --uio-form velocity
  servo-cli sweep --k 1e-4:1e-2:40log --scheduler tcp://10.0.0.5:8786

\b
GRID: A:B:Nlog (N log-spaced values from A to B), A:B:Nlin or A:B:N (linear), V1,V2,... (a
list) or V (a setting, not a dimension); several grids make their Cartesian product. --param
NAME=GRID takes any scenario parameter (see servo-cli simulate --help). With a LOG, the log is
replayed at each point (parameters a, b, k, p, L, sigma, smo_k) and scored against its true F.

\b
Per point and estimator: rms and max of F - F_hat; noise = rms(F_hat - H F) and
lag_error = rms(F - H F), H the estimator's nominal response (UIO 1/(ks+1), position-form UIO
1/(ks+1)^2, NDO 1/(s/L+1), ESO p^2/(s+p)^2, SMO 1/(smo_k s+1)); lag = the delay tau that
best fits F_hat(t) to F(t - tau). With k (or L, p) swept, the model rms^2 = lag_error^2 +
noise^2 (noise from the encoder resolution: (b/k) sqrt(2) (q/sqrt(12))/dt for (5) on a
differenced position) gives a recommended k, compared with the sweep's best (docs/tuning.md).

\b
Runs on Dask (an embedded LocalCluster; or --scheduler ADDRESS for a running cluster) when
installed (pip install "servo-uio[dask]"), else on a process pool; the results are the same.""")
@click.argument("log", required=False, type=click.Path())
@click.option("--scenario", "scenario_name", type=click.Choice(sorted(SCENARIOS)), default=None,
              help="Named scenario to start from (default paper-fig1).")
@click.option("--config", "config_path", type=click.Path(dir_okay=False), default=None,
              help="TOML file of parameters, as for servo-cli simulate.")
@_grid_options
@click.option("--param", "params", metavar="NAME=GRID", multiple=True,
              help="Any scenario parameter, e.g. --param k2=10:100:5log (repeatable).")
@click.option("--duration", type=float, default=None, help="Simulated time [s] (default the scenario's).")
@click.option("--tie/--no-tie", default=True, show_default=True,
              help="L = 1/k, p = 1/k and smo_k = k follow k (unless given themselves).")
@click.option("--estimator", "estimator", default="all", show_default=True,
              help="Estimators to report: uio, eso, ndo, smo, all, or a comma list.")
@click.option("--uio-form", type=click.Choice(UIO_FORMS), default="position", show_default=True,
              help="Replay sweeps: the UIO from the position or from the differenced velocity (5).")
@click.option("--truth", "truth", metavar="TOPIC:FIELD", default=None,
              help="Replay sweeps: the true F (default: the log's truth topic).")
@click.option("--t-min", type=float, default=0.1, show_default=True, help="Metrics window start [s].")
@click.option("-o", "--output", type=click.Path(dir_okay=False), default=None,
              help="Write the results to OUT.csv (one row per point and estimator) or OUT.json.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              help="Draw error, noise and lag against the first swept parameter (.png, .pdf, .svg).")
@click.option("--force", is_flag=True, help="Overwrite existing output files.")
@parallel_options()
@click.option("--json", "as_json", is_flag=True, help="Print the results as one JSON object.")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar.")
def sweep_command(log, scenario_name, config_path, params, duration, tie, estimator, uio_form, truth, t_min,
                  output, plot_path, force, workers, scheduler, backend, as_json, quiet, **named):
    """Run a scenario, or replay a log, over a grid of parameters and score the estimators."""
    estimators = parse_estimators(estimator, ESTIMATORS)
    texts = _grid_texts(named, params)
    q_model = None
    if log is not None:
        _refuse_scenario_options(scenario=scenario_name, config=config_path, duration=duration)
        q_model = _replay_encoder_resolution(texts)
    grids = _parse_grids(texts)
    spec = SweepSpec(grids=grids, tie=tie, estimators=estimators, t_min=t_min, encoder_resolution=q_model)
    if log is None:
        spec.scenario = _base_scenario(scenario_name, config_path, duration)
    else:
        spec.log = log
        spec.replay_options = ReplayOptions(estimators=estimators, truth=truth, parameters=ReplayParameters(),
                                            uio_form=uio_form, t_min=t_min)
    try:
        spec.validate_names()
    except GridError as exc:
        raise click.UsageError(str(exc)) from None
    if not spec.swept and not grids:
        raise click.UsageError("nothing to sweep: give a grid, e.g. --k 1e-4:1e-2:20log (see --help)")
    check_distinct_outputs([("-o", output), ("--plot", plot_path)])
    for path in (output, plot_path):
        if path is not None:
            check_output(path, force=force, inputs=(log,) if log else ())
    if output is not None:
        output_kind(output)
    result = _run(spec, grids, ParallelOptions(workers=workers, scheduler=scheduler, backend=backend),
                  progress=not quiet and not as_json)
    if output is not None:
        result.write(output)
    if plot_path is not None:
        from servo_cli.tune.plots import plot_sweep

        plot_sweep(result, plot_path)
    if as_json:
        click.echo(strict_json.dumps(result.as_dict()))
        return
    _print(result, output, plot_path)


def _grid_texts(named: dict, params: tuple[str, ...]) -> dict[str, tuple[str, str]]:
    """The grid text of each parameter given, with the option that gave it: the named grid
    options first, then each ``--param NAME=GRID``."""
    texts: dict[str, tuple[str, str]] = {}
    for flag, name, _ in _GRID_OPTIONS:
        if named[name] is not None:
            texts[name] = (named[name], flag)
    for item in params:
        if "=" not in item:
            raise click.BadParameter(f"{item!r}: expected NAME=GRID", param_hint="--param")
        name, text = item.split("=", 1)
        name = name.strip().replace("-", "_")
        if name in texts:
            raise click.BadParameter(f"{name} given twice", param_hint="--param")
        texts[name] = (text, "--param")
    return texts


def _refuse_scenario_options(**given) -> None:
    """A replay sweep takes no scenario options."""
    for option, value in given.items():
        if value is not None:
            raise click.UsageError(f"--{option} is for scenario sweeps, not with a LOG")


def _replay_encoder_resolution(texts: dict[str, tuple[str, str]]) -> float | None:
    """A replay sweep's ``--encoder-resolution``: one value (the model's q), taken out of the grids."""
    if "encoder_resolution" not in texts:
        return None
    text, flag = texts.pop("encoder_resolution")
    try:
        return float(text)
    except ValueError:
        raise click.BadParameter(f"{text!r}: a replay sweep takes one value (the model's q)", param_hint=flag) from None


def _parse_grids(texts: dict[str, tuple[str, str]]) -> dict:
    """Each grid text parsed (numeric unless the parameter is a name); a bad one names its option."""
    grids = {}
    for name, (text, flag) in texts.items():
        kind = parameter_kind(name)
        try:
            grids[name] = parse_grid(text, numeric=kind is not str)
        except GridError as exc:
            raise click.BadParameter(str(exc), param_hint=flag) from None
    return grids


def _base_scenario(scenario_name: str | None, config_path: str | None, duration: float | None) -> Scenario:
    """The scenario the grid varies: the named one (or the config file's, or paper-fig1) with
    the config file's parameters and the duration applied, validated."""
    file_params: dict = {}
    base_name = scenario_name
    if config_path is not None:
        file_params = load_config(config_path)
        base_name = base_name or file_params.pop("scenario", None)
        file_params.pop("scenario", None)
    base = Scenario.from_mapping(file_params, scenario_by_name(base_name or "paper-fig1"))
    if duration is not None:
        base = base.replace(duration=duration)
    base.validate()
    return base


def _run(spec: SweepSpec, grids: dict, parallel: ParallelOptions, *, progress: bool):
    """The sweep, with a progress bar counting simulated samples (points for a replay sweep)."""
    n_points = math.prod(len(g.values) for g in grids.values())
    bar = Progress(n_points, "sweep", enabled=progress)
    bar_total = n_points * (spec.scenario.samples if spec.scenario is not None else 1)
    bar.total = max(bar_total, 1)
    per = bar_total // max(n_points, 1)
    try:
        return sweep(spec, parallel, on_done=lambda n: bar.update(n * per))
    finally:
        bar.close()


def _fmt(v, spec=".4g") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return format(v, spec) if isinstance(v, (int, float)) else str(v)


def _print(result, output, plot_path) -> None:
    _print_header(result)
    _print_table(result)
    _print_best(result)
    for rec in result.recommendations:
        _print_recommendation(result, rec)
    if output:
        click.echo(f"wrote {display(output)}")
    if plot_path:
        click.echo(f"wrote {display(plot_path)}")


def _print_header(result) -> None:
    """What was swept, what was set or tied, the metrics window and how it ran."""
    spec = result.spec
    tied = spec.tied()
    where = f"scenario {result.source}" if spec.mode == "simulate" else f"replay of {display(result.source)}"
    settings = [f"{n}={_fmt(g.values[0])}" for n, g in spec.grids.items() if not g.swept]
    click.echo(f"sweep of {where} over {', '.join(spec.swept) or '(one point)'}: {len(result.points)} points"
               + (f"; set {', '.join(settings)}" if settings else "")
               + (f"; tied {', '.join(f'{n} = {e}' for n, e in tied.items())}" if tied else "")
               + f"; metrics for t >= {spec.t_min:g} s")
    click.echo(f"ran {result.run.describe()}")


def _print_table(result) -> None:
    """One row per point and estimator: the swept values and the metrics."""
    spec = result.spec
    cols = spec.swept
    head = "".join(f"{c:>12}" for c in cols) + f" {'estimator':<10}{'rms [N]':>10}{'max [N]':>10}{'noise [N]':>11}" \
        f"{'lag [ms]':>10}{'lag err [N]':>12}"
    if spec.mode == "simulate":
        head += f"{'track rms [m]':>15}"
    click.echo(head)
    for p in result.points:
        for e, s in p["estimators"].items():
            line = "".join(f"{_fmt(p['parameters'][c]):>12}" for c in cols)
            line += f" {e:<10}{_fmt(s['rms'], '.4f'):>10}{_fmt(s['max'], '.3f'):>10}{_fmt(s['noise'], '.4f'):>11}" \
                    f"{_fmt(None if s['lag'] is None else s['lag'] * 1e3, '.4f'):>10}{_fmt(s['lag_error'], '.4f'):>12}"
            if spec.mode == "simulate":
                line += f"{_fmt(p['tracking_rms'], '.4e'):>15}"
            click.echo(line)


def _print_best(result) -> None:
    """The point of least rms error per estimator."""
    if not result.best:
        return
    click.echo("best (least rms error):")
    for e, b in result.best.items():
        where = ", ".join(f"{n} = {_fmt(v)}" for n, v in b["parameters"].items())
        extra = ""
        if b.get("refined") is not None:
            extra = f" (parabola through its neighbours: {result.spec.swept[0]} = {b['refined']:.4g})"
        if b.get("at_edge"):
            extra = " (at the grid's edge: the minimum may lie outside)"
        click.echo(f"  {e:<4} {where}: rms {b['rms']:.4f} N{extra}")


def _print_recommendation(result, rec) -> None:
    e, name = rec["estimator"], rec["swept"]
    q, dt = rec["q"], rec["dt"]
    pname = rec["parameter"]
    form = {"velocity": "(5) on a velocity", "position": "from the position, 1/(ks+1)^2"}.get(rec.get("uio_form") or "", "")
    group = ", ".join(f"{n} = {_fmt(v)}" for n, v in rec.get("group", {}).items())
    click.echo(f"recommendation for the {e.upper()}'s {name}" + (f" ({form})" if e == "uio" and form else "")
               + (f" at {group}" if group else "") + f", dt = {dt:g} s ({1 / dt:g} Hz), encoder q = {q:g} m:")
    cf = rec.get("closed_form")
    if e == "uio" and cf is not None and cf["c"] > 0:
        n, s, m = cf["n"], cf["s"], cf["m"]
        lagf = "k F'" if n == 1 else "2k F'"
        click.echo(f"  rms^2 ~ lag^2 + noise^2.  lag: F - H F ~ {lagf} where F is smooth, plus a decaying step at "
                   f"each of the truth's {cf['jumps']} jumps (friction reversals, mean |J| {cf['mean_jump']:.3g} N):")
        click.echo(f"    lag^2 ~ {n * n:g} R k^2 + {s:g} S k,  R = <F'^2> = {cf['R']:.4g} N^2/s^2,  "
                   f"S = sum J^2/(2T) = {cf['S']:.4g} N^2/s")
        if m == 1:
            click.echo(f"  noise ~ (b/k) sqrt(2) (q/sqrt(12)) / dt = c/k,  c = {cf['c']:.4g} N s")
        else:
            click.echo(f"  noise ~ (b/k^2) (q/sqrt(12)) = c/k^2,  c = {cf['c']:.4g} N s^2")
        click.echo(f"  d(rms^2)/dk = 0: {2 * n * n:g} R k^{2 * m + 2} + {s:g} S k^{2 * m + 1} = {2 * m} c^2  ->  "
                   f"k* = {_fmt(cf['k_star'])} s (without the jumps: ({m} c^2/({n * n:g} R))^(1/{2 * m + 2}) = "
                   f"{_fmt(cf['k0'])} s)")
    elif q == 0:
        click.echo("  no measurement noise (ideal measurement): the error only grows with the lag, so the "
                   "smallest time constant wins")
    pred = rec["predicted"]
    star = rec["swept_star"]
    bound = " (at the search's bound)" if rec["at_bound"] else ""
    rel = f"{pname} = {rec['value_star']:.4g}, " if name == "k" and pname != "k" else ""
    click.echo(f"  model on the truth (H F filtered exactly, noise q/sqrt(12) ||h||_2 from the impulse response): "
               f"{name}* = {star:.4g}{bound} ({rel}rms {pred['rms']:.4f} N = lag {pred['lag_error']:.4f} (+) "
               f"noise {pred['noise']:.4f})")
    best = rec.get("sweep_best")
    if best is not None:
        v = best["parameters"].get(name)
        ref = f", parabola {best['refined']:.4g}" if best.get("refined") is not None else ""
        click.echo(f"  sweep: best {name} = {_fmt(v)}{ref} (rms {best['rms']:.4f} N)")
