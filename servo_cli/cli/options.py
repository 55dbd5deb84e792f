"""Option parsing shared by the commands."""
from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator, Sequence

import click


def parse_estimators(value: str, allowed: Sequence[str]) -> tuple[str, ...]:
    """``--estimator``: one name, ``all``, or a comma-separated list of ``allowed`` names."""
    names = [v.strip() for v in value.split(",") if v.strip()]
    if names == ["all"]:
        return tuple(allowed)
    bad = [n for n in names if n not in allowed]
    if bad or not names:
        raise click.BadParameter(f"{', '.join(bad) or repr(value)}: choose {', '.join(allowed)}, all (or a comma list)",
                                 param_hint="'--estimator'")
    return tuple(dict.fromkeys(names))


def parallel_options(scope: str = ""):
    """``--workers``, ``--scheduler`` and ``--backend`` (servo_cli.common.parallel); ``scope`` prefixes
    their help, e.g. ``"Several logs: "``."""
    from servo_cli.common.parallel import BACKENDS

    def text(s: str) -> str:
        s = scope + s
        return s[:1].upper() + s[1:]

    def decorate(func):
        func = click.option("--backend", type=click.Choice(BACKENDS), default="auto", show_default=True,
                            help=text("auto (Dask if installed, else processes), dask, processes or serial (in this process)."))(func)
        func = click.option("--scheduler", metavar="ADDRESS", default=None,
                            help=text("a running Dask scheduler, e.g. tcp://HOST:8786 (default: an embedded LocalCluster)."))(func)
        func = click.option("--workers", type=click.IntRange(min=1), default=None,
                            help=text("worker processes (default: the CPUs; ignored with --scheduler)."))(func)
        return func

    return decorate


def window_options(what: str = "Replay"):
    """``--start`` and ``--end`` [s]: a time window from the log's start (servo_cli.log.window);
    ``what`` begins their help, e.g. ``"Replay"``."""

    def decorate(func):
        func = click.option("--end", "end", type=float, default=None, metavar="SECONDS",
                            help=f"{what} only the samples at most this long after the log's start [s] "
                                 "(included; default: to the log's end).")(func)
        func = click.option("--start", "start", type=float, default=None, metavar="SECONDS",
                            help=f"{what} only the samples at least this long after the log's start [s] "
                                 "(included; the log's start is its first sample).")(func)
        return func

    return decorate


@contextmanager
def log_damage_warnings() -> Iterator[None]:
    """Within the block, each damaged (truncated) log that is opened prints one line on stderr,
    ``warning: FILE: reason (lost N bytes, ...)``, once per file however often it is opened;
    the command goes on with what was recovered (see :mod:`servo_cli.log.damage`)."""
    from servo_cli.log.damage import damage_handler, damage_message
    from servo_cli.common.redact import redact_text
    from servo_cli.log.errors import one_line

    seen: set[str] = set()

    def show(path: str, damage) -> None:
        text = damage_message(path, damage)
        if text not in seen:
            seen.add(text)
            click.echo(f"warning: {one_line(redact_text(text))}", err=True)

    with damage_handler(show):
        yield


def check_distinct_outputs(named: Sequence[tuple[str, str | None]]) -> None:
    """Outputs given as ``(option, path)`` pairs (``("-o", "est/a.csv")``, ``("--summary", ...)``)
    never name one file (or object) twice: one run would silently replace its own output.
    One line naming both: ``error: x.csv: both -o and --summary would write it``."""
    from servo_cli.common.errors import ServoCliError
    from servo_cli.common.storage import same_file

    seen: list[tuple[str, str]] = []
    for option, path in named:
        if path is None:
            continue
        for other_option, other in seen:
            if same_file(path, other):
                raise ServoCliError(f"{path}: both {other_option} ({other}) and {option} would write it: "
                                    f"give them different names")
        seen.append((option, path))


def check_summary(summary: str | None, paths: Sequence[str], *, force: bool,
                  outputs: Sequence[str | None] = ()) -> None:
    """``--summary TABLE`` of a many-log run: a ``.parquet``/``.csv`` output, checked before any
    work: never an input, never one of the ``-o`` ``outputs``."""
    if summary is not None:
        from servo_cli.common.outputs import check_output
        from servo_cli.common.table import table_kind

        table_kind(summary)
        check_distinct_outputs([*(("-o", o) for o in outputs), ("--summary", summary)])
        check_output(summary, force=force, inputs=tuple(paths))


def fail_if_any_failed(rows: Sequence[dict], *, as_json: bool) -> None:
    """Exit 1 when a log of a many-log run failed (its row holds the error); with ``--json`` the
    message also names the first failure, since no table was printed."""
    from servo_cli.common.errors import ServoCliError

    failed = [r for r in rows if r.get("error") is not None]
    if failed:
        raise ServoCliError(f"{len(failed)} of {len(rows)} logs failed"  # (app.main redacts and escapes)
                            + (f" (first: {failed[0]['source']}: {failed[0]['error']})" if as_json else ""))


def _check_units(ctx, param, value):
    """``--units``: linear or rotary (a one-line error for another name, before any work)."""
    if value is None:
        return None
    from servo_cli.common.units import axis_units

    return axis_units(value.strip().lower()).kind


def units_option(help: str | None = None):
    """``--units linear|rotary``: the axis kind (servo_cli.common.units), overriding the log's
    ``axis_units`` metadata; ``help`` replaces the default help text."""
    return click.option("--units", "units", default=None, metavar="linear|rotary", callback=_check_units,
                        help=help or "Axis kind: linear (m, N, kg) or rotary (rad, N m, kg m^2); default: the "
                                     "log's axis_units metadata (absent: linear).")
