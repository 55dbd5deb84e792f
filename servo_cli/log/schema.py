"""Fixed-layout ROS 2 message schemas: ``ros2msg`` text and the numpy dtype of the CDR body.

A :class:`MessageSchema` is a flat ROS 2 message made of primitive fields only. Its CDR
serialisation (XCDR1, as written by ROS 2 and by :mod:`rosbags`) is then a fixed-size record:
after the 4-byte encapsulation header (``00 01 00 00`` for little-endian) each field is aligned
to its own size, counted from the first byte after that header, and there is no trailing
padding. :attr:`MessageSchema.dtype` is that record as a numpy structured dtype, so a block of
messages can be assembled or decoded as one array.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "CDR_ENCAPSULATION_LE",
    "MESSAGE_ENCODING",
    "PRIMITIVE_TYPES",
    "SCHEMA_ENCODING",
    "MessageSchema",
    "parse_ros2msg",
]

#: Schema encoding of every schema written here (MCAP well-known name).
SCHEMA_ENCODING = "ros2msg"
#: Message encoding of every channel written here (MCAP well-known name).
MESSAGE_ENCODING = "cdr"
#: CDR encapsulation header for little-endian plain CDR (representation id 0x0001, options 0).
CDR_ENCAPSULATION_LE = b"\x00\x01\x00\x00"

#: ROS 2 primitive type name -> little-endian numpy type. ``byte`` and ``char`` are read as
#: unsigned octets (rosidl maps both to ``uint8_t``/``unsigned char`` in C++; other decoders
#: differ: mcap_ros2 reads ``char`` as int8, rosbags writes ``byte`` as int8).
PRIMITIVE_TYPES: dict[str, np.dtype] = {
    "bool": np.dtype("?"),
    "byte": np.dtype("u1"),
    "char": np.dtype("u1"),
    "int8": np.dtype("i1"),
    "uint8": np.dtype("u1"),
    "int16": np.dtype("<i2"),
    "uint16": np.dtype("<u2"),
    "int32": np.dtype("<i4"),
    "uint32": np.dtype("<u4"),
    "int64": np.dtype("<i8"),
    "uint64": np.dtype("<u8"),
    "float32": np.dtype("<f4"),
    "float64": np.dtype("<f8"),
}

# ROS 2 field names: a letter, then letters, digits, underscores (rosidl also forbids "__" and a
# trailing "_" and upper case; we accept those so foreign schemas still parse).
_FIELD_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_]*\Z")
_SEPARATOR = re.compile(r"=+\Z")


@dataclass(frozen=True)
class MessageSchema:
    """A flat ROS 2 message of primitive fields, with a fixed CDR layout.

    Parameters
    ----------
    name : str
        Full type name, ``package/msg/Type`` (e.g. ``servo_uio/msg/DriveSample``).
    fields : iterable of (str, str)
        ``(field_name, ros2_primitive_type)`` pairs in declaration (= serialisation) order;
        the types are the keys of :data:`PRIMITIVE_TYPES`.

    Examples
    --------
    >>> s = MessageSchema("pkg/msg/Pair", [("flag", "uint8"), ("value", "float64")])
    >>> s.text
    'uint8 flag\\nfloat64 value\\n'
    >>> s.dtype.fields["value"][1], s.size   # value aligned to 8 after the CDR header
    (8, 16)
    """

    name: str
    fields: tuple[tuple[str, str], ...]
    dtype: np.dtype = field(init=False, repr=False, compare=False)

    def __init__(self, name: str, fields: Iterable[tuple[str, str]]) -> None:
        if not isinstance(name, str) or not name or any(c.isspace() for c in name):
            raise ValueError(f"schema name must be a non-empty string without spaces: {name!r}")
        pairs = tuple((str(n), str(t)) for n, t in fields)
        if not pairs:
            raise ValueError(
                f"schema {name!r} has no fields (an empty ROS 2 message is not fixed-layout here)"
            )
        seen: set[str] = set()
        for fname, ftype in pairs:
            if not _FIELD_NAME.match(fname):
                raise ValueError(f"schema {name!r}: invalid field name {fname!r}")
            if fname in seen:
                raise ValueError(f"schema {name!r}: duplicate field {fname!r}")
            seen.add(fname)
            if ftype not in PRIMITIVE_TYPES:
                raise ValueError(
                    f"schema {name!r}: field {fname!r} has type {ftype!r}, not one of "
                    f"{', '.join(PRIMITIVE_TYPES)}"
                )
        object.__setattr__(self, "name", name)
        object.__setattr__(self, "fields", pairs)
        object.__setattr__(self, "dtype", _cdr_dtype(pairs))

    @property
    def field_names(self) -> tuple[str, ...]:
        """Field names in serialisation order."""
        return tuple(n for n, _ in self.fields)

    @property
    def encoding(self) -> str:
        """Schema encoding, ``ros2msg``."""
        return SCHEMA_ENCODING

    @property
    def text(self) -> str:
        """The ``ros2msg`` schema text: one ``type name`` line per field."""
        return "".join(f"{t} {n}\n" for n, t in self.fields)

    @property
    def size(self) -> int:
        """Size in bytes of the CDR body (without the 4-byte encapsulation header)."""
        return self.dtype.itemsize


def _cdr_dtype(pairs: tuple[tuple[str, str], ...]) -> np.dtype:
    """Structured dtype of the CDR body: each primitive aligned to its size, no trailing pad."""
    names, formats, offsets = [], [], []
    pos = 0
    for fname, ftype in pairs:
        dt = PRIMITIVE_TYPES[ftype]
        pos = -(-pos // dt.itemsize) * dt.itemsize  # round up to the alignment
        names.append(fname)
        formats.append(dt)
        offsets.append(pos)
        pos += dt.itemsize
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": pos})


def parse_ros2msg(name: str, text: str) -> MessageSchema | None:
    """Parse ``ros2msg`` text into a :class:`MessageSchema` if its layout is fixed.

    Comment text (``# ...``), blank lines, constants (``TYPE NAME=VALUE``) and default values
    (``TYPE NAME VALUE``) are ignored; the dependency definitions that follow a ``===`` line in
    the concatenated MCAP form are not read.

    Parameters
    ----------
    name : str
        The schema name (from the MCAP Schema record).
    text : str
        The schema text.

    Returns
    -------
    MessageSchema or None
        ``None`` when the message is not fixed-layout (strings, arrays or sequences, nested
        types, no fields) or cannot be parsed: such a channel needs a general decoder.
    """
    pairs: list[tuple[str, str]] = []
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if _SEPARATOR.match(line):
            break
        parts = line.split(None, 1)
        if len(parts) != 2:
            return None
        ftype, rest = parts
        if "=" in rest:  # a constant: not part of the serialised message
            continue
        fname = rest.split(None, 1)[0]
        if ftype not in PRIMITIVE_TYPES or not _FIELD_NAME.match(fname):
            return None
        pairs.append((fname, ftype))
    if not pairs or len({n for n, _ in pairs}) != len(pairs):
        return None
    try:
        return MessageSchema(name, pairs)
    except ValueError:
        return None
