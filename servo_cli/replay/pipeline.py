"""Offline replay: a drive's recorded position and voltage through any estimator.

Only what a drive records is used: the position and the voltage (never the truth topics, which
serve only to score the estimates when present). The log is processed chunk by chunk with every
state carried over (estimators, velocity difference, voltage hold, pairing), so memory stays
flat in the log's length.

Per sample n (docs/design.md): position ``x1[n] = scale * raw``, voltage held over the interval
ending at n ``u[n-1] = gain * raw_voltage[n-1]`` (0 before the first sample), and, for the
estimators that take a velocity, its backward difference ``(x1[n] - x1[n-1]) / dt`` (what a drive
computes). The UIO takes the position directly by default (``uio_form="position"``:
second-order filters, F_hat = F/(ks+1)^2, nothing differentiated), which keeps the encoder's
quantisation out of the estimate far better than (5) on a differenced velocity (docs/replay.md).

Timing (:mod:`.timing`): time is log_time relative to the first sample; the sample time ``dt``
is the log's ``sample_time`` metadata, else the median of the first 1000 intervals (however the
log is chunked). Per sample: an interval within 0.1 % of dt is stepped as dt (the fixed-dt
coefficients), any other with its own length (the per-interval exact step of the C++ classes,
the velocity differenced over that interval; intervals above an estimator's limit split into
equal sub-steps), whatever the block it falls in. The result counts the samples of each kind
(``timing``). A gap (an interval over 1.5 dt) is reported with the number of samples missing,
and the estimators restart after it (their state cannot be carried across missing data).
Intervals off dt by more than 10 % are counted and reported. Bad samples (non-finite or
absurd values, timestamps that do not advance) follow the policy of :class:`_Run`, the same as
the C++ ``Guarded`` (sample_guard.hpp).

``k``: ``--k``, else the log's metadata ``k``, else chosen from the log's head by identify's rule
(:mod:`.choose_k`: the sample time, the encoder resolution, the measured position noise); the
result says which and why (``k_choice``).

Defaults (:mod:`.chain`): with ``k`` given, ``p = L = 1/k`` and ``smo_k = k`` where missing,
and ``sigma`` = 1.5 max |F_hat| of a first UIO pass; the result lists them (``assumed``).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

import numpy as np

from servo_cli.common.errors import ServoCliError
from servo_cli.common.model_file import model_dict
from servo_cli.common.model_force import model_force
from servo_cli.common.redact import redact
from servo_cli.common.units import LINEAR, AxisUnits, units_of_metadata
from servo_cli.sim.metrics import sum_of_squares, worse
from servo_cli.replay.decoder import field_path_factory
from servo_cli.log import LogReader, topics
from servo_cli.log.window import TimeWindow
from servo_cli.log.position_noise import stated_resolution
from servo_cli.replay.chain import (ESTIMATORS, EstimatorChain, apply_defaults, check_required, make_estimators,
                                    needs_k, sigma_from_estimate)
from servo_cli.replay.choose_k import HEAD_SAMPLES, choose_k, head_segments
from servo_cli.replay.online import OnlineIdentification
from servo_cli.replay.output import open_output, replay_metadata
from servo_cli.replay.smooth import METHOD as SMOOTH_METHOD, SmoothSpill, check_smoothable, flags_of, smoothing_filters
from servo_cli.replay.signals import (SignalRef, meta_float, paths_by_topic, resolve_parameters, resolve_scales,
                                      resolve_signals)
from servo_cli.replay.timing import (GAP_THRESHOLD, JITTER_TOLERANCE, REGULAR_TOLERANCE, DtProbe, check_limits,
                                     count_intervals, regular,
                                     interval_limit, probe_dt)

__all__ = ["ESTIMATORS", "UIO_FORMS", "GAP_THRESHOLD", "JITTER_TOLERANCE", "ReplayOptions", "ReplayParameters",
           "ReplayResult", "SignalRef", "make_estimators", "replay", "replay_arrays", "resolve"]

UIO_FORMS = ("position", "velocity")


@dataclass
class ReplayParameters:
    """Plant and estimator parameters of a replay (``None`` = not known)."""

    a: float | None = None
    b: float | None = None
    k: float | None = None
    p: float | None = None
    L: float | None = None
    sigma: float | None = None
    smo_k: float | None = None


@dataclass
class ReplayOptions:
    """What to replay and how (``None`` fields come from the log's metadata)."""

    estimators: tuple[str, ...] = ESTIMATORS
    position: str | None = None
    voltage: str | None = None
    truth: str | None = None
    position_scale: float | None = None
    voltage_gain: float | None = None
    parameters: ReplayParameters = field(default_factory=ReplayParameters)
    uio_form: str = "position"
    t_min: float = 0.1
    pair_tolerance: float | None = None  # [s]; default dt/4
    #: ``|x1|`` beyond this is a bad sample; None: 1e3 m on a linear axis, no bound on a rotary one
    #: (an angle accumulates over turns: a motor at 3000 rpm passes 1e3 rad in 3.2 s)
    max_position: float | None = None
    max_voltage: float = 1e6  # |u| beyond this (after the gain) is a bad sample
    model: dict | None = None  # a model file's tables (--model), recorded in the output's metadata
    model_file: str | None = None  # its name, for the summary and the output's metadata
    #: --compensate-model: subtract the model's force F_model(x, v) from the voltage before the
    #: estimators (common.model_force; EstimatorChain): the estimates are then the residual.
    compensate_model: bool = False
    start: float | None = None  # [s] from the log's start (its first replayed sample): the window's first time
    end: float | None = None  # [s] from the log's start: the window's last time (None: to the log's end)
    units: str | None = None  # "linear" or "rotary" (--units); None: the log's axis_units metadata
    #: --smooth: also a zero-lag estimate ``<estimator>_smooth`` of each (linear) estimator:
    #: its low-pass run again backward in time (replay/smooth.py, docs/replay.md)
    smooth: bool = False

    @property
    def window(self) -> TimeWindow | None:
        """``start``/``end`` as a :class:`TimeWindow` (``None``: the whole log)."""
        return None if self.start is None and self.end is None else TimeWindow(self.start, self.end)


@dataclass
class Gap:
    time: float  # time of the first sample after the gap [s]
    missing: int  # samples missing (interval / dt - 1, rounded)


@dataclass
class ReplayResult:
    """Summary of a replay (and the estimates when kept)."""

    source: str
    output: str | None
    samples: int
    rate_hz: float
    dt: float
    duration: float
    estimators: tuple[str, ...]
    uio_form: str
    position: str
    voltage: str
    parameters: dict[str, float]
    gaps: list[Gap] = field(default_factory=list)
    irregular_intervals: int = 0
    dropped_unpaired: int = 0
    rejected: list[dict] = field(default_factory=list)
    metrics: dict[str, dict[str, float]] | None = None
    truth: str | None = None
    estimate_stats: dict[str, dict[str, float]] | None = None
    signals: dict[str, np.ndarray] | None = None
    #: How the samples were stepped: {"path": "fixed-dt" | "per-interval" | "mixed",
    #: "fixed_dt_samples" (after an interval within 0.1 % of dt: stepped as dt),
    #: "per_interval_samples" (after any other interval but a gap: stepped with its own length),
    #: "dt_source", "probe_intervals"}; counted per sample (the first sample and those after a
    #: gap have no interval to step), so whatever the blocks.
    timing: dict = field(default_factory=dict)
    #: Parameters the replay assumed (defaults), e.g. {"p": 1000.0, "sigma": 42.0}.
    assumed: dict[str, float] = field(default_factory=dict)
    #: What the reader could not read of a recovered (truncated) log: ``LogReader.damage``.
    damage: object | None = None
    #: The window replayed: {"start", "end"} as given, "first"/"last" (the times [s] of the first
    #: and last sample replayed, from the log's start) and "log_start_ns" (the log's start, its
    #: log_time); None for the whole log.
    window: dict | None = None
    #: --compensate-model: the estimates are the residual F - F_model of ``model_file``.
    compensated_model: bool = False
    model_file: str | None = None
    #: What was subtracted (ModelForce.describe), with --compensate-model.
    model_force: dict | None = None
    #: Estimates that are not finite (NaN or infinite: a diverged estimator), per estimator:
    #: its statistics and metrics are then NaN (null in JSON), never a number (docs/errors.md).
    non_finite: dict[str, int] = field(default_factory=dict)
    #: The axis units (the log's axis_units metadata or --units): the estimates in N or N m.
    units: AxisUnits = LINEAR
    #: Where k came from and why: {"k", "source": "option" | "metadata" | "log", "reason", ...}
    #: (:func:`_k_choice`); None when no estimator needs k.
    k_choice: dict | None = None
    #: --smooth: {"estimators": {name: {"column", "tau", "order"}}, "method"}; None without it.
    smooth: dict | None = None
    #: --online-identify: the final estimates and how k and min_speed were chosen
    #: (:meth:`.online.OnlineIdentification.as_dict`); None without it.
    online_identification: dict | None = None

    def non_finite_message(self) -> str | None:
        """One line naming the estimators whose estimates are not finite, else None."""
        if not self.non_finite:
            return None
        what = ", ".join(f"{n} at {c} of {self.samples} samples" for n, c in self.non_finite.items())
        return (f"{self.source}: estimates are not finite (NaN or infinite: the estimator diverged; check the "
                f"parameters) for {what}: their statistics and metrics are NaN")

    def as_dict(self) -> dict:
        out = {
            "output": self.output,
            "samples": self.samples,
            "rate_hz": self.rate_hz,
            "source": self.source,
            "dt": self.dt,
            "duration": self.duration,
            "estimators": list(self.estimators),
            "uio_form": self.uio_form,
            "position": self.position,
            "voltage": self.voltage,
            "parameters": self.parameters,
            "gaps": [{"time": g.time, "missing": g.missing} for g in self.gaps],
            "irregular_intervals": self.irregular_intervals,
            "dropped_unpaired": self.dropped_unpaired,
            "rejected": self.rejected,
            "estimate_stats": self.estimate_stats,
            "timing": self.timing,
            "assumed": self.assumed,
            "window": self.window,
            "units": self.units.as_dict(),
            "compensated_model": self.compensated_model,
            "k_choice": self.k_choice,
        }
        if self.smooth is not None:
            out["smooth"] = self.smooth
        if self.online_identification is not None:
            out["online_identification"] = self.online_identification
        if self.compensated_model:
            out["model_file"] = self.model_file
            out["model_force"] = self.model_force
            out["estimates_are"] = "the residual F - F_model: the force the model does not explain"
        if self.damage is not None:
            span = getattr(self.damage, "time_span", None)
            out["damage"] = {"reason": getattr(self.damage, "reason", ""),
                             "lost_bytes": getattr(self.damage, "lost_bytes", None),
                             "time_span": None if span is None else list(span)}
        if self.metrics is not None:
            out["metrics"] = self.metrics
            out["truth"] = self.truth
        if self.non_finite:
            out["non_finite_estimates"] = {"samples": dict(self.non_finite), "reason": self.non_finite_message()}
        return out


# ------------------------------------------------------------------------------------------
# Resolving options against the log's metadata (:mod:`.signals`, :mod:`.chain`)

def resolve(reader: LogReader, options: ReplayOptions, *, sigma_derivable: bool = False, k_choosable: bool = False
            ) -> tuple[SignalRef, SignalRef, SignalRef | None, dict]:
    """Topics, scales and parameters from the options, else the log's metadata, else the
    documented defaults (``res["assumed"]``); a required parameter missing is an error.

    ``k_choosable``: a ``k`` that neither gives is left to be chosen from the log
    (``res["choose_k"]``; :func:`_k_choice`), its defaults (p, L, smo_k) filled then."""
    path = reader.path
    meta = reader.metadata.get(topics.METADATA_NAME, {})
    position, voltage, truth = resolve_signals(reader, options, meta)
    scale, gain = resolve_scales(options, meta, path)
    params = resolve_parameters(options, meta, path)
    model_k = ((options.model or {}).get("estimators") or {}).get("k")
    k_source = ("option" if options.parameters.k is not None else "model" if model_k is not None
                else ("metadata" if params.get("k") is not None else None))
    choose = k_choosable and k_source is None and needs_k(params, options.estimators)
    if choose:  # what else is missing is an error now, before the log is read
        pending = dict(params, k=1.0)
        apply_defaults(pending, options.estimators)
        check_required(pending, options.estimators, path, sigma_derivable=sigma_derivable)
        assumed: dict[str, float] = {}
    else:
        assumed = apply_defaults(params, options.estimators)
        check_required(params, options.estimators, path, sigma_derivable=sigma_derivable)
    try:
        units = units_of_metadata(meta, options.units)
    except ServoCliError as exc:
        raise ServoCliError(f"{path}: {exc}") from None
    return position, voltage, truth, {"scale": scale, "gain": gain, "params": params, "assumed": assumed,
                                      "sample_time": meta_float(meta, "sample_time", path), "units": units,
                                      "k_source": k_source, "choose_k": choose, "meta": meta}


#: What beta weighs in replay's reason (:func:`.choose_k.choose_k`'s ``subject``).
K_SUBJECT = "share of position noise in the variance of s^2 H x (the UIO's b x'' term, H = 1/(ks+1)^2)"


def _k_choice(reader: LogReader, options: ReplayOptions, res: dict, position: SignalRef, voltage: SignalRef,
              dt: float, tol_ns: int) -> dict | None:
    """Where ``k`` comes from, and why: ``--k``, else the log's metadata, else (``res["choose_k"]``)
    chosen from the log's first HEAD_SAMPLES paired samples (within the window) by
    :func:`.choose_k.choose_k`, which then sets ``res["params"]["k"]`` and its defaults. A
    model file's ``[estimators] k`` comes before the metadata (:func:`.signals.resolve_parameters`);
    its ``[identification] k`` (identify's filters) is not used (docs/replay.md, "k from the log")."""
    params = res["params"]
    if not res["choose_k"]:
        if params.get("k") is None:
            return None
        why = {"option": "--k", "model": "the model file's [estimators]"}.get(res["k_source"], "the log's metadata")
        return {"k": params["k"], "source": res["k_source"], "reason": f"k = {params['k'] * 1e3:.4g} ms ({why})"}
    segments, resolution, duration = read_head(reader, options, res, position, voltage, dt, tol_ns)
    choice = choose_k(segments, dt, duration, None, resolution, res["units"].position, subject=K_SUBJECT)
    params["k"] = choice.k
    res["assumed"].update(apply_defaults(params, options.estimators))
    out = choice.as_dict()
    out["noise_share"] = out.pop("predicted_bias_b")
    out["noise_share_bound"] = out.pop("bias_bound")
    out["warnings"] = []
    if choice.warnings and choice.noise is not None:  # identify's wording is about b: replay's own
        share = "all" if choice.bias == math.inf else f"{100 * choice.bias:.2g} %"
        out["warnings"].append(f"the position noise ({choice.noise.describe(res['units'].position)}) is {share} of "
                               f"the variance of the UIO's b x'' term at the chosen k = {choice.k * 1e3:.4g} ms (bound "
                               f"{100 * out['noise_share_bound']:g} %; the log's length allows no larger k); give --k")
    return out


def read_head(reader: LogReader, options: ReplayOptions, res: dict, position: SignalRef, voltage: SignalRef,
              dt: float, tol_ns: int) -> tuple[list, float | None, float]:
    """The log's first HEAD_SAMPLES paired samples (within the window) as gap-free segments
    (:func:`.choose_k.head_segments`), the stated encoder resolution in the replay's units, and the
    duration replayed: what the choices of ``k`` and ``min_speed`` weigh (read once, kept in
    ``res["head"]``)."""
    if "head" in res:
        return res["head"]
    ts, xs, us, n = [], [], [], 0
    blocks = _PairedBlocks(reader, position, voltage, None, tol_ns, options.window)
    for t, x, u, _ in blocks:
        ts.append(t)
        xs.append(x * res["scale"])
        us.append(u)
        n += len(t)
        if n >= HEAD_SAMPLES:
            break
    if not ts:
        raise ServoCliError(f"{reader.path}: no paired position and voltage samples to choose k from: give --k")
    t, x, u = np.concatenate(ts)[:HEAD_SAMPLES], np.concatenate(xs)[:HEAD_SAMPLES], np.concatenate(us)[:HEAD_SAMPLES]
    segments = head_segments(t, x, np.isfinite(x) & np.isfinite(u), dt)
    meta = res["meta"]
    resolution = stated_resolution(meta)
    if resolution is not None and options.position_scale is not None:  # stated in the log's units
        try:
            resolution *= options.position_scale / float(meta.get("position_scale", 1.0))
        except (TypeError, ValueError, ZeroDivisionError):
            resolution = None
    duration = max(reader.end_time - reader.start_time, 0) * 1e-9
    if options.window is not None:
        duration = max(min(duration, options.window.end if options.window.end is not None else math.inf)
                       - (options.window.start or 0.0), 0.0)
    res["head"] = (segments, resolution, duration)
    return res["head"]


# ------------------------------------------------------------------------------------------
# Streams

class _Pairer:
    """Pairs two time-stamped streams (position a, voltage b) sample by sample, nearest within
    a tolerance, in chunks. Samples of one stream before the other starts, or after it ends,
    are dropped (and counted); any other sample without a partner is an error."""

    def __init__(self, tolerance_ns: int) -> None:
        self.tol = int(tolerance_ns)
        e = np.empty(0, np.int64)
        self.a_t, self.a_v, self.b_t, self.b_v = e, np.empty(0), e, np.empty(0)
        self.first_a = self.first_b = None
        self.last_a = self.last_b = None
        self.dropped = 0

    def push(self, at, av, bt, bv, final: bool = False):
        if len(at):
            self.first_a = int(at[0]) if self.first_a is None else self.first_a
            self.last_a = int(at[-1])
        if len(bt):
            self.first_b = int(bt[0]) if self.first_b is None else self.first_b
            self.last_b = int(bt[-1])
        self.a_t, self.a_v = np.concatenate([self.a_t, at]), np.concatenate([self.a_v, av])
        self.b_t, self.b_v = np.concatenate([self.b_t, bt]), np.concatenate([self.b_v, bv])
        empty = (np.empty(0, np.int64), np.empty(0), np.empty(0))
        if final:
            horizon = np.iinfo(np.int64).max
        elif len(self.a_t) and len(self.b_t):
            horizon = int(min(self.a_t[-1], self.b_t[-1])) - self.tol
        else:
            return empty
        na = int(np.searchsorted(self.a_t, horizon, side="right"))
        at, av = self.a_t[:na], self.a_v[:na]
        bt_all, bv_all = self.b_t, self.b_v
        matched_b = np.zeros(len(bt_all), bool)
        idx = np.zeros(len(at), np.int64)
        ok = np.zeros(len(at), bool)
        if len(at) and len(bt_all):
            right = np.clip(np.searchsorted(bt_all, at), 0, len(bt_all) - 1)
            left = np.clip(right - 1, 0, len(bt_all) - 1)
            idx = np.where(np.abs(bt_all[left] - at) <= np.abs(bt_all[right] - at), left, right)
            ok = np.abs(bt_all[idx] - at) <= self.tol
            if len(np.unique(idx[ok])) != int(ok.sum()):
                dup = idx[ok][np.flatnonzero(np.diff(idx[ok]) == 0)[0]]
                raise ServoCliError(f"unpaired timestamps: two position samples pair with the voltage sample at "
                                    f"log_time {int(bt_all[dup])} ns (the topics' rates differ?)")
            matched_b[idx[ok]] = True
        self._check_unmatched(at[~ok], self.first_b, self.last_b if final else None, "position", "voltage")
        # voltage samples that no later position sample can reach are settled now
        settled = bt_all <= (horizon - self.tol if not final else np.iinfo(np.int64).max)
        self._check_unmatched(bt_all[settled & ~matched_b], self.first_a, self.last_a if final else None, "voltage", "position")
        keep_b = ~(settled | matched_b)
        self.a_t, self.a_v = self.a_t[na:], self.a_v[na:]
        self.b_t, self.b_v = bt_all[keep_b], bv_all[keep_b]
        return at[ok], av[ok], bv_all[idx[ok]]

    def _check_unmatched(self, times, other_first, other_last, what, other):
        if not len(times):
            return
        lead = times < (other_first if other_first is not None else np.iinfo(np.int64).max) - self.tol
        trail = times > other_last + self.tol if other_last is not None else np.zeros(len(times), bool)
        bad = ~(lead | trail)
        if bad.any():
            t = int(times[np.argmax(bad)])
            raise ServoCliError(
                f"unpaired timestamps: no {other} sample within {self.tol * 1e-9:g} s of the {what} sample at "
                f"log_time {t} ns (pass --pair-tolerance, or check the topics' rates)"
            )
        self.dropped += len(times)


class _PairedBlocks:
    """Iterates (log_time, raw position, raw voltage, truth or None) blocks, paired by time,
    within ``window`` when given.

    The log's start ``t0`` is the first paired sample (the one at 0 s in a replay's output).
    The pairing runs from there as for the whole log (a sample pairs as it would without the
    window); the blocks yielded hold only the window's samples, and the log is not read past
    the window's end. A position or voltage topic without a message is an error naming it.
    """

    def __init__(self, reader: LogReader, position: SignalRef, voltage: SignalRef, truth: SignalRef | None, tol_ns: int,
                 window: TimeWindow | None = None):
        self.reader, self.position, self.voltage, self.truth = reader, position, voltage, truth
        self.pairer = None if position.topic == voltage.topic else _Pairer(tol_ns)
        self.window = window
        self.t0: int | None = None  # the log's start: its first paired sample [ns]
        self.last_t: int | None = None  # the last paired sample read [ns]
        self._messages = {position.topic: 0, voltage.topic: 0}
        self._truth_t = np.empty(0, np.int64)
        self._truth_v = np.empty(0)

    @property
    def dropped(self) -> int:
        return 0 if self.pairer is None else self.pairer.dropped

    def _truth_at(self, t: np.ndarray) -> np.ndarray:
        """Truth samples at exactly the times t (NaN where none), from what has been read."""
        n = len(t)
        if n and len(self._truth_t) >= n and int(self._truth_t[0]) == int(t[0]) and np.array_equal(self._truth_t[:n], t):
            out = self._truth_v[:n].copy()  # the usual case: the truth logged at the same times
            self._truth_t, self._truth_v = self._truth_t[n:], self._truth_v[n:]
            return out
        out = np.full(n, np.nan)
        if len(self._truth_t):
            idx = np.clip(np.searchsorted(self._truth_t, t), 0, len(self._truth_t) - 1)
            hit = self._truth_t[idx] == t
            out[hit] = self._truth_v[idx[hit]]
            keep = int(np.searchsorted(self._truth_t, t[-1], side="right")) if len(t) else 0
            self._truth_t, self._truth_v = self._truth_t[keep:], self._truth_v[keep:]
        return out

    def __iter__(self):
        paired = self._paired()
        try:
            for t, x, u, tr in paired:
                if self.t0 is None:
                    self.t0 = int(t[0])
                self.last_t = int(t[-1])
                if self.window is None:
                    yield t, x, u, tr
                    continue
                lo, hi = self.window.bounds_ns(self.t0)
                keep = (t >= lo) & (t <= hi)
                last = int(t.max())
                if not keep.all():
                    t, x, u, tr = t[keep], x[keep], u[keep], (None if tr is None else tr[keep])
                if len(t):
                    yield t, x, u, tr
                if last > hi:  # paired times do not decrease: every later sample is past the end
                    return
        finally:
            paired.close()

    def _check_messages(self) -> None:
        for topic, count in self._messages.items():
            if count == 0:
                raise ServoCliError(f"{self.reader.path}: topic {topic} has no messages")

    def _paired(self):
        position, voltage, truth = self.position, self.voltage, self.truth
        fields = paths_by_topic(position, voltage, truth)
        for block in self.reader.iter_blocks(list(fields), fields):
            p = block[position.topic]
            self._messages[position.topic] += len(p["log_time"])
            if voltage.topic != position.topic:
                self._messages[voltage.topic] += len(block[voltage.topic]["log_time"])
            if truth is not None:
                tb = block[truth.topic]
                self._truth_t = np.concatenate([self._truth_t, tb["log_time"].astype(np.int64)])
                self._truth_v = np.concatenate([self._truth_v, tb[truth.path].astype(np.float64)])
            if self.pairer is None:
                t = np.asarray(p["log_time"], np.int64)
                x = np.asarray(p[position.path], np.float64)
                u = np.asarray(p[voltage.path], np.float64)
            else:
                v = block[voltage.topic]
                t, x, u = self.pairer.push(p["log_time"].astype(np.int64), p[position.path].astype(np.float64),
                                           v["log_time"].astype(np.int64), v[voltage.path].astype(np.float64))
            if len(t):
                yield t, x, u, (self._truth_at(t) if truth is not None else None)
        self._check_messages()
        if self.pairer is not None:
            e = np.empty(0, np.int64)
            t, x, u = self.pairer.push(e, np.empty(0), e, np.empty(0), final=True)
            if len(t):
                yield t, x, u, (self._truth_at(t) if truth is not None else None)


class _Stats:
    """Mean, rms, min and max of each estimate over t >= t_min (streamed)."""

    def __init__(self, names, t_min):
        self.t_min = t_min
        self.acc = {n: [0.0, 0.0, math.inf, -math.inf] for n in names}
        self.n = 0

    def add(self, time, estimates):
        w = time >= self.t_min
        whole = bool(w[0])  # time increases: past t_min from the first sample on
        if not whole and not w[-1]:
            return
        self.n += len(time) if whole else int(w.sum())
        for name, f in estimates.items():
            x = f if whole else f[w]
            a = self.acc[name]
            a[0] += float(x.sum())
            a[1] += sum_of_squares(x)
            lo, hi = float(x.min()), float(x.max())
            a[2] = lo if (lo != lo or lo < a[2]) else a[2]  # NaN wins (min/max would drop it)
            a[3] = hi if (hi != hi or hi > a[3]) else a[3]

    def result(self):
        if self.n == 0:
            return None
        return {n: {"mean": a[0] / self.n, "rms": math.sqrt(a[1] / self.n), "min": a[2], "max": a[3]} for n, a in self.acc.items()}


class _Metrics:
    def __init__(self, names, t_min):
        self.t_min = t_min
        self.sq = {n: 0.0 for n in names}
        self.mx = {n: 0.0 for n in names}
        self.n = 0

    def add(self, time, truth, estimates):
        w = (time >= self.t_min) & np.isfinite(truth)
        whole = bool(w.all())
        if not whole and not w.any():
            return
        self.n += len(w) if whole else int(w.sum())
        for name, f in estimates.items():
            e = truth - f if whole else truth[w] - f[w]
            self.sq[name] += sum_of_squares(e)
            self.mx[name] = worse(self.mx[name], float(np.max(np.abs(e))))

    def result(self):
        if self.n == 0:
            return None
        return {n: {"rms": math.sqrt(self.sq[n] / self.n), "max": self.mx[n]} for n in self.sq}


# ------------------------------------------------------------------------------------------

def replay(
    path: str | os.PathLike[str],
    options: ReplayOptions | None = None,
    *,
    output: str | os.PathLike[str] | None = None,
    sink: Callable[[dict], None] | None = None,
    keep: bool = False,
    on_progress: Callable[[float], None] | None = None,
    online: OnlineIdentification | None = None,
) -> ReplayResult:
    """Replays a log through the chosen estimators.

    Parameters
    ----------
    path : str
        MCAP log (or anything :class:`~servo_cli.log.LogReader` opens).
    options : ReplayOptions
    output : str, optional
        Where to write the estimates, ``.mcap`` or ``.csv`` (see :mod:`.output`);
        written atomically, so a failure leaves no partial file.
    sink : callable, optional
        Called with each processed block: ``{"log_time": int64 ns, "time": s, "position",
        "voltage", "<estimator>": F_hat, ["truth"]}`` (the output writers).
    keep : bool
        Keep the whole estimates in ``result.signals`` (for small logs and tests).
    on_progress : callable, optional
        Called with the fraction of the log's time span done.
    online : OnlineIdentification, optional
        ``--online-identify``: its k and min_speed chosen from the log's head, then fed every
        block before the writers (its traces go to the output: :mod:`.online`, :mod:`.output`);
        the final estimates in ``result.online_identification``.
    """
    options = options or ReplayOptions()
    _check_options(options)
    path = os.fspath(path)
    paths: dict[str, list[str]] = {}  # filled once the topics are resolved; read by the factory
    with LogReader(path, decoder_factories=[field_path_factory(paths)]) as reader:
        setup = _setup(reader, options, paths, online)
        filters = smoothing_filters(options.estimators, setup.params, options.uio_form) if options.smooth else {}
        columns = tuple(options.estimators) + tuple(f"{n}_smooth" for n in filters)
        writer = None if output is None else open_output(os.fspath(output), columns,
                                                         replay_metadata(path, setup.summary()),
                                                         truth=setup.truth is not None,
                                                         online=None if online is None else online.fields)
        run = _Run(with_position_limit(options, setup.units), setup.chain, setup.probe.dt, setup.scale, setup.gain,
                   setup.truth is not None, per_interval=setup.per_interval_only)
        sinks = [f for f in (online, writer, sink) if f is not None]  # the traces first: the writers take them
        if filters:
            smoothed = _stream_smoothed(reader, setup.blocks, run, sinks, writer, keep, on_progress, filters,
                                        options.t_min)
        else:
            _stream(reader, setup.blocks, run, sinks, writer, keep, on_progress)
        dropped = setup.blocks.dropped
        damage = getattr(reader, "damage", None)
    result = _result(path, output, options, setup, run, dropped, keep)
    result.damage = damage
    if online is not None:
        result.online_identification = online.as_dict()
    if filters:
        stats, metrics = smoothed
        if result.estimate_stats is not None and stats.result() is not None:
            result.estimate_stats.update(stats.result())
        if result.metrics is not None and metrics is not None and metrics.result() is not None:
            result.metrics.update(metrics.result())
        result.smooth = {"estimators": {n: {"column": f"{n}_smooth", "tau": tau, "order": order}
                                        for n, (tau, order) in filters.items()}, "method": SMOOTH_METHOD}
    return result


def _stream_smoothed(reader, blocks, run, sinks, writer, keep, on_progress, filters, t_min):
    """--smooth: the causal pass with every block spilled to disk, the backward pass over the
    spilled blocks (last to first), then the blocks in forward order with ``<name>_smooth`` to
    the sinks; returns the smoothed columns' statistics and metrics."""
    names = [f"{n}_smooth" for n in filters]
    stats = _Stats(names, t_min)
    metrics = _Metrics(names, t_min) if run.metrics is not None else None
    run.spill = SmoothSpill(filters)
    try:
        try:
            _stream(reader, blocks, run, [], None, False, on_progress)
            run.spill.backward()
            for blk in run.spill.blocks():
                since = blk.pop("since")
                smooth = {n: blk[n] for n in names}
                stats.add(since, smooth)
                if metrics is not None:
                    metrics.add(since, blk["truth"], smooth)
                for f in sinks:
                    f(blk)
                if keep:
                    run.kept.append(blk)
            if writer is not None:
                writer.close()
        except BaseException:
            if writer is not None:
                writer.abort()
            raise
    finally:
        run.spill.close()
    return stats, metrics


def _first_uio_pass(path: str, options: ReplayOptions, params: dict) -> float:
    """sigma from a first replay of the UIO alone (position form, whole log, no output), with
    the SMO's filter constant when k is not given."""
    k = params.get("k") if params.get("k") is not None else params.get("smo_k")
    first = ReplayOptions(**{**options.__dict__, "estimators": ("uio",), "uio_form": "position", "t_min": 0.0,
                             "parameters": ReplayParameters(a=params["a"], b=params["b"], k=k)})
    stats = replay(path, first).estimate_stats or {}
    if "uio" not in stats:
        raise ServoCliError(f"{path}: cannot derive sigma (the first UIO pass has no estimate): give --sigma")
    return sigma_from_estimate(stats["uio"]["min"], stats["uio"]["max"])


@dataclass
class _Setup:
    """What :func:`replay` resolves before streaming."""

    position: SignalRef
    voltage: SignalRef
    truth: SignalRef | None
    scale: float
    gain: float
    params: dict
    assumed: dict
    probe: DtProbe
    per_interval_only: bool
    chain: EstimatorChain
    blocks: "_PairedBlocks"
    options: ReplayOptions
    units: AxisUnits = LINEAR
    k_choice: dict | None = None

    def summary(self) -> dict:
        return {"estimators": list(self.options.estimators), "uio_form": self.options.uio_form, "dt": self.probe.dt,
                "axis_units": self.units.kind,
                "parameters": self.params, "position": str(self.position), "voltage": str(self.voltage),
                "position_scale": self.scale, "voltage_gain": self.gain,
                "model": None if self.options.model is None else model_dict(self.options.model),
                "compensated_model": self.options.compensate_model,
                **({"model_file": self.options.model_file} if self.options.compensate_model else {}),
                **({"window": self.options.window.as_dict()} if self.options.window is not None else {})}


def _setup(reader: LogReader, options: ReplayOptions, paths: dict, online: OnlineIdentification | None = None) -> _Setup:
    """Signals, parameters (with defaults), the sample time and its limits, the chain; with
    ``online``, its k and min_speed chosen from the log's head."""
    derive_sigma = "smo" in options.estimators and options.parameters.sigma is None
    position, voltage, truth, res = resolve(reader, options, sigma_derivable=derive_sigma, k_choosable=True)
    if options.compensate_model:  # the estimates are a residual, not F: nothing to score against the true F
        truth = None
    paths.update(paths_by_topic(position, voltage, truth))
    params, assumed = res["params"], res["assumed"]
    if res["sample_time"] is not None:
        probe = DtProbe(res["sample_time"], 0, "metadata")
    else:
        times = (b[position.topic]["log_time"] for b in
                 reader.iter_blocks([position.topic], {position.topic: [position.path]}))
        probe = probe_dt(times, reader.path, position.topic)
    tol = options.pair_tolerance if options.pair_tolerance is not None else 0.25 * probe.dt
    k_choice = _k_choice(reader, options, res, position, voltage, probe.dt, int(round(tol * 1e9)))
    per_interval_only = check_limits(options.estimators, params, probe, reader.path)
    if params.get("sigma") is None and "smo" in options.estimators:
        params["sigma"] = assumed["sigma"] = _first_uio_pass(reader.path, options, params)
    # the estimators' own dt: the measured one, or (within the slack) the limit it just exceeds
    dt = min(probe.dt, interval_limit(options.estimators, params)) if per_interval_only else probe.dt
    compensation = (model_force(options.model, options.model_file or "--model") if options.compensate_model
                    else None)
    chain = EstimatorChain(make_estimators(options.estimators, params, dt, options.uio_form), probe.dt, compensation)
    blocks = _PairedBlocks(reader, position, voltage, truth, int(round(tol * 1e9)), options.window)
    if online is not None:  # k and min_speed by identify's rules, from the same head
        segments, resolution, duration = read_head(reader, options, res, position, voltage, probe.dt,
                                                   int(round(tol * 1e9)))
        online.choose(segments, probe.dt, duration, resolution, res["units"], reader.path)
    return _Setup(position, voltage, truth, res["scale"], res["gain"], params, assumed, probe, per_interval_only,
                  chain, blocks, options, res["units"], k_choice)


def _stream(reader, blocks, run, sinks, writer, keep, on_progress) -> None:
    """Feeds every paired block through the run and the sinks; aborts the output on failure."""
    begin, span = reader.start_time, max(reader.end_time - reader.start_time, 1)
    try:
        for t, raw_x, raw_u, tr in blocks:
            if run.t0 is None:  # times are from the log's start, also in a window
                run.t0 = blocks.t0
                if blocks.window is not None:
                    begin, end = blocks.window.bounds_ns(blocks.t0)
                    span = max(min(end, reader.end_time) - begin, 1)
            blk = run.process(t, raw_x, raw_u, tr)
            if blk is None:
                continue
            for f in sinks:
                f(blk)
            if keep:
                run.kept.append(blk)
            if on_progress is not None:
                on_progress(min(1.0, max(0.0, (run.last_t - begin) / span)))
        if run.samples == 0 and blocks.window is not None and blocks.t0 is not None:
            raise blocks.window.empty_error(reader.path, str(blocks.position),
                                            max(reader.end_time, blocks.last_t) * 1e-9 - blocks.t0 * 1e-9)
        if run.samples < 2:
            raise ServoCliError(f"{reader.path}: too few samples to replay ({run.samples}; need at least 2)")
        if writer is not None:
            writer.close()
    except BaseException:
        if writer is not None:
            writer.abort()
        raise


def _timing(setup: _Setup, run: "_Run") -> dict:
    fixed, varying = run.path_samples["fixed-dt"], run.path_samples["per-interval"]
    path = "mixed" if fixed and varying else ("per-interval" if varying else "fixed-dt")
    return {"path": path, "fixed_dt_samples": fixed, "per_interval_samples": varying,
            "dt_source": setup.probe.source, "probe_intervals": setup.probe.intervals,
            "regular_tolerance": REGULAR_TOLERANCE}


def _window(options: ReplayOptions, run: "_Run") -> dict | None:
    """The window replayed, for the result (None: the whole log)."""
    if options.window is None:
        return None
    return {**options.window.as_dict(), "first": (run.first_t - run.t0) * 1e-9, "last": (run.last_t - run.t0) * 1e-9,
            "log_start_ns": run.t0}


def _result(path, output, options, setup: _Setup, run: "_Run", dropped: int, keep: bool) -> ReplayResult:
    duration = (run.last_t - run.first_t) * 1e-9
    return ReplayResult(
        source=redact(os.fspath(path)),  # a presigned URL's signature is no part of a summary
        output=redact(None if output is None else os.fspath(output)),
        samples=run.samples,
        rate_hz=(run.samples - 1) / duration if duration > 0 else float("nan"),
        dt=float(setup.probe.dt),
        duration=duration,
        estimators=tuple(options.estimators),
        uio_form=options.uio_form,
        position=str(setup.position),
        voltage=str(setup.voltage),
        parameters={**{k: v for k, v in setup.params.items() if v is not None}, "position_scale": setup.scale,
                    "voltage_gain": setup.gain},
        gaps=run.gaps,
        irregular_intervals=run.irregular,
        dropped_unpaired=dropped,
        rejected=[sp.as_dict() for sp in run.rejected],
        metrics=None if run.metrics is None else run.metrics.result(),
        truth=None if setup.truth is None else str(setup.truth),
        estimate_stats=run.stats.result(),
        signals=_kept_signals(run.kept) if keep else None,
        timing=_timing(setup, run),
        assumed=dict(setup.assumed),
        window=_window(options, run),
        non_finite=dict(run.non_finite),
        units=setup.units,
        k_choice=setup.k_choice,
        compensated_model=options.compensate_model,
        model_file=options.model_file if options.compensate_model else None,
        model_force=setup.chain.model_force.describe() if setup.chain.model_force is not None else None,
    )


def _kept_signals(kept: list[dict]) -> dict[str, np.ndarray]:
    """The kept blocks as whole signals; the online traces as ``online_<field>``."""
    out = {}
    for key, value in kept[0].items():
        if isinstance(value, dict):
            for sub in value:
                out[f"online_{sub}"] = np.concatenate([b[key][sub] for b in kept])
        else:
            out[key] = np.concatenate([b[key] for b in kept])
    return out


@dataclass
class RejectedSpan:
    """Consecutive samples the replay did not feed to the estimators."""

    time: float  # of the first one [s]
    samples: int
    reason: str
    index: int  # sample index of the first one (among the replayed samples)

    def as_dict(self) -> dict:
        return {"time": self.time, "samples": self.samples, "reason": self.reason}


class _Run:
    """The per-block work of a replay, with what it carries across blocks.

    Bad-sample policy (the C++ ``Guarded`` of sample_guard.hpp does the same per sample):
    - a sample whose position or voltage is not finite, or beyond ``max_position`` /
      ``max_voltage``, is not fed to the estimators; their last estimate is held for it, and they
      restart at the next good sample (no state crosses a hole); the span is reported;
    - a sample whose log_time is not after the last one (duplicated or decreasing) is dropped
      and reported (the output's time stays increasing);
    - a gap (an interval over 1.5 dt) restarts the estimators too (reported as a gap).

    Timing (:mod:`.timing`), per sample: an interval within REGULAR_TOLERANCE of dt is stepped
    as dt, any other with its own length; a block of regular intervals only (restarts aside)
    runs the fixed-dt path, any other the per-interval path with its regular intervals set to
    dt. ``per_interval`` (dt beyond a limit within LIMIT_SLACK) steps every interval with its own
    length, for the whole log.
    """

    def __init__(self, options: ReplayOptions, chain: EstimatorChain, dt: float, scale: float, gain: float,
                 has_truth: bool, per_interval: bool = False) -> None:
        # the position bound of a linear axis unless the caller resolved it (with_position_limit)
        self.options = options if options.max_position is not None else replace(options, max_position=LINEAR_MAX_POSITION)
        self.chain, self.dt = chain, dt
        self.scale, self.gain = scale, gain
        self.dt_ns = dt * 1e9
        self.t0: int | None = None  # the log's start [ns]: times are from it
        self.first_t: int | None = None  # the first sample replayed [ns]: the estimators start there
        self.last_t: int | None = None
        self.samples = 0
        self.irregular = 0
        self.gaps: list[Gap] = []
        self.rejected: list[RejectedSpan] = []
        self.kept: list[dict] = []
        self.in_bad = False
        self.held = {name: 0.0 for name in chain.estimators}
        self.per_interval = per_interval
        self.path_samples = {"fixed-dt": 0, "per-interval": 0}
        self.metrics = _Metrics(options.estimators, options.t_min) if has_truth else None
        self.stats = _Stats(options.estimators, options.t_min)
        self.non_finite: dict[str, int] = {}
        self.spill: SmoothSpill | None = None  # --smooth (replay/smooth.py)

    def _reject(self, index: int, time: float, count: int, reason: str) -> None:
        last = self.rejected[-1] if self.rejected else None
        if last is not None and last.reason == reason and last.index + last.samples == index:
            last.samples += count
        else:
            self.rejected.append(RejectedSpan(time, count, reason, index))

    def _spans(self, masks: list[tuple[np.ndarray, str]], t: np.ndarray, base: int) -> None:
        """Reports the runs of each (mask, reason), all in time order (not reason by reason: the
        list is then the same however the log is cut into blocks)."""
        found = []
        for mask, reason in masks:
            if not mask.any():
                continue
            m = mask.astype(np.int8)
            starts = np.flatnonzero(np.diff(m, prepend=0) == 1)
            ends = np.flatnonzero(np.diff(m, append=0) == -1) + 1
            found += [(int(s0), int(s1), reason) for s0, s1 in zip(starts, ends)]
        for s0, s1, reason in sorted(found):
            self._reject(base + s0, (int(t[s0]) - self.t0) * 1e-9, s1 - s0, reason)

    def process(self, t, raw_x, raw_u, tr):
        """One block of paired samples -> its output block (None when every sample was dropped),
        in named steps: drop the late timestamps, scale, estimate, score."""
        if self.t0 is None:
            self.t0 = int(t[0])
        if self.first_t is None:
            self.first_t = int(t[0])
        kept = self._drop_late(t, raw_x, raw_u, tr)
        if kept is None:
            return None
        t, raw_x, raw_u, tr, steps = kept
        x = raw_x * self.scale
        u = raw_u * self.gain
        outputs, intervals, marks = self._estimate(t, x, u, steps)
        self.samples += len(t)
        self.last_t = int(t[-1])
        blk, since = self._score(t, x, u, tr, outputs)
        self._spill(blk, since, intervals, marks)
        return blk

    def _drop_late(self, t, raw_x, raw_u, tr):
        """Timestamps that do not advance: dropped and reported (checked in full only when some
        step is <= 0). -> ``(t, raw_x, raw_u, tr, steps)`` of the samples kept, None if none is."""
        steps = np.diff(t)
        if not ((self.last_t is not None and int(t[0]) <= self.last_t) or (len(steps) and int(steps.min()) <= 0)):
            return t, raw_x, raw_u, tr, steps
        prev = np.iinfo(np.int64).min if self.last_t is None else self.last_t
        late = t <= np.maximum.accumulate(np.concatenate([[prev], t]))[:-1]
        if not late.any():
            return t, raw_x, raw_u, tr, steps
        self._spans([(late, "duplicated or decreasing timestamp (dropped)")], t, self.samples)
        keep = ~late
        t, raw_x, raw_u = t[keep], raw_x[keep], raw_u[keep]
        tr = None if tr is None else tr[keep]
        if not len(t):
            return None
        return t, raw_x, raw_u, tr, np.diff(t)

    def _estimate(self, t, x, u, steps) -> tuple[dict[str, np.ndarray], np.ndarray | None, np.ndarray | None]:
        """The estimators over one block: the bad samples, the intervals (including the one from
        the previous block's last sample) and the timing path; one clean run in the common case,
        else the good segments (restarted after gaps and bad spans, the last estimate held).
        -> the estimates, the intervals (None on the fixed-dt path) and --smooth's marks."""
        good = self._good(t, x, u)
        d = np.empty(len(t), np.int64)
        d[0] = int(round(self.dt_ns)) if self.last_t is None else int(t[0]) - self.last_t
        d[1:] = steps
        cuts, intervals = self._timing(t, d, good)
        marks = self._smooth_marks(len(t), cuts, good)
        if good is None and not self.in_bad and not len(cuts):
            outputs = self.chain.run(x, u, intervals)  # the common case: one clean run
        else:
            good = np.ones(len(t), bool) if good is None else good
            outputs = {name: np.empty(len(t)) for name in self.chain.estimators}
            self._segments(x, u, good, set(int(c) for c in cuts), outputs, intervals)
        for name, f in outputs.items():
            self.held[name] = float(f[-1])
        self.in_bad = good is not None and not bool(good[-1])
        return outputs, intervals, marks

    def _score(self, t, x, u, tr, outputs) -> tuple[dict, np.ndarray]:
        """The output block, with the statistics, the non-finite counts and the metrics against
        the truth added (``--t-min`` counts from the estimators' start, the window's first sample); and
        those times since that start."""
        time = (t - self.t0) * 1e-9
        blk = {"log_time": t, "time": time, "position": x, "voltage": u, **outputs}
        since = time if self.first_t == self.t0 else (t - self.first_t) * 1e-9
        self.stats.add(since, outputs)
        for name, f in outputs.items():  # a diverged estimator: reported, never scored as 0 (issue 21)
            bad = len(f) - int(np.count_nonzero(np.isfinite(f)))
            if bad:
                self.non_finite[name] = self.non_finite.get(name, 0) + bad
        if tr is not None:
            self.metrics.add(since, tr, outputs)
            blk["truth"] = tr
        return blk, since

    def _smooth_marks(self, n: int, cuts, good) -> np.ndarray | None:
        """--smooth: the backward pass's flag per sample (where the estimators restart, the bad
        samples; :func:`.smooth.flags_of`), taken before the block updates the state."""
        if self.spill is None:
            return None
        return flags_of(n, cuts, good, self.last_t is None or self.in_bad)

    def _spill(self, blk: dict, since: np.ndarray, intervals, marks) -> None:
        """--smooth: the block to disk for the backward pass, with each sample's interval as
        the causal pass stepped it (dt on the fixed-dt path)."""
        if marks is None:
            return
        blk["since"] = since
        self.spill.add(blk, np.full(len(since), self.dt) if intervals is None else intervals, marks)

    def _good(self, t, x, u) -> np.ndarray | None:
        """None when every sample is usable (the common case: two maxima decide it; a NaN
        makes a maximum NaN and fails the test), else the mask, with the bad spans reported."""
        opts = self.options
        if float(np.abs(x).max()) <= opts.max_position and float(np.abs(u).max()) <= opts.max_voltage:
            return None
        with np.errstate(invalid="ignore", over="ignore"):
            finite = np.isfinite(x) & np.isfinite(u)
            good = finite & (np.abs(x) <= opts.max_position) & (np.abs(u) <= opts.max_voltage)
        self._spans([(~finite, "non-finite position or voltage"),
                     (finite & ~good, "position or voltage beyond the limits")], t, self.samples)
        return good

    def _timing(self, t, d, good) -> tuple[np.ndarray, np.ndarray | None]:
        """The gaps (indices of the samples after one, recorded) and the intervals of
        :meth:`_intervals`; counts the irregular intervals. When the shortest and the longest
        interval are both within REGULAR_TOLERANCE of dt (the ratio is monotonic in d), so
        is every one: no gap, nothing irregular, the fixed-dt path."""
        lo, hi = int(d.min()) / self.dt_ns, int(d.max()) / self.dt_ns
        first = self.last_t is None  # the log's first sample: no interval
        if abs(lo - 1) <= REGULAR_TOLERANCE and abs(hi - 1) <= REGULAR_TOLERANCE and not self.per_interval:
            self.path_samples["fixed-dt"] += len(d) - first
            return np.empty(0, np.int64), None
        ratio = d / self.dt_ns
        fixed, varying = count_intervals(ratio, first, self.per_interval)
        self.path_samples["fixed-dt"] += fixed
        self.path_samples["per-interval"] += varying
        self.irregular += int(np.count_nonzero((np.abs(ratio - 1) > JITTER_TOLERANCE) & (ratio <= GAP_THRESHOLD)))
        cuts = np.flatnonzero(ratio > GAP_THRESHOLD)
        self.gaps += [Gap((int(t[c]) - self.t0) * 1e-9, int(round(ratio[c])) - 1) for c in cuts]
        return cuts, self._intervals(d, ratio, good, cuts)

    def _intervals(self, d, ratio, good, cuts) -> np.ndarray | None:
        """None (the fixed-dt path) when every interval that steps an estimator is regular;
        else each sample's interval [s], dt where it is regular (within REGULAR_TOLERANCE: the
        sample is stepped as on the fixed-dt path, whatever else its block holds) and at restarts
        (the first sample, after a gap or a bad span: the estimator starts at rest there, so that
        interval carries no motion)."""
        restart = np.zeros(len(d), bool)
        restart[cuts] = True
        if good is not None:  # None: every sample usable
            restart[1:] |= ~good[:-1]
        if self.in_bad or self.last_t is None:
            restart[0] = True
        out = d * 1e-9
        if self.per_interval:  # dt beyond a limit (within LIMIT_SLACK): every interval its own length
            out[restart] = self.dt
            return out
        snap = regular(ratio) | restart
        if bool(np.all(snap)):
            return None
        out[snap] = self.dt  # regular: stepped as dt, as on the fixed-dt path (bit for bit)
        return out

    def _segments(self, x, u, good, cuts, outputs, intervals=None) -> None:
        change = np.flatnonzero(np.diff(good.astype(np.int8)) != 0) + 1
        edges = sorted({0, len(x), *(int(c) for c in change), *cuts})
        for s0, s1 in zip(edges[:-1], edges[1:]):
            if good[s0]:
                after_bad = (s0 > 0 and not good[s0 - 1]) or (s0 == 0 and self.in_bad)
                if s0 in cuts or after_bad:
                    self.chain.restart(float(x[s0]))
                part = None if intervals is None else intervals[s0:s1]
                for name, f in self.chain.run(x[s0:s1], u[s0:s1], part).items():
                    outputs[name][s0:s1] = f
                    self.held[name] = float(f[-1])
            else:
                for name in outputs:
                    outputs[name][s0:s1] = self.held[name]


#: The default bound of |position| on a linear axis [m] (``ReplayOptions.max_position``).
LINEAR_MAX_POSITION = 1e3


def with_position_limit(options: ReplayOptions, units) -> ReplayOptions:
    """``options`` with ``max_position`` resolved for the axis: as given, else 1e3 m on a linear
    axis and no bound (inf) on a rotary one."""
    if options.max_position is not None:
        return options
    return replace(options, max_position=LINEAR_MAX_POSITION if units.kind == "linear" else math.inf)


def _check_options(options: ReplayOptions) -> None:
    """Rejects bad replay settings before any work, naming the option."""
    checks = (
        ("--t-min", options.t_min, math.isfinite(options.t_min)),
        ("--pair-tolerance", options.pair_tolerance,
         options.pair_tolerance is None or (math.isfinite(options.pair_tolerance) and options.pair_tolerance >= 0)),
        ("--max-position", options.max_position,
         options.max_position is None or (math.isfinite(options.max_position) and options.max_position > 0)),
        ("--max-voltage", options.max_voltage, math.isfinite(options.max_voltage) and options.max_voltage > 0),
    )
    if options.window is not None:
        options.window.check()
    if options.compensate_model and options.model is None:
        raise ServoCliError("--compensate-model needs --model FILE (the model whose force is subtracted)")
    if options.smooth:
        check_smoothable(options.estimators)
    if options.uio_form not in UIO_FORMS:
        raise ServoCliError(f"unknown UIO form {options.uio_form!r}: choose position or velocity")
    unknown = [e for e in options.estimators if e not in ESTIMATORS]
    if unknown or not options.estimators:
        raise ServoCliError(f"unknown estimator {', '.join(unknown) or '(none)'}: choose from {', '.join(ESTIMATORS)} or all")
    for name, value, ok in checks:
        if not ok:
            allowed = "finite" if name == "--t-min" else ("finite and >= 0" if name == "--pair-tolerance" else "finite and > 0")
            raise ServoCliError(f"invalid {name} {value!r}: must be {allowed}")


def replay_arrays(
    position: np.ndarray,
    voltage: np.ndarray,
    *,
    dt: float,
    parameters: ReplayParameters | dict,
    estimators: Sequence[str] = ESTIMATORS,
    uio_form: str = "position",
    intervals: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """The replay pipeline on in-memory arrays: position [m] and the voltage [V] applied from
    each sample on (as logged); returns F_hat per estimator.

    The same chain as :func:`replay` (velocity by backward difference, voltage shifted by one
    sample, the UIO from the position by default), without a log. Uniform sampling at ``dt``,
    or, with ``intervals`` [s] (the interval ending at each sample; the first is ignored: the
    estimators start at rest there), the per-interval path.
    """
    params = dict(parameters.__dict__ if isinstance(parameters, ReplayParameters) else parameters)
    if params.get("smo_k") is None:
        params["smo_k"] = params.get("k")
    chain = EstimatorChain(make_estimators(estimators, params, dt, uio_form), dt)
    x = np.asarray(position, dtype=np.float64)
    if intervals is not None:
        intervals = np.array(intervals, dtype=np.float64)
        intervals[0] = dt
    return chain.run(x, np.asarray(voltage, dtype=np.float64), intervals)
