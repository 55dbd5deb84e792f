"""The digital twin on the EMPS benchmark (data/emps/; docs/emps.md's table): the recorded loop
(the voltage is the P-P loop's command plus the pulses of DATA_EMPS_PULSES), the published
model's figures against the benchmark's, and the identified and refined models against them."""
from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np
import pytest
import scipy.io

from servo_cli import cli
from servo_cli.common.model_file import read_model
from servo_cli.log.importers import EMPS, import_mat
from servo_cli.log.window import TimeWindow
from servo_cli.twin.twin import read_recording, run_twin

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data" / "emps"
PUBLISHED_MODEL = ROOT / "examples" / "emps" / "published.toml"


@pytest.fixture(scope="module")
def pulses(tmp_path_factory):
    folder = tmp_path_factory.mktemp("twin_emps")
    log = folder / "pulses.mcap"
    import_mat(str(DATA / "DATA_EMPS_PULSES.mat"), str(log), **EMPS)
    return folder, log


def test_the_recorded_voltage_is_the_pp_loop_plus_the_pulses():
    """The premise of the loop injection, from the .mat file alone: vir = kv (kp (qg - qm) - v)
    + pulses_N with v the backward difference of qm (the drive's), to 0.07 V rms; without the
    pulses the mismatch is 2.5 V rms (the pulses are 5 V steps)."""
    d = scipy.io.loadmat(DATA / "DATA_EMPS_PULSES.mat")
    q, qg, vir, pulses = (d[k].ravel() for k in ("qm", "qg", "vir", "pulses_N"))
    v = np.concatenate([[0.0], np.diff(q)]) / 1e-3
    loop = d["kv"].item() * (d["kp"].item() * (qg - q) - v)
    assert np.std(vir - loop - pulses) < 0.08
    assert np.std(vir - loop) > 2.0


def test_import_carries_the_pulses_as_the_loop_injection(pulses):
    rec = read_recording(os.fspath(pulses[1]))
    d = scipy.io.loadmat(DATA / "DATA_EMPS_PULSES.mat")
    assert rec.metadata["loop_injection_topic"] == "/loop_injection:voltage"
    np.testing.assert_array_equal(rec.injection, d["pulses_N"].ravel())


def test_published_model_reproduces_the_benchmark_figures(pulses):
    """Open loop: the plain reference simulation quoted for the benchmark, 89.8 % (RMSE 8.4 mm).
    Closed loop with the pulses: the description's simulation reports a force relative error of
    8.94 % on PULSES (sec. 3.5, its own velocity filters); the twin gives 7.96 %. Without the
    pulses the closed loop misses them: 37 %."""
    rec = read_recording(os.fspath(pulses[1]))
    model = read_model(os.fspath(PUBLISHED_MODEL))
    open_loop = run_twin(rec, model, "published", "open")
    assert open_loop.fit_percent == pytest.approx(89.8, abs=0.05)
    assert open_loop.rmse == pytest.approx(8.42e-3, abs=0.01e-3)
    closed = run_twin(rec, model, "published", "closed")
    assert 0.075 < closed.force_relative_error < 0.085
    assert closed.rmse < 1e-5
    blind = run_twin(dataclasses.replace(rec, injection=None), model, "published", "closed")
    assert blind.force_relative_error > 0.3


def test_identified_asymmetric_model_beats_the_published_in_the_closed_loop(pulses, tmp_path, capsys):
    """Identified on DATA_EMPS (logs/emps.mcap), simulated on PULSES through the recorded loop
    with its pulses: 7.3 % against the published model's 8.0 %."""
    model = tmp_path / "asym.toml"
    assert cli.main(["identify", os.fspath(ROOT / "logs" / "emps.mcap"), "--friction", "asymmetric",
                     "-o", os.fspath(model)]) == 0
    capsys.readouterr()
    rec = read_recording(os.fspath(pulses[1]))
    published = run_twin(rec, read_model(os.fspath(PUBLISHED_MODEL)), "published", "closed")
    identified = run_twin(rec, read_model(os.fspath(model)), "identified", "closed")
    assert identified.force_relative_error < published.force_relative_error - 0.004


@pytest.mark.parametrize("fit_on, test_on", [(0, 1), (1, 0)])
def test_refined_asymmetric_model_reaches_97_percent_on_held_out_pulses(pulses, fit_on, test_on, capsys):
    """PULSES split in two halves of 12.42 s: identified (asymmetric, 5 parameters) and refined by
    open-loop multiple shooting on one half, simulated open loop on the other: >= 97 % both ways
    (98.1 % and 98.8 %); the equation-error estimate alone gives 95.6 % from the first half."""
    folder = pulses[0]
    halves = []
    for i, (start, end) in enumerate(((0.0, 12.42), (12.42, None))):
        path = folder / f"half{i}.mcap"
        if not path.exists():
            import_mat(str(DATA / "DATA_EMPS_PULSES.mat"), str(path), **EMPS, window=TimeWindow.of(start, end))
        halves.append(path)
    model = folder / f"refined{fit_on}.toml"
    assert cli.main(["identify", os.fspath(halves[fit_on]), "--friction", "asymmetric", "--refine", "output-error",
                     "--refine-loop", "open", "-o", os.fspath(model), "--force", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["refine"]["method"].startswith("open-loop multiple shooting")
    assert len(doc["refine"]["parameters"]) == 5
    rec = read_recording(os.fspath(halves[test_on]))
    assert run_twin(rec, read_model(os.fspath(model)), "refined", "open").fit_percent >= 97.0
