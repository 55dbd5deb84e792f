"""Replay estimates as a Parquet file (``-o est.parquet``), for pandas, DuckDB, Spark.

Columns: ``time`` (s since the first sample, float64), ``log_time_ns`` (int64, the sample's
log time), one float64 column per estimator (``uio``, ``eso``, ``ndo``, ``smo``: its estimate
of F), with ``--online-identify`` the online identifier's ``online_<field>`` (float64,
``online_excited`` bool) and, when the log has the true F, ``truth`` and ``<estimator>_error`` = F - F_hat (the
error whose rms and max the replay summary reports). The replay's ``servo_uio`` metadata
(source, parameters, topics, ``axis_units``) is stored as JSON under the schema's ``servo_uio``
key, and each column's unit in its field metadata (key ``unit``: ``s``, ``ns``, and ``N`` or
``N m`` for the estimates, the truth and the errors, by the axis units: servo_cli.common.units).

The blocks are written as they stream, in row groups of at least :data:`ROW_GROUP` rows (zstd
compressed), so memory stays flat whatever the log's length; the file is a temporary one next
to the target, renamed when complete (a remote target is staged by
:func:`servo_cli.replay.output.open_output`).
"""
from __future__ import annotations

import json
from typing import Sequence

import numpy as np

from servo_cli.common.errors import named_os_error
from servo_cli.common.outputs import TempOutput
from servo_cli.common.units import units_of_metadata

#: Rows per row group (at least; a block is never split).
ROW_GROUP = 1 << 17
METADATA_KEY = b"servo_uio"
#: The key of each column's unit in its field metadata.
UNIT_KEY = b"unit"


class ParquetEstimates:
    """Streams replay blocks into a Parquet file (atomically)."""

    def __init__(self, path: str, estimators: Sequence[str], metadata: dict[str, str],
                 online: Sequence[str] | None = None) -> None:
        import pyarrow  # noqa: F401  (a dependency; imported here so that other outputs do not pay for it)

        self.path = path
        self.estimators = tuple(estimators)
        self.online = tuple(online or ())  # the online identifier's fields: online_<field> columns
        self._metadata = {METADATA_KEY: json.dumps(metadata, sort_keys=True).encode()}
        self.units = units_of_metadata(metadata)
        self._out = TempOutput(path)
        self._fh = self._out.file
        self._writer = None
        self._pending: list[dict[str, np.ndarray]] = []
        self._rows = 0

    def _schema(self, truth: bool):
        import pyarrow as pa

        force = {UNIT_KEY: self.units.force.encode()}
        fields = [pa.field("time", pa.float64(), metadata={UNIT_KEY: b"s"}),
                  pa.field("log_time_ns", pa.int64(), metadata={UNIT_KEY: b"ns"})]
        fields += [pa.field(n, pa.float64(), metadata=force) for n in self.estimators]
        if truth:
            fields += [pa.field("truth", pa.float64(), metadata=force)]
            fields += [pa.field(f"{n}_error", pa.float64(), metadata=force) for n in self.estimators]
        fields += [pa.field(f"online_{f}", pa.bool_() if f == "excited" else pa.float64()) for f in self.online]
        return pa.schema(fields, metadata=self._metadata)

    def __call__(self, block: dict) -> None:
        cols = {"time": np.asarray(block["time"], dtype=np.float64),
                "log_time_ns": np.asarray(block["log_time"], dtype=np.int64)}
        for name in self.estimators:
            cols[name] = np.asarray(block[name], dtype=np.float64)
        if "truth" in block:
            truth = np.asarray(block["truth"], dtype=np.float64)
            cols["truth"] = truth
            for name in self.estimators:
                cols[f"{name}_error"] = truth - cols[name]
        for f in self.online:
            cols[f"online_{f}"] = np.asarray(block["online_identification"][f])
        if self._writer is None:
            import pyarrow.parquet as pq

            self._writer = pq.ParquetWriter(self._fh, self._schema("truth" in cols), compression="zstd")
        self._pending.append(cols)
        self._rows += len(cols["time"])
        if self._rows >= ROW_GROUP:
            self._flush()

    def _flush(self) -> None:
        if not self._pending:
            return
        import pyarrow as pa

        schema = self._writer.schema
        arrays = [pa.array(np.concatenate([p[f.name] for p in self._pending]), type=f.type) for f in schema]
        try:
            self._writer.write_table(pa.Table.from_arrays(arrays, schema=schema))
        except OSError as exc:  # e.g. ENOSPC: name the output
            raise named_os_error(exc, self.path) from None
        self._pending.clear()
        self._rows = 0

    def close(self) -> None:
        if self._writer is None:  # no sample: an empty table with the columns
            import pyarrow.parquet as pq

            self._writer = pq.ParquetWriter(self._fh, self._schema(False), compression="zstd")
        self._flush()
        try:
            self._writer.close()
        except OSError as exc:
            raise named_os_error(exc, self.path) from None
        self._out.commit()

    def abort(self) -> None:
        self._out.discard()
