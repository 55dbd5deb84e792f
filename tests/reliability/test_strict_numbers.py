"""Issue 21: model and parameter values finite and within physical bounds (one line naming the
file and the key, never a traceback); TOML bombs (a 401-digit integer, arrays 100 000 deep);
a diverged estimator's metrics reported as NaN/null with a reason, never as an error of 0;
``--json`` strict JSON in every command."""
from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from reliability_helpers import cli, drive_log

from servo_cli.common import strict_json


def _strict(text: str):
    """json.loads that refuses NaN, Infinity and -Infinity (Python's accepts them)."""
    def refuse(name):
        raise AssertionError(f"not JSON: {name}")
    return json.loads(text, parse_constant=refuse)


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    return drive_log(tmp_path_factory.mktemp("strict") / "run.mcap", 3000)


def _model(path, plant: str):
    path.write_text(f"[plant]\n{plant}\n")
    return path


def _one_line(run, *fragments):
    assert run.code == 1, (run.out, run.err)
    assert run.err.startswith("error: ") and run.err.count("\n") == 1, run.err
    assert "Traceback" not in run.err
    for f in fragments:
        assert f in run.err, (f, run.err)
    return run.err


MODELS = [
    ("a = -1e308\nb = 1e308", ["[plant] a", "|a| <= 1e12"]),
    ("a = -1.0\nb = 1e308", ["[plant] b", "<= 1e9"]),
    ("a = -1.0\nb = 0.0", ["[plant] b", "> 0"]),
    ("a = -1.0\nb = 1.0\nfriction_coulomb = 1e300", ["[plant] friction_coulomb", "1e12"]),
    ("a = -1.0\nb = nan", ["[plant] b", "not a finite number"]),
    ("a = 1" + "0" * 400 + "\nb = 1.0", ["[plant] a", "401 digits", "too large"]),
    ("a = -1.0\nb = 1" + "0" * 400, ["[plant] b", "401 digits"]),
    ("a = 1" + "0" * 5000 + "\nb = 1.0", ["not a usable TOML file"]),  # past Python's int digit limit
    ("a = " + "[" * 100_000 + "]" * 100_000 + "\nb = 1.0", ["nested too deep"]),
    ("a = -1.0\nb = " + "{x = " * 50_000 + "1" + "}" * 50_000, ["nested too deep"]),
    ("a = \"-1\"\nb = 1.0", ["[plant] a", "not a finite number"]),
]


@pytest.mark.parametrize("plant, fragments", MODELS, ids=[f"model{i}" for i in range(len(MODELS))])
@pytest.mark.parametrize("command", ["replay", "simulate"])
def test_bad_model_file_is_one_line(tmp_path, log, command, plant, fragments):
    model = _model(tmp_path / "m.toml", plant)
    args = ("replay", log, "--model", model) if command == "replay" else ("simulate", "--model", model, "--no-log")
    err = _one_line(cli(*args, "-q"), "m.toml: ", *fragments)
    assert len(err) < 400


CONFIGS = [
    ("a = -1e308\nb = 1e308\n", ["cfg.toml", "'a'", "|a| <= 1e12"]),
    ("[plant]\nb = 1e308\n", ["cfg.toml", "'b'", "<= 1e9"]),
    ("k = 1e9\n", ["cfg.toml", "'k'", "<= 1e3"]),
    ("sigma = 1" + "0" * 400 + "\n", ["cfg.toml", "sigma", "401 digits"]),
    ("duration = " + "[" * 100_000 + "]" * 100_000 + "\n", ["cfg.toml", "nested too deep"]),
]


@pytest.mark.parametrize("text, fragments", CONFIGS, ids=[f"config{i}" for i in range(len(CONFIGS))])
def test_bad_config_is_one_line(tmp_path, text, fragments):
    cfg = tmp_path / "cfg.toml"
    cfg.write_text(text)
    _one_line(cli("simulate", "--config", cfg, "--no-log", "-q"), *fragments)


OPTIONS = [
    ("simulate", ["--a", "-1e308", "--b", "1e308", "--no-log"], ["'a'", "|a| <= 1e12"]),
    ("simulate", ["--b", "2e9", "--no-log"], ["'b'", "<= 1e9"]),
    ("simulate", ["--sigma", "1e13", "--no-log"], ["'sigma'", "<= 1e12"]),
    ("replay", ["--a", "-1e308", "--b", "1e308"], ["'a'", "|a| <= 1e12"]),
    ("replay", ["--k", "1e4"], ["'k'", "<= 1e3"]),
    ("bode", ["--a", "-1e308", "--b", "1e308", "--no-measured"], ["'a'", "|a| <= 1e12"]),
]


@pytest.mark.parametrize("command, args, fragments", OPTIONS, ids=[" ".join([c, *a]) for c, a, _ in OPTIONS])
def test_out_of_bounds_options(log, command, args, fragments):
    target = (log,) if command == "replay" else ()
    _one_line(cli(command, *target, *args), *fragments)


def test_bounds_edges_accepted(log):
    assert cli("simulate", "--no-log", "-q", "--duration", "0.01", "--b", "0.69").code == 0
    r = cli("replay", log, "--estimator", "uio", "--a", "-1e12", "--b", "1e9", "--json")
    assert r.code == 0, r.err
    _strict(r.out)


# ---------------------------------------------------------------------------------------------
# NaN metrics: never an error of 0

def test_streaming_max_keeps_nan():
    from servo_cli.sim.metrics import StreamingMetrics, worse

    assert math.isnan(worse(0.0, math.nan)) and math.isnan(worse(math.nan, 1.0)) and worse(1.0, 2.0) == 2.0
    m = StreamingMetrics(["uio"], t_min=0.0)
    n = 10
    m.add({"time": np.arange(n) * 1e-3, "force": np.ones(n), "uio": np.full(n, np.nan), "tracking_error": np.zeros(n)})
    r = m.result()
    assert math.isnan(r.estimators["uio"].max) and math.isnan(r.estimators["uio"].rms)


@pytest.fixture
def unchecked(monkeypatch):
    """The replay's parameter check off: the probe of issue 21 (a = -1e308, b = 1e308), whose
    estimates are all NaN, runs through the rest of the pipeline."""
    import servo_cli.replay.timing as timing

    monkeypatch.setattr(timing, "check_values", lambda *a, **k: None)


def test_diverged_replay_reports_nan_not_zero(unchecked, tmp_path):
    from servo_cli.sim.simulation_log import simulate_to_log
    from servo_cli.sim.scenario import scenario_by_name

    truth_log = tmp_path / "sim.mcap"
    simulate_to_log(scenario_by_name("paper-fig1").replace(duration=0.2), truth_log)
    args = ("replay", truth_log, "--a", "-1e308", "--b", "1e308", "--estimator", "uio,smo")
    r = cli(*args, "--json")
    assert r.code == 0, r.err
    doc = _strict(r.out)
    assert doc["metrics"]["uio"]["max"] is None and doc["metrics"]["uio"]["rms"] is None
    assert doc["estimate_stats"]["uio"]["min"] is None and doc["estimate_stats"]["uio"]["max"] is None
    assert doc["metrics"]["smo"]["max"] > 0
    assert "metrics.uio.max=nan" in doc["non_finite"]["fields"] and doc["non_finite"]["reason"]
    assert doc["non_finite_estimates"]["samples"]["uio"] > 0 and "smo" not in doc["non_finite_estimates"]["samples"]
    assert "warning: " in r.err and "not finite" in r.err

    r = cli(*args)
    assert r.code == 0 and "not finite" in r.err
    uio_line = next(line for line in r.out.splitlines() if line.startswith("uio ") and "nan" in line)
    assert "0.0000" not in uio_line

    summary = tmp_path / "s.csv"
    r = cli(*args, "--summary", summary, "--backend", "serial", "-q")
    assert r.code == 0, r.err
    with summary.open() as fh:
        row = next(csv.DictReader(fh))
    for key in ("uio_error_max", "uio_error_rms", "uio_min", "uio_max"):
        assert row[key] in ("", "nan", "NaN"), (key, row[key])  # was 0.0, inf, -inf
    assert "not finite" in row["non_finite"]


def test_diverged_simulation_reports_null_with_reason():
    r = cli("simulate", "--a", "-1e11", "--b", "1e-9", "--no-log", "-q", "--duration", "0.05", "--t-min", "0",
            "--json")
    assert r.code == 0, r.err
    doc = _strict(r.out)
    assert doc["metrics"]["uio"]["max"] is None
    assert "uio" in doc["non_finite_estimates"]["estimators"]
    assert "not finite" in r.err


# ---------------------------------------------------------------------------------------------
# strict JSON

def test_strict_json_helper():
    text = strict_json.dumps({"a": math.nan, "b": [1.0, math.inf], "c": {"d": -math.inf}, "e": np.float64("nan"),
                              "s": "https://h/x?sig=1"})
    doc = _strict(text)
    assert doc["a"] is None and doc["b"] == [1.0, None] and doc["c"]["d"] is None and doc["e"] is None
    assert doc["non_finite"]["fields"] == ["a=nan", "b[1]=inf", "c.d=-inf", "e=nan"]
    assert doc["s"] == "https://h/x?<redacted>"
    assert _strict(strict_json.dumps([{"x": math.nan}, {"y": 1.0}])) == [
        {"x": None, "non_finite": {"fields": ["x=nan"], "reason": strict_json.REASON}}, {"y": 1.0}]
    assert "non_finite" not in _strict(strict_json.dumps({"x": 1.0}))


def test_every_json_command_is_strict(log, tmp_path, unchecked):
    runs = {
        "replay diverged": cli("replay", log, "--json", "--a", "-1e308", "--b", "1e308"),  # NaN estimates
        "replay many diverged": cli("replay", log, log, "--json", "--a", "-1e308", "--b", "1e308", "--backend", "serial"),
        "info": cli("info", log, "--json"),
        "replay": cli("replay", log, "--json", "--t-min", "100"),  # an empty statistics window
        "replay many": cli("replay", log, log.parent / "missing.mcap", "--json", "--backend", "serial"),
        "simulate": cli("simulate", "--no-log", "--duration", "0.05", "--t-min", "1", "--json"),  # no samples: NaN
        "sweep": cli("sweep", "--sigma", "60:200:2lin", "--estimator", "smo", "--duration", "0.05", "--t-min", "1",
                     "--json"),
        "bode": cli("bode", "--no-measured", "--points", "3", "--json"),
        "identify": cli("identify", log, "--json"),
    }
    for name, r in runs.items():
        assert r.out.strip(), (name, r.err)
        _strict(r.out)  # refuses NaN, Infinity, -Infinity
