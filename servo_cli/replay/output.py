"""Where ``servo-cli replay`` writes its estimates: an MCAP log or a CSV file, by extension.

- ``.mcap``: this project's conventions (cdr/ros2msg, zstd chunks, deterministic, atomic):
  ``/replay/input`` (``servo_uio/msg/EstimatorInput``: the position and the voltage the
  estimators were fed, SI) and one ``/estimate/<name>`` topic per estimator
  (``servo_uio/msg/ForceEstimate``), log_time = the input sample's log_time, and a
  ``servo_uio`` metadata record (source, parameters, topics) so the output replays too;
  with a truth, ``/replay/truth`` (the true F at each sample, for ``servo-cli plot``); with
  ``--smooth``, the zero-lag estimates on ``/estimate/<name>_smooth``; with ``--online-identify``,
  ``/online_identification`` (the identifier's estimates, standard errors and ``excited`` at each
  sample: :func:`servo_cli.log.topics.online_identification_schema`).
- ``.csv``: columns ``time`` (s since the first sample), ``log_time_ns``, then one column per
  estimator (``uio``, ``eso``, ``ndo``, ``smo``) holding its estimate of F (with ``--smooth``
  also ``<name>_smooth``, the zero-lag estimate; with ``--online-identify`` the identifier's fields
  as ``online_<field>``, ``online_excited`` 0 or 1); numbers printed
  with 17 significant digits (round-trip exact), written to a temporary file and renamed.
- ``.parquet``: the same columns (``online_excited`` a bool), plus the true F and each
  estimator's error when the log has it, in row groups as the blocks stream (:mod:`.parquet_output`).

Any of them may be a URL (``s3://bucket/est/run.parquet``): written locally, uploaded when
complete (:class:`servo_cli.common.storage.Staging`).
"""
from __future__ import annotations

import json
import os
from typing import Sequence

import numpy as np

from servo_cli.common.errors import ServoCliError, named_os_error
from servo_cli.common.model_file import model_json
from servo_cli.common.redact import base_name, redact_text
from servo_cli.common.storage import Staging
from servo_cli.common.units import METADATA_KEY as UNITS_KEY
from servo_cli.log import LogWriter, MessageSchema, topics
from servo_cli.common.outputs import TempOutput
from servo_cli.replay.parquet_output import ParquetEstimates

ESTIMATOR_INPUT = MessageSchema("servo_uio/msg/EstimatorInput", [("position", "float64"), ("voltage", "float64")])
INPUT_TOPIC = "/replay/input"
#: The true F of the replayed log, when it had one (``servo_uio/msg/ForceEstimate``).
TRUTH_TOPIC = "/replay/truth"
OUTPUT_KINDS = (".mcap", ".csv", ".parquet")
#: The key of the online identifier's traces in a block (servo_cli.replay.online.BLOCK_KEY).
ONLINE_KEY = "online_identification"


def estimate_topic(name: str) -> str:
    """The topic of an estimate: ``/estimate/uio``, and for ``replay --smooth`` its zero-lag
    estimate ``uio_smooth`` on ``/estimate/uio_smooth``."""
    if name.endswith("_smooth"):
        return topics.estimate_topic(name[: -len("_smooth")]) + "_smooth"
    return topics.estimate_topic(name)


def output_kind(path: str) -> str:
    ext = os.path.splitext(path)[1].lower()
    if ext not in OUTPUT_KINDS:
        raise ServoCliError(f"{path}: unknown output type {ext or '(none)'!r}: use .mcap, .csv or .parquet")
    return ext


class McapEstimates:
    """Streams replay blocks into an MCAP log."""

    def __init__(self, path: str, estimators: Sequence[str], metadata: dict[str, str], truth: bool = False,
                 online: Sequence[str] | None = None) -> None:
        self._writer = LogWriter(path)
        self._input = self._writer.add_channel(INPUT_TOPIC, ESTIMATOR_INPUT)
        self._est = {name: self._writer.add_channel(estimate_topic(name), topics.FORCE_ESTIMATE) for name in estimators}
        self._truth = self._writer.add_channel(TRUTH_TOPIC, topics.FORCE_ESTIMATE) if truth else None
        self._online = None if online is None else self._writer.add_channel(
            topics.ONLINE_IDENTIFICATION_TOPIC, topics.online_identification_schema(tuple(online)))
        self._writer.add_metadata(topics.METADATA_NAME, metadata)

    def __call__(self, block: dict) -> None:
        data = {self._input: {"position": block["position"], "voltage": block["voltage"]}}
        for name, cid in self._est.items():
            data[cid] = {"force": block[name]}
        if self._truth is not None:
            data[self._truth] = {"force": block["truth"]}
        if self._online is not None:
            data[self._online] = block[ONLINE_KEY]
        self._writer.write(block["log_time"], data)

    def close(self) -> None:
        self._writer.close()

    def abort(self) -> None:
        self._writer.abort()


class CsvEstimates:
    """Streams replay blocks into a CSV file (atomically)."""

    def __init__(self, path: str, estimators: Sequence[str], online: Sequence[str] | None = None) -> None:
        self.path = path
        self.estimators = tuple(estimators)
        self.online = tuple(online or ())
        self._out = TempOutput(path, "w", newline="\n", encoding="ascii")
        self._fh = self._out.file
        self._fmt = ",".join(["%.17g", "%d"] + ["%.17g"] * len(self.estimators)
                             + ["%d" if f == "excited" else "%.17g" for f in self.online])
        head = ("time", "log_time_ns") + self.estimators + tuple(f"online_{f}" for f in self.online)
        self._write(lambda: self._fh.write(",".join(head) + "\n"))

    def _write(self, write) -> None:
        try:
            write()
        except OSError as exc:  # e.g. ENOSPC: name the output
            raise named_os_error(exc, self.path) from None

    def __call__(self, block: dict) -> None:
        n = len(block["time"])
        m = len(self.estimators)
        table = np.empty((n, 2 + m + len(self.online)), dtype=object)
        table[:, 0] = block["time"]
        table[:, 1] = block["log_time"]
        for i, name in enumerate(self.estimators):
            table[:, 2 + i] = block[name]
        for i, name in enumerate(self.online):
            col = block[ONLINE_KEY][name]
            table[:, 2 + m + i] = col.astype(np.int64) if name == "excited" else col
        self._write(lambda: np.savetxt(self._fh, table, fmt=self._fmt))

    def close(self) -> None:
        self._out.commit()

    def abort(self) -> None:
        self._out.discard()


class _Staged:
    """A writer on a local file, uploaded to the remote target when it closes (not if aborted)."""

    def __init__(self, staging: Staging, writer) -> None:
        self._staging = staging
        self._writer = writer

    def __call__(self, block: dict) -> None:
        self._writer(block)

    def close(self) -> None:
        try:
            self._writer.close()
        except BaseException:
            self._staging.discard()
            raise
        self._staging.commit()

    def abort(self) -> None:
        try:
            self._writer.abort()
        finally:
            self._staging.discard()


def open_output(path: str, estimators: Sequence[str], metadata: dict[str, str], truth: bool = False,
                online: Sequence[str] | None = None):
    """The writer for ``path`` by its extension (``.mcap``, ``.csv`` or ``.parquet``); a URL
    is written to a local file and uploaded when the writer closes. ``truth``: the blocks carry
    the true F (written to the MCAP output's ``/replay/truth``); ``online``: the fields of the
    online identifier's traces the blocks carry under ONLINE_KEY (``/online_identification``,
    or ``online_<field>`` columns)."""
    kind = output_kind(path)
    staging = Staging(path)
    local = staging.local
    try:
        if kind == ".csv":
            writer = CsvEstimates(local, estimators, online)
        elif kind == ".parquet":
            writer = ParquetEstimates(local, estimators, metadata, online)
        else:
            writer = McapEstimates(local, estimators, metadata, truth, online)
    except BaseException:
        staging.discard()
        raise
    return _Staged(staging, writer) if staging.remote else writer


def replay_metadata(source: str, options_summary: dict) -> dict[str, str]:
    """The ``servo_uio`` metadata of a replay output (all values strings)."""
    params = options_summary.get("parameters", {})
    meta = {
        "format_version": "1",
        "source": "replay",
        "source_file": base_name(source),
        "position_topic": f"{INPUT_TOPIC}:position",
        "voltage_topic": f"{INPUT_TOPIC}:voltage",
        "position_scale": "1.0",
        "voltage_gain": "1.0",
        "uio_form": options_summary.get("uio_form", ""),
        "estimators": ",".join(options_summary.get("estimators", ())),
        "replay": json.dumps(options_summary, sort_keys=True),
        UNITS_KEY: options_summary.get("axis_units", "linear"),
    }
    if options_summary.get("compensated_model"):  # --compensate-model: the estimates are the residual
        meta["compensated_model"] = "true"
        meta["model_file"] = base_name(str(options_summary.get("model_file") or ""))
        meta["estimates_are"] = "the residual F - F_model: the force the model does not explain"
    if options_summary.get("model") is not None:  # replay --model FILE: the model file's tables
        meta["model"] = model_json(options_summary["model"])
    if "dt" in options_summary:
        meta["sample_time"] = repr(float(options_summary["dt"]))
    for key in ("a", "b", "k", "p", "L", "sigma", "smo_k"):
        if params.get(key) is not None:
            meta[key] = repr(float(params[key]))
    return {key: redact_text(value) for key, value in meta.items()}  # a URL in a model file's text too
