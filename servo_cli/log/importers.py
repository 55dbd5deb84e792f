"""Import recorded drive data (MATLAB ``.mat`` or CSV) into this project's MCAP log format.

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

import csv
import functools
import json
import math
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from servo_cli.common import storage
from servo_cli.common.errors import ServoCliError
from servo_cli.log.errors import one_line
from servo_cli.common.redact import base_name
from servo_cli.common.parameters import check_sample_time, check_values
from servo_cli.log import LogWriter, topics
from servo_cli.log.csv_columns import numbered_names, resolve_column
from servo_cli.common.units import METADATA_KEY, axis_units as axis_units_of
from servo_cli.log.window import TimeWindow

__all__ = [
    "EMPS",
    "EMPS_ATTRIBUTION",
    "EMPS_LOOP",
    "EMPS_PUBLISHED",
    "LOOP_CONTROLLERS",
    "ESTIMATOR_KEYS",
    "ImportResult",
    "check_parameters",
    "import_arrays",
    "import_csv",
    "import_mat",
    "import_metadata",
    "sample_time_of",
]

#: Version of the log layout (topics, schemas, metadata keys); the simulate log's.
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
    (``pp-cascade``), ``loop_kp``, ``loop_kv``.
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
            r: np.ndarray | None = None) -> None:
        if not len(t):
            return
        for role, arr in (("time", t), ("position", x), ("voltage", u)) + ((("reference", r),) if r is not None else ()):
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
        for t, x, u, c, *r in blocks:
            r = r[0] if r else None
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
                yield t, x, u, c, r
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
                       (None if r is None else r[i0:i1]))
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
    (t, x, u, counts or None[, reference or None]) arrays), within ``window`` when given (:class:`_RowWindow`):
    checks and statistics, then the log, written block by block (atomically: nothing is left
    on failure). The log's times are from the recording's first row, also in a window."""
    where = where or _Locator()
    if window is not None:
        window.check()
    select = _RowWindow(window)
    checks = None
    for t, x, u, c, r in select.rows(blocks()):
        checks = checks or _Checks(spec, where, select.origin, select.skipped)
        checks.add(t, x, u, c, r)
    select.check_not_empty()
    checks = checks or _Checks(spec, where, select.origin)
    dt = checks.sample_time()
    check_parameters(spec.parameters, dt, spec.source_file, checks.how)
    meta = import_metadata(
        source_file=spec.source_file, sample_time=dt, voltage_gain=spec.voltage_gain,
        position_scale=spec.position_scale, start_time=float(checks.t0), signals=spec.signals,
        parameters=spec.parameters, encoder_resolution=spec.encoder_resolution, attribution=spec.attribution,
        axis_units=spec.units, reference=spec.reference, loop=spec.loop,
    )
    out = os.fspath(output)
    with LogWriter(out, library=spec.library) as log:
        drive = log.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
        reference = log.add_channel(topics.REFERENCE_TOPIC, topics.REFERENCE_POSITION) if spec.reference else None
        log.add_metadata(topics.METADATA_NAME, meta)
        for t, x, u, c, r in select.rows(blocks()):
            xs = x * spec.position_scale
            rows = {drive: {"encoder_counts": _encoder_counts(spec, xs, c), "position": xs, "voltage": u}}
            if reference is not None:
                rows[reference] = {"position": r * spec.position_scale}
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
               loop: Mapping[str, float] | None = None) -> _Spec:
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
    return _Spec(source_file, signals, position_scale, voltage_gain, encoder_resolution, counts_given, attribution,
                 library, given, units, bool(reference), None if loop is None else dict(loop))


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
    **parameters :
        ``a``, ``b``, ``k``, ``p``, ``L``, ``sigma``, ``smo_k`` (``None`` = not given), checked
        by the rules replay applies (:mod:`servo_cli.common.parameters`).
    """
    spec = _make_spec(source_file, signals, position_scale, voltage_gain, counts is not None, encoder_resolution,
                      attribution, library, parameters, units, reference is not None, loop)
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
    if len(set(lengths.values())) > 1:
        raise ServoCliError("signals differ in length: " + ", ".join(f"{k!r} {v}" for k, v in lengths.items()))
    return _import_blocks(lambda: iter([(t, x, u, c, r)]), spec, output, window=window)


# ------------------------------------------------------------------------------- .mat

def _loadmat_module():
    try:
        import scipy.io
    except ImportError:
        raise ServoCliError(
            "reading .mat files needs scipy (pip install scipy), or export the data to CSV"
        ) from None
    return scipy.io


def _read_mat(path: str) -> dict[str, np.ndarray]:
    sio = _loadmat_module()
    with open(path, "rb") as fh:
        head = fh.read(128)
    if head.startswith(b"\x89HDF") or b"MATLAB 7.3" in head[:116]:
        raise ServoCliError(
            f"{path}: a MATLAB v7.3 (HDF5) .mat file, which scipy cannot read; re-save it in MATLAB "
            "with save(..., '-v7') or export the signals to CSV"
        )
    try:
        return sio.loadmat(path, squeeze_me=False, mat_dtype=False)
    except NotImplementedError:  # scipy's own v7.3 detection
        raise ServoCliError(
            f"{path}: a MATLAB v7.3 (HDF5) .mat file, which scipy cannot read; re-save it in MATLAB "
            "with save(..., '-v7') or export the signals to CSV"
        ) from None
    except Exception as exc:  # scipy raises MatReadError, ValueError, TypeError... on bad files
        raise ServoCliError(f"{path}: not a readable MATLAB .mat file ({exc})") from None


def _mat_variable(data: Mapping[str, np.ndarray], path: str, name: str, what: str) -> np.ndarray:
    if name not in data:
        have = sorted(k for k in data if not k.startswith("__"))
        raise ServoCliError(
            f"{path}: no {what} variable {name!r} (variables: {', '.join(have) or 'none'})"
        )
    value = data[name]
    if value.dtype.kind in "OVSU":
        raise ServoCliError(f"{path}: variable {name!r} ({what}) is not a numeric array")
    return value


def _local_source(func):
    """The importer on a local path: a URL source (``s3://...``) is read from a temporary copy
    (:func:`servo_cli.common.storage.local_input`); errors name the URL."""
    @functools.wraps(func)
    def on_local_copy(path, output, **options):
        with storage.local_input(path) as local:
            return func(local, output, **options)

    return on_local_copy


@_local_source
def import_mat(
    path: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    time_var: str = "t",
    position_var: str = "qm",
    voltage_var: str = "vir",
    gain_var: str | None = "gtau",
    voltage_gain: float | None = None,
    counts_var: str | None = None,
    position_scale: float = 1.0,
    encoder_resolution: float | None = None,
    attribution: str | None = None,
    a: float | None = None,
    b: float | None = None,
    k: float | None = None,
    p: float | None = None,
    L: float | None = None,
    sigma: float | None = None,
    smo_k: float | None = None,
    library: str | None = None,
    window: TimeWindow | None = None,
    units: str | None = None,
    reference_var: str | None = None,
    loop_kp_var: str | None = None,
    loop_kv_var: str | None = None,
    loop: Mapping[str, float] | None = None,
) -> ImportResult:
    """Imports a MATLAB (v4 to v7, not v7.3) ``.mat`` file into a log (needs scipy).

    The defaults are the EMPS benchmark's names: time ``t`` [s], position ``qm`` [m], voltage
    ``vir`` [V] and the scalar drive gain ``gtau`` [N/V]. The voltage gain is ``voltage_gain``
    when given, else the scalar variable ``gain_var`` (an error if absent), else (with
    ``gain_var=None``) 1. ``reference_var`` (EMPS: ``qg``) is the loop's position reference
    (``/reference``; skipped when the file lacks it and ``loop_kp_var`` is given, i.e. the preset
    on a file without one); ``loop_kp_var``/``loop_kv_var`` (EMPS: ``kp``, ``kv``) are scalar
    variables holding the loop gains (default: :data:`EMPS_LOOP`, when the file lacks them);
    ``loop`` gives them explicitly. See :func:`import_arrays` for the rest.
    """
    src = os.fspath(path)
    data = _read_mat(src)
    t = _mat_variable(data, src, time_var, "time")
    x = _mat_variable(data, src, position_var, "position")
    u = _mat_variable(data, src, voltage_var, "voltage")
    signals = {"time": time_var, "position": position_var, "voltage": voltage_var}
    counts = None
    if counts_var is not None:
        counts = _mat_variable(data, src, counts_var, "counts")
        signals["counts"] = counts_var
    if voltage_gain is not None:
        gain = _parameter("voltage_gain", voltage_gain)
    elif gain_var is not None:
        if gain_var not in data:
            have = sorted(k for k in data if not k.startswith("__"))
            raise ServoCliError(
                f"{src}: no voltage gain variable {gain_var!r} (variables: {', '.join(have) or 'none'}); "
                "give the gain explicitly (--voltage-gain), or another variable (--gain-var)"
            )
        g = _mat_variable(data, src, gain_var, "voltage gain")
        if g.size != 1 or g.dtype.kind not in "biuf":
            raise ServoCliError(f"{src}: voltage gain variable {gain_var!r} is not a real scalar (shape {g.shape})")
        gain = _parameter(f"voltage gain variable {gain_var!r}", g.reshape(-1)[0])
        signals["voltage_gain"] = gain_var
    else:
        gain = 1.0
    reference = None
    preset = loop_kp_var is not None or loop_kv_var is not None
    if reference_var is not None and (reference_var in data or not preset):
        reference = _mat_variable(data, src, reference_var, "reference")
        signals["reference"] = reference_var
        if loop is None and preset:
            loop = {key: _mat_scalar(data, src, var, EMPS_LOOP[key]) if var is not None else EMPS_LOOP[key]
                    for key, var in (("kp", loop_kp_var), ("kv", loop_kv_var))}
    return import_arrays(
        t, x, u, output, source_file=src, signals=signals, position_scale=position_scale, voltage_gain=gain,
        counts=counts, encoder_resolution=encoder_resolution, attribution=attribution, library=library,
        a=a, b=b, k=k, p=p, L=L, sigma=sigma, smo_k=smo_k, window=window, units=units,
        reference=reference, loop=loop,
    )


def _mat_scalar(data: Mapping[str, np.ndarray], path: str, name: str, default: float) -> float:
    """The real scalar variable ``name`` of a .mat file, or ``default`` when the file lacks it."""
    if name not in data:
        return float(default)
    v = _mat_variable(data, path, name, "loop gain")
    if v.size != 1 or v.dtype.kind not in "biuf":
        raise ServoCliError(f"{path}: loop gain variable {name!r} is not a real scalar (shape {v.shape})")
    return _parameter(f"loop gain variable {name!r}", v.reshape(-1)[0])


# ------------------------------------------------------------------------------- CSV
#
# Layout of a CSV file (as drive scopes and spreadsheets write them): lines starting with "#"
# are comments anywhere; the first other non-empty line is the header (column names); then,
# optionally, a units row (detected: the line under the header has no number in it, e.g.
# "[s];[mm];[V]"; or skip exactly --skip-rows lines); then the data, read by pyarrow.csv in blocks
# (memory flat). Delimiter: given, or detected from the header and the first data line among
# ";", tab, ",", "|", else runs of whitespace. Decimal comma: detected when the delimiter is not
# "," and the first 50 lines hold a number written "0,5". Time unit: the units row's entry for
# the time column (s, ms, us/µs, ns; brackets stripped), or time_scale [s per unit].

_DELIMITERS = (";", "\t", ",", "|")
#: Seconds per unit of the time column, by the unit in a units row.
TIME_UNITS = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "us": 1e-6, "\u00b5s": 1e-6, "\u03bcs": 1e-6, "ns": 1e-9}
_NUMBER_RE = re.compile(r"^[+-]?(\d+([.,]\d*)?|[.,]\d+)([eE][+-]?\d+)?$|^[+-]?(nan|inf|infinity)$", re.I)
#: Lines read to find the layout (header, units row, delimiter, decimal comma).
_SAMPLE_LINES = 50
#: Bytes per block handed to pyarrow.
CSV_BLOCK_SIZE = 1 << 20


@dataclass
class _CsvLayout:
    names: list[str]
    delimiter: str | None  # None: runs of whitespace
    decimal: str
    data_offset: int  # byte offset of the first data line
    data_line: int  # its line number (1-based)
    units: dict[str, str]
    header: bool = True  # False: no header row (--no-header), the columns numbered (csv_columns)


def _split(line: str, delimiter: str | None) -> list[str]:
    fields = line.split() if delimiter is None else next(csv.reader([line], delimiter=delimiter))
    return [f.strip().strip('"').strip("'").strip() for f in fields]


def _is_comment(line: str) -> bool:
    return not line.strip() or line.lstrip().startswith("#")


def _detect_delimiter(header: str, first: str | None) -> str | None:
    for d in _DELIMITERS:
        n = header.count(d)
        if n and (first is None or first.count(d) == n or (d != "," and first.count(d) == n)):
            return d
    return None


def _looks_like_units(fields: list[str]) -> bool:
    """A row right under the header with no number in it (units, or a second header line)."""
    return any(fields) and not any(_NUMBER_RE.match(f) for f in fields if f)


def _decode(raw: bytes, first: bool) -> str:
    """A preamble line: UTF-8 (a BOM on the first line dropped), else cp1252, as spreadsheets
    on Windows write (e.g. a units row with "\xb5s"); the data part is numbers only."""
    try:
        return raw.decode("utf-8-sig" if first else "utf-8")
    except UnicodeDecodeError:
        return raw.decode("cp1252", errors="replace")


def _first_lines(path: str, wanted: int) -> list[tuple[int, int, str]]:
    """(line number, byte offset, text) of the file's first lines, up to ``wanted`` lines that
    are not comments, then an empty end-of-file entry."""
    try:
        fh = open(path, "rb")
    except OSError as exc:
        raise ServoCliError(f"{path}: {exc.strerror or exc}") from None
    lines, offset = [], 0
    with fh:
        head = fh.read(1 << 16)
        bad = re.search(rb"[\x00-\x08\x0e-\x1f\x7f]", head)
        if bad:
            raise ServoCliError(f"{path}: not a UTF-8 text (CSV) file: control byte 0x{bad.group()[0]:02x} at byte "
                                f"{bad.start()}")
        fh.seek(0)
        for number, raw in enumerate(fh, start=1):
            lines.append((number, offset, _decode(raw, number == 1)))
            offset += len(raw)
            if sum(not _is_comment(t) for _, _, t in lines) >= wanted:
                break
    lines.append((len(lines) + 1, offset, ""))
    return lines


def _choose_delimiter(delimiter: str | None, header: str, first: str | None) -> str | None:
    if delimiter in (" ", "whitespace"):
        return None
    return _detect_delimiter(header, first) if delimiter is None else delimiter


def _units_and_data(rest: list, names: list[str], delim: str | None, skip_rows: int | None):
    """The units row (as {column: unit}) and the data lines after the header."""
    if skip_rows is not None:
        if skip_rows < 0:
            raise ServoCliError(f"invalid --skip-rows {skip_rows}: must be >= 0")
        return {}, rest[skip_rows:]
    if rest:
        fields = _split(rest[0][2].strip("\r\n"), delim)
        if _looks_like_units(fields):
            return {name: f.strip("[]() ") for name, f in zip(names, fields)}, rest[1:]
    return {}, rest


def _preamble(path: str, delimiter: str | None, skip_rows: int | None, header: bool = True) -> _CsvLayout:
    """Header, units row and the data's start, from the first lines (read as text); without a
    header row (``header=False``) the data starts at the first line that is not a comment (after
    ``skip_rows`` lines), and the columns are numbered from its fields."""
    lines = _first_lines(path, _SAMPLE_LINES + (skip_rows or 0))
    content = [(n, o, t) for n, o, t in lines if not _is_comment(t)]
    if not header:
        if skip_rows is not None and skip_rows < 0:
            raise ServoCliError(f"invalid --skip-rows {skip_rows}: must be >= 0")
        data = content[skip_rows or 0:]
        if not data:
            raise ServoCliError(f"{path}: no data line")
        delim = _choose_delimiter(delimiter, data[0][2], data[1][2] if len(data) > 1 else None)
        names = numbered_names(len(_split(data[0][2].strip("\r\n"), delim)))
        sample = "".join(t for _, _, t in data)
        decimal = "," if delim != "," and re.search(r"\d,\d", sample) else "."
        return _CsvLayout(names, delim, decimal, data[0][1], data[0][0], {}, header=False)
    if not content:
        raise ServoCliError(f"{path}: no header line (the first line must name the columns)")
    header, rest = content[0][2], content[1:]
    delim = _choose_delimiter(delimiter, header, rest[0][2] if rest else None)
    names = _split(header.strip("\r\n"), delim)
    units, data = _units_and_data(rest, names, delim, skip_rows)
    number, start = (data[0][0], data[0][1]) if data else (lines[-1][0], lines[-1][1])
    sample = "".join(t for _, _, t in data)
    decimal = "," if delim != "," and re.search(r"\d,\d", sample) else "."
    return _CsvLayout(names, delim, decimal, start, number, units)


class _CsvStream:
    """The data part of a CSV file as pyarrow reads it: comment lines emptied (pyarrow skips
    empty lines), and for a whitespace-delimited file each run of blanks made one tab."""

    _COMMENT = re.compile(rb"(?m)^[ \t]*#[^\n]*")
    _LEAD = re.compile(rb"(?m)^[ \t]+")
    _TRAIL = re.compile(rb"(?m)[ \t]+(?=\r?$)")
    _RUNS = re.compile(rb"[ \t]+")

    def __init__(self, path: str, offset: int, whitespace: bool) -> None:
        self.fh = open(path, "rb")
        self.fh.seek(offset)
        self.whitespace = whitespace
        self.rest = b""
        self.closed = False

    def _clean(self, data: bytes) -> bytes:
        data = self._COMMENT.sub(b"", data)
        if self.whitespace:
            data = self._RUNS.sub(b"\t", self._TRAIL.sub(b"", self._LEAD.sub(b"", data)))
        return data

    def read(self, size: int = -1) -> bytes:
        raw = self.fh.read(size if size and size > 0 else -1)
        data = self.rest + raw
        if raw and size and size > 0:
            cut = data.rfind(b"\n") + 1
            if cut == 0:  # no complete line yet: keep reading
                self.rest = data
                return self.read(size) if raw else b""
            data, self.rest = data[:cut], data[cut:]
        else:
            self.rest = b""
        return self._clean(data)

    def readable(self) -> bool:
        return True

    def close(self) -> None:
        self.closed = True
        self.fh.close()


class _CsvLocator(_Locator):
    """FILE:LINE of a data row, found by scanning the file (only when there is an error)."""

    def __init__(self, path: str, layout: _CsvLayout) -> None:
        self.path, self.layout = path, layout

    def line(self, index: int) -> int:
        with open(self.path, "rb") as fh:
            fh.seek(self.layout.data_offset)
            row = -1
            for number, raw in enumerate(fh, start=self.layout.data_line):
                if not _is_comment(_decode(raw, False)):
                    row += 1
                    if row == index:
                        return number
        return self.layout.data_line

    def prefix(self, index: int) -> str:
        return f"{self.path}:{self.line(index)}"

    def sample(self, index: int) -> str:
        return f"line {self.line(index)}"

    def first_bad_line(self, columns: dict[str, int], width: int) -> str | None:
        """The first data line pyarrow refused, and why."""
        with open(self.path, "rb") as fh:
            fh.seek(self.layout.data_offset)
            for number, raw in enumerate(fh, start=self.layout.data_line):
                text = _decode(raw, False).strip("\r\n")
                if _is_comment(text):
                    continue
                fields = _split(text, self.layout.delimiter)
                if len(fields) != width:
                    return f"{self.path}:{number}: expected {width} fields, got {len(fields)}: {text[:80]!r}"
                for role, i in columns.items():
                    value = fields[i].replace(self.layout.decimal, ".") if self.layout.decimal == "," else fields[i]
                    try:
                        float(value)
                    except ValueError:
                        which = repr(self.layout.names[i]) if self.layout.header else str(i + 1)
                        return f"{self.path}:{number}: {role} column {which}: {fields[i]!r} is not a number"
        return None


class _CsvSource:
    """The blocks of (t [s], position, voltage, counts) of a CSV file, read by pyarrow.csv."""

    def __init__(self, path: str, wanted: dict[str, str], delimiter: str | None, skip_rows: int | None,
                 time_scale: float | None, header: bool = True) -> None:
        self.path = path
        self.layout = _preamble(path, delimiter, skip_rows, header)
        self.idx = {role: resolve_column(spec, self.layout.names, path, role, header) for role, spec in wanted.items()}
        self.wanted = wanted
        self.time_scale = self._time_scale(time_scale)
        self.locator = _CsvLocator(path, self.layout)

    def _time_scale(self, given: float | None) -> float:
        if given is not None:
            scale = _parameter("time_scale", given)
            if not scale > 0:
                raise ServoCliError(f"invalid --time-scale {given!r}: must be > 0 (seconds per unit of the time column)")
            return scale
        time_name = self.layout.names[self.idx["time"]]
        unit = self.layout.units.get(time_name)
        if unit is None or unit == "":
            return 1.0
        if unit.lower() in TIME_UNITS or unit in TIME_UNITS:
            return TIME_UNITS.get(unit, TIME_UNITS.get(unit.lower(), 1.0))
        raise ServoCliError(f"{self.path}: time column {time_name!r} has unit {unit!r} in the units row; "
                            f"expected one of s, ms, us, ns (or give --time-scale)")

    def _reader(self):
        import pyarrow as pa
        import pyarrow.csv as pacsv

        names = [n if n else f"column{i}" for i, n in enumerate(self.layout.names)]
        names = [n if names.count(n) == 1 else f"{n}#{i}" for i, n in enumerate(names)]
        self.columns = {role: names[i] for role, i in self.idx.items()}
        stream = self.stream = _CsvStream(self.path, self.layout.data_offset, self.layout.delimiter is None)
        read = pacsv.ReadOptions(column_names=names, block_size=CSV_BLOCK_SIZE)
        parse = pacsv.ParseOptions(delimiter=self.layout.delimiter or "\t")
        convert = pacsv.ConvertOptions(column_types={c: pa.float64() for c in self.columns.values()},
                                       include_columns=sorted(set(self.columns.values())),
                                       decimal_point=self.layout.decimal)
        return pacsv.open_csv(stream, read_options=read, parse_options=parse, convert_options=convert)

    def blocks(self):
        import pyarrow as pa

        self.stream = None
        try:
            for batch in self._reader():
                col = {role: batch.column(name).to_numpy(zero_copy_only=False).astype(np.float64)
                       for role, name in self.columns.items()}
                yield (col["time"] * self.time_scale, col["position"], col["voltage"], col.get("counts"),
                       col.get("reference"))
        except pa.ArrowInvalid as exc:
            bad = self.locator.first_bad_line(self.idx, len(self.layout.names))
            if bad is None and "Empty CSV" in str(exc):
                return  # no data lines: "need at least 2 samples" follows
            raise ServoCliError(bad or f"{self.path}: {one_line(str(exc))}") from None
        finally:
            if self.stream is not None:
                self.stream.close()


@_local_source
def import_csv(
    path: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    time_column: str | int,
    position_column: str | int,
    voltage_column: str | int,
    counts_column: str | int | None = None,
    reference_column: str | int | None = None,
    loop: Mapping[str, float] | None = None,
    header: bool = True,
    position_scale: float = 1.0,
    voltage_gain: float = 1.0,
    delimiter: str | None = None,
    skip_rows: int | None = None,
    time_scale: float | None = None,
    encoder_resolution: float | None = None,
    attribution: str | None = None,
    a: float | None = None,
    b: float | None = None,
    k: float | None = None,
    p: float | None = None,
    L: float | None = None,
    sigma: float | None = None,
    smo_k: float | None = None,
    library: str | None = None,
    window: TimeWindow | None = None,
    units: str | None = None,
) -> ImportResult:
    """Imports a delimited text file with a header line naming the columns into a log, read
    with ``pyarrow.csv`` in blocks (memory flat; two passes: checks, then the log).

    The layout (comments, units row, delimiter, decimal comma, time unit) is described above
    ``_preamble``; ``skip_rows`` skips that many lines after the header instead of detecting a
    units row; ``time_scale`` is seconds per unit of the time column (overrides the units row).
    Columns are picked by header name or by 1-based number (:mod:`servo_cli.log.csv_columns`);
    ``header=False``: the file has no header row (numbers only; no units row). Every data row
    must have a number in each of them. ``reference_column``: the loop's position reference
    (``/reference``), ``loop``: its gains (see :func:`import_arrays`). Errors name the file's line (``FILE:LINE: ...``). See
    :func:`import_arrays` for the rest.
    """
    src = os.fspath(path)
    wanted = {"time": time_column, "position": position_column, "voltage": voltage_column}
    if counts_column is not None:
        wanted["counts"] = counts_column
    if reference_column is not None:
        wanted["reference"] = reference_column
    spec = _make_spec(src, {r: str(c) for r, c in wanted.items()}, position_scale, voltage_gain,
                      counts_column is not None, encoder_resolution, attribution, library,
                      {"a": a, "b": b, "k": k, "p": p, "L": L, "sigma": sigma, "smo_k": smo_k}, units,
                      reference_column is not None, loop)
    source = _CsvSource(src, wanted, delimiter, skip_rows, time_scale, header)
    spec.signals.update({role: source.layout.names[i] for role, i in source.idx.items()})
    return _import_blocks(source.blocks, spec, output, source.locator, window=window)
