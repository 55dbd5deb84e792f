"""Scenarios: every parameter of a closed-loop run, with units, defaults and validation.

The defaults come from the C++ core (``ClosedLoopParams()``), which holds the docs/paper.md values
of the paper's study; named scenarios override some of them.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from typing import Any, Mapping

from servo_cli import _core
from servo_cli.common.errors import ServoCliError
from servo_cli.common.position_force import TABLE as POSITION_FORCE_TABLE
from servo_cli.common.position_force import PositionForceTerm, core_maps, from_toml
from servo_cli.common.units import DEFAULT_KIND, KINDS

_DEFAULT = _core.ClosedLoopParams()
#: Fields of the scenario that are not one ``ClosedLoopParams`` number each (set by ``to_params``).
_SPECIAL = ("name", "duration", "units", POSITION_FORCE_TABLE, "position_force_feedforward")


def _d(name: str, unit: str, doc: str) -> Any:
    return field(default=getattr(_DEFAULT, name), metadata={"unit": unit, "doc": doc})


@dataclass(frozen=True)
class Scenario:
    """All parameters of a simulation (SI units).

    Plant (1)-(2): ``x1' = x2``, ``b x2' = a x2 + u - F`` with
    ``F = [f_c + (f_s - f_c) exp(-(x2/x_s)^2)] sign(x2) + B x2 + A_r sin(omega x1 + phi)
    + F_p(x1) + A_l sin(2 pi f_l t + phi_l)``, controller (22), estimators (5), (12), (14), (16)+(18).

    ``F_p`` is the position force, a sum of :class:`~servo_cli.common.position_force.PositionForceTerm`
    (``position_force``, a scenario TOML's ``[[position_force]]`` tables; at most 4 terms of
    harmonics 1 .. 8, the C++ plant's capacity ``_core.POSITION_FORCE_TERMS`` and
    ``POSITION_FORCE_HARMONICS``); ``position_force_feedforward`` feeds the same map forward in
    the controller (22), at the measured position.
    """

    name: str = field(default="custom", metadata={"unit": "", "doc": "scenario name"})
    # plant
    a: float = _d("a", "N s/m", "plant coefficient a (the paper: -123)")
    b: float = _d("b", "kg", "plant coefficient b, the moving mass (the paper: 0.69)")
    friction_static: float = _d("friction_static", "N", "maximum static friction f_s")
    friction_coulomb: float = _d("friction_coulomb", "N", "Coulomb friction f_c")
    stribeck_velocity: float = _d("stribeck_velocity", "m/s", "Stribeck velocity x_s")
    friction_viscous: float = _d("friction_viscous", "N s/m", "viscous friction B")
    ripple_amplitude: float = _d("ripple_amplitude", "N", "force ripple amplitude A_r")
    ripple_omega: float = _d("ripple_omega", "rad/m", "ripple spatial frequency omega = 2 pi/P")
    ripple_phase: float = _d("ripple_phase", "rad", "ripple phase phi")
    load_amplitude: float = _d("load_amplitude", "N", "external load amplitude")
    load_frequency: float = _d("load_frequency", "Hz", "external load frequency")
    load_phase: float = _d("load_phase", "rad", "external load phase")
    # reference and controller
    reference_amplitude: float = _d("reference_amplitude", "m", "reference x1d = A sin(2 pi f t): A")
    reference_frequency: float = _d("reference_frequency", "Hz", "reference frequency f")
    k1: float = _d("k1", "V s/m", "controller feedback gain k1")
    k2: float = _d("k2", "1/s", "controller error-surface gain k2")
    # estimators
    k: float = _d("k", "s", "UIO filter constant k")
    p: float = _d("p", "rad/s", "ESO pole p (beta1 = 2p, beta2 = p^2)")
    L: float = _d("L", "1/s", "NDO gain L")
    sigma: float = _d("sigma", "N", "SMO switching gain sigma (> sup |F|)")
    smo_k: float = _d("smo_k", "s", "SMO output filter constant")
    estimator: str = _d("estimator", "", "estimate the controller compensates with: uio, eso, ndo, smo or none")
    # sampling and the drive
    dt: float = _d("dt", "s", "control and estimation sample time")
    duration: float = field(default=2.0, metadata={"unit": "s", "doc": "simulated time"})
    substeps: int = _d("substeps", "", "RK4 steps of the plant per sample")
    measurement: str = _d("measurement", "", "'ideal' (true x1, x2) or 'encoder' (quantised x1, differenced x2)")
    encoder_resolution: float = _d("encoder_resolution", "m", "encoder resolution per count (0 = ideal)")
    voltage_limit: float = _d("voltage_limit", "V", "voltage saturation |u| <= limit (inf = none)")
    initial_position: float = _d("initial_position", "m", "x1(0)")
    initial_velocity: float = _d("initial_velocity", "m/s", "x2(0)")
    # position force (a scenario TOML's [[position_force]] tables), its feed-forward, the units
    position_force: tuple[PositionForceTerm, ...] = field(
        default=(), metadata={"unit": "N", "doc": "position force F_p(x1): [[position_force]] tables (TOML only)"})
    position_force_feedforward: bool = field(
        default=False, metadata={"unit": "", "doc": "feed the position force map forward in the controller (22)"})
    units: str = field(default=DEFAULT_KIND, metadata={
        "unit": "", "doc": "axis kind written to the log's metadata (axis_units): linear or rotary"})

    # ------------------------------------------------------------------------------------
    @property
    def samples(self) -> int:
        """Number of control samples, ``round(duration / dt)``."""
        return int(round(self.duration / self.dt))

    def replace(self, **changes: Any) -> "Scenario":
        """A copy with some parameters changed (unknown names raise ``ValueError``)."""
        unknown = sorted(set(changes) - {f.name for f in fields(self)})
        if unknown:
            raise ValueError(f"unknown parameter(s): {', '.join(unknown)}")
        return dataclasses.replace(self, **changes)

    def to_params(self) -> "_core.ClosedLoopParams":
        """The C++ parameter struct, validated (``ValueError`` names the bad parameter)."""
        self.validate_python_side()
        params = _core.ClosedLoopParams()
        for f in fields(self):
            if f.name in _SPECIAL:
                continue
            value = getattr(self, f.name)
            default = getattr(_DEFAULT, f.name)
            if isinstance(value, bool) or not isinstance(value, type(default)) and not (
                isinstance(default, float) and isinstance(value, int)
            ):
                raise ValueError(
                    f"invalid parameter '{f.name}': expected {_kind(default)}, got {type(value).__name__} {value!r}"
                )
            setattr(params, f.name, value)
        maps = position_force_maps(self.position_force)
        params.position_force = maps
        params.position_feedforward = maps if self.position_force_feedforward else []
        params.validate()
        return params

    def validate(self) -> None:
        """Raises ``ValueError`` naming the first invalid parameter and its allowed range."""
        self.to_params()

    def validate_python_side(self) -> None:
        """Checks what only the Python side uses: ``duration`` [s] and ``dt`` [s] finite and > 0,
        and at least one sample (``samples = round(duration/dt) >= 1``); ``ValueError`` names it."""
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ValueError("invalid parameter 'duration': must be finite and > 0")
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError("invalid parameter 'dt': must be finite and > 0")
        if self.samples < 1:
            raise ValueError("invalid parameter 'duration': must be at least one sample time dt")
        if self.units not in KINDS:
            raise ValueError(f"invalid parameter 'units' = {self.units!r}: must be linear or rotary")
        if not isinstance(self.position_force_feedforward, bool):
            raise ValueError("invalid parameter 'position_force_feedforward': must be true or false")
        if self.position_force_feedforward and not self.position_force:
            raise ValueError("invalid parameter 'position_force_feedforward': there is no position force to feed "
                             "forward (give [[position_force]] tables)")
        from servo_cli.common.parameters import in_bounds, rule_of

        for name in ("a", "b", "k", "p", "L", "sigma", "smo_k"):  # the physical bounds (docs/errors.md)
            if math.isfinite(getattr(self, name)) and not in_bounds(name, getattr(self, name)):
                raise ValueError(f"invalid parameter '{name}' = {getattr(self, name)!r}: must be {rule_of(name)}")

    def as_dict(self) -> dict[str, Any]:
        """All parameters as a plain dict (JSON-friendly: inf stays a float; the position force as
        its ``[[position_force]]`` tables, a list of dicts that :meth:`from_mapping` reads back)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out[POSITION_FORCE_TABLE] = [t.as_dict() for t in self.position_force]
        return out

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], base: "Scenario | None" = None) -> "Scenario":
        """A scenario from a mapping of parameter names (e.g. a TOML table) over ``base``."""
        base = base or cls()
        types = {f.name: f.type for f in fields(cls)}
        changes: dict[str, Any] = {}
        for key, value in data.items():
            name = key.replace("-", "_")
            if name not in types:
                raise ValueError(f"unknown parameter '{key}'")
            current = getattr(base, name)
            if name == POSITION_FORCE_TABLE:
                changes[name] = _position_force_of(value)
                continue
            try:
                if isinstance(current, bool):
                    if not isinstance(value, bool):
                        raise TypeError
                    changes[name] = value
                elif isinstance(current, str):
                    if not isinstance(value, str):
                        raise TypeError
                    changes[name] = value
                elif isinstance(value, bool):
                    raise TypeError  # true/false is not a number
                elif isinstance(current, int):
                    if isinstance(value, float) and not value.is_integer():
                        raise ValueError
                    changes[name] = int(value)
                else:
                    changes[name] = float(value)
            except (TypeError, ValueError, OverflowError):
                raise ValueError(f"invalid parameter '{key}': expected {_kind(current)}, got {value!r}") from None
        return dataclasses.replace(base, **changes)


def _kind(value: Any) -> str:
    return {str: "a string", int: "an integer", float: "a number", bool: "true or false"}.get(
        type(value), type(value).__name__)


def _position_force_of(value: Any) -> tuple[PositionForceTerm, ...]:
    """``position_force`` of a mapping: terms as they are, or ``[[position_force]]`` tables
    (checked by :func:`~servo_cli.common.position_force.from_toml`; ``ValueError`` on a bad one)."""
    if isinstance(value, tuple) and all(isinstance(t, PositionForceTerm) for t in value):
        return value
    try:
        return from_toml(value, "invalid parameter 'position_force'")
    except ServoCliError as exc:
        raise ValueError(str(exc)) from None


def position_force_maps(terms: tuple[PositionForceTerm, ...]) -> list:
    """The C++ maps (``_core.PositionForceMap``) of the terms; ``ValueError`` names a bad one."""
    maps = []
    for i, t in enumerate(terms):
        try:
            maps += core_maps((t,))
        except ValueError as exc:
            raise ValueError(f"invalid parameter 'position_force' (term {i + 1}): {exc}") from None
    return maps


def parameter_names() -> list[str]:
    """The settable parameters that take one value, in declaration order (without ``name`` and the
    ``position_force`` tables)."""
    return [f.name for f in fields(Scenario) if f.name not in ("name", POSITION_FORCE_TABLE)]


def parameter_info() -> list[tuple[str, str, str, Any]]:
    """(name, unit, description, default) for every parameter of :func:`parameter_names`."""
    default = Scenario()
    return [(f.name, f.metadata["unit"], f.metadata["doc"], getattr(default, f.name)) for f in fields(Scenario)
            if f.name in parameter_names()]


PAPER_FIG1 = Scenario(name="paper-fig1")
"""The paper's study at the docs/paper.md defaults: 100 kHz, ideal measurement, no saturation."""

DRIVE_10KHZ = Scenario(
    name="drive-10khz",
    dt=1e-4,
    substeps=10,
    measurement="encoder",
    encoder_resolution=1e-7,
    voltage_limit=200.0,
)
"""A drive: 10 kHz control and estimation, the plant integrated with 10 RK4 steps per sample,
a 0.1 um encoder (velocity by backward difference) and the voltage saturated at +-200 V (the
start-up transient asks for about 226 V and is clipped)."""

SCENARIOS: dict[str, Scenario] = {s.name: s for s in (PAPER_FIG1, DRIVE_10KHZ)}
"""The named scenarios: ``paper-fig1`` (the paper's study at the docs/paper.md defaults, dt =
1e-5 s) and ``drive-10khz`` (dt = 1e-4 s, quantised encoder, voltage saturated at 200 V)."""


def scenario_by_name(name: str) -> Scenario:
    """The named scenario; ``ValueError`` lists the known names."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario '{name}': choose one of {', '.join(SCENARIOS)}") from None
