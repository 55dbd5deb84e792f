"""Plots break their lines at gaps in time and over bad spans (issue 25): the Line2D data of the
figures drawn (Agg) holds NaN there, and no segment joins the two sides of a gap."""
from __future__ import annotations

import io
from types import SimpleNamespace

import numpy as np
import pytest

from servo_cli.common.line_breaks import GAP_FACTOR, break_lines, gap_indices
from servo_cli.log import LogWriter, topics
from servo_cli.replay import ReplayOptions, ReplayParameters, replay
from servo_cli.replay.plots import PlotOptions, plot_log

matplotlib = pytest.importorskip("matplotlib")
matplotlib.use("Agg")
from matplotlib.figure import Figure  # noqa: E402

DT = 1e-4
GAP_START, GAP_END = 1000, 1300  # samples [GAP_START, GAP_END) missing: 30 ms without data


@pytest.fixture
def figures(monkeypatch):
    """The figures saved while the test runs (the plot functions close them after saving)."""
    saved = []
    original = Figure.savefig

    def keep(self, *args, **kwargs):
        saved.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    return saved


def _lines(fig):
    return [line for ax in fig.axes for line in ax.get_lines()]


def _assert_broken_at(line, t_before: float, t_after: float) -> None:
    """A NaN between the last sample before the gap and the first after it, nowhere else."""
    x, y = (np.asarray(v, float) for v in line.get_data())
    i = int(np.flatnonzero(np.isclose(x, t_before))[0])
    assert np.isclose(x[i + 2], t_after), "one row inserted in the gap"
    assert np.isnan(y[i + 1]) and t_before < x[i + 1] < t_after
    assert np.isfinite(y[i]) and np.isfinite(y[i + 2])


def _times():
    n = 3000
    keep = np.r_[0:GAP_START, GAP_END:n]
    return keep * DT, keep


# ------------------------------------------------------------------------------- the helper

def test_one_nan_row_per_gap_midway():
    t = np.array([0.0, 1.0, 2.0, 3.0, 10.0, 11.0, 12.0, 20.0])
    tt, cols = break_lines(t, {"y": np.arange(8)})
    np.testing.assert_array_equal(tt, [0, 1, 2, 3, 6.5, 10, 11, 12, 16, 20])
    y = cols["y"]
    assert np.isnan(y[4]) and np.isnan(y[8])
    np.testing.assert_array_equal(y[~np.isnan(y)], np.arange(8))


def test_threshold_is_twice_the_median_interval():
    t = np.cumsum([0.0, 1, 1, 1, 1.99, 1, 1, 2.01, 1])
    assert list(gap_indices(t)) == [6]  # 1.99 is not a gap, 2.01 is
    assert GAP_FACTOR == 2.0
    jitter = np.cumsum(1 + 0.4 * (np.random.default_rng(1).random(500) - 0.5))  # +-20 %
    assert gap_indices(jitter).size == 0


def test_bad_samples_become_nan_and_inputs_stay():
    t = np.arange(6.0)
    y = np.arange(6.0)
    bad = np.array([0, 0, 1, 1, 0, 0], bool)
    tt, cols = break_lines(t, {"y": y}, bad=bad)
    np.testing.assert_array_equal(tt, t)
    assert np.isnan(cols["y"][2:4]).all() and np.isfinite(cols["y"][[0, 1, 4, 5]]).all()
    assert np.isfinite(y).all()


# ------------------------------------------------------------------------------- the figures

@pytest.fixture(scope="module")
def gap_log(tmp_path_factory):
    """A recorded log (/drive and a truth topic) with 30 ms missing at 0.1 s."""
    path = tmp_path_factory.mktemp("gaps") / "gap.mcap"
    t, _ = _times()
    x = 0.02 * np.sin(2 * np.pi * 5 * t)
    z = np.zeros(len(t))
    with LogWriter(path) as log:
        d = log.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
        f = log.add_channel(topics.TRUTH_FORCE_TOPIC, topics.DISTURBANCE)
        log.add_metadata(topics.METADATA_NAME, {
            "position_topic": "/drive:position", "voltage_topic": "/drive:voltage",
            "truth_topic": "/truth/force:total", "a": "-123", "b": "0.69", "k": "0.001", "sample_time": "1e-4"})
        log.write(np.rint(t * 1e9).astype(np.int64),
                  {d: {"encoder_counts": z.astype(np.int64), "position": x, "voltage": np.cos(t)},
                   f: {"total": 10 * np.sin(t), "friction": z, "ripple": z, "load": z, "position_force": z}})
    return path


def test_recorded_plot_breaks_every_line_at_the_gap(gap_log, figures):
    assert plot_log(str(gap_log), io.BytesIO(), PlotOptions()) == "recorded"
    lines = _lines(figures[-1])
    assert len(lines) == 4  # position, velocity, voltage, truth
    for line in lines:
        _assert_broken_at(line, (GAP_START - 1) * DT, GAP_END * DT)


def test_replay_plot_breaks_every_line_at_the_gap(gap_log, tmp_path, figures):
    out = tmp_path / "est.mcap"
    replay(gap_log, ReplayOptions(estimators=("uio",), parameters=ReplayParameters()), output=out)
    assert plot_log(str(out), io.BytesIO(), PlotOptions()) == "replay"
    lines = _lines(figures[-1])
    assert len(lines) == 5  # truth, uio, the error, the position, the voltage (on a twin axis)
    for line in lines:
        _assert_broken_at(line, (GAP_START - 1) * DT, GAP_END * DT)


def test_replay_plot_masks_the_held_estimate_over_a_bad_span(tmp_path, figures):
    """A non-finite voltage: replay holds the last estimate there; the plot draws no estimate."""
    path = tmp_path / "bad.mcap"
    n = 2000
    t = np.arange(n) * DT
    x = 0.01 * np.sin(2 * np.pi * 3 * t)
    v = np.cos(t)
    v[500:520] = np.nan
    with LogWriter(path) as log:
        d = log.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
        log.add_metadata(topics.METADATA_NAME, {
            "position_topic": "/drive:position", "voltage_topic": "/drive:voltage",
            "a": "-123", "b": "0.69", "k": "0.001", "sample_time": "1e-4"})
        log.write(np.rint(t * 1e9).astype(np.int64),
                  {d: {"encoder_counts": np.zeros(n, np.int64), "position": x, "voltage": v}})
    out = tmp_path / "est.mcap"
    r = replay(path, ReplayOptions(estimators=("uio",), parameters=ReplayParameters()), output=out, keep=True)
    assert np.isfinite(r.signals["uio"][500:520]).all()  # held in the output
    plot_log(str(out), io.BytesIO(), PlotOptions())
    estimate = next(line for line in _lines(figures[-1]) if line.get_label() == "uio")
    y = np.asarray(estimate.get_ydata(), float)
    assert np.isnan(y[500:520]).all() and np.isfinite(y[:500]).all() and np.isfinite(y[520:]).all()


def test_identify_plot_breaks_the_time_series_at_a_gap(figures):
    from servo_cli.identify.plot import plot_identification

    t, _ = _times()
    y = np.sin(t)
    signals = {"time": t, "force": y, "prediction": 0.9 * y, "used": np.ones(len(t), bool),
               "velocity": np.cos(t), "position": np.sin(t)}
    result = SimpleNamespace(signals=signals, relative_force_error=0.1, residual_rms=0.1, friction="coulomb",
                             parameters={"friction_coulomb": 1.0, "offset": 0.0, "a": -1.0}, source="x.mcap")
    plot_identification(result, io.BytesIO())
    a = figures[-1].axes[0]
    measured, predicted = a.get_lines()[:2]
    for line in (measured, predicted):
        _assert_broken_at(line, (GAP_START - 1) * DT, GAP_END * DT)
