"""What a replay reads: the position/voltage/truth signals (``TOPIC:FIELD``), their scales,
and the parameters, from the options, else the log's ``servo_uio`` metadata."""
from __future__ import annotations

import math
from dataclasses import dataclass

from servo_cli.common.errors import ServoCliError
from servo_cli.log import LogReader, topics
from servo_cli.log.topics import split_topic_field
from servo_cli.replay.field_path import FieldPathError, parse_field_path

PARAMETER_KEYS = ("a", "b", "k", "p", "L", "sigma", "smo_k")


@dataclass(frozen=True)
class SignalRef:
    """``TOPIC:FIELD`` with a field path, e.g. ``/joint_states:position[0]``."""

    topic: str
    path: str

    @classmethod
    def parse(cls, text: str, option: str) -> "SignalRef":
        try:
            topic, path = split_topic_field(text)
        except ValueError:
            raise ServoCliError(f"{option}: expected TOPIC:FIELD (e.g. /drive:position), got {text!r}") from None
        try:
            parse_field_path(path)
        except FieldPathError as exc:
            raise ServoCliError(f"{option}: {exc}") from None
        return cls(topic, path)

    def __str__(self) -> str:
        return f"{self.topic}:{self.path}"

#: ``--truth none``: do not score (the log's truth topic is not read).
NO_TRUTH = "none"


def meta_float(meta: dict[str, str], key: str, path: str) -> float | None:
    if key not in meta:
        return None
    try:
        return float(meta[key])
    except ValueError:
        raise ServoCliError(f"{path}: metadata {key}={meta[key]!r} is not a number") from None


def resolve_signals(reader: LogReader, options, meta: dict) -> tuple[SignalRef, SignalRef, SignalRef | None]:
    """The position, voltage and truth references, each checked against the log's topics."""
    path = reader.path
    pos_text = options.position or meta.get("position_topic")
    volt_text = options.voltage or meta.get("voltage_topic")
    if pos_text is None or volt_text is None:
        missing = "--position" if pos_text is None else "--voltage"
        raise ServoCliError(
            f"{path}: not a servo-uio log (no {topics.METADATA_NAME} metadata naming its topics): "
            f"give {missing} TOPIC:FIELD (topics: {', '.join(reader.topics) or 'none'})"
        )
    position = SignalRef.parse(pos_text, "--position")
    voltage = SignalRef.parse(volt_text, "--voltage")
    truth_text = options.truth or (meta.get("truth_topic") if meta and not options.position else None)
    if truth_text == NO_TRUTH:  # --truth none: not scored, the truth topic is not read
        truth_text = None
    truth = SignalRef.parse(truth_text, "--truth") if truth_text else None
    refs = ((position, "--position"), (voltage, "--voltage")) + (((truth, "--truth"),) if truth else ())
    for ref, opt in refs:
        if ref.topic not in reader.topics:
            raise ServoCliError(f"{path}: {opt}: no topic {ref.topic!r} in the log (topics: {', '.join(reader.topics)})")
    for ref in (position, voltage):
        check_has_messages(reader, ref.topic)
    return position, voltage, truth


def check_has_messages(reader: LogReader, topic: str) -> None:
    """Raises when the log's summary counts no message on ``topic`` (a log without counts is
    checked as it is read: ``replay.pipeline``)."""
    if reader.channel(topic).message_count == 0:
        raise ServoCliError(f"{reader.path}: topic {topic} has no messages")


def resolve_scales(options, meta: dict, path: str) -> tuple[float, float]:
    """The position scale and the voltage gain (finite and non-zero)."""
    scale = options.position_scale if options.position_scale is not None else (meta_float(meta, "position_scale", path) or 1.0)
    gain = options.voltage_gain if options.voltage_gain is not None else (meta_float(meta, "voltage_gain", path) or 1.0)
    for name, value in (("--position-scale", scale), ("--voltage-gain", gain)):
        if not (math.isfinite(value) and value != 0):
            raise ServoCliError(f"invalid {name} {value!r}: must be finite and non-zero")
    return scale, gain


def resolve_parameters(options, meta: dict, path: str) -> dict[str, float | None]:
    """Each parameter from the options, else the model file's ``[estimators]`` table
    (``options.model``, when given), else the log's metadata, else None."""
    from_model = (options.model or {}).get("estimators", {}) if getattr(options, "model", None) else {}
    params: dict[str, float | None] = {}
    for key in PARAMETER_KEYS:
        given = getattr(options.parameters, key)
        if given is None:
            given = from_model.get(key)
        params[key] = given if given is not None else meta_float(meta, key, path)
    return params


def paths_by_topic(position, voltage, truth) -> dict[str, list[str]]:
    """Topic -> the field paths read on it (each once)."""
    paths: dict[str, list[str]] = {}
    for ref in (position, voltage) + ((truth,) if truth else ()):
        wanted = paths.setdefault(ref.topic, [])
        if ref.path not in wanted:
            wanted.append(ref.path)
    return paths
