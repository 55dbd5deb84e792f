"""The execution backend (servo_cli.common.parallel) and multi-log replay: every backend gives the same
results in the tasks' order, a running Dask cluster is used through --scheduler, failures are
clear."""
from __future__ import annotations

import contextlib
import io
import json
import logging
import shutil

import pytest

import servo_cli as su
import servo_cli.log as su_log
from servo_cli.common import parallel
from servo_cli.cli.app import cli, main
from servo_cli.cli.replay import replay_command
from servo_cli.cli.sweep import sweep_command
from servo_cli.common.errors import ServoCliError
from servo_cli.common.parallel import ParallelOptions, run_tasks
from servo_cli.replay.pipeline import ReplayOptions, replay
from servo_cli.sim.simulation_log import simulate_to_log
from servo_cli.tune.sweep import SweepSpec, parse_grid, sweep

HAVE_DASK = parallel.have_dask()
needs_dask = pytest.mark.skipif(not HAVE_DASK, reason='Dask is not installed (pip install "servo-uio[dask]")')


def invoke(args):
    """Runs the CLI as `servo-cli` does (one-line errors, exit codes 0/1/2)."""
    if "sweep" not in cli.commands:  # until the lead registers it in servo_cli/cli.py
        cli.add_command(sweep_command, name="sweep")
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(args))
    return code, out.getvalue(), err.getvalue()


def approx_tree(obj):
    """pytest.approx through nested dicts and lists."""
    if isinstance(obj, dict):
        return {k: approx_tree(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [approx_tree(v) for v in obj]
    if isinstance(obj, float):
        return pytest.approx(obj, rel=1e-12, abs=1e-300)
    return obj


def square(x):
    return x * x


def fail_on_three(x):
    if x == 3:
        raise ServoCliError("task 3 failed")
    return x


BACKENDS = ["serial", "processes"] + (["dask"] if HAVE_DASK else [])


@pytest.mark.parametrize("backend", BACKENDS)
def test_results_come_back_in_order(backend):
    done = []
    results, info = run_tasks(square, list(range(7)), ParallelOptions(workers=2, backend=backend), on_done=done.append)
    assert results == [x * x for x in range(7)]
    assert done[-1] == 7 and info.tasks == 7 and info.backend == backend
    assert info.workers == (1 if backend == "serial" else 2)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_failing_task_raises_its_error(backend):
    with pytest.raises(ServoCliError, match="task 3 failed"):
        run_tasks(fail_on_three, list(range(6)), ParallelOptions(workers=2, backend=backend))


def cores_and_prefetch(_):
    return parallel.task_cores()


@pytest.mark.parametrize("backend", ["processes"] + (["dask"] if HAVE_DASK else []))
def test_local_workers_get_their_share_of_the_cores(backend, monkeypatch):
    """A local pool tells each worker its share of the machine (cores // workers): with as many
    workers as cores, one each, and readers in them run without a read-ahead thread."""
    monkeypatch.delenv(parallel.TASK_CORES_ENV, raising=False)
    monkeypatch.setattr(parallel, "default_workers", lambda: 4)  # the parent's view; forked workers keep it
    results, _ = run_tasks(cores_and_prefetch, list(range(4)), ParallelOptions(workers=2, backend=backend))
    assert results == [2, 2, 2, 2]  # set in each worker by the pool (spawned ones included)
    monkeypatch.setenv(parallel.TASK_CORES_ENV, "1")  # the user's setting is divided too
    assert run_tasks(cores_and_prefetch, [0, 1], ParallelOptions(workers=1, backend=backend))[0] == [1, 1]


def test_task_cores_and_the_readers_default(monkeypatch, tmp_path):
    from servo_cli.log import LogReader

    path = tmp_path / "a.mcap"
    simulate_to_log(su.SCENARIOS["drive-10khz"].replace(duration=0.01), path)
    monkeypatch.setenv(parallel.TASK_CORES_ENV, "1")
    assert parallel.task_cores() == 1
    with LogReader(path) as r:
        assert r.prefetch is False
    monkeypatch.setenv(parallel.TASK_CORES_ENV, "3")
    assert parallel.task_cores() == 3
    with LogReader(path) as r, LogReader(path, prefetch=False) as q:
        assert r.prefetch is True and q.prefetch is False
    for junk in ("", "x", "0"):
        monkeypatch.setenv(parallel.TASK_CORES_ENV, junk)
        assert parallel.task_cores() == (1 if junk == "0" else parallel.default_workers())


def test_backend_choice_and_bad_options(monkeypatch):
    assert parallel.resolve_backend(ParallelOptions()) == ("dask" if HAVE_DASK else "processes")
    with pytest.raises(ServoCliError, match="workers"):
        parallel.resolve_backend(ParallelOptions(workers=0))
    with pytest.raises(ServoCliError, match="unknown backend"):
        parallel.resolve_backend(ParallelOptions(backend="mpi"))
    with pytest.raises(ServoCliError, match="needs the dask backend"):
        parallel.resolve_backend(ParallelOptions(scheduler="tcp://127.0.0.1:1", backend="processes"))
    # without Dask: auto falls back to the process pool, and asking for Dask says how to get it
    monkeypatch.setattr(parallel, "have_dask", lambda: False)
    assert parallel.resolve_backend(ParallelOptions()) == "processes"
    with pytest.raises(ServoCliError, match=r"servo-uio\[dask\]"):
        parallel.resolve_backend(ParallelOptions(backend="dask"))
    with pytest.raises(ServoCliError, match=r"servo-uio\[dask\]"):
        parallel.resolve_backend(ParallelOptions(scheduler="tcp://127.0.0.1:8786"))


SMALL = su.SCENARIOS["drive-10khz"].replace(duration=0.3)


def small_spec():
    return SweepSpec(grids={"k": parse_grid("2e-4:2e-3:4log")}, scenario=SMALL, t_min=0.1)


def test_sweep_same_numbers_on_every_backend_and_worker_count():
    """1 and 2 workers, with and without Dask: identical numbers (the same runs, in order)."""
    ref = sweep(small_spec(), ParallelOptions(backend="serial"), recommend=False)
    runs = [ParallelOptions(workers=1, backend="processes"), ParallelOptions(workers=2, backend="processes")]
    if HAVE_DASK:
        runs += [ParallelOptions(workers=1, backend="dask"), ParallelOptions(workers=2, backend="dask")]
    for opts in runs:
        got = sweep(small_spec(), opts, recommend=False)
        assert got.points == ref.points, opts
        assert got.run.workers == opts.workers
    # and the numbers are those of a plain simulation
    sc = SMALL.replace(k=2e-4, L=5e3, p=5e3, smo_k=2e-4)
    m = su.simulate(sc).metrics(0.1)
    assert ref.points[0]["estimators"]["uio"]["rms"] == pytest.approx(m.estimators["uio"].rms, rel=1e-12)


@needs_dask
def test_scheduler_address_uses_a_running_cluster():
    """--scheduler tcp://HOST:PORT: the cluster is used as it is (here one started on loopback)."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None,
                      scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}, silence_logs=logging.ERROR) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        results, info = run_tasks(square, [1, 2, 3], ParallelOptions(scheduler=address))
        assert results == [1, 4, 9] and info.where == address and info.workers == 2
        code, out, err = invoke(["sweep", "--scenario", "drive-10khz", "--duration", "0.3", "--k", "2e-4:2e-3:4log",
                                 "--scheduler", address, "--json", "-q"])
        assert code == 0, err
        doc = json.loads(out)
        assert doc["run"]["where"] == address
    ref = sweep(small_spec(), ParallelOptions(backend="serial"), recommend=False)
    assert [p["estimators"] for p in doc["points"]] == json.loads(json.dumps([p["estimators"] for p in ref.points]))


@needs_dask
def test_unreachable_scheduler_is_a_clear_error():
    with pytest.raises(ServoCliError, match="cannot reach the Dask scheduler at tcp://127.0.0.1:9"):
        run_tasks(square, [1], ParallelOptions(scheduler="tcp://127.0.0.1:9", connect_timeout=1.0))


# ------------------------------------------------------------------------------------------
# Multi-log replay

@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("multi")
    a = folder / "run_a.mcap"
    b = folder / "run_b.mcap"
    simulate_to_log(SMALL, a)
    simulate_to_log(SMALL.replace(encoder_resolution=1e-6, k=5e-4), b)
    shutil.copy("logs/emps.mcap", folder / "emps.mcap")
    return folder


def test_one_log_keeps_its_single_summary(logs):
    code, out, err = invoke(["replay", str(logs / "run_a.mcap"), "--json", "-q"])
    assert code == 0, err
    doc = json.loads(out)
    assert isinstance(doc, dict) and doc["samples"] == SMALL.samples
    code, out, _ = invoke(["replay", str(logs / "run_a.mcap"), "-q"])
    assert out.startswith(f"{logs / 'run_a.mcap'}: {SMALL.samples} samples")


@pytest.mark.parametrize("backend", ["processes"] + (["dask"] if HAVE_DASK else []))
def test_many_logs_one_row_each_as_a_single_replay(logs, backend, tmp_path):
    pattern = str(logs / "run_*.mcap")  # expanded by servo-cli (as when quoted in a shell)
    out_pattern = str(tmp_path / "{stem}.csv")
    code, out, err = invoke(["replay", pattern, str(logs / "emps.mcap"), "--estimator", "uio", "--json", "-q",
                             "--backend", backend, "--workers", "2", "-o", out_pattern])
    assert code == 0, err
    docs = json.loads(out)
    assert [d["source"] for d in docs] == [str(logs / "run_a.mcap"), str(logs / "run_b.mcap"), str(logs / "emps.mcap")]
    for d in docs:
        single = replay(d["source"], ReplayOptions(estimators=("uio",))).as_dict()
        # the same summary, to the last bits of a BLAS dot product (its order may follow alignment)
        assert approx_tree({k: v for k, v in d.items() if k not in ("output", "start_time_ns")}) == \
            {k: v for k, v in single.items() if k != "output"}
        # and where the log starts: its first replayed sample's log time (these logs' first message)
        with su_log.LogReader(d["source"]) as reader:
            assert d["start_time_ns"] == reader.start_time
    assert sorted(p.name for p in tmp_path.iterdir()) == ["emps.csv", "run_a.csv", "run_b.csv"]
    # the table: one row per log, the error against the truth where the log has it
    code, out, err = invoke(["replay", pattern, str(logs / "emps.mcap"), "--estimator", "uio", "-q",
                             "--backend", backend])
    assert code == 0, err
    rows = [line for line in out.splitlines() if line.startswith(str(logs))]
    assert len(rows) == 3 and rows[2].rstrip().endswith("-")
    assert f"{docs[0]['metrics']['uio']['rms']:.4f}" in rows[0]


def test_many_logs_output_needs_a_pattern_and_failures_are_reported(logs, tmp_path):
    a, b = str(logs / "run_a.mcap"), str(logs / "run_b.mcap")
    code, _, err = invoke(["replay", a, b, "-o", str(tmp_path / "est.csv"), "-q"])
    assert code == 1 and "{stem}" in err
    code, _, err = invoke(["replay", str(logs / "nothing_*.mcap"), "-q"])
    assert code == 1 and "no log matches" in err
    missing = str(tmp_path / "missing.mcap")
    code, out, err = invoke(["replay", a, missing, "--backend", "processes", "-q"])
    assert code == 1 and "1 of 2 logs failed" in err
    assert any(line.startswith(missing) and "error" in line for line in out.splitlines())
    code, out, err = invoke(["replay", a, missing, "--backend", "processes", "-q", "--json"])
    docs = json.loads(out)
    assert code == 1 and "error" in docs[1] and docs[0]["samples"] == SMALL.samples


def test_replay_command_object_is_the_registered_one():
    assert cli.commands["replay"] is replay_command


@needs_dask
def test_embedded_cluster_runs_when_port_8787_is_taken():
    """The scheduler's HTTP endpoints default to port 8787; another cluster on the machine may
    hold it (distributed's fallback then leaks a socket, an error under filterwarnings=error)."""
    import socket

    holder = socket.socket()
    try:
        holder.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            holder.bind(("0.0.0.0", 8787))
            holder.listen(1)
        except OSError:
            pass  # already taken by someone else: the case under test
        results, info = run_tasks(square, [1, 2, 3], ParallelOptions(backend="dask", workers=2))
        assert results == [1, 4, 9] and info.where == "LocalCluster"
    finally:
        holder.close()
