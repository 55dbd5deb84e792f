"""``servo-cli twin``: a model file's axis simulated against a recording (servo_cli.twin)."""
from __future__ import annotations

import click

from servo_cli.common import strict_json
from servo_cli.common.outputs import check_output
from servo_cli.common.redact import display
from servo_cli.twin import twin as twin_module


@click.command("twin", epilog="""\b
Examples:
  servo-cli import data/emps/DATA_EMPS_PULSES.mat --emps -o pulses.mcap
  servo-cli twin pulses.mcap --model emps-model.toml                  # open loop
  servo-cli twin pulses.mcap --model emps-model.toml --loop closed --json
  servo-cli twin pulses.mcap --model emps-model.toml -o overlay.mcap --plot twin.png

\b
The model (plant a, b, friction, offset, position force) is simulated in C++ from the log's
first position and velocity: open loop from the recorded input (voltage_gain x voltage held
over each interval), or closed loop from the log's reference (/reference, import --reference;
--emps: qg) through the drive's loop of the metadata (pp-cascade: voltage = kv (kp (r - x) - x'),
kp, kv from import; a servo-cli simulate log: controller (22) with its gains and the recorded
compensation). Friction: stick at standstill, event-located reversals (docs/twin.md).
Reports the position fit % = 100 (1 - |y - y_sim| / |y - mean y|), the RMSE, and the force
relative error |u - u_sim| / |u| (closed: the simulated loop's force; open: the inverse model on
the measured position). -o writes /drive, /reference and /twin (position, velocity, force) for
an overlay in Foxglove or PlotJuggler.""")
@click.argument("log", type=click.Path(dir_okay=False, exists=True))
@click.option("--model", "model_path", type=click.Path(dir_okay=False, exists=True), required=True,
              help="Model file (servo-cli identify -o).")
@click.option("--loop", type=click.Choice(twin_module.LOOPS), default="open", show_default=True,
              help="open: from the recorded input; closed: the reference through the drive's loop.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              help="Draw measured against simulated (PNG, ...; needs matplotlib).")
@click.option("-o", "--output", type=click.Path(dir_okay=False), default=None,
              help="MCAP log of the measured and simulated signals (/drive, /reference, /twin).")
@click.option("--force", is_flag=True, help="Overwrite existing output files.")
def twin_command(log, model_path, loop, as_json, plot_path, output, force):
    """Simulate an identified model against a recording: position fit, RMSE, force error."""
    for path in (output, plot_path):
        if path is not None:
            check_output(path, force=force, inputs=(log, model_path))
    recording, result = twin_module.twin_log(log, model_path, loop)
    if output is not None:
        twin_module.write_overlay(output, recording, result)
    if plot_path is not None:
        twin_module.plot_twin(plot_path, recording, result)
    if as_json:
        click.echo(strict_json.dumps(result.summary()))
        return
    s = result.summary()
    u = s["units"]
    click.echo(f"{display(log)}: {s['samples']} samples, {loop} loop")
    click.echo(f"position: fit {s['position']['fit_percent']:.2f} %, RMSE {s['position']['rmse']:.4g} {u['position']}")
    click.echo(f"force: relative error {s['force']['relative_error']:.4f} ({s['force']['compared']})")
    for path in (output, plot_path):
        if path is not None:
            click.echo(f"wrote {display(path)}")
