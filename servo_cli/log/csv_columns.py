"""Which CSV column is the time, the position, the voltage: by header name or by 1-based number.

``import --time t --position 2``: a column is named by its header name, or by its number
counted from 1 (as ``cut -f`` and spreadsheets count). A file without a header row
(``--no-header``) has numbers only; its columns are called ``column N`` in messages. With a
header, a number is accepted when no header name is that text (so a column named ``2`` is
still found by its name). A number outside ``1..N`` is an error naming the file and ``N``.

An error listing the columns (or a JSON record's keys, a .mat file's variables) names the first
:data:`LISTED_NAMES` and a count of the rest, each name cut at :data:`NAME_WIDTH` characters
(:func:`listed`), so that a file with hundreds of columns, or a file that is not a CSV at all,
gives one readable line.
"""
from __future__ import annotations

from servo_cli.common.errors import ServoCliError


#: Names listed in an error; the rest are counted.
LISTED_NAMES = 10
#: A listed name longer than this is cut (and ends with "...").
NAME_WIDTH = 40


def listed(names, limit: int = LISTED_NAMES, width: int = NAME_WIDTH, quote: bool = True) -> str:
    """``'a', 'b', ... and 225 more``: the first ``limit`` names (each cut at ``width``
    characters; ``quote``: as ``repr``) and how many more there are; ``none`` for no names."""
    names = list(names)
    if not names:
        return "none"
    shown = [n if len(n) <= width else n[: width - 3] + "..." for n in map(str, names[:limit])]
    shown = [repr(n) for n in shown] if quote else shown
    more = len(names) - len(shown)
    return ", ".join(shown) + (f" ... and {more} more" if more else "")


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
        shown = spec if len(str(spec)) <= NAME_WIDTH else str(spec)[: NAME_WIDTH - 3] + "..."
        raise ServoCliError(f"{path}: no {role} column {shown!r} (columns: {listed(names)})")
    if not 1 <= number <= len(names):
        raise ServoCliError(f"{path}: {role} column {number} is out of range: the file has {len(names)} columns "
                            f"(numbered from 1)")
    return number - 1
