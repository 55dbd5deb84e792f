"""Shared helpers of the MCAP log tests: schemas, column data, writing a small log.

(A module of its own, not conftest.py, so that ``from logdata import ...`` cannot pick up
another directory's conftest.)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from servo_cli.log import LogWriter, MessageSchema, topics

#: Every primitive type, in an order that forces CDR padding before most fields.
ALL_TYPES = MessageSchema(
    "servo_uio_test/msg/AllTypes",
    [
        ("flag", "bool"),
        ("f64", "float64"),
        ("u8", "uint8"),
        ("i16", "int16"),
        ("f32", "float32"),
        ("i8", "int8"),
        ("u64", "uint64"),
        ("u16", "uint16"),
        ("i32", "int32"),
        ("octet", "byte"),
        ("u32", "uint32"),
        ("letter", "char"),
        ("i64", "int64"),
        ("tail", "uint8"),
    ],
)

METADATA = {
    "format_version": "1",
    "parameters": '{"a": -123.0, "b": 0.69}',
    "sample_time": "0.0001",
}


def columns(schema: MessageSchema, n: int, seed: int) -> dict[str, np.ndarray]:
    """Random values covering each field type's range."""
    rng = np.random.default_rng(seed)
    out: dict[str, np.ndarray] = {}
    for name, typ in schema.fields:
        dt = schema.dtype.fields[name][0]
        if typ == "bool":
            out[name] = rng.random(n) < 0.5
        elif typ in ("byte", "char"):  # 0..127: decoders disagree on their signedness
            out[name] = rng.integers(0, 127, n, dtype=np.uint8, endpoint=True)
        elif dt.kind in "iu":
            info = np.iinfo(dt)
            out[name] = rng.integers(info.min, info.max, n, dtype=dt, endpoint=True)
        elif typ == "float32":
            out[name] = rng.standard_normal(n).astype(np.float32)
        else:
            out[name] = rng.standard_normal(n) * 10.0 ** rng.integers(-5, 5, n)
    return out


@dataclass
class WrittenLog:
    path: Path
    times: np.ndarray
    data: dict[str, dict[str, np.ndarray]]
    schemas: dict[str, MessageSchema]


SMALL_TOPICS = {
    topics.DRIVE_TOPIC: topics.DRIVE_SAMPLE,
    topics.TRUTH_STATE_TOPIC: topics.PLANT_STATE,
    topics.estimate_topic("uio"): topics.FORCE_ESTIMATE,
    "/test/all_types": ALL_TYPES,
}


def write_log(path: Path, n: int, *, blocks: int = 3, **writer_options) -> WrittenLog:
    """A log of the SMALL_TOPICS channels, ``n`` samples at 10 kHz, written in ``blocks`` calls."""
    times = np.round(np.arange(n) * 1e-4 * 1e9).astype(np.int64)
    data = {
        topic: columns(schema, n, seed) for seed, (topic, schema) in enumerate(SMALL_TOPICS.items())
    }
    with LogWriter(path, library="servo-uio test", **writer_options) as log:
        ids = {topic: log.add_channel(topic, schema) for topic, schema in SMALL_TOPICS.items()}
        log.add_metadata(topics.METADATA_NAME, METADATA)
        edges = np.linspace(0, n, blocks + 1).astype(int)
        for a, b in zip(edges[:-1], edges[1:]):
            log.write(
                times[a:b],
                {ids[t]: {f: c[a:b] for f, c in cols.items()} for t, cols in data.items()},
            )
    return WrittenLog(path, times, data, dict(SMALL_TOPICS))
