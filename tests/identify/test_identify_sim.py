"""Recovery of known parameters from simulated logs (position and voltage only)."""
from __future__ import annotations

import math

import numpy as np

from servo_cli.identify.identify import IdentifyOptions, identify


def _rel(value, true):
    return abs(value / true - 1)


def test_coulomb_model(coulomb_log):
    path, s = coulomb_log
    r = identify(path)
    p = r.parameters
    assert _rel(p["b"], s.b) < 0.01
    assert _rel(p["a"], s.a - s.friction_viscous) < 0.005  # a lumps the viscous friction: a - B
    assert _rel(p["friction_coulomb"], s.friction_coulomb) < 0.02
    assert abs(p["offset"]) < 0.05
    assert r.relative_force_error < 0.01
    assert not [w for w in r.warnings if "periodic" in w]  # no ripple in this plant


def test_asymmetric_model_on_a_symmetric_axis(coulomb_log):
    """Per-direction levels and slopes: both equal the symmetric truth."""
    path, s = coulomb_log
    p = identify(path, IdentifyOptions(friction="asymmetric")).parameters
    for side in ("positive", "negative"):
        assert _rel(p[f"friction_coulomb_{side}"], s.friction_coulomb) < 0.03
        assert _rel(p[f"friction_viscous_{side}"], -(s.a - s.friction_viscous)) < 0.01
    assert _rel(p["b"], s.b) < 0.01
    assert _rel(p["a"], s.a - s.friction_viscous) < 0.01  # -(Fv+ + Fv-)/2
    assert abs(p["offset"]) < 0.1


def test_stribeck_with_ripple(stribeck_ripple_log):
    """The issue's targets: b, a - B within 3 %, fc, fs within 10 %, A_r within 10 %, omega
    within 2 % (here much closer), and the 95 % intervals reported for every parameter."""
    path, s = stribeck_ripple_log
    r = identify(path, IdentifyOptions(friction="stribeck", ripple=True, k=3e-3))
    p = r.parameters
    assert _rel(p["b"], s.b) < 0.01
    assert _rel(p["a"], s.a - s.friction_viscous) < 0.005
    assert _rel(p["friction_coulomb"], s.friction_coulomb) < 0.02
    assert _rel(p["friction_static"], s.friction_static) < 0.03
    assert _rel(p["stribeck_velocity"], s.stribeck_velocity) < 0.05
    assert _rel(p["ripple_amplitude"], s.ripple_amplitude) < 0.01
    assert _rel(p["ripple_omega"], s.ripple_omega) < 0.002
    assert abs(math.remainder(p["ripple_phase"] - s.ripple_phase, 2 * math.pi)) < 0.02
    assert set(r.stderr) == set(p) and all(np.isfinite(v) and v > 0 for v in r.stderr.values())
    # no identifiability warning; the fit at 2 k disagrees beyond the (narrow) statistical
    # intervals on this noise-free log, which the sensitivity check says (issue 20)
    assert [w for w in r.warnings if " and 2k: the fits disagree" not in w] == []
    for name, value in {"b": s.b, "ripple_amplitude": s.ripple_amplitude, "ripple_omega": s.ripple_omega}.items():
        lo, hi = r.interval95[name]  # the total intervals, with the systematic part, hold the truth
        assert lo <= value <= hi, (name, value, lo, hi)


def test_without_ripple_says_the_residual_is_periodic(stribeck_ripple_log):
    path, s = stribeck_ripple_log
    r = identify(path, IdentifyOptions(friction="coulomb"))
    notes = [w for w in r.warnings if "periodic in position" in w]
    assert len(notes) == 1
    omega = float(notes[0].split("omega = ")[1].split()[0])
    assert _rel(omega, s.ripple_omega) < 0.01
