"""What ``servo-cli simulate`` writes: the closed loop's signals as MCAP topics (docs/log-format.md)."""
from __future__ import annotations

import json
import math
import os
from typing import Any, Callable

import numpy as np

from servo_cli.common.errors import ServoCliError
from servo_cli.common.units import METADATA_KEY
from servo_cli.log import LogReader, LogWriter, topics
from servo_cli.log.errors import one_line
from servo_cli.sim.scenario import Scenario

#: Version of the log layout (topics, schemas, metadata keys): 2 added ``/truth/force``
#: ``position_force``, ``/control`` ``position_feedforward`` and the ``axis_units`` key.
FORMAT_VERSION = "2"
#: Fields a version-1 log lacks: read as zeros from such a log.
_ADDED_FIELDS = {"position_force", "position_feedforward"}

# topic -> {field: signal name in a ClosedLoop.run() block}
_SIGNALS: dict[str, dict[str, str]] = {
    topics.DRIVE_TOPIC: {"encoder_counts": "encoder_counts", "position": "measured_position", "voltage": "voltage"},
    topics.TRUTH_STATE_TOPIC: {"position": "position", "velocity": "velocity"},
    topics.TRUTH_FORCE_TOPIC: {"total": "force", "friction": "friction", "ripple": "ripple", "load": "load",
                               "position_force": "position_force"},
    topics.REFERENCE_TOPIC: {
        "position": "reference_position",
        "velocity": "reference_velocity",
        "acceleration": "reference_acceleration",
    },
    **{topics.estimate_topic(name): {"force": name} for name in topics.ESTIMATORS},
    topics.CONTROL_TOPIC: {
        "tracking_error": "tracking_error",
        "sliding_variable": "sliding_variable",
        "feedback": "feedback",
        "compensation": "compensation",
        "damping": "damping",
        "feedforward": "feedforward",
        "command": "command",
        "voltage": "voltage",
        "position_feedforward": "position_feedforward",
    },
}


def _json_value(v: Any) -> Any:
    if isinstance(v, float) and not math.isfinite(v):
        return repr(v)  # 'inf', '-inf', 'nan': JSON has no such numbers
    return v


def parameters_json(scenario: Scenario) -> str:
    """The scenario as canonical JSON (sorted keys; non-finite floats as strings)."""
    return json.dumps({k: _json_value(v) for k, v in scenario.as_dict().items()}, sort_keys=True)


def scenario_from_json(text: str) -> Scenario:
    """Inverse of :func:`parameters_json`."""
    data = json.loads(text)
    name = data.pop("name", "custom")
    return Scenario.from_mapping(data, Scenario(name=name))


def log_metadata(scenario: Scenario) -> dict[str, str]:
    """The ``servo_uio`` metadata record of a simulation log."""
    return {
        "format_version": FORMAT_VERSION,
        "source": "simulate",
        "scenario": scenario.name,
        METADATA_KEY: scenario.units,
        "parameters": parameters_json(scenario),
        "sample_time": repr(float(scenario.dt)),
        "position_topic": f"{topics.DRIVE_TOPIC}:position",
        "voltage_topic": f"{topics.DRIVE_TOPIC}:voltage",
        "voltage_convention": "applied from this sample's time on (zero-order hold)",
        "truth_topic": f"{topics.TRUTH_FORCE_TOPIC}:total",
        "a": repr(float(scenario.a)),
        "b": repr(float(scenario.b)),
        "k": repr(float(scenario.k)),
        "p": repr(float(scenario.p)),
        "L": repr(float(scenario.L)),
        "sigma": repr(float(scenario.sigma)),
        "smo_k": repr(float(scenario.smo_k)),
        "voltage_gain": "1.0",
        "position_scale": "1.0",
    }


def sample_times_ns(index: np.ndarray, dt: float) -> np.ndarray:
    """``round(n dt 1e9)`` as int64 nanoseconds."""
    return np.rint(index.astype(np.float64) * (dt * 1e9)).astype(np.int64)


#: What a log holds: every topic, or only what a drive records (``/drive``).
LOG_TOPICS = {"all": tuple(topics.TOPIC_SCHEMAS), "drive": (topics.DRIVE_TOPIC,)}

#: Topics sharing chunks in a simulation log; every other topic has chunks of its own. The four
#: estimates are read together (plots, comparisons); ``/drive`` is alone (replay, identify),
#: and so is ``/truth/force`` (what a replay scores against).
CHUNK_GROUPS = (tuple(topics.estimate_topic(name) for name in topics.ESTIMATORS),)


class SimulationLog:
    """Streams closed-loop blocks into an MCAP log (atomic: nothing appears until ``close``).

    ``log_topics="drive"`` writes only ``/drive`` (position, counts, voltage): a drive's own
    recording, a sixth of the size, with no truth to score a replay against. The topics are
    chunked by :data:`CHUNK_GROUPS`: reading ``/drive`` decompresses only ``/drive``'s chunks.
    """

    def __init__(self, path: str | os.PathLike[str], scenario: Scenario, library: str | None = None,
                 log_topics: str = "all", extra_metadata: dict[str, str] | None = None) -> None:
        if log_topics not in LOG_TOPICS:
            raise ValueError(f"invalid parameter 'log_topics': must be one of {', '.join(LOG_TOPICS)}")
        self.scenario = scenario
        self._writer = LogWriter(path, library=library, chunk_groups=CHUNK_GROUPS)
        wanted = LOG_TOPICS[log_topics]
        self._ids = {topic: self._writer.add_channel(topic, topics.TOPIC_SCHEMAS[topic]) for topic in wanted}
        meta = log_metadata(scenario)
        if topics.TRUTH_FORCE_TOPIC not in wanted:
            del meta["truth_topic"]
        meta["log_topics"] = log_topics
        meta.update(extra_metadata or {})  # e.g. "model": simulate --model FILE's tables (JSON)
        self._writer.add_metadata(topics.METADATA_NAME, meta)

    def write_block(self, block: dict[str, np.ndarray]) -> None:
        times = sample_times_ns(block["index"], self.scenario.dt)
        data = {
            cid: {fieldname: block[signal] for fieldname, signal in _SIGNALS[topic].items()}
            for topic, cid in self._ids.items()
        }
        self._writer.write(times, data)

    def close(self) -> None:
        self._writer.close()

    def abort(self) -> None:
        self._writer.abort()

    def __enter__(self) -> "SimulationLog":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def check_simulation_log(reader: LogReader, name: str) -> tuple[Scenario | None, list[str]]:
    """The scenario of an open log's ``servo_uio`` metadata (None without one) and the topics
    of a simulation log it has; raises naming the file when the metadata's ``parameters`` are
    unreadable or a simulation topic lacks its fields (without reading any message)."""
    meta = reader.metadata.get(topics.METADATA_NAME, {})
    scenario = None
    if "parameters" in meta:
        try:
            scenario = scenario_from_json(meta["parameters"])
        except (ValueError, TypeError, AttributeError) as exc:
            raise ServoCliError(one_line(
                f"{name}: metadata {topics.METADATA_NAME!r} has unreadable 'parameters': {exc}"
            )) from None
    wanted = [t for t in _SIGNALS if t in reader.topics]
    for topic in wanted:
        schema = reader.channel(topic).fixed_schema
        lacking = [f for f in _SIGNALS[topic] if schema is not None and f not in schema.field_names
                   and f not in _ADDED_FIELDS]
        if lacking:
            raise ServoCliError(f"{name}: topic {topic!r} has schema {schema.name!r}, without the field(s) "
                                f"{', '.join(lacking)} of a simulation log")
    return scenario, wanted


def read_simulation_log(path: str | os.PathLike[str]) -> tuple[Scenario | None, dict[str, np.ndarray]]:
    """Reads a whole simulation log back into the signal names of :class:`SimulationResult`.

    Only the topics of a simulation log that the file has are read (a log without them gives
    no signals). Raises :class:`~servo_cli.common.errors.ServoCliError` naming the file when its
    ``servo_uio`` metadata has unreadable ``parameters`` or its topics differ in length.
    """
    name = os.fspath(path)
    with LogReader(path) as reader:
        scenario, wanted = check_simulation_log(reader, name)
        present = {t: [f for f in _SIGNALS[t] if reader.channel(t).fixed_schema is None
                       or f in reader.channel(t).fixed_schema.field_names] for t in wanted}
        data = reader.read_all(wanted, present)
    counts = {topic: len(data[topic]["log_time"]) for topic in wanted}
    if len(set(counts.values())) > 1:
        listed = ", ".join(f"{t} {n}" for t, n in counts.items())
        raise ServoCliError(f"{name}: the topics have different message counts ({listed}); "
                            "a simulation log has one message per topic per sample")
    signals: dict[str, np.ndarray] = {}
    for topic in wanted:
        for fieldname, signal in _SIGNALS[topic].items():
            if fieldname in data[topic]:
                signals.setdefault(signal, data[topic][fieldname])
            else:  # a version-1 log: no position force, no feed-forward
                signals.setdefault(signal, np.zeros(len(data[topic]["log_time"])))
        signals.setdefault("log_time", data[topic]["log_time"])
    if "log_time" in signals:
        t = signals["log_time"]
        signals["time"] = (t - (t[0] if len(t) else 0)) * 1e-9
    return scenario, signals


def simulate_to_log(
    scenario: Scenario,
    path: str | os.PathLike[str] | None,
    *,
    on_progress: Callable[[int], None] | None = None,
    library: str | None = None,
    log_topics: str = "all",
    keep: bool = True,
    t_min: float = 0.1,
    extra_metadata: dict[str, str] | None = None,
):
    """Runs ``scenario`` in C++ and streams every block to an MCAP log at ``path`` (if given).

    Returns the :class:`~servo_cli.sim.simulation.SimulationResult` (all signals kept, for metrics
    and plots, unless ``keep=False``: then the metrics are accumulated block by block and
    memory stays flat for long runs). The log is written atomically: a failure leaves no
    partial file.
    """
    from servo_cli.sim.simulation import simulate

    from servo_cli.sim.metrics import StreamingMetrics

    scenario.validate()
    log = SimulationLog(path, scenario, library, log_topics, extra_metadata) if path is not None else None
    done = 0
    streaming = StreamingMetrics(("uio", "eso", "ndo", "smo"), t_min)

    def on_block(block: dict[str, np.ndarray]) -> None:
        nonlocal done
        if log is not None:
            log.write_block(block)
        streaming.add(block)
        done += len(block["index"])
        if on_progress is not None:
            on_progress(done)

    try:
        result = simulate(scenario, on_block=on_block, keep=keep)
    except BaseException:
        if log is not None:
            log.abort()
        raise
    if log is not None:
        log.close()
    result.streamed_metrics = streaming.result()
    return result
