"""No-clobber outputs and clean interrupts (docs/errors.md, "Outputs" and "Interrupts"):
the final name is created exclusively at the end (another run that wrote it meanwhile wins,
this run errors and keeps its result as STEM.conflict-PID.EXT); --summary never names an -o
output; SIGINT/SIGTERM exit 130/143 with "interrupted", leave no staging file, and a process
pool's workers die with their client."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from reliability_helpers import cli, drive_log, one_line_error

from servo_cli.common import outputs, publish
from servo_cli.log import LogReader, LogWriter, topics


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """A short /drive log and a 300 000-sample one (its replay takes a few seconds)."""
    d = tmp_path_factory.mktemp("logs")
    return {"short": drive_log(d / "short.mcap", 2000),
            "long": drive_log(d / "long.mcap", 300_000, chunk_size=1 << 20),
            "long2": drive_log(d / "long2.mcap", 300_000, chunk_size=1 << 20)}


def _default_sigint() -> None:
    # A command started in the background of a non-interactive shell (`cmd &`, as a CI script or
    # nohup may run the suite) inherits SIGINT ignored, and exec keeps it so: the child would not
    # see the Ctrl-C these tests send. The CLI rightly leaves an inherited SIG_IGN alone.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _spawn(*args, cwd):
    return subprocess.Popen([sys.executable, "-m", "servo_cli", *map(str, args)], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint)


def _wait_for(pred, timeout=30.0, what="condition"):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return
        time.sleep(0.01)
    pytest.fail(f"timed out waiting for {what}")


def _temps(folder: Path) -> list[Path]:
    return sorted(folder.glob(".*.tmp"))


def _children(pid: int) -> list[int]:
    """The live child processes of ``pid`` (from /proc; psutil is not a dependency)."""
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        fields = stat.rsplit(")", 1)[1].split()
        if int(fields[1]) == pid and fields[0] != "Z":
            out.append(int(entry))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


# ------------------------------------------------------------------ the exclusive final step

def test_atomic_file_does_not_replace_a_name_that_appeared(tmp_path):
    out = tmp_path / "model.toml"
    outputs.check_output(str(out), force=False)
    with pytest.raises(publish.OutputAppearedError) as info:
        with outputs.atomic_file(out, "w") as fh:
            fh.write("mine\n")
            out.write_text("theirs\n")  # another run finished first
    assert out.read_text() == "theirs\n"
    kept = Path(info.value.kept)
    assert kept.name == f"model.conflict-{os.getpid()}.toml" and kept.read_text() == "mine\n"
    assert str(out) in str(info.value) and str(kept) in str(info.value)
    assert _temps(tmp_path) == []


def test_force_replaces_what_appeared(tmp_path):
    out = tmp_path / "model.toml"
    outputs.check_output(str(out), force=True)
    with outputs.atomic_file(out, "w") as fh:
        fh.write("mine\n")
        out.write_text("theirs\n")
    assert out.read_text() == "mine\n" and list(tmp_path.glob("*conflict*")) == []


def test_log_writer_does_not_replace_a_name_that_appeared(tmp_path):
    out = tmp_path / "run.mcap"
    outputs.check_output(str(out), force=False)
    log = LogWriter(out)
    cid = log.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
    import numpy as np

    log.write(np.arange(3, dtype=np.int64), {cid: {"encoder_counts": np.zeros(3, np.int64),
                                                    "position": np.zeros(3), "voltage": np.zeros(3)}})
    out.write_bytes(b"theirs")
    with pytest.raises(publish.OutputAppearedError) as info:
        log.close()
    assert out.read_bytes() == b"theirs"
    with LogReader(info.value.kept) as r:  # this run's log, whole
        assert r.damage is None and r.end_time == 2
    assert _temps(tmp_path) == []


def test_two_concurrent_replays_one_wins_nothing_lost(logs, tmp_path):
    """Run A (long) passes its check and writes; run B (short) starts after A's check, passes
    its own (est.csv is not there yet), finishes first. A must not replace B's est.csv: it
    fails with one line naming the output and keeps its result next to it."""
    a = _spawn("replay", logs["long"], "-o", "est.csv", "-q", cwd=tmp_path)
    _wait_for(lambda: any(p.stat().st_size > 0 for p in tmp_path.glob(".est.csv.*.tmp")), what="A's staging file")
    b = _spawn("replay", logs["short"], "-o", "est.csv", "-q", cwd=tmp_path)
    b_out, b_err = b.communicate(timeout=60)
    assert b.returncode == 0, b_err
    assert a.poll() is None, "A finished before B: the race was not exercised"
    b_bytes = (tmp_path / "est.csv").read_bytes()
    a_out, a_err = a.communicate(timeout=60)
    assert a.returncode == 1 and "wrote" not in a_out
    lines = [line for line in a_err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: est.csv: output appeared"), a_err
    assert (tmp_path / "est.csv").read_bytes() == b_bytes  # B's result, untouched
    kept = list(tmp_path.glob(f"est.conflict-{a.pid}.csv"))
    assert len(kept) == 1 and kept[0].name in lines[0]
    assert len(kept[0].read_text().splitlines()) == 300_001  # A's whole result: header + every sample
    assert _temps(tmp_path) == []


# ------------------------------------------------------------------ --summary against -o

@pytest.mark.parametrize("command", ["replay", "identify"])
def test_summary_equal_to_an_output_is_refused(logs, tmp_path, command):
    r = cli(command, logs["short"], logs["long"], "-o", tmp_path / "{stem}.csv", "--summary", tmp_path / "short.csv",
            "-q")
    one_line_error(r, str(tmp_path / "short.csv"), "-o", "--summary")
    assert list(tmp_path.iterdir()) == []


def test_summary_equal_to_the_single_output_is_refused_even_with_force(logs, tmp_path):
    r = cli("replay", logs["short"], "-o", tmp_path / "s.csv", "--summary", tmp_path / "s.csv", "--force", "-q")
    one_line_error(r, "s.csv", "-o", "--summary")
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ interrupts

@pytest.mark.parametrize("sig, code, message", [(signal.SIGINT, 130, "interrupted"),
                                                (signal.SIGTERM, 143, "interrupted (SIGTERM)")])
def test_interrupted_replay_exits_cleanly(logs, tmp_path, sig, code, message):
    proc = _spawn("replay", logs["long"], "-o", "est.csv", "-q", cwd=tmp_path)
    _wait_for(lambda: any(p.stat().st_size > 0 for p in tmp_path.glob(".est.csv.*.tmp")), what="staging file")
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == code, err
    assert [line for line in err.splitlines() if line.strip()] == [message]
    assert list(tmp_path.iterdir()) == []  # no output, no staging file


def test_interrupted_pool_stops_its_workers(logs, tmp_path):
    """SIGINT to the client alone (not its process group): the workers are stopped, their
    staging files removed, and no worker outlives the client."""
    (tmp_path / "est").mkdir()
    proc = _spawn("replay", logs["long"], logs["long2"], "--backend", "processes", "--workers", "2",
                  "-o", tmp_path / "est" / "{stem}.csv", "-q", cwd=tmp_path)
    _wait_for(lambda: sum(p.stat().st_size > 0 for p in (tmp_path / "est").glob(".*.tmp")) >= 2,
              what="both workers' staging files")
    workers = _children(proc.pid)
    assert len(workers) >= 2
    os.kill(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert [line for line in err.splitlines() if line.strip()] == ["interrupted"]
    _wait_for(lambda: not any(_alive(w) for w in workers), timeout=5, what="the workers to end")
    assert list((tmp_path / "est").iterdir()) == []


def test_pool_workers_die_with_a_killed_client(logs, tmp_path):
    """SIGKILL of the client (no clean-up possible there): the workers get SIGTERM from the
    kernel (PR_SET_PDEATHSIG), unwind, and remove their staging files."""
    (tmp_path / "est").mkdir()
    proc = _spawn("replay", logs["long"], logs["long2"], "--backend", "processes", "--workers", "2",
                  "-o", tmp_path / "est" / "{stem}.csv", "-q", cwd=tmp_path)
    _wait_for(lambda: sum(p.stat().st_size > 0 for p in (tmp_path / "est").glob(".*.tmp")) >= 2,
              what="both workers' staging files")
    workers = _children(proc.pid)
    proc.kill()
    proc.communicate(timeout=30)
    _wait_for(lambda: not any(_alive(w) for w in workers), timeout=10, what="the workers to end")
    assert list((tmp_path / "est").iterdir()) == []
