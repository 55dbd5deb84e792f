"""Identification over a fleet of logs: one model per log and a table of parameters across it.

:func:`identify_many` runs :func:`servo_cli.identify.identify.identify` on every log (paths,
URLs or rosbag2 directories) with the machinery of :mod:`servo_cli.common.fleet` (one task per
log on the parallel backend, each worker opens its own log, a failed log is a row with its
error). Each row is the result's ``as_dict()`` with ``source``, ``output`` and
``start_time_ns`` (the log's first message time, for the drift of friction over time); with
outputs (``{stem}`` patterns, as replay's) each log's model file is written there (the TOML of
``servo-cli identify -o``). :func:`write_parameter_table` writes the rows as one table (Parquet
or CSV, path or URL): the nested dict flattened to columns (``parameters_b``, ``stderr_b``,
``interval95_b``, ``fit_relative_force_error``, ...), the failed logs last, the others by
``start_time_ns``.
"""
from __future__ import annotations

from typing import Any, Callable, Mapping, Sequence

from servo_cli.common.redact import redact
from servo_cli.common.fleet import run_fleet
from servo_cli.common.parallel import ParallelOptions, RunInfo
from servo_cli.common.storage import open_output
from servo_cli.common.table import flatten, write_table
from servo_cli.identify.identify import identify
from servo_cli.identify.model_output import model_text


def identify_log(path: str, options: Any, output: str | None) -> dict:
    """The fleet task: one log's identification as a row (and its model file written to
    ``output``, the same TOML as ``servo-cli identify -o``)."""
    from servo_cli.log import LogReader

    with LogReader(path) as reader:
        start = reader.start_time
        result = identify(reader, options)
    if output is not None:
        with open_output(output) as fh:
            fh.write(model_text(result).encode())
    return {**identify_record(result, options), "source": redact(path), "output": redact(output), "start_time_ns": start}


def identify_record(result, options: Any) -> dict:
    """The result's ``as_dict()`` with the window identified on (``--start``/``--end``, seconds
    from the log's start; ``None``: the whole log)."""
    start, end = getattr(options, "start", None), getattr(options, "end", None)
    window = None if start is None and end is None else {"start": start, "end": end}
    return {**result.as_dict(), "window": window}


def identify_many(logs: Sequence[str], options: Any = None, outputs: Sequence[str | None] | None = None,
                  parallel: ParallelOptions | None = None, *,
                  on_done: Callable[[int], None] | None = None) -> tuple[list[dict], RunInfo]:
    """Identifies every log (in parallel); the rows in the logs' order, and how it ran."""
    return run_fleet(identify_log, logs, options, outputs, parallel, on_done=on_done)


def parameter_rows(rows: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The rows flattened (``source``, ``start_time_ns``, ``error`` first), the failed logs
    last, the others by start time."""
    flat = []
    for row in rows:
        head = {"source": row.get("source"), "start_time_ns": row.get("start_time_ns"), "error": row.get("error")}
        flat.append({**head, **flatten({k: v for k, v in row.items() if k not in head})})
    return sorted(flat, key=lambda r: (r["error"] is not None, r["start_time_ns"] is None, r["start_time_ns"] or 0))


def write_parameter_table(rows: Sequence[Mapping[str, Any]], path: str) -> None:
    """The fleet's identified parameters, one row per log, to ``path`` (``.parquet``/``.csv``)."""
    write_table(parameter_rows(rows), path, metadata={"servo_uio": "identify summary"})
