"""The filesystem layer without a server: plain paths and file:// URLs (the built-in open),
fsspec's in-memory filesystem for globbing and staged uploads; the Parquet estimates and the
fleet tables, read back with pyarrow and the csv module; identify over many logs (skipped until
servo_cli.identify.identify exists)."""
from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from servo_cli.common import storage
from servo_cli.common.errors import OutputExistsError, ServoCliError
from servo_cli.common.outputs import check_output
from servo_cli.common.parallel import ParallelOptions
from servo_cli.common.table import flatten, to_arrow, write_table
from servo_cli.log import LogReader
from servo_cli.replay import parquet_output
from servo_cli.replay.fleet import summary_row
from servo_cli.replay.many import output_paths, replay_many
from servo_cli.replay.pipeline import ReplayOptions, replay

from s3server import SMALL


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    from servo_cli.sim.simulation_log import simulate_to_log

    folder = tmp_path_factory.mktemp("storage")
    simulate_to_log(SMALL, folder / "run_a.mcap")
    # no load, a 2 Hz 5 cm stroke: an axis identify finds (run_a's 50 N load gives b < 0)
    simulate_to_log(SMALL.replace(encoder_resolution=1e-6, k=5e-4, load_amplitude=0.0, reference_frequency=2.0,
                                  reference_amplitude=0.05, duration=1.0), folder / "axis.mcap")
    shutil.copy("logs/emps.mcap", folder / "emps.mcap")
    return folder


@pytest.fixture
def memfs():
    fsspec = pytest.importorskip("fsspec")
    fs = fsspec.filesystem("memory")
    fs.store.clear()
    yield fs
    fs.store.clear()


def test_paths_and_urls():
    assert storage.protocol("s3://b/k.mcap") == "s3" and storage.protocol("/tmp/a.mcap") is None
    assert storage.protocol("C:\\logs\\a.mcap") is None  # a drive letter is not a scheme
    assert storage.local_path("file:///tmp/a%20b.mcap") == "/tmp/a b.mcap"
    assert storage.local_path("logs/a.mcap") == "logs/a.mcap" and storage.local_path("gs://b/a.mcap") is None
    assert storage.stem("s3://bucket/runs/2026-01-02/a.b.mcap") == "a.b" and storage.stem("x/run.mcap") == "run"
    assert storage.expand(["https://example.invalid/run.mcap?sig=1"]) == ["https://example.invalid/run.mcap?sig=1"]
    assert storage.same_file("s3://b/x/../a.mcap", "s3://b/a.mcap") and not storage.same_file("s3://b/a", "/b/a")
    with pytest.raises(ServoCliError, match="nosuchproto:.*[Pp]rotocol not known"):
        storage.open_input("nosuchproto://bucket/a.mcap")


def test_file_url_replays_like_the_path(logs):
    path = logs / "run_a.mcap"
    a = replay(path, ReplayOptions(estimators=("uio",))).as_dict()
    b = replay(f"file://{path}", ReplayOptions(estimators=("uio",))).as_dict()
    assert b["source"] == f"file://{path}"
    assert {k: v for k, v in a.items() if k != "source"} == {k: v for k, v in b.items() if k != "source"}
    assert storage.expand([f"file://{logs}/*.mcap"]) == [f"file://{logs}/{n}.mcap" for n in ("axis", "emps", "run_a")]


def test_glob_staging_and_atomic_upload_on_a_filesystem_of_urls(logs, memfs):
    for name in ("2026-01-01/a.mcap", "2026-01-02/b.mcap", "2026-01-02/c.txt", "2025-12-31/z.mcap"):
        memfs.pipe(f"/runs/{name}", b"x")
    assert storage.expand(["memory://runs/2026-*/*.mcap"]) == ["memory:///runs/2026-01-01/a.mcap",
                                                               "memory:///runs/2026-01-02/b.mcap"]
    with pytest.raises(ServoCliError, match="no log matches"):
        storage.expand(["memory://runs/2027-*/*.mcap"])
    with storage.open_output("memory://out/table.bin") as fh:
        fh.write(b"complete")
    assert memfs.cat("/out/table.bin") == b"complete"
    with pytest.raises(RuntimeError):
        with storage.open_output("memory://out/partial.bin") as fh:
            fh.write(b"half")
            raise RuntimeError("failed half-way")
    assert not memfs.exists("/out/partial.bin")
    check_output("memory://out/new.bin", force=False)
    with pytest.raises(OutputExistsError):
        check_output("memory://out/table.bin", force=False)
    check_output("memory://out/table.bin", force=True)
    with pytest.raises(ServoCliError, match="read-only"):
        check_output("https://example.invalid/est.csv", force=True)
    # a replay read from and written to URLs: the same estimates as the local file
    memfs.put_file(str(logs / "run_a.mcap"), "/runs/run_a.mcap")
    rows, _ = replay_many(["memory://runs/run_a.mcap"], ReplayOptions(estimators=("uio",)),
                          ["memory://est/run_a.parquet"], ParallelOptions(backend="serial"))
    ref = replay(logs / "run_a.mcap", ReplayOptions(estimators=("uio",)), keep=True)
    with storage.open_input("memory://est/run_a.parquet") as fh:
        table = pq.read_table(fh)
    assert np.array_equal(table.column("uio").to_numpy(), ref.signals["uio"])
    assert rows[0]["samples"] == ref.samples


def test_parquet_estimates_stream_in_row_groups(logs, tmp_path, monkeypatch):
    monkeypatch.setattr(parquet_output, "ROW_GROUP", 1000)
    out = tmp_path / "est.parquet"
    res = replay(logs / "run_a.mcap", ReplayOptions(estimators=("uio", "ndo")), output=out, keep=True)
    meta = pq.ParquetFile(out).metadata
    assert meta.num_rows == res.samples and meta.num_row_groups >= res.samples // 2000
    table = pq.read_table(out)
    assert table.column_names == ["time", "log_time_ns", "uio", "ndo", "truth", "uio_error", "ndo_error"]
    for name in ("time", "uio", "ndo", "truth"):
        assert np.array_equal(table.column(name).to_numpy(), res.signals[name])
    err = table.column("uio_error").to_numpy()
    w = table.column("time").to_numpy() >= 0.1
    assert math.sqrt(np.mean(err[w] ** 2)) == pytest.approx(res.metrics["uio"]["rms"], rel=1e-12)
    assert json.loads(table.schema.metadata[b"servo_uio"])["estimators"] == "uio,ndo"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["est.parquet"]  # no temporary left
    # a log without the true F: no truth columns; a failed replay: no file
    table = pq.read_table(replay(logs / "emps.mcap", ReplayOptions(estimators=("uio",)),
                                 output=tmp_path / "emps.parquet").output)
    assert table.column_names == ["time", "log_time_ns", "uio"]
    with pytest.raises(ServoCliError):
        replay(logs / "run_a.mcap", ReplayOptions(estimators=("uio",), position="/nothing:position"),
               output=tmp_path / "bad.parquet")
    assert not (tmp_path / "bad.parquet").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["emps.parquet", "est.parquet"]


def test_tables_parquet_and_csv(tmp_path):
    rows = [{"source": "a", "n": 3, "x": 0.1, "ok": True, "error": None},
            {"source": "b", "error": "b: not an MCAP file"},
            {"source": "c", "n": 4, "x": 1 / 3, "ok": False, "error": None, "extra": [1, 2]}]
    write_table(rows, str(tmp_path / "t.parquet"))
    back = pq.read_table(tmp_path / "t.parquet")
    assert back.column_names == ["source", "n", "x", "ok", "error", "extra"]
    assert [str(f.type) for f in back.schema] == ["string", "int64", "double", "bool", "string", "string"]
    assert back.to_pylist()[1] == {"source": "b", "n": None, "x": None, "ok": None, "error": "b: not an MCAP file",
                                   "extra": None}
    write_table(rows, str(tmp_path / "t.csv"))
    with open(tmp_path / "t.csv", newline="") as fh:
        got = list(csv.DictReader(fh))
    assert float(got[2]["x"]) == 1 / 3 and got[1]["n"] == "" and got[2]["extra"] == "[1, 2]"
    assert flatten({"a": {"b": {"c": 1}}, "d": (1, 2)}) == {"a_b_c": 1, "d": "[1, 2]"}
    assert to_arrow([{"t": 1}, {"t": 2.5}]).column("t").to_pylist() == [1.0, 2.5]
    with pytest.raises(ServoCliError, match="unknown table type"):
        write_table(rows, str(tmp_path / "t.xlsx"))


def test_summary_row_flattens_a_replay(logs):
    res = replay(logs / "run_a.mcap", ReplayOptions(estimators=("uio",)))
    row = summary_row({**res.as_dict(), "start_time_ns": 5})
    assert row["samples"] == res.samples and row["start_time_ns"] == 5 and row["error"] is None
    assert row["uio_rms"] == res.estimate_stats["uio"]["rms"] and row["uio_error_max"] == res.metrics["uio"]["max"]
    assert row["param_k"] == res.parameters["k"] and row["gaps"] == len(res.gaps)
    assert summary_row({"source": "x", "output": None, "error": "boom"}) == {"source": "x", "output": None,
                                                                             "error": "boom"}


def test_output_patterns_for_urls(logs):
    urls = ["s3://b/runs/a.mcap", "s3://b/other/a.mcap"]
    with pytest.raises(ServoCliError, match="would both write"):
        output_paths("memory://est/{stem}.csv", urls, force=True)
    assert output_paths("memory://est/one.csv", urls[:1], force=True) == ["memory://est/one.csv"]
    assert output_paths("memory://est/day={parent}/{stem}.csv", urls, force=True) == \
        ["memory://est/day=runs/a.csv", "memory://est/day=other/a.csv"]
    assert output_paths(str(logs / "{parent}-{stem}.csv"), [str(logs / "run_a.mcap")], force=False) == \
        [str(logs / f"{logs.name}-run_a.csv")]


def test_identify_many_on_the_fleet(logs, tmp_path):
    """One model file per log and the fleet's parameter table: the same numbers as identify
    alone; a log that fails (missing, or a model no reader would accept) is a row with its
    error and writes no model."""
    from servo_cli.common.model_file import read_model
    from servo_cli.identify import fleet
    from servo_cli.identify.identify import identify
    from servo_cli.identify.model_output import model_text

    names = ["axis", "emps", "run_a", "missing"]
    paths = [str(logs / f"{n}.mcap") for n in names[:3]] + [str(tmp_path / "missing.mcap")]
    outs = [str(tmp_path / f"{n}.toml") for n in names]
    rows, info = fleet.identify_many(paths, None, outs, ParallelOptions(backend="processes", workers=2))
    assert info.tasks == 4
    assert "missing.mcap" in rows[3]["error"]
    b = identify(paths[2]).parameters["b"]
    assert b < 0 and rows[2]["error"] == f"{paths[2]}: the identified model is not written: [plant] b = {b!r} must be > 0 (a mass)"
    assert not (tmp_path / "missing.toml").exists() and not (tmp_path / "run_a.toml").exists()
    for path, out, row in zip(paths[:2], outs[:2], rows[:2]):
        alone = identify(path)
        got = {k: v for k, v in row.items() if k not in ("source", "output", "start_time_ns", "window")}
        assert json.dumps(got, sort_keys=True) == json.dumps(
            {k: v for k, v in alone.as_dict().items() if k != "source"}, sort_keys=True)
        assert row["window"] is None  # options None: the whole log
        assert row["source"] == path and row["output"] == out
        with LogReader(path) as reader:
            assert row["start_time_ns"] == reader.start_time
        assert Path(out).read_text() == model_text(alone)
        assert read_model(out)["plant"]["b"] == alone.parameters["b"]
    fleet.write_parameter_table(rows, str(tmp_path / "fleet.parquet"))
    table = pq.read_table(tmp_path / "fleet.parquet").to_pylist()
    by_start = sorted((0, 1), key=lambda i: rows[i]["start_time_ns"])
    assert [r["source"] for r in table[:2]] == [paths[i] for i in by_start]  # the failed logs last
    assert {r["source"] for r in table[2:]} == set(paths[2:]) and all(r["parameters_b"] is None for r in table[2:])
    for r in table[:2]:
        row = rows[paths.index(r["source"])]
        assert r["parameters_b"] == row["parameters"]["b"] and r["stderr_b"] == row["stderr"]["b"]
        assert r["fit_relative_force_error"] == row["fit"]["relative_force_error"]


def test_identify_cli_on_several_logs(logs, tmp_path):
    """servo-cli identify LOG LOG -o '{stem}.toml' --summary: a row each, a model each."""
    import contextlib
    import io

    from servo_cli.cli.app import main

    paths = [str(logs / "emps.mcap"), str(logs / "axis.mcap")]
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["identify", *paths, "-o", str(tmp_path / "{stem}.toml"), "--summary", str(tmp_path / "f.csv"),
                     "--backend", "serial", "--json", "-q"])
    assert code == 0, err.getvalue()
    rows = json.loads(out.getvalue())
    assert [r["source"] for r in rows] == paths and (tmp_path / "emps.toml").exists() and (tmp_path / "axis.toml").exists()
    with open(tmp_path / "f.csv", newline="") as fh:
        assert len(list(csv.DictReader(fh))) == 2
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = main(["identify", *paths, "--plot", str(tmp_path / "p.png")])
    assert code == 2 and "--plot take a single log" in err.getvalue()


def test_summary_of_a_single_log_from_the_cli(logs, tmp_path):
    import contextlib
    import io

    from servo_cli.cli.app import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["replay", str(logs / "run_a.mcap"), "--estimator", "uio", "-q", "--summary",
                     str(tmp_path / "one.parquet")])
    assert code == 0, err.getvalue()
    assert "1 tasks on this process" in out.getvalue()  # one log: no cluster started
    rows = pq.read_table(tmp_path / "one.parquet").to_pylist()
    ref = replay(logs / "run_a.mcap", ReplayOptions(estimators=("uio",)))
    assert len(rows) == 1 and rows[0]["uio_error_rms"] == ref.metrics["uio"]["rms"] and rows[0]["error"] is None
