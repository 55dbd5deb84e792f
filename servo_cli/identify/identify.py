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

import math
import os
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from servo_cli.common.errors import ServoCliError
from servo_cli.identify import ripple as ripple_mod
from servo_cli.identify.filters import MAX_LOW_WEIGHT, Rows, SignalFilters, filter_columns
from servo_cli.identify.models import FRICTION_MODELS, FrictionModel, named_parameters, theta_from_parameters
from servo_cli.identify.regression import BlockSums, Fit, evaluate, solve, t_quantile_975
from servo_cli.log import LogReader, topics
from servo_cli.replay.pipeline import GAP_THRESHOLD, ReplayOptions, ReplayParameters, replay

#: Samples whose median interval is the sample time when the log's metadata has none.
PROBE_SAMPLES = 64
#: Default filter constant, in sample times.
DEFAULT_K_SAMPLES = 10
#: Default speed below which the friction model is taken as invalid [m/s].
DEFAULT_MIN_SPEED = 5e-4
#: The residual-periodicity check runs on the first this many filtered rows.
KEEP_LIMIT = 50_000
#: Warn when a 95 % interval's half-width exceeds this share of the value (b, a; friction: 2x).
WIDE_INTERVAL = 0.1


@dataclass
class IdentifyOptions:
    """What to identify and how (``None``: from the log's metadata or the default)."""

    friction: str = "coulomb"
    ripple: bool = False
    k: float | None = None  # filter constant [s]; default DEFAULT_K_SAMPLES dt
    min_speed: float = DEFAULT_MIN_SPEED
    max_low_weight: float = MAX_LOW_WEIGHT  # share of a filtered sample's weight from |v| < min_speed
    block_seconds: float | None = None  # default 50 k
    position: str | None = None
    voltage: str | None = None
    position_scale: float | None = None
    voltage_gain: float | None = None
    ripple_omega_range: tuple[float, float] | None = None  # [rad/m]; default from the data
    keep_signals: bool = False  # keep the filtered signals (for --plot)
    check_periodicity: bool = True  # without --ripple: warn when the residual is periodic in x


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
    validation: list[Validation] = field(default_factory=list)
    excluded: list[dict] = field(default_factory=list)
    model: FrictionModel | None = None
    theta: np.ndarray | None = None
    signals: dict[str, np.ndarray] | None = None

    def as_dict(self) -> dict:
        return {
            "source": self.source,
            "parameters": dict(self.parameters),
            "stderr": dict(self.stderr),
            "interval95": {k: list(v) for k, v in self.interval95.items()},
            "friction": self.friction,
            "ripple": self.ripple,
            "fit": {"relative_force_error": self.relative_force_error, "residual_rms": self.residual_rms,
                    "condition": self.condition, "samples": self.samples, "samples_used": self.samples_used,
                    "blocks": self.blocks},
            "filter": {"k": self.k, "dt": self.dt, "min_speed": self.min_speed},
            "validation": [v.as_dict() for v in self.validation],
            "excluded": list(self.excluded),
            "warnings": list(self.warnings),
        }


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

    @classmethod
    def concat(cls, rows: list[Rows]) -> "_Signals":
        if not rows:
            e = np.empty(0)
            return cls(e, e, e, e, e, e, np.empty(0, bool), np.empty(0, np.int64))
        lengths = np.array([len(r.time) for r in rows])
        offsets = np.r_[0, np.cumsum(lengths)[:-1]]
        starts = offsets[[r.restart for r in rows]]
        cat = lambda name: np.concatenate([getattr(r, name) for r in rows])  # noqa: E731
        return cls(cat("time"), cat("position"), cat("velocity"), cat("acc"), cat("vel"), cat("uf"), cat("used"),
                   starts.astype(np.int64))

    def head(self, n: int) -> "_Signals":
        """The first ``n`` rows."""
        if n >= len(self.time):
            return self
        return _Signals(self.time[:n], self.position[:n], self.velocity[:n], self.acc[:n], self.vel[:n], self.uf[:n],
                        self.used[:n], self.starts[self.starts < n])


class _Reader:
    """Feeds a log's samples, segment by segment, to :class:`SignalFilters` and collects
    the rows' normal equations (and the rows themselves when asked)."""

    def __init__(self, model: FrictionModel, options: IdentifyOptions, keep: bool, required: bool = False) -> None:
        self.model, self.options, self.keep, self.required = model, options, keep, required
        self.filters: SignalFilters | None = None
        self.sums: BlockSums | None = None
        self.rows: list[Rows] = []
        self.kept = 0  # rows kept
        self.dt = self.k = self.block = None
        self.t0 = None
        self.last_t = None
        self.last_u = 0.0
        self.samples = 0
        self.u_min, self.u_max = math.inf, -math.inf
        self.max_speed = 0.0
        self.bad = False
        self._waiting: list[dict] = []

    def start(self, dt: float) -> None:
        self.dt = dt
        self.k = self.options.k if self.options.k is not None else DEFAULT_K_SAMPLES * dt
        if not (math.isfinite(self.k) and self.k >= dt):
            raise ServoCliError(f"invalid --k {self.k!r}: must be finite and >= the sample time {dt:g} s")
        self.block = self.options.block_seconds or 50 * self.k
        self.filters = SignalFilters(self.model, k=self.k, dt=dt, min_speed=self.options.min_speed,
                                     max_low_weight=self.options.max_low_weight)
        self.sums = BlockSums(len(self.model.column_names()))

    def __call__(self, blk: dict) -> None:
        if self.filters is None:  # no sample_time in the metadata: the median interval of the start
            self._waiting.append(blk)
            t = np.concatenate([b["log_time"] for b in self._waiting]).astype(np.int64)
            if len(t) < PROBE_SAMPLES:
                return
            self.start(float(np.median(np.diff(t))) * 1e-9)
            waiting, self._waiting = self._waiting, []
            for b in waiting:
                self._block(b)
            return
        self._block(blk)

    def finish(self) -> None:
        """Processes what waited for the sample time (a log shorter than PROBE_SAMPLES)."""
        if self.filters is None and self._waiting:
            t = np.concatenate([b["log_time"] for b in self._waiting]).astype(np.int64)
            d = np.diff(t)
            self.start(float(np.median(d)) * 1e-9 if len(d) and np.median(d) > 0 else 1.0)
            for b in self._waiting:
                self._block(b)
            self._waiting = []

    def _block(self, blk: dict) -> None:
        t = np.asarray(blk["log_time"], np.int64)
        x = np.asarray(blk["position"], np.float64)
        u = np.asarray(blk["voltage"], np.float64)
        if self.t0 is None:
            self.t0 = int(t[0])
        u_held = np.concatenate([[self.last_u], u[:-1]])
        self.last_u = float(u[-1])
        good = np.isfinite(x) & np.isfinite(u)
        if good.any():
            self.u_min = min(self.u_min, float(np.min(u[good])))
            self.u_max = max(self.u_max, float(np.max(u[good])))
        prev = self.last_t if self.last_t is not None else int(t[0])
        gap = np.diff(t, prepend=prev) > GAP_THRESHOLD * self.dt * 1e9
        good &= np.isfinite(u_held)  # the voltage held over the interval must be known too
        cut = gap | ~good | np.r_[self.bad, ~good[:-1]]  # a new segment starts at a gap, after a bad sample
        self.last_t = int(t[-1])
        self.bad = not bool(good[-1])
        self.samples += len(t)
        time = (t - self.t0) * 1e-9
        edges = sorted({0, len(t), *np.flatnonzero(cut).tolist()})
        for s0, s1 in zip(edges[:-1], edges[1:]):
            if cut[s0] and s0 < len(t):
                self.filters.restart()
            sel = slice(s0, s1)
            ok = good[sel]
            if not ok.all():  # a bad run: skipped (its segment restarts after it)
                continue
            self._feed(self.filters.push(time[sel], x[sel], u_held[sel]))

    def _feed(self, rows: Rows | None) -> None:
        if rows is None:
            return
        if len(rows.velocity):
            self.max_speed = max(self.max_speed, float(np.max(np.abs(rows.velocity))))
        # The design matrix [acc, vel, H g...] (no vel: asymmetric), its used rows, not assembled.
        base = [rows.acc] + ([rows.vel] if self.model.has_velocity_column else [])
        self.sums.add_rows(rows.time, self.block, base + [rows.columns], rows.uf, rows.used)
        if self.keep:
            if not self.required:  # the check needs only the first KEEP_LIMIT rows
                rows = rows.head(KEEP_LIMIT - self.kept)
                self.keep = self.kept + len(rows.time) < KEEP_LIMIT
            self.rows.append(rows)
            self.kept += len(rows.time)


def _replay_options(path: str, options: IdentifyOptions) -> tuple[ReplayOptions, float | None]:
    with LogReader(path) as reader:
        meta = reader.metadata.get(topics.METADATA_NAME, {})
    position = options.position or meta.get("position_topic")
    try:
        dt = float(meta["sample_time"]) if "sample_time" in meta else None
    except ValueError:
        raise ServoCliError(f"{path}: metadata sample_time={meta['sample_time']!r} is not a number") from None
    # The estimator is a placeholder (the replay's pipeline only reads and pairs the samples
    # here): a UIO with k = 1000 s is valid at any sample time and costs a few ns a sample.
    ropts = ReplayOptions(estimators=("uio",), position=position, voltage=options.voltage,
                          position_scale=options.position_scale, voltage_gain=options.voltage_gain,
                          parameters=ReplayParameters(a=0.0, b=1.0, k=1e3), uio_form="velocity", t_min=0.0)
    return ropts, dt


def _read(path: str, model: FrictionModel, options: IdentifyOptions, keep: bool,
          on_progress: Callable[[float], None] | None = None, required: bool = False,
          reader: _Reader | None = None) -> tuple[_Reader, Any]:
    """Reads a log through the filters of ``model`` (``reader``: a :class:`_Reader` of it to use,
    e.g. one that consumes the rows, :mod:`.nonlinear`)."""
    ropts, dt = _replay_options(path, options)
    reader = reader if reader is not None else _Reader(model, options, keep, required)
    if dt is not None:
        reader.start(dt)
    result = replay(path, ropts, sink=reader, on_progress=on_progress)
    reader.finish()
    return reader, result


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
    if rd.max_speed < options.min_speed:
        raise ServoCliError(f"{path}: no motion (largest speed {rd.max_speed:.3g} m/s, below --min-speed "
                            f"{options.min_speed:g} m/s)")
    need = max(20 * p, int(math.ceil(2 * DEFAULT_K_SAMPLES * 8)))
    if rd.sums.samples < need or rd.sums.blocks < 4:
        raise ServoCliError(
            f"{path}: too short to identify: {rd.sums.samples} usable samples in {rd.sums.blocks} blocks of "
            f"{rd.block:g} s (need >= {need} samples and 4 blocks; usable = moving faster than --min-speed, "
            f"8 k after the start)")


def _sums_from_signals(model: FrictionModel, sig: _Signals, k: float, dt: float, block: float,
                       design: bool = True) -> tuple[BlockSums, np.ndarray | None]:
    """The block sums of a model's regression on signals in memory, and its design matrix
    ``[acc, vel, H g...]`` (all rows; ``None`` unless ``design``)."""
    cols = filter_columns(model, sig.velocity, sig.position, sig.starts, k, dt)
    base = [sig.acc] + ([sig.vel] if model.has_velocity_column else [])
    sums = BlockSums(len(base) + cols.shape[1])
    sums.add_rows(sig.time, block, base + [cols], sig.uf, sig.used)
    return sums, (np.column_stack(base + [cols]) if design else None)


def _golden(f: Callable[[float], float], lo: float, hi: float, tol: float) -> float:
    """Minimum of a unimodal f on [lo, hi] (golden-section search)."""
    g = (math.sqrt(5) - 1) / 2
    a, b = lo, hi
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    while b - a > tol:
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
    return 0.5 * (a + b)


def _fit_stribeck(model: FrictionModel, sig: _Signals, k, dt, block, speeds: tuple[float, float]) -> FrictionModel:
    """``xs`` by variable projection: a log-spaced scan, then golden section on log xs."""
    def rss(log_xs: float) -> float:
        m = FrictionModel("stribeck", math.exp(log_xs), model.ripple_omega)
        return solve(_sums_from_signals(m, sig, k, dt, block, design=False)[0]).rss

    lo, hi = math.log(2 * speeds[0]), math.log(max(speeds[1], 4 * speeds[0]))
    grid = np.linspace(lo, hi, 25)
    values = [rss(v) for v in grid]
    i = int(np.argmin(values))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    best = _golden(rss, a, b, 1e-4)
    return FrictionModel("stribeck", math.exp(best), model.ripple_omega)


def _warnings(model: FrictionModel, fit: Fit, values: dict, errors: dict, t: float) -> list[str]:
    out = []
    if fit.rank_deficient:
        out.append(f"the regression is singular or nearly so (condition {fit.condition:.3g}): the log does not "
                   f"excite every parameter; the estimates are a minimum-norm solution")
    if values["b"] <= 0:
        out.append(f"b = {values['b']:.4g} is not a mass (<= 0): a force the model lacks (an external load?) "
                   f"is correlated with the acceleration; the parameters are not physical")
    if values["a"] > 0:
        out.append(f"a = {values['a']:.4g} > 0 is a negative damping: a force the model lacks is correlated "
                   f"with the velocity")
    checks = {"b": ("the acceleration does not excite it (constant velocity?)", WIDE_INTERVAL),
              "a": ("the velocity does not vary enough", WIDE_INTERVAL)}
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
    return out


def _check_options(options: IdentifyOptions) -> None:
    if options.friction not in FRICTION_MODELS:
        raise ServoCliError(f"unknown friction model {options.friction!r}: choose {', '.join(FRICTION_MODELS)}")
    if not (math.isfinite(options.min_speed) and options.min_speed > 0):
        raise ServoCliError(f"invalid --min-speed {options.min_speed!r}: must be finite and > 0")
    if not (math.isfinite(options.max_low_weight) and 0 < options.max_low_weight <= 1):
        raise ServoCliError(f"invalid --max-low-weight {options.max_low_weight!r}: must be in (0, 1]")
    if options.k is not None and not (math.isfinite(options.k) and options.k > 0):
        raise ServoCliError(f"invalid --k {options.k!r}: must be finite and > 0")
    if options.block_seconds is not None and not (math.isfinite(options.block_seconds) and options.block_seconds > 0):
        raise ServoCliError(f"invalid block length {options.block_seconds!r}: must be finite and > 0")


def identify(path_or_reader, options: IdentifyOptions | None = None, *, validate: tuple = (),
             on_progress: Callable[[float], None] | None = None) -> IdentifyResult:
    """Identifies the axis model from a log (a path or an open :class:`LogReader`).

    ``validate``: other logs on which the identified model's relative force error and residual
    rms are computed (cross-validation, same filters and sample selection).
    Raises :class:`ServoCliError` (one line naming the file) on bad input.
    """
    options = options or IdentifyOptions()
    _check_options(options)
    path = os.fspath(path_or_reader.path if isinstance(path_or_reader, LogReader) else path_or_reader)
    nonlinear = options.friction == "stribeck" or options.ripple
    if nonlinear:  # in passes over the log, flat in memory (servo_cli/identify/nonlinear.py)
        from servo_cli.identify import nonlinear as nonlinear_mod

        rd, replayed, model, fit, cov, nl_var, info = nonlinear_mod.fit(path, options, on_progress)
        fit_warnings = info["warnings"]
    else:
        fit_warnings = []
        model = FrictionModel(options.friction)
        rd, replayed = _read(path, model, options, keep=True, on_progress=on_progress, required=options.keep_signals)
        _check_log(path, rd, options)
        fit = solve(rd.sums)
        cov, nl_var = fit.cov, {}
    k, dt, block = rd.k, rd.dt, rd.block
    sig = _Signals.concat(rd.rows) if rd.rows else None
    rd.rows = []  # held once, in sig
    values, errors = named_parameters(model, fit.theta, cov, nl_var)
    t = fit.t95()
    warnings = _warnings(model, fit, values, errors, t) + fit_warnings
    if not options.ripple and options.check_periodicity and sig is not None:
        # On the first KEEP_LIMIT rows (all rows are held only for --plot).
        warnings += [w for w in (ripple_mod.periodicity_warning(model, sig.head(KEEP_LIMIT), k, dt, block, fit,
                                                                _sums_from_signals),) if w]
    excluded = _excluded(replayed)
    warnings += _bad_sample_warning(excluded)
    result = IdentifyResult(
        source=path, friction=options.friction, ripple=options.ripple, parameters=values, stderr=errors,
        interval95={n: (v - t * errors[n], v + t * errors[n]) for n, v in values.items()},
        relative_force_error=fit.relative_error, residual_rms=fit.residual_rms, condition=fit.condition,
        samples=rd.samples, samples_used=fit.samples, blocks=fit.blocks, k=k, dt=dt, min_speed=options.min_speed,
        warnings=warnings, excluded=excluded, model=model, theta=fit.theta,
        signals=_plot_signals(model, sig, k, dt, block, fit.theta) if options.keep_signals and sig is not None else None,
    )
    for other in validate:
        result.validation.append(cross_validate(other, result, options))
    return result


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
    """The identified model's figures on another log (cross-validation)."""
    return force_error(path, result.model, result.theta, options, k=result.k)


def parameters_error(path: str, friction: str, parameters: dict[str, float], options: IdentifyOptions,
                     k: float | None = None) -> Validation:
    """Figures of named parameters (e.g. published ones) on a log, computed as for a fit."""
    model = FrictionModel(friction, parameters.get("stribeck_velocity"),
                          parameters.get("ripple_omega") if "ripple_amplitude" in parameters else None)
    return force_error(path, model, theta_from_parameters(model, parameters), options, k=k)


__all__ = ["IdentifyOptions", "IdentifyResult", "Validation", "identify", "cross_validate", "parameters_error",
           "t_quantile_975"]
