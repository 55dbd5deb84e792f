"""Parameter sweeps: a scenario (or a log's replay) run over a grid of parameters, in parallel.

Each grid point is one task, a whole run (a closed-loop simulation, or a replay of the log),
run by :mod:`.parallel`; it returns per estimator the scores of :func:`.tuning.score` (rms and
max of ``F - F_hat``, noise, lag, lag error) and, for a simulation, the tracking rms.

Grids (:func:`parse_grid`): ``A:B:Nlog`` (N values, log-spaced from A to B, A, B > 0),
``A:B:Nlin`` or ``A:B:N`` (linear), ``V1,V2,...`` (a list), ``V`` (one value: a setting, not a
dimension). Several swept parameters make the Cartesian product, the last one varying fastest.

Tie (default on): a given ``k`` sets ``L = 1/k``, ``p = 1/k`` and ``smo_k = k`` too, unless
those are given themselves: all four estimators then have the same bandwidth at each point (as
the defaults do), and an error-versus-k curve is drawn for each.
"""
from __future__ import annotations

import itertools
import json
import math
import os
import re
from dataclasses import dataclass, field, fields, replace
from typing import Any, Callable, Mapping

import numpy as np

from servo_cli.common import strict_json
from servo_cli.common.redact import redact
from servo_cli.tune import k_model as tuning
from servo_cli.common.errors import ServoCliError
from servo_cli.common.parallel import ParallelOptions, RunInfo, run_tasks
from servo_cli.sim.scenario import Scenario, parameter_names
from servo_cli.sim.simulation import ESTIMATORS

#: Parameters a replay sweep may vary (the plant model and the estimators').
REPLAY_PARAMETERS = ("a", "b", "k", "p", "L", "sigma", "smo_k")
#: Parameters that follow k when tied, and how.
TIED = {"L": ("1/k", lambda k: 1.0 / k), "p": ("1/k", lambda k: 1.0 / k), "smo_k": ("k", lambda k: k)}


class GridError(ValueError):
    """A grid that does not parse (the message says why and how to write one)."""


@dataclass(frozen=True)
class Grid:
    """The values of one parameter: ``spacing`` is ``log``, ``lin`` or ``list``."""

    values: tuple
    spacing: str
    text: str

    @property
    def swept(self) -> bool:
        return len(self.values) > 1


_RANGE = re.compile(r"^\s*([^:]+):([^:]+):\s*([0-9]+)\s*(log|lin)?\s*$")


def parameter_kind(name: str) -> type:
    """``float``, ``int`` or ``str``: the type of a scenario parameter."""
    for f in fields(Scenario):
        if f.name == name:
            return type(getattr(Scenario(), name))
    return float


def parse_grid(text: str, *, numeric: bool = True) -> Grid:
    """``A:B:Nlog``, ``A:B:Nlin`` (or ``A:B:N``), ``V1,V2,...`` or ``V``."""
    text = str(text).strip()
    if not text:
        raise GridError("empty grid: give A:B:Nlog, A:B:Nlin, a list V1,V2,... or a value")
    if ":" in text:
        if not numeric:
            raise GridError(f"{text!r}: a text parameter takes a list V1,V2,..., not a range")
        m = _RANGE.match(text)
        if m is None:
            raise GridError(f"{text!r}: expected A:B:Nlog or A:B:Nlin (e.g. 1e-4:1e-2:20log)")
        a, b = _number(m.group(1), text), _number(m.group(2), text)
        n, spacing = int(m.group(3)), m.group(4) or "lin"
        if n < 2:
            raise GridError(f"{text!r}: N must be an integer >= 2 (give one value for a single point)")
        if spacing == "log":
            if not (a > 0 and b > 0):
                raise GridError(f"{text!r}: a log grid needs A > 0 and B > 0")
            values = np.geomspace(a, b, n)
        else:
            values = np.linspace(a, b, n)
        if a == b:
            raise GridError(f"{text!r}: A and B are equal")
        return Grid(tuple(float(v) for v in values), spacing, text)
    items = [v.strip() for v in text.split(",")]
    if any(not v for v in items):
        raise GridError(f"{text!r}: empty item in the list")
    values = tuple(_number(v, text) for v in items) if numeric else tuple(items)
    if len(set(values)) != len(values):
        raise GridError(f"{text!r}: repeated value")
    return Grid(values, "list", text)


def _number(s: str, text: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise GridError(f"{text!r}: {s.strip()!r} is not a number") from None
    if not math.isfinite(v):
        raise GridError(f"{text!r}: {s.strip()!r} is not finite")
    return v


# ------------------------------------------------------------------------------------------
# What to sweep

@dataclass
class SweepSpec:
    """A sweep: over a scenario (``scenario``) or over a log's replay (``log``)."""

    grids: dict[str, Grid]
    scenario: Scenario | None = None
    log: str | None = None
    replay_options: Any = None  # ReplayOptions (replay mode)
    tie: bool = True
    estimators: tuple[str, ...] = ESTIMATORS
    t_min: float = 0.1
    encoder_resolution: float | None = None  # replay mode: q for the model (default: the log's)

    @property
    def mode(self) -> str:
        return "replay" if self.log is not None else "simulate"

    @property
    def swept(self) -> list[str]:
        return [n for n, g in self.grids.items() if g.swept]

    def allowed(self) -> list[str]:
        return list(REPLAY_PARAMETERS) if self.mode == "replay" else parameter_names()

    def validate_names(self) -> None:
        allowed = self.allowed()
        for name in self.grids:
            if name not in allowed:
                what = "a replay sweep" if self.mode == "replay" else "a scenario"
                raise GridError(f"unknown parameter {name!r} for {what}: choose from {', '.join(allowed)}")
        for e in self.estimators:
            if e not in ESTIMATORS:
                raise GridError(f"unknown estimator {e!r}: choose from {', '.join(ESTIMATORS)}")

    def tied(self) -> dict[str, str]:
        """Parameters that follow k, with their expression."""
        if not self.tie or "k" not in self.grids:
            return {}
        return {n: expr for n, (expr, _) in TIED.items() if n not in self.grids}

    def points(self) -> list[dict[str, Any]]:
        """Every grid point's parameters (the settings, the swept values and the tied ones)."""
        names = list(self.grids)
        tied = self.tied()
        out = []
        for combo in itertools.product(*(self.grids[n].values for n in names)):
            point = dict(zip(names, combo))
            for n in tied:
                point[n] = TIED[n][1](point["k"])
            out.append(point)
        return out


# ------------------------------------------------------------------------------------------
# One task: a whole run

@dataclass(frozen=True)
class PointTask:
    index: int
    parameters: dict
    estimators: tuple[str, ...]
    t_min: float
    scenario: Scenario | None = None
    log: str | None = None
    replay_options: Any = None


def run_point(task: PointTask) -> dict:
    """Runs one grid point (in a worker) and returns its scores (small, JSON-ready)."""
    if task.scenario is not None:
        from servo_cli.sim.simulation import simulate

        sc = task.scenario
        res = simulate(sc)
        time, force, dt = res.time, res.force, sc.dt
        params = {"k": sc.k, "L": sc.L, "p": sc.p, "smo_k": sc.smo_k}
        estimates = {e: res.signals[e] for e in task.estimators}
        window = time >= task.t_min
        tracking = float(np.sqrt(np.mean(res.tracking_error[window] ** 2))) if window.any() else float("nan")
        uio_form = "velocity"
    else:
        from servo_cli.replay.pipeline import replay

        r = replay(task.log, task.replay_options, keep=True)
        if r.signals is None or "truth" not in r.signals:
            raise ServoCliError(f"{task.log}: no true F to score the estimates against: give --truth TOPIC:FIELD")
        time, force, dt = r.signals["time"], r.signals["truth"], r.dt
        params = r.parameters
        estimates = {e: r.signals[e] for e in task.estimators}
        tracking = float("nan")
        uio_form = task.replay_options.uio_form
    scores = tuning.score_all(time, force, {e: (f, tuning.response_model(e, params, uio_form))
                                            for e, f in estimates.items()}, dt, task.t_min)
    return {"index": task.index, "tracking_rms": tracking, "estimators": scores}


# ------------------------------------------------------------------------------------------
# The result

@dataclass
class SweepResult:
    spec: SweepSpec
    source: str  # scenario name or log path
    points: list[dict]  # {"parameters": {...}, "tracking_rms": float, "estimators": {name: scores}}
    run: RunInfo
    best: dict[str, dict] = field(default_factory=dict)
    recommendations: list[dict] = field(default_factory=list)
    dt: float = float("nan")

    METRICS = ("rms", "max", "noise", "lag", "lag_error")

    def columns(self) -> list[str]:
        names = list(self.spec.grids) + list(self.spec.tied())
        return names

    def rows(self) -> list[dict]:
        """Long format: one row per point and estimator."""
        out = []
        for i, p in enumerate(self.points):
            for e, s in p["estimators"].items():
                row = {"point": i, **{n: p["parameters"][n] for n in self.columns()}, "estimator": e,
                       **{m: s[m] for m in self.METRICS}}
                if self.spec.mode == "simulate":
                    row["tracking_rms"] = p["tracking_rms"]
                out.append(row)
        return out

    def as_dict(self) -> dict:
        return _clean({
            "mode": self.spec.mode,
            "source": redact(self.source),
            "grid": {n: {"values": list(g.values), "spacing": g.spacing, "text": g.text} for n, g in self.spec.grids.items()},
            "swept": self.spec.swept,
            "tied": self.spec.tied(),
            "estimators": list(self.spec.estimators),
            "t_min": self.spec.t_min,
            "definitions": DEFINITIONS,
            "points": self.points,
            "best": self.best,
            "recommendations": self.recommendations,
            "run": self.run.as_dict(),
        })

    def write(self, path: str) -> None:
        """``.csv`` (the long-format rows) or ``.json`` (:meth:`as_dict`), by extension; written
        atomically (a local path or a URL)."""
        from servo_cli.common.outputs import atomic_file

        ext = os.path.splitext(path)[1].lower()
        if ext not in (".json", ".csv"):
            raise ServoCliError(f"{path}: unknown output type {ext or '(none)'!r}: use .csv or .json")
        with atomic_file(path, "w") as f:
            if ext == ".json":
                f.write(strict_json.dumps(self.as_dict(), indent=1))
                f.write("\n")
            else:
                rows = self.rows()
                cols = list(rows[0]) if rows else []
                f.write(",".join(cols) + "\n")
                for row in rows:
                    f.write(",".join(_csv(row[c]) for c in cols) + "\n")


DEFINITIONS = {
    "rms": "rms of F - F_hat over t >= t_min [N]",
    "max": "max |F - F_hat| over t >= t_min [N]",
    "noise": "rms of F_hat - H F over t >= t_min, H the estimator's nominal response [N]",
    "lag": "delay tau minimising the mean square of F_hat(t) - F(t - tau) over t >= t_min [s]",
    "lag_error": "rms of F - H F over t >= t_min: the error of a noiseless estimator [N]",
    "tracking_rms": "rms of x1 - x1d over t >= t_min [m]",
}


def output_kind(path: str) -> str:
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".csv", ".json"):
        raise ServoCliError(f"{path}: unknown output type {ext or '(none)'!r}: use .csv or .json")
    return ext[1:]


def _csv(v: Any) -> str:
    if isinstance(v, float):
        return "" if not math.isfinite(v) else repr(v)
    s = str(v)
    return f'"{s}"' if "," in s else s


def _clean(obj: Any) -> Any:
    """JSON-ready: non-finite floats become None, numpy scalars plain numbers."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


# ------------------------------------------------------------------------------------------
# Running a sweep

def build_tasks(spec: SweepSpec) -> tuple[list[PointTask], list[dict]]:
    """The tasks, each point validated here (a bad point is an error naming it)."""
    spec.validate_names()
    points = spec.points()
    tasks = []
    for i, point in enumerate(points):
        if spec.mode == "simulate":
            try:
                sc = Scenario.from_mapping(point, spec.scenario)
                sc.validate()
            except ValueError as exc:
                raise ServoCliError(f"grid point {_describe(point)}: {exc}") from None
            tasks.append(PointTask(i, point, spec.estimators, spec.t_min, scenario=sc))
        else:
            opts = spec.replay_options
            pars = replace(opts.parameters, **point)
            tasks.append(PointTask(i, point, spec.estimators, spec.t_min, log=spec.log,
                                   replay_options=replace(opts, parameters=pars, estimators=spec.estimators)))
    return tasks, points


def _describe(point: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in point.items())


def sweep(spec: SweepSpec, parallel: ParallelOptions | None = None, *,
          on_done: Callable[[int], None] | None = None, recommend: bool = True) -> SweepResult:
    """Runs every grid point (in parallel) and finds the best point per estimator and, when a
    linear estimator's time constant is swept, the model's recommendation."""
    tasks, points = build_tasks(spec)
    if spec.mode == "replay":
        _check_replay_point(spec, tasks[0])
    results, info = run_tasks(run_point, tasks, parallel, on_done=on_done)
    out_points = [{"parameters": p, "tracking_rms": r["tracking_rms"], "estimators": r["estimators"]}
                  for p, r in zip(points, results)]
    source = spec.scenario.name if spec.mode == "simulate" else spec.log
    result = SweepResult(spec, source, out_points, info)
    result.best = _best(spec, out_points)
    if recommend:
        result.recommendations = _recommendations(spec, result)
    return result


def _check_replay_point(spec: SweepSpec, task: PointTask) -> None:
    """Catches a log without truth (or an option problem) once, before farming out."""
    from servo_cli.log import LogReader
    from servo_cli.replay.pipeline import resolve

    with LogReader(spec.log) as reader:
        _, _, truth, _ = resolve(reader, task.replay_options)
    if truth is None:
        raise ServoCliError(f"{spec.log}: the log has no true F (no truth_topic in its metadata) to score the "
                            f"estimates against: give --truth TOPIC:FIELD")


def _best(spec: SweepSpec, points: list[dict]) -> dict[str, dict]:
    best: dict[str, dict] = {}
    swept = spec.swept
    for e in spec.estimators:
        rms = np.array([p["estimators"][e]["rms"] for p in points], dtype=float)
        if not np.isfinite(rms).any():
            continue
        i = int(np.nanargmin(rms))
        entry = {"point": i, "parameters": {n: points[i]["parameters"][n] for n in swept}, "rms": float(rms[i]),
                 "at_edge": False}
        if len(swept) == 1:
            g = spec.grids[swept[0]]
            x = np.array(g.values, dtype=float)
            entry["at_edge"] = i in (0, len(x) - 1)
            entry["refined"] = _parabola(x, rms, i, g.spacing == "log")
        best[e] = entry
    return best


def _parabola(x: np.ndarray, y: np.ndarray, i: int, log: bool) -> float | None:
    """Vertex of the parabola through the best point and its neighbours (in log x for log grids)."""
    if not (0 < i < len(x) - 1) or not isinstance(x[0], (float, np.floating)):
        return None
    order = np.argsort(x)
    if not np.array_equal(order, np.arange(len(x))):
        return None
    u = np.log(x[i - 1:i + 2]) if log else x[i - 1:i + 2]
    c = np.polyfit(u - u[1], y[i - 1:i + 2], 2)
    if c[0] <= 0:
        return None
    v = -c[1] / (2 * c[0]) + u[1]
    return float(np.exp(v) if log else v)


def reference_truth(spec: SweepSpec, extra: Mapping[str, Any] | None = None) -> tuning.Truth:
    """The truth of the base setting (the scenario, or the log replayed at its parameters),
    with ``extra`` parameters on top."""
    settings = {**_settings(spec), **(extra or {})}
    if spec.mode == "simulate":
        from servo_cli.sim.simulation import simulate

        sc = Scenario.from_mapping(settings, spec.scenario)
        res = simulate(sc)
        q = sc.encoder_resolution if sc.measurement == "encoder" else 0.0
        params = {"a": sc.a, "b": sc.b, "k": sc.k, "p": sc.p, "L": sc.L, "smo_k": sc.smo_k}
        return tuning.Truth(res.time, res.force, sc.dt, spec.t_min, q, "velocity", params)
    from servo_cli.replay.pipeline import replay

    opts = spec.replay_options
    opts = replace(opts, parameters=replace(opts.parameters, **settings), estimators=spec.estimators)
    r = replay(spec.log, opts, keep=True)
    q = spec.encoder_resolution
    if q is None:
        q = log_encoder_resolution(spec.log)
    if q is None:
        q = smallest_step(r.signals["position"])
    return tuning.Truth(r.signals["time"], r.signals["truth"], r.dt, spec.t_min, float(q), opts.uio_form,
                        dict(r.parameters))


def _settings(spec: SweepSpec) -> dict[str, Any]:
    """The grid's single values, with what follows a single k when tied."""
    out = {n: g.values[0] for n, g in spec.grids.items() if not g.swept}
    if "k" in out:
        for n in spec.tied():
            out[n] = TIED[n][1](out["k"])
    return out


def log_encoder_resolution(path: str) -> float | None:
    """The encoder resolution a log's metadata states (``encoder_resolution``, or the
    simulated scenario's when it measured with an encoder)."""
    from servo_cli.log import LogReader, topics
    from servo_cli.log.position_noise import stated_resolution

    with LogReader(path) as reader:
        meta = reader.metadata.get(topics.METADATA_NAME, {})
    return stated_resolution(meta)


def smallest_step(position: np.ndarray) -> float:
    """The smallest non-zero position step: an encoder's resolution when the axis creeps."""
    d = np.abs(np.diff(np.asarray(position, dtype=float)))
    d = d[d > 0]
    return float(d.min()) if d.size else 0.0


#: At most this many groups (values of the other swept parameters) get a recommendation.
MAX_RECOMMENDATION_GROUPS = 12


def _recommendations(spec: SweepSpec, result: SweepResult) -> list[dict]:
    """The model's optimum for each linear estimator whose time constant (k, or L, p) is swept,
    for each combination of the other swept parameters (e.g. each encoder resolution)."""
    name = next((n for n in spec.swept if n in ("k", "L", "p")), None)
    if name is None:
        return []
    others = [n for n in spec.swept if n != name]
    todo = _estimators_tuned_by(spec, name)
    groups = _point_groups(result, others)
    if not todo or len(groups) > MAX_RECOMMENDATION_GROUPS:
        return []
    out = []
    for key, members in groups.items():
        group = dict(zip(others, key))
        truth = reference_truth(spec, group)
        out.extend(_recommendation(spec, result, truth, est, name, group, members) for est in todo)
    return out


def _estimators_tuned_by(spec: SweepSpec, name: str) -> list[str]:
    """The linear estimators (UIO, NDO, ESO) of the sweep whose time constant is ``name``, or is
    tied to ``k`` when ``name`` is ``k``."""
    tied = spec.tied()
    todo = []
    for est in ("uio", "ndo", "eso"):
        pname = tuning.TIME_CONSTANT[est][0]
        if est in spec.estimators and (name == pname or (name == "k" and pname in tied)):
            todo.append(est)
    return todo


def _point_groups(result: SweepResult, others: list[str]) -> dict[tuple, list[int]]:
    """The indices of the points, grouped by the values of the parameters ``others``."""
    groups: dict[tuple, list[int]] = {}
    for i, p in enumerate(result.points):
        groups.setdefault(tuple(p["parameters"][n] for n in others), []).append(i)
    return groups


def _recommendation(spec: SweepSpec, result: SweepResult, truth, est: str, name: str, group: dict,
                    members: list[int]) -> dict:
    """The model's optimum (``tuning.recommend``) of one estimator on one group of points, with
    the sweep's own best point beside it."""
    pname = tuning.TIME_CONSTANT[est][0]
    values = [result.points[i]["parameters"][pname] for i in members]
    taus = values if pname == "k" else [1.0 / v for v in values]
    rec = tuning.recommend(truth, est, taus)
    rec["swept"] = name
    rec["group"] = group
    rec["swept_star"] = rec["tau_star"] if name == "k" else rec["value_star"]
    rec["sweep_best"] = _sweep_best(spec, result, est, name, members)
    return rec


def _sweep_best(spec: SweepSpec, result: SweepResult, est: str, name: str, members: list[int]) -> dict:
    """The point of least rms among ``members``, whether it is at the grid's edge, and the
    minimum refined by a parabola through it and its neighbours."""
    rms = [result.points[i]["estimators"][est]["rms"] for i in members]
    j = int(np.nanargmin(rms))
    xs = np.array([result.points[i]["parameters"][name] for i in members], dtype=float)
    best = {"point": members[j], "parameters": {name: float(xs[j])}, "rms": float(rms[j]),
            "at_edge": j in (0, len(xs) - 1)}
    best["refined"] = _parabola(xs, np.array(rms, dtype=float), j, spec.grids[name].spacing == "log")
    return best
