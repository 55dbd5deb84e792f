"""A model file (``servo-cli identify``) as a self-contained C++17 header for a drive firmware.

``servo-cli export-firmware MODEL.toml -o axis_model.hpp`` (docs/firmware.md, "The model in a
firmware") writes, in a namespace (``axis_model`` unless ``--namespace``):

- ``uio_params``: ``servo_uio::Uio<float>::Params{a, b, k, dt}``: ``a``, ``b`` from ``[plant]``;
  ``k`` from ``[identification] k`` (or ``--k``); ``dt`` from ``[identification] sample_time``
  (or ``--dt``: a firmware runs at one fixed step). Checked here by the rules of
  ``Uio<float>::validate`` on the values rounded to float (``b > 0``, ``k > 0``, ``dt > 0``,
  ``dt <= k``, all finite), and again by ``static_assert`` in the header;
- ``friction``: a ``Friction`` aggregate (defined in the header) of the model's friction in the
  plant's convention ``b x'' = a x' + u - F``: per direction a Coulomb level, a static level and
  a viscous slope beyond the lumped ``a``, one Stribeck velocity, a constant offset::

      F_f(v) = offset + [fc+ + (fs+ - fc+) exp(-(v/xs)^2)] + B+ v    for v > 0
      F_f(v) = offset - [fc- + (fs- - fc-) exp(-(v/xs)^2)] + B- v    for v < 0
      F_f(0) = offset

  ``coulomb``: ``fc+ = fc- = fs+ = fs- = friction_coulomb``, ``offset``; ``stribeck``: also
  ``fs = friction_static`` and ``xs``; ``asymmetric``: the per-direction levels
  ``friction_coulomb_positive/negative`` and slopes ``B+- = friction_viscous_+- + a`` (the
  model's slopes less the mean slope ``-a`` the UIO's ``a`` already holds), no offset (its
  ``offset`` is derived from the levels); ``[plant] friction_viscous`` adds to both slopes;
- ``position_force_I``: one ``servo_uio::PositionForceMap<float, N>::Params`` per term (the
  ``[[position_force]]`` terms, then ``[plant]``'s ripple ``A_r sin(omega x + phi)`` as a term of
  period ``2 pi / |omega|``), ``N`` = the term's highest harmonic; and ``PositionForce``, a class
  that holds one map per term (``set_params()`` once, then ``noexcept`` ``operator()(x)``: their
  sum), and ``model_force(pf, x, v) = friction(v) + pf(x)``, the part of ``F`` the model explains.

Every value is rounded once from the model file's double to float and printed with 9
significant digits and an ``f`` suffix (``%.9g``: it parses back to the same float). Phases
outside ``[-pi, pi]`` are wrapped into it (in double) first. The comment at the top names the
model file (base name) and the identification's provenance (source, k, fit quality), redacted
(:mod:`servo_cli.common.redact`) and quoted. The text depends only on the model and the
options (no date, no path), so a committed header can be checked against its generator.
"""
from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from servo_cli.common.errors import ServoCliError
from servo_cli.common.model_file import INFO_TABLE, PLANT_TABLE, read_model
from servo_cli.common.parameters import number
from servo_cli.common.position_force import TABLE as POSITION_FORCE_TABLE
from servo_cli.common.position_force import PositionForceTerm
from servo_cli.common.redact import base_name, escape, redact, redact_text

__all__ = ["DEFAULT_NAMESPACE", "ExportedTerm", "FirmwareHeader", "export_firmware", "float_literal", "header_text",
           "uio_params"]

DEFAULT_NAMESPACE = "axis_model"
#: The friction's fields, in the order of the generated ``Friction`` aggregate.
FRICTION_FIELDS = ("coulomb_positive", "coulomb_negative", "static_positive", "static_negative", "stribeck_velocity",
                   "viscous_positive", "viscous_negative", "offset")
_PER_DIRECTION = ("friction_coulomb_positive", "friction_coulomb_negative", "friction_viscous_positive",
                  "friction_viscous_negative")
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_KEYWORDS = frozenset("""alignas alignof and and_eq asm auto bitand bitor bool break case catch char char16_t char32_t
char8_t class compl concept const consteval constexpr constinit const_cast continue co_await co_return co_yield
decltype default delete do double dynamic_cast else enum explicit export extern false float for friend goto if inline
int long mutable namespace new noexcept not not_eq nullptr operator or or_eq private protected public register
reinterpret_cast requires return short signed sizeof static static_assert static_cast struct switch template this
thread_local throw true try typedef typeid typename union unsigned using virtual void volatile wchar_t while xor
xor_eq std servo_uio""".split())
#: Provenance keys of [identification] copied into the header's comment (strings redacted).
_PROVENANCE = ("source", "runs", "validation_logs", "friction", "ripple", "k", "sample_time", "k_choice", "timing",
               "samples_used", "blocks", "relative_force_error", "residual_rms", "condition",
               "validation_relative_force_error")
_MAX_COMMENT = 200


@dataclass(frozen=True)
class ExportedTerm:
    """One position force term as exported (float values, index ``n - 1``)."""

    period: float
    amplitudes: tuple[float, ...]
    phases: tuple[float, ...]
    origin: str  # "[[position_force]] #1" or "[plant] ripple_*"

    @property
    def capacity(self) -> int:
        """``N`` of ``PositionForceMap<float, N>``: the term's highest harmonic."""
        return len(self.amplitudes)


@dataclass(frozen=True)
class FirmwareHeader:
    """The generated header and what it holds (floats as the header rounds them)."""

    text: str
    uio: dict[str, float]        # a, b, k, dt
    friction_model: str          # coulomb, stribeck, asymmetric
    friction: dict[str, float]   # FRICTION_FIELDS
    terms: tuple[ExportedTerm, ...]
    namespace: str


def _f32(x: float) -> float:
    with np.errstate(over="ignore"):
        return float(np.float32(x))


def float_literal(value: float) -> str:
    """``value`` rounded to float, as a C++ float literal that parses back to the same float
    (``%.9g`` plus ``f``; ``.0`` added to an integer-looking text: ``3.0f``, ``1e+10f``)."""
    f = _f32(value)
    if not math.isfinite(f):
        raise ValueError(f"{value!r} is not a finite float")
    text = "%.9g" % f
    if not any(c in text for c in ".en"):
        text += ".0"
    return text + "f"


def _check_namespace(name: str) -> str:
    parts = name.split("::")
    for part in parts:
        if not _IDENTIFIER.fullmatch(part) or part in _KEYWORDS or part.startswith("__") or re.match(r"_[A-Z]", part):
            raise ServoCliError(f"--namespace {name!r}: not a usable C++ namespace name "
                                "(identifiers separated by ::, no keyword, no reserved name)")
    return name


def _option_number(value: float, option: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise ServoCliError(f"{option} {value!r}: must be a finite number")
    return float(value)


def uio_params(model: Mapping[str, Any], where: str, *, k: float | None = None, dt: float | None = None) -> dict[str, float]:
    """``Uio<float>::Params`` from a model (:func:`read_model`'s dict): ``a``, ``b``, ``k``,
    ``dt`` rounded to float and checked by ``Uio<float>::validate``'s rules (in its order: a, b,
    dt, k, dt <= k) on the float values; a one-line error naming the source of the value."""
    plant, info = model[PLANT_TABLE], model[INFO_TABLE]
    sources = {"a": f"[{PLANT_TABLE}] a", "b": f"[{PLANT_TABLE}] b"}
    values = {"a": float(plant["a"]), "b": float(plant["b"])}
    for name, given, key, option in (("k", k, "k", "--k"), ("dt", dt, "sample_time", "--dt")):
        if given is not None:
            values[name] = _option_number(given, option)
            sources[name] = option
        elif key in info:
            values[name] = number(info[key], where, f"[{INFO_TABLE}] {key}")
            sources[name] = f"[{INFO_TABLE}] {key}"
        else:
            raise ServoCliError(f"{where}: no [{INFO_TABLE}] {key} in the model file: give {option}")
    p = {name: _f32(v) for name, v in values.items()}

    def invalid(name: str, requirement: str) -> ServoCliError:
        return ServoCliError(f"{where}: the UIO's parameters are invalid (Uio<float>::validate): {name} = "
                             f"{values[name]!r} (from {sources[name]}) requires {requirement}")

    if not math.isfinite(p["a"]):
        raise invalid("a", "finite (as a float)")
    if not (math.isfinite(p["b"]) and p["b"] > 0):
        raise invalid("b", "finite and > 0 as a float (the moving mass)")
    if not (math.isfinite(p["dt"]) and p["dt"] > 0):
        raise invalid("dt", "finite and > 0 as a float")
    if not (math.isfinite(p["k"]) and p["k"] > 0):
        raise invalid("k", "finite and > 0 as a float")
    if p["dt"] > p["k"]:
        raise ServoCliError(f"{where}: the UIO's parameters are invalid (Uio<float>::validate): dt = {values['dt']!r} "
                            f"(from {sources['dt']}) requires <= k = {values['k']!r} (from {sources['k']}): the "
                            "filter must span at least one sample")
    return p


def _friction(model: Mapping[str, Any], where: str, a: float) -> tuple[str, dict[str, float]]:
    """The friction model's name and its :data:`FRICTION_FIELDS` (in double)."""
    plant, info = model[PLANT_TABLE], model[INFO_TABLE]
    kind = info.get("friction")
    if kind is not None and kind not in ("coulomb", "stribeck", "asymmetric"):
        raise ServoCliError(f"{where}: [{INFO_TABLE}] friction = {_short(kind)}: expected coulomb, stribeck or asymmetric")
    viscous = float(plant.get("friction_viscous", 0.0))
    offset = number(info["offset"], where, f"[{INFO_TABLE}] offset") if "offset" in info else 0.0
    if kind == "asymmetric":
        missing = [key for key in _PER_DIRECTION if key not in info]
        if missing:
            raise ServoCliError(f"{where}: [{INFO_TABLE}] friction = \"asymmetric\" needs {missing[0]} in [{INFO_TABLE}]")
        v = {key: number(info[key], where, f"[{INFO_TABLE}] {key}") for key in _PER_DIRECTION}
        return kind, {"coulomb_positive": v["friction_coulomb_positive"],
                      "coulomb_negative": v["friction_coulomb_negative"],
                      "static_positive": v["friction_coulomb_positive"],
                      "static_negative": v["friction_coulomb_negative"],
                      "stribeck_velocity": 1.0,
                      "viscous_positive": v["friction_viscous_positive"] + a + viscous,
                      "viscous_negative": v["friction_viscous_negative"] + a + viscous,
                      "offset": 0.0}
    coulomb = float(plant.get("friction_coulomb", 0.0))
    static = float(plant.get("friction_static", coulomb))
    stribeck = kind == "stribeck" or static != coulomb
    if stribeck:
        if "stribeck_velocity" not in plant:
            raise ServoCliError(f"{where}: a Stribeck friction (friction_static != friction_coulomb) needs "
                                f"[{PLANT_TABLE}] stribeck_velocity")
        xs = float(plant["stribeck_velocity"])
        if not (_f32(xs) > 0 and math.isfinite(_f32(xs))):
            raise ServoCliError(f"{where}: [{PLANT_TABLE}] stribeck_velocity = {xs!r} must be finite and > 0 as a float")
    else:
        static, xs = coulomb, 1.0
    return ("stribeck" if stribeck else "coulomb"), {
        "coulomb_positive": coulomb, "coulomb_negative": coulomb, "static_positive": static, "static_negative": static,
        "stribeck_velocity": xs, "viscous_positive": viscous, "viscous_negative": viscous, "offset": offset}


def _wrap(phase: float) -> float:
    return phase if abs(phase) <= math.pi else math.remainder(phase, 2.0 * math.pi)


def _terms(model: Mapping[str, Any], where: str) -> tuple[tuple[ExportedTerm, ...], float]:
    """The exported terms, and a constant force from a ripple of omega = 0 (``A sin(phi)``)."""
    out: list[ExportedTerm] = []
    terms: tuple[PositionForceTerm, ...] = model.get(POSITION_FORCE_TABLE, ())
    for i, t in enumerate(terms):
        origin = f"[[{POSITION_FORCE_TABLE}]] #{i + 1}"
        if not t.harmonics:
            continue
        capacity = max(h.n for h in t.harmonics)
        amplitudes, phases = [0.0] * capacity, [0.0] * capacity
        for h in t.harmonics:
            amplitudes[h.n - 1], phases[h.n - 1] = float(h.amplitude), _wrap(float(h.phase))
        period = float(t.period)
        if not (math.isfinite(_f32(period)) and _f32(period) > 0):
            raise ServoCliError(f"{where}: {origin} period = {period!r} must be finite and > 0 as a float")
        out.append(ExportedTerm(period, tuple(amplitudes), tuple(phases), origin))
    plant = model[PLANT_TABLE]
    constant = 0.0
    amplitude = float(plant.get("ripple_amplitude", 0.0))
    if amplitude != 0.0:
        if "ripple_omega" not in plant:
            raise ServoCliError(f"{where}: [{PLANT_TABLE}] ripple_amplitude = {amplitude!r} needs ripple_omega")
        omega, phase = float(plant["ripple_omega"]), float(plant.get("ripple_phase", 0.0))
        if omega == 0.0:
            constant = amplitude * math.sin(phase)
        else:
            if omega < 0:  # A sin(-|w| x + phi) = -A sin(|w| x - phi)
                amplitude, phase, omega = -amplitude, -phase, -omega
            period = 2.0 * math.pi / omega
            if not (math.isfinite(_f32(period)) and _f32(period) > 0):
                raise ServoCliError(f"{where}: [{PLANT_TABLE}] ripple_omega = {plant['ripple_omega']!r} gives a period "
                                    "that is not a finite float > 0")
            out.append(ExportedTerm(period, (amplitude,), (_wrap(phase),), f"[{PLANT_TABLE}] ripple_*"))
    return tuple(out), constant


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else f"{text[:37]}..."


def _quoted(text: str) -> str:
    """A string for a ``//`` comment: redacted, shortened, quoted with JSON escapes (one line,
    ASCII, ends with a quote: no line splice, no trigraph)."""
    text = escape(redact_text(str(text)))
    if len(text) > _MAX_COMMENT:
        text = text[:_MAX_COMMENT - 3] + "..."
    return json.dumps(text)


def _comment_value(key: str, value: Any) -> str:
    if key in ("source", "runs", "validation_logs"):  # log names: base names only
        names = value if isinstance(value, list) else [value]
        shown = ", ".join(_quoted(base_name(redact(str(n)) or "")) for n in names[:8])
        return shown + (f", ... ({len(names)} in all)" if len(names) > 8 else "")
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, list):
        return "[" + ", ".join(_comment_value("", v) for v in value[:8]) + (", ..." if len(value) > 8 else "") + "]"
    return _quoted(value)


def _provenance(model_name: str, info: Mapping[str, Any], options: str) -> list[str]:
    lines = [f"// Generated by `servo-cli export-firmware {escape(model_name)}{options}`: do not edit; regenerate it.",
             f"// From the model file {_quoted(model_name)}; its [{INFO_TABLE}] (servo-cli identify):"]
    shown = [key for key in _PROVENANCE if key in info]
    for key in shown:
        lines.append(f"//   {key} = {_comment_value(key, info[key])}")
    warnings = info.get("warnings")
    if isinstance(warnings, list):
        lines.append(f"//   warnings: {len(warnings)}")
        lines += [f"//     {_quoted(w)}" for w in warnings[:8]]
    if not shown and not isinstance(warnings, list):
        lines.append("//   (none: not written by servo-cli identify)")
    return lines


def header_text(model: Mapping[str, Any], model_name: str, *, k: float | None = None, dt: float | None = None,
                namespace: str = DEFAULT_NAMESPACE, where: str | None = None) -> FirmwareHeader:
    """The header of a model (:func:`read_model`'s dict); ``model_name`` is the model file's
    base name (for the comment), ``where`` the name errors start with."""
    where = where or model_name
    namespace = _check_namespace(namespace)
    uio = uio_params(model, where, k=k, dt=dt)
    kind, friction = _friction(model, where, float(model[PLANT_TABLE]["a"]))
    terms, constant = _terms(model, where)
    friction["offset"] += constant
    for name, value in friction.items():
        if not math.isfinite(_f32(value)):
            raise ServoCliError(f"{where}: the friction's {name} = {value!r} is not a finite float")
    lit = float_literal
    options = "".join(f" {opt} {value!r}" for opt, value in (("--k", k), ("--dt", dt)) if value is not None)
    if namespace != DEFAULT_NAMESPACE:
        options += f" --namespace {namespace}"
    info = model[INFO_TABLE]
    k_from = "--k" if k is not None else f"[{INFO_TABLE}] k"
    dt_from = "--dt" if dt is not None else f"[{INFO_TABLE}] sample_time"

    out = _provenance(model_name, info, options)
    out += [
        "//",
        "// The plant: b x'' = a x' + u - F, in the model file's units: a linear axis x [m], u and F [N], b [kg];",
        "// a rotary one x [rad], u and F [N m], b [kg m^2] (the units below are the linear ones).",
        "// F_model(x, v) = friction(v) + PositionForce(x) is the part of F the model explains: F_hat - F_model",
        "// leaves what it does not (a load). Every value is the model file's double rounded once to float,",
        "// printed with 9 significant digits (it parses back to the same float).",
        "#pragma once",
        "",
        "#include <cmath>",
        "",
        "#include <servo_uio/position_force_map.hpp>",
        "#include <servo_uio/status.hpp>",
        "#include <servo_uio/uio.hpp>",
        "",
        f"namespace {namespace} {{",
        "",
        f"/// servo_uio::Uio<float>::Params {{a, b, k, dt}}: a [N s/m] and b [kg] from [{PLANT_TABLE}], k [s] from",
        f"/// {k_from}, dt [s] (the firmware's fixed step) from {dt_from}.",
        f"inline constexpr servo_uio::Uio<float>::Params uio_params{{{lit(uio['a'])}, {lit(uio['b'])}, {lit(uio['k'])}, "
        f"{lit(uio['dt'])}}};",
        "static_assert(uio_params.b > 0.0f && uio_params.k > 0.0f && uio_params.dt > 0.0f && uio_params.dt <= uio_params.k,",
        "              \"Uio<float>::validate: b > 0, k > 0, dt > 0, dt <= k\");",
        "",
        "/// The friction, in the plant's convention (a part of F), with sign(0) = 0:",
        "///   F_f(v) = offset + [fc+ + (fs+ - fc+) exp(-(v/xs)^2)] + B+ v   for v > 0,",
        "///   F_f(v) = offset - [fc- + (fs- - fc-) exp(-(v/xs)^2)] + B- v   for v < 0,  F_f(0) = offset.",
        "/// B+- are the slopes beyond the viscous term the UIO's a already holds (0 unless the friction",
        "/// is asymmetric); xs is used only where fs != fc.",
        "struct Friction {",
        "  float coulomb_positive;   ///< fc+ [N]: the level for v > 0",
        "  float coulomb_negative;   ///< fc- [N]: the level for v < 0 (the force is -fc-)",
        "  float static_positive;    ///< fs+ [N] (= fc+: no Stribeck effect)",
        "  float static_negative;    ///< fs- [N]",
        "  float stribeck_velocity;  ///< xs [m/s], > 0",
        "  float viscous_positive;   ///< B+ [N s/m]",
        "  float viscous_negative;   ///< B- [N s/m]",
        "  float offset;             ///< constant force [N]",
        "",
        "  float operator()(float v) const noexcept {",
        "    if (v > 0.0f) return offset + level(coulomb_positive, static_positive, v) + viscous_positive * v;",
        "    if (v < 0.0f) return offset - level(coulomb_negative, static_negative, v) + viscous_negative * v;",
        "    return offset;",
        "  }",
        "  float level(float coulomb, float static_level, float v) const noexcept {",
        "    if (static_level == coulomb) return coulomb;",
        "    const float r = v / stribeck_velocity;",
        "    return coulomb + (static_level - coulomb) * std::exp(-r * r);",
        "  }",
        "};",
        "",
        f"/// friction = \"{kind}\"" + (" (per direction, [identification])" if kind == "asymmetric" else "")
        + (f"; offset includes the constant {constant!r} of a ripple with omega = 0" if constant else "") + ".",
        "inline constexpr Friction friction{" + ", ".join(lit(friction[f]) for f in FRICTION_FIELDS) + "};",
        "static_assert(friction.stribeck_velocity > 0.0f, \"Friction: xs > 0\");",
        "",
        f"/// The position force terms: F_p(x) = sum_n A_n sin(n 2 pi x / P + phi_n) each (P [m or rad],",
        f"/// A_n [N or N m], phi_n [rad]; n = index + 1). servo_uio::PositionForceMap<float, N>::Params.",
        f"inline constexpr int position_force_terms = {len(terms)};",
    ]
    for i, t in enumerate(terms):
        amps = ", ".join(lit(a) for a in t.amplitudes)
        phases = ", ".join(lit(p) for p in t.phases)
        out += [
            f"/// term {i}: from {t.origin}; period {t.period!r}, harmonics 1 .. {t.capacity}.",
            f"using PositionForceMap{i} = servo_uio::PositionForceMap<float, {t.capacity}>;",
            f"inline constexpr PositionForceMap{i}::Params position_force_{i}{{{lit(t.period)}, {t.capacity}, "
            f"{{{amps}}}, {{{phases}}}}};",
            f"static_assert(position_force_{i}.period > 0.0f && position_force_{i}.harmonics == {t.capacity}, "
            f"\"PositionForceMap: period > 0\");",
        ]
    status_calls = ", ".join(f"term{i}_.set_params(position_force_{i})" for i in range(len(terms)))
    sum_expr = " + ".join(f"term{i}_(x)" for i in range(len(terms))) or "0.0f"
    out += [
        "",
        "/// F_p(x): the sum of the terms, one PositionForceMap each. Set up once with set_params() (validates",
        "/// every term and computes its coefficients; returns the first failure), then operator()(x) per",
        "/// sample: noexcept, no heap, 2 libm calls and 4 N multiply-adds a term.",
        "class PositionForce {",
        " public:",
        "  static constexpr int terms = position_force_terms;",
        "  servo_uio::Status set_params() noexcept {",
        (f"    return servo_uio::first_error({status_calls});" if terms else "    return servo_uio::Status::success();"),
        "  }",
        "  float operator()(float x) const noexcept { return evaluate(x); }",
        ("  float evaluate(float x) const noexcept { return " + sum_expr + "; }") if terms
        else "  float evaluate(float) const noexcept { return 0.0f; }",
    ]
    out += [f"  const PositionForceMap{i}& term{i}() const noexcept {{ return term{i}_; }}" for i in range(len(terms))]
    if terms:
        out.append("")
        out.append(" private:")
        out += [f"  PositionForceMap{i} term{i}_{{}};" for i in range(len(terms))]
    out += [
        "};",
        "",
        "/// F_model(x, v) = friction(v) + F_p(x): the part of the plant's F the model explains.",
        "inline float model_force(const PositionForce& position_force, float position, float velocity) noexcept {",
        "  return friction(velocity) + position_force(position);",
        "}",
        "",
        f"}}  // namespace {namespace}",
    ]
    text = "\n".join(out) + "\n"
    exported_terms = tuple(ExportedTerm(_f32(t.period), tuple(_f32(a) for a in t.amplitudes),
                                        tuple(_f32(p) for p in t.phases), t.origin) for t in terms)
    return FirmwareHeader(text, uio, kind, {f: _f32(v) for f, v in friction.items()}, exported_terms, namespace)


def export_firmware(model_path: str | os.PathLike[str], *, k: float | None = None, dt: float | None = None,
                    namespace: str = DEFAULT_NAMESPACE) -> FirmwareHeader:
    """The header of the model file ``model_path`` (read and checked by :func:`read_model`)."""
    path = os.fspath(model_path)
    model = read_model(path)
    return header_text(model, base_name(path), k=k, dt=dt, namespace=namespace, where=path)
