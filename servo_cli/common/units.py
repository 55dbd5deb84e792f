"""The units of an axis: ``linear`` (m, N, kg) or ``rotary`` (rad, N m, kg m^2).

A log records its axis kind in the ``servo_uio`` metadata record under :data:`METADATA_KEY`
(``"linear"`` or ``"rotary"``); ``simulate`` and ``import`` write it, ``--units`` sets or
overrides it, and a log without it is ``linear`` (what every earlier log was). Every printed
table, JSON ``units`` object, plot axis, model-file comment and Parquet column description takes
its unit strings from :func:`axis_units`.

The model is the same for both kinds: ``b x'' = a x' + u - F`` with ``x`` a position [m] or an
angle [rad], ``u`` and ``F`` a force [N] or a torque [N m], ``b`` a mass [kg] or an inertia
[kg m^2] and ``a`` a viscous coefficient [N s/m] or [N m s/rad].
"""
from __future__ import annotations

from dataclasses import dataclass

from servo_cli.common.errors import ServoCliError

#: The key of the ``servo_uio`` metadata record that holds the axis kind.
METADATA_KEY = "axis_units"
KINDS = ("linear", "rotary")
DEFAULT_KIND = "linear"


@dataclass(frozen=True)
class AxisUnits:
    """Unit strings of one axis kind (plain ASCII, as printed)."""

    kind: str
    position: str
    velocity: str
    acceleration: str
    force: str
    inertia: str
    damping: str
    spatial_frequency: str
    #: What ``b`` is called in prose ("the moving mass", "the inertia").
    inertia_name: str
    force_name: str

    def as_dict(self) -> dict[str, str]:
        """The JSON ``units`` object."""
        return {"axis": self.kind, "position": self.position, "velocity": self.velocity,
                "acceleration": self.acceleration, "force": self.force, "inertia": self.inertia,
                "damping": self.damping, "spatial_frequency": self.spatial_frequency}

    def of_parameter(self, name: str) -> str:
        """The unit of an identified or simulated parameter (``""`` when dimensionless or unknown)."""
        return _parameter_unit(self, name)


LINEAR = AxisUnits("linear", "m", "m/s", "m/s^2", "N", "kg", "N s/m", "rad/m", "the moving mass", "force")
ROTARY = AxisUnits("rotary", "rad", "rad/s", "rad/s^2", "N m", "kg m^2", "N m s/rad", "rad/rad",
                   "the inertia", "torque")


def axis_units(kind: str | None) -> AxisUnits:
    """The units of ``kind`` (``None``: the default, linear); a one-line error for another name."""
    if kind is None:
        return LINEAR
    if kind == "linear":
        return LINEAR
    if kind == "rotary":
        return ROTARY
    raise ServoCliError(f"units {kind!r}: choose linear or rotary")


def units_of_metadata(meta: dict | None, override: str | None = None) -> AxisUnits:
    """The axis units of a log from its ``servo_uio`` metadata record, ``override`` (``--units``) first."""
    if override is not None:
        return axis_units(override)
    kind = (meta or {}).get(METADATA_KEY)
    if kind is None:
        return LINEAR
    if kind not in KINDS:
        raise ServoCliError(f"metadata {METADATA_KEY} = {kind!r}: expected linear or rotary (or give --units)")
    return axis_units(kind)


_BY_NAME = {
    "a": "damping", "minus_a": "damping",
    "friction_viscous": "damping", "friction_viscous_positive": "damping", "friction_viscous_negative": "damping",
    "b": "inertia",
    "friction_coulomb": "force", "friction_static": "force", "friction_coulomb_positive": "force",
    "friction_coulomb_negative": "force", "offset": "force", "stribeck_excess": "force",
    "ripple_amplitude": "force", "ripple_cos": "force", "ripple_sin": "force", "amplitude": "force",
    "stribeck_velocity": "velocity", "min_speed": "velocity",
    "ripple_omega": "spatial_frequency",
    "period": "position", "ripple_period": "position",
}


def _parameter_unit(u: AxisUnits, name: str) -> str:
    if name.endswith("_phase") or name == "phase":
        return "rad"
    field = _BY_NAME.get(name)
    if field is None and name.startswith("position_force_"):
        field = "force"
    return getattr(u, field) if field else ""
