"""``identify --start/--end``: the fit on a window equals the fit on the log cut independently
(the filters start at the window's first sample); the JSON records the window."""
from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

from servo_cli.cli.app import main
from servo_cli.identify.identify import IdentifyOptions, identify
from servo_cli.log import LogReader, LogWriter, topics


def invoke(*args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def cut(src, dst, start, end):
    """The /drive samples with start <= t - t0 <= end (t0 the first), as a log of their own."""
    with LogReader(src) as reader:
        drive = reader.read_all([topics.DRIVE_TOPIC])[topics.DRIVE_TOPIC]
        meta = reader.metadata[topics.METADATA_NAME]
    t = drive["log_time"]
    keep = (t - t[0] >= round(start * 1e9)) & (t - t[0] <= round(end * 1e9))
    with LogWriter(dst) as log:
        cid = log.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
        log.add_metadata(topics.METADATA_NAME, meta)
        log.write(t[keep], {cid: {k: drive[k][keep] for k in ("encoder_counts", "position", "voltage")}})
    return int(keep.sum())


def test_identify_window_equals_identifying_the_cut_log(coulomb_log, tmp_path):
    path, _ = coulomb_log
    n = cut(path, tmp_path / "cut.mcap", 0.3, 1.55)
    windowed = identify(path, IdentifyOptions(start=0.3, end=1.55))
    alone = identify(tmp_path / "cut.mcap", IdentifyOptions())
    whole = identify(path, IdentifyOptions())
    assert windowed.samples == alone.samples == n < whole.samples
    assert windowed.samples_used == alone.samples_used and windowed.blocks == alone.blocks
    for name, value in alone.parameters.items():
        assert windowed.parameters[name] == pytest.approx(value, rel=1e-12, abs=1e-12), name
        assert windowed.stderr[name] == pytest.approx(alone.stderr[name], rel=1e-9), name
    assert windowed.parameters["b"] != whole.parameters["b"]  # another stretch of the log: another fit


def test_identify_json_records_the_window(coulomb_log):
    path, _ = coulomb_log
    code, out, err = invoke("identify", path, "--start", "0.5", "--end", "1.5", "--json", "-q")
    assert code == 0, err
    data = json.loads(out)
    assert data["window"] == {"start": 0.5, "end": 1.5}
    assert data["fit"]["samples"] == 10001  # 1 s at 10 kHz, both ends included
    code, out, err = invoke("identify", path, "--json", "-q")
    assert code == 0 and json.loads(out)["window"] is None, err
    code, out, err = invoke("identify", path, "--start", "0.5", "-q")
    assert code == 0 and "window: --start 0.5" in out, err


def test_identify_start_zero_is_the_whole_log(coulomb_log):
    path, _ = coulomb_log
    whole, zero = identify(path), identify(path, IdentifyOptions(start=0.0))
    assert whole.parameters == zero.parameters and whole.samples == zero.samples


def test_identify_too_short_window_is_one_line(coulomb_log):
    path, _ = coulomb_log
    code, _, err = invoke("identify", path, "--start", "0.5", "--end", "0.51", "-q")
    lines = err.strip().splitlines()
    assert code == 1 and len(lines) == 1 and "too short to identify" in lines[0] and str(path) in lines[0]
    assert "Traceback" not in err
