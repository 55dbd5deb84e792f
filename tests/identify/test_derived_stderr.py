"""Every derived parameter's standard error (servo_cli.identify.models.named_parameters, the delta
method) against finite differences of the parameter's definition, written here again from
docs/identify.md: a = -minus_a (asymmetric: -(Fv+ + Fv-)/2), the asymmetric mean level
(Fc+ + Fc-)/2 and offset (Fc+ - Fc-)/2, friction_static = Fc + excess, and each sinusoid's
amplitude hypot(c, s) and phase atan2(s, c) (ripple and position-force harmonics). The
covariance is a random dense one, so a wrong cross term shows."""
from __future__ import annotations

import math

import numpy as np
import pytest

from servo_cli.identify.models import FrictionModel, named_parameters


def _definitions(names: list[str]) -> dict:
    """name -> the derived parameter as a function of the fitted vector (by column name)."""
    at = {n: i for i, n in enumerate(names)}

    def col(name):
        return lambda th: th[at[name]]

    out = {"b": col("b")}
    if "minus_a" in at:
        out["a"] = lambda th: -th[at["minus_a"]]
    if "friction_viscous_positive" in at:
        out["a"] = lambda th: -(th[at["friction_viscous_positive"]] + th[at["friction_viscous_negative"]]) / 2
        out["friction_coulomb"] = lambda th: (th[at["friction_coulomb_positive"]] + th[at["friction_coulomb_negative"]]) / 2
        out["offset"] = lambda th: (th[at["friction_coulomb_positive"]] - th[at["friction_coulomb_negative"]]) / 2
    if "stribeck_excess" in at:
        out["friction_static"] = lambda th: th[at["friction_coulomb"]] + th[at["stribeck_excess"]]
    pairs = []
    if "ripple_cos" in at:
        pairs.append(("ripple", "ripple_cos", "ripple_sin"))
    pairs += [(n[:-4], n, n[:-4] + "_sin") for n in names if n.startswith("position_force_") and n.endswith("_cos")]
    for key, c, s in pairs:
        out[f"{key}_amplitude"] = lambda th, c=c, s=s: math.hypot(th[at[c]], th[at[s]])
        out[f"{key}_phase"] = lambda th, c=c, s=s: math.atan2(th[at[s]], th[at[c]])
    return out


def _fd_stderr(f, theta: np.ndarray, cov: np.ndarray) -> float:
    """sqrt(g^T C g) with g by central differences of f."""
    g = np.zeros(theta.size)
    for i in range(theta.size):
        h = 1e-6 * max(abs(theta[i]), 1.0)
        up, down = theta.copy(), theta.copy()
        up[i] += h
        down[i] -= h
        g[i] = (f(up) - f(down)) / (2 * h)
    return math.sqrt(g @ cov @ g)


MODELS = {
    "coulomb + ripple": FrictionModel("coulomb", ripple_omega=40.0),
    "asymmetric + position force": FrictionModel("asymmetric", position_force=((0.05, 3),)),
    "stribeck + two position forces": FrictionModel("stribeck", stribeck_velocity=0.01,
                                                    position_force=((0.05, 2), (0.3, 1))),
}


@pytest.mark.parametrize("name", list(MODELS))
def test_derived_standard_errors_equal_finite_differences(name):
    model = MODELS[name]
    names = model.column_names()
    rng = np.random.default_rng(len(names))
    theta = rng.uniform(0.5, 3.0, len(names)) * rng.choice([-1.0, 1.0], len(names))
    a = rng.standard_normal((len(names), len(names)))
    cov = 1e-3 * (a @ a.T + 0.1 * np.eye(len(names)))  # dense: every cross term matters
    values, errors = named_parameters(model, theta, cov)
    definitions = _definitions(names)
    derived = [n for n in definitions if n not in names]  # not a fitted column itself
    assert len(derived) >= 2  # the premise: something derived to check
    for key, f in definitions.items():
        assert values[key] == pytest.approx(f(theta), rel=1e-12, abs=1e-12), key
        assert errors[key] == pytest.approx(_fd_stderr(f, theta, cov), rel=1e-6), key
