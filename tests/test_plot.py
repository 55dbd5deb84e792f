"""servo-cli plot on any log: a recorded/imported log, a replay's output, a simulation log."""
from __future__ import annotations

import numpy as np
import pytest

from servo_cli.cli.app import main
from servo_cli.log import LogReader, LogWriter, topics
from servo_cli.replay import ReplayOptions, replay
from servo_cli.replay.output import TRUTH_TOPIC
from servo_cli.replay.plots import PlotOptions, kind_of, read_recorded, read_replay_output

pytest.importorskip("matplotlib")
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A log like an import's: /drive only, with metadata naming it, and a truth topic."""
    path = tmp_path_factory.mktemp("plot") / "rec.mcap"
    n, dt = 3000, 1e-4
    t = np.arange(n) * dt
    x = 0.02 * np.sin(2 * np.pi * 5 * t)
    with LogWriter(path) as log:
        d = log.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
        f = log.add_channel(topics.TRUTH_FORCE_TOPIC, topics.DISTURBANCE)
        log.add_metadata(topics.METADATA_NAME, {
            "position_topic": "/drive:position", "voltage_topic": "/drive:voltage", "voltage_gain": "2.0",
            "truth_topic": "/truth/force:total", "a": "-123", "b": "0.69", "k": "0.001", "sample_time": "1e-4"})
        z = np.zeros(n)
        log.write(np.rint(t * 1e9).astype(np.int64),
                  {d: {"encoder_counts": z.astype(np.int64), "position": x, "voltage": np.cos(t)},
                   f: {"total": 10 * np.sin(t), "friction": z, "ripple": z, "load": z, "position_force": z}})
    return path, t, x


def test_recorded_log_signals_and_figure(recorded, tmp_path, capsys):
    path, t, x = recorded
    assert kind_of(path).name == "recorded"
    s = read_recorded(str(path), PlotOptions())
    np.testing.assert_array_equal(s["position"], x)
    np.testing.assert_allclose(s["voltage"], 2.0 * np.cos(t))  # the plant input: gain applied
    np.testing.assert_allclose(s["truth"], 10 * np.sin(t))
    # display velocity ~ x' (smoothed difference), away from the ends
    v = 0.02 * 2 * np.pi * 5 * np.cos(2 * np.pi * 5 * t)
    inner = slice(20, -20)
    assert np.max(np.abs(s["velocity"][inner] - v[inner])) < 0.01 * np.max(np.abs(v))
    png = tmp_path / "rec.png"
    assert main(["plot", str(path), "-o", str(png)]) == 0
    assert png.read_bytes()[:8] == PNG and "(recorded)" in capsys.readouterr().out


def test_replay_output_with_truth(recorded, tmp_path, capsys):
    path, t, _ = recorded
    out = tmp_path / "est.mcap"
    r = replay(path, ReplayOptions(estimators=("uio", "ndo"), parameters=_params()), output=out, keep=True)
    with LogReader(out) as reader:
        assert TRUTH_TOPIC in reader.topics
    s = read_replay_output(str(out))
    np.testing.assert_array_equal(s["uio"], r.signals["uio"])
    np.testing.assert_allclose(s["truth"], 10 * np.sin(t))
    assert kind_of(out).name == "replay"
    png = tmp_path / "est.png"
    assert main(["plot", str(out), "-o", str(png)]) == 0
    assert png.read_bytes()[:8] == PNG and "(replay)" in capsys.readouterr().out


def _params():
    from servo_cli.replay import ReplayParameters
    return ReplayParameters(L=1000.0)


def test_foreign_log_with_the_mapping(tmp_path, capsys):
    from mcap.writer import Writer
    import json

    path = tmp_path / "foreign.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start()
        s = w.register_schema("S", "jsonschema", b"{}")
        ch = w.register_channel("/axis", "json", s)
        for i in range(500):
            t = 10**9 + i * 1_000_000
            w.add_message(ch, t, json.dumps({"pos": i * 1e-3, "u": 1.0}).encode(), t)
        w.finish()
    png = tmp_path / "f.png"
    assert main(["plot", str(path), "--position", "/axis:pos", "--voltage", "/axis:u", "-o", str(png)]) == 0
    assert png.read_bytes()[:8] == PNG
    s = read_recorded(str(path), PlotOptions(position="/axis:pos", voltage="/axis:u", position_scale=1e-3))
    assert s["velocity"][10:-10] == pytest.approx(1e-3 / 1e-3 * 1e-3)  # 1e-6 m per ms
