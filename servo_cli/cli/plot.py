"""``servo-cli plot``: a figure of any log (the kind of log decides it; servo_cli.replay.plots)."""
from __future__ import annotations

import os

import click

from servo_cli.common.redact import display

from servo_cli.common.errors import ServoCliError
from servo_cli.cli.options import units_option, window_options
from servo_cli.common.outputs import atomic_file, check_output
from servo_cli.log.window import TimeWindow
from servo_cli.replay.plots import PlotOptions, inspect_log, plot_log


def _image_format(path: str) -> str:
    """The image format of ``path`` by its extension, checked before any work."""
    ext = os.path.splitext(path)[1].lower().lstrip(".")
    try:
        from matplotlib.backend_bases import FigureCanvasBase
    except ImportError:
        raise ServoCliError(
            "plotting needs matplotlib: pip install 'servo-uio[plot]' (or pip install matplotlib)"
        ) from None
    formats = FigureCanvasBase.get_supported_filetypes()
    if ext not in formats:
        raise ServoCliError(f"{path}: unknown image type {('.' + ext) if ext else '(no extension)'}: "
                            f"use .png, .pdf or .svg (or .{', .'.join(sorted(set(formats) - {'png', 'pdf', 'svg'}))})")
    return ext


@click.command(epilog="""\b
Examples:
  servo-cli plot paper-fig1.mcap -o fig1.png
  servo-cli plot drive.mcap -o drive.png --zoom 0.45 0.55
  servo-cli plot logs/emps.mcap -o emps.png
  servo-cli plot est.mcap -o est.png            (a replay's output)
  servo-cli plot bag.mcap --position /joint_states:position[0] --voltage /motor/voltage:data -o bag.png

\b
A full simulation log: the paper's Fig. 1 (tracking, F and the estimates, zoom, errors).
A replay's .mcap output: each estimate, with the true F and the error when the replayed log
had one. Any other log (recorded, imported, foreign with --position/--voltage): position,
velocity (differenced and smoothed, for display only) and voltage over time, and the true F
when the log has it. --start/--end draw a part of any of them (seconds from the log's first
sample; the time axis stays the log's).""")
@click.argument("log", type=click.Path())
@click.option("-o", "--output", type=click.Path(dir_okay=False), default="fig1.png", show_default=True,
              help="Image to write (.png, .pdf, .svg).")
@click.option("--zoom", type=(float, float), default=None,
              help="Window of Fig. 1's panel (c) [s] (default: 0.2 0.3, or the first tenth of --start/--end "
                   "when that is outside them).")
@click.option("--position", metavar="TOPIC:FIELD", default=None, help="Position signal of a foreign log.")
@click.option("--voltage", metavar="TOPIC:FIELD", default=None, help="Voltage signal of a foreign log.")
@click.option("--truth", metavar="TOPIC:FIELD", default=None, help="True F, drawn when given (or in the metadata).")
@click.option("--position-scale", type=float, default=None, help="Metres per logged unit.")
@click.option("--voltage-gain", type=float, default=None, help="The plant's input per logged voltage unit.")
@window_options("Draw")
@units_option()
@click.option("--force", is_flag=True, help="Overwrite an existing output file.")
def plot(log, output, zoom, position, voltage, truth, position_scale, voltage_gain, start, end, units, force):
    """Draw a figure of any log: a simulation (the paper's figure 1), a replay's estimates, a recording."""
    check_output(output, force=force, inputs=(log,))
    fmt = _image_format(output)
    if zoom is not None and not zoom[1] > zoom[0]:
        raise ServoCliError(f"--zoom: the window must have end > start, got {zoom[0]:g} {zoom[1]:g}")
    TimeWindow.of(start, end)  # checked before the log is read
    options = PlotOptions(zoom=zoom, position=position, voltage=voltage, truth=truth,
                          position_scale=position_scale, voltage_gain=voltage_gain, start=start, end=end,
                          units=units)
    inspect_log(log)  # reads the log's summary: a bad file fails before the output is opened
    import matplotlib

    # written to a temporary file and renamed: an interrupted plot leaves no partial image
    with atomic_file(output) as fh, matplotlib.rc_context({"savefig.format": fmt}):
        kind = plot_log(log, fh, options)
    click.echo(f"wrote {display(output)} ({kind})")
