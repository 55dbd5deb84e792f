"""Shared test helpers: hypothesis settings and the analytic open-loop plant.

The analytic plant is the servo (2) with u = 0 under a known disturbance
``F(t) = c0 + sum_i A_i sin(w_i t + phi_i)``: ``b x2' = a x2 - F(t)``, ``x2(0) = x1(0) = 0``,
a linear ODE solved in closed form (no integrator is involved, so estimator errors measured
on it are the estimator's own).
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field

import numpy as np
import pytest
from hypothesis import Phase, settings

# No example database written into the work tree; C++ runs have no meaningful deadline. The
# "explain" phase is left out: on a failure it imports libcst, whose DeprecationWarning (from
# mypy_extensions) becomes an error under `filterwarnings = error` and hides the real failure.
settings.register_profile(
    "servo",
    database=None,
    deadline=None,
    print_blob=True,
    phases=[Phase.explicit, Phase.reuse, Phase.generate, Phase.target, Phase.shrink],
)
settings.load_profile("servo")
# On a failing hypothesis test the plugin imports hypothesis.extra._patching (libcst) to write
# a patch file; libcst's import emits a DeprecationWarning (mypy_extensions.TypedDict) that
# `filterwarnings = error` turns into an INTERNALERROR hiding the real failure. Make that
# optional import fail, which the plugin handles by skipping the patch (and writes no file).
sys.modules.setdefault("hypothesis.extra._patching", None)


@dataclass
class OpenLoop:
    """``b x2' = a x2 - F(t)`` with ``F = c0 + sum A_i sin(w_i t + phi_i)``, sampled at ``t_n = n dt``."""

    a: float
    b: float
    c0: float = 0.0
    terms: list[tuple[float, float, float]] = field(default_factory=list)  # (A, w > 0, phi)

    def __post_init__(self) -> None:
        if not (self.a < 0 and self.b > 0):
            raise ValueError("the analytic plant needs a < 0 < b (a stable, decaying transient)")
        self.lam = self.a / self.b
        # Particular solution of each sinusoid: x2p = Im(X e^{i(wt+phi)}), X = -A / (b (iw - lam)).
        self._X = [-A / (self.b * (1j * w - self.lam)) for A, w, _ in self.terms]
        # x2(0) = 0 fixes the transient C e^{lam t}.
        x2p0 = self.c0 / self.a + sum((X * np.exp(1j * phi)).imag for X, (_, _, phi) in zip(self._X, self.terms))
        self.C = -x2p0

    # -- signals ---------------------------------------------------------------------------
    def force(self, t: np.ndarray) -> np.ndarray:
        f = np.full_like(t, self.c0, dtype=float)
        for A, w, phi in self.terms:
            f += A * np.sin(w * t + phi)
        return f

    def velocity(self, t: np.ndarray) -> np.ndarray:
        x2 = self.c0 / self.a + self.C * np.exp(self.lam * t)
        for X, (_, w, phi) in zip(self._X, self.terms):
            x2 = x2 + (X * np.exp(1j * (w * t + phi))).imag
        return x2

    def position(self, t: np.ndarray) -> np.ndarray:
        x1 = self.c0 / self.a * t + self.C * np.expm1(self.lam * t) / self.lam
        for X, (_, w, phi) in zip(self._X, self.terms):
            x1 = x1 + (X / (1j * w) * (np.exp(1j * (w * t + phi)) - np.exp(1j * phi))).imag
        return x1

    # -- bounds ----------------------------------------------------------------------------
    def hbar(self) -> float:
        """sup_t |F'(t)| <= sum |A_i| w_i (the bound Theorem 1 uses)."""
        return sum(abs(A) * w for A, w, _ in self.terms)

    def sup_velocity_derivative(self, order: int, t0: float = 0.0) -> float:
        """An upper bound of sup_{t >= t0} |d^order x2 / dt^order| for order >= 1, by the
        triangle inequality on the closed form: sum |X_i| w_i^order + |C| |lam|^order e^{lam t0}."""
        sines = sum(abs(X) * w**order for X, (_, w, _) in zip(self._X, self.terms))
        return sines + abs(self.C) * abs(self.lam) ** order * math.exp(self.lam * t0)

    def samples(self, dt: float, n: int) -> dict[str, np.ndarray]:
        """Sample n carries x1(t_n), x2(t_n) and u_{n-1} = 0 (docs/design.md)."""
        t = np.arange(n) * dt
        return {
            "time": t,
            "position": self.position(t),
            "velocity": self.velocity(t),
            "voltage": np.zeros(n),
            "force": self.force(t),
        }


@pytest.fixture(scope="session")
def open_loop():
    """Factory of analytic open-loop plants (session-scoped so hypothesis tests may use it)."""
    return OpenLoop
