"""JSON import: a document holding an array of records (``--records KEY``, dotted), JSON Lines,
errors naming the record, and column lists capped at a readable length (CSV and JSON)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from servo_cli.cli.app import main
from servo_cli.common.errors import ServoCliError
from servo_cli.log import LogReader, topics
from servo_cli.log.importers import import_csv, import_json, is_json_lines

N = 300


def _signals():
    t = 0.25 + np.arange(N) * 2e-3  # 500 Hz, starting at 0.25 s
    x = 0.02 * np.sin(2 * np.pi * 1.5 * t)
    u = 2.0 * np.cos(2 * np.pi * 4 * t)
    return t, x, u


def _read(path):
    with LogReader(path) as reader:
        return reader.metadata[topics.METADATA_NAME], reader.read_all([topics.DRIVE_TOPIC])[topics.DRIVE_TOPIC]


def _check_log(path, t, x, u, scale=1.0):
    """The log holds the numbers written (times from the first record, in whole ns)."""
    meta, d = _read(path)
    np.testing.assert_array_equal(d["log_time"], np.rint((t - t[0]) * 1e9).astype(np.int64))
    np.testing.assert_allclose(d["position"], x * scale, rtol=0, atol=1e-15)
    np.testing.assert_allclose(d["voltage"], u, rtol=0, atol=0)
    assert float(meta["sample_time"]) == pytest.approx((t[-1] - t[0]) / (N - 1), rel=1e-12)
    assert float(meta["source_start_time"]) == t[0]
    return meta


def test_top_level_array_of_records(tmp_path):
    t, x, u = _signals()
    src = tmp_path / "run.json"
    src.write_text(json.dumps([{"time": a, "pos": b, "u": c, "note": "ok"} for a, b, c in zip(t, x, u)]))
    r = import_json(src, tmp_path / "a.mcap", time_column="time", position_column="pos", voltage_column="u",
                    position_scale=1e-3)
    assert r.samples == N
    meta = _check_log(tmp_path / "a.mcap", t, x, u, scale=1e-3)
    assert json.loads(meta["source_signals"]) == {"time": "time", "position": "pos", "voltage": "u", "records": "[]"}


def test_nested_records_key_and_dotted_columns(tmp_path):
    t, x, u = _signals()
    doc = {"device": {"name": "axis 1"}, "data": {"rate": 500, "samples": [
        {"t": a, "drive": {"pos": b, "u": c}} for a, b, c in zip(t, x, u)]}, "other": [{"t": 1}]}
    src = tmp_path / "run.json"
    src.write_text(json.dumps(doc, indent=1))
    import_json(src, tmp_path / "a.mcap", records="data.samples", time_column="t", position_column="drive.pos",
                voltage_column="drive.u")
    _check_log(tmp_path / "a.mcap", t, x, u)
    # by number from 1, in the order of the first record's keys: t, drive.pos, drive.u
    import_json(src, tmp_path / "b.mcap", records="data.samples", time_column=1, position_column="2",
                voltage_column="3")
    _check_log(tmp_path / "b.mcap", t, x, u)
    # two arrays of records and no --records: an error naming both
    with pytest.raises(ServoCliError, match=r"2 arrays of records \('data.samples', 'other'\).*--records"):
        import_json(src, tmp_path / "c.mcap", time_column="t", position_column="drive.pos", voltage_column="drive.u")
    with pytest.raises(ServoCliError, match=r"--records 'data.sample': no key 'sample' in data \(keys: 'rate', "
                                            r"'samples'\)"):
        import_json(src, tmp_path / "d.mcap", records="data.sample", time_column="t", position_column="drive.pos",
                    voltage_column="drive.u")


def test_the_only_array_of_records_is_found(tmp_path):
    t, x, u = _signals()
    src = tmp_path / "bench.json"  # as the XL330 pendulum logs: one line, metadata and "entries"
    src.write_text(json.dumps({"mass": 0.49, "kp": 100, "entries": [
        {"position": b, "load": c, "timestamp": a, "torque_enable": True} for a, b, c in zip(t, x, u)]}))
    assert not is_json_lines(str(src))
    import_json(src, tmp_path / "a.mcap", time_column="timestamp", position_column="position", voltage_column="load",
                time_scale=1.0)
    _check_log(tmp_path / "a.mcap", t, x, u)


@pytest.mark.parametrize("name", ["run.jsonl", "run.ndjson", "run.log"])
def test_json_lines(tmp_path, name):
    t, x, u = _signals()
    src = tmp_path / name
    lines = [json.dumps({"t_ms": a * 1e3, "x": b, "u": c}) for a, b, c in zip(t, x, u)]
    lines.insert(100, "")  # a blank line is skipped
    src.write_text("\n".join(lines) + "\n")
    assert is_json_lines(str(src))  # by the extension, or the content (run.log)
    import_json(src, tmp_path / "a.mcap", time_column="t_ms", position_column="x", voltage_column="u",
                time_scale=1e-3)
    meta, d = _read(tmp_path / "a.mcap")
    np.testing.assert_allclose(d["log_time"] * 1e-9, t - t[0], rtol=0, atol=2e-9)
    np.testing.assert_array_equal(d["position"], x)
    assert "records" not in json.loads(meta["source_signals"])


def test_json_lines_in_many_blocks(tmp_path, monkeypatch):
    from servo_cli.log.importers import json as json_importer

    t, x, u = _signals()
    src = tmp_path / "run.jsonl"
    src.write_text("".join(json.dumps({"t": a, "x": b, "u": c}) + "\n" for a, b, c in zip(t, x, u)))
    monkeypatch.setattr(json_importer, "LINES_BLOCK_SIZE", 1024)
    import_json(src, tmp_path / "a.mcap", time_column="t", position_column="x", voltage_column="u")
    _check_log(tmp_path / "a.mcap", t, x, u)


def test_malformed_line_is_named(tmp_path):
    t, x, u = _signals()
    lines = [json.dumps({"t": a, "x": b, "u": c}) for a, b, c in zip(t[:10], x[:10], u[:10])]
    lines[6] = lines[6][:-5]  # line 7 cut short
    src = tmp_path / "run.jsonl"
    src.write_text("\n".join(lines) + "\n")
    with pytest.raises(ServoCliError, match=rf"^{src}:7: not valid JSON") as err:
        import_json(src, tmp_path / "a.mcap", time_column="t", position_column="x", voltage_column="u")
    assert "\n" not in str(err.value)
    assert not (tmp_path / "a.mcap").exists()


def test_missing_key_is_named(tmp_path):
    t, x, u = _signals()
    records = [{"t": a, "x": b, "u": c} for a, b, c in zip(t[:20], x[:20], u[:20])]
    del records[12]["u"]
    doc = tmp_path / "run.json"
    doc.write_text(json.dumps({"samples": records}))
    with pytest.raises(ServoCliError, match=r"run.json: samples\[12\]: no number under the key 'u' \(missing or null\)"):
        import_json(doc, tmp_path / "a.mcap", time_column="t", position_column="x", voltage_column="u")
    lines = tmp_path / "run.jsonl"
    lines.write_text("".join(json.dumps(r) + "\n" for r in records))
    with pytest.raises(ServoCliError, match=r"run.jsonl:13: no number under the key 'u'"):
        import_json(lines, tmp_path / "b.mcap", time_column="t", position_column="x", voltage_column="u")
    with pytest.raises(ServoCliError, match=r"no voltage column 'volts' \(columns: 't', 'x', 'u'\)"):
        import_json(doc, tmp_path / "c.mcap", time_column="t", position_column="x", voltage_column="volts")
    assert not any(tmp_path.glob("*.mcap"))


WIDE = 500


def _assert_short(text: str, first: str, more: int) -> None:
    assert "\n" not in text and len(text) < 300, (len(text), text[:400])
    assert first in text and f"... and {more} more" in text


def test_500_columns_give_one_short_line(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the file named as given, short: the message's own length is measured
    tmp_path = tmp_path.relative_to(tmp_path)
    names = [f"signal_number_{i}" for i in range(WIDE)]
    src = tmp_path / "wide.csv"
    src.write_text(",".join(names) + "\n" + ",".join("0" for _ in names) + "\n" + ",".join("1" for _ in names) + "\n")
    with pytest.raises(ServoCliError) as err:
        import_csv(src, tmp_path / "a.mcap", time_column="t", position_column="x", voltage_column="u")
    _assert_short(str(err.value), "'signal_number_9'", WIDE - 10)
    doc = tmp_path / "wide.json"
    doc.write_text(json.dumps([dict.fromkeys(names, 0.0), dict.fromkeys(names, 1.0)]))
    with pytest.raises(ServoCliError) as err:
        import_json(doc, tmp_path / "b.mcap", time_column="t", position_column="x", voltage_column="u")
    _assert_short(str(err.value), "'signal_number_9'", WIDE - 10)
    keys = tmp_path / "keys.json"  # no array of records: the document's first 10 keys and a count
    keys.write_text(json.dumps({n: 1.0 for n in names}))
    with pytest.raises(ServoCliError) as err:
        import_json(keys, tmp_path / "c.mcap", time_column="t", position_column="x", voltage_column="u")
    _assert_short(str(err.value), "no array of records", WIDE - 10)


def test_a_json_document_read_as_csv_gives_one_short_line(tmp_path, capsys):
    """The issue's case: a JSON document imported as a CSV listed the whole file as column names."""
    src = tmp_path / "run.txt"
    src.write_text(json.dumps({"entries": [{"t": i * 1e-3, "x": 0.0, "u": 0.0} for i in range(3000)]}))
    code = main(["import", str(src), "--time", "t", "--position", "x", "--voltage", "u", "-o", str(tmp_path / "a.mcap")])
    err = capsys.readouterr().err
    assert code != 0 and err.count("\n") == 1 and len(err) < 400, err[:500]


def test_cli_json(tmp_path, capsys):
    t, x, u = _signals()
    src = tmp_path / "run.json"
    src.write_text(json.dumps({"data": {"samples": [{"t": a, "drive": {"pos": b, "u": c}}
                                                    for a, b, c in zip(t, x, u)]}}))
    out = tmp_path / "a.mcap"
    code = main(["import", str(src), "--records", "data.samples", "--time", "t", "--position", "drive.pos",
                 "--voltage", "drive.u", "--units", "rotary", "-o", str(out)])
    assert code == 0, capsys.readouterr().err
    assert f"{N} samples at 500 Hz" in capsys.readouterr().out
    meta = _check_log(out, t, x, u)
    assert meta["axis_units"] == "rotary"
    code = main(["import", str(src), "--records", "data", "--time", "t", "--position", "drive.pos",
                 "--voltage", "drive.u", "-o", str(tmp_path / "b.mcap")])
    err = capsys.readouterr().err
    assert code != 0 and "--records 'data' is a JSON dict, not an array of records" in err
    (tmp_path / "x.csv").write_text("t,x,u\n0,0,0\n")
    code = main(["import", str(tmp_path / "x.csv"), "--records", "a", "--time", "t", "--position", "x", "--voltage",
                 "u", "-o", str(tmp_path / "c.mcap")])
    assert code == 2 and "--records names the array of records of a JSON document" in capsys.readouterr().err


@pytest.mark.parametrize("lines", [False, True])
def test_reference_loop_and_injection_columns(tmp_path, capsys, lines):
    """--reference, --loop-kp/--loop-kv and --loop-injection on JSON (a document or JSON Lines):
    /reference and /loop_injection hold the keys' numbers at the /drive times, the metadata the
    loop."""
    t, x, u = _signals()
    r = 0.9 * x
    j = np.where(np.arange(N) % 50 < 25, 0.5, 0.0)
    rows = [{"t": a, "s": {"x": b, "u": c, "r": d, "j": e}} for a, b, c, d, e in zip(t, x, u, r, j)]
    src = tmp_path / ("run.jsonl" if lines else "run.json")
    src.write_text("\n".join(json.dumps(row) for row in rows) if lines else json.dumps(rows))
    out = tmp_path / "a.mcap"
    code = main(["import", str(src), "--time", "t", "--position", "s.x", "--voltage", "s.u", "--reference", "s.r",
                 "--loop-kp", "40", "--loop-kv", "3", "--loop-injection", "s.j", "--position-scale", "1e-3",
                 "-o", str(out)])
    assert code == 0, capsys.readouterr().err
    assert "injection /loop_injection:voltage" in capsys.readouterr().out
    meta = _check_log(out, t, x, u, scale=1e-3)
    assert meta["reference_topic"] == "/reference:position" and float(meta["loop_kp"]) == 40.0
    assert meta["loop_injection_topic"] == "/loop_injection:voltage"
    with LogReader(out) as reader:
        data = reader.read_all([topics.REFERENCE_TOPIC, topics.LOOP_INJECTION_TOPIC])
    np.testing.assert_allclose(data[topics.REFERENCE_TOPIC]["position"], r * 1e-3, rtol=0, atol=1e-18)
    np.testing.assert_array_equal(data[topics.LOOP_INJECTION_TOPIC]["voltage"], j)
    code = main(["import", str(src), "--time", "t", "--position", "s.x", "--voltage", "s.u",
                 "--loop-injection", "s.j", "-o", str(tmp_path / "b.mcap")])
    assert code == 2 and "--loop-injection needs the loop" in capsys.readouterr().err
