"""docs/emps.md's twin tables: every model simulated on DATA_EMPS_PULSES, open loop and in the
drive's recorded loop (with its pulses), and the held-out halves of PULSES.

    python docs/scripts/emps_twin_table.py [--workdir DIR]

from the repository root (servo-cli importable). Prints Markdown tables; the model files and
logs stay in DIR (default: a temporary folder).
"""
from __future__ import annotations

import argparse
import contextlib
import io
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.io
from scipy.signal import butter, filtfilt

from servo_cli import cli
from servo_cli.common.model_file import read_model
from servo_cli.twin.twin import read_recording, run_twin

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "data" / "emps"


def _cli(*args: str) -> float:
    """Runs servo-cli quietly; the seconds it took."""
    clock = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        code = cli.main(list(args))
    if code != 0:
        raise SystemExit(f"servo-cli {' '.join(args)} failed ({code})")
    return time.perf_counter() - clock


def _row(label: str, model: Path, log: Path, loops=("open", "closed")) -> str:
    rec = read_recording(os.fspath(log))
    cells = []
    for loop in loops:
        r = run_twin(rec, read_model(os.fspath(model)), os.fspath(model), loop)
        cells += [f"{r.fit_percent:.2f}", f"{r.rmse * 1e3:.3f}", f"{r.force_relative_error:.4f}"]
    return f"| {label} | " + " | ".join(cells) + " |"


def plateau_forces() -> list[str]:
    """The force at constant velocity per speed and direction in both recordings (drive force
    gtau vir, both low-passed at 10 Hz forward-backward; |acceleration| < 5 mm/s^2)."""
    out = ["| speed [m/s] | DATA_EMPS force [N] | PULSES force [N] | PULSES - DATA_EMPS [N] |",
           "| ---: | ---: | ---: | ---: |"]
    levels = {}
    for name in ("DATA_EMPS", "DATA_EMPS_PULSES"):
        d = scipy.io.loadmat(DATA / f"{name}.mat")
        q, u = d["qm"].ravel(), d["vir"].ravel() * d["gtau"].item()
        b, a = butter(2, 10 * 2 * 1e-3)
        v = np.gradient(filtfilt(b, a, q), 1e-3)
        acc = np.gradient(v, 1e-3)
        uf = filtfilt(b, a, u)
        for level in (-0.125, -0.08, -0.04, 0.04, 0.08, 0.125):
            m = (np.abs(acc) < 0.005) & (np.abs(v - level) < 0.004)
            levels.setdefault(level, []).append(float(uf[m].mean()))
    for level, (f0, f1) in levels.items():
        out.append(f"| {level:+.3f} | {f0:.2f} | {f1:.2f} | {f1 - f0:+.2f} |")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workdir", default=None)
    args = parser.parse_args()
    work = Path(args.workdir or tempfile.mkdtemp(prefix="emps_twin_"))
    work.mkdir(parents=True, exist_ok=True)
    estimation = ROOT / "logs" / "emps.mcap"
    pulses = work / "pulses.mcap"
    _cli("import", os.fspath(DATA / "DATA_EMPS_PULSES.mat"), "--emps", "-o", os.fspath(pulses), "--force")

    head = ("| model (parameters) | open: fit [%] | open: RMSE [mm] | open: force rel. error | closed: fit [%] | "
            "closed: RMSE [mm] | closed: force rel. error |\n| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    print("Fitted on DATA_EMPS (logs/emps.mcap), simulated on DATA_EMPS_PULSES:\n")
    print(head)
    print(_row("published IDIM-LS, Coulomb + offset (4)", ROOT / "examples" / "emps" / "published.toml", pulses))
    counts = {"coulomb": 4, "asymmetric": 5, "stribeck": 6}
    for friction, n in counts.items():
        m = work / f"{friction}.toml"
        _cli("identify", os.fspath(estimation), "--friction", friction, "-o", os.fspath(m), "--force")
        print(_row(f"identified, `{friction}` ({n})", m, pulses))
        for loop, how in (("open", "open-loop multiple shooting"), ("closed", "closed-loop output error")):
            r = work / f"{friction}-{loop}.toml"
            seconds = _cli("identify", os.fspath(estimation), "--friction", friction, "--refine", "output-error",
                           "--refine-loop", loop, "-o", os.fspath(r), "--force")
            print(_row(f"refined, `{friction}`, {how} ({n}; {seconds:.1f} s)", r, pulses))
    m = work / "coulomb-pf.toml"
    _cli("identify", os.fspath(estimation), "--friction", "coulomb", "--position-force", "auto", "-o", os.fspath(m),
         "--force")
    print(_row("identified, `coulomb` + `--position-force auto` (7)", m, pulses))
    r = work / "coulomb-pf-open.toml"
    seconds = _cli("identify", os.fspath(estimation), "--friction", "coulomb", "--position-force", "auto", "--refine",
                   "output-error", "--refine-loop", "open", "-o", os.fspath(r), "--force")
    print(_row(f"the same, refined by open-loop multiple shooting (7; {seconds:.1f} s)", r, pulses))

    print("\nPULSES in two halves (0 to 12.42 s, 12.42 s to the end), fitted on one, simulated on the other:\n")
    halves = []
    for i, window in enumerate((("--end", "12.42"), ("--start", "12.42"))):
        h = work / f"pulses-half{i}.mcap"
        _cli("import", os.fspath(DATA / "DATA_EMPS_PULSES.mat"), "--emps", *window, "-o", os.fspath(h), "--force")
        halves.append(h)
    print(head)
    for friction, n in counts.items():
        for fit_on, test_on in ((0, 1), (1, 0)):
            e = work / f"half{fit_on}-{friction}.toml"
            _cli("identify", os.fspath(halves[fit_on]), "--friction", friction, "-o", os.fspath(e), "--force")
            print(_row(f"half {fit_on + 1} -> half {test_on + 1}: identified, `{friction}` ({n})", e, halves[test_on]))
            r = work / f"half{fit_on}-{friction}-open.toml"
            seconds = _cli("identify", os.fspath(halves[fit_on]), "--friction", friction, "--refine", "output-error",
                           "--refine-loop", "open", "-o", os.fspath(r), "--force")
            print(_row(f"half {fit_on + 1} -> half {test_on + 1}: refined, open-loop multiple shooting ({n}; "
                       f"{seconds:.1f} s)", r, halves[test_on]))
    print("\nThe force at constant velocity in the two recordings:\n")
    print("\n".join(plateau_forces()))


if __name__ == "__main__":
    main()
