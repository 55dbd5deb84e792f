"""``replay`` without ``--k``: k chosen from the log by identify's rule (servo_cli.replay.choose_k),
with the precedence --k > the model file's [estimators] > the log's metadata k > chosen, and the choice reported (printed and
``k_choice`` in --json). The noise share of the chosen k is re-derived with scipy."""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import cont2discrete, lfilter

sys.path.insert(0, str(Path(__file__).resolve().parent / "identify"))
import exact_axis as ea  # noqa: E402

from servo_cli.cli.app import main  # noqa: E402
from servo_cli.identify.identify import IdentifyOptions, identify  # noqa: E402
from servo_cli.log.importers import import_arrays  # noqa: E402

DT = 1e-4
Q = 1e-6  # encoder resolution [m]
WEAK = dict(dt=DT, duration=3.0, resolution=Q, amplitude=0.02, frequencies=(0.5, 1.3), dither=0.2, kp=300, kd=10)
BOUND = 2e-3  # the rule's bound on the noise share (choose_k.BIAS_BOUND)


@pytest.fixture(scope="module")
def foreign(tmp_path_factory):
    """A 10 kHz log with a 1 um encoder and no k in its metadata (as a drive writes it), and a
    model file with the plant only."""
    folder = tmp_path_factory.mktemp("kchoice")
    run = ea.simulate(ea.Axis(), seed=0, **WEAK)
    path = folder / "weak.mcap"
    ea.write(path, run)
    model = folder / "m.toml"
    model.write_text("[plant]\na = -12.0\nb = 0.69\n")
    return folder, path, model, run


def _replay_json(capsys, *args):
    code = main(["replay", *map(str, args), "--json", "-q"])
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out), out.err


def _noise_share(x: np.ndarray, k: float) -> float:
    """sigma^2 G(k) / (var(s^2 H x) - sigma^2 G(k)): s^2/(ks+1)^2 discretised by scipy (FOH:
    the position linear between samples), the quantisation noise q/sqrt(12), warm-up 8 k."""
    num, den, _ = cont2discrete(([1.0, 0.0, 0.0], [k * k, 2 * k, 1.0]), DT, method="foh")
    num, den = np.ravel(num), np.ravel(den)
    imp = np.zeros(int(40 * k / DT))
    imp[0] = 1.0
    gain = float(np.sum(lfilter(num, den, imp) ** 2))
    acc = lfilter(num, den, x - x[0])[int(math.ceil(8 * k / DT)):]
    noise = (Q / math.sqrt(12.0)) ** 2 * gain
    return noise / (float(np.var(acc)) - noise)


def test_foreign_log_with_a_model_and_no_k(foreign, capsys):
    folder, path, model, run = foreign
    d, err = _replay_json(capsys, path, "--model", model, "--estimator", "uio,eso")
    c = d["k_choice"]
    assert c["source"] == "log" and d["parameters"]["k"] == c["k"]
    # on the candidate grid 10 dt 2^(j/4), above 10 dt (the encoder's noise is not negligible)
    j = 4 * math.log2(c["k"] / (10 * DT))
    assert j == pytest.approx(round(j), abs=1e-9) and round(j) >= 1
    # the smallest candidate whose noise share meets the bound (scipy's re-derivation)
    assert _noise_share(run.position, c["k"]) <= BOUND * 1.05
    assert _noise_share(run.position, c["k"] / 2 ** 0.25) > BOUND * 1.05
    assert c["encoder_resolution"] == pytest.approx(Q) and c["noise_share"] <= BOUND
    # as identify chooses its k on the same log
    assert identify(path, IdentifyOptions()).k == pytest.approx(c["k"], rel=1e-12)
    # the ESO's default p follows the chosen k
    assert d["assumed"]["p"] == pytest.approx(1.0 / c["k"])
    # printed: which k and why
    assert main(["replay", str(path), "--model", str(model), "--estimator", "uio", "-q"]) == 0
    out = capsys.readouterr().out
    line = next(t for t in out.splitlines() if t.startswith("k "))
    assert line.startswith(f"k chosen from the log: k = {c['k'] * 1e3:.4g} ms: the smallest of 10 dt")
    assert "encoder resolution 1e-06 m" in line


def test_the_models_identification_k_is_not_an_estimator_value(foreign, capsys):
    """[identification] k is the identification filters' constant (on the identified logs): not used."""
    folder, path, model, _ = foreign
    with_k = folder / "mk.toml"
    with_k.write_text(model.read_text() + "\n[identification]\nk = 0.05\n")
    d, _ = _replay_json(capsys, path, "--model", with_k, "--estimator", "uio")
    assert d["k_choice"]["source"] == "log" and d["parameters"]["k"] < 0.05


def test_k_option_wins(foreign, capsys):
    folder, path, model, _ = foreign
    d, _ = _replay_json(capsys, path, "--model", model, "--estimator", "uio", "--k", "0.002")
    assert d["parameters"]["k"] == 0.002
    assert d["k_choice"] == {"k": 0.002, "source": "option", "reason": "k = 2 ms (--k)"}


def test_metadata_k_wins_over_the_choice(foreign, capsys):
    folder, path, model, run = foreign
    with_k = folder / "with_k.mcap"
    import_arrays(run.time, run.position, run.voltage, with_k, k=0.003)
    d, _ = _replay_json(capsys, with_k, "--model", model, "--estimator", "uio")
    assert d["parameters"]["k"] == 0.003
    assert d["k_choice"]["source"] == "metadata" and "(the log's metadata)" in d["k_choice"]["reason"]
    d, _ = _replay_json(capsys, with_k, "--model", model, "--estimator", "uio", "--k", "0.001")
    assert d["parameters"]["k"] == 0.001 and d["k_choice"]["source"] == "option"


def test_the_models_estimator_values_come_before_the_metadata(foreign, capsys):
    """[estimators] k, p of the model file: over the log's metadata k (0.003) and the choice;
    --k and --p over the model file; a bad value is a one-line error naming the file."""
    folder, path, model, run = foreign
    with_k = folder / "with_k_meta.mcap"
    import_arrays(run.time, run.position, run.voltage, with_k, k=0.003)
    settled = folder / "settled.toml"
    settled.write_text(model.read_text() + "\n[estimators]\nk = 0.004\np = 150.0\n")
    for log in (path, with_k):
        d, _ = _replay_json(capsys, log, "--model", settled, "--estimator", "uio,eso")
        assert d["parameters"]["k"] == 0.004 and d["parameters"]["p"] == 150.0
        assert d["k_choice"]["source"] == "model" and "[estimators]" in d["k_choice"]["reason"]
    d, _ = _replay_json(capsys, with_k, "--model", settled, "--estimator", "uio,eso", "--k", "0.001", "--p", "90")
    assert d["parameters"]["k"] == 0.001 and d["parameters"]["p"] == 90.0 and d["k_choice"]["source"] == "option"
    bad = folder / "bad_estimators.toml"
    bad.write_text(model.read_text() + "\n[estimators]\nk = -1.0\n")
    assert main(["replay", str(path), "--model", str(bad), "--estimator", "uio", "-q"]) == 1
    err = capsys.readouterr().err.strip()
    assert "bad_estimators.toml" in err and "[estimators] k" in err and len(err.splitlines()) == 1
    typo = folder / "typo.toml"
    typo.write_text(model.read_text() + "\n[estimators]\nkk = 0.01\n")
    assert main(["replay", str(path), "--model", str(typo), "--estimator", "uio", "-q"]) == 1
    assert "unknown key 'kk' in [estimators]" in capsys.readouterr().err


def test_no_k_needed_no_choice(foreign, capsys):
    folder, path, model, _ = foreign
    d, _ = _replay_json(capsys, path, "--model", model, "--estimator", "eso", "--p", "200")
    assert d["k_choice"] is None and "k" not in d["parameters"]


def test_a_short_log_warns_that_no_k_meets_the_bound(foreign, capsys):
    """0.4 s: the largest k leaving 8 blocks of 50 k is 1 ms = 10 dt, whose noise share is above
    the bound (the scipy re-derivation): chosen, with a warning saying so."""
    folder, path, model, run = foreign
    short = folder / "short.mcap"
    n = 4000
    import_arrays(run.time[:n], run.position[:n], run.voltage[:n], short)
    assert _noise_share(run.position[:n], 10 * DT) > BOUND
    d, err = _replay_json(capsys, short, "--model", model, "--estimator", "uio")
    c = d["k_choice"]
    assert c["source"] == "log" and c["k"] == pytest.approx(10 * DT) and c["noise_share"] > BOUND
    assert len(c["warnings"]) == 1 and "give --k" in c["warnings"][0]
    assert f"warning: {short}: the position noise" in err
