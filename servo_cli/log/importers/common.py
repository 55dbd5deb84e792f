"""What every importer shares: the checks, the metadata, the two passes and the log written.

Import recorded drive data (MATLAB ``.mat``, CSV or JSON) into this project's MCAP log format.

The log written is the ``/drive`` part of a ``servo-cli simulate`` log (docs/design.md, "Log"),
so ``servo-cli info`` and ``servo-cli replay`` read it like any other:

- topic ``/drive``, schema ``servo_uio/msg/DriveSample``, one message per sample:

  - ``position`` [m] = the recorded position times ``position_scale`` (the scale is applied
    here; the log's ``position_scale`` key is therefore ``"1.0"`` and the factor used is kept in
    ``source_position_scale``);
  - ``voltage`` = the recorded input **as recorded**, in its own unit; the plant input is
    ``u = voltage_gain * voltage`` (EMPS: ``vir`` [V] times ``gtau`` [N/V]), and the gain goes
    in the ``voltage_gain`` metadata key (nothing is multiplied here);
  - ``encoder_counts`` = 0, unless an integer counts signal is given (``counts_column`` /
    ``counts_var``) or an ``encoder_resolution`` [m per count] says the (scaled) position is a
    whole number of counts, in which case ``round(position / encoder_resolution)``; samples
    more than 1e-3 count off the grid are a warning (``ImportResult.warnings``: how many, and
    the worst), not an error: real data is imported (e.g. DATA_EMPS_PULSES.mat);

- ``log_time = publish_time = round((t - t[0]) * 1e9)`` ns (the source's first time stamp is
  kept in ``source_start_time``);
- a ``servo_uio`` metadata record like the simulate log's (see :func:`import_metadata`);
- with a reference signal (``reference`` / ``reference_var`` / ``reference_column``; EMPS: ``qg``
  [m]), topic ``/reference`` (schema ``servo_uio/msg/ReferencePosition``, one ``position`` [m]
  field, times ``position_scale`` like the position) at the same times as ``/drive``, and the
  metadata key ``reference_topic = "/reference:position"``; a drive's position loop (EMPS: the
  cascaded P-P loop ``vir = kv (kp (qg - q) - q')``) goes in ``loop_controller``, ``loop_kp``
  [1/s], ``loop_kv`` [V s/m] (``servo-cli twin --loop closed`` reads them; the force is
  ``voltage_gain vir``).

The recorded ``voltage`` at sample ``n`` is taken to be the one applied from ``t_n`` on
(the design's convention, ``voltage_convention``), so replay feeds the estimator at sample
``n`` with ``voltage_gain * voltage[n-1]``.

``sample_time`` is the mean interval ``(t[-1] - t[0]) / (N - 1)`` when every interval is
within 1 % of it (uniform sampling with timer jitter: the EMPS time stamps alternate between
0.999984 ms and 1.000024 ms, whose median is not the 1 ms they average to), else the median
interval (of the first million; robust to a few dropped samples).

Parameters are checked by the rules replay applies (:mod:`servo_cli.common.parameters`: b > 0,
k > 0, k >= the sample time, ...), so a log never carries one replay refuses.

The import makes two passes over the samples (checks and statistics, then the log, written block
by block), so a CSV file is never held in memory: it is read by ``pyarrow.csv`` in blocks (the
CSV section below: comments, a units row, time units, decimal comma, any delimiter; errors name
the file's line, ``FILE:LINE: ...``).

The functions here raise :class:`~servo_cli.common.errors.ServoCliError` (or ``ValueError``) with a
one-line message on bad input; they never print.
"""
from __future__ import annotations

import functools
import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from servo_cli.common import storage
from servo_cli.common.errors import ServoCliError
from servo_cli.common.redact import base_name
from servo_cli.common.parameters import check_sample_time, check_values
from servo_cli.log import LogWriter, topics
from servo_cli.common.units import METADATA_KEY, axis_units as axis_units_of
from servo_cli.log.window import TimeWindow

FORMAT_VERSION = "1"

#: Plant and estimator parameters an import may record (metadata key -> meaning).
ESTIMATOR_KEYS = {
    "a": "viscous coefficient of the model [N s/m] (EMPS: -Fv)",
    "b": "mass of the model [kg] (EMPS: M)",
    "k": "UIO filter constant [s]",
    "p": "ESO observer pole [1/s]",
    "L": "NDO gain [1/s]",
    "sigma": "SMO switching gain [N]",
    "smo_k": "SMO output filter constant [s]",
}

#: Relative spread of the sampling intervals up to which the sampling counts as uniform.
UNIFORM_TOLERANCE = 0.01
#: Largest distance [counts] of position / encoder_resolution from a whole number.
COUNTS_TOLERANCE = 1e-3

# ------------------------------------------------------------------------------- EMPS preset

#: The published identification of the EMPS (Janot, Gautier, Brunot 2019, sec. 3.4, IDIM-LS
#: estimates of ``M q'' + Fv q' + Fc sign(q') + offset = gtau vir``) and the drive gain.
EMPS_PUBLISHED = {
    "M": 95.1089,  # kg
    "Fv": 203.5034,  # N s/m
    "Fc": 20.3935,  # N
    "offset": -3.1648,  # N
    "gtau": 35.15,  # N/V (the .mat holds 35.15065188248547)
}

EMPS_ATTRIBUTION = (
    "EMPS data set: A. Janot, M. Gautier, M. Brunot, 'Data Set and Reference Models of EMPS', "
    "Workshop on Nonlinear System Identification Benchmarks, 2019 (www.nonlinearbenchmark.org); "
    "redistributed under the Apache License 2.0 (copy from a public repository, Copyright 2020 Marco Forgione)"
)

#: The EMPS drive's position loop (the .mat files' ``kp``, ``kv``; read from the file when present).
EMPS_LOOP = {"kp": 160.18, "kv": 243.45}
#: The loop kinds an import can record (``loop_controller``): the cascaded P-P loop
#: ``voltage = kv (kp (reference - x) - x')``.
LOOP_CONTROLLERS = ("pp-cascade",)

#: The ``--emps`` preset: the EMPS variable names, the published plant (b = M, a = -Fv, voltage
#: gain from ``gtau``), estimator parameters for its 1 kHz data (k = 10 ms, see docs/emps.md),
#: its position quantum (50 nm) and the attribution.
EMPS = {
    "time_var": "t",
    "position_var": "qm",
    "voltage_var": "vir",
    "gain_var": "gtau",
    "a": -EMPS_PUBLISHED["Fv"],
    "b": EMPS_PUBLISHED["M"],
    "k": 0.01,
    "p": 100.0,
    "L": 100.0,
    "sigma": 35.0,
    "smo_k": 0.01,
    "encoder_resolution": 5e-8,
    "attribution": EMPS_ATTRIBUTION,
    "reference_var": "qg",
    "injection_var": "pulses_N",
    "loop_kp_var": "kp",
    "loop_kv_var": "kv",
}


@dataclass(frozen=True)
class ImportResult:
    """What an import wrote."""

    output: str
    samples: int
    sample_time: float
    duration: float
    metadata: dict[str, str] = field(repr=False)
    #: What the import accepted but the user should know (e.g. a position off the encoder grid).
    warnings: tuple[str, ...] = ()
    #: The window imported (``--start``/``--end``; ``first``/``last``: the rows' times from the
    #: recording's first row) or None for the whole recording.
    window: dict | None = None


# ------------------------------------------------------------------------------- checks

def _vector(name: str, value: object, what: str) -> np.ndarray:
    arr = np.asarray(value)
    if arr.dtype.kind == "c":
        raise ServoCliError(f"{what} {name!r} is complex; expected real numbers")
    if arr.dtype.kind not in "biuf":
        raise ServoCliError(f"{what} {name!r} is not numeric (it holds {arr.dtype})")
    if arr.ndim > 1:
        if sum(d > 1 for d in arr.shape) > 1:
            raise ServoCliError(f"{what} {name!r} has shape {arr.shape}; expected a vector")
        arr = arr.reshape(-1)
    arr = np.atleast_1d(arr)
    return arr


def _finite(name: str, arr: np.ndarray, what: str) -> None:
    bad = ~np.isfinite(arr)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ServoCliError(
            f"{what} {name!r} has {int(bad.sum())} non-finite value(s), the first at sample {i} ({float(arr[i])!r})"
        )


def _parameter(name: str, value: object) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ServoCliError(f"invalid parameter '{name}': expected a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ServoCliError(f"invalid parameter '{name}': must be finite, got {v!r}")
    return v


def check_parameters(params: Mapping[str, float], dt: float, source: str = "",
                     how: str = "the recording's sample time") -> None:
    """The rules replay applies (:mod:`servo_cli.common.parameters`), so a log never carries
    parameters replay must refuse: the values, then against the recording's sample time."""
    check_values(params, source or None)
    check_sample_time(params, dt, how, source or "import", whose="the recording's")


def sample_time_of(time: np.ndarray) -> float:
    """The sample time of strictly increasing ``time`` (see the module notes)."""
    dt = np.diff(time)
    mean = float((time[-1] - time[0]) / (time.size - 1))
    if np.all(np.abs(dt - mean) <= UNIFORM_TOLERANCE * mean):
        return mean
    return float(np.median(dt))


def import_metadata(
    *,
    source_file: str,
    sample_time: float,
    voltage_gain: float,
    position_scale: float,
    start_time: float,
    signals: Mapping[str, str],
    parameters: Mapping[str, float],
    encoder_resolution: float | None = None,
    attribution: str | None = None,
    axis_units: str = "linear",
    reference: bool = False,
    loop: Mapping[str, float] | None = None,
    injection: bool = False,
) -> dict[str, str]:
    """The ``servo_uio`` metadata record of an imported log (numbers as ``repr`` of floats).

    Keys: ``format_version``, ``source`` (``"import"``), ``source_file`` (base name),
    ``source_signals`` (JSON: which variable/column became time, position, voltage and, when
    read from the file, the voltage gain and counts), ``source_start_time`` [s],
    ``source_position_scale`` (the factor applied), ``sample_time`` [s], ``position_topic``,
    ``voltage_topic``, ``voltage_convention``, ``voltage_gain`` (plant input per logged voltage
    unit), ``position_scale`` (``"1.0"``: already applied), and when given ``a``, ``b``, ``k``,
    ``p``, ``L``, ``sigma``, ``smo_k``, ``encoder_resolution`` [m per count], ``attribution``, and
    ``axis_units`` (``linear`` or ``rotary``: :mod:`servo_cli.common.units`; the position in m or
    rad, the plant input in N or N m); with a reference signal ``reference_topic``
    (``/reference:position``); with a loop (``{"kp": .., "kv": ..}``) ``loop_controller``
    (``pp-cascade``), ``loop_kp``, ``loop_kv``; with a loop injection (a voltage added to the
    loop's output, recorded in ``voltage``) ``loop_injection_topic`` (``/loop_injection:voltage``).
    """
    meta = {
        "format_version": FORMAT_VERSION,
        "source": "import",
        "source_file": base_name(source_file),
        "source_signals": json.dumps(dict(signals), sort_keys=True),
        "source_start_time": repr(float(start_time)),
        "source_position_scale": repr(float(position_scale)),
        "sample_time": repr(float(sample_time)),
        "position_topic": f"{topics.DRIVE_TOPIC}:position",
        "voltage_topic": f"{topics.DRIVE_TOPIC}:voltage",
        "voltage_convention": "applied from this sample's time on (zero-order hold)",
        "voltage_gain": repr(float(voltage_gain)),
        "position_scale": "1.0",
        METADATA_KEY: axis_units_of(axis_units).kind,
    }
    for key in ESTIMATOR_KEYS:
        if key in parameters:
            meta[key] = repr(float(parameters[key]))
    if encoder_resolution is not None:
        meta["encoder_resolution"] = repr(float(encoder_resolution))
    if attribution:
        meta["attribution"] = str(attribution)
    if reference:
        meta["reference_topic"] = f"{topics.REFERENCE_TOPIC}:position"
    if loop:
        meta["loop_controller"] = LOOP_CONTROLLERS[0]
        meta["loop_kp"] = repr(float(loop["kp"]))
        meta["loop_kv"] = repr(float(loop["kv"]))
    if injection:
        meta["loop_injection_topic"] = f"{topics.LOOP_INJECTION_TOPIC}:voltage"
    return meta


# ------------------------------------------------------------------------------- core

@dataclass
class _Spec:
    """What an import writes besides the samples."""

    source_file: str
    signals: dict
    position_scale: float
    voltage_gain: float
    encoder_resolution: float | None
    has_counts: bool
    attribution: str | None
    library: str | None
    parameters: dict
    units: str = "linear"
    reference: bool = False
    loop: dict | None = None
    injection: bool = False


class _Locator:
    """Names a sample in an error: ``sample i`` for arrays; a CSV source gives ``FILE:LINE``."""

    def prefix(self, index: int) -> str | None:
        return None

    def sample(self, index: int) -> str:
        return f"sample {index}"


class _Checks:
    """Pass 1 over the blocks: every check on the samples, and what the metadata needs (first
    time, intervals, quantisation), in flat memory."""

    #: Intervals kept for the median when the sampling is not uniform.
    MEDIAN_INTERVALS = 1_000_000

    def __init__(self, spec: _Spec, where: _Locator, origin: float | None = None, first_row: int = 0) -> None:
        self.spec, self.where = spec, where
        self.n = 0
        self.row0 = first_row  # rows of the recording before the first one checked (a window's)
        self.t0: float | None = origin  # the recording's first row: the log's times are from it
        self.t_first: float | None = None  # the first row checked (written)
        self.t_last: float | None = None
        self.ns_last: int | None = None
        self.d_min, self.d_max = math.inf, -math.inf
        self.intervals: list[np.ndarray] = []
        self.kept = 0
        self.off_count, self.off_worst, self.off_at = 0, 0.0, -1

    @property
    def pos(self) -> int:
        """The recording's row index of the next row checked."""
        return self.row0 + self.n

    def _fail(self, index: int, text: str, fallback: str) -> None:
        prefix = self.where.prefix(index)
        raise ServoCliError(f"{prefix}: {text}" if prefix else fallback)

    def _finite(self, role: str, arr: np.ndarray) -> None:
        bad = ~np.isfinite(arr)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            name = self.spec.signals.get(role, role)
            self._fail(self.pos + i, f"{role} {name!r} is not a finite number ({float(arr[i])!r})",
                       f"{role} signal {name!r} has {int(bad.sum())} non-finite value(s), the first at sample "
                       f"{self.pos + i} ({float(arr[i])!r})")

    def add(self, t: np.ndarray, x: np.ndarray, u: np.ndarray, c: np.ndarray | None,
            r: np.ndarray | None = None, j: np.ndarray | None = None) -> None:
        if not len(t):
            return
        extra = tuple((role, arr) for role, arr in (("reference", r), ("injection", j)) if arr is not None)
        for role, arr in (("time", t), ("position", x), ("voltage", u)) + extra:
            self._finite(role, arr)
        if self.t0 is None:
            self.t0 = float(t[0])
        if self.t_first is None:
            self.t_first = float(t[0])
        self._times(t)
        if c is not None:
            self._counts(c)
        elif self.spec.encoder_resolution is not None:
            self._quantisation(x * self.spec.position_scale)
        self.n += len(t)

    def _times(self, t: np.ndarray) -> None:
        prev = np.concatenate([[self.t_last], t[:-1]]) if self.t_last is not None else t[:-1]
        cur = t if self.t_last is not None else t[1:]
        base = self.pos if self.t_last is not None else self.pos + 1
        steps = cur - prev
        if len(steps) and not np.all(steps > 0):
            i = int(np.flatnonzero(~(steps > 0))[0])
            name = self.spec.signals.get("time", "time")
            j = base + i
            self._fail(j, f"time {name!r} is not strictly increasing: {float(cur[i])!r} s after {float(prev[i])!r} s",
                       f"time signal {name!r} is not strictly increasing: sample {j} ({float(cur[i])!r} s) "
                       f"after sample {j - 1} ({float(prev[i])!r} s)")
        ns = np.rint((t - self.t0) * 1e9)
        if len(ns) and ns[-1] >= 2.0**63:
            raise ServoCliError(f"the recording spans {float(t[-1]) - self.t0:g} s, too long for int64 nanoseconds")
        ns = ns.astype(np.int64)
        dns = np.diff(ns, prepend=self.ns_last) if self.ns_last is not None else np.diff(ns)
        if np.any(dns <= 0):
            i = int(np.flatnonzero(dns <= 0)[0]) + (0 if self.ns_last is not None else 1)
            j = self.pos + i
            self._fail(j, "less than 1 ns after the previous sample; the log's times are whole nanoseconds",
                       f"samples {j - 1} and {j} are less than 1 ns apart; the log's times are whole nanoseconds")
        if len(steps):
            self.d_min, self.d_max = min(self.d_min, float(steps.min())), max(self.d_max, float(steps.max()))
            if self.kept < self.MEDIAN_INTERVALS:
                self.intervals.append(steps[: self.MEDIAN_INTERVALS - self.kept])
                self.kept += len(self.intervals[-1])
        self.t_last = float(t[-1]) if len(t) else self.t_last
        self.ns_last = int(ns[-1]) if len(ns) else self.ns_last

    def _counts(self, c: np.ndarray) -> None:
        name = self.spec.signals.get("counts")
        if c.dtype.kind == "f":
            self._finite("counts", c)
            frac = c != np.rint(c)
            if np.any(frac):
                i = int(np.flatnonzero(frac)[0])
                self._fail(self.pos + i, f"counts {name!r} is not a whole number ({float(c[i])!r})",
                           f"counts signal {name!r} is not whole numbers (sample {self.pos + i}: {float(c[i])!r})")
            if np.abs(c).max(initial=0) >= 2.0**63:
                raise ServoCliError(f"counts signal {name!r} does not fit int64")

    def _quantisation(self, x: np.ndarray) -> None:
        ratio = x / self.spec.encoder_resolution
        off = np.abs(ratio - np.rint(ratio))
        bad = off > COUNTS_TOLERANCE
        self.off_count += int(bad.sum())
        if len(off) and float(off.max()) > self.off_worst:
            self.off_worst, self.off_at = float(off.max()), self.pos + int(np.argmax(off))

    def sample_time(self) -> float:
        """The mean interval when every interval is within 1 % of it, else the median (of the
        first MEDIAN_INTERVALS)."""
        if self.n < 2:
            raise ServoCliError(f"need at least 2 samples to know the sample time, got {self.n}")
        mean = (self.t_last - self.t_first) / (self.n - 1)
        if self.d_min >= mean * (1 - UNIFORM_TOLERANCE) and self.d_max <= mean * (1 + UNIFORM_TOLERANCE):
            self.how = f"mean of {self.n - 1} intervals"
            return float(mean)
        self.how = f"median of {self.kept} intervals"
        return float(np.median(np.concatenate(self.intervals)))

    def warnings(self) -> list[str]:
        if not self.off_count:
            return []
        res = self.spec.encoder_resolution
        return [f"position is not a whole number of {res!r} m encoder counts at {self.off_count} of {self.n} "
                f"samples (worst {self.where.sample(self.off_at)}: {self.off_worst:.3g} count off); encoder_counts "
                f"are rounded (check --encoder-resolution)"]


def _encoder_counts(spec: _Spec, x_scaled: np.ndarray, c: np.ndarray | None) -> np.ndarray:
    if c is not None:
        return c.astype(np.int64)
    if spec.encoder_resolution is not None:
        return np.rint(x_scaled / spec.encoder_resolution).astype(np.int64)
    return np.zeros(len(x_scaled), np.int64)


class _RowWindow:
    """The rows of a :class:`TimeWindow` (every row without one): from the first row whose time
    is at least ``start`` after the recording's first row, up to the last one before the first
    row more than ``end`` after it (the time increases, as every import checks), compared in
    the log's whole nanoseconds; the file is not read past the window. Each :meth:`rows` pass
    learns the recording's first time (``origin``) and the rows skipped before the window."""

    def __init__(self, window: TimeWindow | None) -> None:
        self.window = window
        self.origin: float | None = None
        self.skipped = 0  # rows before the window's first
        self.taken = 0
        self.last: float | None = None  # the last time read [s]

    def rows(self, blocks):
        self.origin, self.skipped, self.taken, started = None, 0, 0, self.window is None
        for t, x, u, c, *extra in blocks:
            r = extra[0] if extra else None
            j = extra[1] if len(extra) > 1 else None
            if not len(t):
                continue
            if self.origin is None:
                self.origin = float(t[0])
                if self.window is not None and not math.isfinite(self.origin):
                    raise ServoCliError(f"the first row's time is {self.origin!r}: a window (--start/--end) is "
                                        "measured from it")
            self.last = float(t[-1])
            if self.window is None:
                self.taken += len(t)
                yield t, x, u, c, r, j
                continue
            lo, hi = self.window.bounds_ns(0)
            ns = np.rint((t - self.origin) * 1e9)
            i0 = 0
            if not started:
                after = np.flatnonzero(ns >= lo)  # a NaN time is not: skipped before the window
                if not len(after):
                    self.skipped += len(t)
                    continue
                i0, started = int(after[0]), True
                self.skipped += i0
            past = np.flatnonzero(ns[i0:] > hi)
            i1 = i0 + int(past[0]) if len(past) else len(t)
            if i1 > i0:
                self.taken += i1 - i0
                yield (t[i0:i1], x[i0:i1], u[i0:i1], (None if c is None else c[i0:i1]),
                       (None if r is None else r[i0:i1]), (None if j is None else j[i0:i1]))
            if len(past):
                if not self.taken:  # an empty window: the recording's length, for the error
                    for t, *_ in blocks:
                        self.last = float(t[-1]) if len(t) else self.last
                return

    def check_not_empty(self) -> None:
        if self.window is not None and not self.taken and self.origin is not None:
            raise self.window.empty_error(None, "the recording", self.last - self.origin, "the recording")


def _import_blocks(blocks, spec: _Spec, output, where: _Locator | None = None,
                   window: TimeWindow | None = None) -> ImportResult:
    """The import in two passes over ``blocks()`` (a callable returning an iterator of
    (t, x, u, counts or None[, reference or None[, injection or None]]) arrays), within ``window`` when given (:class:`_RowWindow`):
    checks and statistics, then the log, written block by block (atomically: nothing is left
    on failure). The log's times are from the recording's first row, also in a window."""
    where = where or _Locator()
    if window is not None:
        window.check()
    select = _RowWindow(window)
    checks = None
    for t, x, u, c, r, j in select.rows(blocks()):
        checks = checks or _Checks(spec, where, select.origin, select.skipped)
        checks.add(t, x, u, c, r, j)
    select.check_not_empty()
    checks = checks or _Checks(spec, where, select.origin)
    dt = checks.sample_time()
    check_parameters(spec.parameters, dt, spec.source_file, checks.how)
    meta = import_metadata(
        source_file=spec.source_file, sample_time=dt, voltage_gain=spec.voltage_gain,
        position_scale=spec.position_scale, start_time=float(checks.t0), signals=spec.signals,
        parameters=spec.parameters, encoder_resolution=spec.encoder_resolution, attribution=spec.attribution,
        axis_units=spec.units, reference=spec.reference, loop=spec.loop, injection=spec.injection,
    )
    out = os.fspath(output)
    with LogWriter(out, library=spec.library) as log:
        drive = log.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
        reference = log.add_channel(topics.REFERENCE_TOPIC, topics.REFERENCE_POSITION) if spec.reference else None
        injection = (log.add_channel(topics.LOOP_INJECTION_TOPIC, topics.LOOP_INJECTION) if spec.injection
                     else None)
        log.add_metadata(topics.METADATA_NAME, meta)
        for t, x, u, c, r, j in select.rows(blocks()):
            xs = x * spec.position_scale
            rows = {drive: {"encoder_counts": _encoder_counts(spec, xs, c), "position": xs, "voltage": u}}
            if reference is not None:
                rows[reference] = {"position": r * spec.position_scale}
            if injection is not None:
                rows[injection] = {"voltage": j}
            log.write(np.rint((t - checks.t0) * 1e9).astype(np.int64), rows)
    duration = float(np.rint((checks.t_last - checks.t0) * 1e9) - np.rint((checks.t_first - checks.t0) * 1e9)) * 1e-9
    return ImportResult(out, checks.n, dt, duration, meta, tuple(checks.warnings()), window=_window_record(window, checks))


def _window_record(window: TimeWindow | None, checks: _Checks) -> dict | None:
    """The window imported: as given, and the first and last row's times [s] from the
    recording's first row (None: the whole recording)."""
    if window is None:
        return None
    return {**window.as_dict(), "first": float(np.rint((checks.t_first - checks.t0) * 1e9)) * 1e-9,
            "last": float(np.rint((checks.t_last - checks.t0) * 1e9)) * 1e-9}


def _make_spec(source_file, signals, position_scale, voltage_gain, counts_given, encoder_resolution, attribution,
               library, parameters, units: str | None = None, reference: bool = False,
               loop: Mapping[str, float] | None = None, injection: bool = False) -> _Spec:
    """Validates everything but the samples (before any is read)."""
    units = axis_units_of(units).kind
    unknown = sorted(set(parameters) - set(ESTIMATOR_KEYS))
    if unknown:
        raise TypeError(f"unknown parameter(s) {', '.join(unknown)}; expected some of {', '.join(ESTIMATOR_KEYS)}")
    given = {k: _parameter(k, v) for k, v in parameters.items() if v is not None}
    check_values(given)
    position_scale = _parameter("position_scale", position_scale)
    voltage_gain = _parameter("voltage_gain", voltage_gain)
    if position_scale == 0:
        raise ServoCliError("invalid parameter 'position_scale': must be non-zero")
    if counts_given and encoder_resolution is not None:
        raise ServoCliError("give either an encoder counts signal or an encoder resolution, not both")
    if encoder_resolution is not None:
        encoder_resolution = _parameter("encoder_resolution", encoder_resolution)
        if encoder_resolution <= 0:
            raise ServoCliError("invalid parameter 'encoder_resolution': must be > 0")
    signals = dict(signals or {"time": "time", "position": "position", "voltage": "voltage"})
    if loop is not None:
        if not reference:
            raise ServoCliError("a position loop (kp, kv) needs a reference signal")
        loop = {key: _parameter(f"loop_{key}", loop[key]) for key in ("kp", "kv")}
        if not (loop["kp"] > 0 and loop["kv"] > 0):
            raise ServoCliError(f"invalid loop gains kp = {loop['kp']!r}, kv = {loop['kv']!r}: must be > 0")
    if injection and loop is None:
        raise ServoCliError("a loop injection (a voltage added to the loop's output) needs the loop: its reference "
                            "and gains kp, kv")
    return _Spec(source_file, signals, position_scale, voltage_gain, encoder_resolution, counts_given, attribution,
                 library, given, units, bool(reference), None if loop is None else dict(loop), bool(injection))


def import_arrays(
    time: object,
    position: object,
    voltage: object,
    output: str | os.PathLike[str],
    *,
    source_file: str = "",
    signals: Mapping[str, str] | None = None,
    position_scale: float = 1.0,
    voltage_gain: float = 1.0,
    counts: object | None = None,
    encoder_resolution: float | None = None,
    attribution: str | None = None,
    library: str | None = None,
    window: TimeWindow | None = None,
    units: str | None = None,
    reference: object | None = None,
    loop: Mapping[str, float] | None = None,
    injection: object | None = None,
    **parameters: float | None,
) -> ImportResult:
    """Writes arrays of recorded samples as a log at ``output`` (atomically).

    Parameters
    ----------
    time : array_like
        Sample times [s], finite and strictly increasing (also after rounding to ns).
    position : array_like
        Recorded positions; times ``position_scale`` they are in m.
    voltage : array_like
        Recorded plant input (logged as is; the plant input is ``voltage_gain * voltage``).
    output : path
        The MCAP file to write.
    source_file, signals :
        For the metadata: the file read and which of its signals became what.
    counts : array_like of int, optional
        Encoder counts per sample (integer-valued); exclusive with ``encoder_resolution``.
    encoder_resolution : float, optional
        Metres per count: ``encoder_counts = round(position / encoder_resolution)``; a position
        that is not a whole number of counts is a warning (``ImportResult.warnings``).
    attribution : str, optional
        Where the data comes from, and its licence.
    window : TimeWindow, optional
        Only the samples from ``start`` to ``end`` seconds after the first (both included); the
        log's times stay from the first sample of the recording (:class:`_RowWindow`).
    units : str, optional
        ``"linear"`` (default: m, N) or ``"rotary"`` (rad, N m): the ``axis_units`` metadata.
    reference : array_like, optional
        The position reference of the drive's loop (times ``position_scale``): topic ``/reference``.
    loop : mapping, optional
        The drive's position loop ``{"kp": .., "kv": ..}`` (needs ``reference``): metadata.
    injection : array_like, optional
        A voltage added to the loop's output by the experiment (needs ``loop``; the recorded
        ``voltage`` includes it; EMPS PULSES: ``pulses_N``): topic ``/loop_injection``.
    **parameters :
        ``a``, ``b``, ``k``, ``p``, ``L``, ``sigma``, ``smo_k`` (``None`` = not given), checked
        by the rules replay applies (:mod:`servo_cli.common.parameters`).
    """
    spec = _make_spec(source_file, signals, position_scale, voltage_gain, counts is not None, encoder_resolution,
                      attribution, library, parameters, units, reference is not None, loop, injection is not None)
    sig = spec.signals
    t = _vector(sig.get("time", "time"), time, "time signal").astype(np.float64)
    x = _vector(sig.get("position", "position"), position, "position signal").astype(np.float64)
    u = _vector(sig.get("voltage", "voltage"), voltage, "voltage signal").astype(np.float64)
    lengths = {sig.get("time", "time"): t.size, sig.get("position", "position"): x.size,
               sig.get("voltage", "voltage"): u.size}
    c = None
    if counts is not None:
        c = _vector(sig.get("counts", "counts"), counts, "counts signal")
        lengths[sig.get("counts", "counts")] = c.size
    r = None
    if reference is not None:
        r = _vector(sig.get("reference", "reference"), reference, "reference signal").astype(np.float64)
        lengths[sig.get("reference", "reference")] = r.size
    j = None
    if injection is not None:
        j = _vector(sig.get("injection", "injection"), injection, "loop injection signal").astype(np.float64)
        lengths[sig.get("injection", "injection")] = j.size
    if len(set(lengths.values())) > 1:
        raise ServoCliError("signals differ in length: " + ", ".join(f"{k!r} {v}" for k, v in lengths.items()))
    return _import_blocks(lambda: iter([(t, x, u, c, r, j)]), spec, output, window=window)



def _local_source(func):
    """The importer on a local path: a URL source (``s3://...``) is read from a temporary copy
    (:func:`servo_cli.common.storage.local_input`); errors name the URL."""
    @functools.wraps(func)
    def on_local_copy(path, output, **options):
        with storage.local_input(path) as local:
            return func(local, output, **options)

    return on_local_copy

