"""Scenarios (``servo_cli.Scenario``): docs/paper.md defaults, construction from mappings,
validation naming the parameter, and the paper-fig1 simulation against the paper's theory."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import signal

from servo_cli import SCENARIOS, Scenario, scenario_by_name, simulate
from servo_cli.sim.scenario import parameter_names

# docs/paper.md: model, friction (26), ripple (25), load, and "values the paper does not give".
NOTES_DEFAULTS = {
    "a": -123.0, "b": 0.69,
    "friction_static": 20.0, "friction_coulomb": 10.0, "stribeck_velocity": 0.1, "friction_viscous": 10.0,
    "ripple_amplitude": 5.0, "ripple_omega": 314.0, "ripple_phase": 0.05 * math.pi,
    "load_amplitude": 50.0, "load_frequency": 1.0, "load_phase": 0.0,  # 50 sin(2 pi t)
    "reference_amplitude": 0.1, "reference_frequency": 1.0,  # 0.1 sin(2 pi t) m
    "k": 1e-3, "k1": 2.0, "k2": 500.0, "p": 1000.0, "L": 1000.0, "sigma": 100.0, "smo_k": 1e-3,
    "dt": 1e-5, "duration": 2.0, "substeps": 1, "initial_position": 0.0, "initial_velocity": 0.0,
    # design.md, paper-fig1: ideal measurement, no saturation, UIO compensating.
    "measurement": "ideal", "voltage_limit": math.inf, "estimator": "uio",
}


@pytest.mark.parametrize("scenario", [Scenario(), Scenario(name="paper-fig1"), scenario_by_name("paper-fig1")])
def test_defaults_are_the_notes_values(scenario):
    for name, value in NOTES_DEFAULTS.items():
        got = getattr(scenario, name)
        if isinstance(value, float):
            assert math.isclose(got, value, rel_tol=1e-15, abs_tol=0.0), name
        else:
            assert got == value, name
    assert scenario.samples == 200000
    assert math.isclose(scenario.L, 1 / scenario.k)  # docs/paper.md: L = 1/k, equal bandwidth
    assert scenario.sigma > 82.0  # docs/paper.md: sigma must exceed sup |F| (about 82 here)


def test_named_scenarios():
    assert set(SCENARIOS) == {"paper-fig1", "drive-10khz"}
    drive = scenario_by_name("drive-10khz")
    assert (drive.dt, drive.substeps, drive.measurement, drive.encoder_resolution) == (1e-4, 10, "encoder", 1e-7)
    assert math.isfinite(drive.voltage_limit) and drive.voltage_limit > 0
    with pytest.raises(ValueError, match="paper-fig1"):  # lists the known names
        scenario_by_name("paper-fig2")


def test_replace_returns_a_changed_copy():
    base = Scenario(name="paper-fig1")
    changed = base.replace(k=2e-3, estimator="eso")
    assert (changed.k, changed.estimator) == (2e-3, "eso")
    assert (base.k, base.estimator) == (1e-3, "uio")
    assert changed.name == "paper-fig1"
    with pytest.raises(dataclasses.FrozenInstanceError):
        base.k = 5.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="kk"):
        base.replace(kk=1.0)


def test_from_mapping_converts_and_overrides_a_base():
    base = scenario_by_name("drive-10khz")
    s = Scenario.from_mapping({"voltage-limit": 24, "k": "2e-3", "substeps": 4.0, "estimator": "ndo"}, base=base)
    assert s.voltage_limit == 24.0 and isinstance(s.voltage_limit, float)
    assert s.k == 2e-3 and s.substeps == 4 and isinstance(s.substeps, int) and s.estimator == "ndo"
    assert s.dt == base.dt and s.measurement == "encoder"  # the rest from the base
    assert Scenario.from_mapping({}) == Scenario()


@pytest.mark.parametrize(
    "mapping,name",
    [({"kk": 1.0}, "kk"), ({"voltage_limt": 1.0}, "voltage_limt"), ({"k": "abc"}, "k"), ({"k": None}, "k"),
     ({"k": [1.0]}, "k"), ({"substeps": 1.5}, "substeps"), ({"substeps": "two"}, "substeps"), ({"dt": {}}, "dt")],
)
def test_from_mapping_rejects_unknown_names_and_bad_types(mapping, name):
    with pytest.raises(ValueError, match=f"'{name}'"):
        Scenario.from_mapping(mapping)


@pytest.mark.parametrize("mapping", [{"k": True}, {"substeps": True}])
def test_from_mapping_rejects_booleans_for_numbers(mapping):
    with pytest.raises(ValueError):
        Scenario.from_mapping(mapping)


@pytest.mark.parametrize(
    "changes,names",
    [
        (dict(k=0.0), {"k"}), (dict(k=-1e-3), {"k"}), (dict(b=0.0), {"b"}), (dict(a=math.nan), {"a"}),
        (dict(dt=0.0), {"dt"}), (dict(dt=-1e-5), {"dt"}), (dict(dt=math.nan), {"dt"}), (dict(dt=2e-3), {"dt", "k"}),
        (dict(duration=0.0), {"duration"}), (dict(duration=math.inf), {"duration"}), (dict(duration=1e-6), {"duration"}),
        (dict(sigma=-1.0), {"sigma"}), (dict(sigma=0.0), {"sigma"}), (dict(smo_k=0.0), {"smo_k"}),
        (dict(p=0.0), {"p"}), (dict(p=2e5), {"p", "dt"}), (dict(L=-1.0), {"L"}), (dict(L=2e5), {"L", "dt"}),
        (dict(k1=0.0), {"k1"}), (dict(k2=-1.0), {"k2"}), (dict(substeps=0), {"substeps"}),
        (dict(voltage_limit=0.0), {"voltage_limit"}), (dict(voltage_limit=-24.0), {"voltage_limit"}),
        (dict(encoder_resolution=-1e-7), {"encoder_resolution"}), (dict(measurement="camera"), {"measurement"}),
        (dict(estimator="kalman"), {"estimator"}), (dict(stribeck_velocity=0.0), {"stribeck_velocity"}),
        (dict(friction_static=-1.0), {"friction_static"}), (dict(ripple_amplitude=math.nan), {"ripple_amplitude"}),
        (dict(load_frequency=-1.0), {"load_frequency"}), (dict(reference_frequency=-1.0), {"reference_frequency"}),
    ],
    ids=lambda v: str(v) if isinstance(v, dict) else "",
)
def test_to_params_names_the_invalid_parameter(changes, names):
    s = Scenario(name="paper-fig1").replace(**changes)
    with pytest.raises(ValueError) as info:
        s.to_params()
    message = str(info.value)
    assert any(f"'{n}'" in message for n in names), message
    with pytest.raises(ValueError):
        s.validate()


@pytest.mark.parametrize("changes,name", [(dict(initial_position=math.nan), "initial_position"), (dict(initial_velocity=math.inf), "initial_velocity")])
def test_to_params_names_the_initial_state_parameter(changes, name):
    with pytest.raises(ValueError, match=f"'{name}'"):
        Scenario().replace(**changes).to_params()


def test_to_params_rejects_a_fractional_substeps_with_value_error():
    with pytest.raises(ValueError, match="'substeps'"):
        Scenario(substeps=2.5).to_params()  # type: ignore[arg-type]


def test_to_params_round_trips_every_parameter():
    s = Scenario(name="x").replace(k=2e-3, L=400.0, measurement="encoder", encoder_resolution=1e-6, estimator="smo",
                                   voltage_limit=30.0, substeps=3, initial_position=0.01)
    params = s.to_params()
    for name in parameter_names():
        if name not in ("duration", "units", "position_force_feedforward"):  # no C++ number of their own
            assert getattr(params, name) == getattr(s, name), name
    assert params.position_force == [] and params.position_feedforward == []


# ----------------------------------------------------------------------------------------------
# The paper-fig1 simulation (2 s at 100 kHz, ~0.1 s of C++), metrics over t >= 0.1 s.
@pytest.fixture(scope="module")
def fig1():
    return simulate(Scenario(name="paper-fig1"))


@pytest.fixture(scope="module")
def fig1_none():
    return simulate(Scenario(name="paper-fig1", estimator="none"))


def _reversal_free(r, half: float = 0.01) -> np.ndarray:
    """t >= 0.1 s and at least `half` from every velocity reversal: at a reversal the friction
    jumps by 2 f_s and the plant's velocity chatters about 0 for ~1 ms, so there the samples of
    F do not represent the force the plant integrates."""
    t, v = r.time, r.velocity
    flips = t[1:][np.sign(v[1:]) != np.sign(v[:-1])]
    mask = t >= 0.1
    for tf in flips:
        mask &= np.abs(t - tf) > half
    return mask


def test_fig1_estimates_are_the_theoretical_filters_of_F(fig1):
    """Theorem 1's proof: UIO F_hat = F/(ks+1); erratum 3: ESO F_hat = p^2/(s+p)^2 F. Filtered
    offline from the logged true F (UIO: the exact filter of F linear between samples; ESO:
    bilinear, p dt = 0.01), the errors agree with the logged ones away from velocity reversals:
    rms and max within 1e-4 (measured ~1e-5: what remains is F's curvature between samples,
    which the offline filters see as a chord, and the bilinear map's warping); a 10 % different
    k is 10 % off."""
    s, F = fig1.scenario, fig1.force
    w = _reversal_free(fig1)
    assert np.count_nonzero(w) > 0.8 * np.count_nonzero(fig1.time >= 0.1)

    def lowpass(k):
        r = s.dt / k
        pole, c = math.exp(-r), -math.expm1(-r) / r
        return signal.lfilter([1 - c, c - pole], [1, -pole], F)

    num, den, _ = signal.cont2discrete(([s.p**2], [1, 2 * s.p, s.p**2]), s.dt, method="bilinear")
    eso = signal.lfilter(np.ravel(num), den, F)
    rms = lambda x: float(np.sqrt(np.mean(x[w] ** 2)))  # noqa: E731
    peak = lambda x: float(np.max(np.abs(x[w])))  # noqa: E731
    # Pointwise, what is left of a reversal 10 ms later: the friction jump 2 f_s through each
    # estimator's error response, e^{-t/k} (UIO) and (1 + pt) e^{-pt} (ESO), at t = 10 ms.
    jump, half = 2 * s.friction_static, 0.01
    residual = {"uio": jump * math.exp(-half / s.k), "eso": jump * (1 + s.p * half) * math.exp(-s.p * half)}
    for name, predicted in (("uio", lowpass(s.k)), ("eso", eso)):
        logged = fig1.signals[name]
        assert rms(F - logged) == pytest.approx(rms(F - predicted), rel=1e-4)
        assert peak(F - logged) == pytest.approx(peak(F - predicted), rel=1e-4)
        assert peak(logged - predicted) <= residual[name]
    assert abs(rms(F - lowpass(1.1 * s.k)) / rms(F - fig1.uio) - 1) > 0.05


def test_fig1_metrics_are_in_the_physical_range(fig1):
    m = fig1.metrics()
    uio, eso, ndo, smo = (m.estimators[n] for n in ("uio", "eso", "ndo", "smo"))
    # UIO: rms^2 ~ (smooth part, k F': 0.54 N, see the test above)^2 + 4 velocity reversals in
    # the 1.9 s window, each a 2 f_s = 40 N friction jump whose filtered error 40 e^{-t/k}
    # carries 40^2 k / 2 N^2 s -> sqrt(0.54^2 + 4 * 0.8 / 1.9) = 1.41 N.
    assert 1.0 < uio.rms < 2.0
    # ESO: the jump error is 40 (1 + pt) e^{-pt} (5/(4p) * 40^2 = 2 N^2 s each), the smooth
    # lag ~ 2 F'/p (1.07 N): sqrt(1.07^2 + 4 * 2 / 1.9) = 2.31 N.
    assert 1.5 < eso.rms < 3.0
    # Peaks: at most the 40 N jump (plus the small smooth lag).
    assert 20.0 < uio.max < 45.0
    # The paper's comparison (Fig. 1d): UIO = NDO, both better than ESO and SMO.
    assert ndo.rms == pytest.approx(uio.rms, rel=1e-9)
    assert uio.rms < eso.rms and uio.rms < smo.rms
    # Tracking: sub-millimetre rms, under 2 mm at worst.
    assert m.tracking_max < 2e-3 and m.tracking_rms < 0.5e-3
    assert m.samples == np.count_nonzero(fig1.time >= 0.1) == 190000


def _tracking_from_23(r) -> np.ndarray:
    """e from (23) and (20) (errata 1-2): b p' = -k1 p - e_F, e' = p - k2 e, from the logged
    e_F = F - F_hat (held over each sample) and the logged initial p, e."""
    s = r.scenario
    a = np.array([[-s.k1 / s.b, 0.0], [1.0, -s.k2]])
    b = np.array([[-1.0 / s.b], [0.0]])
    ad, bd, *_ = signal.cont2discrete((a, b, np.array([[0.0, 1.0]]), np.zeros((1, 1))), s.dt, method="zoh")
    _, y, _ = signal.dlsim(signal.dlti(ad, bd, [[0.0, 1.0]], [[0.0]], dt=s.dt), r.force - r.compensation,
                           x0=[r.sliding_variable[0], r.tracking_error[0]])
    return y[:, 0]


@pytest.mark.parametrize("which", ["fig1", "fig1_none"])
def test_tracking_error_follows_the_p_dynamics_23(which, request):
    """Substituting (22) into (21) gives (23): the tracking error is e_F filtered by
    1/((bs + k1)(s + k2)). Sampling (u held, F and F_hat varying within a sample, the friction's
    chatter at reversals) makes the offline prediction approximate: within 10 % of the peak."""
    r = request.getfixturevalue(which)
    predicted = _tracking_from_23(r)
    peak = np.max(np.abs(r.tracking_error))
    assert np.max(np.abs(predicted - r.tracking_error)) < 0.1 * peak


def test_without_compensation_tracking_is_far_worse(fig1, fig1_none):
    """Erratum 7: with k1 = 2 the p dynamics have their pole at k1/b ~ 2.9 rad/s, so without
    F_hat the tracking error is e ~ F / ((bs + k1)(s + k2)); for the 50 N, 1 Hz load alone that
    is 50 / (|k1 + i b 2 pi| k2) peak, 15 mm rms (friction adds some)."""
    s = fig1_none.scenario
    m, m_none = fig1.metrics(), fig1_none.metrics()
    load_only = s.load_amplitude / (abs(complex(s.k1, s.b * 2 * math.pi * s.load_frequency)) * s.k2) / math.sqrt(2)
    assert 0.7 * load_only < m_none.tracking_rms < 1.5 * load_only
    assert m_none.tracking_rms > 20 * m.tracking_rms
    assert np.all(fig1_none.compensation == 0.0)
    # The estimators still run (and estimate) while not compensating.
    assert m_none.estimators["uio"].rms < 5.0


def test_drive_10khz_tracks(fig1):
    r = simulate(scenario_by_name("drive-10khz"))
    m = r.metrics()
    assert m.tracking_max < 5e-3
    assert np.all(np.abs(r.voltage) <= r.scenario.voltage_limit)
    # A quantised position: the measured position sits on the encoder grid, within half a count.
    res = r.scenario.encoder_resolution
    assert np.all(r.measured_position == r.encoder_counts * res)
    assert np.max(np.abs(r.measured_position - r.position)) <= 0.5 * res * (1 + 1e-9)
    # Differenced velocity carries quantisation noise ~ res/dt = 1 mm/s; the UIO still recovers F
    # about as well as at 100 kHz with ideal measurements.
    assert m.estimators["uio"].rms < 2 * fig1.metrics().estimators["uio"].rms
