"""Delimited text (CSV) files into the log, read by ``pyarrow.csv`` in blocks (:mod:`.common`)."""
from __future__ import annotations

import csv
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from servo_cli.common.errors import ServoCliError
from servo_cli.log.csv_columns import numbered_names, resolve_column
from servo_cli.log.errors import one_line
from servo_cli.log.importers.common import (ImportResult, _Locator, _import_blocks, _local_source, _make_spec,
                                            _parameter)
from servo_cli.log.window import TimeWindow

# ------------------------------------------------------------------------------- CSV
#
# Layout of a CSV file (as drive scopes and spreadsheets write them): lines starting with "#"
# are comments anywhere; the first other non-empty line is the header (column names); then,
# optionally, a units row (detected: the line under the header has no number in it, e.g.
# "[s];[mm];[V]"; or skip exactly --skip-rows lines); then the data, read by pyarrow.csv in blocks
# (memory flat). Delimiter: given, or detected from the header and the first data line among
# ";", tab, ",", "|", else runs of whitespace. Decimal comma: detected when the delimiter is not
# "," and the first 50 lines hold a number written "0,5". Time unit: the units row's entry for
# the time column (s, ms, us/µs, ns; brackets stripped), or time_scale [s per unit].

_DELIMITERS = (";", "\t", ",", "|")
#: Seconds per unit of the time column, by the unit in a units row.
TIME_UNITS = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "\u00b5s": 1e-6, "\u03bcs": 1e-6, "ns": 1e-9}
_NUMBER_RE = re.compile(r"^[+-]?(\d+([.,]\d*)?|[.,]\d+)([eE][+-]?\d+)?$|^[+-]?(nan|inf|infinity)$", re.I)
#: Lines read to find the layout (header, units row, delimiter, decimal comma).
_SAMPLE_LINES = 50
#: Bytes per block handed to pyarrow.
CSV_BLOCK_SIZE = 1 << 20


@dataclass
class _CsvLayout:
    names: list[str]
    delimiter: str | None  # None: runs of whitespace
    decimal: str
    data_offset: int  # byte offset of the first data line
    data_line: int  # its line number (1-based)
    units: dict[str, str]
    header: bool = True  # False: no header row (--no-header), the columns numbered (csv_columns)


def _split(line: str, delimiter: str | None) -> list[str]:
    fields = line.split() if delimiter is None else next(csv.reader([line], delimiter=delimiter))
    return [f.strip().strip('"').strip("'").strip() for f in fields]


def _is_comment(line: str) -> bool:
    return not line.strip() or line.lstrip().startswith("#")


def _detect_delimiter(header: str, first: str | None) -> str | None:
    for d in _DELIMITERS:
        n = header.count(d)
        if n and (first is None or first.count(d) == n or (d != "," and first.count(d) == n)):
            return d
    return None


def _looks_like_units(fields: list[str]) -> bool:
    """A row right under the header with no number in it (units, or a second header line)."""
    return any(fields) and not any(_NUMBER_RE.match(f) for f in fields if f)


def _decode(raw: bytes, first: bool) -> str:
    """A preamble line: UTF-8 (a BOM on the first line dropped), else cp1252, as spreadsheets
    on Windows write (e.g. a units row with "\xb5s"); the data part is numbers only."""
    try:
        return raw.decode("utf-8-sig" if first else "utf-8")
    except UnicodeDecodeError:
        return raw.decode("cp1252", errors="replace")


def _first_lines(path: str, wanted: int) -> list[tuple[int, int, str]]:
    """(line number, byte offset, text) of the file's first lines, up to ``wanted`` lines that
    are not comments, then an empty end-of-file entry."""
    try:
        fh = open(path, "rb")
    except OSError as exc:
        raise ServoCliError(f"{path}: {exc.strerror or exc}") from None
    lines, offset = [], 0
    with fh:
        head = fh.read(1 << 16)
        bad = re.search(rb"[\x00-\x08\x0e-\x1f\x7f]", head)
        if bad:
            raise ServoCliError(f"{path}: not a UTF-8 text (CSV) file: control byte 0x{bad.group()[0]:02x} at byte "
                                f"{bad.start()}")
        fh.seek(0)
        for number, raw in enumerate(fh, start=1):
            lines.append((number, offset, _decode(raw, number == 1)))
            offset += len(raw)
            if sum(not _is_comment(t) for _, _, t in lines) >= wanted:
                break
    lines.append((len(lines) + 1, offset, ""))
    return lines


def _choose_delimiter(delimiter: str | None, header: str, first: str | None) -> str | None:
    if delimiter in (" ", "whitespace"):
        return None
    return _detect_delimiter(header, first) if delimiter is None else delimiter


def _units_and_data(rest: list, names: list[str], delim: str | None, skip_rows: int | None):
    """The units row (as {column: unit}) and the data lines after the header."""
    if skip_rows is not None:
        if skip_rows < 0:
            raise ServoCliError(f"invalid --skip-rows {skip_rows}: must be >= 0")
        return {}, rest[skip_rows:]
    if rest:
        fields = _split(rest[0][2].strip("\r\n"), delim)
        if _looks_like_units(fields):
            return {name: f.strip("[]() ") for name, f in zip(names, fields)}, rest[1:]
    return {}, rest


def _preamble(path: str, delimiter: str | None, skip_rows: int | None, header: bool = True) -> _CsvLayout:
    """Header, units row and the data's start, from the first lines (read as text); without a
    header row (``header=False``) the data starts at the first line that is not a comment (after
    ``skip_rows`` lines), and the columns are numbered from its fields."""
    lines = _first_lines(path, _SAMPLE_LINES + (skip_rows or 0))
    content = [(n, o, t) for n, o, t in lines if not _is_comment(t)]
    if not header:
        if skip_rows is not None and skip_rows < 0:
            raise ServoCliError(f"invalid --skip-rows {skip_rows}: must be >= 0")
        data = content[skip_rows or 0:]
        if not data:
            raise ServoCliError(f"{path}: no data line")
        delim = _choose_delimiter(delimiter, data[0][2], data[1][2] if len(data) > 1 else None)
        names = numbered_names(len(_split(data[0][2].strip("\r\n"), delim)))
        sample = "".join(t for _, _, t in data)
        decimal = "," if delim != "," and re.search(r"\d,\d", sample) else "."
        return _CsvLayout(names, delim, decimal, data[0][1], data[0][0], {}, header=False)
    if not content:
        raise ServoCliError(f"{path}: no header line (the first line must name the columns)")
    header, rest = content[0][2], content[1:]
    delim = _choose_delimiter(delimiter, header, rest[0][2] if rest else None)
    names = _split(header.strip("\r\n"), delim)
    units, data = _units_and_data(rest, names, delim, skip_rows)
    number, start = (data[0][0], data[0][1]) if data else (lines[-1][0], lines[-1][1])
    sample = "".join(t for _, _, t in data)
    decimal = "," if delim != "," and re.search(r"\d,\d", sample) else "."
    return _CsvLayout(names, delim, decimal, start, number, units)


class _CsvStream:
    """The data part of a CSV file as pyarrow reads it: comment lines emptied (pyarrow skips
    empty lines), and for a whitespace-delimited file each run of blanks made one tab."""

    _COMMENT = re.compile(rb"(?m)^[ \t]*#[^\n]*")
    _LEAD = re.compile(rb"(?m)^[ \t]+")
    _TRAIL = re.compile(rb"(?m)[ \t]+(?=\r?$)")
    _RUNS = re.compile(rb"[ \t]+")

    def __init__(self, path: str, offset: int, whitespace: bool) -> None:
        self.fh = open(path, "rb")
        self.fh.seek(offset)
        self.whitespace = whitespace
        self.rest = b""
        self.closed = False

    def _clean(self, data: bytes) -> bytes:
        data = self._COMMENT.sub(b"", data)
        if self.whitespace:
            data = self._RUNS.sub(b"\t", self._TRAIL.sub(b"", self._LEAD.sub(b"", data)))
        return data

    def read(self, size: int = -1) -> bytes:
        raw = self.fh.read(size if size and size > 0 else -1)
        data = self.rest + raw
        if raw and size and size > 0:
            cut = data.rfind(b"\n") + 1
            if cut == 0:  # no complete line yet: keep reading
                self.rest = data
                return self.read(size) if raw else b""
            data, self.rest = data[:cut], data[cut:]
        else:
            self.rest = b""
        return self._clean(data)

    def readable(self) -> bool:
        return True

    def close(self) -> None:
        self.closed = True
        self.fh.close()


class _CsvLocator(_Locator):
    """FILE:LINE of a data row, found by scanning the file (only when there is an error)."""

    def __init__(self, path: str, layout: _CsvLayout) -> None:
        self.path, self.layout = path, layout

    def line(self, index: int) -> int:
        with open(self.path, "rb") as fh:
            fh.seek(self.layout.data_offset)
            row = -1
            for number, raw in enumerate(fh, start=self.layout.data_line):
                if not _is_comment(_decode(raw, False)):
                    row += 1
                    if row == index:
                        return number
        return self.layout.data_line

    def prefix(self, index: int) -> str:
        return f"{self.path}:{self.line(index)}"

    def sample(self, index: int) -> str:
        return f"line {self.line(index)}"

    def first_bad_line(self, columns: dict[str, int], width: int) -> str | None:
        """The first data line pyarrow refused, and why."""
        with open(self.path, "rb") as fh:
            fh.seek(self.layout.data_offset)
            for number, raw in enumerate(fh, start=self.layout.data_line):
                text = _decode(raw, False).strip("\r\n")
                if _is_comment(text):
                    continue
                fields = _split(text, self.layout.delimiter)
                if len(fields) != width:
                    return f"{self.path}:{number}: expected {width} fields, got {len(fields)}: {text[:80]!r}"
                for role, i in columns.items():
                    value = fields[i].replace(self.layout.decimal, ".") if self.layout.decimal == "," else fields[i]
                    try:
                        float(value)
                    except ValueError:
                        which = repr(self.layout.names[i]) if self.layout.header else str(i + 1)
                        return f"{self.path}:{number}: {role} column {which}: {fields[i]!r} is not a number"
        return None


class _CsvSource:
    """The blocks of (t [s], position, voltage, counts) of a CSV file, read by pyarrow.csv."""

    def __init__(self, path: str, wanted: dict[str, str], delimiter: str | None, skip_rows: int | None,
                 time_scale: float | None, header: bool = True) -> None:
        self.path = path
        self.layout = _preamble(path, delimiter, skip_rows, header)
        self.idx = {role: resolve_column(spec, self.layout.names, path, role, header) for role, spec in wanted.items()}
        self.wanted = wanted
        self.time_scale = self._time_scale(time_scale)
        self.locator = _CsvLocator(path, self.layout)

    def _time_scale(self, given: float | None) -> float:
        if given is not None:
            scale = _parameter("time_scale", given)
            if not scale > 0:
                raise ServoCliError(f"invalid --time-scale {given!r}: must be > 0 (seconds per unit of the time column)")
            return scale
        time_name = self.layout.names[self.idx["time"]]
        unit = self.layout.units.get(time_name)
        if unit is None or unit == "":
            return 1.0
        if unit.lower() in TIME_UNITS or unit in TIME_UNITS:
            return TIME_UNITS.get(unit, TIME_UNITS.get(unit.lower(), 1.0))
        raise ServoCliError(f"{self.path}: time column {time_name!r} has unit {unit!r} in the units row; "
                            f"expected one of s, ms, us, ns (or give --time-scale)")

    def _reader(self):
        import pyarrow as pa
        import pyarrow.csv as pacsv

        names = [n if n else f"column{i}" for i, n in enumerate(self.layout.names)]
        names = [n if names.count(n) == 1 else f"{n}#{i}" for i, n in enumerate(names)]
        self.columns = {role: names[i] for role, i in self.idx.items()}
        stream = self.stream = _CsvStream(self.path, self.layout.data_offset, self.layout.delimiter is None)
        read = pacsv.ReadOptions(column_names=names, block_size=CSV_BLOCK_SIZE)
        parse = pacsv.ParseOptions(delimiter=self.layout.delimiter or "\t")
        convert = pacsv.ConvertOptions(column_types={c: pa.float64() for c in self.columns.values()},
                                       include_columns=sorted(set(self.columns.values())),
                                       decimal_point=self.layout.decimal)
        return pacsv.open_csv(stream, read_options=read, parse_options=parse, convert_options=convert)

    def blocks(self):
        import pyarrow as pa

        self.stream = None
        try:
            for batch in self._reader():
                col = {role: batch.column(name).to_numpy(zero_copy_only=False).astype(np.float64)
                       for role, name in self.columns.items()}
                yield (col["time"] * self.time_scale, col["position"], col["voltage"], col.get("counts"),
                       col.get("reference"), col.get("injection"))
        except pa.ArrowInvalid as exc:
            bad = self.locator.first_bad_line(self.idx, len(self.layout.names))
            if bad is None and "Empty CSV" in str(exc):
                return  # no data lines: "need at least 2 samples" follows
            raise ServoCliError(bad or f"{self.path}: {one_line(str(exc))}") from None
        finally:
            if self.stream is not None:
                self.stream.close()


@_local_source
def import_csv(
    path: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    time_column: str | int,
    position_column: str | int,
    voltage_column: str | int,
    counts_column: str | int | None = None,
    reference_column: str | int | None = None,
    loop: Mapping[str, float] | None = None,
    injection_column: str | int | None = None,
    header: bool = True,
    position_scale: float = 1.0,
    voltage_gain: float = 1.0,
    delimiter: str | None = None,
    skip_rows: int | None = None,
    time_scale: float | None = None,
    encoder_resolution: float | None = None,
    attribution: str | None = None,
    a: float | None = None,
    b: float | None = None,
    k: float | None = None,
    p: float | None = None,
    L: float | None = None,
    sigma: float | None = None,
    smo_k: float | None = None,
    library: str | None = None,
    window: TimeWindow | None = None,
    units: str | None = None,
) -> ImportResult:
    """Imports a delimited text file with a header line naming the columns into a log, read
    with ``pyarrow.csv`` in blocks (memory flat; two passes: checks, then the log).

    The layout (comments, units row, delimiter, decimal comma, time unit) is described above
    ``_preamble``; ``skip_rows`` skips that many lines after the header instead of detecting a
    units row; ``time_scale`` is seconds per unit of the time column (overrides the units row).
    Columns are picked by header name or by 1-based number (:mod:`servo_cli.log.csv_columns`);
    ``header=False``: the file has no header row (numbers only; no units row). Every data row
    must have a number in each of them. ``reference_column``: the loop's position reference
    (``/reference``), ``loop``: its gains, ``injection_column``: a voltage added to the loop's
    output (``/loop_injection``) (see :func:`import_arrays`). Errors name the file's line (``FILE:LINE: ...``). See
    :func:`import_arrays` for the rest.
    """
    src = os.fspath(path)
    wanted = {"time": time_column, "position": position_column, "voltage": voltage_column}
    if counts_column is not None:
        wanted["counts"] = counts_column
    if reference_column is not None:
        wanted["reference"] = reference_column
    if injection_column is not None:
        wanted["injection"] = injection_column
    spec = _make_spec(src, {r: str(c) for r, c in wanted.items()}, position_scale, voltage_gain,
                      counts_column is not None, encoder_resolution, attribution, library,
                      {"a": a, "b": b, "k": k, "p": p, "L": L, "sigma": sigma, "smo_k": smo_k}, units,
                      reference_column is not None, loop, injection_column is not None)
    source = _CsvSource(src, wanted, delimiter, skip_rows, time_scale, header)
    spec.signals.update({role: source.layout.names[i] for role, i in source.idx.items()})
    return _import_blocks(source.blocks, spec, output, source.locator, window=window)
