"""``servo-cli plot``: the paper's Fig. 1 from a log."""
from __future__ import annotations

import click

from ..figure import plot_fig1
from ..outputs import check_output
from ..sim_log import read_simulation_log


@click.command(epilog="""\b
Examples:
  servo-cli plot paper-fig1.mcap -o fig1.png
  servo-cli plot drive.mcap -o drive.png --zoom 0.45 0.55""")
@click.argument("log", type=click.Path(dir_okay=False))
@click.option("-o", "--output", type=click.Path(dir_okay=False), default="fig1.png", show_default=True,
              help="Image to write (.png, .pdf, .svg).")
@click.option("--zoom", type=(float, float), default=(0.2, 0.3), show_default=True,
              help="Window of panel (c) [s].")
@click.option("--force", is_flag=True, help="Overwrite an existing output file.")
def plot(log, output, zoom, force):
    """Fig. 1: (a) tracking, (b) F and the four estimates, (c) zoom, (d) estimation errors."""
    check_output(output, force=force, inputs=(log,))
    scenario, signals = read_simulation_log(log)
    title = None if scenario is None else f"{log}: scenario {scenario.name}, compensating with {scenario.estimator}"
    plot_fig1(signals, output, zoom=tuple(zoom), title=title)
    click.echo(f"wrote {output}")
