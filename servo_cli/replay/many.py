"""Replaying many logs at once, one task per log on the :mod:`.parallel` backend.

Each log is replayed with the same options by :func:`.replay.replay` in a worker
(:func:`servo_cli.common.fleet.run_fleet`); the summary of each comes back
(``ReplayResult.as_dict()`` plus ``start_time_ns``, the log time of its first replayed
sample, or ``{"source", "output", "error"}`` for a log that failed: the others still run).
Logs are paths or URLs (``s3://bucket/runs/*.mcap``: globs expanded on their filesystem by
:func:`servo_cli.common.storage.expand`); each worker reads its own log. With several logs an
output is a pattern holding ``{stem}``, the log's file name without its extension, and
optionally ``{parent}``, its folder's name: ``-o 'est/{stem}.csv'``,
``-o 's3://bucket/est/day={parent}/{stem}.parquet'``. A pattern is a pattern for one log too
(a glob that matches one log). The names are made safe path components
(:func:`servo_cli.common.storage.safe_name`: separators and control characters become ``_``,
a ``..`` folder ``__``) and the pattern is filled in one pass, so a ``{parent}`` inside a log's
name stays text.
"""
from __future__ import annotations

import os
import re
from dataclasses import replace
from typing import Callable, Sequence

from servo_cli.common import storage
from servo_cli.common.errors import ServoCliError
from servo_cli.common.fleet import run_fleet
from servo_cli.common.outputs import check_output
from servo_cli.common.parallel import ParallelOptions, RunInfo

STEM = "{stem}"
PARENT = "{parent}"
_PLACEHOLDER = re.compile(r"\{(stem|parent)\}")


def fill_pattern(pattern: str, log: str) -> str:
    """``pattern`` with ``{stem}`` and ``{parent}`` of ``log`` (safe names), in one pass: what a
    name holds is never substituted again."""
    names = {"stem": storage.stem(log), "parent": storage.parent(log)}
    return _PLACEHOLDER.sub(lambda m: names[m.group(1)], pattern)


def expand_logs(args: Sequence[str]) -> list[str]:
    """Paths, URLs and glob patterns (``logs/*.mcap``, ``'s3://b/runs/*.mcap'``) to a list of
    logs, in order, without repeats (:func:`servo_cli.common.storage.expand`). A pattern that
    matches nothing is an error; a plain path is kept as it is (a missing file is reported when
    it is read)."""
    return storage.expand(args)


def _key(path: str) -> str:
    local = storage.local_path(path)
    return os.path.realpath(local) if local is not None else path


def output_paths(pattern: str | None, logs: Sequence[str], *, force: bool) -> list[str | None]:
    """One output per log from a pattern with ``{stem}`` (a path or a URL; for a single log, any
    name) and optionally ``{parent}``, the name of the log's folder (``-o
    's3://b/est/day={parent}/{stem}.parquet'``: a hive-partitioned layout); checked (distinct,
    not an input, not existing unless ``force``)."""
    if pattern is None:
        return [None] * len(logs)
    if STEM not in pattern and len(logs) > 1:
        raise ServoCliError(f"-o {pattern}: with several logs, -o takes a pattern with {STEM} (the log's name "
                            f"without its extension), e.g. -o 'est/{STEM}.csv'")
    outs = [fill_pattern(pattern, p) for p in logs]
    seen: dict[str, str] = {}
    for log, out in zip(logs, outs):
        key = _key(out)
        if key in seen:
            raise ServoCliError(f"-o {pattern}: {seen[key]} and {log} would both write {out}")
        seen[key] = log
        check_output(out, force=force, inputs=tuple(logs))
    return outs


def replay_log(path: str, options, output: str | None) -> dict:
    """One log's replay summary (``as_dict()``) with ``start_time_ns``: the fleet task."""
    from servo_cli.replay.pipeline import replay

    first: list[int] = []

    def note_start(block: dict) -> None:
        if not first and len(block["log_time"]):
            first.append(int(block["log_time"][0]))

    row = replay(path, options, output=output, sink=note_start).as_dict()
    row["start_time_ns"] = first[0] if first else None
    return row


def replay_many(logs: Sequence[str], options, outputs: Sequence[str | None] | None = None,
                parallel: ParallelOptions | None = None, *,
                on_done: Callable[[int], None] | None = None) -> tuple[list[dict], RunInfo]:
    """Replays every log (in parallel); the summaries in the logs' order, and how it ran. A
    single log with the default backend and no scheduler runs in this process."""
    parallel = parallel or ParallelOptions()
    if len(logs) == 1 and parallel.backend == "auto" and parallel.scheduler is None:
        parallel = replace(parallel, backend="serial")
    return run_fleet(replay_log, logs, options, outputs, parallel, on_done=on_done)
