"""CSV import as drive scopes and spreadsheets write it (pyarrow.csv, in blocks): units row,
time in ms, decimal comma, comment lines, any delimiter, errors with the file's line."""
from __future__ import annotations

import numpy as np
import pytest

from servo_cli.cli.app import main
from servo_cli.common.errors import ServoCliError
from servo_cli.log import LogReader, topics
from servo_cli.log.importers import csv as importers  # the CSV module: its block size
from servo_cli.log.importers import import_csv

N = 400


def _signals():
    t = np.arange(N) * 1e-3  # 1 kHz
    x = 0.01 * np.sin(2 * np.pi * 2 * t)
    u = 3 * np.cos(2 * np.pi * 5 * t)
    return t, x, u


def _read(path):
    with LogReader(path) as reader:
        return reader.metadata[topics.METADATA_NAME], reader.read_all([topics.DRIVE_TOPIC])[topics.DRIVE_TOPIC]


def _scope_export(path, t, x, u, bad_line=None):
    """A drive scope's export: a title, the header, a units row, time in ms, decimal comma, ';'."""
    lines = ["Time;Position;Voltage;Current", "[ms];[mm];[V];[A]"]
    for i, (a, b, c) in enumerate(zip(t * 1e3, x * 1e3, u)):
        lines.append(";".join(f"{v:.9f}".replace(".", ",") for v in (a, b, c, 0.5)))
    if bad_line is not None:
        lines[bad_line - 1] = "12,5;oops;1,0;0,0"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def test_scope_export_units_row_ms_and_decimal_comma(tmp_path):
    t, x, u = _signals()
    src = tmp_path / "scope.csv"
    _scope_export(src, t, x, u)
    out = tmp_path / "scope.mcap"
    r = import_csv(src, out, time_column="Time", position_column="Position", voltage_column="Voltage",
                   position_scale=1e-3)
    meta, d = _read(out)
    assert r.samples == N and r.sample_time == pytest.approx(1e-3, rel=1e-9)
    np.testing.assert_array_equal(d["log_time"], np.arange(N) * 1_000_000)  # ms -> ns
    np.testing.assert_allclose(d["position"], x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(d["voltage"], u, rtol=0, atol=1e-9)


def test_bad_line_in_the_middle_names_its_line(tmp_path):
    t, x, u = _signals()
    src = tmp_path / "scope.csv"
    _scope_export(src, t, x, u, bad_line=200)
    out = tmp_path / "o.mcap"
    with pytest.raises(ServoCliError, match=rf"^{src}:200: position column 'Position': 'oops' is not a number$"):
        import_csv(src, out, time_column="Time", position_column="Position", voltage_column="Voltage")
    assert not out.exists()


def test_spreadsheet_export_with_comment_lines_and_tabs(tmp_path, monkeypatch):
    t, x, u = _signals()
    src = tmp_path / "sheet.txt"
    body = ["# exported 2026-12-15 by a spreadsheet", "# axis 1", "t\tx\tu"]
    for i, row in enumerate(zip(t, x, u)):
        if i == 150:
            body.append("# a note in the middle")
        body.append("\t".join(repr(float(v)) for v in row))
    src.write_text("\n".join(body) + "\n")
    monkeypatch.setattr(importers, "CSV_BLOCK_SIZE", 512)  # many blocks: the same log
    r = import_csv(src, tmp_path / "a.mcap", time_column="t", position_column="x", voltage_column="u")
    _, d = _read(tmp_path / "a.mcap")
    assert r.samples == N
    np.testing.assert_array_equal(d["position"], x)
    np.testing.assert_array_equal(d["voltage"], u)
    # a time step back after the comment: the error names the file's line (comments counted)
    body[3 + 151] = "\t".join(["0.0", "0.0", "0.0"])  # data row 150 -> file line 155 (3 preamble + 1 comment)
    src.write_text("\n".join(body) + "\n")
    with pytest.raises(ServoCliError, match=rf"{src}:155: time 't' is not strictly increasing: 0.0 s after 0.149 s"):
        import_csv(src, tmp_path / "b.mcap", time_column="t", position_column="x", voltage_column="u")


def test_whitespace_columns_skip_rows_and_time_scale(tmp_path):
    t, x, u = _signals()
    src = tmp_path / "ws.dat"
    rows = ["   time     pos      volt", "  counts of something", " -- separator --"]
    rows += [f"  {a * 1e6:12.1f}   {b:.12e}    {c: .12e}  " for a, b, c in zip(t, x, u)]
    src.write_text("\n".join(rows) + "\n")
    r = import_csv(src, tmp_path / "ws.mcap", time_column="time", position_column="pos", voltage_column="volt",
                   skip_rows=2, time_scale=1e-6)
    _, d = _read(tmp_path / "ws.mcap")
    assert r.samples == N and r.sample_time == pytest.approx(1e-3, rel=1e-9)
    np.testing.assert_allclose(d["position"], x, rtol=1e-11)


def test_units_row_with_an_unknown_time_unit_is_explained(tmp_path):
    src = tmp_path / "u.csv"
    src.write_text("t,x,u\nmin,m,V\n0,0,0\n1,0,0\n")
    with pytest.raises(ServoCliError, match="time column 't' has unit 'min' in the units row.*--time-scale"):
        import_csv(src, tmp_path / "o.mcap", time_column="t", position_column="x", voltage_column="u")


def test_cli_scope_export(tmp_path, capsys):
    t, x, u = _signals()
    src = tmp_path / "scope.csv"
    _scope_export(src, t, x, u)
    out = tmp_path / "o.mcap"
    assert main(["import", str(src), "--time", "Time", "--position", "Position", "--voltage", "Voltage",
                 "--position-scale", "1e-3", "--a", "-123", "--b", "0.69", "--k", "1e-2", "-o", str(out)]) == 0
    assert f"wrote {out}: 400 samples at 1000 Hz" in capsys.readouterr().out
    assert main(["import", str(src), "--time", "Time", "--position", "Position", "--voltage", "Voltage",
                 "--b", "-1", "-o", str(tmp_path / "p.mcap")]) == 1
    assert "invalid parameter 'b' (--b) = -1.0: must be finite and > 0" in capsys.readouterr().err


def test_windows_spreadsheet_units_row_in_cp1252(tmp_path):
    """A units row written in cp1252 ("\\xb5s" for us) is read, and its unit scales the time."""
    src = tmp_path / "win.csv"
    rows = ["t;x;u", "[\u00b5s];[m];[V]"] + [f"{i * 100};{i * 1e-6:.6f};1,5".replace(".", ",") for i in range(50)]
    src.write_bytes(("\r\n".join(rows) + "\r\n").encode("cp1252"))
    r = import_csv(src, tmp_path / "w.mcap", time_column="t", position_column="x", voltage_column="u")
    _, d = _read(tmp_path / "w.mcap")
    assert r.sample_time == pytest.approx(1e-4) and r.samples == 50
    np.testing.assert_allclose(d["position"], np.arange(50) * 1e-6)
    np.testing.assert_array_equal(d["voltage"], 1.5)


def test_reference_column_and_loop_gains(tmp_path, capsys):
    """``--reference COLUMN``: the column (times --position-scale) on /reference at the times
    of /drive, within a window too; ``--loop-kp/--loop-kv`` in the metadata."""
    t, x, u = _signals()
    r = x + 0.001 * np.sin(2 * np.pi * 7 * t)
    src = tmp_path / "run.csv"
    src.write_text("time,pos_mm,u,ref_mm\n" + "".join(f"{a:.17g},{b * 1e3:.17g},{c:.17g},{d * 1e3:.17g}\n"
                                                       for a, b, c, d in zip(t, x, u, r)), encoding="utf-8")
    out = tmp_path / "run.mcap"
    assert main(["import", str(src), "--time", "time", "--position", "pos_mm", "--voltage", "u", "--reference",
                 "ref_mm", "--position-scale", "1e-3", "--loop-kp", "50", "--loop-kv", "2", "--start", "0.1",
                 "-o", str(out)]) == 0
    assert "reference: /reference:position, loop kp 50.0 kv 2.0" in capsys.readouterr().out
    with LogReader(out) as reader:
        meta = reader.metadata[topics.METADATA_NAME]
        d = reader.read_all([topics.DRIVE_TOPIC, topics.REFERENCE_TOPIC])
    keep = t >= 0.1 - 1e-12
    np.testing.assert_allclose(d[topics.REFERENCE_TOPIC]["position"], r[keep], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(d[topics.REFERENCE_TOPIC]["log_time"], d[topics.DRIVE_TOPIC]["log_time"])
    assert meta["reference_topic"] == "/reference:position" and "ref_mm" in meta["source_signals"]
    assert (meta["loop_kp"], meta["loop_kv"]) == ("50.0", "2.0")
    # the gains need a reference, and each other
    assert main(["import", str(src), "--time", "time", "--position", "pos_mm", "--voltage", "u", "--loop-kp", "5",
                 "--loop-kv", "1", "-o", str(tmp_path / "x.mcap")]) == 2
    assert main(["import", str(src), "--time", "time", "--position", "pos_mm", "--voltage", "u", "--reference",
                 "ref_mm", "--loop-kp", "5", "-o", str(tmp_path / "x.mcap")]) == 2
    assert not (tmp_path / "x.mcap").exists()
