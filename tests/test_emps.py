"""The EMPS benchmark: logs/emps.mcap is DATA_EMPS.mat imported with the preset, and the UIO's
estimate of F on it recovers the published friction (docs/emps.md).

The recordings are in the repository, ``data/emps/`` (DATA_EMPS.mat and DATA_EMPS_PULSES.mat);
a missing file is a failure (every clone has them). The fit tests read only the shipped
``logs/emps.mcap``.
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from servo_cli import UioPosition
from servo_cli.identify.friction_fit import fit_coulomb_offset, filtered_velocity, friction_model, position_uio_estimate
from servo_cli.log.importers import EMPS, EMPS_PUBLISHED, import_mat
from servo_cli.log import LogReader, topics

ROOT = Path(__file__).resolve().parents[1]
LOG = ROOT / "logs" / "emps.mcap"
DATA = ROOT / "data" / "emps" / "DATA_EMPS.mat"
PULSES = ROOT / "data" / "emps" / "DATA_EMPS_PULSES.mat"


def read(path):
    with LogReader(path) as reader:
        return reader.metadata, reader.read_all([topics.DRIVE_TOPIC])[topics.DRIVE_TOPIC]


@pytest.fixture(scope="module")
def emps_log():
    meta, drive = read(LOG)
    return meta[topics.METADATA_NAME], drive


# ------------------------------------------------------------------------------- the log

def test_the_recordings_are_in_the_repository():
    """Both recordings, the description and the licence ship with the repository."""
    for name in ("DATA_EMPS.mat", "DATA_EMPS_PULSES.mat", "EMPS_Description.pdf", "SOURCE_REPO_LICENSE.md"):
        path = DATA.parent / name
        assert path.is_file() and path.stat().st_size > 0, f"{path} missing"
    assert "Apache License" in (DATA.parent / "SOURCE_REPO_LICENSE.md").read_text(encoding="utf-8")


def test_import_reproduces_the_shipped_log(tmp_path):
    out = tmp_path / "emps.mcap"
    import_mat(DATA, out, **EMPS)
    meta_new, new = read(out)
    meta_old, old = read(LOG)
    assert meta_new == meta_old
    assert new.keys() == old.keys()
    for name in old:
        np.testing.assert_array_equal(new[name], old[name], err_msg=name)


def test_cli_emps_preset_reproduces_the_shipped_log(tmp_path, capsys):
    from servo_cli import cli

    out = tmp_path / "emps.mcap"
    assert cli.main(["import", os.fspath(DATA), "--emps", "-o", os.fspath(out)]) == 0
    assert "24841 samples at 1000 Hz (24.84 s) from DATA_EMPS.mat" in capsys.readouterr().out
    meta_new, new = read(out)
    meta_old, old = read(LOG)
    assert meta_new == meta_old and all(np.array_equal(new[n], old[n]) for n in old)


def test_cli_emps_preset_imports_the_pulses_recording_with_a_warning(tmp_path, capsys):
    """DATA_EMPS_PULSES.mat's position is not on the 50 nm grid of DATA_EMPS.mat (its qm is
    another quantity's scale): imported all the same, with a warning saying how many samples are
    off and by how much; the log then replays."""
    scipy_io = pytest.importorskip("scipy.io", reason="importing the .mat file needs scipy")
    from servo_cli import cli
    from servo_cli.replay import replay

    out = tmp_path / "pulses.mcap"
    assert cli.main(["import", os.fspath(PULSES), "--emps", "-o", os.fspath(out)]) == 0
    captured = capsys.readouterr()
    mat = scipy_io.loadmat(PULSES)
    ratio = mat["qm"].ravel() / 5e-8
    off = np.abs(ratio - np.rint(ratio))
    n_off, worst = int(np.sum(off > 1e-3)), int(np.argmax(off))
    assert n_off > 20000  # the premise: most samples are off the grid
    assert (f"warning: {PULSES}: position is not a whole number of 5e-08 m encoder counts at {n_off} of "
            f"24841 samples (worst sample {worst}: {off[worst]:.3g} count off)") in captured.err
    assert "24841 samples at 1000 Hz" in captured.out
    meta, drive = read(out)
    np.testing.assert_array_equal(drive["position"], mat["qm"].ravel())
    np.testing.assert_array_equal(drive["encoder_counts"], np.rint(ratio).astype(np.int64))
    r = replay(out)
    assert r.samples == 24841 and r.timing["path"] == "fixed-dt"
    assert all(np.isfinite(s["rms"]) for s in r.estimate_stats.values())


def test_shipped_log_holds_the_recording_as_recorded(emps_log):
    import scipy.io as scipy_io  # the test extra has scipy

    mat = scipy_io.loadmat(DATA)
    meta, drive = emps_log
    t = mat["t"].ravel()
    np.testing.assert_array_equal(drive["position"], mat["qm"].ravel())
    np.testing.assert_array_equal(drive["voltage"], mat["vir"].ravel())  # V, not N: the gain is metadata
    np.testing.assert_array_equal(drive["log_time"], np.rint((t - t[0]) * 1e9).astype(np.int64))
    np.testing.assert_array_equal(drive["encoder_counts"] * 5e-8, mat["qm"].ravel())  # 50 nm per count
    assert float(meta["voltage_gain"]) == float(mat["gtau"][0, 0])


def test_shipped_log_metadata(emps_log):
    meta, drive = emps_log
    assert drive["position"].size == 24841
    assert meta["source"] == "import" and meta["source_file"] == "DATA_EMPS.mat"
    assert float(meta["sample_time"]) == 1e-3  # mean interval; the stamps jitter by +-20 ns
    assert float(meta["b"]) == EMPS_PUBLISHED["M"] and float(meta["a"]) == -EMPS_PUBLISHED["Fv"]
    assert float(meta["voltage_gain"]) == pytest.approx(EMPS_PUBLISHED["gtau"], rel=1e-4)
    k = float(meta["k"])
    assert k == 0.01 and float(meta["smo_k"]) == k
    assert float(meta["L"]) == float(meta["p"]) == 1 / k
    assert float(meta["sigma"]) > EMPS_PUBLISHED["Fc"] + abs(EMPS_PUBLISHED["offset"])
    assert "Janot" in meta["attribution"] and "Apache" in meta["attribution"]


def test_shipped_log_holds_the_reference_and_the_loop_gains():
    """The drive's P-P loop of the .mat file: its reference qg on /reference (same times as
    /drive, as recorded) and kp, kv in the metadata (read from the file: 160.18, 243.45)."""
    import scipy.io as scipy_io

    mat = scipy_io.loadmat(DATA)
    with LogReader(LOG) as reader:
        meta = reader.metadata[topics.METADATA_NAME]
        data = reader.read_all([topics.DRIVE_TOPIC, topics.REFERENCE_TOPIC])
    np.testing.assert_array_equal(data[topics.REFERENCE_TOPIC]["position"], mat["qg"].ravel())
    np.testing.assert_array_equal(data[topics.REFERENCE_TOPIC]["log_time"], data[topics.DRIVE_TOPIC]["log_time"])
    assert meta["reference_topic"] == "/reference:position"
    assert meta["loop_controller"] == "pp-cascade"
    assert float(meta["loop_kp"]) == float(mat["kp"][0, 0]) == 160.18
    assert float(meta["loop_kv"]) == float(mat["kv"][0, 0]) == 243.45


def test_loop_gains_come_from_the_file(tmp_path):
    """A file with other kp/kv: the log records the file's, not the preset's defaults."""
    import scipy.io as scipy_io

    mat = {k: v for k, v in scipy_io.loadmat(DATA).items() if not k.startswith("__")}
    mat["kp"], mat["kv"] = np.array([[100.0]]), np.array([[50.0]])
    src = tmp_path / "other.mat"
    scipy_io.savemat(src, mat)
    res = import_mat(src, tmp_path / "other.mcap", **EMPS)
    assert res.metadata["loop_kp"] == "100.0" and res.metadata["loop_kv"] == "50.0"


# ------------------------------------------------------------------------------- the fit

def test_fit_recovers_a_known_coulomb_offset():
    rng = np.random.default_rng(1)
    v = np.concatenate([np.linspace(-0.2, 0.2, 2001), np.linspace(0.2, -0.2, 2001)])
    f = friction_model(v, 20.0, -3.0) + rng.normal(0, 0.5, v.size)
    f[np.abs(v) < 0.005] = 100.0  # near reversals: left out by min_speed
    fit = fit_coulomb_offset(v, f, min_speed=0.01)
    assert fit.fc == pytest.approx(20.0, abs=0.05) and fit.offset == pytest.approx(-3.0, abs=0.05)
    assert fit.residual_rms == pytest.approx(0.5, rel=0.1)
    assert fit.samples_used == int(np.sum(np.abs(v) >= 0.01)) and fit.samples == v.size
    fc, offset, stats = fit_coulomb_offset(v, f, min_speed=0.01)
    assert (fc, offset) == (fit.fc, fit.offset) and stats == fit
    with pytest.raises(ValueError, match="both directions"):
        fit_coulomb_offset(np.abs(v), f, min_speed=0.01)
    with pytest.raises(ValueError, match="one length"):
        fit_coulomb_offset(v[:-1], f)


def test_filtered_velocity_is_the_uio_filter_of_the_position():
    dt, k = 1e-3, 1e-2
    t = np.arange(2000) * dt
    x = 0.3 * t + 0.01  # a ramp, started at rest: v_f -> 0.3 after the double pole settles
    v = filtered_velocity(x, k=k, dt=dt)
    assert v[0] == 0.0
    np.testing.assert_allclose(v[t > 20 * k], 0.3, rtol=1e-6)
    # the same as the position UIO's own filtered_velocity, sample by sample
    uio = UioPosition(a=-1.0, b=1.0, k=k, dt=dt)
    uio.reset(float(x[0]))
    own = []
    for xi in x[:50]:
        uio.step(float(xi), 0.0, 0.0)
        own.append(uio.filtered_velocity)
    np.testing.assert_allclose(v[:50], own, rtol=1e-12, atol=1e-15)


def test_uio_fit_lands_near_the_published_friction(emps_log):
    """Fc and offset fitted to the UIO's F_hat vs the IDIM-LS values (Fc 20.3935 N, offset
    -3.1648 N). Tolerance: 0.5 N on Fc (2.5 %) and 0.3 N on the offset. The two estimates
    differ in method (IDIM-LS fits M, Fv, Fc, offset jointly on Butterworth-filtered,
    decimated data; here M and Fv are fixed and F_hat is the lumped rest, lagged by the UIO's
    filter), and across k = 5..20 ms and min_speed = 5..20 mm/s the fit moves within
    Fc 20.3..20.6 N, offset -3.18..-3.32 N; the tolerance covers that spread and still fails
    on a gross modelling error: gtau left out gives Fc = -15.5 N, a = 0 gives Fc = 37 N. (It
    does not see a one-sample voltage shift, which moves Fc by 0.16 N: the sampling convention
    is tested where it is implemented.)"""
    meta, drive = emps_log
    a, b, k, dt, gain = (float(meta[key]) for key in ("a", "b", "k", "sample_time", "voltage_gain"))
    f, v = position_uio_estimate(drive["position"], drive["voltage"], a=a, b=b, k=k, dt=dt, voltage_gain=gain)
    t = drive["log_time"] * 1e-9
    fit = fit_coulomb_offset(v, f, min_speed=0.01, mask=t >= 10 * k)
    assert abs(fit.fc - EMPS_PUBLISHED["Fc"]) < 0.5
    assert abs(fit.offset - EMPS_PUBLISHED["offset"]) < 0.3
    assert fit.residual_rms < 2.5  # the symmetric model's misfit (asymmetric viscous friction)
    assert fit.samples_used > 0.9 * f.size


def test_uio_sees_the_asymmetric_viscous_friction(emps_log):
    """What the symmetric model misses: per direction, F_hat - (Fc sign v) has slope
    Fv_dir - Fv, matching the description's asymmetric model (sec. 4.2: Fv+ = 166.7,
    Fv- = 240.4 N s/m) to within 10 N s/m (its own identification differs by method; the
    UIO gives 165.2 and 239.8)."""
    meta, drive = emps_log
    a, b, k, dt, gain = (float(meta[key]) for key in ("a", "b", "k", "sample_time", "voltage_gain"))
    f, v = position_uio_estimate(drive["position"], drive["voltage"], a=a, b=b, k=k, dt=dt, voltage_gain=gain)
    used = (drive["log_time"] * 1e-9 >= 10 * k) & (np.abs(v) >= 0.01)
    for sign, published in ((1, 166.7061), (-1, 240.4236)):
        s = used & (np.sign(v) == sign)
        slope = np.polyfit(v[s], f[s], 1)[0]
        assert abs(EMPS_PUBLISHED["Fv"] + slope - published) < 10.0


def test_replay_agrees_with_the_fit_script(emps_log, tmp_path):
    """``servo-cli replay logs/emps.mcap --estimator uio`` computes the same F_hat."""
    from servo_cli.replay import pipeline as replay

    meta, drive = emps_log
    a, b, k, dt, gain = (float(meta[key]) for key in ("a", "b", "k", "sample_time", "voltage_gain"))
    f, _ = position_uio_estimate(drive["position"], drive["voltage"], a=a, b=b, k=k, dt=dt, voltage_gain=gain)
    out = tmp_path / "uio.csv"
    replay.replay(os.fspath(LOG), replay.ReplayOptions(estimators=("uio",)), output=os.fspath(out))
    table = np.genfromtxt(out, delimiter=",", names=True, comments="#")
    np.testing.assert_allclose(table["uio"], f, rtol=0, atol=1e-9)
