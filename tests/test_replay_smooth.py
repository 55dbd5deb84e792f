"""replay --smooth: the zero-lag estimate (the estimator's low-pass run again backward in time).

Checked against independent computations: scipy's lfilter on the reversed causal estimate with
the first-order-hold discretisation derived here (regular log), a per-interval recursion written
out in numpy (irregular log), and the closed form of the zero-phase response on a sinusoidal F.
"""
from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from scipy import signal

import servo_cli as su
from servo_cli.cli.app import main
from servo_cli.log import LogReader, LogWriter, topics
from servo_cli.replay.pipeline import ReplayOptions, ReplayParameters, replay

DRIVE = su.SCENARIOS["drive-10khz"].replace(duration=0.4)
DT, K, P, L = 1e-4, 1e-3, 1000.0, 1000.0
META = {"position_topic": "/drive:position", "voltage_topic": "/drive:voltage", "sample_time": repr(DT),
        "a": "-123.0", "b": "0.69", "k": repr(K), "p": repr(P), "L": repr(L), "truth_topic": "/truth/force:total"}
LINEAR = ("uio", "eso", "ndo")


def write(path, t, x, u, f=None, meta=META, **writer_options):
    with LogWriter(path, **writer_options) as w:
        cid = w.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
        w.add_metadata(topics.METADATA_NAME, meta if f is not None else
                       {k: v for k, v in meta.items() if k != "truth_topic"})
        data = {cid: {"encoder_counts": np.zeros(len(t), np.int64), "position": x, "voltage": u}}
        if f is not None:
            tid = w.add_channel(topics.TRUTH_FORCE_TOPIC, topics.DISTURBANCE)
            z = np.zeros(len(t))
            data[tid] = {"total": f, "friction": z, "ripple": z, "load": f, "position_force": z}
        w.write(np.asarray(t, np.int64), data)
    return path


def times(n):
    return np.arange(n, dtype=np.int64) * 100_000


@pytest.fixture(scope="module")
def run():
    return su.simulate(DRIVE)


@pytest.fixture(scope="module")
def regular(run, tmp_path_factory):
    path = tmp_path_factory.mktemp("smooth") / "d.mcap"
    return write(path, times(DRIVE.samples), run.measured_position, run.voltage, run.signals["force"])


def backward_scipy(f, tau, order, h):
    """The backward pass by scipy: per stage, in reversed time y[m] = p y[m-1] + (1-c) g[m] +
    (c-p) g[m-1] (first-order hold over h, p = exp(-h/tau), c = tau/h (1-p)), started at rest
    at the record's last value."""
    p = math.exp(-h / tau)
    c = tau / h * (1 - p)
    b, a = [1 - c, c - p], [1.0, -p]
    g = np.asarray(f, float)[::-1]
    for _ in range(order):
        g, _ = signal.lfilter(b, a, g, zi=signal.lfilter_zi(b, a) * g[0])
    return g[::-1]


ORDERS = {"uio": (K, 2), "eso": (1 / P, 2), "ndo": (1 / L, 1)}


def test_smoothed_equals_scipy_backward_pass_on_a_regular_log(regular):
    r = replay(regular, ReplayOptions(estimators=LINEAR, smooth=True), keep=True)
    for name in LINEAR:
        tau, order = ORDERS[name]
        want = backward_scipy(r.signals[name], tau, order, DT)
        got = r.signals[f"{name}_smooth"]
        assert np.max(np.abs(got - want)) <= 1e-10 * np.max(np.abs(want)), name
    assert r.smooth["estimators"]["uio"] == {"column": "uio_smooth", "tau": K, "order": 2}
    assert set(r.estimate_stats) == {*LINEAR, *(f"{n}_smooth" for n in LINEAR)}


def test_velocity_form_is_one_backward_stage(regular):
    r = replay(regular, ReplayOptions(estimators=("uio",), uio_form="velocity", smooth=True), keep=True)
    want = backward_scipy(r.signals["uio"], K, 1, DT)
    assert np.max(np.abs(r.signals["uio_smooth"] - want)) <= 1e-10 * np.max(np.abs(want))


@pytest.mark.parametrize("form,order", [("position", 2), ("velocity", 1)])
def test_zero_phase_response_on_a_sinusoid(tmp_path, form, order):
    """An axis at rest (x = 0) has F = u: the UIO's estimate is the voltage through
    1/(ks+1)^order, the smoothed one through |1/(j w k + 1)|^(2 order), zero phase. The voltage
    is held from each sample on (ZOH): the held sinusoid is the sampled one delayed by dt/2, of
    amplitude sinc(w dt/2); so the smoothed estimate is A sinc |H|^2 sin(w (t - dt/2))."""
    n, f0, amp = 8000, 50.0, 10.0
    w = 2 * math.pi * f0
    t = np.arange(n) * DT
    u = amp * np.sin(w * t)
    path = write(tmp_path / "sine.mcap", times(n), np.zeros(n), u)
    r = replay(path, ReplayOptions(estimators=("uio",), uio_form=form, smooth=True), keep=True)
    mid = slice(2000, 6000)  # away from both ends' transients
    basis = np.column_stack([np.sin(w * t[mid]), np.cos(w * t[mid])])
    for name, gain_want, phase_want in (
            ("uio_smooth", (1 + (w * K) ** 2) ** -order, -w * DT / 2),
            ("uio", (1 + (w * K) ** 2) ** (-order / 2), -w * DT / 2 - order * math.atan(w * K))):
        (s, c), *_ = np.linalg.lstsq(basis, r.signals[name][mid], rcond=None)
        gain = math.hypot(s, c) / (amp * np.sinc(f0 * DT))
        assert gain == pytest.approx(gain_want, rel=2e-4), name
        # the first-order-hold backward step is exact for a piecewise-linear input: on a sinusoid
        # it leaves a phase error O((w dt)^2) (2.6e-4 rad here), far below the causal lag (0.6 rad)
        assert math.atan2(c, s) == pytest.approx(phase_want, abs=5e-4), name


def test_identical_whatever_the_block_size(run, tmp_path):
    n = DRIVE.samples
    big = write(tmp_path / "big.mcap", times(n), run.measured_position, run.voltage)
    small = write(tmp_path / "small.mcap", times(n), run.measured_position, run.voltage, chunk_size=3000)
    opts = ReplayOptions(estimators=LINEAR, smooth=True)
    a, b = replay(big, opts, keep=True), replay(small, opts, keep=True)
    with LogReader(small) as log:
        assert sum(1 for _ in log.iter_blocks(["/drive"], {"/drive": ["position"]})) > 10
    for name in LINEAR:
        assert np.array_equal(a.signals[f"{name}_smooth"], b.signals[f"{name}_smooth"]), name


def test_irregular_timing_per_interval(run, tmp_path):
    """Intervals varying by +-40 %: each backward step takes its own interval's coefficients
    (the recursion written out here per sample), but an interval within 0.1 % of dt, which the
    causal pass stepped as dt, takes dt's."""
    n = 3000
    rng = np.random.default_rng(3)
    h = np.rint(DT * (1 + 0.4 * rng.uniform(-1, 1, n)) * 1e9).astype(np.int64)
    h[0] = 0
    t = np.cumsum(h)
    x, u = run.measured_position[:n], run.voltage[:n]
    path = write(tmp_path / "jitter.mcap", t, x, u)
    r = replay(path, ReplayOptions(estimators=("uio",), uio_form="velocity", smooth=True), keep=True)
    assert r.timing["path"] == "mixed" and r.timing["per_interval_samples"] > 0.99 * n
    f = r.signals["uio"]
    y = np.empty(n)
    y[-1] = f[-1]
    for i in range(n - 2, -1, -1):
        hi = (t[i + 1] - t[i]) * 1e-9
        hi = DT if abs(hi / DT - 1) <= 1e-3 else hi
        p = math.exp(-hi / K)
        c = K / hi * (1 - p)
        y[i] = p * y[i + 1] + (c - p) * f[i + 1] + (1 - c) * f[i]
    assert np.max(np.abs(r.signals["uio_smooth"] - y)) <= 1e-10 * np.max(np.abs(y))


def test_bad_span_restarts_the_backward_pass_and_holds(run, tmp_path):
    n = DRIVE.samples
    x = run.measured_position.copy()
    x[1500:1503] = np.nan
    r = replay(write(tmp_path / "bad.mcap", times(n), x, run.voltage),
               ReplayOptions(estimators=("uio",), smooth=True), keep=True)
    s, f = r.signals["uio_smooth"], r.signals["uio"]
    assert np.all(np.isfinite(s))
    assert np.all(s[1500:1503] == s[1499])  # held over the span
    want_before = backward_scipy(f[:1500], K, 2, DT)  # restarted at the last good sample
    want_after = backward_scipy(f[1503:], K, 2, DT)
    assert np.max(np.abs(s[:1500] - want_before)) <= 1e-10 * np.max(np.abs(want_before))
    assert np.max(np.abs(s[1503:] - want_after)) <= 1e-10 * np.max(np.abs(want_after))


def test_smooth_columns_in_the_outputs(regular, tmp_path):
    opts = ReplayOptions(estimators=("uio", "ndo"), smooth=True)
    ref = replay(regular, opts, keep=True)
    out_csv = tmp_path / "e.csv"
    replay(regular, opts, output=out_csv)
    with open(out_csv) as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["time", "log_time_ns", "uio", "ndo", "uio_smooth", "ndo_smooth"]
    col = np.array([float(row[4]) for row in rows[1:]])
    assert np.array_equal(col, ref.signals["uio_smooth"])
    out_mcap = tmp_path / "e.mcap"
    replay(regular, opts, output=out_mcap)
    with LogReader(out_mcap) as log:
        data = log.read_all(["/estimate/uio_smooth"], {"/estimate/uio_smooth": ["force"]})
    assert np.array_equal(data["/estimate/uio_smooth"]["force"], ref.signals["uio_smooth"])
    pq = pytest.importorskip("pyarrow.parquet")
    out_pq = tmp_path / "e.parquet"
    replay(regular, opts, output=out_pq)
    table = pq.read_table(out_pq)
    assert {"uio_smooth", "ndo_smooth"} <= set(table.column_names)
    if "truth" in table.column_names:
        assert "uio_smooth_error" in table.column_names


def test_unsupported_estimator_is_a_one_line_error(regular, capsys, tmp_path):
    out = tmp_path / "never.csv"
    code = main(["replay", str(regular), "--estimator", "smo", "--smooth", "--sigma", "100", "-o", str(out), "-q"])
    assert code != 0
    err = capsys.readouterr().err
    lines = [ln for ln in err.strip().splitlines() if ln]
    assert len(lines) == 1 and "--smooth" in lines[0] and "smo" in lines[0], err
    assert not out.exists()


def test_cli_prints_the_smoothed_metrics(regular, capsys):
    assert main(["replay", str(regular), "--estimator", "uio", "--smooth", "--json", "-q"]) == 0
    import json
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["smooth"]["estimators"]["uio"]["order"] == 2
    assert "uio_smooth" in out["estimate_stats"] and "uio_smooth" in out["metrics"]


def test_smoothed_beats_the_causal_uio_at_its_best_k(tmp_path):
    """The issue's target on a quantised encoder (1 um at 10 kHz): the smoothed UIO's rms error
    vs the true F at the causal optimum's k at least 10 % below the causal UIO's best over a
    2^(1/2) grid of k (docs/replay.md: the full table)."""
    scen = su.SCENARIOS["drive-10khz"].replace(duration=1.0, encoder_resolution=1e-6)
    sim = su.simulate(scen)
    path = write(tmp_path / "q.mcap", times(scen.samples), sim.measured_position, sim.voltage, sim.signals["force"])
    rows = []
    for k in (2.5e-4, 3.5e-4, 5e-4, 7e-4, 1e-3, 1.4e-3):
        r = replay(path, ReplayOptions(estimators=("uio",), smooth=True, parameters=ReplayParameters(k=k)))
        rows.append((r.metrics["uio"]["rms"], r.metrics["uio_smooth"]["rms"], k))
    causal, smooth_at_best, k_best = min(rows)
    assert rows[0][0] > causal < rows[-1][0]  # an interior optimum: the grid brackets it
    assert smooth_at_best <= 0.9 * causal, (k_best, causal, smooth_at_best)
