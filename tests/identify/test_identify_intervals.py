"""identify's intervals with their systematic part: coverage of the truth on logs of an axis
integrated in closed form (tests/identify/exact_axis.py), the parts in the JSON and the model
file, and --combine (one model from several runs: the sum of the runs' normal equations)."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

import exact_axis as ea
from servo_cli.cli.app import main
from servo_cli.common.model_file import read_model
from servo_cli.identify import uncertainty
from servo_cli.identify.identify import IdentifyOptions, _read, identify
from servo_cli.identify.models import FrictionModel
from servo_cli.identify.regression import solve

AXES = [ea.Axis(), ea.Axis(b=2.0, a=-30.0, fc=10.0, offset=-1.0), ea.Axis(fc=1.0, offset=0.2)]


@pytest.mark.parametrize("condition", [dict(dt=1e-3, duration=6.0), dict(dt=1e-4, duration=3.0, resolution=1e-6)],
                         ids=["1kHz-noise-free", "10kHz-1um-encoder"])
def test_total_intervals_cover_the_truth(tmp_path, condition):
    """The issue's target: the total interval covers the truth for >= 80 % of seeds for every
    parameter, noise-free logs included; the statistical part alone does not (on noise-free
    logs it misses b every time: the test fails if the systematic part is left out)."""
    hits, stat_hits, seeds = {}, {}, 6
    for seed in range(seeds):
        axis = AXES[seed % len(AXES)]
        path = tmp_path / f"s{seed}.mcap"
        ea.write(path, ea.simulate(axis, seed=seed, **condition))
        r = identify(path, IdentifyOptions())
        stat = r.statistical_interval95()
        for name, true in ea.truth(axis).items():
            lo, hi = r.interval95[name]
            hits[name] = hits.get(name, 0) + (lo <= true <= hi)
            stat_hits[name] = stat_hits.get(name, 0) + (stat[name][0] <= true <= stat[name][1])
            # the total is the statistical part plus the systematic one
            assert hi - r.parameters[name] == pytest.approx(
                r.uncertainty.statistical[name] + r.uncertainty.systematic[name], rel=1e-12)
    assert all(h >= 0.8 * seeds for h in hits.values()), hits
    assert min(stat_hits.values()) < 0.8 * seeds, stat_hits


def test_combine_sums_the_sources():
    values = {"b": 1.0, "a": -10.0}
    stderr = {"b": 0.01, "a": 0.1}
    refits = {"k": {"b": 1.02, "a": -10.5}, "selection": {"b": 0.99, "a": -10.0}, "velocity": None}
    u = uncertainty.combine(values, stderr, 2.0, refits, noise_bias=0.001)
    assert u.statistical == {"b": 0.02, "a": 0.2}
    assert u.sources["k"] == {"b": pytest.approx(0.02), "a": pytest.approx(0.5)}
    assert u.sources["selection"] == {"b": pytest.approx(2 * 0.01), "a": 0.0}  # SELECTION_FACTOR 2
    assert u.sources["noise"] == {"b": pytest.approx(0.001)}
    assert u.systematic["b"] == pytest.approx(0.02 + 0.02 + 0.001)
    assert u.interval("a", -10.0) == pytest.approx((-10.7, -9.3))


def test_disagreement_warning_names_the_parameter():
    w = uncertainty.disagreement_warning("k", {"b": 1.0, "a": -10.0}, {"b": 0.001, "a": 1.0},
                                         {"b": 1.1, "a": -10.5}, {"b": 0.001, "a": 1.0}, 2.0, "k and 2k")
    assert w is not None and w.startswith("b 1 vs 1.1 at k and 2k") and "a " not in w.split(":")[0]
    assert uncertainty.disagreement_warning("k", {"b": 1.0}, {"b": 0.1}, {"b": 1.1}, {"b": 0.1}, 2.0, "x") is None
    # beyond the fit's interval (2 x 0.03) but within the reach of both (2 x (0.03 + 0.03)): no warning
    assert uncertainty.disagreement_warning("k", {"b": 1.0}, {"b": 0.03}, {"b": 1.1}, {"b": 0.03}, 2.0, "x") is None


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("runs")
    axis = ea.Axis()
    paths = []
    for seed, amplitude in ((1, 0.05), (2, 0.02)):
        path = d / f"run{seed}.mcap"
        ea.write(path, ea.simulate(axis, dt=1e-3, duration=5.0, seed=seed, amplitude=amplitude), sample_time=1e-3)
        paths.append(path)
    return axis, paths


def test_combine_is_the_sum_of_the_runs_normal_equations(two_runs):
    """One model from two runs: the least squares of the runs' summed normal equations (each
    run filtered on its own at the same k), and blocks of both in the covariance."""
    axis, (p1, p2) = two_runs
    r = identify(p1, IdentifyOptions(k=1e-2), combine=(p2,))
    model = FrictionModel("coulomb")
    # the runs share the selection: --min-speed derived from the first run's head
    sums = [_read(str(p), model, IdentifyOptions(k=1e-2, min_speed=r.min_speed), keep=False)[0].sums for p in (p1, p2)]
    A = sum(s.totals()[0] for s in sums)
    c = sum(s.totals()[1] for s in sums)
    np.testing.assert_allclose(r.theta, np.linalg.solve(A, c), rtol=1e-10)
    assert r.blocks == sum(s.blocks for s in sums)
    # the sandwich over the blocks of both runs, none shared: the runs' own block scores at theta
    G = r.blocks
    Ainv = np.linalg.inv(A)
    cov = G / (G - 1) * Ainv @ sum(s.meat(r.theta) for s in sums) @ Ainv
    assert r.stderr["b"] == pytest.approx(math.sqrt(cov[0, 0]), rel=1e-8)
    assert r.samples_used == sum(s.samples for s in sums)
    assert r.runs == [str(p1), str(p2)]
    # different from either run alone
    alone = identify(p1, IdentifyOptions(k=1e-2))
    assert abs(alone.parameters["b"] - r.parameters["b"]) > 1e-6


def test_cli_combine(two_runs, tmp_path, capsys):
    axis, (p1, p2) = two_runs
    out = tmp_path / "axis.toml"
    assert main(["identify", str(p1), str(p2), "--combine", "--json", "-o", str(out)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["runs"] == [str(p1), str(p2)]
    for name, (lo, hi) in d["interval95"].items():  # the total: statistical + systematic
        slo, shi = d["interval95_statistical"][name]
        assert lo <= slo and shi <= hi
        assert hi - d["parameters"][name] == pytest.approx(shi - d["parameters"][name] + d["systematic"][name])
    info = read_model(out)["identification"]
    assert info["runs"] == ["run1.mcap", "run2.mcap"] and set(info["systematic"]) == set(d["parameters"])
    assert info["interval95"]["b"] == pytest.approx(d["interval95"]["b"])
    assert "k = " in info["k_choice"] and info["timing"] == "fixed-dt"


def test_cli_combine_refuses_a_summary_and_other_sample_times(two_runs, tmp_path, capsys):
    axis, (p1, p2) = two_runs
    assert main(["identify", str(p1), str(p2), "--combine", "--summary", str(tmp_path / "s.csv")]) == 2
    capsys.readouterr()
    other = tmp_path / "fast.mcap"
    ea.write(other, ea.simulate(axis, dt=5e-4, duration=3.0, seed=3), sample_time=5e-4)
    assert main(["identify", str(p1), str(other), "--combine"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "fast.mcap" in err[0] and "sample time" in err[0]


def test_printed_table_has_the_parts(two_runs, capsys):
    axis, (p1, _) = two_runs
    assert main(["identify", str(p1)]) == 0
    out = capsys.readouterr().out
    assert "systematic" in out and "95 % interval (total)" in out
    assert "filter: k = " in out and "regular sampling: fixed-dt filters" in out
    assert not math.isnan(float(out.split("\nb ")[1].split()[2]))  # the systematic column of b
