"""Bulk decoding of message payloads into numpy columns.

A :class:`PayloadDecoder` turns the payloads of many messages of one channel (given as offsets
and lengths into a chunk's uncompressed bytes) into one array per field. The reader picks a
decoder per channel with :func:`decoder_for`, trying each factory in turn; the built-in
:class:`FixedLayoutCdrDecoder` handles flat CDR messages of primitive fields in one C++ pass
(``_core.decode_fixed_layout``). A general decoder (strings, sequences, nested types) can be added as another factory
without touching the reader.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np

from servo_cli import _core
from servo_cli.log.channel import ChannelInfo
from servo_cli.log.errors import UnsupportedChannelError
from servo_cli.log.gather import gather
from servo_cli.log.records import RecordError
from servo_cli.log.schema import MESSAGE_ENCODING, SCHEMA_ENCODING, MessageSchema

__all__ = [
    "DecoderFactory",
    "FixedLayoutCdrDecoder",
    "PayloadDecoder",
    "RawPayloadDecoder",
    "decoder_for",
    "fixed_layout_factory",
]

#: Largest trailing padding accepted after a fixed-layout CDR body.
MAX_TRAILING_PADDING = 7


class PayloadDecoder(Protocol):
    """Decodes payloads of one channel in bulk."""

    @property
    def field_names(self) -> tuple[str, ...]:
        """Fields this decoder can return, in schema order."""

    def decode(
        self, data: np.ndarray, offsets: np.ndarray, lengths: np.ndarray, fields: Sequence[str]
    ) -> dict[str, np.ndarray]:
        """Arrays (owning their memory) of ``fields`` for the payloads at ``offsets``.

        ``data`` is a uint8 array, ``offsets`` int64 and ``lengths`` int64 arrays of the
        payloads (the Message record's ``data``); raise :class:`RecordError` on bad payloads.
        """


#: ``factory(channel) -> decoder``, or ``None`` with no opinion; raise
#: :class:`UnsupportedChannelError` to explain why a channel cannot be decoded.
DecoderFactory = Callable[[ChannelInfo], "PayloadDecoder | None"]


class FixedLayoutCdrDecoder:
    """Decoder of flat CDR (XCDR1) messages of primitive fields, in one C++ pass per chunk
    (``_core.decode_fixed_layout``: the payload checks and a copy of each wanted field).

    Accepts the little-endian (``00 01``) and big-endian (``00 00``) plain CDR encapsulations,
    and up to :data:`MAX_TRAILING_PADDING` bytes after the body.
    """

    def __init__(self, schema: MessageSchema) -> None:
        self.schema = schema
        body = schema.dtype
        size = 4 + body.itemsize  # the encapsulation header, then the body
        self._native = {n: body.fields[n][0].newbyteorder("=") for n in body.names}
        self._body_offset = {n: body.fields[n][1] for n in body.names}
        self.payload_size = size

    @property
    def field_names(self) -> tuple[str, ...]:
        """Fields this decoder can return, in schema order."""
        return self.schema.field_names

    def decode(
        self, data: np.ndarray, offsets: np.ndarray, lengths: np.ndarray, fields: Sequence[str]
    ) -> dict[str, np.ndarray]:
        """Arrays (owning their memory) of ``fields`` for the payloads at ``offsets`` (with
        ``lengths``) in ``data``; ``RecordError`` when a payload's size does not fit the layout."""
        n = offsets.shape[0]
        out = {f: np.empty(n, self._native[f]) for f in fields}
        status, at = _core.decode_fixed_layout(
            data, np.asarray(offsets, np.int64), np.asarray(lengths, np.int64), self.payload_size,
            MAX_TRAILING_PADDING, [(self._body_offset[f], out[f]) for f in fields],
        )
        if status == 1:
            short, long = int(lengths.min()), int(lengths.max())
            raise RecordError(
                f"message payloads of {short}..{long} bytes do not match the "
                f"{self.payload_size}-byte CDR layout of {self.schema.name}"
            )
        if status == 2:
            hi, lo = data[int(offsets[at])], data[int(offsets[at]) + 1]
            raise RecordError(
                f"message payload has CDR encapsulation 0x{hi:02x}{lo:02x}; only plain "
                "CDR (0x0000 big-endian, 0x0001 little-endian) is supported"
            )
        if status:
            o = int(offsets[at])
            raise RecordError(f"a {int(lengths[at])}-byte item at offset {o} runs past the {data.shape[0]}-byte buffer")
        return out


class RawPayloadDecoder:
    """The payloads as stored (``data``: an object array of bytes) and the Message records'
    ``publish_time`` (uint64): for :meth:`~servo_cli.log.LogReader.iter_raw`, any encoding."""

    field_names = ("publish_time", "data")

    def decode(
        self, data: np.ndarray, offsets: np.ndarray, lengths: np.ndarray, fields: Sequence[str]
    ) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        if "publish_time" in fields:  # the u64 just before the payload
            out["publish_time"] = gather(data, offsets - 8, np.dtype("<u8")).astype(np.uint64)
        if "data" in fields:
            view = memoryview(data)
            payloads = np.empty(offsets.shape[0], object)
            payloads[:] = [bytes(view[o : o + n]) for o, n in zip(offsets.tolist(), lengths.tolist())]
            out["data"] = payloads
        return out


def fixed_layout_factory(channel: ChannelInfo) -> FixedLayoutCdrDecoder:
    """The fixed-layout decoder for ``channel``.

    Raises
    ------
    UnsupportedChannelError
        Saying why the channel is not fixed-layout CDR.
    """
    if channel.message_encoding != MESSAGE_ENCODING:
        raise UnsupportedChannelError(
            channel.topic,
            f"message encoding {channel.message_encoding!r} is not {MESSAGE_ENCODING!r}",
        )
    if channel.schema_encoding != SCHEMA_ENCODING:
        raise UnsupportedChannelError(
            channel.topic, f"schema encoding {channel.schema_encoding!r} is not {SCHEMA_ENCODING!r}"
        )
    schema = channel.fixed_schema
    if schema is None:
        raise UnsupportedChannelError(
            channel.topic,
            f"schema {channel.schema_name!r} is not fixed-layout (strings, arrays or nested "
            "types): it needs the general decoder, which is not available yet",
        )
    if "log_time" in schema.field_names:
        raise UnsupportedChannelError(
            channel.topic, "a field named 'log_time' clashes with the time column"
        )
    return FixedLayoutCdrDecoder(schema)


def decoder_for(channel: ChannelInfo, factories: Sequence[DecoderFactory] = ()) -> PayloadDecoder:
    """The decoder for ``channel``: the fixed-layout one if it applies, else the first of
    ``factories`` that returns one.

    Raises
    ------
    UnsupportedChannelError
        If no decoder applies (naming the channel's topic and the reason).
    """
    try:
        return fixed_layout_factory(channel)
    except UnsupportedChannelError as err:
        for factory in factories:
            decoder = factory(channel)
            if decoder is not None:
                return decoder
        raise err
