"""A force that depends on the position, as Fourier series in the position (gravity, cogging, ripple).

One term of base period ``P`` [m or rad] with harmonics ``n`` (1-based)::

    F_p(x) = sum_n A_n sin(n 2 pi x / P + phi_n)

(the ripple's convention, ``A_r sin(omega x + phi)`` with ``omega = 2 pi / P``, is the term
``P = 2 pi / omega`` with the one harmonic ``n = 1``). An axis may carry several terms (gravity
at ``2 pi`` and cogging at ``2 pi / (pole pairs)``); their sum is the position force. The C++
twin is ``servo_uio::PositionForceMap<Scalar, N>`` (one term, up to ``N`` harmonics).

Text forms:

- the command line (``identify --position-force``): ``PERIOD[:HARMONICS]`` (``6.283185:1``,
  ``0.785398:3``) or ``auto[:HARMONICS]`` (:func:`parse_spec`);
- a model file or a scenario TOML: an array of tables (:func:`from_toml`, :func:`toml_lines`)::

      [[position_force]]           # F_p(x) = sum_n A_n sin(n 2 pi x / period + phase_n)
      period = 6.283185            # rad
      [[position_force.harmonics]]
      n = 1
      amplitude = 0.113            # N m
      phase = 1.571                # rad
      amplitude_interval95 = [0.110, 0.116]   # written by identify; optional on reading
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping

import numpy as np

from servo_cli.common.config import toml_value
from servo_cli.common.errors import ServoCliError

#: Harmonics per term, at most (the firmware map's capacity is chosen per term at export).
MAX_HARMONICS = 64
#: Terms per model, at most.
MAX_TERMS = 8
TABLE = "position_force"
_HARMONIC_KEYS = {"n", "amplitude", "phase", "amplitude_interval95", "phase_interval95", "amplitude_stderr",
                  "phase_stderr"}
_TERM_KEYS = {"period", "harmonics", "covered_periods", "auto", "period_stderr"}


@dataclass(frozen=True)
class Harmonic:
    n: int
    amplitude: float
    phase: float
    #: Optional: written by identify, carried through (not used by evaluation).
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False)


@dataclass(frozen=True)
class PositionForceTerm:
    period: float
    harmonics: tuple[Harmonic, ...]
    extra: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def evaluate(self, x: np.ndarray) -> np.ndarray:
        """``F_p(x)`` of this term (float64)."""
        x = np.asarray(x, dtype=np.float64)
        theta = (2.0 * math.pi / self.period) * x
        out = np.zeros_like(theta)
        for h in self.harmonics:
            out += h.amplitude * np.sin(h.n * theta + h.phase)
        return out

    def as_dict(self) -> dict:
        return {"period": self.period, **dict(self.extra),
                "harmonics": [{"n": h.n, "amplitude": h.amplitude, "phase": h.phase, **dict(h.extra)}
                              for h in self.harmonics]}


def core_maps(terms: Iterable[PositionForceTerm]) -> list:
    """The C++ maps (``_core.PositionForceMap``, batch ``evaluate``) of the terms, in order;
    ``ValueError`` from the extension names a bad parameter (the caller says which term)."""
    from servo_cli import _core

    return [_core.PositionForceMap(float(t.period), [int(h.n) for h in t.harmonics],
                                   [float(h.amplitude) for h in t.harmonics], [float(h.phase) for h in t.harmonics])
            for t in terms]


def evaluate(terms: Iterable[PositionForceTerm], x: np.ndarray) -> np.ndarray:
    """The sum of the terms at the positions ``x``."""
    x = np.asarray(x, dtype=np.float64)
    out = np.zeros_like(x)
    for t in terms:
        out += t.evaluate(x)
    return out


@dataclass(frozen=True)
class PositionForceSpec:
    """One ``--position-force`` request: a period (or ``None`` for ``auto``) and the harmonics."""

    period: float | None
    harmonics: int

    @property
    def auto(self) -> bool:
        return self.period is None


def parse_spec(text: str) -> PositionForceSpec:
    """``PERIOD[:HARMONICS]`` or ``auto[:HARMONICS]`` (one harmonic when not given)."""
    s = str(text).strip()
    head, sep, tail = s.partition(":")
    if sep:
        try:
            harmonics = int(tail)
        except ValueError:
            raise ServoCliError(f"--position-force {text!r}: HARMONICS must be a whole number (PERIOD[:HARMONICS])") from None
    else:
        harmonics = 1
    if not 1 <= harmonics <= MAX_HARMONICS:
        raise ServoCliError(f"--position-force {text!r}: HARMONICS must be 1 .. {MAX_HARMONICS}")
    if head.lower() == "auto":
        return PositionForceSpec(None, harmonics)
    try:
        period = float(head)
    except ValueError:
        raise ServoCliError(f"--position-force {text!r}: PERIOD must be a number or auto (PERIOD[:HARMONICS])") from None
    if not (math.isfinite(period) and period > 0):
        raise ServoCliError(f"--position-force {text!r}: PERIOD must be finite and > 0")
    return PositionForceSpec(period, harmonics)


def _number(value: Any, where: str, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ServoCliError(f"{where}: {what} must be a number, not {type(value).__name__}")
    f = float(value)
    if not math.isfinite(f):
        raise ServoCliError(f"{where}: {what} = {value!r} must be finite")
    if abs(f) > 1e12:
        raise ServoCliError(f"{where}: {what} = {value!r} is out of range (|value| <= 1e12)")
    return f


def from_toml(value: Any, where: str) -> tuple[PositionForceTerm, ...]:
    """The terms of a ``[[position_force]]`` array of tables, checked (one-line errors naming ``where``)."""
    if not isinstance(value, list):
        raise ServoCliError(f"{where}: {TABLE} must be an array of tables ([[{TABLE}]])")
    if len(value) > MAX_TERMS:
        raise ServoCliError(f"{where}: at most {MAX_TERMS} [[{TABLE}]] terms")
    terms = []
    for i, t in enumerate(value):
        at = f"[[{TABLE}]] #{i + 1}"
        if not isinstance(t, dict):
            raise ServoCliError(f"{where}: {at} must be a table")
        unknown = sorted(set(t) - _TERM_KEYS)
        if unknown:
            raise ServoCliError(f"{where}: unknown key {unknown[0]!r} in {at}")
        if "period" not in t:
            raise ServoCliError(f"{where}: {at} has no period")
        period = _number(t["period"], where, f"{at} period")
        if not period > 0:
            raise ServoCliError(f"{where}: {at} period = {period!r} must be > 0")
        hs = t.get("harmonics", [])
        if not isinstance(hs, list) or len(hs) > MAX_HARMONICS:
            raise ServoCliError(f"{where}: {at} harmonics must be an array of at most {MAX_HARMONICS} tables")
        harmonics = []
        seen = set()
        for j, h in enumerate(hs):
            hat = f"{at} harmonic #{j + 1}"
            if not isinstance(h, dict):
                raise ServoCliError(f"{where}: {hat} must be a table")
            unknown = sorted(set(h) - _HARMONIC_KEYS)
            if unknown:
                raise ServoCliError(f"{where}: unknown key {unknown[0]!r} in {hat}")
            for key in ("n", "amplitude", "phase"):
                if key not in h:
                    raise ServoCliError(f"{where}: {hat} has no {key}")
            n = h["n"]
            if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_HARMONICS:
                raise ServoCliError(f"{where}: {hat} n = {n!r} must be a whole number 1 .. {MAX_HARMONICS}")
            if n in seen:
                raise ServoCliError(f"{where}: {hat} n = {n} appears twice")
            seen.add(n)
            extra = {k: v for k, v in h.items() if k not in ("n", "amplitude", "phase")}
            harmonics.append(Harmonic(n, _number(h["amplitude"], where, f"{hat} amplitude"),
                                      _number(h["phase"], where, f"{hat} phase"), extra))
        extra = {k: v for k, v in t.items() if k not in ("period", "harmonics")}
        terms.append(PositionForceTerm(period, tuple(harmonics), extra))
    return tuple(terms)


def toml_lines(terms: Iterable[PositionForceTerm], position_unit: str = "m", force_unit: str = "N") -> list[str]:
    """The ``[[position_force]]`` tables of ``terms`` (for a model file or a scenario)."""
    lines: list[str] = []
    for t in terms:
        lines += ["", f"[[{TABLE}]]  # F_p(x) = sum_n amplitude_n sin(n 2 pi x / period + phase_n)",
                  f"period = {toml_value(float(t.period))}  # {position_unit}"]
        lines += [f"{k} = {toml_value(v)}" for k, v in t.extra.items()]
        for h in t.harmonics:
            lines += [f"[[{TABLE}.harmonics]]", f"n = {int(h.n)}",
                      f"amplitude = {toml_value(float(h.amplitude))}  # {force_unit}",
                      f"phase = {toml_value(float(h.phase))}  # rad"]
            lines += [f"{k} = {toml_value(v)}" for k, v in h.extra.items()]
    return lines
