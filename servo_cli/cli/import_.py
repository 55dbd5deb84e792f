"""``servo-cli import``: recorded drive data (.mat, CSV, JSON or JSON Lines) -> this project's MCAP log."""
from __future__ import annotations

import math
import os

import click

from servo_cli.common.redact import display, escape, redact_text

from servo_cli.common import storage
from servo_cli.common.errors import ServoCliError
from servo_cli.common.parameters import check_values
from servo_cli.log.importers import EMPS, ESTIMATOR_KEYS, import_csv, import_json, import_mat
from servo_cli.common.outputs import check_output
from servo_cli.common.model_file import read_model
from servo_cli.cli.options import units_option, window_options
from servo_cli.log.window import TimeWindow

def _check_scales(position_scale, voltage_gain, encoder_resolution) -> None:
    for name, value, rule, ok in (
        ("position_scale", position_scale, "finite and non-zero", lambda v: math.isfinite(v) and v != 0),
        ("voltage_gain", voltage_gain, "finite", math.isfinite),
        ("encoder_resolution", encoder_resolution, "finite and > 0", lambda v: math.isfinite(v) and v > 0),
    ):
        if value is not None and not ok(value):
            flag = "--" + name.replace("_", "-")
            raise ServoCliError(f"invalid parameter '{name}' ({flag}) = {value!r}: must be {rule}")


#: Extensions read as JSON by --format auto.
JSON_EXTENSIONS = (".json", ".jsonl", ".ndjson")


def _check_usage(kind: str, emps: bool, names: dict, gain_var, csv_only: dict, records) -> None:
    """Option combinations that cannot work (exit 2)."""
    if emps and kind != "mat":
        raise click.UsageError("--emps reads the EMPS .mat file (DATA_EMPS.mat); for a CSV give the options instead")
    if records is not None and kind != "json":
        raise click.UsageError("--records names the array of records of a JSON document (--format json)")
    if kind in ("csv", "json"):
        what = "CSV" if kind == "csv" else "JSON"
        if gain_var is not None:
            raise click.UsageError(f"--gain-var names a .mat variable; for a {what} file give --voltage-gain")
        missing = [f"--{role}" for role in ("time", "position", "voltage") if names[role] is None]
        if missing:
            which = "header names of the columns" if kind == "csv" else "records' keys, dotted for nested objects"
            raise click.UsageError(f"a {what} import needs {', '.join(missing)} (the {which}, or their numbers from 1)")
    if kind == "json":
        if any(csv_only[key] is not None for key in ("delimiter", "skip_rows")) or csv_only["header"] is False:
            raise click.UsageError("--delimiter, --skip-rows and --no-header apply to CSV files only")
    elif kind == "mat" and (any(v is not None for key, v in csv_only.items() if key != "header")
                            or csv_only["header"] is False):
        raise click.UsageError("--delimiter, --skip-rows, --time-scale and --no-header apply to CSV files only")


def _in_context(path: str, func, *args, **kwargs):
    """``func(*args, **kwargs)``, with the input file named in any error it raises."""
    try:
        return func(*args, **kwargs)
    except UnicodeDecodeError as exc:
        raise ServoCliError(f"{path}: not a UTF-8 text (CSV) file: {exc.reason} at byte {exc.start}") from None
    except (ServoCliError, ValueError) as exc:
        text = str(exc)
        if path in text:
            raise
        raise ServoCliError(f"{path}: {text}") from None


def _existing_source(ctx, param, value: str) -> str:
    """A local recording must exist (a usage error, as click's ``exists=True``); a URL
    (``s3://...``) is checked when it is read."""
    local = storage.local_path(value)
    if local is not None and not os.path.exists(local):
        raise click.BadParameter(f"File {value!r} does not exist.", ctx=ctx, param=param)
    if local is not None and os.path.isdir(local):
        raise click.BadParameter(f"File {value!r} is a directory.", ctx=ctx, param=param)
    return value


def _model_plant(model_path, params: dict) -> dict:
    """``--model FILE``: a and b from its [plant] table where --a/--b are not given."""
    if model_path is None:
        return {}
    plant = read_model(model_path)["plant"]
    return {key: plant[key] for key in ("a", "b") if params.get(key) is None}


def _parameter_options(func):
    """``--a``, ``--b``, ``--k``, ``--p``, ``--L``, ``--sigma``, ``--smo-k``: recorded in the metadata."""
    for name in reversed(list(ESTIMATOR_KEYS)):
        doc = ESTIMATOR_KEYS[name]
        flag = "--" + name.replace("_", "-")
        func = click.option(flag, name, type=float, default=None,
                            help=f"{doc[0].upper()}{doc[1:]}; recorded for replay.")(func)
    return func


@click.command(
    "import",
    epilog="""\b
Examples:
  servo-cli import DATA_EMPS.mat --emps -o logs/emps.mcap
  servo-cli import run.mat --time t --position x --voltage u --voltage-gain 1 -o run.mcap
  servo-cli import run.csv --time time_s --position pos_mm --position-scale 1e-3 \\
      --voltage u_V --a -123 --b 0.69 -o run.mcap
  servo-cli import scope.csv --time Time --position Position --voltage Voltage -o scope.mcap
      (a drive-scope export: "Time;Position;Voltage", a units row "[ms];[mm];[V]", "0,125")
  servo-cli import run.json --records data.samples --time t --position drive.pos --voltage drive.u \\
      -o run.mcap
      (a JSON document {"data": {"samples": [{"t": 0.0, "drive": {"pos": ..., "u": ...}}, ...]}})
  servo-cli import run.jsonl --time t --position x --voltage u -o run.mcap   (JSON Lines)
  servo-cli import joint.csv --no-header --time 1 --position 2 --voltage 14 --voltage-gain 10 \\
      --units rotary -o joint.mcap
      (no header row: columns by number from 1; a motor current [A] times 10 N m/A is the torque)

\b
The log has one topic, /drive (servo_uio/msg/DriveSample): position [m] = the recorded
position x --position-scale; voltage = the recorded input as recorded (the plant input is
--voltage-gain x voltage; the gain is kept in the metadata); encoder_counts = 0 unless
--counts or --encoder-resolution is given. log_time = round((t - t0) 1e9) ns.
JSON: a document holding an array of records (--records KEY, dotted for nested keys; default a
top-level array or the only array of objects in it), or JSON Lines (one object per line: .jsonl,
.ndjson, or detected); the columns are the records' keys (nested objects: dotted paths); the
time in s (or --time-scale); an error names the record (FILE:LINE, or FILE: KEY[i]).
.mat files (MATLAB v4-v7, needs scipy) default to the EMPS names t, qm, vir and the gain
variable gtau; CSV files need --time, --position and --voltage (header names, or column numbers
from 1; --no-header: a file without a header row, numbers only).
--units rotary: the position is an angle [rad] and the plant input a torque [N m] (kept in the
log's axis_units metadata: identify, replay and plot print rad, N m, kg m^2); default linear.
CSV: lines starting with # are comments; a units row under the header is detected (its time
unit, s/ms/us/ns, scales the time; or --time-scale; --skip-rows N skips N lines instead); the
delimiter (, ; tab | or whitespace) and a decimal comma are detected; read in blocks; an
error names the file's line (FILE:LINE: ...).
--start/--end import only the rows from START to END seconds after the first row (both
included); the log's times stay from the first row of the recording.
--emps sets the EMPS names, its published plant (b = M = 95.1089 kg, a = -Fv = -203.5034),
the estimator parameters of docs/emps.md and the attribution, the reference qg (/reference),
the loop gains kp, kv of the file (metadata, for servo-cli twin --loop closed) and, in
DATA_EMPS_PULSES.mat, the voltage pulses pulses_N added to the loop's output; other
options override it.
--reference COLUMN: a position reference (times --position-scale) as /reference:position;
--loop-kp/--loop-kv: the drive's P-P loop gains (metadata); --loop-injection COLUMN: a voltage
the experiment added to the loop's output (EMPS PULSES: pulses_N; the twin adds it too).""",
)
@click.argument("file", type=click.Path(dir_okay=False), callback=_existing_source)
@click.option("-o", "--output", type=click.Path(dir_okay=False), required=True, help="MCAP log to write.")
@click.option("--force", is_flag=True, help="Overwrite an existing output file.")
@click.option("--format", "kind", type=click.Choice(["auto", "mat", "csv", "json"]), default="auto", show_default=True,
              help="Input format (auto: .mat is MATLAB, .json/.jsonl/.ndjson JSON, anything else CSV).")
@click.option("--records", default=None,
              help="JSON: the key of the array of records (dotted for nested keys, e.g. data.samples; default: a "
                   "top-level array, or the only array of objects in the document).")
@click.option("--emps", is_flag=True, help="EMPS benchmark preset (names, published parameters, attribution).")
@click.option("--time", "time_name", default=None, help="Time variable/column (name or number from 1) [s] "
                                                        "(.mat default: t).")
@click.option("--position", "position_name", default=None, help="Position variable/column (.mat default: qm).")
@click.option("--voltage", "voltage_name", default=None,
              help="Voltage (plant input) variable/column (.mat default: vir), e.g. a motor current.")
@click.option("--counts", "counts_name", default=None, help="Integer encoder counts variable/column (optional).")
@click.option("--reference", "reference_name", default=None,
              help="Position reference of the drive's loop, variable/column (optional; --emps: qg): topic /reference, "
                   "for servo-cli twin --loop closed.")
@click.option("--loop-kp", type=float, default=None,
              help="The drive's cascaded P-P loop, voltage = kv (kp (reference - x) - x'): kp [1/s] (needs "
                   "--reference, with --loop-kv; --emps: the file's kp).")
@click.option("--loop-kv", type=float, default=None, help="The same loop's kv [voltage per m/s].")
@click.option("--loop-injection", "injection_name", default=None,
              help="A voltage the experiment added to the loop's output (in the recorded voltage), variable/column "
                   "(optional, needs the loop; --emps: pulses_N when the file has it): topic /loop_injection.")
@click.option("--no-header", "no_header", is_flag=True,
              help="CSV: the file has no header row; --time/--position/--voltage/--counts are column numbers from 1.")
@click.option("--gain-var", default=None,
              help="Scalar .mat variable holding the voltage gain (default: gtau; 'none' for a gain of 1).")
@click.option("--voltage-gain", type=float, default=None,
              help="Plant input per unit of the recorded voltage, e.g. N/V, or N m/A for a motor current (a torque "
                   "constant) (overrides --gain-var; CSV default 1).")
@click.option("--position-scale", type=float, default=None,
              help="Metres (rotary: radians) per unit of the recorded position (default 1; applied on import).")
@click.option("--encoder-resolution", type=float, default=None,
              help="Metres per encoder count: fill encoder_counts = round(position / resolution).")
@click.option("--delimiter", default=None, help="CSV delimiter (default: detected; ' ' for whitespace).")
@click.option("--skip-rows", type=int, default=None,
              help="CSV: lines to skip after the header (default: a units row is detected and skipped).")
@click.option("--time-scale", type=float, default=None,
              help="CSV, JSON: seconds per unit of the time column (CSV default: from the units row: s, ms, us, ns; "
                   "else 1).")
@click.option("--attribution", default=None, help="Where the data comes from (kept in the metadata).")
@click.option("--model", "model_path", type=click.Path(dir_okay=False), default=None,
              help="Model file (servo-cli identify -o): a and b from its [plant] table (--a/--b override).")
@window_options("Import")
@units_option(help="Axis kind written to the log's axis_units metadata: linear (m, N; the default) or rotary "
                   "(rad, N m).")
@_parameter_options
def import_command(file, output, force, kind, records, emps, time_name, position_name, voltage_name, counts_name,
                   reference_name, loop_kp, loop_kv, injection_name, no_header,
                   gain_var, voltage_gain, position_scale, encoder_resolution, delimiter, skip_rows, time_scale,
                   attribution, model_path, start, end, units, **params):
    """Convert a recorded run (.mat, CSV or JSON: time, position, voltage) into an MCAP log for replay."""
    if kind == "auto":
        lower = file.lower()
        kind = "mat" if lower.endswith(".mat") else ("json" if lower.endswith(JSON_EXTENSIONS) else "csv")
    names = {"time": time_name, "position": position_name, "voltage": voltage_name, "counts": counts_name,
             "reference": reference_name, "injection": injection_name}
    if (loop_kp is None) != (loop_kv is None):
        raise click.UsageError("--loop-kp and --loop-kv go together (the loop's two gains)")
    if loop_kp is not None and reference_name is None and not emps:
        raise click.UsageError("--loop-kp/--loop-kv need --reference (the loop's position reference)")
    if injection_name is not None and loop_kp is None and not emps:
        raise click.UsageError("--loop-injection needs the loop (--reference, --loop-kp, --loop-kv)")
    csv_only = {"delimiter": delimiter, "skip_rows": skip_rows, "time_scale": time_scale, "header": not no_header}
    _check_usage(kind, emps, names, gain_var, csv_only, records)
    params.update(_model_plant(model_path, params))
    check_values(params)  # the rules replay applies; those on the sample time once it is read
    _check_scales(position_scale, voltage_gain, encoder_resolution)
    window = TimeWindow.of(start, end)
    check_output(output, force=force, inputs=(file,))
    options: dict = dict(EMPS) if emps else {}
    if window is not None:
        options["window"] = window
    if units is not None:
        options["units"] = units
    given = {
        "position_scale": position_scale, "encoder_resolution": encoder_resolution,
        "attribution": attribution, "voltage_gain": voltage_gain, **params,
    }
    options.update({key: value for key, value in given.items() if value is not None})
    if voltage_gain is not None:
        options["voltage_gain"] = voltage_gain
    if loop_kp is not None:
        options["loop"] = {"kp": loop_kp, "kv": loop_kv}
    if kind == "mat":
        options.update({f"{role}_var": name for role, name in names.items() if name is not None})
        if gain_var is not None:
            options["gain_var"] = None if gain_var.lower() == "none" else gain_var
        result = _in_context(file, import_mat, file, output, **options)
    elif kind == "json":
        options.update({f"{role}_column": name for role, name in names.items() if name is not None})
        if time_scale is not None:
            options["time_scale"] = time_scale
        if records is not None:
            options["records"] = records
        result = _in_context(file, import_json, file, output, **options)
    else:
        options.update({f"{role}_column": name for role, name in names.items() if name is not None})
        options.update({key: value for key, value in csv_only.items() if value is not None})
        result = _in_context(file, import_csv, file, output, **options)
    for text in result.warnings:
        click.echo(f"warning: {display(file)}: {escape(redact_text(text))}", err=True)
    meta = result.metadata
    click.echo(
        f"wrote {display(result.output)}: {result.samples} samples at {1 / result.sample_time:g} Hz "
        f"({result.duration:g} s) from {display(meta['source_file'])}, voltage gain {meta['voltage_gain']}"
    )
    if "reference_topic" in meta:
        loop = f", loop kp {meta['loop_kp']} kv {meta['loop_kv']}" if "loop_kp" in meta else ""
        injected = f", injection {meta['loop_injection_topic']}" if "loop_injection_topic" in meta else ""
        click.echo(f"reference: {meta['reference_topic']}{loop}{injected}")
    if result.window is not None:
        click.echo(f"window: {result.window['first']:g} s to {result.window['last']:g} s after the recording's first "
                   f"row (the log's times are from that row)")
