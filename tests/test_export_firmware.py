"""``servo-cli export-firmware``: the generated C++17 header against independent computations.

- The header compiles with ``g++ -std=c++17 -Wall -Wextra -Werror -Wconversion -Wdouble-promotion``
  together with the project's headers, in a program that ``static_assert``s its values at compile
  time (constexpr), evaluates the position force and the friction at many points and checks
  ``Uio<float>::validate`` on the exported parameters; its output is compared with a numpy
  evaluation of the model file's raw TOML (read with tomllib here, not through the package).
- The header's numbers parse back to the model file's values rounded to float (bit for bit).
- Errors through the CLI: one line, exit 1, nothing written.
- The committed example header (examples/firmware/cortex-m4/axis_model.hpp) is what the
  generator writes from the committed example model.
"""
from __future__ import annotations

import contextlib
import io
import math
import re
import shutil
import subprocess
import tomllib
from pathlib import Path

import numpy as np
import pytest

from servo_cli.cli.app import main
from servo_cli.export.firmware_header import export_firmware, float_literal

ROOT = Path(__file__).resolve().parents[1]
INCLUDE = ROOT / "cpp" / "include"
EXAMPLE = ROOT / "examples" / "firmware" / "cortex-m4"
CXX = shutil.which("g++") or shutil.which("c++")
FLAGS = ["-std=c++17", "-O1", "-Wall", "-Wextra", "-Werror", "-Wconversion", "-Wdouble-promotion",
         "-ffp-contract=off"]

STRIBECK = """\
[plant]
a = -201.5
b = 94.6
friction_coulomb = 20.7
friction_static = 27.3
stribeck_velocity = 0.0125
friction_viscous = 0.0
ripple_amplitude = 3.5
ripple_omega = -52.36
ripple_phase = 4.0

[identification]
friction = "stribeck"
ripple = true
offset = -3.2
source = "s3://user:secret@bucket/runs/drive.mcap?X-Amz-Signature=abcdef"
k = 0.01
sample_time = 0.001
k_choice = "k = 10 ms: see https://host/x?token=hidden"
warnings = ["line one\\nint injected = 1; \\\\", "second"]

[[position_force]]
period = 0.032
[[position_force.harmonics]]
n = 2
amplitude = 1.25
phase = 7.5
[[position_force.harmonics]]
n = 5
amplitude = -0.4
phase = -0.2
"""

ASYMMETRIC = """\
[plant]
a = -210.0
b = 95.0
friction_coulomb = 21.0
friction_static = 21.0
friction_viscous = 0.0

[identification]
friction = "asymmetric"
offset = 1.5
friction_coulomb_positive = 22.5
friction_coulomb_negative = 19.5
friction_viscous_positive = 230.0
friction_viscous_negative = 190.0
k = 0.004
sample_time = 0.001
"""


def invoke(args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


# ---------------------------------------------------------------- independent model evaluation

def numpy_position_force(raw: dict, x: np.ndarray) -> np.ndarray:
    """sum over [[position_force]] of sum_n A_n sin(n 2 pi x / P + phi_n), plus [plant]'s ripple
    A_r sin(omega x + phi): from the raw TOML, in double."""
    out = np.zeros_like(x)
    for term in raw.get("position_force", []):
        for h in term.get("harmonics", []):
            out += h["amplitude"] * np.sin(h["n"] * 2.0 * np.pi * x / term["period"] + h["phase"])
    p = raw["plant"]
    if p.get("ripple_amplitude", 0.0):
        out += p["ripple_amplitude"] * np.sin(p["ripple_omega"] * x + p.get("ripple_phase", 0.0))
    return out


def numpy_friction(raw: dict, v: np.ndarray) -> np.ndarray:
    """The model's friction as a part of F in b x'' = a x' + u - F (docs/identify.md): coulomb
    Fc sign(v) + offset; stribeck [fc + (fs - fc) exp(-(v/xs)^2)] sign(v) + offset; asymmetric
    Fc+ + Fv+ v (v > 0), -Fc- + Fv- v (v < 0), less the -a v the plant's a already holds."""
    p, info = raw["plant"], raw["identification"]
    if info["friction"] == "asymmetric":
        total = np.where(v > 0, info["friction_coulomb_positive"] + info["friction_viscous_positive"] * v,
                         np.where(v < 0, -info["friction_coulomb_negative"] + info["friction_viscous_negative"] * v,
                                  0.0))
        return total + p["a"] * v
    level = p["friction_coulomb"] + (p["friction_static"] - p["friction_coulomb"]) * (
        np.exp(-(v / p["stribeck_velocity"]) ** 2) if info["friction"] == "stribeck" else 0.0)
    return level * np.sign(v) + info.get("offset", 0.0)


def float_bound(raw: dict, x: np.ndarray) -> np.ndarray:
    """A bound on the float evaluation's error: the phase x/P carries |x|/P eps_f turns of rounding
    (times 2 pi n A_n), the recurrence and the sum a few eps_f n^2 A_n (eps_f = 2^-23)."""
    eps = 2.0 ** -23
    bound = np.zeros_like(x)
    terms = [(t["period"], [(h["n"], abs(h["amplitude"])) for h in t.get("harmonics", [])])
             for t in raw.get("position_force", [])]
    p = raw["plant"]
    if p.get("ripple_amplitude", 0.0):
        terms.append((2 * np.pi / abs(p["ripple_omega"]), [(1, abs(p["ripple_amplitude"]))]))
    for period, hs in terms:
        for n, a in hs:
            bound += a * eps * (4.0 * 2.0 * np.pi * n * (np.abs(x) / period + 1.0) + 8.0 * n * n)
    return bound


# ---------------------------------------------------------------- compile and run

def _write(tmp: Path, name: str, text: str) -> Path:
    path = tmp / name
    path.write_text(text, encoding="utf-8")
    return path


PROGRAM = r"""
#include <cstdio>

#include "example.hpp"
#include "stribeck.hpp"
#include "asymmetric.hpp"

// (a) constexpr: every exported value is usable at compile time.
static_assert(example_axis::uio_params.k == %(k)s, "k");
static_assert(example_axis::uio_params.dt <= example_axis::uio_params.k, "dt <= k");
static_assert(example_axis::position_force_1.amplitude[2] == %(a3)s, "amplitude");
static_assert(example_axis::position_force_terms == 2 && example_axis::PositionForce::terms == 2, "terms");
static_assert(example_axis::PositionForceMap1::capacity == 3, "N");
static_assert(stribeck_axis::friction.static_positive == %(fs)s, "friction");
constexpr float kSum = example_axis::position_force_0.period + asym::drive::friction.viscous_positive;
static_assert(kSum > 0.0f, "constexpr arithmetic");

template <typename PF>
int run(const char* name, float x0, float x1) {
  PF pf;
  const servo_uio::Status s = pf.set_params();
  std::printf("status %%s %%d\n", name, s.ok() ? 1 : 0);
  for (int i = 0; i <= 400; ++i) {
    const float x = x0 + (x1 - x0) * static_cast<float>(i) / 400.0f;
    std::printf("map %%s %%.9g %%.9g\n", name, static_cast<double>(x), static_cast<double>(pf(x)));
  }
  return s.ok() ? 0 : 1;
}

template <typename F>
void friction(const char* name, const F& f, float v0, float v1) {
  for (int i = 0; i <= 200; ++i) {
    const float v = v0 + (v1 - v0) * static_cast<float>(i) / 200.0f;
    std::printf("friction %%s %%.9g %%.9g\n", name, static_cast<double>(v), static_cast<double>(f(v)));
  }
  std::printf("friction %%s 0 %%.9g\n", name, static_cast<double>(f(0.0f)));
}

template <typename P>
void uio(const char* name, const P& p) {
  // (c) the exported parameters pass Uio<float>::validate and set_params.
  servo_uio::Uio<float> o;
  const servo_uio::Status s = o.set_params(p);
  std::printf("uio %%s %%d %%d %%.9g %%.9g %%.9g %%.9g\n", name, servo_uio::Uio<float>::validate(p).ok() ? 1 : 0,
              s.ok() ? 1 : 0, static_cast<double>(o.params().a), static_cast<double>(o.params().b),
              static_cast<double>(o.params().k), static_cast<double>(o.params().dt));
}

int main() {
  int bad = 0;
  bad += run<example_axis::PositionForce>("example", -25.0f, 25.0f);
  bad += run<stribeck_axis::PositionForce>("stribeck", -0.7f, 0.9f);
  bad += run<asym::drive::PositionForce>("asymmetric", -1.0f, 1.0f);
  friction("example", example_axis::friction, -2.0f, 2.0f);
  friction("stribeck", stribeck_axis::friction, -0.05f, 0.05f);
  friction("asymmetric", asym::drive::friction, -0.3f, 0.3f);
  uio("example", example_axis::uio_params);
  uio("stribeck", stribeck_axis::uio_params);
  uio("asymmetric", asym::drive::uio_params);
  example_axis::PositionForce pf;
  pf.set_params();
  std::printf("model_force example %%.9g\n", static_cast<double>(example_axis::model_force(pf, 1.0f, -0.5f)));
  return bad;
}
"""


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    if CXX is None:
        pytest.skip("no C++ compiler")
    tmp = tmp_path_factory.mktemp("export_firmware")
    models = {"example": (EXAMPLE / "axis_model.toml", "example_axis"),
              "stribeck": (_write(tmp, "stribeck.toml", STRIBECK), "stribeck_axis"),
              "asymmetric": (_write(tmp, "asymmetric.toml", ASYMMETRIC), "asym::drive")}
    raws, headers = {}, {}
    for name, (path, ns) in models.items():
        raws[name] = tomllib.loads(path.read_text(encoding="utf-8"))
        h = export_firmware(path, namespace=ns)
        headers[name] = h
        _write(tmp, f"{name}.hpp", h.text)
    ex = raws["example"]
    program = PROGRAM % {"k": float_literal(ex["identification"]["k"]),
                         "a3": float_literal(ex["position_force"][1]["harmonics"][2]["amplitude"]),
                         "fs": float_literal(raws["stribeck"]["plant"]["friction_static"])}
    src = _write(tmp, "check.cpp", program)
    exe = tmp / "check"
    p = subprocess.run([CXX, *FLAGS, f"-I{INCLUDE}", f"-I{tmp}", str(src), "-o", str(exe)], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 0, p.stderr[-4000:]
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stdout[-2000:]
    rows: dict[tuple[str, str], list[list[float]]] = {}
    other: dict[tuple[str, str], list[str]] = {}
    for line in run.stdout.splitlines():
        kind, name, *rest = line.split()
        if kind in ("map", "friction"):
            rows.setdefault((kind, name), []).append([float(r) for r in rest])
        else:
            other[(kind, name)] = rest
    return raws, headers, rows, other


def test_header_compiles_and_the_map_matches_numpy(compiled):
    raws, _, rows, other = compiled
    for name, raw in raws.items():
        assert other[("status", name)] == ["1"]
        xy = np.array(rows[("map", name)])
        x, y = xy[:, 0], xy[:, 1]
        expected = numpy_position_force(raw, x)  # at the float positions the program used
        bound = float_bound(raw, x)
        assert np.all(np.abs(y - expected) <= bound), (name, np.max(np.abs(y - expected) - bound))
        # the check has teeth: 1 % more on any one amplitude, or 0.01 rad on its phase, breaks it
        for t in raw.get("position_force", []):
            for h in t["harmonics"]:
                for key, change in (("amplitude", 0.01 * abs(h["amplitude"])), ("phase", 0.01)):
                    h[key] += change
                    assert np.any(np.abs(y - numpy_position_force(raw, x)) > bound), (name, t["period"], h["n"], key)
                    h[key] -= change


def test_the_map_is_not_trivially_zero(compiled):
    raws, _, rows, _ = compiled
    y = np.array(rows[("map", "example")])[:, 1]
    assert np.max(np.abs(y)) > 0.3  # gravity 0.35 N m plus cogging


def test_friction_matches_the_model(compiled):
    raws, _, rows, _ = compiled
    for name, raw in raws.items():
        vf = np.array(rows[("friction", name)])
        v, f = vf[:, 0], vf[:, 1]
        expected = numpy_friction(raw, v)
        tol = 8 * 2.0 ** -23 * (np.abs(expected) + np.abs(raw["plant"]["a"] * v) + 30.0)
        assert np.all(np.abs(f - expected) <= tol), (name, np.max(np.abs(f - expected)))
    # sign(0) = 0: the offset alone at v = 0 (asymmetric: no offset, its levels hold it)
    v0 = {name: [r for r in rows[("friction", name)] if r[0] == 0.0][-1][1] for name in raws}
    assert v0["stribeck"] == pytest.approx(-3.2, rel=1e-6)
    assert v0["asymmetric"] == 0.0
    assert v0["example"] == pytest.approx(0.0015, rel=1e-6)


def test_uio_params_validate_in_cpp(compiled):
    raws, headers, _, other = compiled
    for name, raw in raws.items():
        ok_validate, ok_set, *values = other[("uio", name)]
        assert (ok_validate, ok_set) == ("1", "1")
        expected = [raw["plant"]["a"], raw["plant"]["b"], raw["identification"]["k"],
                    raw["identification"]["sample_time"]]
        assert [np.float32(float(v)) for v in values] == [np.float32(e) for e in expected]


def test_model_force_is_friction_plus_map(compiled):
    raws, _, _, other = compiled
    raw = raws["example"]
    expected = numpy_position_force(raw, np.array([1.0]))[0] + numpy_friction(raw, np.array([-0.5]))[0]
    assert float(other[("model_force", "example")][0]) == pytest.approx(expected, abs=1e-6)


# ---------------------------------------------------------------- the header's numbers

_LITERAL = r"(-?[0-9.]+(?:e[-+][0-9]+)?)f"


def _parse(text: str, name: str) -> list[float]:
    m = re.search(rf"\b{name}\{{(.*)\}};", text)
    assert m, name
    return [float(v) for v in re.findall(_LITERAL, m.group(1))]


def _f32(v: float) -> np.float32:
    return np.float32(v)


@pytest.mark.parametrize("model", ["example", "stribeck", "asymmetric"])
def test_numbers_round_trip_to_float(tmp_path, model):
    path = EXAMPLE / "axis_model.toml" if model == "example" else _write(
        tmp_path, "m.toml", STRIBECK if model == "stribeck" else ASYMMETRIC)
    raw = tomllib.loads(path.read_text(encoding="utf-8"))
    text = export_firmware(path).text
    p, info = raw["plant"], raw["identification"]
    uio = _parse(text, "uio_params")
    assert [_f32(v) for v in uio] == [_f32(p["a"]), _f32(p["b"]), _f32(info["k"]), _f32(info["sample_time"])]
    friction = [_f32(v) for v in _parse(text, "friction")]
    if model == "asymmetric":  # per direction; slopes beyond the lumped a
        assert friction == [_f32(v) for v in (22.5, 19.5, 22.5, 19.5, 1.0, 230.0 - 210.0, 190.0 - 210.0, 0.0)]
    elif model == "stribeck":
        assert friction == [_f32(v) for v in (20.7, 20.7, 27.3, 27.3, 0.0125, 0.0, 0.0, -3.2)]
    else:
        assert friction == [_f32(v) for v in (0.012, 0.012, 0.012, 0.012, 1.0, 0.0, 0.0, 0.0015)]
    for i, term in enumerate(raw.get("position_force", [])):
        values = _parse(text, f"position_force_{i}")
        capacity = max(h["n"] for h in term["harmonics"])
        assert int(re.search(rf"position_force_{i}\{{[^,]+, (\d+),", text).group(1)) == capacity
        period, amps, phases = values[0], values[1:1 + capacity], values[1 + capacity:]
        assert _f32(period) == _f32(term["period"])
        for h in term["harmonics"]:
            assert _f32(amps[h["n"] - 1]) == _f32(h["amplitude"])
            # phases outside [-pi, pi] are wrapped (in double): the same angle
            assert abs(phases[h["n"] - 1]) <= math.pi + 1e-6
            assert math.remainder(phases[h["n"] - 1] - h["phase"], 2 * math.pi) == pytest.approx(0.0, abs=1e-6)
        missing = set(range(1, capacity + 1)) - {h["n"] for h in term["harmonics"]}
        assert all(amps[n - 1] == 0.0 for n in missing)
    if model == "stribeck":  # [plant]'s ripple, omega < 0: A sin(-|w| x + 4) = -A sin(|w| x - 4), -4 wrapped
        i = len(raw["position_force"])
        values = _parse(text, f"position_force_{i}")
        assert _f32(values[0]) == _f32(2 * math.pi / 52.36) and _f32(values[1]) == _f32(-3.5)
        assert _f32(values[2]) == _f32(2 * math.pi - 4.0)


def test_float_literal_round_trips_and_is_a_float_literal():
    rng = np.random.default_rng(22)
    values = np.concatenate([rng.normal(size=200) * 10.0 ** rng.integers(-30, 30, size=200),
                             [0.0, -0.0, 1.0, -3.0, 1e10, 2.0 ** -149, 3.4028234e38, math.pi]])
    for v in values:
        text = float_literal(float(v))
        assert text.endswith("f") and re.fullmatch(r"-?[0-9]+\.?[0-9]*(e[-+][0-9]+)?f", text), text
        assert ("." in text) or ("e" in text)
        assert np.float32(float(text[:-1])) == np.float32(v)
    with pytest.raises(ValueError):
        float_literal(1e39)  # overflows float


def test_provenance_comment_has_no_secret_and_no_path(tmp_path):
    path = _write(tmp_path, "stribeck.toml", STRIBECK)
    text = export_firmware(path).text
    assert "secret" not in text and "abcdef" not in text and "hidden" not in text
    assert str(tmp_path) not in text
    assert '"drive.mcap"' in text and '"stribeck.toml"' in text
    # the warning's line break and backslash stay inside one quoted comment line
    assert not any(line.startswith("int injected") for line in text.splitlines())
    comments = [line for line in text.splitlines() if "injected" in line]
    assert len(comments) == 1 and comments[0].startswith("//") and comments[0].endswith('"')
    # the text depends on the model only: the same from another folder
    other = tmp_path / "sub"
    other.mkdir()
    assert export_firmware(_write(other, "stribeck.toml", STRIBECK)).text == text


def test_committed_example_header_is_up_to_date():
    """examples/firmware/cortex-m4/axis_model.hpp is generated from axis_model.toml (regenerate:
    servo-cli export-firmware examples/firmware/cortex-m4/axis_model.toml -o
    examples/firmware/cortex-m4/axis_model.hpp --force)."""
    committed = (EXAMPLE / "axis_model.hpp").read_text(encoding="utf-8")
    assert committed == export_firmware(EXAMPLE / "axis_model.toml").text


# ---------------------------------------------------------------- the CLI

def test_cli_writes_and_refuses_to_clobber(tmp_path):
    model = _write(tmp_path, "m.toml", ASYMMETRIC)
    out = tmp_path / "axis.hpp"
    code, stdout, stderr = invoke(["export-firmware", model, "-o", out, "--k", "0.002", "--dt", "1e-4"])
    assert code == 0, stderr
    assert "wrote" in stdout and "friction asymmetric" in stdout
    text = out.read_text(encoding="utf-8")
    assert "--k 0.002 --dt 0.0001" in text
    assert [np.float32(v) for v in _parse(text, "uio_params")[2:]] == [np.float32(0.002), np.float32(1e-4)]
    code, _, stderr = invoke(["export-firmware", model, "-o", out])
    assert code == 1 and "exists" in stderr and "--force" in stderr
    assert out.read_text(encoding="utf-8") == text
    code, _, stderr = invoke(["export-firmware", model, "-o", out, "--force"])
    assert code == 0, stderr
    assert out.read_text(encoding="utf-8") != text  # k, dt from the model file now
    assert sorted(p.name for p in tmp_path.iterdir()) == ["axis.hpp", "m.toml"]  # no temporary left


@pytest.mark.parametrize("case, args, message", [
    ("missing model", ["{tmp}/nope.toml", "-o", "{tmp}/x.hpp"], "nope.toml: no such file"),
    ("bad model", ["{tmp}/bad.toml", "-o", "{tmp}/x.hpp"], "unknown key"),
    ("model is a directory", ["{tmp}/folder", "-o", "{tmp}/x.hpp"], "is a directory"),
    ("output is a directory", ["{tmp}/m.toml", "-o", "{tmp}/folder"], "is a directory"),
    ("output is the input", ["{tmp}/m.toml", "-o", "{tmp}/m.toml", "--force"], "refusing to overwrite the input"),
    ("non-finite k", ["{tmp}/m.toml", "-o", "{tmp}/x.hpp", "--k", "nan"], "--k nan: must be a finite number"),
    ("infinite dt", ["{tmp}/m.toml", "-o", "{tmp}/x.hpp", "--dt", "inf"], "--dt inf: must be a finite number"),
    ("dt above k", ["{tmp}/m.toml", "-o", "{tmp}/x.hpp", "--k", "1e-4", "--dt", "2e-4"], "requires <= k"),
    ("k zero", ["{tmp}/m.toml", "-o", "{tmp}/x.hpp", "--k", "0"], "k = 0.0 (from --k) requires finite and > 0"),
    ("negative dt", ["{tmp}/m.toml", "-o", "{tmp}/x.hpp", "--dt", "-1e-3"], "dt = -0.001 (from --dt) requires"),
    ("no k in the model", ["{tmp}/nok.toml", "-o", "{tmp}/x.hpp"], "no [identification] k in the model file: give --k"),
    ("b zero as a float", ["{tmp}/tiny.toml", "-o", "{tmp}/x.hpp"], "b = 1e-50 (from [plant] b) requires finite and > 0"),
    ("bad namespace", ["{tmp}/m.toml", "-o", "{tmp}/x.hpp", "--namespace", "a::int"], "--namespace"),
    ("stribeck without xs", ["{tmp}/noxs.toml", "-o", "{tmp}/x.hpp"], "needs [plant] stribeck_velocity"),
    ("non-finite k in the model", ["{tmp}/nank.toml", "-o", "{tmp}/x.hpp"], "[identification] k = nan is not a finite"),
    ("non-finite amplitude", ["{tmp}/nanamp.toml", "-o", "{tmp}/x.hpp"], "amplitude = nan must be finite"),
])
def test_cli_errors_are_one_line_and_write_nothing(tmp_path, case, args, message):
    _write(tmp_path, "m.toml", ASYMMETRIC)
    _write(tmp_path, "bad.toml", ASYMMETRIC + "\n[extra]\nx = 1\n")
    _write(tmp_path, "nok.toml", ASYMMETRIC.replace("k = 0.004\n", ""))
    _write(tmp_path, "tiny.toml", ASYMMETRIC.replace("b = 95.0", "b = 1e-50"))
    _write(tmp_path, "noxs.toml", STRIBECK.replace("stribeck_velocity = 0.0125\n", "").replace(
        'friction = "stribeck"', 'friction = "coulomb"'))
    _write(tmp_path, "nank.toml", ASYMMETRIC.replace("k = 0.004", "k = nan"))
    _write(tmp_path, "nanamp.toml", STRIBECK.replace("amplitude = 1.25", "amplitude = nan"))
    (tmp_path / "folder").mkdir()
    before = sorted(p.name for p in tmp_path.iterdir())
    m_before = (tmp_path / "m.toml").read_bytes()
    code, stdout, stderr = invoke(["export-firmware", *[a.format(tmp=tmp_path) for a in args]])
    assert code == 1, (case, stdout, stderr)
    assert stderr.startswith("error: ") and stderr.count("\n") == 1, stderr
    assert message in stderr, stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert (tmp_path / "m.toml").read_bytes() == m_before


def test_dt_equal_to_k_as_floats_is_accepted_like_cpp(tmp_path):
    """Uio<float>::validate compares the float values: dt = k passes, and a dt above k in double
    that rounds to the same float passes too; one float step above k does not."""
    model = _write(tmp_path, "m.toml", ASYMMETRIC)
    k = 1e-4
    assert export_firmware(model, k=k, dt=k).uio["dt"] == export_firmware(model, k=k, dt=k).uio["k"]
    above = k * (1 + 1e-9)  # > k in double, == k in float
    assert above > k and np.float32(above) == np.float32(k)
    assert export_firmware(model, k=k, dt=above).uio["dt"] == float(np.float32(k))
    next_float = float(np.nextafter(np.float32(k), np.float32(1)))
    with pytest.raises(Exception, match="requires <= k"):
        export_firmware(model, k=k, dt=next_float)


def test_model_without_position_force_gives_a_zero_map(tmp_path):
    if CXX is None:
        pytest.skip("no C++ compiler")
    model = _write(tmp_path, "m.toml", ASYMMETRIC)
    header = export_firmware(model)
    assert header.terms == ()
    _write(tmp_path, "axis_model.hpp", header.text)
    src = _write(tmp_path, "zero.cpp", '#include "axis_model.hpp"\n'
                 "static_assert(axis_model::PositionForce::terms == 0, \"\");\n"
                 "int main() { axis_model::PositionForce pf; return pf.set_params().ok() && pf(1.0f) == 0.0f ? 0 : 1; }\n")
    p = subprocess.run([CXX, *FLAGS, f"-I{INCLUDE}", f"-I{tmp_path}", str(src), "-o", str(tmp_path / "zero")],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr[-3000:]
    assert subprocess.run([str(tmp_path / "zero")], timeout=30).returncode == 0
