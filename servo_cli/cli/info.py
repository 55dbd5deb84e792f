"""``servo-cli info``: what is in a log."""
from __future__ import annotations

import json
import os

import click

from servo_cli.common import strict_json
from servo_cli.common.redact import display, escape, redact_text

from servo_cli.log import LogReader
from servo_cli.log.damage import damage_message
from servo_cli.log.info import summarize_log
from servo_cli.cli.options import units_option


@click.command(epilog="""\b
Examples:
  servo-cli info paper-fig1.mcap
  servo-cli info logs/emps.mcap --json
  servo-cli info drive.mcap --check

LOG is an MCAP file or a rosbag2 directory (metadata.yaml and its split .mcap files). Without
--check only the log's summary is read (fast, whatever the size): a damaged chunk is found by
--check, or by the command that reads it (plot, replay). A truncated log (a recorder that died)
is read up to its cut with one warning line; --check then exits 1.""")
@click.argument("log", type=click.Path())
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object.")
@click.option("--check", "check", is_flag=True,
              help="Also read the whole file: decompress every chunk, check its CRC, its records and "
                   "the message counts, and the data-section CRC (exit 1 on the first problem, or "
                   "if the log is truncated).")
@units_option()
@click.pass_context
def info(ctx, log, as_json, check, units):
    """Duration, rate, topics with message counts, and the run's parameters."""
    s = summarize_log(log, units)
    checked = None
    if check:
        with LogReader(log) as reader:
            checked = sum(reader.check().values())
    if as_json:
        _print_json(s, checked)
    else:
        _print_text(s)
        _print_check(s, checked)
    if checked is not None and s.damage is not None:
        ctx.exit(1)  # --check on a truncated log


def _print_json(s, checked) -> None:
    doc = s.as_dict()
    if checked is not None:
        doc["check"] = {"ok": s.damage is None, "messages": checked}
    click.echo(strict_json.dumps(doc))


def _print_text(s) -> None:
    click.echo(display(s.path))
    if s.files != [s.path]:
        click.echo(f"rosbag2: {len(s.files)} files: {', '.join(display(os.path.basename(f)) for f in s.files)}")
    rate = f"{s.rate_hz:g} Hz" if s.rate_hz else "n/a"
    click.echo(f"duration {s.duration:.6g} s, rate {rate}, {s.chunks} chunks")
    u = s.units
    click.echo(f"axis: {u.kind} (position [{u.position}], plant input and F [{u.force}], b [{u.inertia}])")
    wt = max([20] + [len(escape(t.topic)) for t in s.topics])  # the columns widen for long names
    ws = max([34] + [len(escape(t.schema)) for t in s.topics])
    click.echo(f"{'topic':<{wt}} {'schema':<{ws}} {'encoding':<9} {'messages':>10}")
    for t in s.topics:
        count = "?" if t.messages is None else str(t.messages)
        click.echo(f"{escape(t.topic):<{wt}} {escape(t.schema):<{ws}} {escape(t.encoding):<9} {count:>10}")
    if s.parameters:
        click.echo("parameters:")
        for key in sorted(s.parameters):
            click.echo(f"  {escape(str(key))} = {escape(redact_text(str(s.parameters[key])))}")
    for name in (k for k in s.metadata if k != "servo_uio"):
        click.echo(f"metadata {escape(name)}:")
        for key, value in sorted(s.metadata[name].items()):
            click.echo(f"  {escape(key)} = {escape(redact_text(value))}")


def _print_check(s, checked) -> None:
    if s.damage is not None:
        click.echo(f"damaged: {escape(redact_text(damage_message(s.path, s.damage)))}")
    if checked is None:
        return
    if s.damage is not None:
        click.echo(f"check: FAILED: the log is truncated; {checked} messages in {s.chunks} complete "
                   "chunks recovered, their CRCs and records OK")
    else:
        click.echo(f"check: {checked} messages in {s.chunks} chunks read, CRCs and records OK")
