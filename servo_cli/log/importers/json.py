"""JSON recordings into the log (:mod:`.common`): a JSON document holding an array of records,
or JSON Lines (one record per line).

- **A document** (``.json``): the records are the array at ``records`` (a key of the top-level
  object, dotted for nested objects: ``data.samples``); without ``records``, the document
  itself when it is an array, else the only array of objects found in it (searched through
  nested objects), else an error listing the document's first keys and a count. The document
  is parsed whole (``json.load``), then converted to columns by pyarrow (``pa.array`` of the
  records, in slices of :data:`RECORDS_PER_BLOCK`).
- **JSON Lines** (``.jsonl``/``.ndjson``, or detected: the first line that is not blank is a
  whole JSON object and more lines follow): read by ``pyarrow.json`` in blocks (memory flat).

The columns are the records' keys; a nested object's keys are dotted paths (``{"drive":
{"pos": 1}}`` has the column ``drive.pos``). They are picked as a CSV's
(:mod:`servo_cli.log.csv_columns`): by name, or by number from 1 in the order of the first
record's keys. Every record must hold a number (or a boolean) under each column picked; an
error names the file and the record: ``FILE:LINE`` for JSON Lines, ``FILE: KEY[i]`` (0-based)
for a document. There is no units row: the time is in seconds unless ``time_scale`` [s per unit]
is given.
"""
from __future__ import annotations

import json
import os
from typing import Mapping

import numpy as np

from servo_cli.common.errors import ServoCliError
from servo_cli.log.csv_columns import listed, resolve_column
from servo_cli.log.errors import one_line
from servo_cli.log.importers.common import (ImportResult, _Locator, _import_blocks, _local_source, _make_spec,
                                            _parameter)
from servo_cli.log.window import TimeWindow

#: Extensions read as JSON Lines without looking at the content.
LINES_EXTENSIONS = (".jsonl", ".ndjson")
#: Records converted to columns at a time (a document).
RECORDS_PER_BLOCK = 100_000
#: Bytes per block handed to pyarrow.json (JSON Lines).
LINES_BLOCK_SIZE = 1 << 20


def is_json_lines(path: str) -> bool:
    """JSON Lines by the extension, else by the content: the first line that is not blank is a
    whole JSON object and another line that is not blank follows."""
    if path.lower().endswith(LINES_EXTENSIONS):
        return True
    try:
        with open(path, "rb") as fh:
            first = b""
            for raw in fh:
                if not first:
                    if raw.strip():
                        first = raw
                    continue
                if raw.strip():
                    break
            else:
                return False
    except OSError as exc:
        raise ServoCliError(f"{path}: {exc.strerror or exc}") from None
    if not first.lstrip().startswith(b"{"):
        return False
    try:
        return isinstance(json.loads(first), dict)
    except ValueError:
        return False


def _flat_columns(table):
    """The table with nested structs flattened to dotted names (``drive.pos``)."""
    import pyarrow as pa

    while any(pa.types.is_struct(f.type) for f in table.schema):
        table = table.flatten()
    return table


def _numbers(column, name: str, where) -> np.ndarray:
    """A column as float64; a missing key (null) or a value that is not a number is an error
    naming the record."""
    import pyarrow as pa
    import pyarrow.compute as pc

    if column.null_count:
        i = int(pc.index(pc.is_null(column), True).as_py())
        raise where.error(i, f"no number under the key {name!r} (missing or null)")
    kind = column.type
    if not (pa.types.is_integer(kind) or pa.types.is_floating(kind) or pa.types.is_boolean(kind)):
        if pa.types.is_null(kind):
            raise where.error(0, f"no number under the key {name!r} (missing or null)")
        raise where.error(0, f"the key {name!r} holds {kind} values, not numbers")
    return column.cast(pa.float64()).to_numpy(zero_copy_only=False)


class _DocumentLocator(_Locator):
    """``FILE: KEY[i]`` of a record of a document."""

    def __init__(self, path: str, key: str) -> None:
        self.path, self.key = path, key
        self.offset = 0  # the block's first record

    def prefix(self, index: int) -> str:
        return f"{self.path}: {self.key}[{index}]"

    def sample(self, index: int) -> str:
        return f"record {self.key}[{index}]"

    def error(self, index: int, text: str) -> ServoCliError:
        return ServoCliError(f"{self.prefix(self.offset + index)}: {text}")


class _LinesLocator(_Locator):
    """``FILE:LINE`` of a record of a JSON Lines file (found by scanning, only on an error)."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.offset = 0

    def line(self, index: int) -> int:
        row = -1
        with open(self.path, "rb") as fh:
            for number, raw in enumerate(fh, start=1):
                if raw.strip():
                    row += 1
                    if row == index:
                        return number
        return 1

    def prefix(self, index: int) -> str:
        return f"{self.path}:{self.line(index)}"

    def sample(self, index: int) -> str:
        return f"line {self.line(index)}"

    def error(self, index: int, text: str) -> ServoCliError:
        return ServoCliError(f"{self.prefix(self.offset + index)}: {text}")

    def first_bad_line(self) -> str | None:
        """The first line that is not a JSON object, and why."""
        with open(self.path, "rb") as fh:
            for number, raw in enumerate(fh, start=1):
                if not raw.strip():
                    continue
                try:
                    value = json.loads(raw)
                except ValueError as exc:
                    return f"{self.path}:{number}: not valid JSON ({one_line(str(exc))}): {raw[:60].decode(errors='replace')!r}"
                if not isinstance(value, dict):
                    return f"{self.path}:{number}: a JSON Lines record must be an object, got {type(value).__name__}"
        return None


def _load(path: str):
    try:
        with open(path, "rb") as fh:
            return json.load(fh)
    except OSError as exc:
        raise ServoCliError(f"{path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ServoCliError(f"{path}: not a UTF-8 JSON file: {exc.reason} at byte {exc.start}") from None
    except ValueError as exc:
        raise ServoCliError(f"{path}: not valid JSON ({one_line(str(exc))}); JSON Lines: one object per line, "
                            f"named .jsonl") from None


def _arrays_of_records(value, prefix: str = ""):
    """(dotted key, list) of every array of objects in nested objects."""
    if not isinstance(value, dict):
        return
    for key, item in value.items():
        name = f"{prefix}{key}"
        if isinstance(item, list) and item and isinstance(item[0], dict):
            yield name, item
        elif isinstance(item, dict):
            yield from _arrays_of_records(item, name + ".")


def find_records(doc, records: str | None, path: str) -> tuple[str, list]:
    """The key (``"[]"`` for a top-level array) and the list of records of a document."""
    if records is not None:
        node = doc
        for i, part in enumerate(records.split(".")):
            if not isinstance(node, dict) or part not in node:
                here = ".".join(records.split(".")[:i]) or "the document"
                keys = list(node) if isinstance(node, dict) else []
                what = f"keys: {listed(keys)}" if keys else f"it is a JSON {type(node).__name__}"
                raise ServoCliError(f"{path}: --records {records!r}: no key {part!r} in {here} ({what})")
            node = node[part]
        if not isinstance(node, list):
            raise ServoCliError(f"{path}: --records {records!r} is a JSON {type(node).__name__}, not an array of records")
        return records, node
    if isinstance(doc, list):
        return "[]", doc
    if not isinstance(doc, dict):
        raise ServoCliError(f"{path}: the document is a JSON {type(doc).__name__}, not an array of records or an object "
                            f"holding one")
    found = list(_arrays_of_records(doc))
    if len(found) == 1:
        return found[0]
    if found:
        raise ServoCliError(f"{path}: {len(found)} arrays of records ({listed([k for k, _ in found])}): choose one "
                            f"with --records KEY")
    raise ServoCliError(f"{path}: no array of records ({len(doc)} keys: {listed(list(doc))}); give --records KEY")


class _JsonSource:
    """The blocks of (t [s], position, voltage, counts) of a JSON document or JSON Lines file."""

    def __init__(self, path: str, wanted: dict, records: str | None, lines: bool | None,
                 time_scale: float | None) -> None:
        self.path, self.wanted = path, wanted
        self.lines = is_json_lines(path) if lines is None else lines
        if self.lines and records is not None:
            raise ServoCliError(f"{path}: --records names the array of a JSON document; a JSON Lines file has one "
                                f"record per line")
        self.time_scale = 1.0
        if time_scale is not None:
            self.time_scale = _parameter("time_scale", time_scale)
            if not self.time_scale > 0:
                raise ServoCliError(f"invalid --time-scale {time_scale!r}: must be > 0 (seconds per unit of the time key)")
        if self.lines:
            self.locator = _LinesLocator(path)
            tables = self._line_tables()
            first = next(tables, None)
            tables.close()
            names = [] if first is None else first.column_names
        else:
            self.key, self.records = find_records(_load(path), records, path)
            self.locator = _DocumentLocator(path, self.key)
            names = self._document_table(0).column_names if self.records else []
        if not names:
            raise ServoCliError(f"{path}: no records")
        self.names = names
        self.idx = {role: resolve_column(spec, names, path, role, True) for role, spec in wanted.items()}
        self.columns = {role: names[i] for role, i in self.idx.items()}

    def _document_table(self, start: int):
        import pyarrow as pa

        chunk = self.records[start:start + RECORDS_PER_BLOCK]
        try:
            array = pa.array(chunk)
            if not pa.types.is_struct(array.type):
                raise pa.ArrowTypeError(f"not objects ({array.type})")
            return _flat_columns(pa.Table.from_struct_array(array))
        except (pa.ArrowInvalid, pa.ArrowTypeError) as exc:  # the culprit is looked for only now
            bad = next((i for i, r in enumerate(chunk) if not isinstance(r, dict)), None)
            if bad is not None:
                raise ServoCliError(f"{self.locator.prefix(start + bad)}: a record must be an object, got "
                                    f"{type(chunk[bad]).__name__}") from None
            raise ServoCliError(f"{self.locator.prefix(start)}...: records that cannot be made columns "
                                f"({one_line(str(exc))[:120]})") from None

    def _line_tables(self):
        import pyarrow as pa
        import pyarrow.json as pajson

        try:
            reader = pajson.open_json(self.path, read_options=pajson.ReadOptions(block_size=LINES_BLOCK_SIZE))
            for batch in reader:
                yield _flat_columns(pa.Table.from_batches([batch]))
        except (pa.ArrowInvalid, pa.ArrowTypeError) as exc:
            bad = self.locator.first_bad_line()
            raise ServoCliError(bad or f"{self.path}: {one_line(str(exc))}") from None

    def _tables(self):
        if self.lines:
            yield from self._line_tables()
        else:
            for start in range(0, len(self.records), RECORDS_PER_BLOCK):
                yield self._document_table(start)

    def blocks(self):
        offset = 0
        for table in self._tables():
            self.locator.offset = offset
            col = {}
            for role, name in self.columns.items():
                if name not in table.column_names:
                    raise self.locator.error(0, f"no key {name!r} ({role}) in these records (keys: "
                                                f"{listed(table.column_names)})")
                col[role] = _numbers(table.column(name).combine_chunks(), name, self.locator)
            offset += table.num_rows
            yield (col["time"] * self.time_scale, col["position"], col["voltage"], col.get("counts"),
                   col.get("reference"), col.get("injection"))
        self.locator.offset = 0


@_local_source
def import_json(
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
    records: str | None = None,
    lines: bool | None = None,
    position_scale: float = 1.0,
    voltage_gain: float = 1.0,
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
    """Imports a JSON document holding an array of records (``records``: its dotted key; see
    :func:`find_records`) or a JSON Lines file (``lines``: None detects it) into a log. The
    columns are picked by key (dotted for nested objects) or by 1-based number; ``time_scale``
    is seconds per unit of the time key (default 1). ``reference_column``, ``loop`` and
    ``injection_column``: the drive's loop, as for CSV (:func:`.csv.import_csv`). See
    :func:`.common.import_arrays` for the rest.
    """
    src = os.fspath(path)
    wanted = {"time": time_column, "position": position_column, "voltage": voltage_column}
    for role, column in (("counts", counts_column), ("reference", reference_column), ("injection", injection_column)):
        if column is not None:
            wanted[role] = column
    spec = _make_spec(src, {r: str(c) for r, c in wanted.items()}, position_scale, voltage_gain,
                      counts_column is not None, encoder_resolution, attribution, library,
                      {"a": a, "b": b, "k": k, "p": p, "L": L, "sigma": sigma, "smo_k": smo_k}, units,
                      reference_column is not None, loop, injection_column is not None)
    source = _JsonSource(src, wanted, records, lines, time_scale)
    spec.signals.update(source.columns)
    if not source.lines:
        spec.signals["records"] = source.key
    return _import_blocks(source.blocks, spec, output, source.locator, window=window)
