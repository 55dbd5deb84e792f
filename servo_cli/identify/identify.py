"""``identify``: the rigid-axis model ``b x'' = a x' + u - F_model(x, x')`` from a log.

From the log's position and voltage only (read as :mod:`servo_cli.replay` reads them: topics,
field paths, ``--position-scale``, ``--voltage-gain``, pairing, bad samples), through the filters
of :mod:`.filters` (nothing differentiated), into per-block normal equations
(:mod:`.regression`): a least-squares fit of ``b``, ``a`` (the plant's and the friction's viscous
terms lumped, they are not separable from data) and the friction model (:mod:`.models`), with a
block-robust covariance, the condition of the regression, identifiability warnings and the fit
quality (relative force error, residual rms), and cross-validation on other logs.

Linear models (``coulomb``, ``asymmetric``, without ripple) are fitted in one streaming pass
(memory flat in the log's length, apart from the residual-periodicity check, which keeps the
filtered signals of the first ``KEEP_LIMIT`` rows). ``stribeck`` (nonlinear in ``xs``)
and ``--ripple`` (nonlinear in ``omega``) are fitted in three or four passes over the log,
flat in memory too (:mod:`.nonlinear`: variable projection, a coarse search on the log's
head, a local grid on the whole log, a Gauss-Newton step with the nonlinear covariance from
block sums). ``--plot`` holds every filtered row.
"""
from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from servo_cli.common.redact import redact
from servo_cli.common.errors import ServoCliError
from servo_cli.identify import diagnosis as diagnosis_mod
from servo_cli.identify import ripple as ripple_mod
from servo_cli.identify import position_force as pf_mod
from servo_cli.identify import uncertainty
from servo_cli.replay import min_speed as min_speed_mod
from servo_cli.identify.golden import golden_minimum
from servo_cli.common.position_force import MAX_TERMS
from servo_cli.replay.choose_k import HEAD_SAMPLES, KChoice, choose_k
from servo_cli.common.units import AxisUnits, LINEAR, units_of_metadata
from servo_cli.identify.uncertainty import REFIT_SAMPLES, STRICT_SPEED_FACTOR, STRICT_WEIGHT_DIVISOR
from servo_cli.log.position_noise import stated_resolution
from servo_cli.identify.filters import (MAX_LOW_WEIGHT, VELOCITY_K_SAMPLES, Rows, SignalFilters, SpeedHistogram,
                                        filter_columns)
from servo_cli.identify.models import FRICTION_MODELS, FrictionModel, named_parameters, theta_from_parameters
from servo_cli.identify.regression import BlockSums, Fit, evaluate, solve, t_quantile_975
from servo_cli.log import LogReader, topics
from servo_cli.replay.pipeline import GAP_THRESHOLD, ReplayOptions, ReplayParameters, replay, with_position_limit
from servo_cli.replay.timing import PROBE_INTERVALS, REGULAR_TOLERANCE, probe_dt

#: Columns of the regression at most (the C++ kernels' limit: block_sums_rows, NonlinearScan).
MAX_COLUMNS = 64
#: Default filter constant, in sample times.
DEFAULT_K_SAMPLES = 10
#: The residual-periodicity check runs on the first this many filtered rows.
KEEP_LIMIT = 50_000
#: Warn when a 95 % interval's half-width exceeds this share of the value (b, a; friction: 2x).
WIDE_INTERVAL = 0.1
#: Above this condition a wide interval of b or a is put down to the excitation (EMPS: 4.6;
#: constant speed with instant reversals: 1.2e4).
EXCITATION_CONDITION = 100.0


@dataclass
class IdentifyOptions:
    """What to identify and how (``None``: from the log's metadata or the default)."""

    friction: str = "coulomb"
    ripple: bool = False
    k: float | None = None  # filter constant [s]; default DEFAULT_K_SAMPLES dt
    min_speed: float | None = None  # [m/s or rad/s]; None: derived from the log (servo_cli.replay.min_speed)
    max_low_weight: float = MAX_LOW_WEIGHT  # share of a filtered sample's weight from |v| < min_speed
    block_seconds: float | None = None  # default 50 k
    position: str | None = None
    voltage: str | None = None
    position_scale: float | None = None
    voltage_gain: float | None = None
    ripple_omega_range: tuple[float, float] | None = None  # [rad/m]; default from the data
    keep_signals: bool = False  # keep the filtered signals (for --plot)
    check_periodicity: bool = True  # without --ripple: warn when the residual is periodic in x
    start: float | None = None  # [s] from the log's start: the window's first time (replay's --start)
    end: float | None = None  # [s] from the log's start: the window's last time (replay's --end)
    units: str | None = None  # "linear" or "rotary" (--units); None: the log's axis_units metadata
    #: --position-force PERIOD[:HARMONICS] / auto[:HARMONICS] (texts or PositionForceSpec), in order
    position_force: tuple = ()


@dataclass
class Validation:
    log: str
    relative_force_error: float
    residual_rms: float
    samples: int

    def as_dict(self) -> dict:
        return {"log": self.log, "relative_force_error": self.relative_force_error,
                "residual_rms": self.residual_rms, "samples": self.samples}


@dataclass
class IdentifyResult:
    """Identified parameters (simulate's names), standard errors, fit and warnings."""

    source: str
    friction: str
    ripple: bool
    parameters: dict[str, float]
    stderr: dict[str, float]
    interval95: dict[str, tuple[float, float]]
    relative_force_error: float
    residual_rms: float
    condition: float
    samples: int
    samples_used: int
    blocks: int
    k: float
    dt: float
    min_speed: float
    warnings: list[str] = field(default_factory=list)
    diagnosis: list[dict] = field(default_factory=list)  # a poor fit's causes (diagnosis.Cause.as_dict)
    validation: list[Validation] = field(default_factory=list)
    excluded: list[dict] = field(default_factory=list)
    model: FrictionModel | None = None
    theta: np.ndarray | None = None
    signals: dict[str, np.ndarray] | None = None
    uncertainty: uncertainty.Uncertainty | None = None
    timing: dict = field(default_factory=dict)
    k_choice: KChoice | None = None
    runs: list[str] = field(default_factory=list)
    units: AxisUnits = LINEAR
    min_speed_choice: min_speed_mod.MinSpeedChoice | None = None
    #: --position-force: the identified terms (PositionForceTerm, harmonics with their intervals)
    position_force: list = field(default_factory=list)

    def statistical_interval95(self) -> dict[str, tuple[float, float]]:
        """``value +- t stderr``: the random part alone."""
        if self.uncertainty is None:
            return dict(self.interval95)
        return {n: (v - self.uncertainty.statistical[n], v + self.uncertainty.statistical[n])
                for n, v in self.parameters.items()}

    def as_dict(self) -> dict:
        out = {
            "source": self.source,
            "parameters": dict(self.parameters),
            "stderr": dict(self.stderr),
            "interval95": {k: list(v) for k, v in self.interval95.items()},
            "interval95_statistical": {k: list(v) for k, v in self.statistical_interval95().items()},
            "systematic": dict(self.uncertainty.systematic) if self.uncertainty is not None else {},
            "uncertainty": self.uncertainty.as_dict() if self.uncertainty is not None else None,
            "timing": dict(self.timing),
            "k_choice": self.k_choice.as_dict() if self.k_choice is not None else None,
            "friction": self.friction,
            "ripple": self.ripple,
            "fit": {"relative_force_error": self.relative_force_error, "residual_rms": self.residual_rms,
                    "condition": self.condition, "samples": self.samples, "samples_used": self.samples_used,
                    "blocks": self.blocks},
            "filter": {"k": self.k, "dt": self.dt, "min_speed": self.min_speed,
                       **(self.min_speed_choice.as_dict() if self.min_speed_choice is not None else {})},
            "units": self.units.as_dict(),
            "validation": [v.as_dict() for v in self.validation],
            "excluded": list(self.excluded),
            "warnings": list(self.warnings),
            "diagnosis": [dict(d) for d in self.diagnosis],
        }
        if len(self.runs) > 1:  # --combine: the runs fitted
            out["runs"] = list(self.runs)
        if self.position_force:
            out["position_force"] = [t.as_dict() for t in self.position_force]
        return out


# ------------------------------------------------------------------------------------------
# Reading a log into filtered rows

@dataclass
class _Signals:
    """Filtered signals of a whole log, in memory (for the nonlinear fits and the plot)."""

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acc: np.ndarray
    vel: np.ndarray
    uf: np.ndarray
    used: np.ndarray
    starts: np.ndarray  # first row of each segment
    used_strict: np.ndarray | None = None  # the stricter selection (uncertainty's refit)

    @classmethod
    def concat(cls, rows: list[Rows]) -> "_Signals":
        if not rows:
            e = np.empty(0)
            return cls(e, e, e, e, e, e, np.empty(0, bool), np.empty(0, np.int64))
        lengths = np.array([len(r.time) for r in rows])
        offsets = np.r_[0, np.cumsum(lengths)[:-1]]
        starts = offsets[[r.restart for r in rows]]
        cat = lambda name: np.concatenate([getattr(r, name) for r in rows])  # noqa: E731
        strict = cat("used_strict") if all(r.used_strict is not None for r in rows) else None
        return cls(cat("time"), cat("position"), cat("velocity"), cat("acc"), cat("vel"), cat("uf"), cat("used"),
                   starts.astype(np.int64), strict)

    def head(self, n: int) -> "_Signals":
        """The first ``n`` rows."""
        if n >= len(self.time):
            return self
        return _Signals(self.time[:n], self.position[:n], self.velocity[:n], self.acc[:n], self.vel[:n], self.uf[:n],
                        self.used[:n], self.starts[self.starts < n],
                        None if self.used_strict is None else self.used_strict[:n])


class _HeadFull(Exception):
    """Raised by a head-reading sink to stop the replay once it has enough samples."""


@dataclass
class _Variant:
    """A refit's filters and block sums (the sensitivity check's 2 k)."""

    filters: SignalFilters
    sums: BlockSums


class _Reader:
    """Feeds a log's samples, segment by segment, to :class:`SignalFilters` and collects
    the rows' normal equations (and the rows themselves when asked).

    The filters start once the sample time and ``k`` are known: the log's ``sample_time``
    metadata or the replay's probe (:func:`servo_cli.replay.timing.probe_dt`), and ``--k`` or
    :func:`servo_cli.replay.choose_k.choose_k` on the first HEAD_SAMPLES samples (held until then). With
    ``variants``, the refits of :mod:`.uncertainty` are summed in the same pass: the stricter
    selection (``sums_strict``, the same filters), every filter at ``2 k`` and the velocity
    estimate at ``k_v = 2 dt`` (``refits``).
    Several logs (``--combine``) are read one after another by :meth:`next_log`: each starts
    its filters anew, the sums go on."""

    def __init__(self, model: FrictionModel, options: IdentifyOptions, keep: bool, required: bool = False,
                 path: str = "log", *, variants: bool = False, choose: bool | None = None,
                 strict: bool | None = None, units: AxisUnits = LINEAR, stats: bool | None = None) -> None:
        self.model, self.options, self.keep, self.required = model, options, keep, required
        self.units = units
        self.path = path
        self.variants = variants
        #: choose k from the log's head when --k is not given (and report the noise bias when it is)
        self.choose = variants if choose is None else choose
        #: the stricter selection's weights in the rows (``Rows.used_strict``)
        self.strict = variants if strict is None else strict
        #: the travel and speed percentiles of the used rows (the position-force checks)
        self.stats = SpeedHistogram() if (bool(model.position_force) if stats is None else stats) else None
        self.dt_source = "probe"
        self.duration, self.resolution = math.inf, None
        self.filters: SignalFilters | None = None
        self.sums: BlockSums | None = None
        self.sums_strict: BlockSums | None = None
        self.refits: dict[str, _Variant] = {}  # uncertainty's refits with their own filters
        self.sums_head: BlockSums | None = None  # the fit's rows over the refits' part of the log
        self.refitting = variants  # the refits take the first REFIT_SAMPLES samples
        self.k_choice: KChoice | None = None
        self.rows: list[Rows] = []
        self.kept = 0  # rows kept
        self.dt, self.block = None, None
        self.k = options.k
        #: the speed threshold: --min-speed, or derived from the log's head (min_speed.derive)
        self.min_speed_choice = (min_speed_mod.given(options.min_speed, units.velocity)
                                 if options.min_speed is not None else None)
        self.t0 = None
        self.last_t = None
        self.last_u = 0.0
        self.samples = 0
        self.u_min, self.u_max = math.inf, -math.inf
        self.max_speed = 0.0
        self.bad = False
        self._waiting: list[dict] = []
        self._waited = 0
        self._offset = 0.0  # added to the times of this run (--combine: runs one after another)
        self._last_time: float | None = None
        self._need = PROBE_INTERVALS
        #: keep the first raw_limit samples as filtered (time, position, held voltage, restart), for
        #: refits of the head with other filters (:mod:`.nonlinear`)
        self.raw_limit = 0
        self.raw_head: list[tuple[np.ndarray, np.ndarray, np.ndarray, bool]] = []
        self._raw_kept = 0

    def prepare(self, dt: float | None, duration: float = math.inf, resolution: float | None = None,
                path: str | None = None, units: AxisUnits | None = None) -> None:
        """What the log says before its samples: the sample time (its metadata's, or None: probed),
        its duration and stated encoder resolution (for the choice of k), its axis units. Filters
        start here when nothing needs the log's head."""
        self.path = path or self.path
        self.duration, self.resolution = duration, resolution
        if self.filters is not None:
            return
        if units is not None:
            self.units = units
            if self.options.min_speed is not None:
                self.min_speed_choice = min_speed_mod.given(self.options.min_speed, units.velocity)
        self.dt = dt
        self.dt_source = "metadata" if dt is not None else "probe"
        # what must be known before filtering: the sample time, and k (or the predicted noise
        # bias at the given k): both from the log's head
        head = HEAD_SAMPLES if self.choose or self.min_speed_choice is None else 0
        self._need = head if dt is not None else max(PROBE_INTERVALS, head)
        if dt is not None and not head:
            self.start(dt, self.k if self.k is not None else DEFAULT_K_SAMPLES * dt)

    @property
    def min_speed(self) -> float:
        return self.min_speed_choice.min_speed

    def start(self, dt: float, k: float) -> None:
        if not (math.isfinite(k) and k >= dt):
            raise ServoCliError(f"invalid --k {k!r}: must be finite and >= the sample time {dt:g} s")
        self.dt, self.k = dt, k
        self.block = self.options.block_seconds or 50 * self.k
        opts = self.options
        strict = (STRICT_SPEED_FACTOR * self.min_speed, opts.max_low_weight / STRICT_WEIGHT_DIVISOR) if self.strict else None
        self.filters = SignalFilters(self.model, k=k, dt=dt, min_speed=self.min_speed,
                                     max_low_weight=opts.max_low_weight, strict=strict)
        p = len(self.model.column_names())
        self.sums = BlockSums(p)
        if self.variants:
            self.sums_strict = BlockSums(p)
            self.sums_head = BlockSums(p)
            common = dict(dt=dt, min_speed=self.min_speed, max_low_weight=opts.max_low_weight)
            self.refits = {
                "k": _Variant(SignalFilters(self.model, k=2 * k, **common), BlockSums(p)),
                "velocity": _Variant(SignalFilters(self.model, k=k, velocity_samples=2 * VELOCITY_K_SAMPLES,
                                                   **common), BlockSums(p)),
            }

    def next_log(self, path: str) -> None:
        """Starts reading another run of the same axis (``--combine``): the filters restart,
        the sums and the sample time go on."""
        self.path = path
        self.last_t = None
        self.t0 = None
        self.last_u = 0.0
        self.bad = False
        # this run's times follow the last one's, from the next block boundary on (no block
        # holds samples of two runs)
        if self._last_time is not None and self.block:
            self._offset = (math.floor(self._last_time / self.block) + 2) * self.block
        if self.filters is not None:
            self.filters.restart()
            for refit in self.refits.values():
                refit.filters.restart()

    def __call__(self, blk: dict) -> None:
        if self.filters is None:
            self._waiting.append(blk)
            self._waited += len(blk["log_time"])
            if self._waited <= self._need:
                return
            self._start_waiting()
            return
        self._block(blk)

    def finish(self) -> None:
        """Processes what waited for the sample time and k (a log shorter than the head)."""
        if self.filters is None and self._waiting:
            self._start_waiting()

    def _start_waiting(self) -> None:
        """The sample time (the metadata's, or by the replay's rule: the median of the first
        PROBE_INTERVALS positive intervals) and k, then the samples that waited."""
        if self.dt is None:
            self.dt = probe_dt((b["log_time"] for b in self._waiting), self.path, "the position topic").dt
        dt = self.dt
        segments = _head_segments(self._waiting, dt, self._usable) if self.choose or self.min_speed_choice is None else []
        if self.choose:
            self.k_choice = choose_k(segments, dt, self.duration, self.k, self.resolution, self.units.position)
            k = self.k_choice.k
        else:
            k = self.k if self.k is not None else DEFAULT_K_SAMPLES * dt
        if self.min_speed_choice is None:
            noise = self.k_choice.noise if self.k_choice is not None else None
            self.min_speed_choice = min_speed_mod.derive(segments, dt, noise, self.resolution, self.units.velocity)
            if self.min_speed_choice is None:
                raise ServoCliError(f"{self.path}: no motion in the log's first {self._waited} samples to derive "
                                    f"--min-speed from (give --min-speed)")
        self.start(dt, k)
        waiting, self._waiting = self._waiting, []
        for b in waiting:
            self._block(b)

    def _block(self, blk: dict) -> None:
        t = np.asarray(blk["log_time"], np.int64)
        x = np.asarray(blk["position"], np.float64)
        u = np.asarray(blk["voltage"], np.float64)
        if self.t0 is None:
            self.t0 = int(t[0])
        u_held = np.concatenate([[self.last_u], u[:-1]])
        self.last_u = float(u[-1])
        good = self._usable(x, u)
        if good.any():
            self.u_min = min(self.u_min, float(np.min(u[good])))
            self.u_max = max(self.u_max, float(np.max(u[good])))
        prev = self.last_t if self.last_t is not None else int(t[0])
        gap = np.diff(t, prepend=prev) > GAP_THRESHOLD * self.dt * 1e9
        good &= self._usable(np.zeros(1), u_held)  # the voltage held over the interval must be usable too
        cut = gap | ~good | np.r_[self.bad, ~good[:-1]]  # a new segment starts at a gap, after a bad sample
        self.last_t = int(t[-1])
        self.bad = not bool(good[-1])
        self.samples += len(t)
        # seconds from the log's start as the replay counts them (a window's times stay the log's)
        time = (np.asarray(blk["time"], np.float64) if "time" in blk else (t - self.t0) * 1e-9) + self._offset
        self._last_time = float(time[-1])
        edges = sorted({0, len(t), *np.flatnonzero(cut).tolist()})
        for s0, s1 in zip(edges[:-1], edges[1:]):
            restart = bool(cut[s0]) and s0 < len(t)
            sel = slice(s0, s1)
            if restart:
                self.filters.restart()
                for refit in self.refits.values():
                    refit.filters.restart()
            if not good[sel].all():  # a bad run: skipped (its segment restarts after it)
                continue
            if self._raw_kept < self.raw_limit:
                take = slice(s0, min(s1, s0 + self.raw_limit - self._raw_kept))
                self.raw_head.append((time[take], x[take], u_held[take], restart or not self.raw_head))
                self._raw_kept += take.stop - take.start
            self._feed(self.filters.push(time[sel], x[sel], u_held[sel]))
            if self.refitting:
                for refit in self.refits.values():
                    rows = refit.filters.push(time[sel], x[sel], u_held[sel])
                    if rows is not None:
                        refit.sums.add_rows(rows.time, self.block, self._design(rows), rows.uf, rows.used)
        if self.refitting and self.samples >= REFIT_SAMPLES:
            self.refitting = False  # the refits' part of the log ends here (their filters' last rows pending)

    def _usable(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The samples the filters may take: replay's bad-sample rule (docs/replay.md, "Bad
        samples"), finite and within ``max_position`` (a linear axis) and ``max_voltage``, so that
        a span replay rejects (and identify reports in ``excluded``) is not fitted either."""
        limits = with_position_limit(ReplayOptions(), self.units)
        with np.errstate(invalid="ignore", over="ignore"):
            return (np.isfinite(x) & np.isfinite(u) & (np.abs(x) <= limits.max_position)
                    & (np.abs(u) <= limits.max_voltage))

    def _design(self, rows: Rows) -> list[np.ndarray]:
        """The design matrix [acc, vel, H g...] (no vel: asymmetric), not assembled."""
        return [rows.acc] + ([rows.vel] if self.model.has_velocity_column else []) + [rows.columns]

    def _feed(self, rows: Rows | None) -> None:
        if rows is None:
            return
        if len(rows.velocity):
            self.max_speed = max(self.max_speed, float(np.max(np.abs(rows.velocity))))
        if self.stats is not None:
            self.stats.add(rows)
        design = self._design(rows)
        self.sums.add_rows(rows.time, self.block, design, rows.uf, rows.used)
        if self.refitting and self.sums_head is not None:  # the refits' part of the log
            self.sums_head.add_rows(rows.time, self.block, design, rows.uf, rows.used)
            self.sums_strict.add_rows(rows.time, self.block, design, rows.uf, rows.used_strict)
        if self.keep:
            if not self.required:  # the check needs only the first KEEP_LIMIT rows
                rows = rows.head(KEEP_LIMIT - self.kept)
                self.keep = self.kept + len(rows.time) < KEEP_LIMIT
            self.rows.append(rows)
            self.kept += len(rows.time)

    def timing(self) -> dict:
        """Which timing path the filters took (the replay's rule, per chunk)."""
        counts = self.filters.path_samples if self.filters is not None else {"fixed-dt": 0, "per-interval": 0}
        fixed, varying = counts["fixed-dt"], counts["per-interval"]
        path = "mixed" if fixed and varying else ("per-interval" if varying else "fixed-dt")
        return {"path": path, "fixed_dt_samples": fixed, "per_interval_samples": varying, "dt": self.dt,
                "dt_source": self.dt_source, "regular_tolerance": REGULAR_TOLERANCE}


def _head_segments(blocks: list[dict], dt: float, usable) -> list[tuple[np.ndarray, np.ndarray]]:
    """The head's good samples (``usable(x, u)``: :meth:`_Reader._usable`) as segments without
    gaps: ``(time [s], position)`` each."""
    t = np.concatenate([np.asarray(b["log_time"], np.int64) for b in blocks])
    x = np.concatenate([np.asarray(b["position"], np.float64) for b in blocks])
    u = np.concatenate([np.asarray(b["voltage"], np.float64) for b in blocks])
    good = usable(x, u)
    cut = np.r_[True, np.diff(t) > GAP_THRESHOLD * dt * 1e9] | ~good | np.r_[False, ~good[:-1]]
    edges = list(np.flatnonzero(cut)) + [len(t)]
    out = []
    for s0, s1 in zip(edges[:-1], edges[1:]):
        if s1 - s0 >= 16 and good[s0:s1].all():
            out.append(((t[s0:s1] - t[0]) * 1e-9, x[s0:s1]))
    return out


@dataclass
class _LogInfo:
    ropts: ReplayOptions
    dt: float | None
    duration: float
    resolution: float | None
    units: AxisUnits = LINEAR


def _replay_options(path: str, options: IdentifyOptions) -> _LogInfo:
    with LogReader(path) as reader:
        meta = reader.metadata.get(topics.METADATA_NAME, {})
        duration = max(reader.end_time - reader.start_time, 0) * 1e-9
    position = options.position or meta.get("position_topic")
    try:
        units = units_of_metadata(meta, options.units)
    except ServoCliError as exc:
        raise ServoCliError(f"{path}: {exc}") from None
    try:
        dt = float(meta["sample_time"]) if "sample_time" in meta else None
    except ValueError:
        raise ServoCliError(f"{path}: metadata sample_time={meta['sample_time']!r} is not a number") from None
    resolution = stated_resolution(meta)
    if resolution is not None and options.position_scale is not None:  # stated in the log's units
        try:
            resolution *= options.position_scale / float(meta.get("position_scale", 1.0))
        except (TypeError, ValueError, ZeroDivisionError):
            resolution = None
    # The estimator is a placeholder (the replay's pipeline only reads and pairs the samples
    # here): a UIO with k = 1000 s is valid at any sample time and costs a few ns a sample.
    ropts = ReplayOptions(estimators=("uio",), position=position, voltage=options.voltage,
                          position_scale=options.position_scale, voltage_gain=options.voltage_gain,
                          parameters=ReplayParameters(a=0.0, b=1.0, k=1e3), uio_form="velocity", t_min=0.0,
                          units=units.kind, start=options.start, end=options.end)
    if options.end is not None or options.start is not None:  # the window's length, at most
        duration = max(0.0, min(duration, options.end if options.end is not None else duration)
                       - (options.start or 0.0))
    return _LogInfo(ropts, dt, duration, resolution, units)


def _read(path: str, model: FrictionModel, options: IdentifyOptions, keep: bool,
          on_progress: Callable[[float], None] | None = None, required: bool = False,
          variants: bool = False, also: tuple = (), reader: _Reader | None = None,
          choose: bool | None = None, stats: bool | None = None) -> tuple[_Reader, list]:
    """Reads a log (and, with ``also``, more runs of the same axis into the same sums) into a
    :class:`_Reader` (``reader``: one of ``model`` to use, e.g. one that consumes the rows,
    :mod:`.nonlinear`); returns it and the replay results (one per log)."""
    info = _replay_options(path, options)
    infos = [_replay_options(os.fspath(other), options) for other in also]
    reader = reader if reader is not None else _Reader(model, options, keep, required, path=path, variants=variants,
                                                       choose=choose, stats=stats)
    reader.prepare(info.dt, info.duration + sum(i.duration for i in infos), info.resolution, path, info.units)
    results = [replay(path, info.ropts, sink=reader, on_progress=on_progress)]
    reader.finish()
    for other, info in zip(also, infos):
        other = os.fspath(other)
        if info.dt is not None and reader.dt is not None and abs(info.dt / reader.dt - 1) > REGULAR_TOLERANCE:
            raise ServoCliError(f"{other}: sample time {info.dt:g} s differs from {path}'s {reader.dt:g} s: "
                                f"--combine needs runs at one sample time")
        reader.next_log(other)
        results.append(replay(other, info.ropts, sink=reader, on_progress=on_progress))
        reader.finish()
    return reader, results


def _excluded(result) -> list[dict]:
    spans = [dict(r) for r in result.rejected]
    spans += [{"time": g.time, "samples": g.missing, "reason": "gap (samples missing)"} for g in result.gaps]
    return spans


# ------------------------------------------------------------------------------------------
# Fitting

def _check_log(path: str, rd: _Reader, options: IdentifyOptions) -> None:
    p = rd.sums.p
    if rd.u_max - rd.u_min <= 0:
        raise ServoCliError(f"{path}: the voltage never changes ({rd.u_min:g}): nothing to identify")
    v = rd.units.velocity
    if rd.max_speed < rd.min_speed:
        raise ServoCliError(f"{path}: no motion (largest speed {rd.max_speed:.3g} {v}, below --min-speed "
                            f"{rd.min_speed:g} {v})")
    need = max(20 * p, int(math.ceil(2 * DEFAULT_K_SAMPLES * 8)))
    if rd.sums.samples < need or rd.sums.blocks < 4:
        raise ServoCliError(
            f"{path}: too short to identify: {rd.sums.samples} usable samples in {rd.sums.blocks} blocks of "
            f"{rd.block:g} s (need >= {need} samples and 4 blocks; usable = moving faster than --min-speed, "
            f"8 k after the start)")


def _sums_from_signals(model: FrictionModel, sig: _Signals, k: float, dt: float, block: float,
                       design: bool = True, used: np.ndarray | None = None) -> tuple[BlockSums, np.ndarray | None]:
    """The block sums of a model's regression on signals in memory (of the rows ``used``,
    default the selection's), and its design matrix ``[acc, vel, H g...]`` (all rows; ``None``
    unless ``design``)."""
    cols = filter_columns(model, sig.velocity, sig.position, sig.starts, k, dt, sig.time)
    base = [sig.acc] + ([sig.vel] if model.has_velocity_column else [])
    sums = BlockSums(len(base) + cols.shape[1])
    sums.add_rows(sig.time, block, base + [cols], sig.uf, sig.used if used is None else used)
    return sums, (np.column_stack(base + [cols]) if design else None)


def _fit_stribeck(model: FrictionModel, sig: _Signals, k, dt, block, speeds: tuple[float, float]) -> FrictionModel:
    """``xs`` by variable projection: a log-spaced scan, then golden section on log xs."""
    def rss(log_xs: float) -> float:
        m = dataclasses.replace(model, kind="stribeck", stribeck_velocity=math.exp(log_xs))
        return solve(_sums_from_signals(m, sig, k, dt, block, design=False)[0]).rss

    lo, hi = math.log(2 * speeds[0]), math.log(max(speeds[1], 4 * speeds[0]))
    grid = np.linspace(lo, hi, 25)
    values = [rss(v) for v in grid]
    i = int(np.argmin(values))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    best = golden_minimum(rss, a, b, atol=1e-4)
    return dataclasses.replace(model, kind="stribeck", stribeck_velocity=math.exp(best))


def _warnings(model: FrictionModel, fit: Fit, values: dict, errors: dict, t: float, causes=(),
              units: AxisUnits = LINEAR) -> list[str]:
    """The identifiability warnings; ``causes``: the diagnosis of a poor fit (its messages are
    warnings too, and they replace the guess at the cause of a wide interval of b or a)."""
    out = []
    what = "a mass" if units.kind == "linear" else "an inertia"
    if fit.rank_deficient:
        out.append(f"the regression is singular or nearly so (condition {fit.condition:.3g}): the log does not "
                   f"excite every parameter; the estimates are a minimum-norm solution")
    if values["b"] <= 0:
        out.append(f"b = {values['b']:.4g} is not {what} (<= 0): a {units.force_name} the model lacks (an external load?) "
                   f"is correlated with the acceleration; the parameters are not physical")
    if values["a"] > 0:
        out.append(f"a = {values['a']:.4g} > 0 is a negative damping: a force the model lacks is correlated "
                   f"with the velocity")
    # Why b or a is undetermined: a force the diagnosis names; else a lack of excitation when the
    # regression is ill-conditioned; else the residual (noise, or a force not found) masks it.
    if causes:
        why_b = why_a = (f"an unmodelled force correlated with the {', '.join(c.cause for c in causes)} masks it "
                         f"(see the diagnosis)")
    elif fit.condition > EXCITATION_CONDITION:
        why_b, why_a = "the acceleration does not excite it (constant velocity?)", "the velocity does not vary enough"
    else:
        why_b = why_a = (f"the residual masks it (noise, or an unmodelled force the diagnosis does not find; the "
                         f"regression is well conditioned, {fit.condition:.3g})")
    checks = {"b": (why_b, WIDE_INTERVAL), "a": (why_a, WIDE_INTERVAL)}
    for name in ("friction_coulomb", "friction_static", "friction_coulomb_positive", "friction_coulomb_negative",
                 "friction_viscous_positive", "friction_viscous_negative", "stribeck_velocity", "ripple_amplitude",
                 "ripple_omega"):
        checks[name] = ("the log does not excite it enough", 2 * WIDE_INTERVAL)
    for name, (why, share) in checks.items():
        if name not in values:
            continue
        half = t * errors.get(name, math.nan)
        value = values[name]
        if not math.isfinite(half) or half > share * abs(value):
            rel = f"+-{100 * half / abs(value):.3g} %" if value != 0 and math.isfinite(half) else "undetermined"
            out.append(f"{name} is not identifiable from this log: {why} (95 % interval {rel})")
    return out + [f"poor fit: {c.message}" for c in causes]


def _check_options(options: IdentifyOptions) -> None:
    if options.friction not in FRICTION_MODELS:
        raise ServoCliError(f"unknown friction model {options.friction!r}: choose {', '.join(FRICTION_MODELS)}")
    if options.min_speed is not None and not (math.isfinite(options.min_speed) and options.min_speed > 0):
        raise ServoCliError(f"invalid --min-speed {options.min_speed!r}: must be finite and > 0")
    if not (math.isfinite(options.max_low_weight) and 0 < options.max_low_weight <= 1):
        raise ServoCliError(f"invalid --max-low-weight {options.max_low_weight!r}: must be in (0, 1]")
    if options.k is not None and not (math.isfinite(options.k) and options.k > 0):
        raise ServoCliError(f"invalid --k {options.k!r}: must be finite and > 0")
    if options.block_seconds is not None and not (math.isfinite(options.block_seconds) and options.block_seconds > 0):
        raise ServoCliError(f"invalid block length {options.block_seconds!r}: must be finite and > 0")
    specs = pf_mod.specs_of(options.position_force)  # one-line errors of parse_spec
    if len(specs) > MAX_TERMS:
        raise ServoCliError(f"--position-force: at most {MAX_TERMS} terms (got {len(specs)})")


def position_force_terms(options: IdentifyOptions) -> tuple[tuple[float, int], ...]:
    """``(period, harmonics)`` of the ``--position-force`` terms (every ``auto`` already resolved)."""
    specs = pf_mod.specs_of(options.position_force)
    if any(s.auto for s in specs):
        raise ValueError("position_force_terms: resolve the auto periods first (identify does)")
    return tuple((s.period, s.harmonics) for s in specs)


def _resolve_auto(path: str, runs: list[str], options: IdentifyOptions,
                  period_errors: dict | None = None) -> IdentifyOptions:
    """``--position-force auto``: a pass over the log(s) with the linear base model (``coulomb``
    for ``stribeck``; no ripple) and the fixed terms, keeping the head; the base period of each
    auto term searched on the head (:func:`.position_force.resolve_auto`), the travel and speeds
    from the whole pass. Returns the options with the periods found. The same pass, without
    the terms, checks the harmonic bound first when the model would have more columns than the
    kernels take (``MAX_COLUMNS``)."""
    specs = pf_mod.specs_of(options.position_force)
    base_kind = "coulomb" if options.friction == "stribeck" else options.friction
    columns = len(FrictionModel(base_kind).column_names()) + 3 + 2 * sum(s.harmonics for s in specs)
    if columns > MAX_COLUMNS:
        rd, _ = _read(path, FrictionModel(base_kind), options, keep=False, also=tuple(runs[1:]), choose=True,
                      stats=True)
        _check_log(" + ".join(runs) if len(runs) > 1 else path, rd, options)
        st = rd.stats
        pf_mod.check_terms(specs, tuple((s.period if not s.auto else st.travel, s.harmonics) for s in specs),
                           st.travel, st.percentile(50), rd.dt, rd.k, rd.units.velocity)  # raises the bound's error
        raise ServoCliError(f"--position-force: {sum(s.harmonics for s in specs)} harmonics in all make "
                            f"{columns} columns with the rest of the model; at most {MAX_COLUMNS}")
    if not any(s.auto for s in specs):
        return options
    fixed = tuple((s.period, s.harmonics) for s in specs if not s.auto)
    base = FrictionModel(base_kind, position_force=fixed)
    rd, _ = _read(path, base, options, keep=True, also=tuple(runs[1:]), choose=True, stats=True)
    _check_log(" + ".join(runs) if len(runs) > 1 else path, rd, options)
    sig = _Signals.concat(rd.rows).head(KEEP_LIMIT)
    st = rd.stats
    found = pf_mod.resolve_auto(specs, base, sig, rd.k, rd.dt, rd.block, _sums_from_signals, st.travel,
                                st.percentile(50), st.percentile(99), period_errors)
    return dataclasses.replace(options, position_force=found, k=rd.k if options.k is None else options.k)


def identify(path_or_reader, options: IdentifyOptions | None = None, *, validate: tuple = (),
             combine: tuple = (), on_progress: Callable[[float], None] | None = None) -> IdentifyResult:
    """Identifies the axis model from a log (a path or an open :class:`LogReader`).

    ``validate``: other logs on which the identified model's relative force error and residual
    rms are computed (cross-validation, same filters and sample selection).
    ``combine``: more runs of the same axis fitted with the first into one model (each run's
    filters started anew, the block-robust covariance over the blocks of all).
    Raises :class:`ServoCliError` (one line naming the file) on bad input.
    """
    options = options or IdentifyOptions()
    _check_options(options)
    path = os.fspath(path_or_reader.path if isinstance(path_or_reader, LogReader) else path_or_reader)
    runs = [path] + [os.fspath(c) for c in combine]
    nonlinear = options.friction == "stribeck" or options.ripple
    requested_k = options.k
    specs = pf_mod.specs_of(options.position_force)  # as requested (auto marked)
    period_errors: dict[int, float] = {}  # auto terms: the period's standard error on the searched head
    searched = _resolve_auto(path, runs, options, period_errors)
    auto_k = searched.k if requested_k is None and searched is not options else None
    options = dataclasses.replace(searched, k=requested_k)  # k chosen again (and reported) by the fit's pass
    if nonlinear:  # in passes over the log, flat in memory (servo_cli/identify/nonlinear.py)
        from servo_cli.identify import nonlinear as nonlinear_mod

        if len(runs) > 1:
            raise ServoCliError("--combine fits the linear models (coulomb, asymmetric); the nonlinear ones "
                                "(stribeck, --ripple) take one log")
        rd, replays, model, fit, cov, nl_var, info = nonlinear_mod.fit(path, options, on_progress)
        fit_warnings = info["warnings"]
        stats = info["stats"]
    else:
        fit_warnings = []
        model = FrictionModel(options.friction, position_force=position_force_terms(options))
        rd, replays = _read(path, model, options, keep=True, on_progress=on_progress, required=options.keep_signals,
                            variants=True, also=tuple(runs[1:]))
        _check_log(" + ".join(runs) if len(runs) > 1 else path, rd, options)
        fit = solve(rd.sums)
        cov, nl_var = fit.cov, {}
        stats = rd.stats
    k, dt, block = rd.k, rd.dt, rd.block
    if auto_k is not None and abs(auto_k / k - 1) > 1e-9:  # cannot happen: the same head, the same choice
        fit_warnings.append(f"--position-force auto: the period was searched at k = {auto_k:g} s, the fit is at "
                            f"k = {k:g} s")
    pf_warnings = (pf_mod.check_terms(specs, model.position_force, stats.travel, stats.percentile(50), dt, k,
                                      rd.units.velocity) if model.position_force else [])
    sig = _Signals.concat(rd.rows) if rd.rows else None
    rd.rows = []  # held once, in sig
    values, errors = named_parameters(model, fit.theta, cov, nl_var)
    t = fit.t95()
    unc, refit_warnings = _uncertainty(model, values, errors, t, rd, nonlinear,
                                       info.get("head_refits") if nonlinear else None)
    # On the first KEEP_LIMIT rows (all rows are held only for --plot).
    head = sig.head(KEEP_LIMIT) if sig is not None else None
    causes = (diagnosis_mod.diagnosis(model, head, k, dt, block, _sums_from_signals)
              if head is not None and diagnosis_mod.is_poor(values, errors, t, fit.relative_error) else [])
    warnings = _warnings(model, fit, values, errors, t, causes, rd.units) + fit_warnings
    warnings += rd.k_choice.warnings if rd.k_choice is not None else []
    warnings += refit_warnings + pf_warnings
    if not options.ripple and options.check_periodicity and head is not None:
        warnings += [w for w in (ripple_mod.periodicity_warning(model, head, k, dt, block, fit,
                                                                _sums_from_signals, rd.units),) if w]
    excluded = []
    for run, replayed in zip(runs, replays):
        excluded += [{**e, "log": run} if len(runs) > 1 else e for e in _excluded(replayed)]
    warnings += _bad_sample_warning(excluded)
    interval95 = {n: unc.interval(n, v) for n, v in values.items()}
    terms = (pf_mod.terms_of(specs, model, values, errors, interval95, stats.travel, period_errors)
             if model.position_force else [])
    result = IdentifyResult(
        source=redact(path), friction=options.friction, ripple=options.ripple, parameters=values, stderr=errors,
        interval95=interval95,
        relative_force_error=fit.relative_error, residual_rms=fit.residual_rms, condition=fit.condition,
        samples=rd.samples, samples_used=fit.samples, blocks=fit.blocks, k=k, dt=dt, min_speed=rd.min_speed,
        warnings=warnings, diagnosis=[c.as_dict() for c in causes], excluded=excluded, model=model,
        theta=fit.theta,
        signals=_plot_signals(model, sig, k, dt, block, fit.theta) if options.keep_signals and sig is not None else None,
        uncertainty=unc, timing=rd.timing(), k_choice=rd.k_choice, runs=runs, units=rd.units,
        min_speed_choice=rd.min_speed_choice, position_force=terms,
    )
    for other in validate:
        result.validation.append(cross_validate(other, result, options))
    return result


def _uncertainty(model: FrictionModel, values: dict, errors: dict, t: float, rd: _Reader, nonlinear: bool,
                 head_refits: dict | None = None) -> tuple[uncertainty.Uncertainty, list[str]]:
    """The refits of :mod:`.uncertainty` (2 k, 2 k_v, the stricter selection) and what they give: the
    statistical and systematic parts of the intervals, and the disagreement warnings. The linear
    models' refits are block sums of the reader (``rd``); the nonlinear ones' are whole fits of
    the log's head (``head_refits``, :func:`.nonlinear.fit`), compared with the same fit of it."""
    need = max(20 * rd.sums.p, 4)
    refits: dict[str, tuple[dict, dict]] = {}
    notes = []
    head = None  # the fit over the refits' part of the log, when they take less than all of it
    if nonlinear:
        base = (head_refits or {}).get("base")
        head = base[0] if base is not None else None
        if head is None:
            notes.append("k, velocity, selection: the log's head has too few usable rows for the refits")
        else:
            for source in ("k", "velocity", "selection"):
                if (head_refits or {}).get(source) is not None:
                    refits[source] = head_refits[source]
                else:
                    notes.append(f"{source}: the refit of the head has too few usable rows")
            notes.append(f"k, velocity, selection: the whole fit (nonlinear parameters searched again) on the "
                         f"log's first {KEEP_LIMIT} samples, against the same fit of them")
    else:
        candidates = {name: refit.sums for name, refit in rd.refits.items()}
        candidates["selection"] = rd.sums_strict
        if rd.sums_head is not None and rd.sums_head.samples < rd.sums.samples:
            head_fit = solve(rd.sums_head)
            if rd.sums_head.blocks >= 4 and not head_fit.rank_deficient:
                head = named_parameters(model, head_fit.theta, head_fit.cov, {})[0]
                notes.append(f"k, velocity, selection: refitted on the first {REFIT_SAMPLES} samples of the log, "
                             f"against the fit of the same samples")
        for source, sums in candidates.items():
            if sums is None:
                continue
            if sums.samples < need or sums.blocks < 4:
                notes.append(f"{source}: the refit has too few samples ({sums.samples} in {sums.blocks} blocks)")
                continue
            f = solve(sums)
            if f.rank_deficient:
                notes.append(f"{source}: the refit is singular")
                continue
            refits[source] = named_parameters(model, f.theta, f.cov, {})
    if head is not None:  # the difference on the same samples, applied to the fit
        refits = {source: ({n: values[n] + v - head[n] for n, v in vals.items() if n in head and n in values}, errs)
                  for source, (vals, errs) in refits.items()}
    noise_bias = rd.k_choice.bias if rd.k_choice is not None else None
    unc = uncertainty.combine(values, errors, t, {s: r[0] for s, r in refits.items()}, noise_bias)
    unc.notes += notes
    strict_speed = STRICT_SPEED_FACTOR * rd.min_speed
    strict_weight = rd.options.max_low_weight / STRICT_WEIGHT_DIVISOR
    unc.variants = {"k": 2 * rd.k, "velocity_k": 2 * VELOCITY_K_SAMPLES * rd.dt,
                    "selection": {"min_speed": strict_speed, "max_low_weight": strict_weight}}
    what = {"k": f"k = {rd.k * 1e3:.4g} ms and 2k", "selection": f"the stricter selection (--min-speed "
            f"{strict_speed:g}, --max-low-weight {strict_weight:g})"}
    warnings = []
    if "k" in refits:  # the selection's refit goes into the intervals without a warning
        vals, errs = refits["k"]
        w = uncertainty.disagreement_warning("k", values, errors, vals, errs, t, what["k"])
        if w:
            warnings.append(w)
    return unc, warnings


def _bad_sample_warning(excluded: list[dict]) -> list[str]:
    bad = sum(s["samples"] for s in excluded if not s["reason"].startswith("gap"))
    if not bad:
        return []
    return [f"{bad} bad sample(s) excluded (non-finite or beyond the limits; the filters restart after each "
            f"span; see 'excluded')"]


def _plot_signals(model, sig: _Signals, k, dt, block, theta) -> dict[str, np.ndarray]:
    _, X = _sums_from_signals(model, sig, k, dt, block)
    return {"time": sig.time, "position": sig.position, "velocity": sig.velocity, "force": sig.uf,
            "prediction": X @ theta, "used": sig.used}


def force_error(path: str, model: FrictionModel, theta: np.ndarray, options: IdentifyOptions,
                k: float | None = None) -> Validation:
    """Relative force error and residual rms of given parameters on a log (same filters, same
    sample selection as the identification)."""
    opts = IdentifyOptions(**{**options.__dict__, "k": k if k is not None else options.k})
    rd, _ = _read(os.fspath(path), model, opts, keep=False)
    if rd.sums.samples == 0:
        raise ServoCliError(f"{path}: no usable samples to validate on")
    rel, rms, n = evaluate(rd.sums, theta)
    return Validation(log=os.fspath(path), relative_force_error=rel, residual_rms=rms, samples=n)


def cross_validate(path: str, result: IdentifyResult, options: IdentifyOptions) -> Validation:
    """The identified model's figures on another log (cross-validation; the fit's --min-speed)."""
    return force_error(path, result.model, result.theta, IdentifyOptions(**{**options.__dict__,
                                                                            "min_speed": result.min_speed}), k=result.k)


def parameters_error(path: str, friction: str, parameters: dict[str, float], options: IdentifyOptions,
                     k: float | None = None, position_force: tuple = ()) -> Validation:
    """Figures of named parameters (e.g. published ones) on a log, computed as for a fit;
    ``position_force``: (period, harmonics) of the terms whose ``position_force_<i>_<n>_amplitude``
    and ``_phase`` the parameters hold."""
    model = FrictionModel(friction, parameters.get("stribeck_velocity"),
                          parameters.get("ripple_omega") if "ripple_amplitude" in parameters else None,
                          tuple(position_force))
    return force_error(path, model, theta_from_parameters(model, parameters), options, k=k)


__all__ = ["IdentifyOptions", "IdentifyResult", "Validation", "identify", "cross_validate", "parameters_error",
           "t_quantile_975"]
