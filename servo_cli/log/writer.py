"""Bulk MCAP writer: blocks of samples in, chunked, indexed, deterministic MCAP out.

Messages are never Python objects: :meth:`LogWriter.write` copies whole columns into a numpy
structured array whose row is one sample, i.e. the complete Message record of every channel
(``opcode, length, channel_id, sequence, log_time, publish_time, CDR header, body``) laid end
to end. A chunk is a slice of such rows; its MessageIndex records are computed from the row
layout with numpy.

File layout (https://mcap.dev/spec)::

    Magic Header [Schema Channel Metadata]* (Chunk MessageIndex*)* ... DataEnd
    Schema* Channel* ChunkIndex* MetadataIndex* Statistics SummaryOffset* Footer Magic

Schema and Channel records are written to the data section (outside chunks) when a channel is
added, so before any chunk that uses them, and again in the summary.

Chunk groups: each group of channels (by default each channel alone) has its own row layout,
chunk buffer and chunks, so a reader that wants one group decompresses only that group's
chunks. A :meth:`LogWriter.write` call naming channels of several groups splits its columns
by group; each group's chunk is handed to compression when it is full (all at ``close``). The
chunks of different groups overlap in time (readers merge them by log time: every MCAP reader
does, from the ChunkIndex time ranges); within a group the chunks are in time order.
"""

from __future__ import annotations

import os
import struct
import weakref
import zlib
from collections import deque
from collections.abc import Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from servo_cli.log.compression import COMPRESSIONS, make_compressor
from servo_cli.log.records import (
    MAGIC,
    RECORD_PREFIX,
    ChannelRecord,
    ChunkHeader,
    ChunkIndexRecord,
    FooterRecord,
    HeaderRecord,
    MetadataIndexRecord,
    MetadataRecord,
    Opcode,
    SchemaRecord,
    StatisticsRecord,
    SummaryOffsetRecord,
    encode_data_end,
    message_index_prefix,
)
from servo_cli.common.errors import named_os_error
from servo_cli.common import publish, storage
from servo_cli.common.tempfiles import create_temp
from servo_cli.log.schema import CDR_ENCAPSULATION_LE, MESSAGE_ENCODING, MessageSchema

__all__ = ["DEFAULT_CHUNK_SIZE", "LogWriter"]

#: Default target of uncompressed bytes per chunk.
DEFAULT_CHUNK_SIZE = 2 * 1024 * 1024
_MAX_TIME = np.iinfo(np.int64).max


def _default_library() -> str:
    try:
        from importlib.metadata import PackageNotFoundError, version

        return f"servo-uio {version('servo-uio')}"
    except (ImportError, PackageNotFoundError):
        return "servo-uio (unversioned)"


@dataclass
class _Channel:
    id: int
    topic: str
    schema: MessageSchema
    schema_id: int
    metadata: dict[str, str]
    group: object = None  # key of its chunk group
    message_count: int = 0


@dataclass
class _Group:
    """One chunk group's current row layout and chunk buffer."""

    layout: _RowLayout | None = None
    buffer: _ChunkBuffer | None = None


class _RowLayout:
    """The row dtype of a chunk holding one message of each of ``channels`` per row."""

    def __init__(self, channels: list[_Channel], target_bytes: int) -> None:
        self.channels = channels
        self.channel_ids = tuple(ch.id for ch in channels)
        names: list[str] = []
        formats: list[object] = []
        offsets: list[int] = []
        self.bases: list[int] = []  # offset of each channel's Message record in the row
        pos = 0
        for k, ch in enumerate(channels):
            self.bases.append(pos)
            head = (
                ("op", "u1", 0),
                ("len", "<u8", 1),
                ("ch", "<u2", 9),
                ("seq", "<u4", 11),
                ("lt", "<i8", 15),
                ("pt", "<i8", 23),
                ("enc", "V4", 31),
            )
            for name, fmt, off in head:
                names.append(f"{k}.{name}")
                formats.append(fmt)
                offsets.append(pos + off)
            body = ch.schema.dtype
            for fname in body.names:
                fdt, foff = body.fields[fname][:2]
                names.append(f"{k}/{fname}")
                formats.append(fdt)
                offsets.append(pos + 35 + foff)
            pos += 35 + body.itemsize
        self.row_size = pos
        self.dtype = np.dtype(
            {"names": names, "formats": formats, "offsets": offsets, "itemsize": pos}
        )
        self.rows = max(1, target_bytes // pos)
        self.seq_ramp = np.arange(self.rows, dtype=np.uint32)
        self.spare: list[_ChunkBuffer] = []

    def take_buffer(self) -> _ChunkBuffer:
        return self.spare.pop() if self.spare else _ChunkBuffer(self)


class _ChunkBuffer:
    """One chunk's rows being assembled (constant fields filled once, CDR padding zero)."""

    def __init__(self, layout: _RowLayout) -> None:
        self.layout = layout
        self.buf = np.zeros(layout.rows, layout.dtype)
        self.bytes = self.buf.view(np.uint8)
        self.times = np.zeros(layout.rows, np.int64)
        self.fill = 0
        self.views: list[dict[str, np.ndarray]] = []
        for k, ch in enumerate(layout.channels):
            self.buf[f"{k}.op"] = Opcode.MESSAGE
            self.buf[f"{k}.len"] = 22 + 4 + ch.schema.size
            self.buf[f"{k}.ch"] = ch.id
            self.buf[f"{k}.enc"] = np.void(CDR_ENCAPSULATION_LE)
            views = {name: self.buf[f"{k}.{name}"] for name in ("seq", "lt", "pt")}
            views.update({fname: self.buf[f"{k}/{fname}"] for fname in ch.schema.field_names})
            self.views.append(views)


def _compress_job(compress, raw: np.ndarray) -> tuple[bytes, int]:
    """Compression and CRC of a chunk's records (both release the GIL)."""
    return compress(raw), zlib.crc32(raw)


def _check_column(topic: str, fname: str, ftype: np.dtype, value: object, n: int) -> np.ndarray:
    arr = np.asarray(value)
    if arr.shape != (n,):
        raise ValueError(f"{topic}:{fname}: expected shape ({n},), got {arr.shape}")
    src = arr.dtype
    if n == 0:
        return arr
    if ftype.kind == "b":
        ok = src.kind == "b"
    elif ftype.kind in "iu":
        ok = src.kind in "biu"
        if ok and src.kind != "b" and not np.can_cast(src, ftype, "safe"):
            info = np.iinfo(ftype)
            lo, hi = arr.min(), arr.max()
            if lo < info.min or hi > info.max:
                raise ValueError(f"{topic}:{fname}: values [{lo}, {hi}] do not fit {ftype.name}")
    else:
        ok = src.kind in "biuf"
    if not ok:
        raise TypeError(f"{topic}:{fname}: cannot store {src} values in a {ftype} field")
    return arr


class LogWriter:
    """Write a ``ros2``-profile MCAP log in bulk, atomically and deterministically.

    The file is written to a temporary file next to ``path`` and moved over ``path`` only when
    :meth:`close` succeeds; on an exception inside the ``with`` block (or :meth:`abort`) the
    temporary file is removed and any previous file at ``path`` is left untouched. The same
    calls give the same bytes: nothing depends on the clock or the machine.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file.
    library : str, optional
        Header ``library`` naming the writer and its version (default ``"servo-uio <version>"``).
    chunk_size : int, optional
        Target uncompressed bytes per chunk (rounded down to whole samples, at least one).
    compression : {"zstd", "lz4", ""}, optional
        Chunk compression (default ``zstd``).
    compression_level : int, optional
        zstd level (default 1) or lz4 level (default 0).
    profile : str, optional
        Header profile (default ``ros2``).
    workers : int, optional
        Threads compressing chunks while the next ones are assembled (default 2; 0 compresses
        in the calling thread). Chunks are still written in order: the bytes are the same for
        any value.
    chunk_groups : sequence of sequences of str, optional
        Topics that share chunks, e.g. ``[["/estimate/uio", "/estimate/eso"]]``; every topic
        not named is in chunks of its own (the default: each topic alone). A group's chunks
        hold only its topics, so reading a group alone decompresses only its chunks; group the
        topics readers take together (fewer, fuller chunks). Topics may be named before their
        channel is added; a topic in two groups is an error.

    Examples
    --------
    >>> import numpy as np
    >>> from servo_cli.log import LogWriter, topics
    >>> t = np.arange(3, dtype=np.int64) * 100_000
    >>> with LogWriter(path) as log:                                      # doctest: +SKIP
    ...     force = log.add_channel("/estimate/uio", topics.FORCE_ESTIMATE)
    ...     log.add_metadata("servo_uio", {"sample_time": "1e-4"})
    ...     log.write(t, {force: {"force": np.zeros(3)}})
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        library: str | None = None,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        compression: str = "zstd",
        compression_level: int | None = None,
        profile: str = "ros2",
        workers: int = 2,
        chunk_groups: Sequence[Sequence[str]] | None = None,
    ) -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(
                f"unknown chunk compression {compression!r}; expected one of {COMPRESSIONS}"
            )
        if int(chunk_size) < 1:
            raise ValueError(f"chunk_size must be positive, got {chunk_size}")
        self._topic_groups = _topic_groups(chunk_groups)
        self._compress = make_compressor(compression, compression_level)
        self._compression = compression
        self._chunk_size = int(chunk_size)
        self.path = os.fspath(path)
        # a URL (s3://...): written to a local staging file, uploaded when the log closes
        self._staging = storage.Staging(self.path)
        fd, tmp = create_temp(self._staging.local)
        self._tmp_path = tmp
        self._file = os.fdopen(fd, "wb", buffering=1 << 20)
        self._finalizer = weakref.finalize(self, _discard, self._file, tmp)
        self._closed = False
        self._offset = 0
        self._data_crc = 0
        self._schemas: dict[MessageSchema, int] = {}
        self._channels: dict[int, _Channel] = {}
        self._topics: dict[str, int] = {}
        self._metadata_indexes: list[MetadataIndexRecord] = []
        self._chunk_indexes: list[ChunkIndexRecord] = []
        self._start_time: int | None = None
        self._last_time = 0
        self._groups: dict[object, _Group] = {}  # in order of their first channel
        self._pending: deque[tuple[Future, _ChunkBuffer]] = deque()
        self._workers = max(0, int(workers))
        self._executor = (
            ThreadPoolExecutor(self._workers, thread_name_prefix="servo-log-zstd")
            if self._workers
            else None
        )
        try:
            self._emit(MAGIC)
            self._emit(
                HeaderRecord(profile, _default_library() if library is None else library).encode()
            )
        except BaseException:
            self.abort()
            raise

    # ------------------------------------------------------------------ lifecycle

    def __enter__(self) -> LogWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` or :meth:`abort` was called."""
        return self._closed

    def close(self) -> None:
        """Flush the last chunk, write the summary and footer, and move the file into place."""
        if self._closed:
            return
        try:
            for group in self._groups.values():
                self._flush_chunk(group)
            while self._pending:
                self._drain()
            self._finish()
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()
            publish.finish_local(self._tmp_path, self._staging.local)
            self._staging.commit()
        except OSError as err:
            self.abort()
            raise named_os_error(err, self.path) from None
        except BaseException:
            self.abort()
            raise
        finally:
            self._stop_executor()
        self._finalizer.detach()
        self._closed = True

    def abort(self) -> None:
        """Discard everything written: remove the temporary file, keep any previous ``path``."""
        self._closed = True
        self._groups.clear()
        self._pending.clear()
        self._stop_executor()
        self._finalizer()
        self._staging.discard()

    def _stop_executor(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(wait=True)
            self._executor = None

    # ------------------------------------------------------------------ definitions

    def add_channel(
        self, topic: str, schema: MessageSchema, *, metadata: Mapping[str, str] | None = None
    ) -> int:
        """Add a ``cdr`` channel; its Schema and Channel records are written at once.

        Parameters
        ----------
        topic : str
            The channel's topic (unique in the file).
        schema : MessageSchema
            Its fixed-layout message schema; schemas equal by name and fields are written
            once and shared.
        metadata : mapping of str to str, optional
            The Channel record's metadata map (e.g. ROS 2 ``offered_qos_profiles``).

        Returns
        -------
        int
            The channel id (1, 2, ... in order of addition), a key for :meth:`write`.
        """
        self._check_open()
        if not isinstance(topic, str) or not topic:
            raise ValueError(f"topic must be a non-empty string, got {topic!r}")
        if topic in self._topics:
            raise ValueError(f"topic {topic!r} already has channel {self._topics[topic]}")
        if not isinstance(schema, MessageSchema):
            raise TypeError(f"schema must be a MessageSchema, got {type(schema).__name__}")
        meta = _str_map(metadata or {}, f"channel {topic!r} metadata")
        schema_id = self._schemas.get(schema)
        if schema_id is None:
            schema_id = len(self._schemas) + 1
            self._schemas[schema] = schema_id
            self._emit(self._schema_record(schema, schema_id).encode())
        channel_id = len(self._channels) + 1
        if channel_id > 0xFFFF:
            raise ValueError("too many channels (MCAP channel ids are 16-bit)")
        group = self._topic_groups.get(topic, ("alone", channel_id))
        ch = _Channel(channel_id, topic, schema, schema_id, meta, group)
        self._groups.setdefault(group, _Group())
        self._channels[channel_id] = ch
        self._topics[topic] = channel_id
        self._emit(self._channel_record(ch).encode())
        return channel_id

    def add_metadata(self, name: str, metadata: Mapping[str, str]) -> None:
        """Write a Metadata record.

        Parameters
        ----------
        name : str
            The record's name (e.g. ``servo_uio``).
        metadata : mapping of str to str
            Its key/value pairs, all strings.
        """
        self._check_open()
        if not isinstance(name, str):
            raise TypeError(f"metadata name must be a string, got {type(name).__name__}")
        rec = MetadataRecord(name, _str_map(metadata, f"metadata {name!r}")).encode()
        self._metadata_indexes.append(MetadataIndexRecord(self._offset, len(rec), name))
        self._emit(rec)

    def channel_id(self, topic: str) -> int:
        """The id of the channel on ``topic``.

        Parameters
        ----------
        topic : str
            A topic given to :meth:`add_channel`.
        """
        try:
            return self._topics[topic]
        except KeyError:
            raise ValueError(f"no channel on topic {topic!r}") from None

    # ------------------------------------------------------------------ messages

    def write(self, log_time: object, data: Mapping[int | str, Mapping[str, object]]) -> None:
        """Write ``N`` samples: one message on every channel in ``data`` at each ``log_time``.

        Parameters
        ----------
        log_time : array_like of int, shape (N,)
            Sample times in ns, non-negative and non-decreasing (also across calls);
            ``publish_time`` is the same.
        data : mapping
            Channel id (or topic) -> mapping field name -> array of shape ``(N,)``; every
            field of the channel's schema must be given. In each chunk group's chunks the
            messages are interleaved in time: sample 0 of each of the group's channels in id
            order, then sample 1, ...
        """
        self._check_open()
        times = self._checked_times(log_time)
        n = times.shape[0]
        if not data:
            raise ValueError("data names no channel")
        columns: dict[int, dict[str, np.ndarray]] = {}
        for key, fields in data.items():
            cid, cols = self._checked_columns(key, fields, n, given_before=columns)
            columns[cid] = cols
        if n == 0:
            return
        by_group: dict[object, list[int]] = {}
        for cid in sorted(columns):
            by_group.setdefault(self._channels[cid].group, []).append(cid)
        for key, ids in by_group.items():
            self._write_group(self._groups[key], tuple(ids), columns, times)
        self._last_time = int(times[-1])
        if self._start_time is None:
            self._start_time = int(times[0])

    def _checked_times(self, log_time: object) -> np.ndarray:
        """``log_time`` as int64 ns: 1-D, integer, in [0, 2**63), non-decreasing (also after the
        previous call's last time)."""
        times = np.asarray(log_time)
        if times.ndim != 1:
            raise ValueError(f"log_time must be 1-D, got shape {times.shape}")
        if times.dtype.kind not in "iu":
            raise TypeError(f"log_time must be integer nanoseconds, got {times.dtype}")
        n = times.shape[0]
        if n and (times.min() < 0 or times.max() > _MAX_TIME):
            raise ValueError("log_time must be in [0, 2**63)")
        times = times.astype(np.int64, copy=False)
        if n and (times[0] < self._last_time or np.any(times[1:] < times[:-1])):
            raise ValueError("log_time must be non-decreasing (within and across write calls)")
        return times

    def _checked_columns(self, key: int | str, fields: Mapping[str, object], n: int,
                         given_before: Mapping[int, object]) -> tuple[int, dict[str, np.ndarray]]:
        """The channel id of ``key`` and its columns, checked: a known channel not in
        ``given_before``, every field of its schema, each of length ``n`` and of a castable type."""
        cid = self.channel_id(key) if isinstance(key, str) else int(key)
        ch = self._channels.get(cid)
        if ch is None:
            raise ValueError(f"unknown channel id {key!r}")
        if cid in given_before:
            raise ValueError(f"channel {ch.topic!r} given twice")
        given, wanted = set(fields), set(ch.schema.field_names)
        if given != wanted:
            missing, extra = sorted(wanted - given), sorted(given - wanted)
            raise ValueError(f"{ch.topic}: missing fields {missing}, unknown fields {extra}")
        return cid, {
            fname: _check_column(ch.topic, fname, ch.schema.dtype.fields[fname][0], fields[fname], n)
            for fname in ch.schema.field_names
        }

    def _write_group(self, group: _Group, ids: tuple[int, ...], columns: dict[int, dict[str, np.ndarray]],
                     times: np.ndarray) -> None:
        """Copies the samples of the group's channels ``ids`` into its chunks (a new layout, and
        so a new chunk, when the call names other channels of the group than the previous one)."""
        layout = group.layout
        if layout is None or layout.channel_ids != ids:
            self._flush_chunk(group)
            layout = group.layout = _RowLayout([self._channels[i] for i in ids], self._chunk_size)
            group.buffer = layout.take_buffer()
        n = times.shape[0]
        done = 0
        while done < n:
            done += self._fill_rows(group.buffer, ids, columns, times, done)
            if group.buffer.fill == layout.rows:
                self._flush_chunk(group)
                group.buffer = layout.take_buffer()

    def _fill_rows(self, buffer: _ChunkBuffer, ids: tuple[int, ...], columns: dict[int, dict[str, np.ndarray]],
                   times: np.ndarray, done: int) -> int:
        """Copies samples ``done..`` into ``buffer``, as many as fit; returns how many."""
        layout = buffer.layout
        a = buffer.fill
        k = min(times.shape[0] - done, layout.rows - a)
        t = times[done : done + k]
        buffer.times[a : a + k] = t
        for views, cid in zip(buffer.views, ids):
            ch = self._channels[cid]
            views["seq"][a : a + k] = layout.seq_ramp[:k] + np.uint32(ch.message_count & 0xFFFFFFFF)
            views["lt"][a : a + k] = t
            views["pt"][a : a + k] = t
            for fname, col in columns[cid].items():
                views[fname][a : a + k] = col[done : done + k]
            ch.message_count += k
        buffer.fill += k
        return k

    # ------------------------------------------------------------------ internals

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError(f"LogWriter for {self.path!r} is closed")

    def _emit(self, data: bytes | memoryview) -> None:
        """Write data-section bytes (they enter the DataEnd CRC)."""
        try:
            self._file.write(data)
        except OSError as err:  # e.g. ENOSPC: name the log, not the temp file (or nothing)
            raise named_os_error(err, self.path) from None
        self._data_crc = zlib.crc32(data, self._data_crc)
        self._offset += len(data)

    @staticmethod
    def _schema_record(schema: MessageSchema, schema_id: int) -> SchemaRecord:
        return SchemaRecord(schema_id, schema.name, schema.encoding, schema.text.encode())

    @staticmethod
    def _channel_record(ch: _Channel) -> ChannelRecord:
        return ChannelRecord(ch.id, ch.schema_id, ch.topic, MESSAGE_ENCODING, ch.metadata)

    def _flush_chunk(self, group: _Group) -> None:
        """Hand the group's rows assembled so far to compression (and write older chunks)."""
        buffer = group.buffer
        if buffer is None or buffer.fill == 0:
            return
        raw = buffer.bytes[: buffer.fill * buffer.layout.row_size]
        if self._executor is None:
            done: Future = Future()
            done.set_result(_compress_job(self._compress, raw))
        else:
            done = self._executor.submit(_compress_job, self._compress, raw)
        self._pending.append((done, buffer))
        group.buffer = None
        while len(self._pending) > self._workers:
            self._drain()

    def _drain(self) -> None:
        """Write the oldest chunk handed to compression, with its message indexes."""
        future, buffer = self._pending.popleft()
        compressed, crc = future.result()
        layout = buffer.layout
        rows = buffer.fill
        times = buffer.times[:rows]
        size = rows * layout.row_size
        header = ChunkHeader(
            int(times[0]), int(times[-1]), size, crc, self._compression, len(compressed)
        )
        chunk_start = self._offset
        self._emit(header.encode())
        self._emit(compressed)
        chunk_length = self._offset - chunk_start

        entries = np.empty((rows, 2), np.dtype("<u8"))
        entries[:, 0] = times
        row_offsets = np.arange(rows, dtype=np.uint64) * np.uint64(layout.row_size)
        parts: list[bytes] = []
        index_offsets: dict[int, int] = {}
        pos = self._offset
        for cid, base in zip(layout.channel_ids, layout.bases):
            entries[:, 1] = row_offsets + np.uint64(base)
            prefix = message_index_prefix(cid, rows)
            index_offsets[cid] = pos
            parts += (prefix, entries.tobytes())
            pos += len(prefix) + entries.nbytes
        index = b"".join(parts)
        self._emit(index)
        self._chunk_indexes.append(
            ChunkIndexRecord(
                header.message_start_time,
                header.message_end_time,
                chunk_start,
                chunk_length,
                index_offsets,
                len(index),
                self._compression,
                len(compressed),
                size,
            )
        )
        buffer.fill = 0
        layout.spare.append(buffer)

    def _finish(self) -> None:
        data_end = encode_data_end(self._data_crc)
        self._file.write(data_end)
        self._offset += len(data_end)
        summary_start = self._offset

        groups = [
            (Opcode.SCHEMA, [self._schema_record(s, i).encode() for s, i in self._schemas.items()]),
            (Opcode.CHANNEL, [self._channel_record(ch).encode() for ch in self._channels.values()]),
            (Opcode.CHUNK_INDEX, [c.encode() for c in self._chunk_indexes]),
            (Opcode.METADATA_INDEX, [m.encode() for m in self._metadata_indexes]),
            (Opcode.STATISTICS, [self._statistics().encode()]),
        ]
        summary: list[bytes] = []
        offsets: list[bytes] = []
        pos = summary_start
        for opcode, recs in groups:
            if not recs:
                continue
            length = sum(len(r) for r in recs)
            offsets.append(SummaryOffsetRecord(opcode, pos, length).encode())
            summary += recs
            pos += length
        summary_offset_start = pos
        body = b"".join(summary) + b"".join(offsets)
        footer_head = RECORD_PREFIX.pack(Opcode.FOOTER, 20) + struct.pack(
            "<QQ", summary_start, summary_offset_start
        )
        summary_crc = zlib.crc32(footer_head, zlib.crc32(body))
        self._file.write(body)
        self._file.write(FooterRecord(summary_start, summary_offset_start, summary_crc).encode())
        self._file.write(MAGIC)

    def _statistics(self) -> StatisticsRecord:
        counts = {cid: ch.message_count for cid, ch in self._channels.items()}
        total = sum(counts.values())
        return StatisticsRecord(
            message_count=total,
            schema_count=len(self._schemas),
            channel_count=len(self._channels),
            attachment_count=0,
            metadata_count=len(self._metadata_indexes),
            chunk_count=len(self._chunk_indexes),
            message_start_time=(self._start_time or 0) if total else 0,
            message_end_time=self._last_time if total else 0,
            channel_message_counts=counts,
        )


def _topic_groups(chunk_groups: Sequence[Sequence[str]] | None) -> dict[str, object]:
    """topic -> key of its chunk group, for the topics ``chunk_groups`` names."""
    out: dict[str, object] = {}
    for k, group in enumerate(chunk_groups or ()):
        if isinstance(group, str):
            raise TypeError(f"chunk_groups: each group must be a sequence of topics, got {group!r}")
        for topic in group:
            if not isinstance(topic, str):
                raise TypeError(f"chunk_groups: topics must be strings, got {topic!r}")
            if topic in out:
                raise ValueError(f"chunk_groups: topic {topic!r} is in two groups")
            out[topic] = ("group", k)
    return out


def _str_map(values: Mapping[str, str], what: str) -> dict[str, str]:
    out: dict[str, str] = {}
    for k, v in values.items():
        if not isinstance(k, str) or not isinstance(v, str):
            raise TypeError(f"{what}: keys and values must be strings, got {k!r}: {v!r}")
        out[k] = v
    return out


def _discard(file, tmp_path: str) -> None:
    """Close and delete a temporary file (also run if a writer is garbage-collected open)."""
    try:
        file.close()
    except OSError:
        pass
    try:
        os.unlink(tmp_path)
    except FileNotFoundError:
        pass
