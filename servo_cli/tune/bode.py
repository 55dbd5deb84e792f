"""Frequency response F_hat/F of each estimator: analytic, and measured through the C++ classes.

Analytic (continuous time, the corrected forms of docs/paper.md):

- UIO (5): ``1/(ks+1)``; the position-form UIO (replay's default): ``1/(ks+1)^2``;
- NDO (14): ``1/(s/L+1)``;
- ESO (12), corrected: ``p^2/(s+p)^2``;
- SMO (16)+(18), corrected: not linear, so no transfer function; a describing-function view
  at the drive frequency. While it slides (``sigma > |F|``) its switching term equals ``F`` on
  average (the equivalent injection), and the filter makes ``1/(k_smo s+1)`` of it. Sampled,
  the sign is evaluated at each sample and held over the next interval, so the injection
  follows ``F`` one sample late: the response drawn is ``e^{-s dt}/(k_smo s+1)``. The chattering
  is not at the drive frequency and stays out of the fit; the model fails as the drive
  frequency nears the sampling rate (a few samples per period: the sign can no longer follow).

Measured: the open-loop plant ``b x2' = a x2 - F`` (``u = 0``) under ``F = A sin(2 pi f t)`` is
solved in closed form (no integrator) and sampled at ``t_n = n dt``; each estimator's C++ class
runs on its position, its velocity (the true one, or the backward difference of the position
as a drive computes it) and zero voltage, from rest. After the start-up transient, a least-squares
fit ``F_hat ~ c + alpha sin(wt) + beta cos(wt)`` gives ``F_hat/F = (alpha + i beta)/A``. This is
the exact response of the discretisations in ``cpp/include/servo_uio`` (which differs from the
continuous one as ``w dt`` grows).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from servo_cli import _core
from servo_cli.common.errors import ServoCliError
from servo_cli.common.parameters import check_values

ESTIMATORS = ("uio", "uio-position", "eso", "ndo", "smo")
VELOCITIES = ("ideal", "difference")
LABELS = {"uio": "UIO (5)", "uio-position": "UIO, position form", "eso": "ESO (12)", "ndo": "NDO (14)",
          "smo": "SMO (18)"}
FORMULAS = {"uio": "1/(ks+1)", "uio-position": "1/(ks+1)^2", "eso": "p^2/(s+p)^2", "ndo": "1/(s/L+1)",
            "smo": "e^(-s dt)/(k_smo s+1) (sampled sliding mode)"}


def analytic(name: str, params: Mapping[str, float], freq_hz: np.ndarray, dt: float = 0.0) -> np.ndarray:
    """The analytic F_hat/F of ``name`` at ``freq_hz`` (``dt``: the SMO's one-sample delay)."""
    s = 2j * math.pi * np.asarray(freq_hz, dtype=float)
    if name == "uio":
        return 1.0 / (params["k"] * s + 1)
    if name == "uio-position":
        return 1.0 / (params["k"] * s + 1) ** 2
    if name == "ndo":
        return 1.0 / (s / params["L"] + 1)
    if name == "eso":
        return params["p"] ** 2 / (s + params["p"]) ** 2
    if name == "smo":
        return np.exp(-s * dt) / (params["smo_k"] * s + 1)
    raise ServoCliError(f"unknown estimator {name!r}: choose from {', '.join(ESTIMATORS)}")


def make_estimator(name: str, params: Mapping[str, float], dt: float):
    a, b = params["a"], params["b"]
    try:
        if name == "uio":
            return _core.Uio(a=a, b=b, k=params["k"], dt=dt)
        if name == "uio-position":
            return _core.UioPosition(a=a, b=b, k=params["k"], dt=dt)
        if name == "ndo":
            return _core.Ndo(a=a, b=b, L=params["L"], dt=dt)
        if name == "eso":
            return _core.Eso(a=a, b=b, p=params["p"], dt=dt)
        if name == "smo":
            return _core.Smo(a=a, b=b, sigma=params["sigma"], k=params["smo_k"], dt=dt)
    except ValueError as exc:
        raise ServoCliError(f"{name}: {exc}") from None
    raise ServoCliError(f"unknown estimator {name!r}: choose from {', '.join(ESTIMATORS)}")


def time_constant(name: str, params: Mapping[str, float]) -> float:
    return {"uio": params["k"], "uio-position": 2 * params["k"], "ndo": 1 / params["L"], "eso": 2 / params["p"],
            "smo": params["smo_k"]}[name]


def open_loop(a: float, b: float, amplitude: float, omega: float, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x1, x2 of ``b x2' = a x2 - A sin(w t)`` from rest, in closed form (a < 0)."""
    lam = a / b
    X = -amplitude / (b * (1j * omega - lam))  # x2 = Im(X e^{iwt}) + C e^{lam t}
    C = -X.imag
    e = np.exp(1j * omega * t)
    x2 = (X * e).imag + C * np.exp(lam * t)
    x1 = (X * (e - 1) / (1j * omega)).imag + C * np.expm1(lam * t) / lam
    return x1, x2


def measure(names: Sequence[str], params: Mapping[str, float], dt: float, freq_hz: float, amplitude: float,
            velocity: str = "ideal", periods: int = 3, min_samples: int = 4000) -> dict[str, complex]:
    """F_hat/F of each estimator at one frequency, fitted after the start-up transient."""
    omega = 2 * math.pi * freq_hz
    settle = 20 * max(time_constant(n, params) for n in names) + 5 * dt
    n0 = int(math.ceil(settle / dt))
    period = 1.0 / freq_hz
    n_fit = max(min_samples, int(math.ceil(periods * period / dt)))
    n_fit = max(n_fit, int(round(round(n_fit * dt / period) * period / dt)))  # about whole periods
    n = n0 + n_fit
    t = np.arange(n) * dt
    x1, x2 = open_loop(params["a"], params["b"], amplitude, omega, t)
    v = x2 if velocity == "ideal" else np.diff(x1, prepend=0.0) / dt
    u = np.zeros(n)
    tf = t[n0:]
    basis = np.column_stack([np.ones_like(tf), np.sin(omega * tf), np.cos(omega * tf)])
    out = {}
    for name in names:
        est = make_estimator(name, params, dt)
        f_hat = est.run(x1, v, u)[n0:]
        coef, *_ = np.linalg.lstsq(basis, f_hat, rcond=None)
        out[name] = complex(coef[1], coef[2]) / amplitude
    return out


@dataclass
class BodeResult:
    frequencies: list[float]
    dt: float
    parameters: dict[str, float]
    amplitude: float
    velocity: str
    responses: dict[str, dict] = field(default_factory=dict)

    def describe_parameters(self) -> str:
        p = self.parameters
        return f"k = {p['k']:g} s, L = {p['L']:g} 1/s, p = {p['p']:g} rad/s, sigma = {p['sigma']:g} N, smo_k = {p['smo_k']:g} s"

    def agreement(self, f_max: float | None = None) -> dict[str, dict[str, float]]:
        """Per estimator the largest gain [dB] and phase [deg] differences, measured against
        analytic, over the frequencies up to ``f_max`` (default all)."""
        f = np.asarray(self.frequencies)
        sel = f <= (f_max if f_max is not None else np.inf)
        out = {}
        for name, r in self.responses.items():
            if r.get("measured") is None or not sel.any():
                continue
            h, m = np.asarray(r["analytic"])[sel], np.asarray(r["measured"])[sel]
            dg = 20 * np.log10(np.abs(m) / np.abs(h))
            dp = np.degrees(np.angle(m / h))
            out[name] = {"max_gain_error_db": float(np.max(np.abs(dg))), "max_phase_error_deg": float(np.max(np.abs(dp))),
                         "up_to_hz": float(f[sel].max())}
        return out

    def rows(self) -> list[dict]:
        out = []
        for name, r in self.responses.items():
            for i, f in enumerate(self.frequencies):
                row = {"frequency_hz": f, "estimator": name}
                for key in ("analytic", "measured"):
                    z = None if r.get(key) is None else r[key][i]
                    row[f"{key}_gain_db"] = None if z is None else 20 * math.log10(abs(z))
                    row[f"{key}_phase_deg"] = None if z is None else math.degrees(math.atan2(z.imag, z.real))
                out.append(row)
        return out

    def as_dict(self) -> dict:
        def pack(z):
            if z is None:
                return None
            z = np.asarray(z)
            return {"gain_db": (20 * np.log10(np.abs(z))).tolist(), "phase_deg": np.degrees(np.unwrap(np.angle(z))).tolist(),
                    "real": z.real.tolist(), "imag": z.imag.tolist()}

        return {
            "dt": self.dt,
            "parameters": self.parameters,
            "amplitude": self.amplitude,
            "velocity": self.velocity,
            "frequencies_hz": list(self.frequencies),
            "responses": {n: {"label": r["label"], "formula": r["formula"], "analytic": pack(r.get("analytic")),
                              "measured": pack(r.get("measured"))} for n, r in self.responses.items()},
            "agreement": self.agreement(),
            "agreement_to_dt_50": self.agreement(1 / (50 * self.dt)),
        }


def bode(params: Mapping[str, float], dt: float, frequencies: Sequence[float], *,
         estimators: Sequence[str] = ESTIMATORS, amplitude: float | None = None, velocity: str = "ideal",
         measured: bool = True) -> BodeResult:
    """Analytic and (optionally) measured F_hat/F of each estimator at ``frequencies`` [Hz].

    ``params`` holds a, b, k, p, L, sigma, smo_k; ``amplitude`` is that of the sinusoidal F
    (default sigma/2: the SMO slides only while |F| < sigma).
    """
    params = {k: float(v) for k, v in params.items()}
    check_values(params)  # finite and within the physical bounds (servo_cli.common.parameters)
    if velocity not in VELOCITIES:
        raise ServoCliError(f"unknown velocity {velocity!r}: choose ideal or difference")
    for name in estimators:
        make_estimator(name, params, dt)  # validates
    freqs = _checked_frequencies(frequencies, dt)
    amp = _checked_amplitude(amplitude, params)
    if measured and not params["a"] < 0:
        raise ServoCliError("measuring needs a stable open-loop plant (a < 0); pass --no-measured")
    result = BodeResult(freqs, float(dt), params, amp, velocity)
    meas = _measured_responses(estimators, params, dt, freqs, amp, velocity) if measured else {}
    for n in estimators:
        result.responses[n] = {"label": LABELS[n], "formula": FORMULAS[n],
                               "analytic": [complex(z) for z in analytic(n, params, np.array(freqs), dt)],
                               "measured": meas[n] if measured else None}
    return result


def _checked_frequencies(frequencies: Sequence[float], dt: float) -> list[float]:
    """The frequencies [Hz] as floats: at least one, each finite, > 0 and below 1/(2 dt)."""
    freqs = [float(f) for f in frequencies]
    if not freqs or any(not (f > 0 and math.isfinite(f)) for f in freqs):
        raise ServoCliError("frequencies must be finite and > 0")
    nyquist = 0.5 / dt
    if max(freqs) >= nyquist:
        raise ServoCliError(f"frequencies must stay below the Nyquist frequency 1/(2 dt) = {nyquist:g} Hz")
    return freqs


def _checked_amplitude(amplitude: float | None, params: Mapping[str, float]) -> float:
    """The amplitude of the test disturbance [N]: as given, or sigma/2; finite and > 0."""
    amp = float(amplitude) if amplitude is not None else 0.5 * params["sigma"]
    if not (amp > 0 and math.isfinite(amp)):
        raise ServoCliError(f"amplitude must be finite and > 0, got {amp!r}")
    return amp


def _measured_responses(estimators: Sequence[str], params: Mapping[str, float], dt: float,
                        freqs: list[float], amp: float, velocity: str) -> dict[str, list[complex]]:
    """F_hat/F measured (:func:`measure`) at each frequency, per estimator."""
    meas: dict[str, list[complex]] = {n: [] for n in estimators}
    for f in freqs:
        for n, z in measure(estimators, params, dt, f, amp, velocity).items():
            meas[n].append(z)
    return meas
