"""One MCAP file opened for bulk reading: where its messages are, its definitions, its damage.

:class:`McapFile` reads the footer and summary when they locate every message (chunk indexes
with message indexes, statistics, the definitions of every channel), else scans the data
section's top-level records. Schema and Channel records are taken wherever they are: the
summary, the data section, or inside chunks (these are decompressed only when a definition is
still missing, or a chunk has no MessageIndex). Records longer than their known fields (padding)
and records of unknown opcodes are skipped, as the specification asks.

A file without its footer (a writer that died) is scanned up to the first cut record: every
complete record is recovered and :attr:`McapFile.damage` says what was lost.
"""

from __future__ import annotations

import os
import threading
import zlib
from dataclasses import dataclass, field

import numpy as np

from servo_cli.common import storage
from servo_cli.common.errors import named_os_error
from servo_cli.log.compression import DecompressionLimitError, make_decompressor
from servo_cli.log.damage import LogDamage
from servo_cli.log.errors import LogFormatError
from servo_cli.log.gather import gather
from servo_cli.log.limits import MAX_CHUNK_BYTES_ENV, DecompressionLimits
from servo_cli.log.records import (
    FOOTER_SIZE,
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
    RecordError,
    SchemaRecord,
    StatisticsRecord,
)
from servo_cli.log.walk import walk_records

__all__ = ["McapFile", "Segment"]

_HAVE_PREAD = hasattr(os, "pread")
_LOOSE_SPAN = 4 << 20  # top-level messages grouped into one segment (files without chunks)
_CHUNK_HEAD = 4096  # bytes read to decode a Chunk record's header during a scan


@dataclass
class Segment:
    """A run of records to decode: a Chunk record, or top-level messages outside chunks."""

    start_time: int
    end_time: int
    offset: int  # file offset of the Chunk record (or of the first loose record)
    length: int  # its length, prefix included (or the loose records' total length)
    is_chunk: bool
    message_index_offsets: dict[int, int] = field(default_factory=dict)
    message_index_length: int = 0  # -1: a walked chunk (the keys above only name its channels)
    part: int = 0  # the file's index in a multi-file log (rosbag2 splits)
    index_counts: dict[int, int] = field(default_factory=dict)  # messages per MessageIndex

    @property
    def indexed(self) -> bool:
        """A chunk whose MessageIndex records locate its messages."""
        return self.is_chunk and self.message_index_length >= 0 and bool(self.message_index_offsets)


@dataclass
class _Scan:
    """State of a forward scan of the data section."""

    pos: int
    end: int
    recover: bool
    last_chunk: Segment | None = None
    loose: Segment | None = None
    cut: LogDamage | None = None
    data_end: bool = False


class McapFile:
    """An MCAP file's layout and definitions (no message is decoded here).

    Raises
    ------
    LogFormatError
        If the file is not MCAP, its summary is malformed or fails its CRC, or a record in a
        complete file is malformed.
    """

    def __init__(
        self,
        path: str,
        *,
        validate_crc: bool = True,
        part: int = 0,
        limits: DecompressionLimits | None = None,
    ) -> None:
        self.path = path
        self.part = part
        self.validate_crc = validate_crc
        self.limits = DecompressionLimits.from_env() if limits is None else limits
        self._lock = threading.Lock()
        self._decompressors: dict[str, object] = {}
        self.segments: list[Segment] = []
        self.schemas: dict[int, SchemaRecord] = {}
        self.channels: dict[int, ChannelRecord] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.statistics: StatisticsRecord | None = None
        self.counts: dict[int, int] = {}  # messages per channel id ({} with messages: unknown)
        self.damage: LogDamage | None = None
        self.footer_at: int | None = None
        self.summary_start = 0
        local = storage.local_path(path)  # a plain path or file://: the built-in open (pread)
        self._file = open(local, "rb") if local is not None else storage.open_input(path)
        self._pread = _HAVE_PREAD and local is not None
        try:
            self._open()
        except BaseException:
            self._file.close()
            raise

    def close(self) -> None:
        self._file.close()

    def fail(self, problem: str) -> LogFormatError:
        return LogFormatError(self.path, problem)

    def decode(self, kind, content):
        try:
            return kind.decode(content)
        except RecordError as err:
            raise self.fail(str(err)) from None

    # ------------------------------------------------------------------ raw access

    def read_at(self, offset: int, size: int, what: str) -> bytes:
        """``size`` bytes at ``offset`` (positional, safe from the prefetch thread)."""
        if offset < 0 or size < 0 or offset + size > self.size:
            # checked first: a corrupt length must not become a huge allocation
            raise self.fail(
                f"truncated or corrupt: {what} at offset {offset} needs {size} bytes, "
                f"the file has {max(0, self.size - max(offset, 0))} from there"
            )
        try:
            if self._pread:
                data = os.pread(self._file.fileno(), size, offset)
            else:  # a remote (fsspec) file, or Windows: seek + read under the lock
                with self._lock:
                    self._file.seek(offset)
                    data = self._file.read(size)
        except OSError as err:  # EIO from a failing drive: name the file
            raise named_os_error(err, self.path) from None
        if len(data) != size:
            raise self.fail(
                f"truncated: {what} at offset {offset} needs {size} bytes, file has {len(data)}"
            )
        return data

    def load(self, segment: Segment) -> bytes:
        """The uncompressed records of a segment, checked."""
        records, crc = self.load_unchecked(segment)
        self.check_crc(segment, records, crc)
        return records

    def load_unchecked(self, segment: Segment) -> tuple[bytes, int]:
        """The uncompressed records of a segment and the CRC to check them against with
        :meth:`check_crc` (0: none): :meth:`load` in two steps, so that a prefetch thread can
        decompress while the consumer checks."""
        if segment.is_chunk:
            # before reading it: a chunk's records are at most about its uncompressed size
            most = self.limits.max_chunk_bytes
            if segment.length > most + (most >> 6) + (1 << 20):
                raise self.fail(
                    f"Chunk at offset {segment.offset}: the record is {segment.length} bytes, "
                    f"above the limit of {most} for a chunk ({MAX_CHUNK_BYTES_ENV})"
                )
        raw = self.read_at(
            segment.offset, segment.length, "Chunk record" if segment.is_chunk else "records"
        )
        if not segment.is_chunk:
            return raw, 0
        head = self._chunk_head(segment, raw)
        body = memoryview(raw)[head.header_size : head.header_size + head.compressed_size]
        records = self._decompress(segment, head, body)
        return records, head.uncompressed_crc if self.validate_crc else 0

    def check_crc(self, segment: Segment, records: bytes, crc: int) -> None:
        """Raises when ``crc`` (a Chunk's ``uncompressed_crc``, 0 = not stored) does not match."""
        if crc:
            computed = zlib.crc32(records)
            if computed != crc:
                raise self.fail(
                    f"Chunk at offset {segment.offset}: CRC mismatch "
                    f"(stored 0x{crc:08x}, computed 0x{computed:08x})"
                )

    def _chunk_head(self, segment: Segment, raw: bytes) -> ChunkHeader:
        op, length = RECORD_PREFIX.unpack_from(raw) if len(raw) >= RECORD_PREFIX.size else (0, -1)
        if op != Opcode.CHUNK or length != segment.length - RECORD_PREFIX.size:
            raise self.fail(
                f"chunk index points at offset {segment.offset}, "
                "which is not a Chunk record of that length"
            )
        head = self.decode(ChunkHeader, memoryview(raw)[RECORD_PREFIX.size :])
        if head.header_size + head.compressed_size > segment.length:
            raise self.fail(
                f"Chunk at offset {segment.offset}: records length {head.compressed_size} "
                "does not fit the record"
            )
        return head

    def _decompress(self, segment: Segment, head: ChunkHeader, body: memoryview) -> bytes:
        refusal = self.limits.refusal(head.uncompressed_size, head.compressed_size, head.compression)
        if refusal is not None:
            raise self.fail(f"Chunk at offset {segment.offset}: refused: {refusal}")
        if head.compression == "" and head.compressed_size != head.uncompressed_size:
            raise self.fail(
                f"Chunk at offset {segment.offset}: uncompressed, but its records length "
                f"{head.compressed_size} is not its uncompressed_size {head.uncompressed_size}"
            )
        decompress = self._decompressors.get(head.compression)
        if decompress is None:
            try:
                decompress = self._decompressors[head.compression] = make_decompressor(
                    head.compression
                )
            except ValueError as err:
                raise self.fail(f"Chunk at offset {segment.offset}: {err}") from None
        try:
            records = decompress(body, head.uncompressed_size)
        except DecompressionLimitError as err:
            raise self.fail(f"Chunk at offset {segment.offset}: refused: {err}") from None
        except MemoryError:
            raise self.fail(
                f"Chunk at offset {segment.offset}: out of memory decompressing "
                f"{head.uncompressed_size} bytes (lower {MAX_CHUNK_BYTES_ENV})"
            ) from None
        except Exception as err:  # zstd/lz4 errors have library-specific types
            raise self.fail(
                f"Chunk at offset {segment.offset}: {head.compression} decompression failed: {err}"
            ) from None
        if len(records) != head.uncompressed_size:
            raise self.fail(
                f"Chunk at offset {segment.offset}: decompressed to {len(records)} bytes, "
                f"header says {head.uncompressed_size}"
            )
        return records

    # ------------------------------------------------------------------ opening

    def _open(self) -> None:
        self.size = self._file.seek(0, os.SEEK_END)  # local or remote (fsspec) alike
        self._file.seek(0)
        self._read_header()
        footer, raw_footer = self._read_footer()
        located = False
        if footer is not None and footer.summary_start:
            located = self._read_summary(footer, raw_footer)
        if not located:
            end = self.size if footer is None else self.footer_at
            self._scan(_Scan(self.data_start, end, recover=footer is None))
        self._walk_chunks()

    def _read_header(self) -> None:
        if self.size == 0:
            raise self.fail("empty file (0 bytes), not an MCAP log")
        lead = self.read_at(0, min(self.size, len(MAGIC)), "magic")
        if lead != MAGIC[: len(lead)]:
            raise self.fail("not an MCAP file (bad leading magic)")
        if self.size < len(MAGIC) + RECORD_PREFIX.size:
            raise self.fail(f"truncated: {self.size} bytes, cut before the Header record; nothing to recover")
        op, length = RECORD_PREFIX.unpack(
            self.read_at(len(MAGIC), RECORD_PREFIX.size, "Header record")
        )
        if op != Opcode.HEADER:
            raise self.fail(f"first record has opcode 0x{op:02x}, not Header")
        if length > self.size - len(MAGIC) - RECORD_PREFIX.size:
            raise self.fail("truncated: the Header record runs past the end of the file; nothing to recover")
        self.header = self.decode(
            HeaderRecord, self.read_at(len(MAGIC) + RECORD_PREFIX.size, length, "Header")
        )
        self.data_start = len(MAGIC) + RECORD_PREFIX.size + length

    def _read_footer(self) -> tuple[FooterRecord | None, bytes]:
        """The Footer record, or None when the file does not end with it and the magic."""
        footer_at = self.size - len(MAGIC) - FOOTER_SIZE
        if footer_at < self.data_start:
            return None, b""
        raw = self.read_at(footer_at, FOOTER_SIZE + len(MAGIC), "Footer")
        op, length = RECORD_PREFIX.unpack_from(raw)
        if raw[FOOTER_SIZE:] != MAGIC or op != Opcode.FOOTER or length != 20:
            return None, b""
        self.footer_at = footer_at
        footer = self.decode(FooterRecord, raw[RECORD_PREFIX.size : FOOTER_SIZE])
        self.summary_start = footer.summary_start
        return footer, raw[:FOOTER_SIZE]

    # ------------------------------------------------------------------ the summary

    def _read_summary(self, footer: FooterRecord, raw_footer: bytes) -> bool:
        """Load definitions, chunk indexes, metadata and statistics from the summary.

        Returns whether it locates every message (else the data section is scanned).
        """
        summary = self._summary_bytes(footer, raw_footer)
        chunk_indexes, metadata_indexes = self._summary_records(summary, footer.summary_start)
        if not self._summary_locates_all(chunk_indexes, metadata_indexes):
            return False
        self.segments = [
            Segment(
                ci.message_start_time,
                ci.message_end_time,
                ci.chunk_start_offset,
                ci.chunk_length,
                True,
                dict(ci.message_index_offsets),
                ci.message_index_length,
                self.part,
            )
            for ci in chunk_indexes
        ]
        for mi in metadata_indexes:
            self._read_indexed_metadata(mi)
        stats = self.statistics
        if not (stats.message_count and not stats.channel_message_counts):
            self.counts = dict(stats.channel_message_counts)
        # else: "an empty map indicates this statistic is not available"
        return True

    def _summary_bytes(self, footer: FooterRecord, raw_footer: bytes) -> bytes:
        start = footer.summary_start
        if not self.data_start <= start <= self.footer_at:
            raise self.fail(f"Footer.summary_start {start} is outside the file")
        summary = self.read_at(start, self.footer_at - start, "summary section")
        if self.validate_crc and footer.summary_crc:
            crc = zlib.crc32(raw_footer[: RECORD_PREFIX.size + 16], zlib.crc32(summary))
            if crc != footer.summary_crc:
                raise self.fail(
                    f"summary CRC mismatch (stored 0x{footer.summary_crc:08x}, "
                    f"computed 0x{crc:08x})"
                )
        return summary

    def _summary_records(
        self, summary: bytes, base: int
    ) -> tuple[list[ChunkIndexRecord], list[MetadataIndexRecord]]:
        chunk_indexes: list[ChunkIndexRecord] = []
        metadata_indexes: list[MetadataIndexRecord] = []
        for op, content in self._records(summary, base):
            if op == Opcode.CHUNK_INDEX:
                chunk_indexes.append(self.decode(ChunkIndexRecord, content))
            elif op == Opcode.METADATA_INDEX:
                metadata_indexes.append(self.decode(MetadataIndexRecord, content))
            elif op == Opcode.STATISTICS:
                self.statistics = self.decode(StatisticsRecord, content)
            else:  # Schema/Channel kept; indexes of attachments, offsets, unknown: skipped
                self._definition(op, content)
        return chunk_indexes, metadata_indexes

    def _summary_locates_all(
        self, chunk_indexes: list[ChunkIndexRecord], metadata_indexes: list[MetadataIndexRecord]
    ) -> bool:
        stats = self.statistics
        return (
            stats is not None
            and stats.chunk_count == len(chunk_indexes)
            and stats.metadata_count == len(metadata_indexes)
            and not (stats.message_count and not chunk_indexes)
            and all(ci.message_index_offsets for ci in chunk_indexes)
        )

    def _read_indexed_metadata(self, mi: MetadataIndexRecord) -> None:
        raw = self.read_at(mi.offset, mi.length, "Metadata record")
        op, length = RECORD_PREFIX.unpack_from(raw) if len(raw) >= RECORD_PREFIX.size else (0, -1)
        if op != Opcode.METADATA or length != mi.length - RECORD_PREFIX.size:
            raise self.fail(
                f"MetadataIndex {mi.name!r} points at offset {mi.offset}, not a Metadata record"
            )
        rec = self.decode(MetadataRecord, raw[RECORD_PREFIX.size :])
        self.metadata[rec.name] = rec.metadata

    def _records(self, data: bytes, base: int):
        """(opcode, content) of the records tiling ``data`` (found at ``base``)."""
        view = memoryview(data)
        pos = 0
        while pos < len(data):
            if len(data) - pos < RECORD_PREFIX.size:
                raise self.fail(f"record prefix at offset {base + pos} is cut short")
            op, length = RECORD_PREFIX.unpack_from(view, pos)
            end = pos + RECORD_PREFIX.size + length
            if end > len(data):
                raise self.fail(
                    f"record at offset {base + pos} (opcode 0x{op:02x}) has a bad length {length}"
                )
            yield op, view[pos + RECORD_PREFIX.size : end]
            pos = end

    def _definition(self, op: int, content) -> None:
        """Keep a Schema or Channel record (other opcodes are ignored)."""
        if op == Opcode.SCHEMA:
            rec = self.decode(SchemaRecord, content)
            self.schemas[rec.id] = rec
        elif op == Opcode.CHANNEL:
            rec = self.decode(ChannelRecord, content)
            self.channels[rec.id] = rec

    # ------------------------------------------------------------------ the data section

    def _scan(self, scan: _Scan) -> None:
        """Forward scan of the data section's top-level records (from ``scan.pos``)."""
        self.segments = []
        self.metadata = {}
        self.counts = {}
        f = self._file
        f.seek(scan.pos)
        while scan.pos < scan.end and not scan.data_end and scan.cut is None:
            prefix = f.read(RECORD_PREFIX.size)
            op, length = RECORD_PREFIX.unpack(prefix) if len(prefix) == RECORD_PREFIX.size else (0, -1)
            if len(prefix) < RECORD_PREFIX.size or length > scan.end - scan.pos - RECORD_PREFIX.size:
                self._cut_record(scan, op, length, prefix)
                continue
            if scan.recover and op in (0, Opcode.FOOTER, Opcode.HEADER):
                self._cut_at(scan, "unreadable bytes (opcode 0x%02x)" % op if op != Opcode.FOOTER
                             else "a Footer without the trailing magic")
                continue
            self._top_level(scan, op, length)
            scan.pos += RECORD_PREFIX.size + length
            f.seek(scan.pos)
        if scan.recover:
            self._finish_recovery(scan)

    def _top_level(self, scan: _Scan, op: int, length: int) -> None:
        """One complete top-level record at ``scan.pos`` (its prefix already read)."""
        size = RECORD_PREFIX.size + length
        if op == Opcode.DATA_END:
            scan.data_end = True
        elif op == Opcode.MESSAGE:
            self._loose_message(scan, length)
        elif op == Opcode.CHUNK:
            head = self.decode(ChunkHeader, self._file.read(min(length, _CHUNK_HEAD)))
            scan.last_chunk = Segment(
                head.message_start_time, head.message_end_time, scan.pos, size, True, part=self.part
            )
            self.segments.append(scan.last_chunk)
        elif op == Opcode.MESSAGE_INDEX:
            self._message_index(scan, self._file.read(length))
            return  # a chunk's MessageIndex records follow it: keep scan.last_chunk
        elif op == Opcode.METADATA:
            rec = self.decode(MetadataRecord, self._file.read(length))
            self.metadata[rec.name] = rec.metadata
        elif op in (Opcode.SCHEMA, Opcode.CHANNEL):
            self._definition(op, self._file.read(length))
        # attachments, summary records, unknown and application records: skipped
        scan.last_chunk = None

    def _loose_message(self, scan: _Scan, length: int) -> None:
        if length < 22:
            raise self.fail(f"Message record at offset {scan.pos} is too short")
        head = self._file.read(22)
        cid = int.from_bytes(head[:2], "little")
        t = int.from_bytes(head[6:14], "little")
        self.counts[cid] = self.counts.get(cid, 0) + 1
        size = RECORD_PREFIX.size + length
        loose = scan.loose
        if loose is None or loose.length + size > _LOOSE_SPAN or loose.offset + loose.length != scan.pos:
            loose = scan.loose = Segment(t, t, scan.pos, 0, False, part=self.part)
            self.segments.append(loose)
        loose.length += size
        loose.start_time, loose.end_time = min(loose.start_time, t), max(loose.end_time, t)
        loose.message_index_offsets[cid] = 0  # channels present (not an index)

    def _message_index(self, scan: _Scan, content: bytes) -> None:
        chunk = scan.last_chunk
        if chunk is None or len(content) < 6:
            return
        cid = int.from_bytes(content[:2], "little")
        chunk.message_index_offsets[cid] = scan.pos
        chunk.message_index_length += RECORD_PREFIX.size + len(content)
        chunk.index_counts[cid] = int.from_bytes(content[2:6], "little") // 16

    def _cut_record(self, scan: _Scan, op: int, length: int, prefix: bytes) -> None:
        """A record runs past the end: the truncation point of a crashed recording."""
        if not scan.recover:
            if len(prefix) < RECORD_PREFIX.size:
                raise self.fail(f"truncated: record prefix at offset {scan.pos}")
            raise self.fail(
                f"record at offset {scan.pos} (opcode 0x{op:02x}) runs past the data section "
                "(truncated?)"
            )
        span = None
        what = "a record prefix"
        if op == Opcode.CHUNK and len(prefix) == RECORD_PREFIX.size:
            head = self._file.read(16)
            what = "the Chunk"
            if len(head) == 16:
                span = (int.from_bytes(head[:8], "little"), int.from_bytes(head[8:], "little"))
        elif op == Opcode.MESSAGE and len(prefix) == RECORD_PREFIX.size:
            head = self._file.read(22)
            what = "a Message"
            if len(head) == 22:
                t = int.from_bytes(head[6:14], "little")
                span = (t, t)
        elif len(prefix) == RECORD_PREFIX.size:
            what = f"a record (opcode 0x{op:02x})"
        self._cut_at(scan, f"{what} at offset {scan.pos} is cut", span)

    def _cut_at(self, scan: _Scan, what: str, span: tuple[int, int] | None = None) -> None:
        scan.cut = LogDamage(self.size - scan.pos, span, f"truncated (no footer): {what}")

    def _finish_recovery(self, scan: _Scan) -> None:
        """The damage of a file without footer; the last chunk's message index may be cut."""
        if scan.last_chunk is not None:
            # its MessageIndex records ran up to the cut: maybe not all of them; walk the chunk
            scan.last_chunk.message_index_offsets = {}
            scan.last_chunk.message_index_length = 0
            scan.last_chunk.index_counts = {}
        if scan.cut is not None:
            self.damage = scan.cut
        elif scan.data_end:
            self.damage = LogDamage(
                self.size - scan.pos, None,
                "truncated (no footer): the summary after the data section is cut; "
                "every message was recovered",
            )
        else:
            self.damage = LogDamage(0, None, "truncated (no footer): the file ends after a complete record")

    def _walk_chunks(self) -> None:
        """Count the messages of unindexed chunks and collect definitions found only in chunks."""
        for seg in self.segments:
            if seg.is_chunk and not seg.message_index_offsets:
                self._scan_chunk(seg, count=True)
            for cid, n in seg.index_counts.items():  # (filled by a scan only)
                self.counts[cid] = self.counts.get(cid, 0) + n
        if self._missing_definitions():
            for seg in self.segments:
                if seg.is_chunk and seg.message_index_offsets:
                    self._scan_chunk(seg, count=False)
                    if not self._missing_definitions():
                        break

    def _missing_definitions(self) -> bool:
        needed = {cid for seg in self.segments for cid in seg.message_index_offsets}
        needed.update(self.counts)
        if any(cid not in self.channels for cid in needed):
            return True
        return any(ch.schema_id and ch.schema_id not in self.schemas for ch in self.channels.values())

    def _scan_chunk(self, segment: Segment, *, count: bool) -> None:
        """Collect the Schema and Channel records inside a chunk (and count its messages)."""
        data = np.frombuffer(self.load(segment), np.uint8)
        try:
            offsets, opcodes, lengths = walk_records(data)
        except RecordError as err:
            raise self.fail(f"Chunk at offset {segment.offset}: {err}") from None
        definitions = np.flatnonzero((opcodes == Opcode.SCHEMA) | (opcodes == Opcode.CHANNEL))
        for at, op, length in zip(
            offsets[definitions].tolist(), opcodes[definitions].tolist(), lengths[definitions].tolist()
        ):
            self._definition(op, data[at + 9 : at + 9 + length].tobytes())
        if count:
            msgs = offsets[(opcodes == Opcode.MESSAGE) & (lengths >= 22)]
            ids = gather(data, msgs + 9, np.dtype("<u2")) if msgs.size else np.empty(0, np.uint16)
            for cid, n in zip(*np.unique(ids, return_counts=True)):
                self.counts[int(cid)] = self.counts.get(int(cid), 0) + int(n)
                segment.message_index_offsets.setdefault(int(cid), 0)
            segment.message_index_length = -1  # the keys say which channels; there is no index

    # ------------------------------------------------------------------ checks

    def check_data_crc(self) -> None:
        """Check the DataEnd record's data-section CRC, when the file stores one."""
        if self.footer_at is None:
            return
        end = (self.summary_start or self.footer_at) - RECORD_PREFIX.size - 4
        if end < self.data_start:
            return
        op, length = RECORD_PREFIX.unpack(self.read_at(end, RECORD_PREFIX.size, "DataEnd record"))
        if op != Opcode.DATA_END or length < 4:
            return  # no DataEnd where the spec puts it (e.g. padding): nothing to check
        stored = int.from_bytes(self.read_at(end + RECORD_PREFIX.size, 4, "DataEnd record"), "little")
        if not stored:
            return
        crc, pos = 0, 0
        while pos < end:
            block = self.read_at(pos, min(4 << 20, end - pos), "data section")
            crc = zlib.crc32(block, crc)
            pos += len(block)
        if crc != stored:
            raise self.fail(
                f"data section CRC mismatch (stored 0x{stored:08x}, computed 0x{crc:08x}): "
                "the file was changed after it was written"
            )
