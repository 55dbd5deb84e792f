"""Which CSV column is the time, the position, the voltage: by header name or by 1-based number.

``import --time t --position 2``: a column is named by its header name, or by its number
counted from 1 (as ``cut -f`` and spreadsheets count). A file without a header row
(``--no-header``) has numbers only; its columns are called ``column N`` in messages. With a
header, a number is accepted when no header name is that text (so a column named ``2`` is
still found by its name). A number outside ``1..N`` is an error naming the file and ``N``.
"""
from __future__ import annotations

from servo_cli.common.errors import ServoCliError


def numbered_names(count: int) -> list[str]:
    """The names of the columns of a file without a header row: ``column 1`` ... ``column N``."""
    return [f"column {i + 1}" for i in range(count)]


def column_number(spec: str) -> int | None:
    """The 1-based number ``spec`` is (``"3"``, ``" 3 "``), or None when it is not a whole number."""
    text = str(spec).strip()
    if text.startswith("+"):
        text = text[1:]
    return int(text) if text.isdigit() else None


def resolve_column(spec: str | int, names: list[str], path: str, role: str, header: bool) -> int:
    """The 0-based index of the ``role`` column ``spec`` (a header name or a 1-based number)."""
    if header and isinstance(spec, str) and spec in names:
        return names.index(spec)
    number = spec if isinstance(spec, int) else column_number(spec)
    if number is None:
        if not header:
            raise ServoCliError(f"{path}: --{role} {spec!r}: a file without a header row (--no-header) names its "
                                f"columns by number, 1 to {len(names)}")
        listed = ", ".join(repr(n) for n in names)
        raise ServoCliError(f"{path}: no {role} column {spec!r} (columns: {listed})")
    if not 1 <= number <= len(names):
        raise ServoCliError(f"{path}: {role} column {number} is out of range: the file has {len(names)} columns "
                            f"(numbered from 1)")
    return number - 1
