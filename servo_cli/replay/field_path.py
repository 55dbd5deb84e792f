"""Field paths into decoded messages: ``counts``, ``data``, ``position[0]``, ``pose.position.x``.

Grammar: ``step ('.' name | '[' index ']')*`` where the first step is a name or an index,
names are ``[A-Za-z_][A-Za-z0-9_]*`` and indices are integers (negative counts from the end).
"""
from __future__ import annotations

import re
from typing import Any, Union

from servo_cli.log.errors import FieldError

Step = Union[str, int]

_TOKEN = re.compile(r"\s*(?:(?P<name>[A-Za-z_][A-Za-z0-9_]*)|\[\s*(?P<index>-?[0-9]+)\s*\]|(?P<dot>\.))", re.ASCII)
#: Largest index magnitude (a sequence index is a C ssize_t; longer digit strings are refused
#: before ``int()``, which has a digit limit of its own).
_MAX_INDEX = 2**63 - 1


class FieldPathError(FieldError):
    """A field path that does not parse, or does not lead to a number in a message."""


def parse_field_path(text: str) -> tuple[Step, ...]:
    """``"position[0]"`` -> ``("position", 0)``; raises :class:`FieldPathError` on bad syntax."""
    if not isinstance(text, str) or not text.strip():
        raise FieldPathError("empty field path")
    steps: list[Step] = []
    pos = 0
    expect_name = False  # after a '.'
    text = text.strip()
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None or m.end() == pos:
            raise FieldPathError(f"bad field path {text!r}: unexpected {text[pos:]!r} at column {pos + 1}")
        if m.group("dot"):
            if expect_name or not steps:
                raise FieldPathError(f"bad field path {text!r}: '.' must follow a field at column {pos + 1}")
            expect_name = True
        elif m.group("name") is not None:
            if steps and not expect_name:
                raise FieldPathError(f"bad field path {text!r}: missing '.' before {m.group('name')!r}")
            steps.append(m.group("name"))
            expect_name = False
        else:
            if expect_name:
                raise FieldPathError(f"bad field path {text!r}: a name must follow '.' at column {pos + 1}")
            digits = m.group("index")
            if len(digits.lstrip("-").lstrip("0")) > 19 or abs(int(digits)) > _MAX_INDEX:
                raise FieldPathError(f"bad field path {text[:60]!r}: index at column {pos + 1} is too large")
            steps.append(int(digits))
        pos = m.end()
    if expect_name:
        raise FieldPathError(f"bad field path {text!r}: ends with '.'")
    return tuple(steps)


def format_field_path(steps: tuple[Step, ...]) -> str:
    out = ""
    for s in steps:
        out += f"[{s}]" if isinstance(s, int) else (f".{s}" if out else s)
    return out


def _fields_of(value: Any) -> list[str]:
    """The field names a message (dict, ROS 2 object, dataclass) has, for an error message."""
    if isinstance(value, dict):
        return [str(k) for k in value]
    for attr in ("__slots__", "__dataclass_fields__"):
        names = getattr(type(value), attr, None)
        if names:
            return [str(n) for n in names if not str(n).startswith("_")]
    return [n for n in getattr(value, "__dict__", {}) if not n.startswith("_")]


def _missing(steps, i, value) -> FieldPathError:
    where = format_field_path(steps[:i]) or "the message"
    have = _fields_of(value)
    listed = f" (fields: {', '.join(have)})" if have else ""
    return FieldPathError(f"field path {format_field_path(steps)!r}: {where} has no field {steps[i]!r}{listed}")


def _out_of_range(steps, i, value) -> FieldPathError:
    where = format_field_path(steps[:i]) or "the message"
    try:
        n = len(value)
        valid = f"length {n}: valid indices 0..{n - 1}" if n else "it is empty"
    except TypeError:
        valid = "unknown length"
    return FieldPathError(f"field path {format_field_path(steps)!r}: index {steps[i]} out of range in {where} ({valid})")


def get_field(message: Any, steps: tuple[Step, ...]) -> Any:
    """Follows ``steps`` through dicts, sequences and attribute objects; an error names the
    field path, where it failed and what is there (the fields, or the valid indices)."""
    value = message
    for i, step in enumerate(steps):
        try:
            if isinstance(step, int):
                if isinstance(value, (str, bytes, dict)):
                    raise TypeError
                value = value[step]
            elif isinstance(value, dict):
                value = value[step]
            else:
                value = getattr(value, step)
        except (KeyError, AttributeError):
            raise _missing(steps, i, value) from None
        except (IndexError, OverflowError):
            raise _out_of_range(steps, i, value) from None
        except TypeError:
            where = format_field_path(steps[:i]) or "the message"
            raise FieldPathError(f"field path {format_field_path(steps)!r}: {where} is not indexable by {step!r} "
                                 f"(it is a {type(value).__name__})") from None
    return value


def get_number(message: Any, steps: tuple[Step, ...]) -> float:
    """The number at ``steps`` (bools and numeric strings refused)."""
    value = get_field(message, steps)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        try:
            import numpy as np

            if isinstance(value, np.generic) and np.issubdtype(type(value), np.number):
                return float(value)
        except ImportError:  # pragma: no cover
            pass
        raise FieldPathError(
            f"field path {format_field_path(steps)!r} leads to {type(value).__name__} {value!r:.40}, not a number"
        )
    return float(value)
