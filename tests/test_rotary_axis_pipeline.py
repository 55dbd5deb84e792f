"""A rotary axis with gravity and three cogging harmonics, from simulation to firmware, through the CLI.

``simulate --config examples/rotary_axis.toml`` (the plant's position-force map), then
``identify --position-force`` with both terms, ``replay --compensate-model`` with the identified
model, and ``export-firmware`` of it. The checks are the issue's targets: every map coefficient
(as the sin/cos coefficients ``A_n cos phi_n``, ``A_n sin phi_n``) within 5 % of the truth's
amplitude, the intervals covering the truth, and the compensated replay's rms of ``F_hat`` at
least 80 % below the uncompensated one's. The truth is the scenario file's, the simulation the
plant's RK4 (checked against ``solve_ivp`` in ``test_position_force_sim_replay.py``); identify's
own check on an independently integrated axis is ``tests/identify/test_position_force.py``.
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import os
import tomllib

import numpy as np
import pytest

from servo_cli.cli.app import main
from servo_cli.common.model_file import read_model

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENARIO = os.path.join(ROOT, "examples", "rotary_axis.toml")


def invoke(*args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory):
    d = tmp_path_factory.mktemp("rotary")
    log, model = d / "rot.mcap", d / "model.toml"
    code, out, err = invoke("simulate", "--config", SCENARIO, "-o", log, "--quiet")
    assert code == 0, err
    with open(SCENARIO, "rb") as fh:
        truth = tomllib.load(fh)
    specs = [f"{t['period']!r}:{len(t['harmonics'])}" for t in truth["position_force"]]
    args = ["identify", log, "-o", model, "--json"]
    for s in specs:
        args += ["--position-force", s]
    code, out, err = invoke(*args)
    assert code == 0, err
    fit = json.loads(out)
    replays = {}
    for name, extra in (("plain", []), ("compensated", ["--compensate-model"])):
        code, out, err = invoke("replay", log, "--model", model, "--estimator", "uio", "--k", truth["k"],
                                "-o", d / f"{name}.csv", "--json", *extra)
        assert code == 0, err
        replays[name] = json.loads(out)
    return dict(dir=d, log=log, model=model, truth=truth, fit=fit, replays=replays)


def test_units_are_rotary_throughout(pipeline):
    assert pipeline["fit"]["units"]["axis"] == "rotary"
    assert pipeline["fit"]["units"]["inertia"] == "kg m^2"
    assert pipeline["replays"]["compensated"]["units"]["force"] == "N m"
    with open(pipeline["model"]) as fh:
        text = fh.read()
    assert "kg m^2" in text and "kg: the moving mass" not in text


def test_map_coefficients_within_5_percent_and_covered(pipeline):
    truth, fit = pipeline["truth"], pipeline["fit"]
    assert len(fit["position_force"]) == len(truth["position_force"])
    for t_true, t_fit in zip(truth["position_force"], fit["position_force"]):
        assert t_fit["period"] == pytest.approx(t_true["period"], rel=1e-12)
        assert t_fit["covered_periods"] > 1
        got = {h["n"]: h for h in t_fit["harmonics"]}
        for h in t_true["harmonics"]:
            g = got[h["n"]]
            a = h["amplitude"]
            for true_c, fit_c in ((a * math.cos(h["phase"]), g["amplitude"] * math.cos(g["phase"])),
                                  (a * math.sin(h["phase"]), g["amplitude"] * math.sin(g["phase"]))):
                assert abs(fit_c - true_c) <= 0.05 * a, (h, g)
            lo, hi = g["amplitude_interval95"]
            assert lo <= a <= hi, (h, g)


def test_plant_parameters_recovered(pipeline):
    p, truth = pipeline["fit"]["parameters"], pipeline["truth"]
    assert p["b"] == pytest.approx(truth["b"], rel=0.01)
    assert p["a"] == pytest.approx(truth["a"], rel=0.03)
    assert p["friction_coulomb"] == pytest.approx(truth["friction_coulomb"], rel=0.05)


def test_compensate_model_lowers_the_rms_of_f_hat_by_80_percent(pipeline):
    plain = pipeline["replays"]["plain"]["estimate_stats"]["uio"]["rms"]
    comp = pipeline["replays"]["compensated"]["estimate_stats"]["uio"]["rms"]
    assert pipeline["replays"]["compensated"]["compensated_model"] is True
    assert comp <= 0.2 * plain, (plain, comp)


def test_the_model_file_round_trips_the_map(pipeline):
    terms = read_model(pipeline["model"])["position_force"]
    x = np.linspace(-7.0, 7.0, 101)
    fit_terms = pipeline["fit"]["position_force"]
    direct = sum(h["amplitude"] * np.sin(h["n"] * 2 * np.pi * x / t["period"] + h["phase"])
                 for t in fit_terms for h in t["harmonics"])
    from servo_cli.common.position_force import evaluate
    np.testing.assert_allclose(evaluate(terms, x), direct, rtol=0, atol=1e-12)


def test_export_firmware_of_the_identified_model(pipeline):
    out = pipeline["dir"] / "axis_model.hpp"
    code, _, err = invoke("export-firmware", pipeline["model"], "-o", out)
    assert code == 0, err
    with open(out) as fh:
        text = fh.read()
    assert text.count("PositionForceMap<float, ") >= 2
