"""The same command twice gives the same bytes (no clock, no machine, no output name inside)."""
from __future__ import annotations

import numpy as np
import pytest
from reliability_helpers import cli


def _twice(tmp_path, make_args):
    paths = []
    for i, sub in enumerate(("a", "b")):
        folder = tmp_path / sub
        folder.mkdir()
        out = folder / f"out{i}{make_args.__defaults__[0]}"
        r = cli(*make_args(out))
        assert r.code == 0, r.err
        paths.append(out)
    return paths[0].read_bytes(), paths[1].read_bytes()


@pytest.fixture(scope="module")
def sources(tmp_path_factory):
    d = tmp_path_factory.mktemp("det")
    sim = d / "drive.mcap"
    assert cli("simulate", "--scenario", "drive-10khz", "--duration", "0.2", "-o", sim, "-q").code == 0
    csv = d / "run.csv"
    t = np.arange(300) * 1e-3
    np.savetxt(csv, np.c_[t, 1e-3 * np.sin(t), np.cos(t)], delimiter=",", header="t,x,u", comments="")
    return {"sim": sim, "csv": csv}


def test_simulate(tmp_path):
    def args(out, ext=".mcap"):
        return ("simulate", "--scenario", "drive-10khz", "--duration", "0.2", "-o", out, "-q")

    a, b = _twice(tmp_path, args)
    assert a == b and len(a) > 10_000


@pytest.mark.parametrize("ext", [".mcap", ".csv"])
def test_replay(sources, tmp_path, ext):
    def args(out, ext=ext):
        return ("replay", sources["sim"], "--estimator", "all", "-o", out, "-q")

    a, b = _twice(tmp_path, args)
    assert a == b and len(a) > 1000


def test_import(sources, tmp_path):
    def args(out, ext=".mcap"):
        return ("import", sources["csv"], "--time", "t", "--position", "x", "--voltage", "u", "--a", "-123",
                "--b", "0.69", "--k", "0.01", "-o", out)

    a, b = _twice(tmp_path, args)
    assert a == b and len(a) > 1000
