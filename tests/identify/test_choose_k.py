"""k from the log: the position's resolution and noise (servo_cli.log.position_noise) against
signals of known noise, the acceleration column's noise gain against scipy, and the choice on
quantised logs of an axis integrated in closed form (tests/identify/exact_axis.py), where
10 dt biases b and the chosen k does not."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import cont2discrete, lfilter

import exact_axis as ea
from servo_cli.replay import choose_k as ck
from servo_cli.identify.identify import IdentifyOptions, identify
from servo_cli.log import position_noise as pn

RNG = np.random.default_rng(11)


def test_lattice_found_and_not_invented():
    t = np.arange(5000) * 1e-3
    smooth = 0.01 * np.sin(2 * np.pi * 0.7 * t) + 0.3
    q = 1e-6
    assert pn.lattice_resolution(q * np.floor(smooth / q)) == pytest.approx(q, rel=1e-9)
    assert pn.lattice_resolution(smooth) == 0.0  # not quantised
    # a lattice shifted by an offset, and with one sample in 200 off it (still >= 99 %)
    x = q * np.floor(smooth / q) + 0.123456e-6
    x[::200] += 0.37 * q
    assert pn.lattice_resolution(x) == pytest.approx(q, rel=1e-9)
    x[::50] += 0.37 * q  # 2 % off: no lattice
    assert pn.lattice_resolution(x) == 0.0


@pytest.mark.parametrize("jitter", [0.0, 0.3])
def test_noise_of_white_noise_on_a_motion(jitter):
    """White noise of known sigma on a smooth motion, regular and jittered clock: the divided
    differences find sigma within 5 %."""
    n, dt, sigma = 40_000, 1e-3, 2e-6
    t = np.cumsum(dt * (1 + jitter * RNG.uniform(-1, 1, n)))
    x = 0.05 * np.sin(2 * np.pi * 0.5 * t) + sigma * RNG.standard_normal(n)
    m = pn.measure(t, x)
    assert m.resolution == 0.0 and m.resolution_source == "none"
    assert m.noise == pytest.approx(sigma, rel=0.05)


def test_quantised_position_has_at_least_the_quantisation_noise():
    t = np.arange(20_000) * 1e-4
    q = 1e-6
    x = q * np.floor((1e-4 * np.sin(2 * np.pi * 0.2 * t)) / q)  # slow: steps of one count, rarely
    m = pn.measure(t, x)
    assert m.resolution == pytest.approx(q) and m.noise >= q / math.sqrt(12) * (1 - 1e-12)
    stated = pn.measure(t, x, resolution=2e-6)
    assert stated.resolution == 2e-6 and stated.resolution_source == "metadata"


def test_stated_resolution_from_metadata():
    assert pn.stated_resolution({"encoder_resolution": "1e-07"}) == 1e-7
    assert pn.stated_resolution({"parameters": '{"measurement": "encoder", "encoder_resolution": 2e-7}'}) == 2e-7
    assert pn.stated_resolution({"parameters": '{"measurement": "ideal"}'}) == 0.0
    assert pn.stated_resolution({"encoder_resolution": "x"}) is None
    assert pn.stated_resolution({}) is None


@pytest.mark.parametrize("k_samples", [10, 40])
def test_noise_gain_is_the_filters_sum_of_squares(k_samples):
    """G(k) = sum h^2 of s^2 H on a unit impulse: scipy's FOH discretisation of
    s^2/(ks+1)^2 (the curvature correction changes it by ~(dt/k)^2, within 2 %); ~ 1/k^4."""
    dt = 1e-3
    k = k_samples * dt
    b, a, _ = cont2discrete(([1.0, 0.0, 0.0], [k * k, 2 * k, 1.0]), dt, method="foh")
    imp = np.zeros(int(40 * k / dt))
    imp[1] = 1.0
    ref = float(np.sum(lfilter(np.ravel(b), a, imp) ** 2))
    assert ck.noise_gain(k, dt) == pytest.approx(ref, rel=0.02)
    assert ck.noise_gain(k, dt) * k ** 4 == pytest.approx(1.0, rel=0.25)


WEAK = dict(dt=1e-4, duration=6.0, resolution=1e-6, amplitude=0.02, frequencies=(0.5, 1.3), dither=0.2, kp=300,
            kd=10)


@pytest.fixture(scope="module")
def weak_log(tmp_path_factory):
    """10 kHz, a 1 um encoder, a slow motion: the quantisation noise dominates the acceleration
    column at k = 10 dt."""
    path = tmp_path_factory.mktemp("k") / "weak.mcap"
    axis = ea.Axis()
    ea.write(path, ea.simulate(axis, seed=0, **WEAK))
    return axis, path


def test_chosen_k_removes_the_noise_bias(weak_log):
    """At 10 dt b is more than 5 % low (errors in variables); the chosen k's predicted bias is
    within the bound and b is within 2 %, the truth in the interval."""
    axis, path = weak_log
    at_10dt = identify(path, IdentifyOptions(k=1e-3))
    assert at_10dt.parameters["b"] < 0.95 * axis.b
    assert at_10dt.k_choice.source == "option" and at_10dt.k_choice.bias > ck.BIAS_BOUND
    assert any("biases b low" in w for w in at_10dt.warnings)
    r = identify(path, IdentifyOptions())
    c = r.k_choice
    assert c.source == "log" and r.k == c.k > 1e-3
    assert c.bias <= ck.BIAS_BOUND
    assert c.noise.resolution == pytest.approx(1e-6) and c.noise.resolution_source == "samples"
    # the smallest candidate meeting the bound: the one before it did not
    assert len(c.candidates) >= 2 and c.candidates[-2][1] > ck.BIAS_BOUND
    assert abs(r.parameters["b"] / axis.b - 1) < 0.02
    lo, hi = r.interval95["b"]
    assert lo <= axis.b <= hi
    assert "predicted bias of b" in c.reason and "encoder resolution 1e-06" in c.reason


def test_noise_free_log_keeps_ten_sample_times(tmp_path):
    path = tmp_path / "clean.mcap"
    ea.write(path, ea.simulate(ea.Axis(), dt=1e-3, duration=6.0, seed=1))
    r = identify(path, IdentifyOptions())
    assert r.k == pytest.approx(10e-3) and r.k_choice.source == "log"
    assert r.as_dict()["k_choice"]["k"] == r.k
