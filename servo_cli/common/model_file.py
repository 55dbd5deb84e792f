"""The axis model file (TOML) written by ``servo-cli identify``, read by simulate, replay and import.

Layout (docs/identify.md)::

    [plant]                      # simulate's parameter names (servo-cli simulate --help)
    a = -201.02                  # N s/m: the plant's and the friction's viscous terms, lumped
    b = 94.575                   # kg
    friction_coulomb = 20.73     # N
    friction_static = 20.73      # N (= friction_coulomb: no Stribeck effect in this model)
    friction_viscous = 0.0       # lumped into a
    ripple_amplitude = 0.0       # N (no ripple identified)

    [identification]             # what simulate's plant has no place for, and how it was fitted
    friction = "coulomb"
    offset = -3.22               # N, constant force (F_model = Fc sign(v) + offset)
    ...
    [identification.stderr]      # standard errors (the random part), same names as the parameters
    [identification.systematic]  # the bias bound of each parameter (docs/identify.md)
    [identification.interval95_statistical]  # value +- t stderr
    [identification.interval95]  # the total: value +- (t stderr + systematic)

    [estimators]                 # optional, by hand: replay's estimator parameters for this axis
    k = 0.01                     # s (also p, L, sigma, smo_k: replay's option names)

    [[position_force]]           # optional: F_p(x) = sum_n A_n sin(n 2 pi x / period + phase_n)
    period = 6.283185            # (servo_cli.common.position_force; identify --position-force)
    [[position_force.harmonics]]
    n = 1
    amplitude = 0.113
    phase = 1.571

``[estimators]`` (optional; identify does not write it) holds the estimator parameters a user
settled on for this axis (``k``, ``p``, ``L``, ``sigma``, ``smo_k``): ``replay --model`` takes
them before the log's metadata and before choosing ``k`` from the log; its options win over
both. ``[plant]`` holds only names simulate knows; ``[identification]`` is descriptive (simulate
ignores it, replay and import use ``a`` and ``b`` of ``[plant]``). Reading checks the keys:
an unknown table, an unknown key in either table, a missing ``a`` or ``b``, or a plant value
that is not a finite number or is out of its physical range (``servo_cli.common.parameters.BOUNDS``:
``|a| <= 1e12``, ``0 < b <= 1e9``, ...) is a one-line :class:`ServoCliError` naming the file and key.
"""
from __future__ import annotations

import os
from typing import Any, Mapping

from servo_cli.common.config import read_toml, toml_value
from servo_cli.common.errors import ServoCliError
from servo_cli.common.outputs import atomic_file
from servo_cli.common.parameters import BOUNDS, in_bounds, number, rule_of
from servo_cli.common.position_force import TABLE as POSITION_FORCE_TABLE
from servo_cli.common.position_force import PositionForceTerm, from_toml, toml_lines
from servo_cli.common.units import KINDS as UNIT_KINDS

PLANT_TABLE = "plant"
INFO_TABLE = "identification"
ESTIMATOR_TABLE = "estimators"
#: Keys of the optional [estimators] table (replay's estimator parameters).
ESTIMATOR_KEYS = ("k", "p", "L", "sigma", "smo_k")
#: Plant keys the model file may hold (a subset of simulate's parameter names).
PLANT_KEYS = ("a", "b", "friction_static", "friction_coulomb", "stribeck_velocity", "friction_viscous",
              "ripple_amplitude", "ripple_omega", "ripple_phase")
REQUIRED = ("a", "b")
#: Keys of the [identification] table (written by servo-cli identify; descriptive).
INFO_KEYS = ("units", "friction", "ripple", "offset", "friction_viscous_positive", "friction_coulomb_positive",
             "friction_viscous_negative", "friction_coulomb_negative", "source", "k", "sample_time", "min_speed", "min_speed_choice",
             "relative_force_error", "residual_rms", "condition", "samples_used", "blocks", "warnings",
             "validation_logs", "validation_relative_force_error", "k_choice", "timing", "runs", "stderr",
             "systematic", "interval95_statistical", "interval95",
             # identify --refine output-error (servo_cli.twin.refine)
             "refine", "refine_rms_residual_start", "refine_rms_residual", "refine_stderr", "refine_interval95")


def read_model(path: str | os.PathLike[str]) -> dict[str, Any]:
    """``{"plant": {...}, "identification": {...}, "position_force": (PositionForceTerm, ...)}``
    from a model file, checked (``position_force`` empty when the file has none)."""
    path = os.fspath(path)
    data = read_toml(path)
    unknown = sorted(set(data) - {PLANT_TABLE, INFO_TABLE, ESTIMATOR_TABLE, POSITION_FORCE_TABLE})
    if unknown:
        raise ServoCliError(f"{path}: unknown key or table {unknown[0]!r} in a model file "
                            f"(expected [{PLANT_TABLE}], [{INFO_TABLE}], [{ESTIMATOR_TABLE}] and "
                            f"[[{POSITION_FORCE_TABLE}]])")
    plant = data.get(PLANT_TABLE)
    if not isinstance(plant, dict):
        raise ServoCliError(f"{path}: no [{PLANT_TABLE}] table (a model file written by servo-cli identify has one)")
    check_plant(plant, path)
    info = data.get(INFO_TABLE, {})
    if not isinstance(info, dict):
        raise ServoCliError(f"{path}: {INFO_TABLE} must be a table")
    unknown = sorted(set(info) - set(INFO_KEYS))
    if unknown:
        raise ServoCliError(f"{path}: unknown key {unknown[0]!r} in [{INFO_TABLE}]")
    if "units" in info and info["units"] not in UNIT_KINDS:
        raise ServoCliError(f"{path}: [{INFO_TABLE}] units = {info['units']!r}: expected linear or rotary")
    terms = from_toml(data[POSITION_FORCE_TABLE], path) if POSITION_FORCE_TABLE in data else ()
    estimators = _estimators(data.get(ESTIMATOR_TABLE, {}), path)
    return {PLANT_TABLE: {k: float(v) for k, v in plant.items()}, INFO_TABLE: info, POSITION_FORCE_TABLE: terms,
            ESTIMATOR_TABLE: estimators}


def _estimators(table: Any, path: str) -> dict[str, float]:
    """The [estimators] table checked: known keys, numbers within replay's ranges."""
    if not isinstance(table, dict):
        raise ServoCliError(f"{path}: {ESTIMATOR_TABLE} must be a table")
    unknown = sorted(set(table) - set(ESTIMATOR_KEYS))
    if unknown:
        raise ServoCliError(f"{path}: unknown key {unknown[0]!r} in [{ESTIMATOR_TABLE}] (expected some of "
                            f"{', '.join(ESTIMATOR_KEYS)})")
    out = {}
    for key, value in table.items():
        v = number(value, path, f"[{ESTIMATOR_TABLE}] {key}")
        if not in_bounds(key, v):
            raise ServoCliError(f"{path}: [{ESTIMATOR_TABLE}] {key} = {value!r}: must be {rule_of(key)}")
        out[key] = v
    return out


def model_dict(model: Mapping[str, Any]) -> dict[str, Any]:
    """A model of :func:`read_model` as plain JSON-able data (the position force as its
    ``[[position_force]]`` tables, a list of dicts)."""
    doc = dict(model)
    doc[POSITION_FORCE_TABLE] = [t.as_dict() if isinstance(t, PositionForceTerm) else t
                                 for t in doc.get(POSITION_FORCE_TABLE, ())]
    return doc


def model_json(model: Mapping[str, Any]) -> str:
    """:func:`model_dict` as canonical JSON (sorted keys), for a log's or an output's metadata."""
    import json

    return json.dumps(model_dict(model), sort_keys=True)


def check_plant(plant: Mapping[str, Any], where: str) -> None:
    """The rules of a ``[plant]`` table (known keys, finite numbers, ``a`` and ``b`` present,
    ``b > 0``), checked when a model file is read and before one is written; the error starts
    with ``where`` (the file, or the log a model was identified from)."""
    for key, value in plant.items():
        if key not in PLANT_KEYS:
            raise ServoCliError(f"{where}: unknown key {key!r} in [{PLANT_TABLE}] (allowed: {', '.join(PLANT_KEYS)})")
        f = number(value, where, f"[{PLANT_TABLE}] {key}")
        if key == "b" and not f > 0:
            raise ServoCliError(f"{where}: [{PLANT_TABLE}] b = {f!r} must be > 0 (a mass)")
        if key in BOUNDS and not in_bounds(key, f):
            raise ServoCliError(f"{where}: [{PLANT_TABLE}] {key} = {f!r} is out of range: must be {rule_of(key)}")
    for key in REQUIRED:
        if key not in plant:
            raise ServoCliError(f"{where}: missing key {key!r} in [{PLANT_TABLE}]")


def model_toml(plant: Mapping[str, float], identification: Mapping[str, Any], comments: Mapping[str, str] | None = None,
               header: str = "", position_force: tuple[PositionForceTerm, ...] = (),
               units: tuple[str, str] = ("m", "N")) -> str:
    """The model file's text (tables of plain values; sub-tables for dict values; then the
    ``[[position_force]]`` terms, commented with ``units`` = (position unit, force unit))."""
    comments = comments or {}
    lines = [f"# {line}" for line in header.splitlines()] + ([""] if header else [])
    lines.append(f"[{PLANT_TABLE}]")
    for key, value in plant.items():
        note = f"  # {comments[key]}" if key in comments else ""
        lines.append(f"{key} = {toml_value(value)}{note}")
    lines += ["", f"[{INFO_TABLE}]"]
    subtables = {k: v for k, v in identification.items() if isinstance(v, dict)}
    for key, value in identification.items():
        if key not in subtables:
            note = f"  # {comments[key]}" if key in comments else ""
            lines.append(f"{key} = {toml_value(value)}{note}")
    for name, table in subtables.items():
        lines += ["", f"[{INFO_TABLE}.{name}]"]
        lines += [f"{key} = {toml_value(value)}" for key, value in table.items()]
    lines += toml_lines(position_force, *units)
    return "\n".join(lines) + "\n"


def write_model(path: str | os.PathLike[str], text: str) -> None:
    """Writes the model file atomically."""
    with atomic_file(path, "w") as fh:
        fh.write(text)
