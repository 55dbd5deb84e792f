"""The identified model as a model file (:mod:`servo_cli.common.model_file`) and as metadata."""
from __future__ import annotations

from servo_cli.common.redact import base_name
from servo_cli.common.model_file import INFO_TABLE, PLANT_TABLE, check_plant, model_toml

_PER_DIRECTION = ("friction_viscous_positive", "friction_coulomb_positive", "friction_viscous_negative",
                  "friction_coulomb_negative")

_COMMENTS = {
    "a": "N s/m: the plant's and the friction's viscous terms, lumped (not separable from data)",
    "b": "kg: the moving mass",
    "friction_coulomb": "N",
    "friction_static": "N",
    "stribeck_velocity": "m/s",
    "friction_viscous": "N s/m: 0, lumped into a",
    "ripple_amplitude": "N",
    "ripple_omega": "rad/m",
    "ripple_phase": "rad",
    "offset": "N: constant force in F_model (simulate's plant has none: not simulated)",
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
    info: dict = {"friction": result.friction, "ripple": result.ripple, "offset": p["offset"]}
    for key in _PER_DIRECTION:
        if key in p:
            info[key] = p[key]
    info.update({
        "source": base_name(result.source),
        "k": result.k,
        "sample_time": result.dt,
        "min_speed": result.min_speed,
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
    return model_toml(plant, identification_table(result), _COMMENTS, header,
                      position_force=tuple(getattr(result, "position_force", ()) or ()))
