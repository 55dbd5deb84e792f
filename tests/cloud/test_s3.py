"""Fleet logs in object storage (moto's S3 server on loopback): servo-cli replay reads
``s3://`` globs in its workers (process pool, and a Dask cluster of separate processes) and
writes estimates and the fleet summary back to the store; the numbers equal a local replay of
the same files bit for bit; failures (not MCAP, access denied, a missing key, a denied upload)
are rows with their error, and a failed output leaves nothing in the store."""
from __future__ import annotations

import contextlib
import io
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import pyarrow.parquet as pq
import pytest

from servo_cli.cli.app import main
from servo_cli.common import storage
from servo_cli.common.errors import ServoCliError
from servo_cli.common.parallel import ParallelOptions
from servo_cli.replay.many import replay_many
from servo_cli.replay.pipeline import ReplayOptions, replay

from s3server import BUCKET, free_port, wait_for_port

ESTIMATORS = ("uio", "eso")
RUNS = ["runs/emps.mcap", "runs/run_a.mcap", "runs/run_b.mcap"]  # sorted, as the glob expands


def invoke(args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return code, out.getvalue(), err.getvalue()


def local_replay(s3, key):
    """The same log replayed from its local copy: the reference."""
    return replay(s3.local[key], ReplayOptions(estimators=ESTIMATORS), keep=True)


def without(d, *keys):
    return {k: v for k, v in d.items() if k not in keys}


def read_parquet(url):
    with storage.open_input(url) as fh:
        return pq.read_table(fh)


def test_glob_and_paths_on_s3(s3):
    assert storage.expand([f"s3://{BUCKET}/runs/*.mcap"]) == [s3.url(k) for k in RUNS]
    assert storage.expand([f"s3://{BUCKET}/runs/run_?.mcap", s3.url("runs/run_a.mcap")]) == \
        [s3.url("runs/run_a.mcap"), s3.url("runs/run_b.mcap")]
    with pytest.raises(ServoCliError, match="no log matches"):
        storage.expand([f"s3://{BUCKET}/runs/2031-*/*.mcap"])
    assert storage.exists(s3.url("runs/emps.mcap")) and not storage.exists(s3.url("runs/nothing.mcap"))
    assert storage.stem(s3.url("runs/run_a.mcap")) == "run_a"
    # every command that reads a log takes the URL: info too
    code, out, err = invoke(["info", s3.url("runs/run_a.mcap")])
    code_local, out_local, _ = invoke(["info", s3.local["runs/run_a.mcap"]])
    assert code == code_local == 0, err
    assert out.replace(s3.url("runs/run_a.mcap"), "LOG") == out_local.replace(s3.local["runs/run_a.mcap"], "LOG")


def test_remote_reader_reads_the_same_bytes_by_range(s3):
    """The reader on an s3:// URL: the same arrays as on the local copy, fetched with range
    requests (less than the file when one of several topics is read)."""
    from servo_cli.log import LogReader

    key = "runs/run_a.mcap"
    with LogReader(s3.local[key]) as a, LogReader(s3.url(key)) as b:
        assert a.topics == b.topics and a.start_time == b.start_time and a.end_time == b.end_time
        topic = a.topics[0]
        da, db = a.read_all([topic])[topic], b.read_all([topic])[topic]
        assert da.keys() == db.keys()
        for name in da:
            assert np.array_equal(da[name], db[name]) and da[name].dtype == db[name].dtype
        assert b._files[0]._pread is False and a._files[0]._pread is True


@pytest.fixture(scope="module")
def processes_run(s3):
    """servo-cli replay of the s3 glob on the process pool, estimates and summary to s3."""
    code, out, err = invoke(["replay", f"s3://{BUCKET}/runs/*.mcap", "--estimator", ",".join(ESTIMATORS), "--json",
                             "-q", "--backend", "processes", "--workers", "2",
                             "-o", f"s3://{BUCKET}/est/{{stem}}.parquet", "--summary", f"s3://{BUCKET}/summary.parquet"])
    assert code == 0, err
    return json.loads(out)


def test_replay_from_s3_equals_local_bit_for_bit(s3, processes_run):
    docs = processes_run
    assert [d["source"] for d in docs] == [s3.url(k) for k in RUNS]
    # the same replays of the local copies on the same backend: the same summaries, bit for bit
    local_rows, _ = replay_many([s3.local[k] for k in RUNS], ReplayOptions(estimators=ESTIMATORS),
                                parallel=ParallelOptions(backend="processes", workers=2))
    for key, d, local_row in zip(RUNS, docs, local_rows):
        assert without(d, "source", "output") == without(local_row, "source", "output")
        ref = local_replay(s3, key)  # in this process, with the estimates kept
        assert d["samples"] == ref.samples and d["start_time_ns"] == int(ref.signals["log_time"][0])
        assert d["output"] == f"s3://{BUCKET}/est/{storage.stem(key)}.parquet"
        # the estimates in the store are the local replay's, bit for bit
        table = read_parquet(d["output"])
        assert table.column("log_time_ns").to_numpy().tolist() == ref.signals["log_time"].tolist()
        for name in ("time",) + ESTIMATORS:
            got = table.column(name).to_numpy()
            assert got.dtype == np.float64 and np.array_equal(got, ref.signals[name]), name
        if ref.metrics is not None:  # the simulated logs have the true F: error columns
            truth = table.column("truth").to_numpy()
            assert np.array_equal(truth, ref.signals["truth"])
            t = table.column("time").to_numpy()
            for name in ESTIMATORS:
                e = table.column(f"{name}_error").to_numpy()
                assert np.array_equal(e, truth - ref.signals[name])
                w = t >= 0.1
                # the summary's rms, recomputed from the stored column
                assert math.sqrt(np.mean(e[w] ** 2)) == pytest.approx(ref.metrics[name]["rms"], rel=1e-12)
        else:
            assert "truth" not in table.column_names
        meta = json.loads(table.schema.metadata[b"servo_uio"])
        assert meta["source_file"] == os.path.basename(key) and meta["estimators"] == ",".join(ESTIMATORS)
    assert s3.keys("est/") == ["est/emps.parquet", "est/run_a.parquet", "est/run_b.parquet"]


def test_fleet_summary_table_in_s3(s3, processes_run):
    table = read_parquet(f"s3://{BUCKET}/summary.parquet").to_pylist()
    assert [r["source"] for r in table] == [d["source"] for d in processes_run]
    for row, d in zip(table, processes_run):
        assert row["error"] is None
        assert row["samples"] == d["samples"] and row["rate_hz"] == d["rate_hz"]
        assert row["start_time_ns"] == d["start_time_ns"]
        assert row["gaps"] == len(d["gaps"]) and row["bad_spans"] == len(d["rejected"])
        assert row["bad_samples"] == sum(r["samples"] for r in d["rejected"])
        assert row["param_a"] == d["parameters"]["a"] and row["param_k"] == d["parameters"]["k"]
        for name in ESTIMATORS:
            for stat in ("mean", "rms", "min", "max"):
                assert row[f"{name}_{stat}"] == d["estimate_stats"][name][stat]
            if "metrics" in d:
                assert row[f"{name}_error_rms"] == d["metrics"][name]["rms"]
            else:
                assert row[f"{name}_error_rms"] is None  # emps has no true F
    # pandas-free query over the table, as docs/scale.md shows with pandas / DuckDB
    scored = [r for r in table if r["uio_error_rms"] is not None]
    assert len(scored) == 2


def test_failures_are_rows_and_leave_nothing_behind(s3, tmp_path):
    logs = [s3.url("runs/run_a.mcap"), s3.url("bad/broken.mcap"), s3.url("runs/missing.mcap")]
    code, out, err = invoke(["replay", *logs, "--estimator", "uio", "--json", "-q", "--backend", "processes",
                             "--workers", "2", "-o", f"s3://{BUCKET}/failed/{{stem}}.csv",
                             "--summary", str(tmp_path / "failed.csv")])
    assert code == 1 and "2 of 3 logs failed" in err
    docs = json.loads(out)
    assert [d["source"] for d in docs] == logs
    assert "error" not in docs[0] and docs[0]["output"] == f"s3://{BUCKET}/failed/run_a.csv"
    assert "not an MCAP file" in docs[1]["error"]
    assert docs[2]["error"] == f"{logs[2]}: No such file or directory"
    assert s3.keys("failed/") == ["failed/run_a.csv"]  # nothing for the failed logs
    lines = (tmp_path / "failed.csv").read_text().splitlines()
    assert lines[0].startswith("source,output,error,samples") and len(lines) == 4
    assert lines[2].startswith(f"{logs[1]},,") and "not an MCAP file" in lines[2]


def test_access_denied_is_a_row(s3_locked):
    """A log the credentials may not read, and an upload the store refuses: rows with their
    error; no object, no local staging folder left."""
    logs = [s3_locked.url("runs/run_a.mcap"), s3_locked.url("secret/denied.mcap")]
    code, out, err = invoke(["replay", *logs, "--estimator", "uio", "--json", "-q", "--backend", "serial"])
    assert code == 1 and "1 of 2 logs failed" in err
    docs = json.loads(out)
    assert docs[0]["samples"] > 0 and "error" not in docs[0]
    assert docs[1]["source"] == logs[1] and docs[1]["error"].startswith(f"{logs[1]}: Permission denied"), docs[1]
    before = set(os.listdir(tempfile.gettempdir()))
    # --force: no existence check first (moto 5.2 with IAM checks rejects the listing it needs)
    code, out, err = invoke(["replay", logs[0], "--estimator", "uio", "--json", "-q", "--backend", "serial", "--force",
                             "-o", f"s3://{BUCKET}/readonly/{{stem}}.parquet", "--summary",
                             f"s3://{BUCKET}/allowed/summary.csv"])
    assert code == 1 and out, err
    docs = json.loads(out)
    assert docs[0]["error"].startswith(f"s3://{BUCKET}/readonly/run_a.parquet: Permission denied"), docs
    assert not s3_locked.has("readonly/run_a.parquet")
    assert s3_locked.get("allowed/summary.csv").decode().splitlines()[1].startswith(logs[0])
    assert {n for n in set(os.listdir(tempfile.gettempdir())) - before if n.startswith("servo-uio-upload-")} == set()


def test_outputs_in_s3_are_checked_and_atomic(s3):
    log = s3.url("runs/run_a.mcap")
    code, _, err = invoke(["replay", log, "--estimator", "uio", "-q", "-o", s3.url("runs/run_a.mcap")])
    assert code == 1 and "refusing to overwrite the input" in err
    code, _, err = invoke(["replay", log, "--estimator", "uio", "-q", "-o", s3.url("single/run_a.csv")])
    assert code == 0, err
    first = s3.get("single/run_a.csv")
    ref = local_replay(s3, "runs/run_a.mcap")
    rows = np.loadtxt(io.StringIO(first.decode()), delimiter=",", skiprows=1)
    assert np.array_equal(rows[:, 2], ref.signals["uio"])
    code, _, err = invoke(["replay", log, "--estimator", "uio", "-q", "-o", s3.url("single/run_a.csv")])
    assert code == 1 and "exists" in err  # no --force
    with pytest.raises(RuntimeError):
        with storage.open_output(s3.url("single/partial.bin")) as fh:
            fh.write(b"x" * 1000)
            raise RuntimeError("killed half-way")
    assert s3.keys("single/") == ["single/run_a.csv"]


@pytest.fixture
def dask_cluster(s3):
    """``dask scheduler`` + one ``dask worker`` (2 processes), separate processes on loopback;
    the workers get the store's credentials from their environment, as on a real cluster."""
    pytest.importorskip("distributed")
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    scheduler = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                                  "--port", str(port), "--no-dashboard"], **quiet)
    procs = [scheduler]
    try:
        wait_for_port(port, scheduler)
        procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nworkers", "2",
                                       "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard"], **quiet))
        from distributed import Client

        with Client(address, timeout="20s") as client:
            client.wait_for_workers(2, timeout=30)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=3)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_dask_cluster_reads_and_writes_s3_with_the_same_numbers(s3, dask_cluster, processes_run):
    code, out, err = invoke(["replay", f"s3://{BUCKET}/runs/*.mcap", s3.url("bad/broken.mcap"), "--estimator",
                             ",".join(ESTIMATORS), "--json", "-q", "--scheduler", dask_cluster,
                             "-o", f"s3://{BUCKET}/dask/day={{parent}}/{{stem}}.parquet",
                             "--summary", f"s3://{BUCKET}/dask.parquet"])
    assert code == 1 and "1 of 4 logs failed" in err
    docs = json.loads(out)
    assert "not an MCAP file" in docs[3]["error"]
    for d, p in zip(docs[:3], processes_run):
        got, want = read_parquet(d["output"]), read_parquet(p["output"])
        assert got.equals(want)  # the estimates, bit for bit
        assert without(d, "output") == without(p, "output")  # the summaries, bit for bit
    assert docs[0]["output"] == f"s3://{BUCKET}/dask/day=runs/emps.parquet"
    # the hive layout as one dataset: the partition key becomes a column
    import pyarrow.dataset as ds
    import s3fs

    dataset = ds.dataset(f"{BUCKET}/dask", filesystem=s3fs.S3FileSystem(), format="parquet", partitioning="hive")
    table = dataset.to_table(columns=["day", "uio"])
    assert set(table.column("day").to_pylist()) == {"runs"} and table.num_rows == sum(d["samples"] for d in docs[:3])
    summary = read_parquet(f"s3://{BUCKET}/dask.parquet").to_pylist()
    assert [r["source"] for r in summary] == [d["source"] for d in docs] and summary[3]["error"] == docs[3]["error"]


def local_identify_rows(s3):
    """identify() on the local copies of the fleet, in this process: the reference rows."""
    from servo_cli.identify.identify import identify

    return {k: {key: v for key, v in identify(s3.local[k]).as_dict().items() if key != "source"} for k in IDENTIFIED}


@pytest.fixture(scope="module")
def identify_processes_run(s3):
    """servo-cli identify of the s3 glob on the process pool, models and table to s3."""
    code, out, err = invoke(["identify", f"s3://{BUCKET}/runs/*.mcap", s3.url("bad/broken.mcap"), "--json", "-q",
                             "--backend", "processes", "--workers", "2",
                             "-o", f"s3://{BUCKET}/models/{{stem}}.toml",
                             "--summary", f"s3://{BUCKET}/identify.parquet"])
    assert code == 1 and "2 of 4 logs failed" in err, err
    return json.loads(out)


IDENTIFIED = ["runs/emps.mcap", "runs/run_b.mcap"]  # run_a's load gives b < 0: no model, an error row


def test_identify_from_s3_equals_local_bit_for_bit(s3, identify_processes_run):
    from servo_cli.common.model_file import read_model
    from servo_cli.identify.identify import identify

    rows = identify_processes_run
    local = local_identify_rows(s3)
    assert [r["source"] for r in rows] == [s3.url(k) for k in RUNS] + [s3.url("bad/broken.mcap")]
    assert "not an MCAP file" in rows[3]["error"]
    assert rows[1]["error"] == f"{s3.url('runs/run_a.mcap')}: the identified model is not written: [plant] b = " \
        f"{identify(s3.local['runs/run_a.mcap']).parameters['b']!r} must be > 0 (a mass)"
    for key, row in ((k, r) for k, r in zip(RUNS, rows) if k in IDENTIFIED):
        got = without(row, "source", "output", "start_time_ns", "window")
        assert json.dumps(got, sort_keys=True) == json.dumps(local[key], sort_keys=True)
        assert row["window"] is None  # the whole log (no --start/--end)
        assert row["output"] == f"s3://{BUCKET}/models/{storage.stem(key)}.toml"
        with tempfile.TemporaryDirectory() as folder:
            path = os.path.join(folder, "m.toml")
            with open(path, "wb") as fh:
                fh.write(s3.get(f"models/{storage.stem(key)}.toml"))
            assert read_model(path)["plant"]["b"] == local[key]["parameters"]["b"]
    assert s3.keys("models/") == [f"models/{storage.stem(k)}.toml" for k in IDENTIFIED]  # none for the failed logs
    table = read_parquet(f"s3://{BUCKET}/identify.parquet").to_pylist()
    assert {r["source"] for r in table} == {r["source"] for r in rows} and table[-1]["error"] == rows[3]["error"]
    for r in table[:2]:
        row = next(x for x in rows if x["source"] == r["source"])
        assert r["parameters_b"] == row["parameters"]["b"] and r["start_time_ns"] == row["start_time_ns"]


def test_identify_on_a_dask_cluster_from_s3(s3, dask_cluster, identify_processes_run):
    code, out, err = invoke(["identify", f"s3://{BUCKET}/runs/*.mcap", "--json", "-q", "--scheduler", dask_cluster,
                             "-o", f"s3://{BUCKET}/dask-models/{{stem}}.toml"])
    assert code == 1 and "1 of 3 logs failed" in err, err
    docs = json.loads(out)
    for d, p in zip(docs, identify_processes_run):
        if p.get("error") is not None:
            assert d["error"] == p["error"]
            continue
        assert without(d, "output") == without(p, "output")  # bit for bit
        assert s3.get(d["output"].split(f"s3://{BUCKET}/", 1)[1]) == s3.get(p["output"].split(f"s3://{BUCKET}/", 1)[1])


def test_every_command_reads_and_writes_urls(s3, tmp_path):
    """simulate, import (source and log), plot, identify and info on s3:// paths: the same
    bytes as the local commands; a bad source names the URL; nothing left in the store on failure."""
    code, _, err = invoke(["simulate", "--duration", "0.05", "--quiet", "-o", s3.url("cmd/sim.mcap")])
    assert code == 0, err
    local_sim = tmp_path / "sim.mcap"
    assert invoke(["simulate", "--duration", "0.05", "--quiet", "-o", str(local_sim)])[0] == 0
    assert s3.get("cmd/sim.mcap") == local_sim.read_bytes()  # deterministic: the same log
    csv_text = "Time;Position;Voltage\nms;mm;V\n" + "".join(
        f"{i},0;{0.01 * i:.3f}".replace(".", ",") + f";{i % 7},5\n" for i in range(200))
    s3.client.put_object(Bucket=BUCKET, Key="cmd/scope.csv", Body=csv_text.encode("cp1252"))
    (tmp_path / "scope.csv").write_bytes(csv_text.encode("cp1252"))
    args = ["--time", "Time", "--position", "Position", "--position-scale", "1e-3", "--voltage", "Voltage"]
    code, _, err = invoke(["import", s3.url("cmd/scope.csv"), *args, "-o", s3.url("cmd/scope.mcap")])
    assert code == 0, err
    assert invoke(["import", str(tmp_path / "scope.csv"), *args, "-o", str(tmp_path / "scope.mcap")])[0] == 0
    assert s3.get("cmd/scope.mcap") == (tmp_path / "scope.mcap").read_bytes()
    bad = csv_text.replace("3,0;0,030;3,5", "3,0;0,030;x", 1)
    assert bad != csv_text
    s3.client.put_object(Bucket=BUCKET, Key="cmd/bad.csv", Body=bad.encode("cp1252"))
    code, _, err = invoke(["import", s3.url("cmd/bad.csv"), *args, "-o", s3.url("cmd/bad.mcap")])
    assert code == 1 and err.startswith(f"error: {s3.url('cmd/bad.csv')}:") and "servo-uio-download" not in err, err
    assert not s3.has("cmd/bad.mcap")
    code, _, err = invoke(["plot", s3.url("cmd/sim.mcap"), "-o", s3.url("cmd/sim.png")])
    assert code == 0, err
    assert s3.get("cmd/sim.png")[:8] == b"\x89PNG\r\n\x1a\n"
    code, _, err = invoke(["identify", s3.url("runs/emps.mcap"), "-o", s3.url("cmd/emps.toml")])
    assert code == 0, err
    code, _, _ = invoke(["identify", s3.local["runs/emps.mcap"], "-o", str(tmp_path / "emps.toml")])
    assert code == 0
    assert s3.get("cmd/emps.toml").replace(b"runs/emps.mcap", b"X") == \
        (tmp_path / "emps.toml").read_bytes().replace(b"runs/emps.mcap", b"X")
