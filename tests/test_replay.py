"""servo-cli replay: simulated logs reproduce the online estimates, other writers' logs replay
with the mapping options, outputs agree, the noise follows its prediction, errors are clear."""
from __future__ import annotations

import json

import numpy as np
import pytest

import servo_cli as su
from servo_cli.cli.app import main
from servo_cli.replay.pipeline import ReplayOptions, replay, replay_arrays
from servo_cli.sim.simulation_log import simulate_to_log

DRIVE = su.SCENARIOS["drive-10khz"].replace(duration=0.5)


@pytest.fixture(scope="module")
def drive_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("replay") / "drive.mcap"
    result = simulate_to_log(DRIVE, path)
    return path, result


def test_velocity_form_reproduces_the_online_estimates(drive_log):
    path, online = drive_log
    r = replay(path, ReplayOptions(uio_form="velocity"), keep=True)
    assert r.samples == DRIVE.samples
    assert r.rate_hz == pytest.approx(1e4)
    for name in su.ESTIMATORS:
        scale = np.max(np.abs(online.signals[name]))
        np.testing.assert_allclose(r.signals[name], online.signals[name], rtol=0, atol=1e-11 * scale)
    # and the replay scores them against the truth as simulate does
    m = online.metrics(0.1).as_dict()
    for name in su.ESTIMATORS:
        assert r.metrics[name]["rms"] == pytest.approx(m[name]["rms"], rel=1e-9)


def test_truth_none_skips_the_scoring_and_its_topic(drive_log, monkeypatch):
    """``--truth none``: the same estimates, no metrics, and the truth topic never read."""
    path, _ = drive_log
    scored = replay(path, keep=True)
    assert scored.truth is not None and scored.metrics is not None
    from servo_cli.log import LogReader

    read: list = []
    original = LogReader.iter_blocks

    def spy(self, topics, fields=None):
        read.append(sorted(topics))
        return original(self, topics, fields)

    monkeypatch.setattr(LogReader, "iter_blocks", spy)
    plain = replay(path, ReplayOptions(truth="none"), keep=True)
    assert plain.metrics is None and plain.truth is None and "metrics" not in plain.as_dict()
    assert read and all(scored.truth.split(":")[0] not in topics for topics in read)
    for name in su.ESTIMATORS:
        assert np.array_equal(plain.signals[name], scored.signals[name])


def test_position_form_tracks_f_over_two_filter_lags(drive_log):
    """F_hat = F/(ks+1)^2: away from the friction jumps its error stays within 2k sup|F'|."""
    path, online = drive_log
    r = replay(path, keep=True)
    assert r.uio_form == "position"
    t, f = online.time, online.force
    err = f - r.signals["uio"]
    df = np.abs(np.diff(f)) / DRIVE.dt
    smooth = np.convolve(df > 2000.0, np.ones(200), mode="same") == 0  # 20 ms clear of any jump
    window = (t[1:] > 0.05) & smooth
    hbar = np.max(df[window])
    assert np.max(np.abs(err[1:][window])) <= 2 * DRIVE.k * hbar + 0.1  # + quantisation noise


@pytest.mark.parametrize("form", ["velocity", "position"])
def test_noise_grows_with_resolution_and_shrinks_with_k(form):
    """Quantisation noise on F_hat equals its prediction q/sqrt(12) ||h||_2 (h: the estimate's
    response to a unit position impulse): about (b/k) sqrt(2) q/sqrt(12)/dt for the velocity
    form and (b/k^2) q/sqrt(12) for the position form."""
    sc = DRIVE.replace(encoder_resolution=0.0)
    r = su.simulate(sc)
    x, u, dt = r.measured_position, r.voltage, sc.dt
    noise = {}
    for k in (5e-4, 2e-3):
        params = dict(a=sc.a, b=sc.b, k=k)
        base = replay_arrays(x, u, dt=dt, parameters=params, estimators=["uio"], uio_form=form)["uio"]
        impulse = np.zeros(20000)
        impulse[1000] = 1.0
        h = replay_arrays(impulse, np.zeros_like(impulse), dt=dt, parameters=params, estimators=["uio"], uio_form=form)["uio"]
        for q in (1e-7, 1e-6):
            xq = np.round(x / q) * q
            f = replay_arrays(xq, u, dt=dt, parameters=params, estimators=["uio"], uio_form=form)["uio"]
            measured = np.std((f - base)[1000:])
            predicted = q / np.sqrt(12) * np.sqrt(np.sum(h**2))
            assert measured == pytest.approx(predicted, rel=0.1)
            noise[k, q] = measured
            approx = (sc.b / k) * np.sqrt(2) * q / np.sqrt(12) / dt if form == "velocity" else (sc.b / k**2) * q / np.sqrt(12)
            assert predicted == pytest.approx(approx, rel=0.1)
    assert noise[5e-4, 1e-6] / noise[5e-4, 1e-7] == pytest.approx(10, rel=0.1)  # linear in q
    expected = 4.0 if form == "velocity" else 16.0  # 1/k or 1/k^2
    assert noise[5e-4, 1e-6] / noise[2e-3, 1e-6] == pytest.approx(expected, rel=0.15)


def test_csv_and_mcap_outputs_agree(drive_log, tmp_path):
    path, _ = drive_log
    csv, mcap = tmp_path / "e.csv", tmp_path / "e.mcap"
    assert main(["replay", str(path), "-o", str(csv), "-q"]) == 0
    assert main(["replay", str(path), "-o", str(mcap), "-q"]) == 0
    table = np.genfromtxt(csv, delimiter=",", names=True)
    assert table.dtype.names == ("time", "log_time_ns", "uio", "eso", "ndo", "smo")
    from servo_cli.log import LogReader

    with LogReader(mcap) as reader:
        data = reader.read_all([f"/estimate/{n}" for n in su.ESTIMATORS])
        meta = reader.metadata["servo_uio"]
    for name in su.ESTIMATORS:
        np.testing.assert_array_equal(table[name], data[f"/estimate/{name}"]["force"])
        np.testing.assert_array_equal(table["log_time_ns"].astype(np.int64), data[f"/estimate/{name}"]["log_time"])
    np.testing.assert_allclose(table["time"], table["log_time_ns"] * 1e-9, rtol=0, atol=1e-15)
    # the output is itself a replayable log
    again = replay(mcap, ReplayOptions(estimators=("uio",)), keep=True)
    assert meta["source"] == "replay"
    np.testing.assert_allclose(again.signals["uio"], table["uio"], rtol=0, atol=1e-9)


# ------------------------------------------------------------------------------------------
# Logs from independent writers


@pytest.fixture(scope="module")
def drive_run():
    return su.simulate(DRIVE)


def _write_json_log(path, run, resolution, voltage_offset_ns=0):
    from mcap.writer import Writer

    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start(profile="", library="test")
        schema = w.register_schema("Counts", "jsonschema", json.dumps({"type": "object"}).encode())
        vschema = w.register_schema("Volts", "jsonschema", json.dumps({"type": "object"}).encode())
        pos = w.register_channel("/encoder", "json", schema)
        volt = w.register_channel("/motor/voltage", "json", vschema)
        counts = np.round(run.measured_position / resolution).astype(np.int64)
        for i, (c, v) in enumerate(zip(counts, run.voltage)):
            t = 1_000_000_000 + i * 100_000
            w.add_message(pos, t, json.dumps({"counts": int(c), "note": "x"}).encode(), t)
            w.add_message(volt, t + voltage_offset_ns, json.dumps({"data": float(v)}).encode(), t + voltage_offset_ns)
        w.finish()


def test_json_log_with_mapping_recovers_f(drive_run, tmp_path):
    path = tmp_path / "json.mcap"
    _write_json_log(path, drive_run, DRIVE.encoder_resolution, voltage_offset_ns=3_000)
    out = tmp_path / "est.csv"
    args = ["replay", str(path), "--position", "/encoder:counts", "--position-scale", str(DRIVE.encoder_resolution),
            "--voltage", "/motor/voltage:data", "--a", "-123", "--b", "0.69", "--k", "1e-3", "--estimator", "uio",
            "--uio-form", "velocity", "-o", str(out), "-q"]
    assert main(args) == 0
    table = np.genfromtxt(out, delimiter=",", names=True)
    # the same inputs as the online UIO: the same estimate, hence the known F recovered
    np.testing.assert_allclose(table["uio"], drive_run.uio, rtol=0, atol=1e-9)
    window = table["time"] >= 0.1
    assert np.sqrt(np.mean((drive_run.force[window] - table["uio"][window]) ** 2)) < 3.0


def test_ros2_bag_with_jointstate_and_float64(drive_run, tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    JointState = ts.types["sensor_msgs/msg/JointState"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    Float64 = ts.types["std_msgs/msg/Float64"]
    bag = tmp_path / "bag"
    with Writer(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        js = w.add_connection("/joint_states", JointState.__msgtype__, typestore=ts)
        vc = w.add_connection("/motor/voltage", Float64.__msgtype__, typestore=ts)
        for i, (x, v) in enumerate(zip(drive_run.measured_position, drive_run.voltage)):
            t = 5_000_000_000 + i * 100_000
            msg = JointState(header=Header(stamp=Time(sec=t // 10**9, nanosec=t % 10**9), frame_id="axis"),
                             name=["x"], position=np.array([x * 1e3]), velocity=np.array([0.0]), effort=np.array([]))
            w.write(js, t, ts.serialize_cdr(msg, JointState.__msgtype__))
            w.write(vc, t, ts.serialize_cdr(Float64(data=v / 2.0), Float64.__msgtype__))
    files = sorted(bag.glob("*.mcap"))
    assert files
    r = replay(files[0], ReplayOptions(estimators=("uio", "ndo"), position="/joint_states:position[0]",
                                       voltage="/motor/voltage:data", position_scale=1e-3, voltage_gain=2.0,
                                       uio_form="velocity",
                                       parameters=su.replay.ReplayParameters(a=-123, b=0.69, k=1e-3, L=1000)), keep=True)
    assert r.samples == DRIVE.samples
    np.testing.assert_allclose(r.signals["uio"], drive_run.uio, rtol=0, atol=1e-6)
    np.testing.assert_allclose(r.signals["ndo"], drive_run.ndo, rtol=0, atol=1e-6)


# ------------------------------------------------------------------------------------------
# Errors


def _run(args, capsys):
    code = main(args)
    return code, capsys.readouterr().err


def test_missing_topic_bad_path_and_missing_parameter(drive_run, tmp_path, capsys):
    path = tmp_path / "json.mcap"
    _write_json_log(path, drive_run, DRIVE.encoder_resolution)
    base = ["replay", str(path), "-q", "--a", "-123", "--b", "0.69", "--k", "1e-3", "--estimator", "uio"]
    code, err = _run(base + ["--position", "/nope:counts", "--voltage", "/motor/voltage:data"], capsys)
    assert code == 1 and "no topic '/nope'" in err and "Traceback" not in err
    code, err = _run(base + ["--position", "/encoder:count", "--voltage", "/motor/voltage:data"], capsys)
    assert code == 1 and "no field 'count'" in err
    code, err = _run(base + ["--position", "/encoder:counts[", "--voltage", "/motor/voltage:data"], capsys)
    assert code == 1 and "bad field path" in err
    code, err = _run(base + ["--position", "/encoder:note", "--voltage", "/motor/voltage:data"], capsys)
    assert code == 1 and "not a number" in err
    code, err = _run(["replay", str(path), "-q", "--position", "/encoder:counts", "--voltage", "/motor/voltage:data",
                      "--estimator", "uio"], capsys)
    assert code == 1 and "--a" in err
    code, err = _run(["replay", str(path), "-q"], capsys)
    assert code == 1 and "--position" in err


def test_unpaired_timestamps(drive_run, tmp_path, capsys):
    path = tmp_path / "json.mcap"
    _write_json_log(path, drive_run, DRIVE.encoder_resolution, voltage_offset_ns=50_000)  # half a sample off
    code, err = _run(["replay", str(path), "-q", "--a", "-123", "--b", "0.69", "--k", "1e-3", "--estimator", "uio",
                      "--position", "/encoder:counts", "--voltage", "/motor/voltage:data"], capsys)
    assert code == 1 and "unpaired timestamps" in err


def test_gaps_are_reported_and_restart_the_estimators(drive_run, tmp_path):
    from mcap.writer import Writer

    path = tmp_path / "gap.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start()
        s = w.register_schema("S", "jsonschema", b"{}")
        ch = w.register_channel("/drive", "json", s)
        for i, (x, v) in enumerate(zip(drive_run.measured_position, drive_run.voltage)):
            if 2000 <= i < 2050:
                continue  # 50 samples lost
            t = i * 100_000
            w.add_message(ch, t, json.dumps({"x": float(x), "u": float(v)}).encode(), t)
        w.finish()
    r = replay(path, ReplayOptions(estimators=("uio",), position="/drive:x", voltage="/drive:u",
                                   parameters=su.replay.ReplayParameters(a=-123, b=0.69, k=1e-3)), keep=True)
    assert [(round(g.time, 6), g.missing) for g in r.gaps] == [(0.205, 50)]
    assert r.samples == DRIVE.samples - 50
    assert np.all(np.isfinite(r.signals["uio"]))


def test_field_path_errors_say_what_is_there():
    from servo_cli.replay.field_path import FieldPathError, get_field, parse_field_path

    msg = {"position": [0.1, 0.2], "header": {"stamp": 1}}
    with pytest.raises(FieldPathError, match=r"index 2 out of range in position \(length 2: valid indices 0..1\)"):
        get_field(msg, parse_field_path("position[2]"))
    with pytest.raises(FieldPathError, match=r"'header.stam': header has no field 'stam' \(fields: stamp\)"):
        get_field(msg, parse_field_path("header.stam"))
    with pytest.raises(FieldPathError, match=r"the message has no field 'pos' \(fields: position, header\)"):
        get_field(msg, parse_field_path("pos"))
    with pytest.raises(FieldPathError, match=r"index 0 out of range in position \(it is empty\)"):
        get_field({"position": []}, parse_field_path("position[0]"))
