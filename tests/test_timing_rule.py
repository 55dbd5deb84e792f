"""The timing rule is per sample (issue 26): an interval within REGULAR_TOLERANCE (0.1 %) of dt is
stepped as dt, any other with its own length, whatever else its block holds.

Two facts make the estimates independent of the blocks:

1. every kernel's per-interval batch, given intervals of exactly ``dt``, is bit for bit its
   fixed-dt batch (the coefficient makers are the same functions; checked here for the five
   estimators, the identification chains and the online identifier), so a regular sample is
   stepped the same on either path;
2. replay and identify snap each regular interval to ``dt`` (metamorphic tests at the boundary:
   a log whose intervals sit at the last regular value is replayed and identified bit for bit as
   the same log with those intervals exactly ``dt``; one nanosecond past the boundary, it is not).

At 10 kHz (dt = 100 000 ns), 0.1 % is 100 ns: 100 100 ns and 99 901 ns are regular (|d/dt - 1|
= 0.001 - 1.1e-16 and 0.00099), 100 101 ns and 99 899 ns are not. A tolerance 1 % larger or
smaller moves 100 101 ns or 100 100 ns across it.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

import servo_cli as su
from servo_cli import _core
from servo_cli.identify.identify import IdentifyOptions, identify
from servo_cli.replay.pipeline import ReplayOptions, ReplayParameters, replay
from servo_cli.replay.timing import REGULAR_TOLERANCE, regular_or_intervals

sys.path.insert(0, str(Path(__file__).parent / "identify"))
import exact_axis  # noqa: E402
from test_block_invariance import ROW, write_drive  # noqa: E402

DT_NS = 100_000
#: The last regular intervals either side of dt, and the first irregular ones [ns].
REGULAR_EDGE = (100_100, 99_901)
IRREGULAR_EDGE = (100_101, 99_899)


def test_the_edges_are_where_the_docstring_says():
    for d in REGULAR_EDGE:
        assert abs(d / DT_NS - 1) <= REGULAR_TOLERANCE
    for d in IRREGULAR_EDGE:
        assert abs(d / DT_NS - 1) > REGULAR_TOLERANCE


def bits(a):
    return np.ascontiguousarray(a, np.float64).view(np.int64)


@pytest.mark.parametrize("dt", [1e-3, 1 / 94, 1e-4, 0.005317])
def test_each_kernel_steps_an_interval_of_dt_bit_for_bit_as_its_fixed_step(dt):
    rng = np.random.default_rng(1)
    n = 2000
    x = np.cumsum(rng.normal(0, 1e-4, n))
    v = np.diff(x, prepend=0.0) / dt
    u = rng.normal(0, 1, n)
    d = np.full(n, dt)
    makers = {"uio": lambda: _core.Uio(-1.5, 2.0, 5 * dt, dt), "uio-position": lambda: _core.UioPosition(-1.5, 2.0, 5 * dt, dt),
              "eso": lambda: _core.Eso(-1.5, 2.0, 0.2 / dt, dt), "ndo": lambda: _core.Ndo(-1.5, 2.0, 0.2 / dt, dt),
              "smo": lambda: _core.Smo(-1.5, 2.0, 0.1, 5 * dt, dt)}
    for name, make in makers.items():
        assert np.array_equal(bits(make().run(x, v, u)), bits(make().run(x, v, u, d))), name
    fixed, varying = _core.IdentificationChains(5 * dt, dt, 3), _core.IdentificationChains(5 * dt, dt, 3)
    for p, q in zip(fixed.front(x, u), varying.front(x, u, d)):
        assert np.array_equal(bits(p), bits(q))
    g = rng.normal(size=(n, 3))
    for p, q in zip(fixed.back(g, v, 1e-3), varying.back(g, v, 1e-3, d)):
        assert np.array_equal(bits(p), bits(q))
    a = _core.OnlineIdentifier(5 * dt, dt).run(x, u, traces=True)
    b = _core.OnlineIdentifier(5 * dt, dt).run(x, u, d, traces=True)
    for key in ("parameters", "stderr"):
        assert a[key] == b[key]  # the final values (dicts of floats: == is bit equality but for -0.0, NaN)
        assert np.array_equal(bits(a["traces"][key]), bits(b["traces"][key]))
    assert np.array_equal(a["traces"]["excited"], b["traces"]["excited"])


def test_regular_or_intervals_snaps_each_regular_interval_to_dt():
    """The rule is unit-free; in ns, as replay holds the intervals (identify holds seconds since
    the start, whose rounding moves the ratio by ~1e-13: the two can differ only that close to
    the boundary, where the fixed-dt coefficients' error is 0.1 % of an interval either way)."""
    dt = float(DT_NS)
    d = np.array([DT_NS, *REGULAR_EDGE, *IRREGULAR_EDGE, 150_000], float)
    assert regular_or_intervals(d[:3], dt) is None  # all regular: the fixed-dt path
    got = regular_or_intervals(d, dt)
    assert got.tolist() == [dt, dt, dt, *d[3:].tolist()]
    assert regular_or_intervals(d[3:4], dt).tolist() == d[3:4].tolist()


def times_from(intervals_ns) -> np.ndarray:
    return 1_000_000_000 + np.concatenate([[0], np.cumsum(np.asarray(intervals_ns[1:], np.int64))])


def write(path, t, x, u, chunk_rows=None):
    """A /drive log at 10 kHz (sample_time metadata), in chunks of ``chunk_rows`` messages."""
    meta = {"position_topic": "/drive:position", "voltage_topic": "/drive:voltage", "sample_time": repr(DT_NS * 1e-9)}
    return write_drive(path, t, x, u, meta, **({} if chunk_rows is None else {"chunk_size": chunk_rows * ROW}))


N = 3000


@pytest.fixture(scope="module")
def drive():
    run = su.simulate(su.SCENARIOS["drive-10khz"].replace(duration=N * 1e-4))
    return run.measured_position[:N].copy(), run.voltage[:N].copy()


def interval_sets():
    """(at the edge, the same with those intervals exactly dt): edge intervals at 300, 301, 1200,
    2400 and 2401; one clearly irregular interval (1.3 dt) at 1800, so some 40-row blocks hold
    only regular intervals and one does not; a gap (3 dt) before 2700."""
    base = np.full(N, DT_NS)
    base[1800] = 130_000
    base[2700] = 300_000
    where = [300, 301, 1200, 2400, 2401]
    out = {}
    for name, values in (("regular", REGULAR_EDGE), ("irregular", IRREGULAR_EDGE)):
        d = base.copy()
        d[where] = [values[i % 2] for i in range(len(where))]
        out[name] = d
    return base, out, where


OPTIONS = ReplayOptions(estimators=su.ESTIMATORS, uio_form="velocity", t_min=0.0,
                        parameters=ReplayParameters(a=-123.0, b=0.69, k=1e-3, p=1e3, L=1e3, sigma=100.0, smo_k=1e-3))


@pytest.mark.parametrize("chunk_rows", [None, 40, 7, 1])
def test_replay_steps_the_last_regular_interval_as_dt_and_the_next_with_its_own(drive, tmp_path, chunk_rows):
    x, u = drive
    base, edge, where = interval_sets()
    options = {form: ReplayOptions(**{**OPTIONS.__dict__, "uio_form": form}) for form in ("velocity", "position")}
    for form, opts in options.items():
        ref = replay(write(tmp_path / "base.mcap", times_from(base), x, u, chunk_rows), opts, keep=True)
        reg = replay(write(tmp_path / "reg.mcap", times_from(edge["regular"]), x, u, chunk_rows), opts, keep=True)
        irr = replay(write(tmp_path / "irr.mcap", times_from(edge["irregular"]), x, u, chunk_rows), opts, keep=True)
        for name in su.ESTIMATORS:
            assert np.array_equal(bits(reg.signals[name]), bits(ref.signals[name])), (form, name, chunk_rows)
            a, b = irr.signals[name], ref.signals[name]
            assert np.array_equal(bits(a[:where[0]]), bits(b[:where[0]])), (form, name)  # the same before
            assert not np.array_equal(a[where[0]:where[0] + 3], b[where[0]:where[0] + 3]), (form, name)
        # per sample, whatever the blocks: 1 (the 1.3 dt) or 6 stepped with their own interval; the
        # first sample (no interval) and the one after the gap (a restart) in neither count
        assert reg.timing["per_interval_samples"] == ref.timing["per_interval_samples"] == 1
        assert irr.timing["per_interval_samples"] == 1 + len(where)
        assert reg.timing["fixed_dt_samples"] == N - 3
        assert [g.missing for g in reg.gaps] == [2]


@pytest.mark.parametrize("uio_form", ["velocity", "position"])
def test_a_regular_block_between_two_irregular_ones(drive, tmp_path, uio_form):
    """Blocks of 40: the first ends on an irregular interval (its last sample), the second is all
    regular (the fixed-dt path), the third starts on an irregular interval. The re-timed velocity
    of the third block starts from the interval the second block stepped (dt), as in one block."""
    x, u = drive
    d = np.full(N, DT_NS)
    d[39], d[80], d[1000] = 140_000, 70_000, 120_000
    opts = ReplayOptions(**{**OPTIONS.__dict__, "uio_form": uio_form})
    ref = replay(write(tmp_path / "one.mcap", times_from(d), x, u), opts, keep=True)
    got = replay(write(tmp_path / "cut.mcap", times_from(d), x, u, 40), opts, keep=True)
    for name in su.ESTIMATORS:
        assert np.array_equal(bits(got.signals[name]), bits(ref.signals[name])), name
    assert got.timing == ref.timing and got.timing["per_interval_samples"] == 3


@pytest.fixture(scope="module")
def axis():
    return exact_axis.simulate(exact_axis.Axis(), dt=1e-3, duration=4.0, resolution=1e-6, seed=2)


def test_identify_filters_the_last_regular_interval_as_dt(axis, tmp_path):
    """identify at 1 kHz (0.1 % = 1000 ns): intervals of 1 000 999 ns are filtered as dt (the same
    parameters and errors), 1 001 001 ns with their own length (1 ns from the boundary: far from
    the ~1e-13 rounding of identify's times in seconds)."""
    n = len(axis.position)
    base = np.full(n, 1_000_000)
    base[2500] = 1_300_000  # one irregular interval: the per-interval path in that chunk
    where = [700, 701, 1500, 3000]
    results = {}
    for name, value in (("base", None), ("regular", 1_000_999), ("irregular", 1_001_001)):
        d = base.copy()
        if value is not None:
            d[where] = value
        path = tmp_path / f"{name}.mcap"
        exact_axis.write(path, axis, sample_time=1e-3, times_ns=times_from(d), chunk_size=200 * 64)
        r = identify(path, IdentifyOptions(k=1e-2)).as_dict()
        results[name] = (json.dumps(r["parameters"]), json.dumps(r.get("stderr")), r["timing"])
    assert results["regular"][:2] == results["base"][:2]
    assert results["irregular"][0] != results["base"][0]
    assert results["regular"][2]["per_interval_samples"] == results["base"][2]["per_interval_samples"] == 1
    assert results["irregular"][2]["per_interval_samples"] == 1 + len(where)


def test_an_interval_of_exactly_one_and_a_half_dt_is_not_a_gap(drive, tmp_path):
    """GAP_THRESHOLD (1.5 dt) at 10 kHz: 150 000 ns is stepped (with its own length), 150 001 ns
    is a gap (one sample missing) and the estimators restart after it."""
    x, u = drive
    out = {}
    for d_ns in (150_000, 150_001):
        d = np.full(N, DT_NS)
        d[1000] = d_ns
        out[d_ns] = replay(write(tmp_path / f"g{d_ns}.mcap", times_from(d), x, u), OPTIONS, keep=True)
    at, past = out[150_000], out[150_001]
    assert at.gaps == [] and at.timing["per_interval_samples"] == 1
    assert [(g.missing) for g in past.gaps] == [1] and past.timing["per_interval_samples"] == 0
    for name in su.ESTIMATORS:  # the same before; after, stepped through (150 000) or restarted
        assert np.array_equal(bits(at.signals[name][:1000]), bits(past.signals[name][:1000]))
        assert at.signals[name][1000] != past.signals[name][1000]


@pytest.mark.parametrize("field", ["position", "voltage"])
def test_a_sample_at_exactly_the_limit_is_used_and_one_ulp_past_is_rejected(drive, tmp_path, field):
    x, u = drive
    limit = 0.03 if field == "position" else 150.0
    opts = ReplayOptions(**{**OPTIONS.__dict__, "max_position": 0.03 if field == "position" else 1e3,
                            "max_voltage": 150.0 if field == "voltage" else 1e6})
    results = {}
    for name, value in (("at", limit), ("past", float(np.nextafter(limit, np.inf)))):
        xs, us = np.clip(x, -0.03, 0.03), np.clip(u, -150.0, 150.0)  # the rest within the limit
        (xs if field == "position" else us)[1500] = -value
        results[name] = replay(write(tmp_path / f"{field}-{name}.mcap", times_from(np.full(N, DT_NS)), xs, us), opts)
    assert results["at"].rejected == []
    assert [(s["samples"], s["reason"]) for s in results["past"].rejected] == [
        (1, "position or voltage beyond the limits")]
    assert results["past"].rejected[0]["time"] == pytest.approx(1500 * DT_NS * 1e-9)


def test_the_online_identifier_steps_two_dt_and_restarts_after_longer(axis, tmp_path):
    """replay --online-identify at 1 kHz: an interval of exactly 2 dt (the identifier's limit,
    DoublePoleChain::interval_ok) is stepped; one nanosecond longer restarts its filters."""
    from servo_cli.replay.online import OnlineIdentification

    n = len(axis.position)
    restarts = {}
    for d_ns in (2_000_000, 2_000_001):
        d = np.full(n, 1_000_000)
        d[2000] = d_ns
        path = tmp_path / f"oi-{d_ns}.mcap"
        exact_axis.write(path, axis, sample_time=1e-3, times_ns=times_from(d))
        r = replay(path, ReplayOptions(estimators=("uio",), t_min=0.0, parameters=ReplayParameters(a=-12.0, b=0.69)),
                   online=OnlineIdentification())
        restarts[d_ns] = r.online_identification["restarts"]
    assert restarts == {2_000_000: 0, 2_000_001: 1}
