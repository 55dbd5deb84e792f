"""The C++ closed loop (``servo_cli._core.ClosedLoop``) against the pure-Python reference of
``reference_closed_loop.py``, signal by signal.

Tolerance: every logged float signal within ``RTOL = 1e-9`` of its own scale (max |signal|);
the integer signals (``index``, ``encoder_counts``) equal. Both implementations do the same
arithmetic in the same order except the discretisation coefficients, which the reference
derives independently (50-digit closed forms, rounded once) and the C++ computes in double
(``exp``/``expm1``/series): they differ by a few ulps, which the stable loop keeps at that
level. Measured: <= 5e-13 of scale at paper-fig1 (largest: the tracking error, a 6e-16 m
position difference on its 1.3 mm scale), <= 1e-11 at drive-10khz (largest: the ripple, whose
sensitivity omega A_r = 1570 N/m turns a 3e-14 m position difference into 4e-11 N on 5 N). The SMO's sign switching and the
encoder's rounding could turn such differences into a different switching instant or count;
they did not (SMO estimates and counts are bit-identical), and RTOL leaves 2 to 4 orders of
magnitude of room while still catching a relative model change of 1e-6 (checked below).
"""
from __future__ import annotations


import numpy as np
import pytest

from reference_closed_loop import KEYS, run_reference
from servo_cli import Scenario, _core, scenario_by_name

RTOL = 1e-9
INTEGER_KEYS = ("index", "encoder_counts")


def _compare(scenario: Scenario, n: int) -> dict[str, float]:
    """Runs both; returns max |ref - cpp| / scale per float signal (asserting ints equal)."""
    cpp = _core.ClosedLoop(scenario.to_params()).run(n)
    ref = run_reference(scenario, n)
    assert set(cpp) == set(KEYS), "the reference must cover every logged signal"
    deviation = {}
    for key in KEYS:
        c, r = np.asarray(cpp[key]), np.asarray(ref[key])
        assert c.shape == r.shape == (n,), key
        if key in INTEGER_KEYS:
            np.testing.assert_array_equal(c, r, err_msg=key)
            continue
        assert np.all(np.isfinite(c)), key
        scale = float(np.max(np.abs(c)))
        deviation[key] = float(np.max(np.abs(c - r))) / scale if scale > 0 else float(np.max(np.abs(r)))
    return deviation


def _assert_within(deviation: dict[str, float]) -> None:
    bad = {k: v for k, v in deviation.items() if not v <= RTOL}
    assert not bad, f"signals off by more than {RTOL:g} of their scale: {bad}"


def test_paper_fig1_matches_reference():
    scenario = Scenario(name="paper-fig1", duration=0.3)
    n = scenario.samples
    assert n == 30000
    _assert_within(_compare(scenario, n))


def test_drive_10khz_matches_reference():
    """Encoder (quantised position, backward-difference velocity) and 10 RK4 substeps."""
    scenario = scenario_by_name("drive-10khz").replace(duration=0.3)
    n = scenario.samples
    cpp = _core.ClosedLoop(scenario.to_params()).run(n)
    # The run exercises the encoder: the measured position is quantised, not the true one.
    assert np.any(cpp["measured_position"] != cpp["position"])
    assert np.all(cpp["measured_position"] == cpp["encoder_counts"] * scenario.encoder_resolution)
    _assert_within(_compare(scenario, n))


def test_drive_10khz_with_active_saturation_matches_reference():
    """drive-10khz's 250 V limit is not reached by this reference (the start needs ~226 V),
    so 150 V makes the saturation act during the first milliseconds."""
    scenario = scenario_by_name("drive-10khz").replace(duration=0.3, voltage_limit=150.0)
    n = scenario.samples
    cpp = _core.ClosedLoop(scenario.to_params()).run(n)
    saturated = np.abs(cpp["command"]) > 150.0
    assert np.count_nonzero(saturated) >= 5
    assert np.all(np.abs(cpp["voltage"]) <= 150.0)
    assert np.all(cpp["voltage"][saturated] == 150.0 * np.sign(cpp["command"][saturated]))
    _assert_within(_compare(scenario, n))


@pytest.mark.parametrize("estimator", ["none", "eso", "smo"])
def test_other_compensations_match_reference(estimator):
    """The compensating estimator is switched; the rest is the paper-fig1 loop (shorter)."""
    scenario = Scenario(name="paper-fig1", duration=0.05, estimator=estimator)
    _assert_within(_compare(scenario, scenario.samples))


def _gravity_and_cogging():
    from servo_cli.common.position_force import Harmonic, PositionForceTerm

    gravity = PositionForceTerm(2 * np.pi, (Harmonic(1, 30.0, 0.4),))
    cogging = PositionForceTerm(0.004, (Harmonic(1, 6.0, 0.3), Harmonic(2, 2.0, -1.2), Harmonic(5, 1.0, 2.0)))
    return (gravity, cogging)


@pytest.mark.parametrize("feedforward", [False, True])
def test_position_force_and_feedforward_match_reference(feedforward):
    """A position force of two terms (gravity, a 4 mm cogging of harmonics 1, 2 and 5) in the
    plant, fed forward or not: the C++ loop against the reference's own term-by-term sum, on the
    encoder drive (the feed-forward at the quantised position)."""
    scenario = scenario_by_name("drive-10khz").replace(duration=0.2, position_force=_gravity_and_cogging(),
                                                       position_force_feedforward=feedforward)
    n = scenario.samples
    deviation = _compare(scenario, n)
    _assert_within(deviation)
    cpp = _core.ClosedLoop(scenario.to_params()).run(n)
    assert np.max(np.abs(cpp["position_force"])) > 20.0
    assert np.any(cpp["position_feedforward"] != 0) == feedforward


def test_comparison_detects_a_small_model_change():
    """The reference run with b changed by 1 ppm is far outside RTOL: the check can fail."""
    scenario = scenario_by_name("drive-10khz").replace(duration=0.3)
    n = scenario.samples
    cpp = _core.ClosedLoop(scenario.to_params()).run(n)
    perturbed = run_reference(scenario.replace(b=scenario.b * (1 + 1e-6)), n)
    worst = max(
        float(np.max(np.abs(np.asarray(cpp[k]) - np.asarray(perturbed[k]))) / np.max(np.abs(cpp[k])))
        for k in KEYS
        if k not in INTEGER_KEYS and np.max(np.abs(cpp[k])) > 0  # not the signals that are 0 throughout
    )
    assert worst > 100 * RTOL


def test_reference_eso_coefficients_are_the_matrix_exponential():
    """The reference's own ESO discretisation (closed forms) against scipy: Phi = expm(A dt) and
    the FOH/ZOH input columns from the augmented-matrix exponential (Van Loan)."""
    from scipy.linalg import expm

    from reference_closed_loop import eso_coefficients

    a, b, p, dt = -123.0, 0.69, 1000.0, 1e-5
    phi, vp, vc, vu = eso_coefficients(a, b, p, dt)
    A = np.array([[-2 * p, -1 / b], [b * p * p, 0.0]])
    Bv = np.array([a / b + 2 * p, -b * p * p])
    Bu = np.array([1 / b, 0.0])
    # Augmented system [z; x2; x2'; u] with x2 linear over the sample and u held.
    big = np.zeros((5, 5))
    big[:2, :2] = A
    big[:2, 2] = Bv
    big[:2, 4] = Bu
    big[2, 3] = 1.0
    e = expm(big * dt)
    # z(dt) = Phi z0 + G_x2 x2(0) + G_slope x2'(0) + G_u u; with x2' = (x2_n - x2_{n-1}) / dt:
    g_x2, g_slope, g_u = e[:2, 2], e[:2, 3], e[:2, 4]
    np.testing.assert_allclose(phi, e[:2, :2], rtol=1e-12)
    np.testing.assert_allclose(vp, g_x2 - g_slope / dt, rtol=1e-9)
    np.testing.assert_allclose(vc, g_slope / dt, rtol=1e-9)
    np.testing.assert_allclose(vu, g_u, rtol=1e-9, atol=1e-20)
