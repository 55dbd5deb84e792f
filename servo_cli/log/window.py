"""A time window of a log or a recording: ``--start``/``--end``, seconds from its start.

The start ``t0`` is the first sample of what is read: for replay, identify and plot the first
position sample the replay reads (paired with a voltage), the sample that is at 0 s in a
replay's output; for import the first row of the recording. A sample at ``t`` is in the window
when ``start <= t - t0 <= end`` (both bounds included; no ``end``: to the log's end). Log times
are whole nanoseconds, so the bounds are taken to the nearest nanosecond. The times written
stay the log's own (log_time, and seconds from ``t0``): a window cuts the log, it does not
shift it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from servo_cli.common.errors import ServoCliError

__all__ = ["TimeWindow"]


@dataclass(frozen=True)
class TimeWindow:
    """``start``/``end`` [s] from the log's start (``None``: from its start, to its end)."""

    start: float | None = None
    end: float | None = None

    @classmethod
    def of(cls, start: float | None, end: float | None) -> "TimeWindow | None":
        """The window of ``--start``/``--end`` (checked), or ``None`` when neither is given."""
        if start is None and end is None:
            return None
        window = cls(start, end)
        window.check()
        return window

    def check(self) -> None:
        """Raises naming the option: a bound not finite, negative, or ``end <= start``."""
        for name, value in (("--start", self.start), ("--end", self.end)):
            if value is not None and not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ServoCliError(f"invalid {name} {value!r}: must be finite and >= 0 (seconds from the first sample)")
        if self.end is not None and self.end <= (self.start or 0.0):
            raise ServoCliError(f"invalid window --start {self.start or 0.0:g} --end {self.end:g}: --end must be "
                                f"after --start")

    def bounds_ns(self, t0: int) -> tuple[int, int]:
        """The first and the last log_time [ns] in the window, both included."""
        lo = t0 + int(round((self.start or 0.0) * 1e9))
        hi = np.iinfo(np.int64).max if self.end is None else t0 + int(round(self.end * 1e9))
        return lo, min(hi, int(np.iinfo(np.int64).max))

    def mask(self, log_time: np.ndarray, t0: int) -> np.ndarray:
        """Which of ``log_time`` [ns] are in the window."""
        lo, hi = self.bounds_ns(t0)
        return (log_time >= lo) & (log_time <= hi)

    def describe(self) -> str:
        """``--start 1 --end 2`` (the options as given)."""
        parts = [f"--start {self.start:g}"] if self.start is not None else []
        parts += [f"--end {self.end:g}"] if self.end is not None else []
        return " ".join(parts)

    def empty_error(self, path: str | None, what: str, duration: float | None, whose: str = "the log"
                    ) -> ServoCliError:
        """The error for a window that holds no sample of ``what``, with the log's length
        (``path`` None: the caller names the file)."""
        lasts = f"; {whose} lasts {duration:g} s" if duration is not None else ""
        where = f"{path}: " if path else ""
        return ServoCliError(f"{where}the window {self.describe()} holds no sample of {what}{lasts}")

    def as_dict(self) -> dict:
        return {"start": self.start, "end": self.end}
