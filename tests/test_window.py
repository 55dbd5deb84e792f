"""``--start``/``--end``: a time window of replay, plot and import, checked against the log cut
independently (numpy masks on the log's own times, a cut log written with LogWriter, the chain
run from scratch on the cut arrays); the bounds at exact sample times; and the one-line errors
(bad windows, a topic without messages, a missing field)."""
from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

import servo_cli as su
from servo_cli.cli.app import main
from servo_cli.log import LogReader, LogWriter, topics
from servo_cli.log.importers import import_arrays
from servo_cli.log.window import TimeWindow
from servo_cli.replay.pipeline import ReplayOptions, replay, replay_arrays
from servo_cli.replay.plots import PlotOptions, read_recorded, read_replay_output
from servo_cli.sim.simulation_log import simulate_to_log

DRIVE = su.SCENARIOS["drive-10khz"].replace(duration=0.5)
META_1KHZ = {"sample_time": "0.001", "position_topic": "/drive:position", "voltage_topic": "/drive:voltage",
             "a": "-123.0", "b": "0.69", "k": "0.01", "p": "100.0", "L": "100.0", "sigma": "35.0", "smo_k": "0.01"}


def invoke(*args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def one_line_error(result, *fragments):
    """Exit 1, exactly one ``error:`` line on stderr naming every fragment, no traceback."""
    code, _, err = result
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 1, (code, err)
    assert "Traceback" not in err and len(lines) == 1 and lines[0].startswith("error: "), err
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    return lines[0]


@pytest.fixture(scope="module")
def drive_log(tmp_path_factory):
    """A 0.5 s, 10 kHz simulation log (truth and estimates included)."""
    path = tmp_path_factory.mktemp("window") / "drive.mcap"
    simulate_to_log(DRIVE, path)
    return path


def _drive_arrays(path):
    with LogReader(path) as reader:
        drive = reader.read_all([topics.DRIVE_TOPIC])[topics.DRIVE_TOPIC]
        meta = dict(reader.metadata[topics.METADATA_NAME])
    return drive, meta


def _write_drive(path, t, x, u, meta):
    with LogWriter(path) as log:
        cid = log.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
        log.add_metadata(topics.METADATA_NAME, meta)
        log.write(np.asarray(t, np.int64), {cid: {"encoder_counts": np.zeros(len(t), np.int64), "position": x,
                                                  "voltage": u}})
    return path


def cut_log(src, dst, start, end):
    """``src``'s /drive samples with start <= t - t0 <= end (numpy on the log's times, t0 its
    first sample), written as a log of their own (no truth topic)."""
    drive, meta = _drive_arrays(src)
    t = drive["log_time"]
    rel = t - t[0]
    keep = (rel >= round(start * 1e9)) & (rel <= round(end * 1e9))
    meta.pop("truth_topic", None)
    _write_drive(dst, t[keep], drive["position"][keep], drive["voltage"][keep], meta)
    return t[keep]


def small_log(path, n=100, meta=None):
    """``n`` samples at exactly 1 ms (log_time i * 1e6 ns)."""
    t = np.arange(n, dtype=np.int64) * 1_000_000
    x = 1e-3 * np.sin(np.arange(n) * 0.05)
    return _write_drive(path, t, x, np.cos(np.arange(n) * 0.03), META_1KHZ if meta is None else meta)


# ------------------------------------------------------------------------------- replay


def test_replay_window_equals_replaying_the_log_cut_independently(drive_log, tmp_path):
    start, end = 0.1234, 0.3456
    kept = cut_log(drive_log, tmp_path / "cut.mcap", start, end)
    windowed = replay(drive_log, ReplayOptions(truth="none", start=start, end=end), keep=True)
    alone = replay(tmp_path / "cut.mcap", ReplayOptions(truth="none"), keep=True)
    assert windowed.samples == alone.samples == len(kept)
    assert np.array_equal(windowed.signals["log_time"], kept)
    for name in su.ESTIMATORS:  # the estimators start at the window's first sample, as on a fresh log
        assert np.array_equal(windowed.signals[name], alone.signals[name]), name
    # the times stay the log's: seconds from its first sample, not from the window's
    t0 = int(_drive_arrays(drive_log)[0]["log_time"][0])
    assert np.array_equal(windowed.signals["time"], (kept - t0) * 1e-9)
    assert windowed.signals["time"][0] == pytest.approx(start, abs=1e-4)
    # --t-min counts from the estimators' start: the same statistics as the cut log's
    assert windowed.estimate_stats == alone.estimate_stats
    assert windowed.duration == pytest.approx(alone.duration, abs=1e-12)
    w = windowed.as_dict()["window"]
    assert w["start"] == start and w["end"] == end and w["log_start_ns"] == 0
    assert w["first"] == pytest.approx(kept[0] * 1e-9) and w["last"] == pytest.approx(kept[-1] * 1e-9)


def test_replay_window_equals_the_chain_from_scratch_on_the_cut_arrays(drive_log):
    drive, meta = _drive_arrays(drive_log)
    t = drive["log_time"]
    keep = (t - t[0] >= 200_000_000) & (t - t[0] <= 300_000_000)
    r = replay(drive_log, ReplayOptions(estimators=("uio", "eso"), start=0.2, end=0.3), keep=True)
    params = {k: float(meta[k]) for k in ("a", "b", "k", "p", "L")}
    ref = replay_arrays(drive["position"][keep], drive["voltage"][keep], dt=float(meta["sample_time"]),
                        parameters=params, estimators=("uio", "eso"))
    assert r.samples == int(keep.sum()) == 1001
    for name in ("uio", "eso"):
        np.testing.assert_allclose(r.signals[name], ref[name], rtol=0, atol=1e-12 * np.max(np.abs(ref[name])))


def test_start_zero_without_end_is_the_whole_log(drive_log):
    whole = replay(drive_log, keep=True)
    zero = replay(drive_log, ReplayOptions(start=0.0), keep=True)
    for key in ("log_time", "time", *su.ESTIMATORS):
        assert np.array_equal(whole.signals[key], zero.signals[key]), key
    assert whole.metrics == zero.metrics and whole.estimate_stats == zero.estimate_stats
    assert whole.as_dict()["window"] is None and zero.as_dict()["window"]["start"] == 0.0


@pytest.mark.parametrize("start, end, first, last", [
    (0.010, 0.020, 10, 20),  # samples exactly at both bounds are included
    (0.010000001, 0.020, 11, 20),  # 1 ns after a sample: it is out
    (0.010, 0.019999999, 10, 19),  # 1 ns before a sample: it is out
    (0.0, 0.0005, 0, 0),  # one sample: too few to replay (checked below)
    (0.0905, None, 91, 99),  # to the log's end
])
def test_replay_window_bounds_at_sample_times(tmp_path, start, end, first, last):
    path = small_log(tmp_path / "small.mcap")
    options = ReplayOptions(estimators=("uio",), start=start, end=end)
    if first == last:
        one_line_error(invoke("replay", path, "--estimator", "uio", "--start", start, "--end", end, "-q"),
                       str(path), "too few samples to replay (1;")
        return
    r = replay(path, options, keep=True)
    assert r.signals["log_time"].tolist() == [i * 1_000_000 for i in range(first, last + 1)]


def test_replay_json_and_output_record_the_window(drive_log, tmp_path):
    out = tmp_path / "est.mcap"
    code, text, err = invoke("replay", drive_log, "--estimator", "uio", "--start", "0.25", "--end", "0.3", "--json",
                             "-o", out, "-q")
    assert code == 0, err
    data = json.loads(text)
    assert data["window"]["start"] == 0.25 and data["window"]["end"] == 0.3
    assert data["samples"] == 501
    with LogReader(out) as reader:
        meta = reader.metadata[topics.METADATA_NAME]
        t = reader.read_all([topics.estimate_topic("uio")])[topics.estimate_topic("uio")]["log_time"]
    assert json.loads(meta["replay"])["window"] == {"start": 0.25, "end": 0.3}
    assert t[0] == 250_000_000 and t[-1] == 300_000_000  # the log's own times


def test_window_is_not_read_past_its_end(tmp_path, monkeypatch):
    """The replay stops reading once the position is past the window's end."""
    from servo_cli.log import reader as reader_mod

    n = 20_000
    path = tmp_path / "chunks.mcap"
    with LogWriter(path, chunk_size=16_384) as log:
        cid = log.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
        log.add_metadata(topics.METADATA_NAME, META_1KHZ)
        log.write(np.arange(n, dtype=np.int64) * 1_000_000, {cid: {"encoder_counts": np.zeros(n, np.int64),
                                                                   "position": np.zeros(n), "voltage": np.ones(n)}})

    seen = []
    original = reader_mod.LogReader._decode_segment

    def spy(self, segment, records, plan):
        seen.append(segment.start_time)
        return original(self, segment, records, plan)

    monkeypatch.setattr(reader_mod.LogReader, "_decode_segment", spy)
    replay(path, ReplayOptions(estimators=("uio",), end=2.0))
    early = len(seen)
    seen.clear()
    replay(path, ReplayOptions(estimators=("uio",)))
    assert len(seen) > 10 and early < len(seen) / 2


# ------------------------------------------------------------------------------- errors


@pytest.mark.parametrize("args, fragment", [
    (("--start", "nan"), "invalid --start nan: must be finite and >= 0"),
    (("--start", "inf"), "invalid --start inf"),
    (("--end", "-inf"), "invalid --end -inf"),
    (("--start", "-0.1"), "invalid --start -0.1"),
    (("--start", "0.2", "--end", "0.1"), "--end must be after --start"),
    (("--start", "0.2", "--end", "0.2"), "--end must be after --start"),
    (("--end", "0"), "--end must be after --start"),
])
@pytest.mark.parametrize("command", ["replay", "identify", "plot"])
def test_bad_windows_are_one_line_errors(tmp_path, command, args, fragment):
    path = small_log(tmp_path / "small.mcap")
    extra = ("-o", tmp_path / "p.png") if command == "plot" else ()
    one_line_error(invoke(command, path, *extra, *args), fragment)
    assert not (tmp_path / "p.png").exists()


@pytest.mark.parametrize("command", ["replay", "identify", "plot"])
def test_an_empty_window_names_the_file_and_the_log_length(tmp_path, command):
    path = small_log(tmp_path / "small.mcap")
    extra = ("-o", tmp_path / "p.png") if command == "plot" else ()
    one_line_error(invoke(command, path, *extra, "--start", "5", "--end", "6"), str(path),
                   "the window --start 5 --end 6 holds no sample of /drive:position", "the log lasts 0.099 s")
    # a window between two samples holds none either
    one_line_error(invoke(command, path, *extra, "--start", "0.0101", "--end", "0.0109"), str(path), "holds no sample")


def _two_topic_log(path, empty: str | None, statistics: bool = True):
    """/position and /voltage (JSON, 1 kHz) written by the mcap library; ``empty`` has no message."""
    from mcap.writer import Writer

    with open(path, "wb") as fh:
        w = Writer(fh, use_statistics=statistics)
        w.start()
        s = w.register_schema("S", "jsonschema", b"{}")
        ids = {topic: w.register_channel(topic, "json", s) for topic in ("/position", "/voltage")}
        for i in range(200):
            for topic, cid in ids.items():
                if topic != empty:
                    w.add_message(cid, i * 1_000_000, json.dumps({"x": 1e-3 * np.sin(i * 0.05),
                                                                  "u": float(np.cos(i * 0.03))}).encode(), i * 1_000_000)
        w.finish()
    return path


MAPPING = ("--position", "/position:x", "--voltage", "/voltage:u")


@pytest.mark.parametrize("counted", [True, False])  # from the summary's counts, or found while reading
@pytest.mark.parametrize("empty", ["/position", "/voltage"])
@pytest.mark.parametrize("command", ["replay", "identify", "plot"])
def test_a_topic_without_messages_is_named(tmp_path, monkeypatch, command, empty, counted):
    if not counted:  # a log whose summary has no counts: the reading finds the empty topic
        monkeypatch.setattr("servo_cli.replay.signals.check_has_messages", lambda reader, topic: None)
    path = _two_topic_log(tmp_path / "empty.mcap", empty)
    extra = {"replay": ("--a", "-1", "--b", "1", "--k", "0.01", "--estimator", "uio"), "identify": (),
             "plot": ("-o", tmp_path / "p.png")}[command]
    line = one_line_error(invoke(command, path, *MAPPING, *extra), str(path), f"topic {empty} has no messages")
    assert line == f"error: {path}: topic {empty} has no messages"


@pytest.mark.parametrize("command", ["replay", "identify", "plot"])
def test_a_missing_field_names_the_topic_and_the_field_without_offsets(tmp_path, command):
    extra = {"replay": ("--a", "-1", "--b", "1", "--k", "0.01", "--estimator", "uio"), "identify": (),
             "plot": ("-o", tmp_path / "p.png")}[command]
    foreign = _two_topic_log(tmp_path / "json.mcap", None)
    line = one_line_error(invoke(command, foreign, "--position", "/position:nosuch", "--voltage", "/voltage:u",
                                 *extra), str(foreign), "topic /position", "'nosuch'", "has no field")
    assert "offset" not in line and "byte" not in line and "Chunk" not in line
    fixed = small_log(tmp_path / "small.mcap")
    line = one_line_error(invoke(command, fixed, "--position", "/drive:nosuch", "--voltage", "/drive:voltage", *extra),
                          str(fixed), "topic '/drive'", "nosuch")
    assert "offset" not in line and "byte" not in line


# ------------------------------------------------------------------------------- plot


def test_plot_window_keeps_the_samples_and_the_times_of_the_log(drive_log):
    drive, _ = _drive_arrays(drive_log)
    t = drive["log_time"]
    keep = (t - t[0] >= 100_000_000) & (t - t[0] <= 150_000_000)
    s = read_recorded(str(drive_log), PlotOptions(start=0.1, end=0.15))
    assert np.array_equal(s["log_time"], t[keep])
    assert np.array_equal(s["position"], drive["position"][keep])
    assert s["time"][0] == pytest.approx(0.1, abs=1e-12) and s["time"][-1] == pytest.approx(0.15, abs=1e-12)


def test_plot_window_of_a_replay_output(drive_log, tmp_path):
    out = tmp_path / "est.mcap"
    replay(drive_log, ReplayOptions(estimators=("uio",)), output=out)
    whole = read_replay_output(str(out))
    part = read_replay_output(str(out), TimeWindow(0.2, 0.25))
    keep = (whole["log_time"] >= 200_000_000) & (whole["log_time"] <= 250_000_000)
    assert np.array_equal(part["log_time"], whole["log_time"][keep])
    assert np.array_equal(part["uio"], whole["uio"][keep])
    assert np.array_equal(part["time"], whole["time"][keep])


@pytest.mark.parametrize("args", [("--start", "0.3"), ("--start", "0.1", "--end", "0.2"),
                                  ("--start", "0.1", "--end", "0.4", "--zoom", "0.15", "0.2")])
def test_plot_cli_window_on_each_kind(drive_log, tmp_path, args):
    out = tmp_path / "est.mcap"
    replay(drive_log, ReplayOptions(estimators=("uio",)), output=out)
    for log in (drive_log, out):
        code, text, err = invoke("plot", log, "-o", tmp_path / "f.png", "--force", *args)
        assert code == 0 and (tmp_path / "f.png").stat().st_size > 0, err


# ------------------------------------------------------------------------------- import


def _imported_times(path):
    with LogReader(path) as reader:
        d = reader.read_all([topics.DRIVE_TOPIC])[topics.DRIVE_TOPIC]
        return d["log_time"], d["position"], reader.metadata[topics.METADATA_NAME]


def test_import_arrays_window_writes_the_rows_in_it_with_the_recording_times(tmp_path):
    t = 5.0 + np.arange(1001) * 1e-3  # the recording starts at 5 s
    x = np.sin(t)
    whole = import_arrays(t, x, np.cos(t), tmp_path / "whole.mcap")
    part = import_arrays(t, x, np.cos(t), tmp_path / "part.mcap", window=TimeWindow(0.25, 0.5))
    t_all, x_all, _ = _imported_times(tmp_path / "whole.mcap")
    t_part, x_part, meta = _imported_times(tmp_path / "part.mcap")
    keep = (t_all >= 250_000_000) & (t_all <= 500_000_000)
    assert np.array_equal(t_part, t_all[keep]) and np.array_equal(x_part, x_all[keep])
    assert t_part[0] == 250_000_000 and t_part[-1] == 500_000_000  # both bounds included
    assert float(meta["source_start_time"]) == 5.0
    assert part.samples == 251 and whole.samples == 1001
    assert part.duration == pytest.approx(0.25) and part.window["first"] == pytest.approx(0.25)


def test_import_csv_window_and_bounds(tmp_path):
    csv = tmp_path / "run.csv"
    rows = ["time,pos,u"] + [f"{2.0 + i * 1e-3:.3f},{1e-3 * i:.6f},{0.5:.1f}" for i in range(200)]
    csv.write_text("\n".join(rows) + "\n")
    code, out, err = invoke("import", csv, "--time", "time", "--position", "pos", "--voltage", "u",
                            "-o", tmp_path / "a.mcap", "--start", "0.05", "--end", "0.1")
    assert code == 0, err
    assert "window: 0.05 s to 0.1 s" in out
    t, x, meta = _imported_times(tmp_path / "a.mcap")
    assert t.tolist() == [i * 1_000_000 for i in range(50, 101)]
    np.testing.assert_allclose(x, 1e-3 * np.arange(50, 101), rtol=0, atol=1e-12)
    code, _, err = invoke("import", csv, "--time", "time", "--position", "pos", "--voltage", "u",
                          "-o", tmp_path / "b.mcap", "--start", "0.050001")
    assert code == 0, err
    assert _imported_times(tmp_path / "b.mcap")[0][0] == 51_000_000  # a row 1 us before start: out


def test_import_window_errors_name_the_file(tmp_path):
    csv = tmp_path / "run.csv"
    csv.write_text("time,pos,u\n" + "".join(f"{i * 1e-3:.3f},0.0,1.0\n" for i in range(100)))
    base = ("import", csv, "--time", "time", "--position", "pos", "--voltage", "u", "-o", tmp_path / "a.mcap")
    one_line_error(invoke(*base, "--start", "1"), str(csv), "the window --start 1 holds no sample of the recording",
                   "the recording lasts 0.099 s")
    one_line_error(invoke(*base, "--start", "nan"), "invalid --start nan")
    one_line_error(invoke(*base, "--start", "0.5", "--end", "0.1"), "--end must be after --start")
    assert not (tmp_path / "a.mcap").exists()


def test_import_window_locates_a_bad_row_by_its_line(tmp_path):
    """Rows skipped before the window still count for the line an error names."""
    csv = tmp_path / "run.csv"
    lines = ["time,pos,u"] + [f"{i * 1e-3:.3f},{'nan' if i == 60 else '0.0'},1.0" for i in range(100)]
    csv.write_text("\n".join(lines) + "\n")
    base = ("import", csv, "--time", "time", "--position", "pos", "--voltage", "u", "-o", tmp_path / "a.mcap")
    one_line_error(invoke(*base, "--start", "0.05"), f"{csv}:62:", "not a finite number")  # line 62: row 60
    assert invoke(*base, "--start", "0.061")[0] == 0  # the bad row is before the window


def test_fleet_rows_record_the_window(drive_log):
    from servo_cli.replay.fleet import summary_row

    r = replay(drive_log, ReplayOptions(estimators=("uio",), start=0.1, end=0.2))
    row = summary_row({**r.as_dict(), "source": str(drive_log)})
    assert (row["window_start"], row["window_end"]) == (0.1, 0.2)
    assert row["window_first"] == pytest.approx(0.1) and row["window_last"] == pytest.approx(0.2)
    assert not any(k.startswith("window") for k in summary_row({**replay(drive_log, ReplayOptions(
        estimators=("uio",))).as_dict(), "source": str(drive_log)}))


def test_import_mat_window(tmp_path):
    scipy_io = pytest.importorskip("scipy.io")
    t = 1.5 + np.arange(500) * 2e-3
    scipy_io.savemat(tmp_path / "run.mat", {"t": t[:, None], "qm": np.sin(t)[:, None], "vir": np.cos(t)[:, None],
                                            "gtau": np.array([[2.0]])})
    code, out, err = invoke("import", tmp_path / "run.mat", "-o", tmp_path / "run.mcap", "--start", "0.1", "--end", "0.2")
    assert code == 0, err
    times, x, meta = _imported_times(tmp_path / "run.mcap")
    assert times.tolist() == [i * 2_000_000 for i in range(50, 101)]  # rows 50..100: 0.1 s and 0.2 s included
    np.testing.assert_array_equal(x, np.sin(t)[50:101])
    assert float(meta["source_start_time"]) == 1.5
