"""The force a model file explains: ``F_model(x, v)``, in the plant's convention.

The plant is ``b x'' = a x' + u - F``; the estimators know ``a`` and ``b`` and estimate ``F``. A
model file (:mod:`servo_cli.common.model_file`) also describes part of ``F``:

    F_model(x, v) = F_f(v) + B v + A_r sin(omega x + phi) + F_p(x)

- ``F_f(v)``, the friction of ``[identification] friction`` (:func:`friction_force`):
  ``coulomb``: ``Fc sign(v) + offset``; ``stribeck``: ``[Fc + (Fs - Fc) exp(-(v/xs)^2)] sign(v)
  + offset``; ``asymmetric``: ``Fc+ + Fv+ v`` for ``v > 0``, ``-Fc- + Fv- v`` for ``v < 0``, plus
  ``a v`` (its viscous slopes are whole, and the plant's ``a = -(Fv+ + Fv-)/2`` already holds
  their mean). A model file without ``[identification] friction`` (written by hand) has the
  simulated plant's friction (26): the ``stribeck`` form with ``offset = 0``.
- ``B v``: ``[plant] friction_viscous`` (0 in a file of ``servo-cli identify``: it lumps the
  viscous force into ``a``). The plant's own ``-a v`` is never part of ``F_model``: the
  estimators hold it already.
- the ripple of ``[plant]`` (``ripple_amplitude``, ``ripple_omega``, ``ripple_phase``) and the
  position force ``F_p`` of the ``[[position_force]]`` tables (evaluated by the C++
  ``PositionForceMap``, :class:`servo_cli._core.PositionForceMap`).

A key the file does not have is a force the model does not have (0), except ``friction_static``
(= ``friction_coulomb``: no Stribeck effect). ``sign(0) = 0``.

``servo-cli replay --compensate-model`` subtracts ``F_model`` from the voltage before the
estimators (docs/replay.md); ``identify``'s friction curve is :func:`friction_force` too.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from servo_cli.common.errors import ServoCliError
from servo_cli.common.position_force import TABLE as POSITION_FORCE_TABLE
from servo_cli.common.position_force import core_maps

FRICTION_KINDS = ("coulomb", "asymmetric", "stribeck")
_PER_DIRECTION = ("friction_viscous_positive", "friction_coulomb_positive", "friction_viscous_negative",
                  "friction_coulomb_negative")


def friction_force(kind: str, parameters: Mapping[str, float], velocity: np.ndarray) -> np.ndarray:
    """The friction part of ``F`` at the velocities ``v`` (vectorised; without the plant's ``a v``,
    with ``friction_viscous`` B v when the parameters have it), from named parameters (the
    model file's, or identify's ``parameters``)."""
    v = np.asarray(velocity, dtype=np.float64)
    p = parameters
    viscous = float(p.get("friction_viscous", 0.0))
    if kind == "asymmetric":
        a = float(p["a"])
        f = np.where(v > 0, p["friction_coulomb_positive"] + (p["friction_viscous_positive"] + a) * v,
                     np.where(v < 0, -p["friction_coulomb_negative"] + (p["friction_viscous_negative"] + a) * v, 0.0))
    elif kind in ("coulomb", "stribeck"):
        level = np.full_like(v, float(p["friction_coulomb"]))
        if kind == "stribeck":
            excess = float(p["friction_static"]) - float(p["friction_coulomb"])
            if excess != 0.0:
                level = level + excess * np.exp(-((v / float(p["stribeck_velocity"])) ** 2))
        f = level * np.sign(v) + float(p.get("offset", 0.0))
    else:
        raise ServoCliError(f"unknown friction model {kind!r}: choose {', '.join(FRICTION_KINDS)}")
    return f + viscous * v if viscous != 0.0 else f


@dataclass(frozen=True)
class ModelForce:
    """``F_model(x, v)`` of one model file (:func:`model_force`)."""

    kind: str
    parameters: Mapping[str, float]
    ripple: tuple[float, float, float] | None  # (A_r, omega, phi), None: no ripple
    maps: tuple  # _core.PositionForceMap, one per [[position_force]] term

    def friction(self, velocity: np.ndarray) -> np.ndarray:
        return friction_force(self.kind, self.parameters, velocity)

    def position_force(self, position: np.ndarray) -> np.ndarray:
        """The ripple and the ``[[position_force]]`` terms at the positions (C++ batch loops)."""
        x = np.asarray(position, dtype=np.float64)
        out = np.zeros_like(x)
        if self.ripple is not None:
            amplitude, omega, phase = self.ripple
            out += amplitude * np.sin(omega * x + phase)
        for m in self.maps:
            out += m.evaluate(x)
        return out

    def evaluate(self, position: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """``F_model`` at each (position, velocity) pair."""
        return self.friction(velocity) + self.position_force(position)

    def describe(self) -> dict[str, Any]:
        """What is subtracted, for a summary: the friction kind, whether a ripple, the terms."""
        return {"friction": self.kind, "ripple": self.ripple is not None, "position_force_terms": len(self.maps)}


def model_force(model: Mapping[str, Any], where: str) -> ModelForce:
    """The :class:`ModelForce` of a model of :func:`~servo_cli.common.model_file.read_model`;
    a one-line error naming ``where`` (the file) when a parameter the friction needs is missing."""
    plant = dict(model.get("plant", {}))
    info = dict(model.get("identification", {}))
    kind = info.get("friction", "stribeck")
    if kind not in FRICTION_KINDS:
        raise ServoCliError(f"{where}: [identification] friction = {kind!r}: expected {', '.join(FRICTION_KINDS)}")
    params: dict[str, float] = {"a": float(plant["a"]), "friction_viscous": float(plant.get("friction_viscous", 0.0)),
                                "offset": _finite(info.get("offset", 0.0), where, "[identification] offset")}
    if kind == "asymmetric":
        for key in _PER_DIRECTION:
            if key not in info:
                raise ServoCliError(f"{where}: the asymmetric friction needs [identification] {key}")
            params[key] = _finite(info[key], where, f"[identification] {key}")
    else:
        params["friction_coulomb"] = float(plant.get("friction_coulomb", 0.0))
        params["friction_static"] = float(plant.get("friction_static", params["friction_coulomb"]))
        if kind == "stribeck" and params["friction_static"] != params["friction_coulomb"]:
            if "stribeck_velocity" not in plant:
                raise ServoCliError(f"{where}: friction_static != friction_coulomb needs [plant] stribeck_velocity")
            params["stribeck_velocity"] = float(plant["stribeck_velocity"])
            if not params["stribeck_velocity"] > 0:
                raise ServoCliError(f"{where}: [plant] stribeck_velocity must be > 0")
    ripple = None
    amplitude = float(plant.get("ripple_amplitude", 0.0))
    if amplitude != 0.0:
        if "ripple_omega" not in plant:
            raise ServoCliError(f"{where}: [plant] ripple_amplitude != 0 needs ripple_omega")
        ripple = (amplitude, float(plant["ripple_omega"]), float(plant.get("ripple_phase", 0.0)))
    maps = []
    for i, t in enumerate(model.get(POSITION_FORCE_TABLE, ())):
        try:
            maps += core_maps((t,))
        except ValueError as exc:
            raise ServoCliError(f"{where}: [[{POSITION_FORCE_TABLE}]] #{i + 1}: {exc}") from None
    return ModelForce(kind, params, ripple, tuple(maps))


def _finite(value: Any, where: str, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise ServoCliError(f"{where}: {what} = {value!r} must be a finite number")
    return float(value)
