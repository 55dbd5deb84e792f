"""CLI start-up against ``python -c "import numpy"`` (issue 25: target ratio <= 1.5).

Each command runs N times as a fresh subprocess (in turn: numpy, --help, info, so that a load
change on the machine hits all three alike); the median wall time of each and the ratios to
numpy's median are printed (--json: one object).

    PYTHONPATH=. python benchmarks/bench_startup.py            # N = 21, logs/emps.mcap
    PYTHONPATH=. python benchmarks/bench_startup.py --runs 41 --log logs/drive-10khz.mcap

``servo-cli`` is ``python -m servo_cli`` here (the entry point script of an install runs the
same code: ``servo_cli.cli.app:main``, after importing the package).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _time(argv: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, env=env, cwd=ROOT, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=21)
    parser.add_argument("--log", default="logs/emps.mcap")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    env = dict(os.environ)
    env["PYTHONPATH"] = ROOT + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    py = sys.executable
    commands = {
        "import numpy": [py, "-c", "import numpy"],
        "servo-cli --help": [py, "-m", "servo_cli", "--help"],
        f"servo-cli info {args.log}": [py, "-m", "servo_cli", "info", args.log],
    }
    for argv in commands.values():  # warm the page cache and the .pyc files
        _time(argv, env)
    times: dict[str, list[float]] = {name: [] for name in commands}
    for _ in range(args.runs):
        for name, argv in commands.items():
            times[name].append(_time(argv, env))
    medians = {name: statistics.median(t) for name, t in times.items()}
    base = medians["import numpy"]
    doc = {"runs": args.runs, "python": sys.version.split()[0],
           "median_s": medians, "ratio_to_numpy": {name: m / base for name, m in medians.items()}}
    if args.json:
        print(json.dumps(doc))
        return
    print(f"{args.runs} runs each, median wall time (python {doc['python']}, {os.cpu_count()} CPUs)")
    for name, m in medians.items():
        print(f"  {name:<40} {m * 1e3:8.1f} ms   {m / base:5.2f} x numpy")


if __name__ == "__main__":
    main()
