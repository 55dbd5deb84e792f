"""``identify --position-force`` (issue 22) on logs simulated independently of the project's
simulator: a rigid rotary axis integrated by scipy's ``solve_ivp``,

    b q'' = a q' + u - Fc tanh(q'/eps) - F_p(q),   F_p(q) = sum_terms sum_n A_n sin(n 2 pi q / P + phi_n)

(b = 0.05 kg m^2, a = -0.02 N m s/rad, Fc = 0.05 N m; gravity A = 0.8 N m at period 2 pi and three
cogging harmonics at period 2 pi / 8), under a continuous PD loop on a reference that turns the
axis through several gravity periods. The logged voltage is the mean of the applied torque over
each sample interval (an extra state integrates it), so the log's held voltage is what the plant
received to second order. Written to MCAP with ``servo_cli.log.LogWriter`` (a minimal /drive log).

Checked: every map coefficient (A_n cos phi_n, A_n sin phi_n) within 5 % of the harmonic's
amplitude, b, a and Coulomb right, the intervals covering the truth, the covered-period warning,
bad input through the CLI (one line, exit 1, nothing written), --combine, auto finding the
period, the JSON shape and the model file, the delta method against finite differences.
"""
from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from servo_cli.cli.app import main
from servo_cli.common.model_file import read_model
from servo_cli.identify.identify import IdentifyOptions, identify
from servo_cli.identify.models import amplitude_phase
from servo_cli.log import LogWriter, topics

B, A, FC = 0.05, -0.02, 0.05
EPS = 1e-4  # rad/s: the smoothing of sign(v)
GRAVITY = (2 * math.pi, ((1, 0.8, 0.3),))  # period, (n, amplitude, phase)
COGGING = (2 * math.pi / 8, ((1, 0.06, 0.7), (2, 0.04, -1.2), (3, 0.03, 2.4)))
DT = 1e-3


def position_force(q, terms):
    out = np.zeros_like(np.asarray(q, dtype=float))
    for period, harmonics in terms:
        for n, amp, phase in harmonics:
            out = out + amp * np.sin(n * 2 * math.pi * q / period + phase)
    return out


def simulate(terms, duration=20.0, amplitude=8.0, freq=0.15, seed=0, q0=0.0):
    """(t, q, u) sampled at DT: PD loop (kp 20, kd 1) on amplitude sin(2 pi freq t) plus two
    small fast sines; u logged as its mean over each interval [t_n, t_{n+1})."""
    rng = np.random.default_rng(seed)
    f2, f3 = 2.3 + 0.2 * rng.random(), 3.7 + 0.3 * rng.random()
    p2, p3 = rng.uniform(0, 2 * math.pi, 2)

    def ref(t):
        r = q0 + amplitude * np.sin(2 * math.pi * freq * t) + 0.2 * np.sin(2 * math.pi * f2 * t + p2) \
            + 0.05 * np.sin(2 * math.pi * f3 * t + p3)
        dr = amplitude * 2 * math.pi * freq * np.cos(2 * math.pi * freq * t) \
            + 0.2 * 2 * math.pi * f2 * np.cos(2 * math.pi * f2 * t + p2) \
            + 0.05 * 2 * math.pi * f3 * np.cos(2 * math.pi * f3 * t + p3)
        return r, dr

    def control(t, q, v):
        r, dr = ref(t)
        return 20.0 * (r - q) + 1.0 * (dr - v)

    def rhs(t, y):
        q, v, _ = y
        u = control(t, q, v)
        acc = (A * v + u - FC * np.tanh(v / EPS) - position_force(q, terms)) / B
        return [v, acc, u]

    n = int(round(duration / DT)) + 1
    t = np.arange(n) * DT
    sol = solve_ivp(rhs, (0.0, t[-1] + DT), [q0, 0.0, 0.0], t_eval=np.r_[t, t[-1] + DT], rtol=1e-9, atol=1e-11,
                    max_step=DT)
    assert sol.success
    q, U = sol.y[0], sol.y[2]
    u = np.diff(U) / DT  # the mean over [t_n, t_{n+1}): applied from t_n on (the log's convention)
    return t, q[:-1], u


def write_log(path, t, x, u):
    times = 1_000_000_000 + np.rint(t * 1e9).astype(np.int64)
    with LogWriter(str(path)) as log:
        drive = log.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
        log.add_metadata(topics.METADATA_NAME, {"position_topic": f"{topics.DRIVE_TOPIC}:position",
                                                "voltage_topic": f"{topics.DRIVE_TOPIC}:voltage",
                                                "sample_time": str(DT)})
        log.write(times, {drive: {"encoder_counts": np.zeros(len(t), np.int64), "position": x, "voltage": u}})


def invoke(*args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


OPTS = dict(min_speed=0.02)


@pytest.fixture(scope="module")
def rotary(tmp_path_factory):
    """A rotary axis with gravity and cogging, 20 s turning through 2.5 gravity periods."""
    d = tmp_path_factory.mktemp("pf")
    path = d / "rotary.mcap"
    write_log(path, *simulate((GRAVITY, COGGING)))
    return path


@pytest.fixture(scope="module")
def rotary_fit(rotary):
    return identify(rotary, IdentifyOptions(**OPTS, position_force=("6.283185307179586:1", "0.7853981633974483:3")))


def _check_term(term, truth, tol=0.05, period_rel=1e-6):
    period, harmonics = truth
    assert term.period == pytest.approx(period, rel=period_rel)
    got = {h.n: h for h in term.harmonics}
    for n, amp, phase in harmonics:
        h = got[n]
        c, s = h.amplitude * math.cos(h.phase), h.amplitude * math.sin(h.phase)
        err = math.hypot(c - amp * math.cos(phase), s - amp * math.sin(phase))
        assert err <= tol * amp, (n, h.amplitude, h.phase, amp, phase)
        assert abs(h.amplitude / amp - 1) <= tol
        lo, hi = h.extra["amplitude_interval95"]
        assert lo <= amp <= hi, (n, lo, hi, amp)
        plo, phi = h.extra["phase_interval95"]
        assert plo <= phase <= phi, (n, plo, phi, phase)


def test_gravity_and_cogging_recovered(rotary_fit):
    r = rotary_fit
    p = r.parameters
    assert p["b"] == pytest.approx(B, rel=0.03)
    assert p["a"] == pytest.approx(A, rel=0.1)
    assert p["friction_coulomb"] == pytest.approx(FC, rel=0.05)
    assert abs(p["offset"]) < 0.01
    for name, truth in (("b", B), ("a", A), ("friction_coulomb", FC)):
        lo, hi = r.interval95[name]
        assert lo <= truth <= hi, (name, lo, hi)
    assert len(r.position_force) == 2
    _check_term(r.position_force[0], GRAVITY)
    _check_term(r.position_force[1], COGGING)
    assert r.position_force[0].extra["covered_periods"] > 2
    assert not any("less than one period" in w for w in r.warnings)
    assert r.relative_force_error < 0.02


def test_without_the_position_force_the_fit_is_poor_and_says_so(rotary):
    r = identify(rotary, IdentifyOptions(**OPTS))
    assert r.relative_force_error > 0.2
    assert [d["cause"] for d in r.diagnosis] == ["position"]
    assert any("--position-force" in w for w in r.warnings)


def test_json_shape_and_model_file(rotary, tmp_path):
    model = tmp_path / "m.toml"
    code, out, err = invoke("identify", rotary, "--min-speed", 0.02, "--position-force", "6.283185307179586:1",
                            "--position-force", "0.7853981633974483:3", "--json", "-o", model)
    assert code == 0, err
    d = json.loads(out)
    pf = d["position_force"]
    assert [len(t["harmonics"]) for t in pf] == [1, 3]
    for t in pf:
        assert set(t) >= {"period", "covered_periods", "harmonics"}
        for n, h in enumerate(t["harmonics"], 1):
            assert h["n"] == n
            assert set(h) >= {"amplitude", "phase", "amplitude_interval95", "amplitude_stderr", "phase_stderr"}
            lo, hi = h["amplitude_interval95"]
            assert lo <= h["amplitude"] <= hi
    assert "position_force_2_3_amplitude" in d["parameters"]
    terms = read_model(model)["position_force"]
    assert len(terms) == 2 and terms[1].harmonics[2].n == 3
    assert terms[0].harmonics[0].amplitude == pytest.approx(pf[0]["harmonics"][0]["amplitude"])
    assert terms[0].harmonics[0].extra["amplitude_interval95"] == pytest.approx(
        pf[0]["harmonics"][0]["amplitude_interval95"])
    # the printed table
    code, out, err = invoke("identify", rotary, "--min-speed", 0.02, "--position-force", "6.283185307179586:1")
    assert code == 0, err
    assert "position force 1:" in out and "95 % interval of A_n" in out


@pytest.mark.parametrize("spec, message", [
    ("0:1", "PERIOD must be finite and > 0"),
    ("-1:1", "PERIOD must be finite and > 0"),
    ("nan", "PERIOD must be finite and > 0"),
    ("inf:2", "PERIOD must be finite and > 0"),
    ("abc", "PERIOD must be a number or auto"),
    ("0.02:40", "40 harmonics need at least 80 samples per period; the log has"),
])
def test_bad_input_one_line_nothing_written(rotary, tmp_path, spec, message):
    model = tmp_path / "m.toml"
    code, out, err = invoke("identify", rotary, "--min-speed", 0.02, "--position-force", spec, "-o", model)
    assert code == 1, (code, out, err)
    assert message in err
    assert len(err.strip().splitlines()) == 1
    assert not model.exists()


def test_covered_period_warning_on_a_short_swing(tmp_path):
    """Gravity only, a swing of +-1 rad about the bottom: 0.3 of the period covered."""
    path = tmp_path / "swing.mcap"
    write_log(path, *simulate((GRAVITY,), duration=12.0, amplitude=1.0, freq=0.4))
    r = identify(path, IdentifyOptions(**OPTS, position_force=("6.283185307179586",)))
    term = r.position_force[0]
    assert term.extra["covered_periods"] < 1
    assert any("less than one period" in w for w in r.warnings)
    # gravity still fitted over the swing (its curvature separates it from the offset)
    _check_term(term, GRAVITY)


def test_combine_two_runs(tmp_path):
    paths = []
    for seed in (1, 2):
        path = tmp_path / f"run{seed}.mcap"
        write_log(path, *simulate((GRAVITY, COGGING), duration=6.0, seed=seed))
        paths.append(path)
    r = identify(paths[0], IdentifyOptions(**OPTS, position_force=("6.283185307179586:1", "0.7853981633974483:3")),
                 combine=(paths[1],))
    assert len(r.runs) == 2
    _check_term(r.position_force[0], GRAVITY)
    _check_term(r.position_force[1], COGGING)


def test_auto_finds_the_cogging_period(tmp_path):
    """Cogging alone (period 2 pi / 8, 3 harmonics): auto:3 finds the period."""
    path = tmp_path / "cog.mcap"
    write_log(path, *simulate((COGGING,), duration=8.0, amplitude=3.0, freq=0.2))
    r = identify(path, IdentifyOptions(**OPTS, position_force=("auto:3",)))
    term = r.position_force[0]
    assert term.extra.get("auto") is True
    assert term.period == pytest.approx(COGGING[0], rel=1e-3)
    assert 0 < term.extra["period_stderr"] < 1e-3 * term.period  # the head's block-robust standard error
    got = {h.n: h.amplitude for h in term.harmonics}
    for n, amp, _ in COGGING[1]:
        assert got[n] == pytest.approx(amp, rel=0.05)


def test_delta_method_against_finite_differences():
    """The standard errors of (A, phi) = g(c, s) are sqrt(J C J^T) with J the Jacobian of g:
    checked against a central-difference Jacobian of hypot/atan2."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        cs = rng.normal(size=2)
        L = rng.normal(size=(2, 2)) * 0.1
        cov = L @ L.T
        amp, phase, sa, sp = amplitude_phase(cs, cov)
        h = 1e-7
        J = np.empty((2, 2))
        for j in range(2):
            e = np.zeros(2)
            e[j] = h
            plus, minus = cs + e, cs - e
            J[0, j] = (math.hypot(*plus) - math.hypot(*minus)) / (2 * h)
            J[1, j] = (math.atan2(plus[1], plus[0]) - math.atan2(minus[1], minus[0])) / (2 * h)
        ref = np.sqrt(np.diag(J @ cov @ J.T))
        assert amp == pytest.approx(math.hypot(*cs))
        assert math.sin(phase) * amp == pytest.approx(cs[1]) and math.cos(phase) * amp == pytest.approx(cs[0])
        assert sa == pytest.approx(ref[0], rel=1e-6)
        assert sp == pytest.approx(ref[1], rel=1e-6)


def test_nonlinear_passes_take_position_force(rotary):
    """--friction stribeck (the streaming nonlinear passes) with the position-force columns."""
    r = identify(rotary, IdentifyOptions(**OPTS, friction="stribeck",
                                         position_force=("6.283185307179586:1", "0.7853981633974483:3")))
    assert r.parameters["b"] == pytest.approx(B, rel=0.03)
    assert r.parameters["friction_coulomb"] == pytest.approx(FC, rel=0.05)
    _check_term(r.position_force[0], GRAVITY)
    _check_term(r.position_force[1], COGGING)


def test_a_harmonic_beyond_the_filter_warns(rotary):
    """Period 0.05 rad at the median speed (~5 rad/s) and k = 10 ms: w v k ~ 6 > 3."""
    r = identify(rotary, IdentifyOptions(**OPTS, position_force=("0.05",)))
    assert any("beyond the filter's reach" in w for w in r.warnings)


def test_columns_are_the_closed_form_interval_means():
    """The model's position-force columns (C++) against numpy's closed form of the means of
    sin(n w x), cos(n w x) over each interval, x linear."""
    from servo_cli.identify.filters import model_interval_means
    from servo_cli.identify.models import FrictionModel

    rng = np.random.default_rng(5)
    x = np.cumsum(rng.normal(0, 0.03, 2001))
    v = rng.normal(0, 1, 2001)
    model = FrictionModel("stribeck", 0.2, 40.0, position_force=((2 * math.pi, 1), (0.4, 3)))
    g = model_interval_means(model, v, x)
    assert g.shape == (2000, 3 + 2 + 8)
    x0, x1 = x[:-1], x[1:]
    col = 5
    for omega, harmonics in ((1.0, 1), (2 * math.pi / 0.4, 3)):
        for n in range(1, harmonics + 1):
            a = n * omega
            np.testing.assert_allclose(g[:, col], (np.cos(a * x0) - np.cos(a * x1)) / (a * (x1 - x0)), atol=1e-10)
            np.testing.assert_allclose(g[:, col + 1], (np.sin(a * x1) - np.sin(a * x0)) / (a * (x1 - x0)), atol=1e-10)
            col += 2


def test_auto_grid_reaches_one_period_over_the_travel():
    """The auto grid: from 2 pi / travel (one period over the travel; the ripple grid starts at
    two), steps of 2 pi / (4 H travel) (as many whole ones as fit, spread evenly), up to the
    ripple grid's upper bound over H."""
    from servo_cli.identify.position_force import period_grid
    from servo_cli.identify.ripple import omega_grid_from

    travel, v50, v99, dt, k = 3.0, 2.0, 5.0, 1e-3, 1e-2
    for h in (1, 3):
        g = period_grid(travel, v50, v99, dt, k, h)
        assert g[0] == pytest.approx(2 * math.pi / travel)
        hi = min(math.pi / (v99 * dt), 3.0 / (k * v50)) / h
        assert g[-1] == pytest.approx(hi)
        assert np.diff(g) == pytest.approx(np.full(len(g) - 1, (hi - g[0]) / (len(g) - 1)))
        step, spacing = 2 * math.pi / (4 * h * travel), (hi - g[0]) / (len(g) - 1)
        assert step * (1 - 1e-12) <= spacing < step * (1 + 1 / (len(g) - 2))  # the whole steps that fit
    assert omega_grid_from(travel, v50, v99, dt, k)[0] == pytest.approx(4 * math.pi / travel)


def test_auto_finds_gravity_over_one_and_a_half_periods(tmp_path):
    """Gravity alone on a turn of +-4.7 rad (1.5 periods): below the ripple grid's two periods,
    within the auto grid."""
    path = tmp_path / "grav.mcap"
    write_log(path, *simulate((GRAVITY,), duration=8.0, amplitude=4.7, freq=0.2))
    r = identify(path, IdentifyOptions(**OPTS, position_force=("auto",)))
    term = r.position_force[0]
    assert 1 < term.extra["covered_periods"] < 2
    assert term.period == pytest.approx(2 * math.pi, rel=1e-3)
    _check_term(term, GRAVITY, period_rel=1e-3)


# ------------------------------------------------------------------ bounds, grid, period_stderr
# (issue 22's mutants, docs/testing.md: each bound on both sides, each coefficient by 1 %)

def test_check_terms_bounds_on_both_sides():
    """check_terms with exact binary numbers: the harmonic bound P / (v_50 dt) >= 2 H (exactly 2 H
    samples per period pass, fewer fail), the filter reach n w v_50 k > 3 (1 % either side), every
    harmonic up to the highest checked, and less than one period covered (exactly one does not
    warn, 0.995 does)."""
    from servo_cli.common.errors import ServoCliError
    from servo_cli.common.position_force import parse_spec
    from servo_cli.identify.position_force import check_terms

    spec = parse_spec("1:2")
    assert check_terms([spec], ((1.0, 2),), 4.0, 1.0, 0.25, 1e-9) == []  # 4 samples per period = 2 H
    with pytest.raises(ServoCliError, match="2 harmonics need at least 4 samples per period; the log has 3.9"):
        check_terms([spec], ((1.0, 2),), 4.0, 1.0, 0.25 * 1.025, 1e-9)
    # filter reach at one harmonic: w v_50 k = 3 (1 +- 0.5 %)
    w = 2 * math.pi
    for factor, warns in ((1.005, True), (0.995, False)):
        out = check_terms([parse_spec("1")], ((1.0, 1),), 4.0, 1.0, 1e-6, factor * 3.0 / w)
        assert any("beyond the filter's reach" in x for x in out) == warns, (factor, out)
    # three harmonics, only the third beyond (3 w v k = 3.03)
    out = check_terms([parse_spec("1:3")], ((1.0, 3),), 4.0, 1.0, 1e-6, 1.01 / w)
    assert any("harmonic 3 beyond the filter's reach" in x for x in out), out
    # covered periods: travel / P
    assert check_terms([parse_spec("1")], ((1.0, 1),), 1.0, 1.0, 1e-6, 1e-9) == []
    out = check_terms([parse_spec("1")], ((1.0, 1),), 0.995, 1.0, 1e-6, 1e-9)
    assert len(out) == 1 and "less than one period" in out[0]


def test_auto_grid_upper_bound_at_the_spatial_nyquist_frequency():
    """When the motion's spatial Nyquist frequency pi / (v_99 dt) is the lower bound (fast motion,
    small k), the grid ends at it over H."""
    from servo_cli.identify.position_force import period_grid

    travel, v50, v99, dt, k = 3.0, 2.0, 50.0, 1e-3, 1e-4
    assert math.pi / (v99 * dt) < 3.0 / (k * v50)
    for h in (1, 2):
        g = period_grid(travel, v50, v99, dt, k, h)
        assert g[-1] == pytest.approx(math.pi / (v99 * dt) / h, rel=1e-12)
    assert len(period_grid(0.0, v50, v99, dt, k, 1)) == 0


def test_parse_spec_harmonics_and_period_bounds():
    from servo_cli.common.errors import ServoCliError
    from servo_cli.common.position_force import MAX_HARMONICS, parse_spec

    assert MAX_HARMONICS == 64
    assert parse_spec("0.5:64").harmonics == 64 and parse_spec("auto:1").auto
    assert parse_spec("2.5") == parse_spec("2.5:1")
    for bad in ("0.5:65", "0.5:0", "0:1", "-0.0"):
        with pytest.raises(ServoCliError):
            parse_spec(bad)
    assert parse_spec("1e-300").period == 1e-300


def test_term_evaluate_is_the_fourier_series():
    """PositionForceTerm.evaluate and evaluate(terms) against the series written out."""
    from servo_cli.common.position_force import Harmonic, PositionForceTerm, evaluate

    x = np.linspace(-7.0, 9.0, 101)
    t1 = PositionForceTerm(2.0, (Harmonic(1, 0.7, 0.4), Harmonic(3, -0.2, -2.0)))
    t2 = PositionForceTerm(0.3, (Harmonic(2, 0.05, 1.1),))
    want1 = 0.7 * np.sin(math.pi * x + 0.4) - 0.2 * np.sin(3 * math.pi * x - 2.0)
    want2 = 0.05 * np.sin(2 * 2 * math.pi * x / 0.3 + 1.1)
    np.testing.assert_allclose(t1.evaluate(x), want1, rtol=0, atol=1e-13)
    np.testing.assert_allclose(evaluate((t1, t2), x), want1 + want2, rtol=0, atol=1e-13)


def test_python_regressors_position_columns_are_sin_then_cos():
    """FrictionModel.regressors' position columns: per term and harmonic sin(n w x), cos(n w x),
    after the friction columns, and their names (``_cos`` carries sin(n w x)'s coefficient
    A cos phi)."""
    from servo_cli.identify.models import FrictionModel

    x = np.linspace(-3.0, 4.0, 57)
    v = np.linspace(-1.0, 1.2, 57)
    model = FrictionModel("coulomb", position_force=((2.0, 2), (0.5, 1)))
    g = model.regressors(v, x)
    want = [np.sign(v), np.ones_like(v)]
    for omega, h in ((math.pi, 2), (4 * math.pi, 1)):
        for n in range(1, h + 1):
            want += [np.sin(n * omega * x), np.cos(n * omega * x)]
    np.testing.assert_allclose(g, np.column_stack(want), rtol=0, atol=1e-13)
    assert model.position_force_names() == ["position_force_1_1_cos", "position_force_1_1_sin",
                                            "position_force_1_2_cos", "position_force_1_2_sin",
                                            "position_force_2_1_cos", "position_force_2_1_sin"]


def test_period_stderr_is_the_block_sandwich_in_the_period():
    """period_stderr against the block-robust sandwich written out here in the period P itself
    (not the frequency): rows y = X0 beta + R(P) c + e with e correlated within blocks, the
    Jacobian d(R(P) c)/dP by a central difference in P, scores summed per block, G/(G-1)."""
    from types import SimpleNamespace

    from servo_cli.identify.filters import filter_columns
    from servo_cli.identify.models import FrictionModel
    from servo_cli.identify.position_force import period_stderr

    rng = np.random.default_rng(11)
    n, dt, k, block, period, harmonics = 6000, 1e-3, 1e-2, 0.5, 0.7, 2
    time = np.arange(n) * dt
    x = 2.0 * np.sin(2 * math.pi * 0.4 * time) + 0.1 * np.sin(2 * math.pi * 3.1 * time)
    v = np.gradient(x, dt)
    starts = np.array([0])

    def cols(p):
        return filter_columns(FrictionModel("coulomb", position_force=((p, harmonics),)), v, x, starts, k, dt,
                              time)[:, 2:]

    X0 = np.column_stack([np.ones(n), np.tanh(v / 0.05), rng.normal(size=n)])
    c_true = np.array([0.4, -0.3, 0.1, 0.05])
    block_noise = np.repeat(rng.normal(size=n // 500), 500) * 0.02
    y = X0 @ np.array([0.2, 0.5, -0.1]) + cols(period) @ c_true + block_noise + rng.normal(size=n) * 0.05
    used = np.ones(n, bool)
    used[:50] = False
    sig = SimpleNamespace(used=used, uf=y, velocity=v, position=x, starts=starts, time=time)
    got = period_stderr(FrictionModel("coulomb"), sig, k, dt, block, lambda *a: (None, X0), period, harmonics)

    R = cols(period)[used]
    X = np.hstack([X0[used], R])
    theta = np.linalg.lstsq(X, y[used], rcond=None)[0]
    c = theta[X0.shape[1]:]
    h = 1e-6 * period
    J = (cols(period + h)[used] - cols(period - h)[used]) @ c / (2 * h)
    Z = np.hstack([X, J[:, None]])
    e = y[used] - X @ theta
    ids = np.floor(time[used] / block).astype(int)
    G = len(np.unique(ids))
    scores = np.array([(Z[ids == b] * e[ids == b, None]).sum(axis=0) for b in np.unique(ids)])
    Ainv = np.linalg.inv(Z.T @ Z)
    cov = G / (G - 1) * Ainv @ scores.T @ scores @ Ainv
    want = math.sqrt(cov[-1, -1])
    assert G == 12 and want > 0
    assert got == pytest.approx(want, rel=1e-4)
