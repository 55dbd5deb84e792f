"""Axis units (linear / rotary) through the outputs, ``--min-speed auto``, and the import of a CSV
file without a header row (columns by number)."""
from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pytest

from servo_cli.cli.app import main
from servo_cli.common.model_file import read_model
from servo_cli.common.units import ROTARY
from servo_cli.replay import min_speed as min_speed_mod
from servo_cli.identify.identify import IdentifyOptions, identify
from servo_cli.log import LogReader, LogWriter, topics

DT = 1e-3
AMPLITUDE, OMEGA = 1.0, 2 * math.pi * 0.5  # rad, rad/s
B, A, FC = 0.05, -0.2, 0.3  # kg m^2, N m s/rad, N m


def invoke(*args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def write_rotary(path, kind="rotary", q=None, duration=6.0, offset=0.0):
    """A rotary axis on a sine, written with LogWriter: u = b x'' - a x' + Fc sign(x') [N m]
    (``q``: the angle rounded to that lattice [rad])."""
    t = np.arange(int(round(duration / DT))) * DT
    x = AMPLITUDE * np.sin(OMEGA * t)
    v = AMPLITUDE * OMEGA * np.cos(OMEGA * t)
    acc = -AMPLITUDE * OMEGA**2 * np.sin(OMEGA * t)
    u = B * acc - A * v + FC * np.sign(v)
    x = x + offset
    if q is not None:
        x = np.round(x / q) * q
    meta = {"position_topic": f"{topics.DRIVE_TOPIC}:position", "voltage_topic": f"{topics.DRIVE_TOPIC}:voltage",
            "sample_time": repr(DT), "a": repr(A), "b": repr(B), "k": "0.01"}
    if kind is not None:
        meta["axis_units"] = kind
    with LogWriter(str(path)) as log:
        ch = log.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
        log.add_metadata(topics.METADATA_NAME, meta)
        log.write(np.rint(t * 1e9).astype(np.int64) + 10**9,
                  {ch: {"encoder_counts": np.zeros(len(t), np.int64), "position": x, "voltage": u}})
    return path


@pytest.fixture(scope="module")
def rotary_log(tmp_path_factory):
    return write_rotary(tmp_path_factory.mktemp("units") / "rotary.mcap")


# ------------------------------------------------------------------------------- outputs

def test_identify_json_and_model_file_in_rotary_units(rotary_log, tmp_path):
    model = tmp_path / "axis.toml"
    code, out, err = invoke("identify", rotary_log, "-o", model, "--json", "-q")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["units"] == ROTARY.as_dict()
    assert doc["units"]["inertia"] == "kg m^2" and doc["units"]["damping"] == "N m s/rad"
    assert doc["filter"]["min_speed_source"] == "log" and "rad/s" in doc["filter"]["min_speed_reason"]
    text = model.read_text()
    assert "b = " in text and "# kg m^2: the inertia" in text
    assert "# N m s/rad: the plant's" in text and "# N m" in text
    assert " N s/m" not in text and "# kg:" not in text
    assert read_model(model)["identification"]["units"] == "rotary"
    assert doc["parameters"]["b"] == pytest.approx(B, rel=0.1)  # a rotary axis like any other


def test_identify_table_names_the_units(rotary_log):
    code, out, err = invoke("identify", rotary_log, "-q")
    assert code == 0, err
    rows = {line.split()[0]: line for line in out.splitlines() if line.split()}
    assert rows["b"].endswith("kg m^2") and rows["a"].endswith("N m s/rad")
    assert rows["friction_coulomb"].endswith("N m")
    assert "residual rms" in out and " N m," in out and "rad/s" in out


def test_units_override_and_bad_value(rotary_log, tmp_path):
    code, out, err = invoke("identify", rotary_log, "--units", "linear", "--json", "-q")
    assert code == 0, err
    assert json.loads(out)["units"]["inertia"] == "kg"
    model = tmp_path / "m.toml"
    for command in (("identify", rotary_log, "-o", model), ("replay", rotary_log, "-o", tmp_path / "e.csv"),
                    ("plot", rotary_log, "-o", tmp_path / "p.png"), ("info", rotary_log)):
        code, out, err = invoke(*command, "--units", "angular")
        lines = err.strip().splitlines()
        assert code != 0 and len(lines) == 1 and "angular" in lines[0] and "rotary" in lines[0], (command, err)
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_bad_metadata_value_is_one_line(tmp_path):
    path = write_rotary(tmp_path / "bad.mcap", kind="angular", duration=1.0)
    code, _, err = invoke("info", path)
    assert code != 0 and "axis_units" in err and len(err.strip().splitlines()) == 1
    code, out, err = invoke("info", path, "--units", "rotary", "--json")  # --units overrides it
    assert code == 0 and json.loads(out)["units"]["axis"] == "rotary"


@pytest.mark.parametrize("kind, bound, rejected", [("rotary", None, False), ("linear", None, True),
                                                    ("rotary", 1000.5, True), ("rotary", 1001.5, False)])
def test_position_bound_is_per_axis_kind(tmp_path, kind, bound, rejected):
    """A multi-turn angle (1000 +- 1 rad) is no bad sample on a rotary axis (no default bound); on a
    linear axis 1000 +- 1 m passes the 1e3 m default bound in half the samples; --max-position
    given is used as given on either, at the boundary's two sides."""
    log = write_rotary(tmp_path / f"{kind}.mcap", kind=kind, duration=2.0, offset=1000.0)
    extra = [] if bound is None else ["--max-position", bound]
    code, out, err = invoke("replay", log, "--estimator", "uio", "--json", *extra)
    assert code == 0, err
    doc = json.loads(out)
    assert bool(doc["rejected"]) == rejected, doc["rejected"]


def test_log_without_axis_units_is_linear(tmp_path):
    """A log without the metadata key (every earlier log) is a linear axis: info and replay say so,
    and the 1e3 m position bound applies (1000 +- 1 m: samples rejected)."""
    log = write_rotary(tmp_path / "old.mcap", kind=None, duration=2.0, offset=1000.0)
    code, out, err = invoke("info", log, "--json")
    assert code == 0, err
    assert json.loads(out)["units"]["axis"] == "linear"
    code, out, err = invoke("replay", log, "--estimator", "uio", "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["units"]["position"] == "m" and doc["rejected"]


def test_replay_json_table_and_parquet_units(rotary_log, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    out_path = tmp_path / "est.parquet"
    code, out, err = invoke("replay", rotary_log, "--estimator", "uio", "-o", out_path, "--json", "-q")
    assert code == 0, err
    assert json.loads(out)["units"]["force"] == "N m"
    schema = pq.read_schema(out_path)
    assert schema.field("uio").metadata == {b"unit": b"N m"}
    assert schema.field("time").metadata == {b"unit": b"s"}
    assert json.loads(schema.metadata[b"servo_uio"])["axis_units"] == "rotary"
    code, out, err = invoke("replay", rotary_log, "--estimator", "uio", "-q")
    assert code == 0 and "mean [N m]" in out
    code, out, err = invoke("replay", rotary_log, "--estimator", "uio", "-q", "--units", "linear")
    assert code == 0 and "mean [N]" in out
    summary = tmp_path / "fleet.csv"
    code, out, err = invoke("replay", rotary_log, "--estimator", "uio", "-q", "--summary", summary, "--backend", "serial")
    assert code == 0, err
    import csv

    with summary.open() as fh:
        row = next(csv.DictReader(fh))
    assert row["axis_units"] == "rotary" and row["units_force"] == "N m"


def test_plot_axes_in_rotary_units(rotary_log, tmp_path):
    matplotlib = pytest.importorskip("matplotlib")
    svg = tmp_path / "p.svg"
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        code, _, err = invoke("plot", rotary_log, "-o", svg)
    assert code == 0, err
    text = svg.read_text()
    assert "position [rad]" in text and "velocity [rad/s]" in text and "position [m]" not in text
    fit = tmp_path / "fit.svg"
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        code, _, err = invoke("identify", rotary_log, "--plot", fit, "-q")
    assert code == 0, err
    text = fit.read_text()
    assert "velocity [rad/s]" in text and "residual [N m]" in text and "[m/s]" not in text


def test_info_prints_the_axis(rotary_log):
    code, out, _ = invoke("info", rotary_log)
    assert code == 0 and "axis: rotary" in out
    code, out, _ = invoke("info", rotary_log, "--json")
    assert json.loads(out)["units"]["position"] == "rad"


# ------------------------------------------------------------------------------- --min-speed auto

def test_min_speed_auto_is_a_share_of_the_speed(rotary_log):
    """A noise-free sine: |v| = A w |cos|, whose 99th percentile is A w cos(0.005 pi) (the share of
    a period where |cos| > c is (2/pi) acos c); the threshold is 0.1 % of it."""
    r = identify(rotary_log, IdentifyOptions(check_periodicity=False))
    v99 = AMPLITUDE * OMEGA * math.cos(0.005 * math.pi)
    assert r.min_speed_choice.source == "log"
    assert r.min_speed_choice.v99 == pytest.approx(v99, rel=2e-3)
    assert r.min_speed == pytest.approx(1e-3 * v99, rel=2e-3)
    fixed = identify(rotary_log, IdentifyOptions(check_periodicity=False, min_speed=2e-3))
    assert fixed.min_speed == 2e-3 and fixed.min_speed_choice.source == "option"


def test_min_speed_auto_noise_floor(tmp_path):
    """A coarse lattice: the floor is 3 standard deviations of the velocity estimate's noise,
    sigma_x sqrt(sum h^2), sigma_x >= q / sqrt(12): checked against the standard deviation of the
    estimate of a white position noise (Monte Carlo, not the impulse response), and the gain
    against the continuous estimate's order of magnitude."""
    q = 2e-3  # rad: 3 sigma_v = 3 q/sqrt(12) sqrt(G) ~ 0.56 rad/s >> 0.1 % of 3.1 rad/s
    path = write_rotary(tmp_path / "coarse.mcap", q=q)
    r = identify(path, IdentifyOptions(check_periodicity=False))
    assert r.min_speed_choice.source == "log" and "noise" in r.min_speed_choice.reason
    sigma_x = r.k_choice.noise.noise
    assert sigma_x >= q / math.sqrt(12)
    rng = np.random.default_rng(1)
    from servo_cli import _core

    chains = _core.IdentificationChains(10 * DT, DT, 1, DT)
    chains.reset_position(0.0)
    noise = rng.standard_normal(200_000)
    v = chains.front(noise, np.zeros(len(noise)), None)[3][100:]
    assert r.min_speed == pytest.approx(3 * sigma_x * float(np.std(v)), rel=0.005)
    # the continuous estimate s/(k_v s + 1)^2 of white noise of density sigma^2 dt has variance
    # sigma^2 dt / (4 k_v^3) = sigma^2 / (4 dt^2) at k_v = dt: the discrete one is of that order
    assert 0.05 < min_speed_mod.velocity_noise_gain(DT) * DT**2 < 0.5


def test_min_speed_on_emps_is_near_the_former_default():
    """EMPS (0.125 m/s at most, 50 nm): 0.1 % of the speed, 1.25e-4 m/s (the former 5e-4 within 4x)."""
    import pathlib

    log = pathlib.Path(__file__).resolve().parents[1] / "logs" / "emps.mcap"
    r = identify(log, IdentifyOptions(check_periodicity=False))
    assert 1e-4 < r.min_speed < 1.5e-4 and r.units.kind == "linear"


def test_min_speed_bad_value(rotary_log):
    code, _, err = invoke("identify", rotary_log, "--min-speed", "fast")
    assert code != 0 and "--min-speed" in err and len(err.strip().splitlines()) == 1


# ------------------------------------------------------------------------------- no-header CSV

def _csv(path, rows):
    path.write_text("\n".join(",".join(str(v) for v in r) for r in rows) + "\n")
    return path


def test_no_header_import_by_number(tmp_path):
    t = np.arange(200) * 0.01
    x = np.sin(t)
    u = 3 * np.cos(t)
    src = _csv(tmp_path / "j.csv", [(ti, 7, xi, 1.5, ui) for ti, xi, ui in zip(t, x, u)])
    out = tmp_path / "j.mcap"
    code, _, err = invoke("import", src, "--no-header", "--time", 1, "--position", 3, "--voltage", 5,
                          "--voltage-gain", 10, "--units", "rotary", "-o", out)
    assert code == 0, err
    with LogReader(str(out)) as reader:
        meta = reader.metadata[topics.METADATA_NAME]
        d = reader.read_all([topics.DRIVE_TOPIC])[topics.DRIVE_TOPIC]
    np.testing.assert_allclose(d["position"], x, rtol=0, atol=1e-15)
    np.testing.assert_allclose(d["voltage"], u, rtol=0, atol=1e-15)  # as recorded; the gain is metadata
    assert meta["axis_units"] == "rotary" and float(meta["voltage_gain"]) == 10.0
    assert json.loads(meta["source_signals"]) == {"time": "column 1", "position": "column 3", "voltage": "column 5"}
    code, out_text, _ = invoke("info", out)
    assert "axis: rotary" in out_text


def test_header_columns_by_number_when_unambiguous(tmp_path):
    src = tmp_path / "h.csv"
    src.write_text("t,x,2\n" + "".join(f"{i * 0.01},{i * 1e-3},{i}\n" for i in range(50)))
    out = tmp_path / "h.mcap"
    code, _, err = invoke("import", src, "--time", "1", "--position", "x", "--voltage", "2", "-o", out)
    assert code == 0, err  # "2" is a header name: that column (the third), not the second
    with LogReader(str(out)) as reader:
        d = reader.read_all([topics.DRIVE_TOPIC])[topics.DRIVE_TOPIC]
        meta = reader.metadata[topics.METADATA_NAME]
    np.testing.assert_array_equal(d["voltage"], np.arange(50.0))
    assert meta["axis_units"] == "linear"


def test_no_header_errors(tmp_path):
    src = _csv(tmp_path / "e.csv", [(i * 0.01, i, 2 * i) for i in range(20)])
    out = tmp_path / "e.mcap"
    code, _, err = invoke("import", src, "--no-header", "--time", 1, "--position", 2, "--voltage", 14, "-o", out)
    assert code != 0 and len(err.strip().splitlines()) == 1
    assert str(src) in err and "column 14" in err and "3 columns" in err
    code, _, err = invoke("import", src, "--no-header", "--time", 1, "--position", "pos", "--voltage", 3, "-o", out)
    assert code != 0 and "by number" in err
    lines = src.read_text().splitlines()
    lines[6] = "0.06,6,oops"
    src.write_text("\n".join(lines) + "\n")
    code, _, err = invoke("import", src, "--no-header", "--time", 1, "--position", 2, "--voltage", 3, "-o", out)
    assert code != 0 and len(err.strip().splitlines()) == 1
    assert f"{src}:7" in err and "voltage column 3" in err and "'oops'" in err
    assert not out.exists()
