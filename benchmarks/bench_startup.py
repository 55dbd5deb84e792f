"""CLI start-up against ``python -c "import numpy"`` (issue 25: target ratio <= 1.5).

Each command runs N times as a fresh subprocess (in turn: numpy, --help, info, so that a load
change on the machine hits all three alike); the median wall time and the median CPU time
(user + system of the child) of each, and their ratios to numpy's, are printed (--json: one
object).

    PYTHONPATH=. python benchmarks/bench_startup.py            # N = 21, logs/emps.mcap
    PYTHONPATH=. python benchmarks/bench_startup.py --runs 41 --log logs/drive-10khz.mcap

``servo-cli`` is ``python -m servo_cli`` here (the entry point script of an install runs the
same code: ``servo_cli.cli.app:main``, after importing the package).

Bytecode: an installed package has its ``.pyc`` files (pip compiles them on install), as numpy
has. So the children run with bytecode caching on (``PYTHONDONTWRITEBYTECODE`` removed from
their environment) and the source tree's ``.pyc`` in a temporary ``PYTHONPYCACHEPREFIX``,
written by the warm-up run. ``--no-bytecode`` keeps the caller's environment instead (with
``PYTHONDONTWRITEBYTECODE=1`` every servo_cli module is compiled from source at each run,
which numpy, installed, never is).
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _cpu() -> float:
    use = resource.getrusage(resource.RUSAGE_CHILDREN)
    return use.ru_utime + use.ru_stime


def _time(argv: list[str], env: dict) -> tuple[float, float]:
    """(wall, CPU) seconds of one run; the CPU time (user + system of the child) is less
    sensitive than the wall time to other work on the machine."""
    c0, t0 = _cpu(), time.perf_counter()
    subprocess.run(argv, env=env, cwd=ROOT, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0, _cpu() - c0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=21)
    parser.add_argument("--log", default="logs/emps.mcap")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--no-bytecode", action="store_true",
                        help="keep the environment's bytecode setting (see the module notes)")
    args = parser.parse_args()
    env = dict(os.environ)
    if not args.no_bytecode:
        import tempfile

        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = tempfile.mkdtemp(prefix="servo_startup_pyc_")
    env["PYTHONPATH"] = ROOT + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    py = sys.executable
    commands = {
        "import numpy": [py, "-c", "import numpy"],
        "servo-cli --help": [py, "-m", "servo_cli", "--help"],
        f"servo-cli info {args.log}": [py, "-m", "servo_cli", "info", args.log],
    }
    for argv in commands.values():  # warm the page cache and the .pyc files
        _time(argv, env)
    times: dict[str, list[tuple[float, float]]] = {name: [] for name in commands}
    for _ in range(args.runs):
        for name, argv in commands.items():
            times[name].append(_time(argv, env))
    wall = {name: statistics.median(w for w, _ in t) for name, t in times.items()}
    cpu = {name: statistics.median(c for _, c in t) for name, t in times.items()}
    doc = {"runs": args.runs, "python": sys.version.split()[0], "load_average": os.getloadavg(),
           "bytecode": not args.no_bytecode,
           "median_wall_s": wall, "median_cpu_s": cpu,
           "wall_ratio_to_numpy": {name: m / wall["import numpy"] for name, m in wall.items()},
           "cpu_ratio_to_numpy": {name: m / cpu["import numpy"] for name, m in cpu.items()}}
    if args.json:
        print(json.dumps(doc))
        return
    print(f"{args.runs} runs each, medians (python {doc['python']}, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.2f} at the end, bytecode {'cached' if doc['bytecode'] else 'as the environment says'})")
    print(f"  {'':<40} {'wall':>9} {'ratio':>6}   {'CPU':>9} {'ratio':>6}")
    for name in commands:
        print(f"  {name:<40} {wall[name] * 1e3:6.1f} ms {wall[name] / wall['import numpy']:5.2f}x   "
              f"{cpu[name] * 1e3:6.1f} ms {cpu[name] / cpu['import numpy']:5.2f}x")


if __name__ == "__main__":
    main()
