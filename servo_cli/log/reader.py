"""Bulk MCAP reader: chunks in, numpy columns per topic and field out, in log-time order.

:class:`LogReader` opens a log (an MCAP file, or a rosbag2 directory of split MCAP files, see
:mod:`.rosbag2`) through :class:`~.mcapfile.McapFile` (summary, or a scan of the data section;
a truncated file is recovered up to its cut, see :attr:`LogReader.damage`), then decodes one
segment (a chunk, or a run of messages outside chunks) at a time: the chunk's MessageIndex (or
a mostly vectorised record walk, see :mod:`.walk`) gives the offsets of the wanted channels'
messages, their opcodes, channel ids and lengths are checked with numpy, and their payloads are
decoded in bulk by a :class:`~.decode.PayloadDecoder`. Segments whose time ranges overlap (out
of order recordings) are merged by :class:`~.merge.TimeMerge`, so each topic's blocks come in
non-decreasing log-time order (ties in file order), as one stream for all the topic's channels.
"""

from __future__ import annotations

import os
from collections import deque
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from servo_cli import _core
from servo_cli.log.channel import ChannelInfo
from servo_cli.log.damage import LogDamage, report_damage
from servo_cli.log.decode import DecoderFactory, PayloadDecoder, RawPayloadDecoder, decoder_for
from servo_cli.log.errors import FieldError, LogFormatError, UnsupportedChannelError, one_line
from servo_cli.log.gather import gather
from servo_cli.log.limits import DecompressionLimits
from servo_cli.log.mcapfile import McapFile, Segment
from servo_cli.log.merge import TimeMerge
from servo_cli.log.records import RECORD_PREFIX, Opcode, RecordError, StatisticsRecord
from servo_cli.log.rosbag2 import log_files
from servo_cli.log.walk import walk_records

__all__ = ["LogReader", "LogStatistics", "TIME_KEY"]

#: Key of the log-time column (int64 ns) in every topic's arrays.
TIME_KEY = "log_time"
#: Statistics of a log (the MCAP Statistics record).
LogStatistics = StatisticsRecord

# Message record up to its payload: prefix, channel_id, sequence, log_time, publish_time (the
# layout _core.message_heads reads).
_MESSAGE_HEAD_SIZE = 31


@dataclass
class _Entry:
    """A channel of the log and where it is: channel ids per file (rosbag2 splits)."""

    info: ChannelInfo
    ids: dict[int, list[int]]  # part -> channel ids in that file


@dataclass(frozen=True)
class _Read:
    """What to read of one topic."""

    channel: ChannelInfo
    decoder: PayloadDecoder
    names: tuple[str, ...]
    ids: dict[int, tuple[int, ...]]  # part -> channel ids


def _schema_key(ch: ChannelInfo) -> tuple:
    return (ch.message_encoding, ch.schema_name, ch.schema_encoding, ch.schema_data)


def _schema_text(ch: ChannelInfo) -> str:
    return f"{ch.schema_name or '(no schema)'} ({ch.message_encoding}/{ch.schema_encoding or '-'})"


class LogReader:
    """Read an MCAP log in bulk, segment by segment, as numpy arrays in log-time order.

    Parameters
    ----------
    path : str or os.PathLike
        The MCAP file, or a rosbag2 directory (``metadata.yaml`` and its ``.mcap`` files).
    validate_crc : bool, optional
        Check the summary CRC on opening and each chunk's ``uncompressed_crc`` as it is read
        (a stored CRC of 0 means "not available" and is not checked).
    decoder_factories : sequence of callables, optional
        Extra payload decoders tried, in order, for channels the built-in fixed-layout CDR
        decoder cannot handle (see :mod:`servo_cli.log.decode`).
    prefetch : bool, optional
        Read and decompress the next chunks in a background thread while the current one is
        decoded (at most ``LOAD_AHEAD + 1`` chunks in memory). Default: when this process's task
        may use two cores or more (:func:`servo_cli.common.parallel.task_cores`: a local pool of
        as many workers as cores runs each reader in one thread).
    limits : DecompressionLimits, optional
        The largest chunk and compression ratio accepted (:mod:`servo_cli.log.limits`); default
        from the environment (``SERVO_UIO_MAX_CHUNK_BYTES``, ``SERVO_UIO_MAX_CHUNK_RATIO``).

    Raises
    ------
    LogFormatError
        If the file is not MCAP, or its summary is malformed or fails its CRC. A truncated file
        (no footer: a writer that died) is read up to its cut and :attr:`damage` says what was
        lost; it is reported once on opening (see :mod:`servo_cli.log.damage`).

    Examples
    --------
    >>> with LogReader("run.mcap") as log:                                  # doctest: +SKIP
    ...     for block in log.iter_blocks(["/drive"], {"/drive": ["position"]}):
    ...         t, x = block["/drive"]["log_time"], block["/drive"]["position"]
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        validate_crc: bool = True,
        decoder_factories: Sequence[DecoderFactory] = (),
        prefetch: bool | None = None,
        limits: DecompressionLimits | None = None,
    ) -> None:
        self.path = os.fspath(path)
        self.validate_crc = validate_crc
        self._prefetch = prefetch  # None: resolved on first use (the prefetch property)
        self._factories = tuple(decoder_factories)
        self._files: list[McapFile] = []
        try:
            for part, name in enumerate(log_files(self.path)):
                self._files.append(McapFile(name, validate_crc=validate_crc, part=part, limits=limits))
            self._entries = self._merge_channels()
            self.header = self._files[0].header
            if self.damage is not None:
                report_damage(self.path, self.damage)
        except BaseException:
            self.close()
            raise

    @property
    def prefetch(self) -> bool:
        """Whether the next chunks are read ahead in a background thread (the ``prefetch``
        argument; its default is resolved when first needed, so that a reader of the summary
        alone does not import the parallel back-ends)."""
        if self._prefetch is None:
            from servo_cli.common.parallel import task_cores

            self._prefetch = task_cores() > 1
        return self._prefetch

    # ------------------------------------------------------------------ lifecycle

    def __enter__(self) -> LogReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the file(s)."""
        for f in self._files:
            f.close()

    # ------------------------------------------------------------------ properties

    @property
    def files(self) -> tuple[str, ...]:
        """The MCAP files read (one, or a rosbag2 bag's splits in order)."""
        return tuple(f.path for f in self._files)

    @property
    def channels(self) -> tuple[ChannelInfo, ...]:
        """The channels, by id (a bag's splits' identical channels are one)."""
        return tuple(sorted((e.info for e in self._entries), key=lambda ch: ch.id))

    @property
    def topics(self) -> tuple[str, ...]:
        """The channels' topics, by channel id (a topic with several channels: once)."""
        return tuple(dict.fromkeys(ch.topic for ch in self.channels))

    def channel(self, topic: str) -> ChannelInfo:
        """The channel on ``topic`` (several channels of one schema: one, with their count).

        Parameters
        ----------
        topic : str
            A topic of the file (see :attr:`topics`).

        Raises
        ------
        ValueError
            For a topic not in the log, or whose channels have different schemas.
        """
        return self._topic(topic).info

    def _topic(self, topic: str) -> _Entry:
        matches = [e for e in self._entries if e.info.topic == topic]
        if not matches:
            raise ValueError(
                one_line(f"{self.path}: no channel on topic {topic!r}; topics: {', '.join(self.topics)}")
            )
        first = matches[0]
        for other in matches[1:]:
            if _schema_key(other.info) != _schema_key(first.info):
                raise ValueError(one_line(
                    f"{self.path}: topic {topic!r} has channels with different schemas, "
                    f"{_schema_text(first.info)} (channel {first.info.id}) and "
                    f"{_schema_text(other.info)} (channel {other.info.id}): cannot read them "
                    "as one stream"
                ))
        if len(matches) == 1:
            return first
        ids: dict[int, list[int]] = {}
        for e in matches:
            for part, cids in e.ids.items():
                ids.setdefault(part, []).extend(cids)
        counts = [e.info.message_count for e in matches]
        total = None if None in counts else sum(counts)
        return _Entry(replace(first.info, message_count=total), ids)

    @property
    def metadata(self) -> dict[str, dict[str, str]]:
        """Metadata records, name -> map of strings (a later record of a name wins)."""
        out: dict[str, dict[str, str]] = {}
        for f in self._files:
            out.update({name: dict(values) for name, values in f.metadata.items()})
        return out

    @property
    def statistics(self) -> LogStatistics | None:
        """The Statistics record (a bag: its splits' added up), or ``None`` if one lacks it."""
        stats = [f.statistics for f in self._files]
        if any(s is None for s in stats):
            return None
        if len(stats) == 1:
            return stats[0]
        counts = {e.info.id: e.info.message_count for e in self._entries if e.info.message_count}
        return StatisticsRecord(
            sum(s.message_count for s in stats),
            len({(e.info.schema_name, e.info.schema_data) for e in self._entries if e.info.schema_id}),
            len(self._entries),
            sum(s.attachment_count for s in stats),
            sum(s.metadata_count for s in stats),
            sum(s.chunk_count for s in stats),
            min(s.message_start_time for s in stats if s.message_count) if any(s.message_count for s in stats) else 0,
            max(s.message_end_time for s in stats),
            counts,
        )

    @property
    def start_time(self) -> int:
        """Earliest message log time (ns); 0 without messages."""
        starts = [self._file_span(f)[0] for f in self._files if self._file_span(f) is not None]
        return min(starts, default=0)

    @property
    def end_time(self) -> int:
        """Latest message log time (ns); 0 without messages."""
        ends = [self._file_span(f)[1] for f in self._files if self._file_span(f) is not None]
        return max(ends, default=0)

    @staticmethod
    def _file_span(f: McapFile) -> tuple[int, int] | None:
        if f.statistics is not None:
            s = f.statistics
            return (s.message_start_time, s.message_end_time) if s.message_count else None
        if not f.segments:
            return None
        return min(s.start_time for s in f.segments), max(s.end_time for s in f.segments)

    @property
    def _segments(self) -> list[Segment]:
        """Every segment of every file, in file order."""
        return [s for f in self._files for s in f.segments]

    @property
    def chunk_count(self) -> int:
        """Number of Chunk records."""
        return sum(s.is_chunk for f in self._files for s in f.segments)

    @property
    def damage(self) -> LogDamage | None:
        """What a truncated log lost (``None`` for a complete log); see :mod:`.damage`."""
        damaged = [(f, f.damage) for f in self._files if f.damage is not None]
        if not damaged:
            return None
        if len(self._files) == 1:
            return damaged[0][1]
        spans = [d.time_span for _, d in damaged if d.time_span is not None]
        span = (min(s[0] for s in spans), max(s[1] for s in spans)) if spans else None
        reason = "; ".join(f"{os.path.basename(f.path)}: {d.reason}" for f, d in damaged)
        return LogDamage(sum(d.lost_bytes for _, d in damaged), span, reason)

    # ------------------------------------------------------------------ channels

    def _merge_channels(self) -> list[_Entry]:
        """One entry per channel; a bag's splits' channels of one topic and schema are one."""
        entries: list[_Entry] = []
        for f in self._files:
            claimed: set[int] = set()
            for cid in sorted(f.channels):
                info = self._channel_info(f, cid)
                match = next(
                    (
                        i for i, e in enumerate(entries)
                        if f.part not in e.ids and i not in claimed and e.info.topic == info.topic
                        and _schema_key(e.info) == _schema_key(info)
                    ),
                    None,
                )
                if match is None:
                    used = {e.info.id for e in entries}
                    if cid in used:
                        info = replace(info, id=max(used) + 1)
                    entries.append(_Entry(info, {f.part: [cid]}))
                    claimed.add(len(entries) - 1)
                    continue
                e = entries[match]
                claimed.add(match)
                e.ids[f.part] = [cid]
                counts = (e.info.message_count, info.message_count)
                e.info = replace(e.info, message_count=None if None in counts else sum(counts))
        return entries

    @staticmethod
    def _channel_info(f: McapFile, cid: int) -> ChannelInfo:
        rec = f.channels[cid]
        schema = f.schemas.get(rec.schema_id)
        if rec.schema_id and schema is None:
            raise f.fail(
                f"channel {rec.topic!r} refers to schema {rec.schema_id}, which is not in the file"
            )
        known = bool(f.counts) or not f.segments
        return ChannelInfo(
            id=cid,
            topic=rec.topic,
            message_encoding=rec.message_encoding,
            metadata=rec.metadata,
            schema_id=rec.schema_id,
            schema_name=schema.name if schema else "",
            schema_encoding=schema.encoding if schema else "",
            schema_data=schema.data if schema else b"",
            message_count=f.counts.get(cid, 0) if known else None,
        )

    # ------------------------------------------------------------------ reading messages

    def iter_blocks(
        self, topics: Iterable[str], fields: Mapping[str, Iterable[str]] | None = None
    ) -> Iterator[dict[str, dict[str, np.ndarray]]]:
        """Yield the wanted topics' messages as arrays, block by block in log-time order.

        Each topic's blocks come in non-decreasing log time (ties in file order), whatever the
        order of the messages in the file; the messages of a topic's several channels (two
        publishers, a bag's splits) are one stream.

        Parameters
        ----------
        topics : iterable of str
            Topics to read.
        fields : mapping topic -> iterable of str, optional
            Fields to decode per topic (default: all fields of each topic).

        Yields
        ------
        dict
            topic -> {``"log_time"``: int64 ns array, field: array, ...}, one entry per
            wanted topic (empty arrays for a topic without messages in the block). Chunks
            holding none of the wanted topics are skipped without being decompressed when they
            are indexed.

        Raises
        ------
        UnsupportedChannelError
            If a topic's messages cannot be decoded in bulk (raised by the call itself).
        ValueError
            For a topic not in the file, or a field not in its schema (raised by the call).
        LogFormatError
            On a malformed chunk or message, or a CRC mismatch.
        """
        plan = self._plan(topics, fields)  # raises here, at the call
        return self._ordered(plan)

    def iter_raw(self, topic: str) -> Iterator[tuple[int, int, bytes]]:
        """Yield ``(log_time, publish_time, data)`` of every message on ``topic``, in log-time
        order (ties in file order), whatever its encoding: the payload bytes as stored.

        Parameters
        ----------
        topic : str
            A topic of the log (several channels of one schema: one stream).

        Raises
        ------
        ValueError
            For a topic not in the file (raised by the call itself).
        """
        entry = self._topic(topic)
        decoder = RawPayloadDecoder()
        plan = {topic: _Read(entry.info, decoder, decoder.field_names, self._ids(entry))}
        return self._raw(plan, topic)

    def _raw(self, plan: dict[str, _Read], topic: str) -> Iterator[tuple[int, int, bytes]]:
        for block in self._ordered(plan):
            arrays = block[topic]
            yield from zip(
                arrays[TIME_KEY].tolist(), arrays["publish_time"].tolist(), arrays["data"].tolist()
            )

    def read_all(
        self, topics: Iterable[str], fields: Mapping[str, Iterable[str]] | None = None
    ) -> dict[str, dict[str, np.ndarray]]:
        """All messages of ``topics``: the blocks of :meth:`iter_blocks`, concatenated.

        Parameters
        ----------
        topics : iterable of str
            Topics to read.
        fields : mapping topic -> iterable of str, optional
            Fields to decode per topic (default: all fields of each topic).

        Returns
        -------
        dict
            topic -> {``"log_time"``: int64 ns array, field: array, ...}.
        """
        plan = self._plan(topics, fields)
        out: dict[str, dict[str, list[np.ndarray]]] = {topic: {} for topic in plan}
        for block in self._ordered(plan):
            for topic, arrays in block.items():
                for name, arr in arrays.items():
                    out[topic].setdefault(name, []).append(arr)
        result: dict[str, dict[str, np.ndarray]] = {}
        for topic, read in plan.items():
            dtypes = {TIME_KEY: np.dtype(np.int64), **_field_dtypes(read.decoder, read.names)}
            result[topic] = {
                name: np.concatenate(out[topic][name])
                if out[topic].get(name)
                else np.empty(0, dtypes.get(name))
                for name in (TIME_KEY, *read.names)
            }
        return result

    def check(self) -> dict[int, int]:
        """Read the whole log once and check it: every Chunk decompressed (and its CRC checked,
        with ``validate_crc``), its records walked, every Message record's length and channel
        checked, the per-channel counts compared with the Statistics record, and the DataEnd
        record's data-section CRC checked (with ``validate_crc``, when the file stores one).

        Opening a log reads only its summary, and reading topics decompresses only the chunks
        that hold them: this is what ``servo-cli info --check`` runs to verify a whole file.
        A truncated log's damage (:attr:`damage`) is not raised here: the caller reports it.

        Returns
        -------
        dict
            Messages per channel id.

        Raises
        ------
        LogFormatError
            On the first problem found.
        """
        counts: dict[int, int] = {}
        for f in self._files:
            found = self._check_file(f)
            for e in self._entries:
                for cid in e.ids.get(f.part, ()):
                    counts[e.info.id] = counts.get(e.info.id, 0) + found.get(cid, 0)
        return counts

    def _check_file(self, f: McapFile) -> dict[int, int]:
        counts: dict[int, int] = {}
        for segment in sorted(f.segments, key=lambda s: s.offset):
            data = np.frombuffer(f.load(segment), np.uint8)
            where = f"{'Chunk' if segment.is_chunk else 'records'} at offset {segment.offset}"
            try:
                offsets, opcodes, lengths = walk_records(data)
            except RecordError as err:
                raise f.fail(f"{where}: {err}") from None
            is_msg = opcodes == Opcode.MESSAGE
            if np.any(lengths[is_msg] < 22):
                raise f.fail(f"{where}: a Message record is too short")
            ids = gather(data, offsets[is_msg] + 9, np.dtype("<u2")) if is_msg.any() else np.empty(0, np.uint16)
            for cid, n in zip(*np.unique(ids, return_counts=True)):
                if int(cid) not in f.channels:
                    raise f.fail(f"{where}: messages on channel {int(cid)}, which the file does not define")
                counts[int(cid)] = counts.get(int(cid), 0) + int(n)
        if f.counts or not f.segments:
            for cid, rec in f.channels.items():
                if f.counts.get(cid, 0) != counts.get(cid, 0):
                    raise f.fail(
                        f"topic {rec.topic!r}: the summary counts {f.counts.get(cid, 0)} messages, "
                        f"the file holds {counts.get(cid, 0)}"
                    )
        if self.validate_crc:
            f.check_data_crc()
        return counts

    # ------------------------------------------------------------------ planning

    def _ids(self, entry: _Entry) -> dict[int, tuple[int, ...]]:
        return {part: tuple(cids) for part, cids in entry.ids.items()}

    def _plan(
        self, topics: Iterable[str], fields: Mapping[str, Iterable[str]] | None
    ) -> dict[str, _Read]:
        if isinstance(topics, str):
            topics = [topics]
        fields = dict(fields or {})
        plan: dict[str, _Read] = {}
        for topic in topics:
            entry = self._topic(topic)
            decoder = self._decoder(entry.info)
            names = tuple(fields.pop(topic)) if topic in fields else decoder.field_names
            unknown = [n for n in names if n not in decoder.field_names]
            if unknown:
                raise ValueError(
                    f"{self.path}: topic {topic!r} has no fields {unknown}; "
                    f"fields: {list(decoder.field_names)}"
                )
            plan[topic] = _Read(entry.info, decoder, names, self._ids(entry))
        if fields:
            raise ValueError(f"{self.path}: fields given for topics not read: {sorted(fields)}")
        return plan

    def _decoder(self, channel: ChannelInfo) -> PayloadDecoder:
        try:
            return decoder_for(channel, self._factories)
        except UnsupportedChannelError as err:
            if err.path is not None:
                raise
            raise UnsupportedChannelError(err.topic, err.reason, path=self.path) from None

    def _wanted_segments(self, plan: dict[str, _Read]) -> list[Segment]:
        """The segments holding a wanted channel, by first message time (then file order)."""
        wanted: dict[int, set[int]] = {}
        for read in plan.values():
            for part, cids in read.ids.items():
                wanted.setdefault(part, set()).update(cids)
        segments = [
            s
            for f in self._files
            for s in f.segments
            if wanted.get(f.part, set()) & set(s.message_index_offsets)
        ]
        return sorted(segments, key=lambda s: (s.start_time, s.part, s.offset))

    # ------------------------------------------------------------------ decoding, in order

    def _ordered(self, plan: dict[str, _Read]) -> Iterator[dict[str, dict[str, np.ndarray]]]:
        segments = self._wanted_segments(plan)
        ranks = {(s.part, s.offset): i for i, s in enumerate(sorted(segments, key=lambda s: (s.part, s.offset)))}
        merge = TimeMerge(TIME_KEY)
        for i, (segment, records) in enumerate(self._loaded(segments)):
            block = self._decode_segment(segment, records, plan)
            nxt = segments[i + 1].start_time if i + 1 < len(segments) else None
            out = merge.push(block, ranks[(segment.part, segment.offset)], nxt)
            if out is not None:
                yield out

    def _loaded(self, segments: list[Segment]) -> Iterator[tuple[Segment, bytes]]:
        """(segment, its records), in order; with ``prefetch``, the next batches are read and
        decompressed by :data:`LOAD_THREADS` threads meanwhile (zstd releases the GIL), at most
        :data:`LOAD_AHEAD` batches ahead, and each chunk's CRC is checked here, by the consumer
        (which would otherwise wait for the loader: BENCHMARKS.md, issue 15)."""
        batches = _batches(segments)
        if not self.prefetch or len(batches) < 2:
            for segment in segments:
                yield segment, self._files[segment.part].load(segment)
            return
        from concurrent.futures import ThreadPoolExecutor  # only for a parallel load (start-up)

        with ThreadPoolExecutor(LOAD_THREADS, thread_name_prefix="servo-log-read") as pool:
            pending = deque(pool.submit(self._load_batch, b) for b in batches[:LOAD_AHEAD])
            for i, batch in enumerate(batches):
                loaded = pending.popleft().result()
                if i + LOAD_AHEAD < len(batches):
                    pending.append(pool.submit(self._load_batch, batches[i + LOAD_AHEAD]))
                for segment, (records, crc) in zip(batch, loaded):
                    self._files[segment.part].check_crc(segment, records, crc)
                    yield segment, records

    def _load_batch(self, batch: list[Segment]) -> list[tuple[bytes, int]]:
        return [self._files[s.part].load_unchecked(s) for s in batch]

    def _decode_segment(
        self, segment: Segment, records: bytes, plan: dict[str, _Read]
    ) -> dict[str, tuple[dict[str, np.ndarray], np.ndarray]]:
        """topic -> (columns sorted by (log time, offset), the messages' offsets)."""
        f = self._files[segment.part]
        wanted = {cid for read in plan.values() for cid in read.ids.get(segment.part, ())}
        data = np.frombuffer(records, np.uint8)
        located = _message_offsets(f, segment, data, wanted)
        where = f"{'Chunk' if segment.is_chunk else 'records'} at offset {segment.offset}"
        block = {}
        for topic, read in plan.items():
            parts = [
                _decode_channel(f, data, located[cid], read, cid, where, topic)
                for cid in read.ids.get(segment.part, ())
            ]
            cols, offsets = _combine(parts, read)
            times = cols[TIME_KEY]
            if times.size and int(times[0]) < segment.start_time:
                raise f.fail(
                    f"{where}: {topic}: a message at log time {int(times[0])} ns, before the "
                    f"segment's message_start_time {segment.start_time} ns"
                )
            block[topic] = (cols, offsets)
        return block


# ---------------------------------------------------------------------- per-segment helpers

#: Threads reading and decompressing ahead. One: a replay's decoding and estimators then run
#: on the other core; a second loader measured slower on 2 cores (BENCHMARKS.md, issue 15).
LOAD_THREADS = 1
#: Batches in flight (each about a chunk: 2 MiB decompressed for this package's logs); two
#: absorb a slow chunk on either side.
LOAD_AHEAD = 2
_BATCH_BYTES = 1 << 20  # small segments (e.g. one message per chunk) are prefetched in batches


def _batches(segments: list[Segment]) -> list[list[Segment]]:
    """Consecutive segments grouped up to about ``_BATCH_BYTES`` (a large one alone)."""
    out: list[list[Segment]] = []
    size = 0
    for s in segments:
        if not out or size + s.length > _BATCH_BYTES:
            out.append([])
            size = 0
        out[-1].append(s)
        size += s.length
    return out



def _message_offsets(
    f: McapFile, segment: Segment, data: np.ndarray, wanted: set[int]
) -> dict[int, tuple[np.ndarray, np.ndarray | None]]:
    """channel id -> (message offsets in ``data``, index times or None) for wanted channels."""
    if segment.indexed:
        return _indexed_offsets(f, segment, wanted)
    try:
        offsets, opcodes, _ = walk_records(data)
    except RecordError as err:
        raise f.fail(f"records at offset {segment.offset}: {err}") from None
    msgs = offsets[opcodes == Opcode.MESSAGE]
    if msgs.size and int(msgs.max()) + 31 > data.shape[0]:
        raise f.fail(f"records at offset {segment.offset}: a Message record is too short")
    ids = gather(data, msgs + 9, np.dtype("<u2")) if msgs.size else np.empty(0, np.uint16)
    return {cid: (msgs[ids == cid], None) for cid in wanted}


def _index_entries(f: McapFile, segment: Segment, cid: int, region: list) -> np.ndarray:
    """The (log_time, offset) u64 pairs of the chunk's MessageIndex for channel ``cid``."""
    where = segment.message_index_offsets[cid]
    region_start = segment.offset + segment.length
    rel = where - region_start
    if 0 <= rel and rel + 15 <= segment.message_index_length:
        if not region:
            region.append(f.read_at(region_start, segment.message_index_length, "MessageIndex records"))
        buf, at = region[0], rel
    else:
        buf, at = f.read_at(where, 15, "MessageIndex record"), 0
    op, length = RECORD_PREFIX.unpack_from(buf, at)
    channel = int.from_bytes(buf[at + 9 : at + 11], "little")
    array_len = int.from_bytes(buf[at + 11 : at + 15], "little")
    if op != Opcode.MESSAGE_INDEX or channel != cid or array_len % 16 or array_len + 6 > length:
        raise f.fail(f"bad MessageIndex record for channel {cid} at offset {where}")
    if region and buf is region[0] and at + 15 + array_len <= len(buf):
        entries = np.frombuffer(buf, np.dtype("<u8"), array_len // 8, at + 15)
    else:
        entries = np.frombuffer(f.read_at(where + 15, array_len, "MessageIndex entries"), np.dtype("<u8"))
    return entries.reshape(-1, 2)


def _indexed_offsets(
    f: McapFile, segment: Segment, wanted: set[int]
) -> dict[int, tuple[np.ndarray, np.ndarray | None]]:
    region: list = []
    out: dict[int, tuple[np.ndarray, np.ndarray | None]] = {}
    for cid in wanted:
        if cid not in segment.message_index_offsets:
            out[cid] = (np.empty(0, np.int64), np.empty(0, np.int64))
            continue
        entries = _index_entries(f, segment, cid, region)
        offsets = entries[:, 1].astype(np.int64)
        times = entries[:, 0]
        if offsets.size > 1 and np.any(offsets[1:] <= offsets[:-1]):
            order = np.argsort(offsets, kind="stable")
            offsets, times = offsets[order], times[order]
        out[cid] = (offsets, times)
    return out


def _decode_channel(
    f: McapFile,
    data: np.ndarray,
    located: tuple[np.ndarray, np.ndarray | None],
    read: _Read,
    cid: int,
    segment_where: str,
    topic: str,
) -> tuple[dict[str, np.ndarray], np.ndarray] | None:
    """One channel's messages in a segment: (columns, offsets) in file order, or None."""
    where = f"{segment_where}: {topic}"
    offsets, index_times = located
    if not offsets.size:
        return None
    n = offsets.shape[0]
    times, payloads, lengths = np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n, np.int64)
    status, at = _core.message_heads(data, np.asarray(offsets, np.int64), cid, index_times, times, payloads, lengths)
    if status:
        raise f.fail(f"{where}: {_head_error(status, data, offsets, at, cid)}")
    try:
        columns = read.decoder.decode(data, payloads, lengths, read.names)
    except RecordError as err:
        raise f.fail(f"{where}: {err}") from None
    except LogFormatError:
        raise
    except FieldError as err:  # a field the messages lack: the topic and the field, no offsets
        raise _in_context(f.path, err, f"topic {topic}") from None
    except ValueError as err:  # a general decoder's message error
        raise _in_context(f.path, err, segment_where if repr(topic) in str(err) else where) from None
    return {TIME_KEY: times, **columns}, offsets


def _head_error(status: int, data: np.ndarray, offsets: np.ndarray, at: int, cid: int) -> str:
    """The words for a :func:`_core.message_heads` status (the first bad message ``at``)."""
    if status == 1:
        o = int(offsets[at])
        return (f"a {_MESSAGE_HEAD_SIZE}-byte item at offset {o} runs past the {data.shape[0]}-byte buffer")
    if status == 2:
        return f"message index points at a record that is not a Message on channel {cid}"
    if status == 3:
        return "a Message record has a bad length"
    if status == 4:
        return "log_time beyond 2**63 ns"
    return "MessageIndex times differ from the messages' log_time"


def _combine(
    parts: list[tuple[dict[str, np.ndarray], np.ndarray] | None], read: _Read
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The channels' columns as one, sorted by (log time, offset in the segment)."""
    parts = [p for p in parts if p is not None]
    if not parts:
        dtypes = _field_dtypes(read.decoder, read.names)
        empty = {TIME_KEY: np.empty(0, np.int64), **{n: np.empty(0, dtypes.get(n)) for n in read.names}}
        return empty, np.empty(0, np.int64)
    if len(parts) == 1:
        cols, offsets = parts[0]
    else:
        cols = {n: np.concatenate([p[0][n] for p in parts]) for n in parts[0][0]}
        offsets = np.concatenate([p[1] for p in parts])
    times = cols[TIME_KEY]
    if len(parts) > 1 or (times.size > 1 and np.any(times[1:] < times[:-1])):
        order = np.lexsort((offsets, times))
        cols = {n: a[order] for n, a in cols.items()}
        offsets = offsets[order]
    return cols, offsets


def _in_context(path: str, err: ValueError, where: str) -> ValueError:
    """``err`` with the file and ``where`` in front, of the same class when it takes one
    message (e.g. a field-path error), else a :class:`LogFormatError`."""
    text = one_line(f"{path}: {where}: {err}")
    try:
        again = type(err)(text)
        if str(again) == text:
            return again
    except Exception:  # noqa: BLE001 - a constructor with other arguments
        pass
    return LogFormatError(path, f"{where}: {err}")


def _field_dtypes(decoder: PayloadDecoder, names: Sequence[str]) -> dict[str, np.dtype]:
    schema = getattr(decoder, "schema", None)
    if schema is None:
        return {}
    return {n: schema.dtype.fields[n][0].newbyteorder("=") for n in names}
