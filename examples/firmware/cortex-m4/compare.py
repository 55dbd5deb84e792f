#!/usr/bin/env python3
"""Compares the MCU (QEMU) and host outputs of the firmware demo and of libm_check.

  compare.py demo MCU.txt HOST.txt [--exact]   exit 0 on a match
  compare.py libm MCU.txt HOST.txt             prints how newlib's and glibc's results differ
  compare.py online MCU.txt HOST.txt           online_bench (issue 24): exit 0 when bit-identical

demo: lines `name = value` are compared, `#` lines ignored.
- Must be equal as text on both: the parameter checks, `samples`, the point-to-point move
  (`digest.move`, `move.*`: its simulated world uses no libm result, and the core's float
  `step`s use + - * / only, so IEEE-754 arithmetic makes them bit-identical), and `result`.
- drive-10khz (`digest.closed_loop`, `final.*`, `rms.*`, `max.*`): its plant and reference
  call sinf/cosf/expf, which newlib and glibc round differently in ~10% of arguments (by 1 ulp).
  Equal digests mean bit-identical; otherwise each value must lie within TOLERANCES below
  (`--exact` demands bit-identical, for the build that links portable_libm.cpp into both).
- The exported model (`axis_model.hpp`, issue 22): `map.*` (the position force map at nine
  of 1001 positions, its largest value) and `rotary.*` (the UIO with the exported parameters on
  a rotary move): the map's phase goes through sinf/cosf, so within MODEL_TOLERANCES unless the
  digests (`map.digest`, `rotary.digest`) are equal (or `--exact`), then bit-identical.

online: every `online.*` line of online_bench (the simulated signal's digest, the final
estimates, standard errors, residual variance, trace, updates of `step(x, u)` and of
`step(x, u, dt)`) must be equal as text (bit-identical floats), and `result = PASS` on both.
The signal and the steps are float + - * /, compares and fabs (IEEE-754, -ffp-contract=off;
the discretisation's double + - * / are correctly rounded by libgcc as by SSE2);
the only libm call is the double `exp` of the chains' discretisation (once in `set_params`,
and per step in `step(x, u, dt)`), rounded to float, where newlib and glibc agree on these
arguments (a difference would show here as a mismatch: the comparison demands bit-identity).
The `bench.*`/`stack.*` lines are the MCU's alone (informative).
"""
import math
import struct
import sys

# (kind, bound): 'abs' |mcu - host| <= bound, 'rel' |mcu - host| <= bound * |host|.
# A 1-ulp libm difference flips an encoder count now and then (1e-7 m, i.e. a 1e-3 m/s step in
# the backward-difference velocity): instantaneous values may then differ by what one count
# does through the controller (b k2 * 1e-3 ~ 0.35 V) and the UIO (b/k * 1e-3 * (1 - c) ~ 0.3 N).
# The SMO's output is its filtered switching: a different switching pattern moves it by up to
# (1 - exp(-dt/k)) * 2 sigma ~ 19 N per sample, so it is only checked loosely.
TOLERANCES = {
    "final.position": ("abs", 2e-7),     # m: two encoder counts
    "final.velocity": ("abs", 2e-3),     # m/s: two counts per sample
    "final.voltage": ("abs", 2.0),       # V
    "final.uio": ("abs", 2.0),           # N
    "final.eso": ("abs", 2.0),           # N
    "final.ndo": ("abs", 2.0),           # N
    "final.smo": ("abs", 40.0),          # N (sigma = 100 N)
    "rms.tracking_error": ("rel", 0.01),
    "max.tracking_error": ("rel", 0.05),
    "rms.uio_error": ("rel", 0.02),
}
EXACT_KEYS = ("params", "self_test.k0", "samples", "result", "axis_model.position_force", "axis_model.uio_params")
# The exported model. sinf/cosf 1 ulp apart move F_p by about sum_n n |A_n| ulp(1) ~ 1e-7 N m
# (0.35 N m gravity, 0.045 N m cogging); the UIO is linear and stable, so its estimate moves by
# the same order.
MODEL_TOLERANCES = {
    **{f"map.x{i}": ("abs", 1e-6) for i in range(9)},  # N m
    "map.max_abs": ("abs", 1e-6),                         # N m
    "rotary.final.uio": ("abs", 1e-5),                    # N m
    "rotary.max.error": ("abs", 1e-5),                    # N m
    "rotary.rms.error": ("rel", 1e-3),
    "rotary.rms.force": ("rel", 1e-5),
}


def parse(path):
    values = {}
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            line = line.strip()
            if not line or line.startswith("#") or " = " not in line:
                continue
            key, value = line.split(" = ", 1)
            values[key] = value
    return values


def as_float(value):
    """`0xBITS decimal` -> the float those bits are (exact)."""
    bits = int(value.split()[0], 16)
    return struct.unpack("<f", struct.pack("<I", bits))[0]


def demo(mcu_path, host_path, exact):
    mcu, host = parse(mcu_path), parse(host_path)
    problems = []
    for side, values in (("mcu", mcu), ("host", host)):
        if values.get("result") != "PASS":
            problems.append(f"{side}: result = {values.get('result', '(missing)')}")
        if values.get("digest.isr") != values.get("digest.closed_loop"):
            problems.append(f"{side}: ISR digest differs from ClosedLoop's")
    keys = list(EXACT_KEYS) + sorted(k for k in host if k == "digest.move" or k.startswith("move."))
    for key in keys:
        if mcu.get(key) != host.get(key):
            problems.append(f"{key}: mcu {mcu.get(key)!r} != host {host.get(key)!r} (must be bit-identical)")
    if "digest.move" not in host:
        problems.append("digest.move missing")

    bit_identical = mcu.get("digest.closed_loop") == host.get("digest.closed_loop") is not None
    print(f"drive-10khz digest: mcu {mcu.get('digest.closed_loop')}  host {host.get('digest.closed_loop')}"
          f"  -> {'bit-identical' if bit_identical else 'different'}")
    print(f"point-to-point move digest: mcu {mcu.get('digest.move')}  host {host.get('digest.move')}")
    print(f"{'value':<20} {'mcu':>16} {'host':>16} {'|diff|':>10}  tolerance")
    problems += compare_values(mcu, host, TOLERANCES, strict=exact or bit_identical)
    if exact and not bit_identical:
        problems.append("drive-10khz digests differ but --exact was asked")

    model_identical = all(mcu.get(d) == host.get(d) is not None for d in ("map.digest", "rotary.digest"))
    print(f"exported model (axis_model.hpp): map digest mcu {mcu.get('map.digest')} host {host.get('map.digest')}, "
          f"rotary digest mcu {mcu.get('rotary.digest')} host {host.get('rotary.digest')}"
          f"  -> {'bit-identical' if model_identical else 'different'}")
    problems += compare_values(mcu, host, MODEL_TOLERANCES, strict=exact or model_identical)
    if exact and not model_identical:
        problems.append("exported model digests differ but --exact was asked")
    for p in problems:
        print("FAIL:", p)
    verdict = "bit-identical" if bit_identical else "within tolerance"
    print("demo comparison:", "MATCH (" + verdict + ")" if not problems else "MISMATCH")
    return 0 if not problems else 1


def online(mcu_path, host_path):
    mcu, host = parse(mcu_path), parse(host_path)
    problems = []
    for side, values in (("mcu", mcu), ("host", host)):
        if values.get("result") != "PASS":
            problems.append(f"{side}: result = {values.get('result', '(missing)')}")
    keys = sorted(k for k in host if k.startswith("online."))
    if not any(k.endswith(".digest") and k != "online.signal.digest" for k in keys):
        problems.append("online: no estimate digests in the host output")
    for key in sorted(set(keys) | {k for k in mcu if k.startswith("online.")}):
        if mcu.get(key) != host.get(key):
            problems.append(f"{key}: mcu {mcu.get(key)!r} != host {host.get(key)!r} (must be bit-identical)")
    for run in ("fixed", "interval"):
        print(f"online {run}: digest mcu {mcu.get(f'online.{run}.digest')} host {host.get(f'online.{run}.digest')}, "
              f"updates {mcu.get(f'online.{run}.updates')}, b {mcu.get(f'online.{run}.b', '?').split(' ')[-1]}")
    for p in problems:
        print("FAIL:", p)
    print("online comparison:", f"MATCH (bit-identical, {len(keys)} values)" if not problems else "MISMATCH")
    return 0 if not problems else 1


def libm(mcu_path, host_path):
    def rows(path):
        with open(path, encoding="utf-8", errors="replace") as f:
            return [l.split() for l in f if l[:1].isalpha() and l.strip() != "end"]

    def ordered(bits, width):
        sign = 1 << (width - 1)
        return bits if bits < sign else sign - bits

    try:
        import mpmath  # optional: tells which side is correctly rounded
        mpmath.mp.prec = 120
    except ImportError:
        mpmath = None
    funcs = {"sinf": "sin", "sinf_t": "sin", "cosf_t": "cos", "expf": "exp"}
    stats = {}
    m, h = rows(mcu_path), rows(host_path)
    if len(m) != len(h) or not m:
        print(f"libm: outputs differ in length ({len(m)} vs {len(h)})")
        return 1
    for a, b in zip(m, h):
        if a[:3] != b[:3]:
            print("libm: arguments differ:", a, b)
            return 1
        name = a[0]
        s = stats.setdefault(name, {"n": 0, "diff": 0, "max": 0, "float_diff": 0, "cr_mcu": 0, "cr_host": 0})
        s["n"] += 1
        if name in funcs:
            ua, ub = int(a[3], 16), int(b[3], 16)
            d = abs(ordered(ua, 32) - ordered(ub, 32))
            if mpmath is not None:
                x = struct.unpack("<f", struct.pack("<I", int(a[2], 16)))[0]
                ref = struct.unpack("<I", struct.pack("<f", float(getattr(mpmath, funcs[name])(mpmath.mpf(x)))))[0]
                s["cr_mcu"] += ua == ref
                s["cr_host"] += ub == ref
        else:  # double exp/expm1 at set-up, then rounded to float
            d = abs(ordered(int(a[3], 16), 64) - ordered(int(b[3], 16), 64))
            s["float_diff"] += a[4] != b[4]
        s["diff"] += d != 0
        s["max"] = max(s["max"], d)
    print("libm: newlib (MCU) vs glibc (host) on the scenario's argument ranges")
    for name, s in stats.items():
        line = f"  {name:<7} {s['diff']:>5}/{s['n']} results differ (max {s['max']} ulp)"
        if name in funcs and mpmath is not None:
            line += f"; correctly rounded: newlib {s['cr_mcu']}/{s['n']}, glibc {s['cr_host']}/{s['n']}"
        if name not in funcs:
            line += f" in double; after rounding to float {s['float_diff']} differ"
        print(line)
    return 0


def compare_values(mcu: dict, host: dict, tolerances: dict, strict: bool) -> list[str]:
    """Prints each value of ``tolerances`` on both sides and returns the problems: equal text when
    ``strict``, else within the (``abs``/``rel``, bound) tolerance."""
    problems = []
    for key, (kind, bound) in tolerances.items():
        if key not in mcu or key not in host:
            problems.append(f"{key} missing")
            continue
        a, b = as_float(mcu[key]), as_float(host[key])
        diff = abs(a - b)
        limit = bound if kind == "abs" else bound * abs(b)
        ok = mcu[key] == host[key] if strict else (math.isfinite(diff) and diff <= limit)
        tol = "exact" if strict else f"{kind} {bound:g}"
        print(f"{key:<20} {a:>16.9g} {b:>16.9g} {diff:>10.3g}  {tol}{'' if ok else '  <-- FAIL'}")
        if not ok:
            problems.append(f"{key}: |{a!r} - {b!r}| = {diff:g} beyond {tol}")
    return problems


def main(argv):
    if len(argv) >= 4 and argv[1] == "demo":
        return demo(argv[2], argv[3], "--exact" in argv[4:])
    if len(argv) == 4 and argv[1] == "online":
        return online(argv[2], argv[3])
    if len(argv) == 4 and argv[1] == "libm":
        return libm(argv[2], argv[3])
    print(__doc__)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv))
