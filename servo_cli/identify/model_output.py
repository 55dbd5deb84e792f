"""The identified model as a model file (:mod:`servo_cli.common.model_file`) and as metadata."""
from __future__ import annotations

from servo_cli.common.redact import base_name
from servo_cli.common.model_file import INFO_TABLE, PLANT_TABLE, check_plant, model_toml
from servo_cli.common.units import LINEAR, AxisUnits

_PER_DIRECTION = ("friction_viscous_positive", "friction_coulomb_positive", "friction_viscous_negative",
                  "friction_coulomb_negative")



def comments(units: AxisUnits = LINEAR) -> dict[str, str]:
    """The model file's comment of each key, in the axis' units (e.g. ``kg m^2: the inertia``)."""
    u = units
    return {
        "a": f"{u.damping}: the plant's and the friction's viscous terms, lumped (not separable from data)",
        "b": f"{u.inertia}: {u.inertia_name}",
        "friction_coulomb": u.force,
        "friction_static": u.force,
        "stribeck_velocity": u.velocity,
        "friction_viscous": f"{u.damping}: 0, lumped into a",
        "ripple_amplitude": u.force,
        "ripple_omega": u.spatial_frequency,
        "ripple_phase": "rad",
        "offset": f"{u.force}: constant {u.force_name} in F_model (simulate's plant has none: not simulated)",
        "min_speed": u.velocity,
        "units": f"the axis kind: x [{u.position}], u and F [{u.force}]",
    }


def plant_parameters(result) -> dict[str, float]:
    """``[plant]``: simulate's names; what its plant cannot hold goes to ``[identification]``."""
    p = result.parameters
    plant = {"a": p["a"], "b": p["b"], "friction_coulomb": p["friction_coulomb"],
             "friction_static": p.get("friction_static", p["friction_coulomb"])}
    if "stribeck_velocity" in p:
        plant["stribeck_velocity"] = p["stribeck_velocity"]
    plant["friction_viscous"] = 0.0
    plant["ripple_amplitude"] = p.get("ripple_amplitude", 0.0)
    if "ripple_omega" in p:
        plant["ripple_omega"] = p["ripple_omega"]
        plant["ripple_phase"] = p["ripple_phase"]
    return plant


def identification_table(result) -> dict:
    p = result.parameters
    units = getattr(result, "units", LINEAR)
    info: dict = {"units": units.kind, "friction": result.friction, "ripple": result.ripple, "offset": p["offset"]}
    for key in _PER_DIRECTION:
        if key in p:
            info[key] = p[key]
    info.update({
        "source": base_name(result.source),
        "k": result.k,
        "sample_time": result.dt,
        "min_speed": result.min_speed,
        **({"min_speed_choice": result.min_speed_choice.reason}
           if getattr(result, "min_speed_choice", None) is not None else {}),
        "relative_force_error": result.relative_force_error,
        "residual_rms": result.residual_rms,
        "condition": result.condition,
        "samples_used": result.samples_used,
        "blocks": result.blocks,
        "warnings": list(result.warnings),
    })
    if result.validation:
        info["validation_logs"] = [base_name(v.log) for v in result.validation]
        info["validation_relative_force_error"] = [v.relative_force_error for v in result.validation]
    if result.k_choice is not None:
        info["k_choice"] = result.k_choice.reason
    if result.timing:
        info["timing"] = result.timing.get("path", "fixed-dt")
    if result.runs and len(result.runs) > 1:
        info["runs"] = [base_name(r) for r in result.runs]
    info["stderr"] = dict(result.stderr)
    if result.uncertainty is not None:
        info["systematic"] = dict(result.uncertainty.systematic)
        info["interval95_statistical"] = {k: list(v) for k, v in result.statistical_interval95().items()}
    info["interval95"] = {k: list(v) for k, v in result.interval95.items()}  # total: statistical + systematic
    return info


def model_text(result) -> str:
    """The model file of ``result``; a model that no reader would accept (``b <= 0``, a value
    that is not finite: a log that does not identify the axis) is an error, never a file."""
    plant = plant_parameters(result)
    check_plant(plant, f"{result.source}: the identified model is not written")
    header = (f"Axis model identified by servo-cli identify from {base_name(result.source)}\n"
              f"(friction model {result.friction}{' + ripple' if result.ripple else ''}). [{PLANT_TABLE}]: "
              f"servo-cli simulate's parameter names\n(simulate --config, replay --model, import --model read "
              f"it); [{INFO_TABLE}]: the rest, and how it was fitted\n(simulate ignores it). See docs/identify.md.")
    units = getattr(result, "units", LINEAR)
    return model_toml(plant, identification_table(result), comments(units), header,
                      position_force=tuple(getattr(result, "position_force", ()) or ()),
                      units=(units.position, units.force))
