"""``servo-cli plot`` for any log it reads: the kind of log decides the figure.

Kinds, tried in order (:data:`KINDS`; the first whose ``matches`` says yes draws):

- ``replay``: a replay's MCAP output (``servo_uio`` metadata ``source = replay``): each
  estimate of F over time, with the true F and the error F - F_hat when the output has them
  (``/replay/truth``), and the position and voltage fed; with ``/online_identification``
  (``replay --online-identify``) one panel per identified parameter, its estimate with a band of
  +-1.96 standard errors, and a panel of the ``excited`` flag;
- ``fig1``: a full simulation log (``servo-cli simulate --log-topics all``): the paper's Fig. 1,
  as before (:func:`servo_cli.sim.fig1.plot_fig1`);
- ``recorded``: anything else with a position and a voltage (a recorded or imported log, a
  simulation log with only ``/drive``, a foreign MCAP with ``--position``/``--voltage``): position,
  velocity and voltage over time, and F when the log has a truth topic. The velocity is for
  display only: the backward difference smoothed by a centred moving average over
  :data:`VELOCITY_WINDOW` of the log's time (at least one sample).

Extension point: a higher stage (e.g. ``identify``'s fit plot) adds its own :class:`PlotKind`
with :func:`register_kind` (``first=True`` to be tried before these); the ``plot`` command only
calls :func:`plot_log`. Long logs are read in blocks and decimated to about
:data:`MAX_POINTS` points per line while reading (memory stays flat).
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from servo_cli.common.errors import ServoCliError
from servo_cli.common.line_breaks import break_lines
from servo_cli.common.units import AxisUnits, axis_units, units_of_metadata
from servo_cli.log import LogReader, topics
from servo_cli.log.window import TimeWindow
from servo_cli.replay.decoder import field_path_factory
from servo_cli.replay.output import INPUT_TOPIC, TRUTH_TOPIC
from servo_cli.replay.signals import paths_by_topic, resolve_scales, resolve_signals
from servo_cli.sim.fig1 import ESTIMATORS, _pyplot, plot_fig1
from servo_cli.sim.simulation_log import check_simulation_log, read_simulation_log

#: Points per line drawn (longer logs are decimated by a stride while read).
MAX_POINTS = 20000
#: Fig. 1's panel (c) [s] when no --zoom is given (and it lies in the window drawn).
DEFAULT_ZOOM = (0.2, 0.3)
#: Window of the display velocity's moving average [s].
VELOCITY_WINDOW = 1e-3
_FIG1_TOPICS = (topics.DRIVE_TOPIC, topics.TRUTH_STATE_TOPIC, topics.TRUTH_FORCE_TOPIC, topics.REFERENCE_TOPIC)


@dataclass
class PlotOptions:
    """What ``servo-cli plot`` passes on: the Fig. 1 zoom, and the signal mapping of a foreign log
    (the same options as replay; ``None`` = from the log's metadata)."""

    zoom: tuple[float, float] | None = None  # None: DEFAULT_ZOOM, or the window's first tenth outside it
    position: str | None = None
    voltage: str | None = None
    truth: str | None = None
    position_scale: float | None = None
    voltage_gain: float | None = None
    title: str | None = None
    extra: dict = field(default_factory=dict)  # for kinds added by higher stages
    start: float | None = None  # [s] from the log's start: draw only from here (see servo_cli.log.window)
    end: float | None = None  # [s] from the log's start: draw only up to here
    units: str | None = None  # "linear" or "rotary" (--units); None: the log's axis_units metadata

    @property
    def window(self) -> TimeWindow | None:
        return None if self.start is None and self.end is None else TimeWindow(self.start, self.end)


def axis_units_of(path: str, options: PlotOptions) -> AxisUnits:
    """The axis units the figure is labelled in: ``options.units``, else the log's ``axis_units``."""
    if options.units is not None:
        return axis_units(options.units)
    with LogReader(path) as reader:
        meta = reader.metadata.get(topics.METADATA_NAME, {})
    try:
        return units_of_metadata(meta)
    except ServoCliError as exc:
        raise ServoCliError(f"{path}: {exc}") from None


@dataclass(frozen=True)
class PlotKind:
    """One kind of figure: ``matches(metadata, topics)`` and ``draw(path, fh, options)``."""

    name: str
    matches: Callable[[dict, tuple[str, ...]], bool]
    draw: Callable[[str, object, PlotOptions], None]


def _is_replay(meta: dict, names: tuple[str, ...]) -> bool:
    return meta.get("source") == "replay" and INPUT_TOPIC in names


def _is_full_simulation(meta: dict, names: tuple[str, ...]) -> bool:
    return all(t in names for t in _FIG1_TOPICS)


def _windowed(path: str, signals: dict[str, np.ndarray], window: TimeWindow | None, what: str) -> dict[str, np.ndarray]:
    """The samples of ``signals`` (one per ``log_time``, the first at the log's start) in the
    window; ``time`` stays from the log's start."""
    t = signals.get("log_time")
    if window is None or t is None or not len(t):
        return signals
    keep = window.mask(t, int(t[0]))
    if not keep.any():
        raise window.empty_error(path, what, float(t[-1] - t[0]) * 1e-9)
    return {k: (v[keep] if isinstance(v, np.ndarray) and v.shape[:1] == t.shape else v) for k, v in signals.items()}


def _zoom(options: PlotOptions, time: np.ndarray) -> tuple[float, float]:
    """--zoom, else DEFAULT_ZOOM when it lies within the time drawn, else the first tenth of it."""
    if options.zoom is not None:
        return tuple(options.zoom)
    lo, hi = float(time[0]), float(time[-1])
    if lo <= DEFAULT_ZOOM[0] and DEFAULT_ZOOM[1] <= hi or options.window is None:
        return DEFAULT_ZOOM
    return lo, lo + 0.1 * (hi - lo)


def _draw_fig1(path: str, fh, options: PlotOptions) -> None:
    scenario, signals = read_simulation_log(path)
    signals = _windowed(path, signals, options.window, f"{topics.DRIVE_TOPIC}:position")
    if len(signals.get("time", ())) < 2:
        raise ServoCliError(f"{path}: {len(signals.get('time', ()))} sample(s): nothing to plot")
    title = options.title
    if title is None and scenario is not None:
        title = f"{path}: scenario {scenario.name}, compensating with {scenario.estimator}"
    plot_fig1(signals, fh, zoom=_zoom(options, signals["time"]), title=title)


class _Decimated:
    """Keeps every ``stride``-th sample of the blocks appended (flat memory)."""

    def __init__(self, expected: int | None) -> None:
        self.stride = max(1, (expected or 0) // MAX_POINTS)
        self.parts: dict[str, list[np.ndarray]] = {}
        self.seen = 0

    def add(self, columns: dict[str, np.ndarray]) -> None:
        n = len(next(iter(columns.values())))
        first = (-self.seen) % self.stride
        for key, value in columns.items():
            self.parts.setdefault(key, []).append(np.asarray(value)[first::self.stride])
        self.seen += n

    def result(self) -> dict[str, np.ndarray]:
        return {k: np.concatenate(v) for k, v in self.parts.items()}


def _message_count(reader: LogReader, topic: str) -> int | None:
    """The topic's message count from the summary, if the file has one (for the stride)."""
    return getattr(reader.channel(topic), "message_count", None)


def _display_velocity(t: np.ndarray, x: np.ndarray, stride: int) -> np.ndarray:
    """Backward difference, smoothed by a centred moving average over VELOCITY_WINDOW."""
    if len(t) < 2:
        return np.zeros(len(t))
    v = np.diff(x, prepend=x[0]) / np.maximum(np.diff(t, prepend=t[0] - (t[1] - t[0])), 1e-12)
    dt = float(np.median(np.diff(t)))
    width = max(1, int(round(VELOCITY_WINDOW / dt))) if dt > 0 and stride == 1 else 1
    if width > 1:
        v = np.convolve(v, np.ones(width) / width, mode="same")
    return v


def read_recorded(path: str, options: PlotOptions) -> dict[str, np.ndarray]:
    """time [s], position [m], voltage (the plant input), and truth when known, decimated."""
    from servo_cli.replay.pipeline import _PairedBlocks  # the replay's pairing of two topics

    paths: dict[str, list[str]] = {}
    with LogReader(path, decoder_factories=[field_path_factory(paths)]) as reader:
        meta = reader.metadata.get(topics.METADATA_NAME, {})
        check_simulation_log(reader, path)  # a simulation log's metadata and topics must be sound
        position, voltage, truth = resolve_signals(reader, options, meta)
        scale, gain = resolve_scales(options, meta, path)
        paths.update(paths_by_topic(position, voltage, truth))
        keep = _Decimated(_message_count(reader, position.topic))
        blocks = _PairedBlocks(reader, position, voltage, truth, tol_ns=_pair_tolerance(reader, position),
                               window=options.window)
        for t, x, u, tr in blocks:
            cols = {"log_time": t, "position": x * scale, "voltage": u * gain}
            if tr is not None:
                cols["truth"] = tr
            keep.add(cols)
        if keep.seen == 0 and options.window is not None and blocks.t0 is not None:
            raise options.window.empty_error(path, str(position),
                                             (max(reader.end_time, blocks.last_t) - blocks.t0) * 1e-9)
    if keep.seen < 2:
        raise ServoCliError(f"{path}: {keep.seen} sample(s) of {position}: nothing to plot")
    out = keep.result()
    out["time"] = (out["log_time"] - blocks.t0) * 1e-9  # from the log's start, also in a window
    out["velocity"] = _display_velocity(out["time"], out["position"], keep.stride)
    out["stride"] = np.array(keep.stride)
    out["labels"] = np.array([str(position), str(voltage), "" if truth is None else str(truth)])
    return out


def _pair_tolerance(reader: LogReader, position) -> int:
    """A quarter of the position topic's median interval (as replay pairs), in ns."""
    for block in reader.iter_blocks([position.topic], {position.topic: [position.path]}):
        t = np.asarray(block[position.topic]["log_time"], np.int64)
        d = np.diff(np.sort(t))
        d = d[d > 0]
        if len(d):
            return int(np.median(d) // 4)
    return 0


def _draw_recorded(path: str, fh, options: PlotOptions) -> None:
    s = read_recorded(path, options)
    u = axis_units_of(path, options)
    plt = _pyplot()
    truth = "truth" in s
    fig, axes = plt.subplots(4 if truth else 3, 1, figsize=(11, 9 if truth else 7.5), sharex=True)
    pos_label, volt_label, truth_label = (str(v) for v in s["labels"])
    # the lines break at gaps in time and at non-finite samples (servo_cli.common.line_breaks)
    t, c = break_lines(s["time"], {k: s[k] for k in ("position", "velocity", "voltage", "truth") if k in s})
    axes[0].plot(t, c["position"], lw=0.8)
    axes[0].set_ylabel(f"position [{u.position}]")
    axes[0].set_title(f"position ({pos_label})")
    axes[1].plot(t, c["velocity"], lw=0.8)
    axes[1].set_ylabel(f"velocity [{u.velocity}]")
    axes[1].set_title("velocity (differenced and smoothed, for display only)")
    axes[2].plot(t, c["voltage"], lw=0.8)
    axes[2].set_ylabel(f"plant input [{u.force}]")
    axes[2].set_title(f"voltage ({volt_label}, times the gain)")
    if truth:
        axes[3].plot(t, c["truth"], "k", lw=0.8)
        axes[3].set_ylabel(f"F [{u.force}]")
        axes[3].set_title(f"true F ({truth_label})")
    axes[-1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(options.title or f"{path}" + (f" (every {int(s['stride'])}th sample)" if int(s["stride"]) > 1 else ""))
    fig.tight_layout()
    fig.savefig(fh)
    plt.close(fig)


def read_replay_output(path: str, window: TimeWindow | None = None) -> dict[str, np.ndarray]:
    """A replay output's estimates, input and truth (when written), decimated; with ``window``
    only its samples there (from the output's first sample; ``time`` stays from it)."""
    with LogReader(path) as reader:
        names = [n for n in ESTIMATORS if topics.estimate_topic(n) in reader.topics]
        wanted = [INPUT_TOPIC] + [topics.estimate_topic(n) for n in names]
        if TRUTH_TOPIC in reader.topics:
            wanted.append(TRUTH_TOPIC)
        keep = _Decimated(_message_count(reader, INPUT_TOPIC))
        fields = {INPUT_TOPIC: ["position", "voltage"], **{topics.estimate_topic(n): ["force"] for n in names},
                  TRUTH_TOPIC: ["force"]}
        online = _online_fields(reader)
        if online:
            wanted.append(topics.ONLINE_IDENTIFICATION_TOPIC)
            fields[topics.ONLINE_IDENTIFICATION_TOPIC] = online
        t0 = last = None
        for block in reader.iter_blocks(wanted, {t: fields[t] for t in wanted}):
            cols = {"log_time": np.asarray(block[INPUT_TOPIC]["log_time"], np.int64),
                    "position": block[INPUT_TOPIC]["position"], "voltage": block[INPUT_TOPIC]["voltage"]}
            cols.update({n: block[topics.estimate_topic(n)]["force"] for n in names})
            if TRUTH_TOPIC in wanted:
                cols["truth"] = block[TRUTH_TOPIC]["force"]
            cols.update({f"online_{f}": block[topics.ONLINE_IDENTIFICATION_TOPIC][f] for f in online})
            if not len(cols["log_time"]):
                continue
            t0 = int(cols["log_time"][0]) if t0 is None else t0
            last = int(cols["log_time"][-1])
            if window is not None:
                inside = window.mask(cols["log_time"], t0)
                cols = {k: np.asarray(v)[inside] for k, v in cols.items()}
            if len(cols["log_time"]):
                keep.add(cols)
    if keep.seen == 0 and window is not None and t0 is not None:
        raise window.empty_error(path, f"{INPUT_TOPIC}:position", (last - t0) * 1e-9)
    if keep.seen < 2:
        raise ServoCliError(f"{path}: {keep.seen} sample(s): nothing to plot")
    out = keep.result()
    out["time"] = (out["log_time"] - t0) * 1e-9
    return out


def _online_fields(reader: LogReader) -> list[str]:
    """The fields of the output's ``/online_identification`` (its schema's), none without it."""
    if topics.ONLINE_IDENTIFICATION_TOPIC not in reader.topics:
        return []
    schema = reader.channel(topics.ONLINE_IDENTIFICATION_TOPIC).fixed_schema
    return [] if schema is None else [name for name, _ in schema.fields]


def _online_parameters(s: dict[str, np.ndarray]) -> list[str]:
    """The identified parameters in the columns (``online_<name>`` with ``online_<name>_stderr``)."""
    return [k[len("online_"):] for k in s if k.startswith("online_") and f"{k}_stderr" in s]


def _replay_lines(s: dict[str, np.ndarray], names: list[str]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """A replay output's columns ready to draw (servo_cli.common.line_breaks): the lines break
    at gaps in time, and the estimates and errors over the bad spans (a non-finite position or
    voltage fed: replay held the last estimate there, not an estimate of F)."""
    plain = {k: s[k] for k in ("position", "voltage", "truth") if k in s}
    plain.update({k: np.asarray(s[k], float) for k in s if k.startswith("online_")})
    t, cols = break_lines(s["time"], plain)
    estimated = {name: s[name] for name in names}
    if "truth" in s:
        estimated.update({"error_" + name: s["truth"] - s[name] for name in names})
    bad = ~(np.isfinite(s["position"]) & np.isfinite(s["voltage"]))
    cols.update(break_lines(s["time"], estimated, bad=bad)[1])
    return t, cols


def _draw_replay(path: str, fh, options: PlotOptions) -> None:
    s = read_replay_output(path, options.window)
    u = axis_units_of(path, options)
    plt = _pyplot()
    names = [n for n in ESTIMATORS if n in s]
    truth = "truth" in s
    online = _online_parameters(s)
    rows = (3 if truth else 2) + (len(online) + 1 if online else 0)
    fig, axes = plt.subplots(rows, 1, figsize=(11, (9 if truth else 6.5) + 2.0 * (rows - (3 if truth else 2))),
                             sharex=True, squeeze=False)
    axes = axes[:, 0]
    t, s = _replay_lines(s, names)
    if truth:
        axes[0].plot(t, s["truth"], "k", lw=1.2, label="F (true)")
    for name in reversed(names):
        axes[0].plot(t, s[name], lw=0.8, label=name, alpha=0.6 if name == "smo" else 1.0)
        if truth:
            axes[1].plot(t, s["error_" + name], lw=0.8, label=name)
    axes[0].set_title(f"estimates of F [{u.force}]" + (" and the true F" if truth else ""))
    axes[0].legend(loc="upper right", fontsize=8)
    if truth:
        axes[1].set_title(f"errors F - F_hat [{u.force}]")
        axes[1].legend(loc="upper right", fontsize=8)
    if online:
        _draw_online(axes[-1 - len(online) - 1:-1], t, s, online, u)
    ax = axes[-1]
    ax.plot(t, s["position"], lw=0.8, label=f"position [{u.position}]")
    ax.set_title(f"inputs fed: position [{u.position}] (left), voltage (right)")
    ax2 = ax.twinx()
    ax2.plot(t, s["voltage"], lw=0.6, color="tab:gray")
    ax.set_xlabel("t [s]")
    for a in axes:
        a.grid(alpha=0.3)
    fig.suptitle(options.title or f"{path}: replay output")
    fig.tight_layout()
    fig.savefig(fh)
    plt.close(fig)


def _excited_range(ax, est: np.ndarray, se: np.ndarray, excited: np.ndarray) -> bool:
    """The y range of the band where the identifier is excited (the start's huge standard errors
    would flatten the rest), with a 10 % margin; False (automatic) when never excited."""
    with np.errstate(invalid="ignore"):
        sel = (excited > 0.5) & np.isfinite(est) & np.isfinite(se)
    if not sel.any():
        return False
    lo, hi = float(np.min(est[sel] - 1.96 * se[sel])), float(np.max(est[sel] + 1.96 * se[sel]))
    pad = 0.1 * (hi - lo) or 0.1 * max(abs(hi), 1e-12)
    ax.set_ylim(lo - pad, hi + pad)
    return True


def _draw_online(axes, t: np.ndarray, s: dict[str, np.ndarray], names: list[str], u: AxisUnits) -> None:
    """The online identifier's traces: each parameter with +-1.96 standard errors, then ``excited``."""
    unit = {"b": u.inertia, "a": u.damping}
    for ax, name in zip(axes, names):
        est, se = s[f"online_{name}"], s[f"online_{name}_stderr"]
        ax.fill_between(t, est - 1.96 * se, est + 1.96 * se, color="tab:blue", alpha=0.25, lw=0,
                        label="+-1.96 stderr")
        ax.plot(t, est, lw=0.9, color="tab:blue", label=name)
        ranged = _excited_range(ax, est, se, s["online_excited"])
        ax.set_title(f"online {name} [{unit.get(name, u.force)}]" + (" (y range: where excited)" if ranged else ""))
        ax.legend(loc="upper right", fontsize=8)
    ax = axes[-1]
    ax.step(t, s["online_excited"], where="post", lw=0.9, color="tab:green")
    ax.set_ylim(-0.1, 1.1)
    ax.set_yticks([0, 1])
    ax.set_title("online identification: excited (every P_ii below 1e-3 p0)")


KINDS: list[PlotKind] = [
    PlotKind("replay", _is_replay, _draw_replay),
    PlotKind("fig1", _is_full_simulation, _draw_fig1),
    PlotKind("recorded", lambda meta, names: True, _draw_recorded),
]


def register_kind(kind: PlotKind, *, first: bool = True) -> None:
    """Adds a kind of figure (e.g. identify's fit), tried before the built-in ones by default."""
    KINDS[:] = [k for k in KINDS if k.name != kind.name]
    KINDS.insert(0 if first else len(KINDS) - 1, kind)


def inspect_log(path: str | os.PathLike[str]) -> tuple[PlotKind, object | None]:
    """The kind of figure for the log at ``path``, and what the reader could not read of it
    (``LogReader.damage``: a recovered truncated log; None when intact)."""
    with LogReader(path) as reader:
        meta = reader.metadata.get(topics.METADATA_NAME, {})
        names = tuple(reader.topics)
        damage = getattr(reader, "damage", None)
    for kind in KINDS:
        if kind.matches(meta, names):
            return kind, damage
    raise ServoCliError(f"{path}: no kind of plot for this log")  # unreachable: "recorded" matches all


def kind_of(path: str | os.PathLike[str]) -> PlotKind:
    """The kind of figure for the log at ``path``."""
    return inspect_log(path)[0]


def plot_log(path: str | os.PathLike[str], fh, options: PlotOptions | None = None) -> str:
    """Draws the figure for the log at ``path`` into ``fh`` (a file or path); returns its kind."""
    options = options or PlotOptions()
    if options.window is not None:
        options.window.check()
    kind = kind_of(path)
    kind.draw(os.fspath(path), fh, options)
    return kind.name
