"""A rosbag2 directory of 12 splits, ``bag_0.mcap`` .. ``bag_11.mcap`` (issue 26): name order
would put ``bag_10`` and ``bag_11`` before ``bag_2``. docs/log-format.md ("rosbag2
directories"): the files of ``metadata.yaml``'s ``relative_file_paths`` in that order, else (no
``metadata.yaml``) the ``.mcap`` files in natural name order; a topic's messages continue across
the splits in time order, equal times keep the file order, a later split's metadata record wins.

The order of the files is made observable: every split holds one ``/tie`` message at the same
log time, its value the split's number, so the read order of those equal-time messages is the
order of the files; and every split has a ``servo_uio`` metadata record naming its split."""
from __future__ import annotations

import numpy as np
import pytest

import servo_cli as su
from servo_cli.log import LogReader, LogWriter, topics
from servo_cli.replay.pipeline import ReplayOptions, replay

SPLITS = 12
PER_SPLIT = 400
N = SPLITS * PER_SPLIT
DT_NS = 100_000
T0 = 1_000_000_000
TIE_NS = T0 + 5 * DT_NS  # the /tie messages' common log time
META = {"position_topic": "/drive:position", "voltage_topic": "/drive:voltage", "sample_time": "0.0001",
        "a": "-123.0", "b": "0.69", "k": "0.001", "p": "1000.0", "L": "1000.0", "sigma": "100.0"}


@pytest.fixture(scope="module")
def signals():
    run = su.simulate(su.SCENARIOS["drive-10khz"].replace(duration=N * 1e-4))
    t = T0 + np.arange(N, dtype=np.int64) * DT_NS
    return t, run.measured_position[:N].copy(), run.voltage[:N].copy()


def _drive(log, t, x, u, cid=None):
    cid = log.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE) if cid is None else cid
    log.write(t, {cid: {"encoder_counts": np.zeros(len(t), np.int64), "position": x, "voltage": u}})
    return cid


def write_bag(directory, signals, listed=None):
    """The log in 12 splits; ``listed``: the file names for metadata.yaml, in that order."""
    import yaml

    t, x, u = signals
    directory.mkdir()
    for i in range(SPLITS):
        part = slice(i * PER_SPLIT, (i + 1) * PER_SPLIT)
        ts, xs, us = t[part], x[part], u[part]
        early = ts < TIE_NS  # the writer takes times in order: the /drive samples before the tie first
        with LogWriter(directory / f"bag_{i}.mcap") as log:
            cid = log.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
            tie = log.add_channel("/tie", topics.FORCE_ESTIMATE)
            if early.any():
                _drive(log, ts[early], xs[early], us[early], cid)
            log.write(np.array([TIE_NS]), {tie: {"force": np.array([float(i)])}})
            _drive(log, ts[~early], xs[~early], us[~early], cid)
            log.add_metadata(topics.METADATA_NAME, {**META, "split": str(i)})
    if listed is not None:
        info = {"version": 5, "storage_identifier": "mcap", "relative_file_paths": list(listed),
                "message_count": N + SPLITS}
        (directory / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}))
    return directory


def natural():
    return [f"bag_{i}.mcap" for i in range(SPLITS)]


def check_read(bag, signals, order):
    """The reader takes the files in ``order`` (split numbers): /drive complete and in time
    order, the equal-time /tie messages in that order, the last file's metadata."""
    t, x, u = signals
    with LogReader(bag) as reader:
        assert [f.rsplit("/", 1)[-1] for f in reader.files] == [f"bag_{i}.mcap" for i in order]
        assert reader.channel(topics.DRIVE_TOPIC).message_count == N
        data = reader.read_all([topics.DRIVE_TOPIC, "/tie"])
        assert reader.metadata[topics.METADATA_NAME]["split"] == str(order[-1])
        blocks = [b[topics.DRIVE_TOPIC]["log_time"] for b in reader.iter_blocks([topics.DRIVE_TOPIC])]
    drive = data[topics.DRIVE_TOPIC]
    assert np.array_equal(drive["log_time"], t)  # every message, in time order
    assert np.array_equal(drive["position"], x) and np.array_equal(drive["voltage"], u)
    assert len(blocks) == SPLITS and all(np.all(np.diff(b) > 0) for b in blocks)
    assert np.array_equal(np.concatenate(blocks), t)
    assert np.array_equal(data["/tie"]["log_time"], np.full(SPLITS, TIE_NS))
    assert data["/tie"]["force"].tolist() == [float(i) for i in order]


def test_twelve_splits_without_metadata_yaml_are_read_in_natural_order(tmp_path, signals):
    bag = write_bag(tmp_path / "bag", signals)
    assert sorted(natural())[:4] == ["bag_0.mcap", "bag_1.mcap", "bag_10.mcap", "bag_11.mcap"]  # name order
    check_read(bag, signals, list(range(SPLITS)))


def test_twelve_splits_listed_in_metadata_yaml_are_read_in_the_listed_order(tmp_path, signals):
    """The recorder's order (natural) as listed; and a listing in another order (a bag edited
    or written by another tool): the list wins over any order of the names."""
    check_read(write_bag(tmp_path / "natural", signals, natural()), signals, list(range(SPLITS)))
    order = [7, 2, 11, 0, 10, 5, 1, 9, 3, 8, 6, 4]
    check_read(write_bag(tmp_path / "listed", signals, [f"bag_{i}.mcap" for i in order]), signals, order)


def test_replay_of_twelve_splits_equals_the_unsplit_log(tmp_path, signals):
    """Every estimate of the bag bit for bit that of the same samples in one file: no sample
    lost, repeated or reordered at the 11 file boundaries, the state carried across them."""
    bag = write_bag(tmp_path / "bag", signals)
    with LogWriter(tmp_path / "one.mcap") as log:
        _drive(log, *signals)
        log.add_metadata(topics.METADATA_NAME, META)
    options = ReplayOptions(t_min=0.0)
    got = replay(bag, options, keep=True)
    one = replay(tmp_path / "one.mcap", options, keep=True)
    assert got.samples == one.samples == N and not got.gaps and not got.rejected
    for name in ("log_time", *su.ESTIMATORS):
        assert np.array_equal(got.signals[name], one.signals[name]), name
