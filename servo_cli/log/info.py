"""What is in a log: duration, rate, topics and counts, parameters (``servo-cli info``)."""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field

from servo_cli.common.redact import redact
from servo_cli.common.errors import ServoCliError
from servo_cli.common.units import LINEAR, AxisUnits, units_of_metadata
from servo_cli.log import LogDamage, LogReader, topics


@dataclass
class TopicSummary:
    topic: str
    schema: str
    encoding: str
    messages: int | None


@dataclass
class LogSummary:
    """Summary of an MCAP log.

    Attributes
    ----------
    path : str
    duration : float
        Last minus first message log time [s].
    rate_hz : float or None
        Samples per second of the densest topic ((count - 1) / duration).
    topics : list of TopicSummary
    metadata : dict
        Metadata records, name -> map of strings.
    parameters : dict
        The run's parameters, decoded from the ``servo_uio`` metadata when present.
    damage : LogDamage or None
        What a truncated log lost (None for a complete log).
    files : list of str
        The MCAP files read (a rosbag2 directory: its splits).
    """

    path: str
    duration: float
    rate_hz: float | None
    start_ns: int
    end_ns: int
    chunks: int
    topics: list[TopicSummary] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    parameters: dict = field(default_factory=dict)
    damage: LogDamage | None = None
    files: list[str] = field(default_factory=list)
    #: The axis units: the ``axis_units`` metadata (absent: linear), or the ``units`` override.
    units: AxisUnits = LINEAR

    def as_dict(self) -> dict:
        return {
            "path": redact(self.path),
            "duration": self.duration,
            "rate_hz": self.rate_hz,
            "start_ns": self.start_ns,
            "end_ns": self.end_ns,
            "chunks": self.chunks,
            "topics": [t.__dict__ for t in self.topics],
            "metadata": {k: v for k, v in self.metadata.items() if k != topics.METADATA_NAME},
            "parameters": self.parameters,
            "damage": None if self.damage is None else {
                "lost_bytes": self.damage.lost_bytes,
                "time_span": None if self.damage.time_span is None else list(self.damage.time_span),
                "reason": self.damage.reason,
            },
            "files": self.files,
            "units": self.units.as_dict(),
        }


def summarize_log(path: str | os.PathLike[str], units: str | None = None) -> LogSummary:
    """Reads only the summary section (no messages are decoded); a log without a usable
    summary (or a truncated one) is scanned record by record. ``units``: the axis kind, over
    the log's ``axis_units`` metadata (servo_cli.common.units)."""
    with LogReader(path) as reader:
        start, end = reader.start_time, reader.end_time
        duration = (end - start) * 1e-9
        items = [
            TopicSummary(ch.topic, ch.schema_name, ch.message_encoding, ch.message_count) for ch in reader.channels
        ]
        counts = [t.messages for t in items if t.messages]
        rate = (max(counts) - 1) / duration if counts and duration > 0 else None
        meta = reader.metadata
        chunks = reader.chunk_count
        damage, files = reader.damage, list(reader.files)
    params: dict = {}
    own = meta.get(topics.METADATA_NAME, {})
    try:
        axis = units_of_metadata(own, units)
    except ServoCliError as exc:
        raise ServoCliError(f"{path}: {exc}") from None
    if "parameters" in own:
        try:
            params = json.loads(own["parameters"])
        except ValueError:
            params = None
        if not isinstance(params, dict):  # not a JSON object: shown raw, like the other keys
            params = {}
        else:
            own = {k: v for k, v in own.items() if k != "parameters"}
    for key, value in own.items():
        params.setdefault(f"log.{key}", value)
    return LogSummary(os.fspath(path), duration, rate, start, end, chunks, items, meta, params, damage, files, axis)
