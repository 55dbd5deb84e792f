"""Output-error refinement of an identified model (``servo-cli identify --refine output-error``).

Starts from the equation-error estimate (the model of ``identify``) and minimises a simulation
error with :func:`scipy.optimize.least_squares` over the physical parameters, the residual
computed by the twin's batch kernels (:class:`servo_cli._core.AxisTwin`):

- ``closed-loop output error`` (the DIDIM idea), when the log has a reference and the drive's
  loop (``reference_topic``, ``loop_controller``): the force the simulated loop needs against
  the recorded one, ``gain voltage_sim - gain voltage``, over the whole run (the loop keeps the
  simulation near the recording, so no horizon is needed);
- ``open-loop multiple shooting`` otherwise: the position error of simulations over segments of
  ``horizon`` seconds, each from the measured position and a free initial velocity (a shooting
  node, fitted with the parameters; started from the slope of a quadratic fitted to the 11
  positions around the segment's start; ``jac_sparsity``: each node moves its segment only): the drift of an open-loop
  simulation is bounded by the horizon, so the cost stays smooth in the parameters.

The parameters (the model file's names), by friction kind: ``coulomb`` b, a, friction_coulomb,
offset (4); ``asymmetric`` b, friction_viscous_positive/negative, friction_coulomb_positive/negative
(5; a = -(Fv+ + Fv-)/2 and offset = (Fc+ - Fc-)/2, as identify writes them); ``stribeck`` b, a,
friction_coulomb, friction_static, stribeck_velocity, offset (6). A position force or ripple of the model is kept as identified (not refined).
Intervals: +-1.96 standard errors from the Jacobian J at the solution, by the cluster-robust
sandwich ``(J^T J)^-1 B (J^T J)^-1`` (:func:`cluster_robust_stderr`), the clusters the open loop's
segments (closed loop: blocks of ``horizon`` seconds): a simulation error is correlated along a
segment, so the textbook ``(J^T J)^-1 s^2``, which takes the residuals as independent, is too
narrow (by 6 to 29 times on EMPS, docs/twin.md).
"""
from __future__ import annotations

import copy
import time
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from servo_cli.common.errors import ServoCliError
from servo_cli.twin.twin import Recording, initial_velocity, twin_of_model

METHODS = ("output-error",)
#: Open loop: the segments' length [s].
HORIZON = 0.5


@dataclass(frozen=True)
class Refinement:
    method: str  # "closed-loop output error" or "open-loop multiple shooting (horizon H s)"
    names: tuple[str, ...]
    start: tuple[float, ...]
    values: tuple[float, ...]
    stderr: tuple[float, ...]
    cost_start: float  # rms residual at the start
    cost: float  # rms residual at the solution
    evaluations: int
    seconds: float
    model: dict  # the refined model (read_model's layout)

    def as_dict(self) -> dict[str, Any]:
        return {"method": self.method, "parameters": dict(zip(self.names, self.values)),
                "start": dict(zip(self.names, self.start)), "stderr": dict(zip(self.names, self.stderr)),
                "interval95": {n: [v - 1.96 * s, v + 1.96 * s] for n, v, s in zip(self.names, self.values, self.stderr)},
                "rms_residual_start": self.cost_start, "rms_residual": self.cost, "evaluations": self.evaluations,
                "seconds": self.seconds}


def _names_and_start(model: Mapping[str, Any]) -> tuple[str, tuple[str, ...], np.ndarray]:
    plant, info = model["plant"], model.get("identification", {})
    kind = info.get("friction", "stribeck")
    if kind == "coulomb":
        names = ("b", "a", "friction_coulomb", "offset")
        start = [plant["b"], plant["a"], plant.get("friction_coulomb", 0.0), info.get("offset", 0.0)]
    elif kind == "asymmetric":
        names = ("b", "friction_viscous_positive", "friction_viscous_negative", "friction_coulomb_positive",
                 "friction_coulomb_negative")
        start = [plant["b"], info["friction_viscous_positive"], info["friction_viscous_negative"],
                 info["friction_coulomb_positive"], info["friction_coulomb_negative"]]
    elif kind == "stribeck":
        names = ("b", "a", "friction_coulomb", "friction_static", "stribeck_velocity", "offset")
        fc = plant.get("friction_coulomb", 0.0)
        start = [plant["b"], plant["a"], fc, plant.get("friction_static", fc), plant.get("stribeck_velocity", 0.01),
                 info.get("offset", 0.0)]
    else:
        raise ServoCliError(f"--refine: friction {kind!r} is not refined (coulomb, asymmetric, stribeck)")
    return kind, names, np.asarray(start, dtype=np.float64)


def _model_of(model: Mapping[str, Any], kind: str, p: np.ndarray) -> dict:
    m = copy.deepcopy(dict(model))
    plant = dict(m["plant"])
    info = dict(m.get("identification", {}))
    plant["b"] = float(p[0])
    plant["friction_viscous"] = 0.0
    if kind == "asymmetric":
        plant["a"] = -0.5 * float(p[1] + p[2])
        info.update(friction_viscous_positive=float(p[1]), friction_viscous_negative=float(p[2]),
                    friction_coulomb_positive=float(p[3]), friction_coulomb_negative=float(p[4]),
                    offset=0.5 * float(p[3] - p[4]))
    else:
        plant["a"] = float(p[1])
        plant["friction_coulomb"] = float(p[2])
        if kind == "stribeck":
            plant["friction_static"] = float(p[3])
            plant["stribeck_velocity"] = float(p[4])
            info["offset"] = float(p[5])
        else:
            plant["friction_static"] = float(p[2])
            info["offset"] = float(p[3])
    m["plant"], m["identification"] = plant, info
    return m


def _velocity_at(t: np.ndarray, x: np.ndarray, i: int, half: int = 5) -> float:
    """The slope at sample ``i`` of a quadratic fitted to the 2 half + 1 positions around it."""
    lo = max(0, min(i - half, x.size - 2 * half - 1))
    hi = min(x.size, lo + 2 * half + 1)
    c = np.polyfit(t[lo:hi] - t[i], x[lo:hi], 2)
    return float(c[-2])


def refine_output_error(recording: Recording, model: Mapping[str, Any], where: str, horizon: float = HORIZON,
                        substeps: int = 1, loop: str = "auto") -> Refinement:
    """The refined model (see the module notes); ``where`` names the model in errors; ``loop``:
    ``auto`` (closed where the log has a reference and loop gains), ``open`` or ``closed``."""
    from scipy.optimize import least_squares

    kind, names, p0 = _names_and_start(model)
    r = recording
    t = (r.time_ns - r.time_ns[0]) * 1e-9
    dt = np.diff(r.time_ns) * 1e-9
    u = r.voltage_gain * r.voltage
    has_loop = r.reference is not None and r.loop is not None and r.loop["controller"] == "pp-cascade"
    if loop == "closed" and not has_loop:
        raise ServoCliError(f"{r.path}: no reference topic and loop gains for the closed-loop output error")
    if loop not in ("auto", "open", "closed"):
        raise ServoCliError(f"refinement loop {loop!r}: expected auto, open or closed")
    closed = has_loop and loop != "open"
    lower = np.full(p0.size, -np.inf)
    lower[0] = 1e-9 * abs(p0[0])  # b > 0
    if kind == "stribeck":
        lower[4] = 1e-9
    if kind == "asymmetric":
        lower[3] = lower[4] = 0.0
    else:
        lower[2] = 0.0
    p0 = np.maximum(p0, lower)

    if closed:
        method = "closed-loop output error"
        x0, v0 = float(r.position[0]), initial_velocity(t, r.position)

        def residual(p):
            tw = twin_of_model(_model_of(model, kind, p), where, substeps)
            _, _, volts = tw.simulate_pp(x0, v0, r.reference, dt, r.loop["kp"], r.loop["kv"], r.voltage_gain,
                                         r.injection)
            return r.voltage_gain * volts - u
    else:
        h = max(int(round(horizon / float(np.median(dt)))), 20)
        starts = np.arange(0, r.position.size - 20, h)
        if not len(starts):
            raise ServoCliError(f"{r.path}: too short for a horizon of {horizon:g} s")
        method = f"open-loop multiple shooting (segments of {horizon:g} s, {len(starts)} segments)"
        segs = [(int(s), int(min(s + h, r.position.size - 1))) for s in starts]
        v_start = np.array([_velocity_at(t, r.position, s) for s, _ in segs])
        m = p0.size

        def residual(q):
            tw = twin_of_model(_model_of(model, kind, q[:m]), where, substeps)
            out = []
            for j, (s, e) in enumerate(segs):
                xs, _ = tw.simulate_open(float(r.position[s]), float(q[m + j]), u[s:e + 1], dt[s:e])
                out.append(xs - r.position[s:e + 1])
            return np.concatenate(out)

    clock = time.perf_counter()
    n_phys = p0.size
    q0, q_lower, sparsity = p0, lower, None
    if not closed:  # the segments' initial velocities are shooting nodes, free: each moves its own segment only
        q0 = np.concatenate([p0, v_start])
        q_lower = np.concatenate([lower, np.full(v_start.size, -np.inf)])
        rows = np.concatenate([[j] * (e + 1 - s) for j, (s, e) in enumerate(segs)])
        sparsity = np.zeros((rows.size, q0.size), dtype=np.int8)
        sparsity[:, :n_phys] = 1
        sparsity[np.arange(rows.size), n_phys + rows] = 1
    f0 = residual(q0)
    scale = np.concatenate([np.maximum(np.abs(p0), 1e-3), np.full(q0.size - n_phys, 1e-2)])
    sol = least_squares(residual, q0, bounds=(q_lower, np.full(q0.size, np.inf)), x_scale=scale, diff_step=1e-6,
                        jac_sparsity=sparsity, method="trf")
    seconds = time.perf_counter() - clock
    jac = sol.jac.toarray() if hasattr(sol.jac, "toarray") else np.asarray(sol.jac)
    if closed:
        per = max(int(round(horizon / float(np.median(dt)))), 20)
        clusters = [(s, min(s + per, sol.fun.size)) for s in range(0, sol.fun.size, per)]
    else:
        bounds = np.cumsum([0] + [e + 1 - s for s, e in segs])
        clusters = list(zip(bounds[:-1], bounds[1:]))
    stderr = cluster_robust_stderr(jac, sol.fun, clusters)[:n_phys]
    p = sol.x[:n_phys]
    return Refinement(method, names, tuple(map(float, p0)), tuple(map(float, p)), tuple(map(float, stderr)),
                      float(np.sqrt(np.mean(f0 ** 2))), float(np.sqrt(np.mean(sol.fun ** 2))), int(sol.nfev), seconds,
                      _model_of(model, kind, p))


def cluster_robust_stderr(jac: np.ndarray, residual: np.ndarray, clusters) -> np.ndarray:
    """Standard errors of a least-squares solution from the sandwich ``A^-1 B A^-1`` with
    ``A = J^T J`` and ``B = G/(G-1) sum_c J_c^T r_c r_c^T J_c`` over the G row ranges
    ``clusters`` ((start, stop) pairs): residuals may be correlated within a cluster (a
    simulation's error is, along a segment), not between clusters. Inf where A is singular."""
    a = jac.T @ jac
    try:
        a_inv = np.linalg.inv(a)
    except np.linalg.LinAlgError:
        return np.full(jac.shape[1], np.inf)
    scores = np.array([jac[s:e].T @ residual[s:e] for s, e in clusters])
    g = len(clusters)
    b = scores.T @ scores * (g / max(g - 1, 1))
    cov = a_inv @ b @ a_inv
    return np.sqrt(np.maximum(np.diag(cov), 0.0))


def refine_model_text(log: str, text: str, where: str, method: str = "output-error",
                      loop: str = "auto") -> tuple[str, Refinement]:
    """``identify --refine output-error``: the model file ``text`` (of identify, for ``log``)
    refined on ``log``, as a model file's text with the refinement in ``[identification]``
    (``refine`` = the method, ``refine_rms_residual_start``, ``refine_rms_residual``, and the
    tables ``refine_stderr``, ``refine_interval95``; the equation-error ``stderr`` and
    intervals are those of the start)."""
    import tomllib

    from servo_cli.common.model_file import INFO_TABLE, PLANT_TABLE, model_toml
    from servo_cli.common.position_force import TABLE as PF_TABLE, from_toml
    from servo_cli.common.units import units_of_metadata
    from servo_cli.identify.model_output import comments
    from servo_cli.twin.twin import read_recording

    if method not in METHODS:
        raise ServoCliError(f"--refine {method!r}: expected {', '.join(METHODS)}")
    data = tomllib.loads(text)
    model = {PLANT_TABLE: {k: float(v) for k, v in data[PLANT_TABLE].items()}, INFO_TABLE: data.get(INFO_TABLE, {}),
             PF_TABLE: from_toml(data[PF_TABLE], where) if PF_TABLE in data else ()}
    recording = read_recording(log)
    r = refine_output_error(recording, model, where, loop=loop)
    d = r.as_dict()
    info = dict(r.model[INFO_TABLE])
    info.update(refine=r.method, refine_rms_residual_start=r.cost_start, refine_rms_residual=r.cost,
                refine_stderr=dict(d["stderr"]), refine_interval95={k: list(v) for k, v in d["interval95"].items()})
    units = units_of_metadata(recording.metadata)
    header = "\n".join(line[2:] if line.startswith("# ") else line.lstrip("#")
                       for line in text.splitlines() if line.startswith("#"))
    header += f"\nRefined by --refine output-error: {r.method}."
    out = model_toml(r.model[PLANT_TABLE], info, comments(units), header, position_force=tuple(model[PF_TABLE]),
                     units=(units.position, units.force))
    return out, r
