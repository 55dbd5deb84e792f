"""MCAP records: opcodes, and byte encoding/decoding of the (few, small) non-message records.

Field orders follow the MCAP specification (https://mcap.dev/spec): every record is
``opcode:u8 | content_length:u64 | content``, integers little-endian, strings and maps prefixed
by their ``u32`` byte length. Messages and message indexes, which are many, are assembled and
decoded in bulk with numpy by the writer and reader instead.
"""

from __future__ import annotations

import struct
from enum import IntEnum
from typing import NamedTuple

__all__ = [
    "MAGIC",
    "RECORD_PREFIX",
    "ChannelRecord",
    "ChunkHeader",
    "ChunkIndexRecord",
    "FooterRecord",
    "HeaderRecord",
    "MetadataIndexRecord",
    "MetadataRecord",
    "Opcode",
    "RecordError",
    "SchemaRecord",
    "StatisticsRecord",
    "SummaryOffsetRecord",
]

#: Leading and trailing magic of an MCAP (major version 0) file.
MAGIC = b"\x89MCAP0\r\n"
#: ``opcode:u8 content_length:u64``.
RECORD_PREFIX = struct.Struct("<BQ")
#: Size of a Footer record, prefix included.
FOOTER_SIZE = RECORD_PREFIX.size + 20
#: Message record: prefix, channel_id u16, sequence u32, log_time u64, publish_time u64.
MESSAGE_HEADER_SIZE = RECORD_PREFIX.size + 22


class Opcode(IntEnum):
    """MCAP record opcodes."""

    HEADER = 0x01
    FOOTER = 0x02
    SCHEMA = 0x03
    CHANNEL = 0x04
    MESSAGE = 0x05
    CHUNK = 0x06
    MESSAGE_INDEX = 0x07
    CHUNK_INDEX = 0x08
    ATTACHMENT = 0x09
    ATTACHMENT_INDEX = 0x0A
    STATISTICS = 0x0B
    METADATA = 0x0C
    METADATA_INDEX = 0x0D
    SUMMARY_OFFSET = 0x0E
    DATA_END = 0x0F


class RecordError(ValueError):
    """A record's content is malformed (the reader adds the file name)."""


# ----------------------------------------------------------------------------- encoding


def record(opcode: int, content: bytes) -> bytes:
    """``opcode | len(content) | content``."""
    return RECORD_PREFIX.pack(opcode, len(content)) + content


def enc_str(value: str) -> bytes:
    raw = value.encode("utf-8")
    return struct.pack("<I", len(raw)) + raw


def enc_map_str(values: dict[str, str]) -> bytes:
    body = b"".join(enc_str(k) + enc_str(v) for k, v in values.items())
    return struct.pack("<I", len(body)) + body


def enc_map_u16_u64(values: dict[int, int]) -> bytes:
    body = b"".join(struct.pack("<HQ", k, v) for k, v in values.items())
    return struct.pack("<I", len(body)) + body


# ----------------------------------------------------------------------------- decoding


class Cursor:
    """Bounds-checked little-endian reads from one record's content."""

    __slots__ = ("buf", "pos", "what")

    def __init__(self, buf: bytes | memoryview, what: str) -> None:
        self.buf = memoryview(buf)
        self.pos = 0
        self.what = what

    def take(self, n: int) -> memoryview:
        if n > len(self.buf) - self.pos:
            raise RecordError(
                f"{self.what} record is too short (needs {self.pos + n} bytes, has {len(self.buf)})"
            )
        out = self.buf[self.pos : self.pos + n]
        self.pos += n
        return out

    def unpack(self, fmt: struct.Struct) -> tuple:
        return fmt.unpack(self.take(fmt.size))

    def u8(self) -> int:
        return self.take(1)[0]

    def u16(self) -> int:
        return _U16.unpack(self.take(2))[0]

    def u32(self) -> int:
        return _U32.unpack(self.take(4))[0]

    def u64(self) -> int:
        return _U64.unpack(self.take(8))[0]

    def string(self) -> str:
        raw = self.take(self.u32())
        try:
            return str(raw, "utf-8")
        except UnicodeDecodeError:
            raise RecordError(f"{self.what} record has a string that is not UTF-8") from None

    def bytes_u32(self) -> bytes:
        return bytes(self.take(self.u32()))

    def map_str(self) -> dict[str, str]:
        sub = Cursor(self.take(self.u32()), self.what)
        out: dict[str, str] = {}
        while sub.pos < len(sub.buf):
            key = sub.string()
            out[key] = sub.string()
        return out

    def map_u16_u64(self) -> dict[int, int]:
        raw = self.take(self.u32())
        if len(raw) % 10:
            raise RecordError(f"{self.what} record has a map<u16,u64> of {len(raw)} bytes")
        return {k: v for k, v in struct.iter_unpack("<HQ", raw)}


_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")


# ----------------------------------------------------------------------------- records


class HeaderRecord(NamedTuple):
    profile: str
    library: str

    def encode(self) -> bytes:
        return record(Opcode.HEADER, enc_str(self.profile) + enc_str(self.library))

    @classmethod
    def decode(cls, content: bytes | memoryview) -> HeaderRecord:
        c = Cursor(content, "Header")
        return cls(c.string(), c.string())


class FooterRecord(NamedTuple):
    summary_start: int
    summary_offset_start: int
    summary_crc: int

    _FMT = struct.Struct("<QQI")

    def encode(self) -> bytes:
        return record(
            Opcode.FOOTER,
            self._FMT.pack(self.summary_start, self.summary_offset_start, self.summary_crc),
        )

    @classmethod
    def decode(cls, content: bytes | memoryview) -> FooterRecord:
        return cls(*Cursor(content, "Footer").unpack(cls._FMT))


class SchemaRecord(NamedTuple):
    id: int
    name: str
    encoding: str
    data: bytes

    def encode(self) -> bytes:
        body = struct.pack("<H", self.id) + enc_str(self.name) + enc_str(self.encoding)
        return record(Opcode.SCHEMA, body + struct.pack("<I", len(self.data)) + self.data)

    @classmethod
    def decode(cls, content: bytes | memoryview) -> SchemaRecord:
        c = Cursor(content, "Schema")
        return cls(c.u16(), c.string(), c.string(), c.bytes_u32())


class ChannelRecord(NamedTuple):
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]

    def encode(self) -> bytes:
        body = struct.pack("<HH", self.id, self.schema_id) + enc_str(self.topic)
        return record(
            Opcode.CHANNEL, body + enc_str(self.message_encoding) + enc_map_str(self.metadata)
        )

    @classmethod
    def decode(cls, content: bytes | memoryview) -> ChannelRecord:
        c = Cursor(content, "Channel")
        return cls(c.u16(), c.u16(), c.string(), c.string(), c.map_str())


class ChunkHeader(NamedTuple):
    """A Chunk record without its ``records`` bytes (which follow ``header_size`` bytes in)."""

    message_start_time: int
    message_end_time: int
    uncompressed_size: int
    uncompressed_crc: int
    compression: str
    compressed_size: int

    _FMT = struct.Struct("<QQQI")

    def encode(self) -> bytes:
        """Record prefix and fields up to (including) the records' u64 length."""
        body = (
            self._FMT.pack(
                self.message_start_time,
                self.message_end_time,
                self.uncompressed_size,
                self.uncompressed_crc,
            )
            + enc_str(self.compression)
            + struct.pack("<Q", self.compressed_size)
        )
        return RECORD_PREFIX.pack(Opcode.CHUNK, len(body) + self.compressed_size) + body

    @property
    def header_size(self) -> int:
        """Bytes from the start of the record (opcode) to the first byte of ``records``."""
        return RECORD_PREFIX.size + self._FMT.size + 4 + len(self.compression.encode()) + 8

    @classmethod
    def decode(cls, content: bytes | memoryview) -> ChunkHeader:
        """Decode from the start of the chunk's content (the records need not be present)."""
        c = Cursor(content, "Chunk")
        start, end, usize, crc = c.unpack(cls._FMT)
        compression = c.string()
        return cls(start, end, usize, crc, compression, c.u64())


class ChunkIndexRecord(NamedTuple):
    message_start_time: int
    message_end_time: int
    chunk_start_offset: int
    chunk_length: int
    message_index_offsets: dict[int, int]
    message_index_length: int
    compression: str
    compressed_size: int
    uncompressed_size: int

    def encode(self) -> bytes:
        body = (
            struct.pack(
                "<QQQQ",
                self.message_start_time,
                self.message_end_time,
                self.chunk_start_offset,
                self.chunk_length,
            )
            + enc_map_u16_u64(self.message_index_offsets)
            + struct.pack("<Q", self.message_index_length)
            + enc_str(self.compression)
            + struct.pack("<QQ", self.compressed_size, self.uncompressed_size)
        )
        return record(Opcode.CHUNK_INDEX, body)

    @classmethod
    def decode(cls, content: bytes | memoryview) -> ChunkIndexRecord:
        c = Cursor(content, "ChunkIndex")
        start, end, offset, length = c.unpack(struct.Struct("<QQQQ"))
        offsets = c.map_u16_u64()
        mi_length = c.u64()
        compression = c.string()
        return cls(start, end, offset, length, offsets, mi_length, compression, c.u64(), c.u64())


class StatisticsRecord(NamedTuple):
    """The MCAP Statistics record: counts of messages, schemas, channels, attachments, metadata
    records and chunks, the first and last message log times [ns] and the message count of each
    channel id."""

    message_count: int
    schema_count: int
    channel_count: int
    attachment_count: int
    metadata_count: int
    chunk_count: int
    message_start_time: int
    message_end_time: int
    channel_message_counts: dict[int, int]

    _FMT = struct.Struct("<QHIIIIQQ")

    def encode(self) -> bytes:
        """The record's bytes (opcode, length, content)."""
        body = self._FMT.pack(
            self.message_count,
            self.schema_count,
            self.channel_count,
            self.attachment_count,
            self.metadata_count,
            self.chunk_count,
            self.message_start_time,
            self.message_end_time,
        )
        return record(Opcode.STATISTICS, body + enc_map_u16_u64(self.channel_message_counts))

    @classmethod
    def decode(cls, content: bytes | memoryview) -> StatisticsRecord:
        """The record from its content bytes; ``RecordError`` when they are short or malformed."""
        c = Cursor(content, "Statistics")
        return cls(*c.unpack(cls._FMT), c.map_u16_u64())


class MetadataRecord(NamedTuple):
    name: str
    metadata: dict[str, str]

    def encode(self) -> bytes:
        return record(Opcode.METADATA, enc_str(self.name) + enc_map_str(self.metadata))

    @classmethod
    def decode(cls, content: bytes | memoryview) -> MetadataRecord:
        c = Cursor(content, "Metadata")
        return cls(c.string(), c.map_str())


class MetadataIndexRecord(NamedTuple):
    offset: int
    length: int
    name: str

    def encode(self) -> bytes:
        return record(
            Opcode.METADATA_INDEX, struct.pack("<QQ", self.offset, self.length) + enc_str(self.name)
        )

    @classmethod
    def decode(cls, content: bytes | memoryview) -> MetadataIndexRecord:
        c = Cursor(content, "MetadataIndex")
        return cls(c.u64(), c.u64(), c.string())


class SummaryOffsetRecord(NamedTuple):
    group_opcode: int
    group_start: int
    group_length: int

    _FMT = struct.Struct("<BQQ")

    def encode(self) -> bytes:
        return record(
            Opcode.SUMMARY_OFFSET,
            self._FMT.pack(self.group_opcode, self.group_start, self.group_length),
        )

    @classmethod
    def decode(cls, content: bytes | memoryview) -> SummaryOffsetRecord:
        return cls(*Cursor(content, "SummaryOffset").unpack(cls._FMT))


def encode_data_end(data_section_crc: int) -> bytes:
    return record(Opcode.DATA_END, struct.pack("<I", data_section_crc))


def message_index_prefix(channel_id: int, n_entries: int) -> bytes:
    """Record prefix, channel id and array length of a MessageIndex of ``n_entries`` entries."""
    return RECORD_PREFIX.pack(Opcode.MESSAGE_INDEX, 6 + 16 * n_entries) + struct.pack(
        "<HI", channel_id, 16 * n_entries
    )
