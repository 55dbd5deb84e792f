"""One task per log over a fleet of logs, on the :mod:`.parallel` backend; a failure is a row.

A fleet job is a module-level function ``fn(path, options, output) -> dict`` (a summary row
that names its ``source``), run by :func:`run_fleet` for every log with the same options. The
task carries the log's path or URL, not its bytes: each worker opens its own log (straight
from the object store for a URL, with the worker's own credentials) and only the row comes
back to the client. A log that fails (unreadable, truncated, a missing topic, access denied,
any error of the task) becomes ``{"source", "output": None, "error"}``; the other logs still
run, and the caller decides what a failed row means (``servo-cli`` exits 1 after printing
every row).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any, Callable, Sequence

from servo_cli.common import publish
from servo_cli.common.errors import ServoCliError
from servo_cli.common.redact import redact, redact_text
from servo_cli.common.parallel import ParallelOptions, RunInfo, run_tasks

#: A fleet job: ``fn(path, options, output)`` -> a row (dict).
FleetFn = Callable[[str, Any, "str | None"], dict]


@dataclass(frozen=True)
class FleetTask:
    fn: FleetFn
    path: str
    options: Any
    output: str | None
    #: the output's final step is exclusive (checked without --force: servo_cli.common.publish)
    exclusive: bool = False


def error_message(exc: BaseException) -> str:
    """One line for a failed log: the error's own text (ServoCliError, OSError as
    ``FILE: reason``), the missing key, or the exception's type and text."""
    if isinstance(exc, ServoCliError):
        return str(exc)
    if isinstance(exc, KeyError):
        return f"missing {exc}"
    if isinstance(exc, OSError) and exc.strerror:
        where = f"{exc.filename}: " if exc.filename is not None else ""
        return f"{where}{exc.strerror}"
    if isinstance(exc, (OSError, ValueError)):
        return str(exc) or type(exc).__name__
    return f"{type(exc).__name__}: {exc}"


def error_row(path: str, exc: BaseException) -> dict:
    """The row of a log whose task failed."""
    return {"source": redact(path), "output": None, "error": redact_text(" ".join(error_message(exc).split()))}


def run_one(task: FleetTask) -> dict:
    """Runs one log's task in a worker; its error as a row (nothing raises out of a task)."""
    if task.exclusive and task.output is not None:
        publish.declare_exclusive([task.output])
    try:
        return task.fn(task.path, task.options, task.output)
    except Exception as exc:  # noqa: BLE001 - any failure of one log is that log's row
        return error_row(task.path, exc)


def run_fleet(fn: FleetFn, paths: Sequence[str], options: Any, outputs: Sequence[str | None] | None = None,
              parallel: ParallelOptions | None = None, *,
              on_done: Callable[[int], None] | None = None) -> tuple[list[dict], RunInfo]:
    """Runs ``fn(path, options, output)`` for every log (in parallel); the rows in the logs'
    order, and how it ran. ``fn`` must be a module-level function (workers import it)."""
    outputs = list(outputs) if outputs is not None else [None] * len(paths)
    if len(outputs) != len(paths):
        raise ValueError("one output per log")
    tasks = [FleetTask(fn, os.fspath(p), options, o, o is not None and publish.exclusive(o))
             for p, o in zip(paths, outputs)]
    return run_tasks(run_one, tasks, parallel, on_done=on_done)
