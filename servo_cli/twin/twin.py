"""The digital twin: a model file's axis simulated against a recording (``servo-cli twin``).

The model (docs/identify.md) ``b x'' = a x' + u - F_f(x') - F_p(x)`` is simulated in C++
(:class:`servo_cli._core.AxisTwin`, ``cpp/include/servo_uio/axis_twin.hpp``: RK4 with the
input held over each of the log's own intervals, event-located reversals, stick at standstill)
from the log's first position and a velocity estimated from its first samples (the slope of a
quadratic fitted to the first 11 positions, at the first), either

- ``open`` loop: the recorded plant input ``u = voltage_gain voltage`` held over each interval;
- ``closed`` loop: the log's reference (``reference_topic``, ``/reference:position``) through the
  drive's recorded loop (``loop_controller = "pp-cascade"``: ``voltage = kv (kp (r - x) - x') + j``
  at each sample from the simulated state, ``u = voltage_gain voltage`` held; the EMPS drive; ``j``
  is the log's loop injection, ``loop_injection_topic``, a voltage the experiment added to the
  loop's output, e.g. the pulses of DATA_EMPS_PULSES; 0 without one);
  or, for a ``servo-cli simulate`` log (``source = "simulate"``, its ``parameters`` with k1, k2),
  the paper's tracking controller (22) (``controller.hpp``) with the scenario's a, b, k1, k2 and
  voltage limit, the reference of ``/reference`` (position, velocity, acceleration), and the
  compensation ``F_hat + F_ff`` of ``/control`` as recorded (an input: the estimator is not
  re-run on the simulated trajectory).

Metrics (:func:`metrics`):

- position fit ``100 (1 - ||y - y_sim|| / ||y - mean y||)`` [%] and RMSE over all samples;
- force relative error ``||u - u_sim|| / ||u||``: closed loop, ``u_sim`` is the simulated loop's
  force ``voltage_gain voltage_sim``; open loop (the simulation is driven by ``u`` itself),
  ``u_sim`` is the force the model needs to follow the *measured* trajectory,
  ``b x'' - a x' + F(x, x')`` with ``x'``, ``x''`` central differences of the measured position
  over +-5 samples (samples within 5 of either end left out): the inverse model's error.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from servo_cli import _core
from servo_cli.common.errors import ServoCliError
from servo_cli.common.model_file import read_model
from servo_cli.common.model_force import model_force
from servo_cli.common.units import AxisUnits, units_of_metadata
from servo_cli.log import topics
from servo_cli.log.reader import LogReader
from servo_cli.log.schema import MessageSchema

LOOPS = ("open", "closed")
#: The ``/twin`` topic of ``-o``: the simulated position, velocity and plant input.
TWIN_TOPIC = "/twin"
TWIN_SAMPLE = MessageSchema("servo_uio/msg/TwinSample", [("position", "float64"), ("velocity", "float64"),
                                                                ("force", "float64")])
#: Half-width [samples] of the central differences of the open-loop force error.
DIFFERENCE_HALF_WIDTH = 5
#: RK4 steps per interval.
SUBSTEPS = 4


@dataclass(frozen=True)
class Recording:
    """What the twin needs from a log."""

    path: str
    time_ns: np.ndarray
    position: np.ndarray
    voltage: np.ndarray
    voltage_gain: float
    reference: np.ndarray | None
    loop: dict | None  # {"controller": .., "kp": .., "kv": ..}
    metadata: dict
    units: AxisUnits
    drive: dict = field(repr=False, default_factory=dict)  # the /drive arrays, as read
    injection: np.ndarray | None = None  # a voltage added to the loop's output (loop_injection_topic)


@dataclass(frozen=True)
class TwinResult:
    """A twin run: the simulated signals and the metrics."""

    loop: str
    time_ns: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    force: np.ndarray  # the simulated plant input (open loop: the recorded one)
    measured_force: np.ndarray  # voltage_gain * the recorded voltage
    model_force: np.ndarray  # the force compared: closed loop = force; open loop: the inverse model's
    force_mask: np.ndarray  # the samples of the force error
    fit_percent: float
    rmse: float
    force_relative_error: float
    units: AxisUnits

    def summary(self) -> dict[str, Any]:
        """The ``--json`` document."""
        u = self.units
        how = ("the loop's simulated force voltage_gain * voltage_sim against the recorded one" if self.loop == "closed"
               else "the inverse model b x'' - a x' + F(x, x') on the measured position (central differences over "
                    f"+-{DIFFERENCE_HALF_WIDTH} samples) against the recorded force")
        return {"loop": self.loop, "samples": int(self.position.size),
                "position": {"fit_percent": self.fit_percent, "rmse": self.rmse, "unit": u.position},
                "force": {"relative_error": self.force_relative_error, "unit": u.force, "compared": how},
                "units": u.as_dict()}


def fit_percent(measured: np.ndarray, simulated: np.ndarray) -> float:
    """``100 (1 - ||y - y_sim|| / ||y - mean y||)``."""
    y = np.asarray(measured, dtype=np.float64)
    return float(100.0 * (1.0 - np.linalg.norm(y - simulated) / np.linalg.norm(y - y.mean())))


def rmse(measured: np.ndarray, simulated: np.ndarray) -> float:
    return float(np.sqrt(np.mean((np.asarray(measured, dtype=np.float64) - simulated) ** 2)))


def relative_error(measured: np.ndarray, simulated: np.ndarray) -> float:
    """``||u - u_sim|| / ||u||``."""
    u = np.asarray(measured, dtype=np.float64)
    return float(np.linalg.norm(u - simulated) / np.linalg.norm(u))


def read_recording(path: str) -> Recording:
    """The /drive signals, the reference and the loop of a log (one-line errors)."""
    with LogReader(path) as reader:
        meta = dict(reader.metadata.get(topics.METADATA_NAME, {}))
        if topics.DRIVE_TOPIC not in reader.topics:
            raise ServoCliError(f"{path}: no {topics.DRIVE_TOPIC} topic")
        data = reader.read_all([topics.DRIVE_TOPIC])
        drive = data[topics.DRIVE_TOPIC]
        reference = None
        tracking = None
        ref_spec = meta.get("reference_topic")
        if meta.get("source") == "simulate" and {topics.REFERENCE_TOPIC, topics.CONTROL_TOPIC} <= set(reader.topics):
            tracking = _tracking_loop(path, reader, meta, drive)
        if ref_spec is not None:
            ref_topic, ref_field = topics.split_topic_field(ref_spec)
            if ref_topic in reader.topics:
                ref = reader.read_all([ref_topic], {ref_topic: [ref_field]})[ref_topic]
                if not np.array_equal(ref["log_time"], drive["log_time"]):
                    raise ServoCliError(f"{path}: {ref_topic} is not at the times of {topics.DRIVE_TOPIC}")
                reference = np.asarray(ref[ref_field], dtype=np.float64)
        injection = _loop_injection(path, reader, meta, drive)
    if drive["position"].size < 3:
        raise ServoCliError(f"{path}: {drive['position'].size} samples; the twin needs at least 3")
    loop = None
    if tracking is not None:
        reference, loop = tracking["reference"], tracking
    if "loop_controller" in meta:
        try:
            loop = {"controller": meta["loop_controller"], "kp": float(meta["loop_kp"]), "kv": float(meta["loop_kv"])}
        except (KeyError, ValueError):
            raise ServoCliError(f"{path}: loop_controller without numeric loop_kp and loop_kv metadata") from None
    return Recording(path, np.asarray(drive["log_time"], dtype=np.int64), np.asarray(drive["position"], np.float64),
                     np.asarray(drive["voltage"], np.float64), float(meta.get("voltage_gain", 1.0)), reference, loop,
                     meta, units_of_metadata(meta), drive, injection)


def _loop_injection(path: str, reader: LogReader, meta: Mapping[str, str], drive: Mapping[str, np.ndarray]):
    """The voltage of ``loop_injection_topic`` (None without one), at the /drive times."""
    spec = meta.get("loop_injection_topic")
    if spec is None:
        return None
    topic, name = topics.split_topic_field(spec)
    if topic not in reader.topics:
        raise ServoCliError(f"{path}: loop_injection_topic {spec!r}: no {topic} topic")
    data = reader.read_all([topic], {topic: [name]})[topic]
    if not np.array_equal(data["log_time"], drive["log_time"]):
        raise ServoCliError(f"{path}: {topic} is not at the times of {topics.DRIVE_TOPIC}")
    return np.asarray(data[name], dtype=np.float64)


def _tracking_loop(path: str, reader: LogReader, meta: Mapping[str, str], drive: Mapping[str, np.ndarray]) -> dict:
    """The tracking controller (22) of a simulate log: gains, model, limit, reference, compensation."""
    import json

    try:
        p = json.loads(meta["parameters"])
        loop = {"controller": "tracking-22", "k1": float(p["k1"]), "k2": float(p["k2"]), "a": float(p["a"]),
                "b": float(p["b"]), "voltage_limit": float(p.get("voltage_limit", math.inf))}
    except (KeyError, ValueError, TypeError):
        raise ServoCliError(f"{path}: a simulate log without its parameters k1, k2, a, b in the metadata") from None
    data = reader.read_all([topics.REFERENCE_TOPIC, topics.CONTROL_TOPIC])
    ref, control = data[topics.REFERENCE_TOPIC], data[topics.CONTROL_TOPIC]
    for name, arrays in ((topics.REFERENCE_TOPIC, ref), (topics.CONTROL_TOPIC, control)):
        if not np.array_equal(arrays["log_time"], drive["log_time"]):
            raise ServoCliError(f"{path}: {name} is not at the times of {topics.DRIVE_TOPIC}")
    compensation = np.asarray(control["compensation"], np.float64)
    if "position_feedforward" in control:
        compensation = compensation + np.asarray(control["position_feedforward"], np.float64)
    loop.update(reference=np.asarray(ref["position"], np.float64),
                reference_velocity=np.asarray(ref["velocity"], np.float64),
                reference_acceleration=np.asarray(ref["acceleration"], np.float64), compensation=compensation)
    return loop


def twin_of_model(model: Mapping[str, Any], where: str, substeps: int = SUBSTEPS) -> _core.AxisTwin:
    """The C++ twin of a model of :func:`~servo_cli.common.model_file.read_model`."""
    mf = model_force(model, where)
    p = mf.parameters
    plant = model["plant"]
    kw: dict[str, Any] = {"a": float(plant["a"]), "b": float(plant["b"]), "substeps": substeps}
    viscous = float(p.get("friction_viscous", 0.0))
    if mf.kind == "asymmetric":
        kw.update(coulomb_positive=p["friction_coulomb_positive"], coulomb_negative=p["friction_coulomb_negative"],
                  viscous_positive=p["friction_viscous_positive"] + p["a"] + viscous,
                  viscous_negative=p["friction_viscous_negative"] + p["a"] + viscous)
    else:
        kw.update(coulomb_positive=p["friction_coulomb"], coulomb_negative=p["friction_coulomb"],
                  viscous_positive=viscous, viscous_negative=viscous, offset=p.get("offset", 0.0))
        if mf.kind == "stribeck" and p["friction_static"] != p["friction_coulomb"]:
            kw.update(static_excess=p["friction_static"] - p["friction_coulomb"],
                      stribeck_velocity=p["stribeck_velocity"])
    periods, ns, amplitudes, phases = [], [], [], []
    if mf.ripple is not None:
        amplitude, omega, phase = mf.ripple
        periods.append(2 * math.pi / omega), ns.append([1]), amplitudes.append([amplitude]), phases.append([phase])
    for m in mf.maps:
        h = m.harmonics
        periods.append(m.period), ns.append(list(range(1, h + 1)))
        amplitudes.append(list(m.amplitude)), phases.append(list(m.phase))
    try:
        return _core.AxisTwin(**kw, periods=periods, n=ns, amplitude=amplitudes, phase=phases)
    except ValueError as exc:
        raise ServoCliError(f"{where}: {exc}") from None


def initial_velocity(time_s: np.ndarray, position: np.ndarray, samples: int = 11) -> float:
    """The slope at the first sample of a quadratic fitted to the first ``samples`` positions."""
    k = min(samples, position.size)
    t = time_s[:k] - time_s[0]
    coeffs = np.polyfit(t, position[:k], 2 if k >= 3 else 1)
    return float(coeffs[-2])


def inverse_model_force(twin: _core.AxisTwin, a: float, b: float, time_s: np.ndarray, position: np.ndarray,
                        w: int = DIFFERENCE_HALF_WIDTH) -> tuple[np.ndarray, np.ndarray]:
    """``b x'' - a x' + F(x, x')`` on a measured trajectory (central differences over +-w
    samples) and the mask of the samples it covers."""
    n = position.size
    out = np.zeros(n)
    mask = np.zeros(n, dtype=bool)
    if n <= 2 * w:
        return out, mask
    x = position
    tp, tc, tm = time_s[2 * w:], time_s[w:-w], time_s[:-2 * w]
    v = (x[2 * w:] - x[:-2 * w]) / (tp - tm)
    acc = 2.0 * ((x[2 * w:] - x[w:-w]) / (tp - tc) - (x[w:-w] - x[:-2 * w]) / (tc - tm)) / (tp - tm)
    xc = x[w:-w]
    out[w:-w] = b * acc - a * v + twin.force(np.ascontiguousarray(xc), np.ascontiguousarray(v))
    mask[w:-w] = True
    return out, mask


def run_twin(recording: Recording, model: Mapping[str, Any], where: str, loop: str = "open",
             substeps: int = SUBSTEPS) -> TwinResult:
    """Simulates ``model`` against ``recording`` (see the module notes)."""
    if loop not in LOOPS:
        raise ServoCliError(f"--loop {loop!r}: expected open or closed")
    twin = twin_of_model(model, where, substeps)
    r = recording
    t = (r.time_ns - r.time_ns[0]) * 1e-9
    dt = np.diff(r.time_ns) * 1e-9
    x0, v0 = float(r.position[0]), initial_velocity(t, r.position)
    u = r.voltage_gain * r.voltage
    a, b = float(model["plant"]["a"]), float(model["plant"]["b"])
    if loop == "open":
        xs, vs = twin.simulate_open(x0, v0, u, dt)
        force = u
        compared, mask = inverse_model_force(twin, a, b, t, r.position)
    else:
        if r.reference is None:
            raise ServoCliError(f"{r.path}: no reference topic (metadata reference_topic) for --loop closed; import "
                                f"the recording with --reference COLUMN (--emps: qg)")
        if r.loop is None:
            raise ServoCliError(f"{r.path}: no loop gains (metadata loop_controller, loop_kp, loop_kv) for --loop "
                                f"closed; import with --loop-kp/--loop-kv")
        lp = r.loop
        if lp["controller"] == "tracking-22":
            xs, vs, volts = twin.simulate_tracking(x0, v0, lp["reference"], lp["reference_velocity"],
                                                   lp["reference_acceleration"], lp["compensation"], dt, lp["a"],
                                                   lp["b"], lp["k1"], lp["k2"], lp["voltage_limit"], r.voltage_gain)
        elif lp["controller"] == "pp-cascade":
            xs, vs, volts = twin.simulate_pp(x0, v0, r.reference, dt, lp["kp"], lp["kv"], r.voltage_gain, r.injection)
        else:
            raise ServoCliError(f"{r.path}: loop_controller = {lp['controller']!r}: the twin knows pp-cascade")
        force = r.voltage_gain * volts
        compared, mask = force, np.ones(force.size, dtype=bool)
    if not (np.all(np.isfinite(xs)) and np.all(np.isfinite(compared))):
        raise ServoCliError(f"{where}: the simulation diverged (non-finite position or force): check the model")
    return TwinResult(loop, r.time_ns, xs, vs, force, u, compared, mask, fit_percent(r.position, xs),
                      rmse(r.position, xs), relative_error(u[mask], compared[mask]), r.units)


def twin_log(log: str, model_path: str, loop: str = "open", substeps: int = SUBSTEPS) -> tuple[Recording, TwinResult]:
    """``servo-cli twin LOG --model M.toml --loop LOOP``: the recording and the run."""
    recording = read_recording(log)
    return recording, run_twin(recording, read_model(model_path), model_path, loop, substeps)


def write_overlay(path: str, recording: Recording, result: TwinResult) -> None:
    """The measured /drive (and /reference, /loop_injection) and the simulated /twin at the same times, for an
    overlay in Foxglove or PlotJuggler; the metadata is the log's, with ``twin_loop``."""
    from servo_cli.log.writer import LogWriter

    meta = dict(recording.metadata)
    meta["twin_loop"] = result.loop
    with LogWriter(path) as log:
        drive = log.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
        ref = (log.add_channel(topics.REFERENCE_TOPIC, topics.REFERENCE_POSITION)
               if recording.reference is not None else None)
        inj = (log.add_channel(topics.LOOP_INJECTION_TOPIC, topics.LOOP_INJECTION)
               if recording.injection is not None else None)
        sim = log.add_channel(TWIN_TOPIC, TWIN_SAMPLE)
        log.add_metadata(topics.METADATA_NAME, meta)
        rows = {drive: {name: recording.drive[name] for name in ("encoder_counts", "position", "voltage")},
                sim: {"position": result.position, "velocity": result.velocity, "force": result.force}}
        if ref is not None:
            rows[ref] = {"position": recording.reference}
        if inj is not None:
            rows[inj] = {"voltage": recording.injection}
        log.write(recording.time_ns, rows)


def plot_twin(path: str, recording: Recording, result: TwinResult) -> None:
    """Measured against simulated: position, its error, and the forces compared."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    u = result.units
    t = (result.time_ns - result.time_ns[0]) * 1e-9
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    axes[0].plot(t, recording.position, label="measured")
    axes[0].plot(t, result.position, label=f"twin ({result.loop} loop)", lw=0.8)
    if recording.reference is not None and result.loop == "closed":
        axes[0].plot(t, recording.reference, label="reference", lw=0.6, ls="--")
    axes[0].set_ylabel(f"position [{u.position}]")
    axes[0].set_title(f"fit {result.fit_percent:.1f} %, RMSE {result.rmse:.3g} {u.position}, force relative error "
                      f"{result.force_relative_error:.3g}")
    axes[0].legend(loc="best")
    axes[1].plot(t, recording.position - result.position)
    axes[1].set_ylabel(f"measured - twin [{u.position}]")
    m = result.force_mask
    axes[2].plot(t[m], result.measured_force[m], label="recorded", lw=0.8)
    axes[2].plot(t[m], result.model_force[m], label="twin" if result.loop == "closed" else "inverse model", lw=0.8)
    axes[2].set_ylabel(f"{u.force_name} [{u.force}]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
