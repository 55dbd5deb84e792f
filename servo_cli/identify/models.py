"""Friction (and ripple) regressors of the rigid-axis model ``b x'' = a x' + u - F_model(x, x')``.

The identification regresses the filtered input on filtered regressors (docs/identify.md):

    H u = b (s^2 H x) - a (s H x) + sum_j theta_j H[g_j(v, x)],   H = 1/(ks+1)^2,

where each ``g_j`` is a column of the friction (and ripple) model evaluated at the samples of a
velocity estimate ``v`` and the position ``x``, and filtered by the same ``H`` as the rest. A
:class:`FrictionModel` gives those columns for fixed values of its nonlinear parameters
(Stribeck velocity, ripple frequency), the names of its linear parameters, and the mapping from
the fitted vector to the named parameters of ``servo-cli simulate``.

Models (``F_model``):
- ``coulomb``: ``Fc sign(v) + offset``;
- ``asymmetric``: ``Fc+ + Fv+ v`` for ``v > 0``, ``-Fc- + Fv- v`` for ``v < 0`` (EMPS
  description sec. 4.2, eq. (12)): the whole viscous slope is per direction, so the plant's
  ``a`` is not a separate column (``a = -(Fv+ + Fv-)/2`` is reported);
- ``stribeck``: ``[fc + (fs - fc) exp(-(v/xs)^2)] sign(v) + offset`` (the paper's (26)
  without its viscous ``B v``, which is lumped into ``a``); nonlinear in ``xs``;
- ripple (any model, ``--ripple``): ``+ A_r sin(omega x + phi)``, linear in
  ``(A_r cos phi, A_r sin phi)`` for a fixed ``omega``;
- position force (any model, ``--position-force PERIOD[:HARMONICS]``, repeatable; issue 22):
  per term ``i`` of period ``P_i`` with ``H_i`` harmonics, ``+ sum_n A_n sin(n w_i x + phi_n)``,
  ``w_i = 2 pi / P_i``: linear in ``(A_n cos phi_n, A_n sin phi_n)``, the columns
  ``sin(n w_i x)``, ``cos(n w_i x)`` (named ``position_force_<i>_<n>_cos`` / ``_sin`` after
  their coefficients, as the ripple's), after all the others. The ripple is the one-harmonic
  term whose frequency is searched.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from servo_cli.common.model_force import friction_force

FRICTION_MODELS = ("coulomb", "asymmetric", "stribeck")


@dataclass(frozen=True)
class FrictionModel:
    """A friction model with its nonlinear parameters fixed.

    Attributes
    ----------
    kind : str
        ``coulomb``, ``asymmetric`` or ``stribeck``.
    stribeck_velocity : float or None
        ``xs`` [m/s] (``stribeck`` only).
    ripple_omega : float or None
        Spatial frequency of the ripple [rad/m]; ``None``: no ripple columns.
    position_force : tuple of (period, harmonics)
        The position-force terms (period [m or rad] > 0, harmonics >= 1), in order.
    """

    kind: str
    stribeck_velocity: float | None = None
    ripple_omega: float | None = None
    position_force: tuple[tuple[float, int], ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in FRICTION_MODELS:
            raise ValueError(f"unknown friction model {self.kind!r}: choose {', '.join(FRICTION_MODELS)}")
        terms = tuple((float(p), int(h)) for p, h in self.position_force)
        for period, harmonics in terms:
            if not (math.isfinite(period) and period > 0) or harmonics < 1:
                raise ValueError(f"invalid position-force term ({period!r}, {harmonics!r})")
        object.__setattr__(self, "position_force", terms)

    def position_force_omegas(self) -> list[tuple[float, int]]:
        """``(2 pi / period, harmonics)`` of each term (the C++ kernel's arguments)."""
        return [(2 * math.pi / period, harmonics) for period, harmonics in self.position_force]

    def position_force_names(self) -> list[str]:
        return [f"position_force_{i + 1}_{n}_{part}" for i, (_, harmonics) in enumerate(self.position_force)
                for n in range(1, harmonics + 1) for part in ("cos", "sin")]

    @property
    def has_velocity_column(self) -> bool:
        """Whether ``s H x`` (the plant's ``a``) is a column (not for ``asymmetric``)."""
        return self.kind != "asymmetric"

    def column_names(self) -> list[str]:
        """Names of the entries of the fitted vector, in column order."""
        names = ["b"] + (["minus_a"] if self.has_velocity_column else [])
        return names + self.friction_names()

    def friction_names(self) -> list[str]:
        if self.kind == "coulomb":
            names = ["friction_coulomb", "offset"]
        elif self.kind == "asymmetric":
            names = ["friction_viscous_positive", "friction_coulomb_positive",
                     "friction_viscous_negative", "friction_coulomb_negative"]
        else:
            names = ["friction_coulomb", "stribeck_excess", "offset"]
        if self.ripple_omega is not None:
            names += ["ripple_cos", "ripple_sin"]
        return names + self.position_force_names()

    def regressors(self, velocity: np.ndarray, position: np.ndarray) -> np.ndarray:
        """The unfiltered friction columns ``g_j(v, x)``, shape (N, m) (``sign(0) = 0``)."""
        v = np.asarray(velocity, dtype=np.float64)
        s = np.sign(v)
        if self.kind == "coulomb":
            cols = [s, np.ones_like(v)]
        elif self.kind == "asymmetric":
            pos = (v > 0).astype(np.float64)
            neg = (v < 0).astype(np.float64)
            cols = [v * pos, pos, v * neg, -neg]
        else:
            xs = float(self.stribeck_velocity)
            cols = [s, np.exp(-((v / xs) ** 2)) * s, np.ones_like(v)]
        if self.ripple_omega is not None:
            phase = self.ripple_omega * np.asarray(position, dtype=np.float64)
            cols += [np.sin(phase), np.cos(phase)]
        x = np.asarray(position, dtype=np.float64)
        for omega, harmonics in self.position_force_omegas():
            for n in range(1, harmonics + 1):
                cols += [np.sin(n * omega * x), np.cos(n * omega * x)]
        return np.column_stack(cols)


def named_parameters(model: FrictionModel, theta: np.ndarray, cov: np.ndarray,
                     nonlinear_var: dict[str, float] | None = None) -> tuple[dict[str, float], dict[str, float]]:
    """Named parameters (simulate's names where they exist) and their standard errors.

    ``theta``/``cov`` are the fitted vector (:meth:`FrictionModel.column_names`) and its
    covariance; derived parameters (``a``, ``friction_static``, ripple amplitude/phase, the
    asymmetric model's mean level and offset) get their standard errors by the delta method.
    ``nonlinear_var`` holds the variances of ``stribeck_velocity`` and ``ripple_omega``.
    """
    names = model.column_names()
    idx = {n: i for i, n in enumerate(names)}
    values: dict[str, float] = {}
    errors: dict[str, float] = {}

    def put(name: str, grad: dict[str, float]) -> None:
        g = np.zeros(len(names))
        for key, weight in grad.items():
            g[idx[key]] = weight
        values[name] = float(g @ theta)
        errors[name] = float(math.sqrt(max(float(g @ cov @ g), 0.0)))

    put("b", {"b": 1.0})
    if model.has_velocity_column:
        put("a", {"minus_a": -1.0})
    if model.kind == "coulomb":
        put("friction_coulomb", {"friction_coulomb": 1.0})
        put("offset", {"offset": 1.0})
    elif model.kind == "asymmetric":
        put("a", {"friction_viscous_positive": -0.5, "friction_viscous_negative": -0.5})
        for key in ("friction_viscous_positive", "friction_coulomb_positive", "friction_viscous_negative",
                    "friction_coulomb_negative"):
            put(key, {key: 1.0})
        put("friction_coulomb", {"friction_coulomb_positive": 0.5, "friction_coulomb_negative": 0.5})
        put("offset", {"friction_coulomb_positive": 0.5, "friction_coulomb_negative": -0.5})
    else:
        put("friction_coulomb", {"friction_coulomb": 1.0})
        put("friction_static", {"friction_coulomb": 1.0, "stribeck_excess": 1.0})
        put("offset", {"offset": 1.0})
        values["stribeck_velocity"] = float(model.stribeck_velocity)
        errors["stribeck_velocity"] = math.sqrt((nonlinear_var or {}).get("stribeck_velocity", math.nan))
    if model.ripple_omega is not None:
        c, s = theta[idx["ripple_cos"]], theta[idx["ripple_sin"]]
        amp = math.hypot(c, s)
        sub = cov[np.ix_([idx["ripple_cos"], idx["ripple_sin"]], [idx["ripple_cos"], idx["ripple_sin"]])]
        if amp > 0:
            ga = np.array([c, s]) / amp
            gp = np.array([-s, c]) / amp**2
            errors["ripple_amplitude"] = float(math.sqrt(max(ga @ sub @ ga, 0.0)))
            errors["ripple_phase"] = float(math.sqrt(max(gp @ sub @ gp, 0.0)))
        else:
            errors["ripple_amplitude"] = errors["ripple_phase"] = math.nan
        values["ripple_amplitude"] = float(amp)
        values["ripple_phase"] = float(math.atan2(s, c))
        values["ripple_omega"] = float(model.ripple_omega)
        errors["ripple_omega"] = math.sqrt((nonlinear_var or {}).get("ripple_omega", math.nan))
    for i, (_, harmonics) in enumerate(model.position_force):
        for n in range(1, harmonics + 1):
            key = f"position_force_{i + 1}_{n}"
            j = [idx[f"{key}_cos"], idx[f"{key}_sin"]]
            amp, phase, amp_se, phase_se = amplitude_phase(theta[j], cov[np.ix_(j, j)])
            values[f"{key}_amplitude"], errors[f"{key}_amplitude"] = amp, amp_se
            values[f"{key}_phase"], errors[f"{key}_phase"] = phase, phase_se
    return values, errors


def amplitude_phase(cs: np.ndarray, cov: np.ndarray) -> tuple[float, float, float, float]:
    """``(A, phi)`` of ``A sin(t + phi) = c sin t + s cos t`` (``c = A cos phi``, ``s = A sin phi``),
    and their standard errors by the delta method from the 2 x 2 covariance of ``(c, s)``:
    ``dA = (c, s)/A``, ``dphi = (-s, c)/A^2`` (NaN at ``A = 0``)."""
    c, s = float(cs[0]), float(cs[1])
    amp = math.hypot(c, s)
    if amp > 0:
        ga = np.array([c, s]) / amp
        gp = np.array([-s, c]) / amp**2
        return (amp, math.atan2(s, c), float(math.sqrt(max(ga @ cov @ ga, 0.0))),
                float(math.sqrt(max(gp @ cov @ gp, 0.0))))
    return amp, 0.0, math.nan, math.nan


def friction_curve(kind: str, parameters: dict[str, float], velocity: np.ndarray) -> np.ndarray:
    """``F_model`` (without ripple) at the velocities ``v``, from named parameters, including
    the viscous part ``-a v`` the identification lumps into ``a`` (so the curve is the whole
    velocity-dependent force the axis opposes to motion besides ``b x''``): the model's friction
    of :func:`servo_cli.common.model_force.friction_force` less the plant's ``a v``."""
    v = np.asarray(velocity, dtype=np.float64)
    return friction_force(kind, parameters, v) - parameters["a"] * v


def theta_from_parameters(model: FrictionModel, parameters: dict[str, float]) -> np.ndarray:
    """The fitted vector of ``model`` from named parameters (inverse of :func:`named_parameters`),
    e.g. to evaluate published values on a recording."""
    p = parameters
    out = []
    for name in model.column_names():
        if name == "minus_a":
            out.append(-p["a"])
        elif name == "stribeck_excess":
            out.append(p["friction_static"] - p["friction_coulomb"])
        elif name == "ripple_cos":
            out.append(p["ripple_amplitude"] * math.cos(p["ripple_phase"]))
        elif name == "ripple_sin":
            out.append(p["ripple_amplitude"] * math.sin(p["ripple_phase"]))
        elif name.startswith("position_force_") and name.endswith(("_cos", "_sin")):
            key = name[:-4]
            trig = math.cos if name.endswith("_cos") else math.sin
            out.append(p[f"{key}_amplitude"] * trig(p[f"{key}_phase"]))
        else:
            out.append(p[name])
    return np.array(out, dtype=np.float64)
