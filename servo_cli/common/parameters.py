"""The rules on plant and estimator parameters, one place for every command that takes them
(``import`` records them in a log, ``replay`` runs them): the design's limits
(docs/design.md), with errors that name the parameter, its option and the valid range.

- values: finite and within physical bounds (:data:`BOUNDS`; docs/errors.md, "Parameters"):
  ``|a| <= 1e12`` N s/m; ``0 < b <= 1e9`` kg (the moving mass); ``0 < k, smo_k <= 1e3`` s;
  ``0 < p, L <= 1e12``; ``0 < sigma <= 1e12`` N; the friction and ripple terms of a model
  file ``|x| <= 1e12``. Beyond them no servo axis exists, and the estimators' arithmetic leaves
  the range where they are finite (``a = -1e308, b = 1e308`` gave all-NaN estimates, issue 21);
- against the sample time ``dt``: ``k >= dt`` and ``smo_k >= dt`` (the filter must span at least
  one sample), ``p dt <= 1``, ``L dt <= 1``. A ``dt`` beyond a limit by at most
  :data:`LIMIT_SLACK` (relative: ordinary logger jitter, e.g. a median interval of 1.000001 ms
  with ``k = 1 ms``) is accepted (:func:`check_sample_time` says so; replay then steps each
  interval on its own, see docs/replay.md).
"""
from __future__ import annotations

import math
from collections.abc import Mapping

from servo_cli.common.errors import ServoCliError

#: A dt above a parameter's limit by at most this (relative) is accepted.
LIMIT_SLACK = 1e-4

#: name -> (exclusive lower bound or None, upper bound on |value|).
BOUNDS: dict[str, tuple[float | None, float]] = {
    "a": (None, 1e12), "b": (0.0, 1e9), "k": (0.0, 1e3), "smo_k": (0.0, 1e3), "p": (0.0, 1e12), "L": (0.0, 1e12),
    "sigma": (0.0, 1e12),
    "friction_static": (None, 1e12), "friction_coulomb": (None, 1e12), "friction_viscous": (None, 1e12),
    "stribeck_velocity": (0.0, 1e12), "ripple_amplitude": (None, 1e12), "ripple_omega": (None, 1e12),
    "ripple_phase": (None, 1e12),
}
_WHAT = {"b": " (the moving mass)", "sigma": " (above sup |F|)"}


def rule_of(name: str) -> str:
    """The allowed range of a bounded parameter, as the errors print it."""
    lower, upper = BOUNDS[name]
    if lower is None:
        return f"finite and |{name}| <= {_e(upper)}"
    return f"finite and > {lower:g} and <= {_e(upper)}{_WHAT.get(name, '')}"


def _e(x: float) -> str:
    return f"{x:.0e}".replace("e+0", "e").replace("e+", "e")


def in_bounds(name: str, value: float) -> bool:
    """Whether ``value`` is finite and within :data:`BOUNDS` (a name without bounds: finite)."""
    try:
        value = float(value)
    except (OverflowError, TypeError, ValueError):
        return False
    if not math.isfinite(value):
        return False
    if name not in BOUNDS:
        return True
    lower, upper = BOUNDS[name]
    return (lower is None or value > lower) and abs(value) <= upper


def number(value: object, where: str, key: str) -> float:
    """A TOML value as a float: a one-line error naming ``where`` and ``key`` for a boolean, a
    string, an integer too large for a double (401 digits) or a non-finite number."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ServoCliError(f"{where}: {key} = {_short(value)} is not a finite number")
    try:
        f = float(value)
    except OverflowError:
        raise ServoCliError(f"{where}: {key} = an integer of {len(str(abs(value))) if abs(value) < 10 ** 4000 else 'over 4000'}"
                            " digits is too large for a double") from None
    if not math.isfinite(f):
        raise ServoCliError(f"{where}: {key} = {f!r} is not a finite number")
    return f


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 40 else f"{text[:37]}..."


def option_of(name: str) -> str:
    return "--" + name.replace("_", "-")


def check_values(params: Mapping[str, float | None], source: str | None = None) -> None:
    """Raises for the first given parameter outside its range (``None`` = not given)."""
    for name, value in params.items():
        if value is None or name not in BOUNDS:
            continue
        if not in_bounds(name, value):
            where = f"{source}: " if source else ""
            raise ServoCliError(f"{where}invalid parameter '{name}' ({option_of(name)}) = {_short(value)}: "
                                f"must be {rule_of(name)}")


def format_interval(dt: float) -> str:
    if dt < 1e-3:
        return f"{dt * 1e6:.7g} us"
    if dt < 1:
        return f"{dt * 1e3:.7g} ms"
    return f"{dt:.7g} s"


def check_sample_time(params: Mapping[str, float | None], dt: float, how: str, source: str,
                      whose: str = "the log's") -> bool:
    """Checks the limits against the sample time ``dt`` [s] (``how`` says how it was found,
    e.g. "median of 1000 intervals"); raises naming the option, the measured dt and the valid
    range. Returns True when a limit is exceeded within :data:`LIMIT_SLACK`."""
    within_slack = False
    for name, value in params.items():
        if value is None or not (math.isfinite(value) and value > 0) or name not in ("k", "smo_k", "p", "L"):
            continue
        limit = value if name in ("k", "smo_k") else 1.0 / value
        if dt <= limit:
            continue
        if dt <= limit * (1 + LIMIT_SLACK):
            within_slack = True
            continue
        measured = f"measured dt = {format_interval(dt)}, {how}"
        if name in ("k", "smo_k"):
            text = f"is below {whose} sample interval ({measured}): {name} must be >= {dt:.6e} s"
        else:
            unit = "rad/s" if name == "p" else "1/s"
            text = (f"is above the inverse of {whose} sample interval ({measured}): "
                    f"{name} must be <= {1.0 / dt:.6e} {unit}")
        raise ServoCliError(f"{source}: {option_of(name)} {value:g} {text}")
    return within_slack
