"""The bad-sample policy of replay (the same as the C++ Guarded of sample_guard.hpp): NaN, Inf
and absurd values are never fed to an estimator, the last estimate is held over them, the
estimators restart after the span, and nothing of the bad data survives; timestamps that do not
advance are dropped; every case is reported."""
from __future__ import annotations

import numpy as np
import pytest

import servo_cli as su
from servo_cli.log import LogWriter, topics
from servo_cli.replay.pipeline import ReplayOptions, replay

DRIVE = su.SCENARIOS["drive-10khz"].replace(duration=0.4)
META = {"position_topic": "/drive:position", "voltage_topic": "/drive:voltage", "sample_time": "0.0001",
        "a": "-123.0", "b": "0.69", "k": "0.001", "p": "1000.0", "L": "1000.0", "sigma": "100.0"}


@pytest.fixture(scope="module")
def run():
    return su.simulate(DRIVE)


def write(path, t, x, u, **writer_options):
    with LogWriter(path, **writer_options) as w:
        cid = w.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
        w.add_metadata(topics.METADATA_NAME, META)
        w.write(np.asarray(t, np.int64), {cid: {"encoder_counts": np.zeros(len(t), np.int64), "position": x, "voltage": u}})
    return path


def times(n):
    return np.arange(n, dtype=np.int64) * 100_000


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, 1e300])
@pytest.mark.parametrize("where", ["position", "voltage"])
def test_bad_values_are_held_and_do_not_poison(run, tmp_path, bad, where):
    n = DRIVE.samples
    x, u = run.measured_position.copy(), run.voltage.copy()
    span = slice(1500, 1503)
    (x if where == "position" else u)[span] = bad
    r = replay(write(tmp_path / "bad.mcap", times(n), x, u), keep=True)
    assert r.samples == n
    assert [(s["samples"]) for s in r.rejected] == [3]
    assert r.rejected[0]["time"] == pytest.approx(0.15)
    for name in su.ESTIMATORS:
        f = r.signals[name]
        assert np.all(np.isfinite(f))
        assert np.all(f[span] == f[1499])  # held
    # after the span: exactly fresh estimators started at sample 1503, with the last good voltage
    # (sample 1499's) held over the first interval
    dt = DRIVE.dt
    xs = x[1503:]
    v = np.diff(xs, prepend=xs[0]) / dt
    u_prev = np.concatenate([[u[1499]], u[1503:-1]])
    fresh = {"uio": su.UioPosition(a=-123.0, b=0.69, k=1e-3, dt=dt), "ndo": su.Ndo(a=-123.0, b=0.69, L=1000.0, dt=dt),
             "eso": su.Eso(a=-123.0, b=0.69, p=1000.0, dt=dt), "smo": su.Smo(a=-123.0, b=0.69, sigma=100.0, k=1e-3, dt=dt)}
    fresh["uio"].reset(xs[0])
    for name, est in fresh.items():
        np.testing.assert_array_equal(r.signals[name][1503:], est.run(xs, v, u_prev))


def test_one_bad_sample_changes_nothing_far_away(run, tmp_path):
    """After the restart's transient the estimate is the clean run's: no lasting effect."""
    n = DRIVE.samples
    x, u = run.measured_position.copy(), run.voltage.copy()
    clean = replay(write(tmp_path / "clean.mcap", times(n), x, u), keep=True)
    x[2000] = np.nan
    dirty = replay(write(tmp_path / "dirty.mcap", times(n), x, u), keep=True)
    late = slice(2000 + 400, n)  # 40 ms = 40 k after the restart
    for name in ("uio", "ndo", "eso"):
        np.testing.assert_allclose(dirty.signals[name][late], clean.signals[name][late], rtol=0, atol=1e-3)


def test_timestamps_that_do_not_advance_are_dropped(run, tmp_path):
    n = DRIVE.samples
    t = times(n)
    x, u = run.measured_position, run.voltage
    # a duplicated sample after 1000, and one stepping back after 2000 (written out of order)
    t2 = np.concatenate([t[:1001], [t[1000]], t[1001:2001], [t[1990]], t[2001:]])
    x2 = np.concatenate([x[:1001], [x[1000]], x[1001:2001], [x[1990]], x[2001:]])
    u2 = np.concatenate([u[:1001], [u[1000]], u[1001:2001], [u[1990]], u[2001:]])
    order = np.arange(len(t2))
    from mcap.writer import Writer  # our writer refuses decreasing times; an independent one does not
    import json

    path = tmp_path / "late.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start()
        sid = w.register_schema("S", "jsonschema", b"{}")
        ch = w.register_channel("/drive", "json", sid)
        for i in order:
            w.add_message(ch, int(t2[i]), json.dumps({"x": float(x2[i]), "u": float(u2[i])}).encode(), int(t2[i]))
        w.finish()
    r = replay(path, ReplayOptions(estimators=("uio",), position="/drive:x", voltage="/drive:u", uio_form="velocity",
                                   parameters=su.replay.ReplayParameters(a=-123, b=0.69, k=1e-3)), keep=True)
    assert r.samples == n
    assert [s["samples"] for s in r.rejected] == [1, 1]
    assert all("timestamp" in s["reason"] for s in r.rejected)
    np.testing.assert_allclose(r.signals["uio"], run.uio, rtol=0, atol=1e-9)  # nothing else changed


@pytest.mark.parametrize("where", ["position", "voltage"])
def test_limits_hold_to_the_last_digit_in_a_clean_block(run, tmp_path, where):
    """A value 0.5 % beyond --max-position/--max-voltage is rejected, one at the limit is not
    (the clean-block shortcut decides from the block's maxima: it must use the limit itself)."""
    n = DRIVE.samples
    x, u = run.measured_position.copy(), run.voltage.copy()
    limit = 2.0 * float(np.max(np.abs(x if where == "position" else u)))
    opts = {"max_position": limit} if where == "position" else {"max_voltage": limit}
    for value, rejected in ((limit, []), (-1.005 * limit, [1])):
        (x if where == "position" else u)[1500] = value
        r = replay(write(tmp_path / f"lim{rejected}.mcap", times(n), x, u), ReplayOptions(**opts))
        assert [s["samples"] for s in r.rejected] == rejected
        assert all("beyond the limits" in s["reason"] for s in r.rejected)


def test_a_timestamp_repeated_across_a_chunk_boundary_is_dropped(run, tmp_path):
    """A sample repeating the last time of a chunk at the start of the next: dropped and
    reported, the estimates those of the log without it."""
    n = DRIVE.samples
    t, x, u = times(n), run.measured_position, run.voltage
    small = {"chunk_size": 32 * 1024}  # several chunks
    probe = write(tmp_path / "probe.mcap", t, x, u, **small)
    from servo_cli.log import LogReader

    with LogReader(probe) as reader:
        at = len(next(iter(reader.iter_blocks([topics.DRIVE_TOPIC])))[topics.DRIVE_TOPIC]["log_time"])
    assert at < n
    t2 = np.concatenate([t[:at], [t[at - 1]], t[at:]])
    x2, u2 = (np.concatenate([a[:at], [a[at - 1]], a[at:]]) for a in (x, u))
    r = replay(write(tmp_path / "repeat.mcap", t2, x2, u2, **small), keep=True)
    clean = replay(probe, keep=True)
    assert r.samples == n and [s["samples"] for s in r.rejected] == [1]
    assert "duplicated or decreasing timestamp" in r.rejected[0]["reason"]
    for name in su.ESTIMATORS:
        np.testing.assert_array_equal(r.signals[name], clean.signals[name])


@pytest.mark.parametrize("step_back", [0, 30])
def test_a_block_starting_at_or_before_the_last_time_drops_those_samples(run, step_back):
    """The reader's blocks never overlap (ties are held back), but the replay's per-block work
    does not rely on it: samples at the start of a block not after the previous block's last
    time are dropped and reported, the rest as without them."""
    from servo_cli.replay.chain import EstimatorChain, make_estimators
    from servo_cli.replay.pipeline import _Run

    params = {"a": -123.0, "b": 0.69, "k": 1e-3, "p": 1000.0, "L": 1000.0, "sigma": 100.0, "smo_k": 1e-3}
    dt, n, at = DRIVE.dt, 3000, 1200
    t, x, u = times(n), run.measured_position[:n], run.voltage[:n]

    def fresh():
        chain = EstimatorChain(make_estimators(su.ESTIMATORS, params, dt, "position"), dt)
        return _Run(ReplayOptions(), chain, dt, 1.0, 1.0, has_truth=False)

    clean = fresh()
    ref = [clean.process(t[:at], x[:at], u[:at], None), clean.process(t[at:], x[at:], u[at:], None)]
    late = slice(at - 1 - step_back, at)  # repeated at the next block's start
    r = fresh()
    first = r.process(t[:at], x[:at], u[:at], None)
    second = r.process(np.r_[t[late], t[at:]], np.r_[x[late], x[at:]], np.r_[u[late], u[at:]], None)
    assert [s.samples for s in r.rejected] == [1 + step_back]
    assert "duplicated or decreasing" in r.rejected[0].reason
    for name in su.ESTIMATORS:
        np.testing.assert_array_equal(first[name], ref[0][name])
        np.testing.assert_array_equal(second[name], ref[1][name])


def test_restart_after_a_bad_span_on_the_per_interval_path(run, tmp_path):
    """On a jittered log (the per-interval path) the estimators restart after a bad span at rest,
    the first interval taken as dt (it carries no motion), then each sample's own interval."""
    n = DRIVE.samples
    rng = np.random.default_rng(7)
    t = np.cumsum(np.r_[0, np.round(100_000 * (1 + 0.2 * rng.uniform(-1, 1, n - 1)))]).astype(np.int64)
    x, u = run.measured_position.copy(), run.voltage.copy()
    x[1500:1503] = np.nan
    opts = ReplayOptions(estimators=("uio",))
    r = replay(write(tmp_path / "jbad.mcap", t, x, u), opts, keep=True)
    assert r.timing["path"] in ("per-interval", "mixed") and [s["samples"] for s in r.rejected] == [3]
    dt = DRIVE.dt
    xs = x[1503:]
    d = np.r_[np.nan, np.diff(t[1503:])] * 1e-9  # as replay computes them: integer ns, then seconds
    d[0] = dt
    d[np.abs(d / dt - 1) <= 1e-3] = dt  # within 0.1 % of dt: stepped as dt
    u_prev = np.concatenate([[u[1499]], u[1503:-1]])
    fresh = su.UioPosition(a=-123.0, b=0.69, k=1e-3, dt=dt)
    fresh.reset(xs[0])
    assert np.max(d) < fresh.max_interval  # no interval split
    ref = fresh.run(xs, np.zeros(len(xs)), u_prev, d)
    np.testing.assert_allclose(r.signals["uio"][1503:], ref, rtol=0, atol=1e-12 * np.max(np.abs(ref)))
