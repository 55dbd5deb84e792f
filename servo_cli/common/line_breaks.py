"""Where a plotted time series must not be joined: gaps in time and bad spans (issue 25).

In: the times of the samples drawn (after any decimation) and their columns, optionally a mask
of bad samples. Out: the same with one NaN row inserted in each gap (its time midway) and NaN
over the bad samples, so that matplotlib breaks the line there instead of drawing a straight
segment across. A gap is an interval longer than :data:`GAP_FACTOR` times the median interval
of the samples drawn (for a decimated series the median is the stride's: a gap must be longer
than two strides' worth of samples). Pure numpy, no plotting library.
"""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np

#: An interval longer than this many median intervals is a gap (the line breaks there).
GAP_FACTOR = 2.0


def gap_indices(t: np.ndarray, factor: float = GAP_FACTOR) -> np.ndarray:
    """The indices ``i`` with ``t[i + 1] - t[i] > factor * median interval`` (the median of the
    positive intervals; none for fewer than three samples or no positive interval)."""
    t = np.asarray(t, dtype=float)
    if t.size < 3:
        return np.empty(0, np.intp)
    d = np.diff(t)
    positive = d[d > 0]
    if not positive.size:
        return np.empty(0, np.intp)
    return np.flatnonzero(d > factor * float(np.median(positive)))


def break_lines(t: np.ndarray, columns: Mapping[str, np.ndarray], *, bad: np.ndarray | None = None,
                factor: float = GAP_FACTOR) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """``(t, columns)`` ready to draw: NaN where ``bad`` is true (every column given), and one row
    inserted after each gap of :func:`gap_indices`: time midway, NaN in every column. The
    columns come back as float arrays; the input arrays are not modified."""
    t = np.asarray(t, dtype=float)
    out = {}
    for name, values in columns.items():
        v = np.asarray(values, dtype=float)
        if bad is not None:
            v = np.where(bad, np.nan, v)
        out[name] = v
    gaps = gap_indices(t, factor)
    if not gaps.size:
        return t, out
    at = gaps + 1
    t_out = np.insert(t, at, 0.5 * (t[gaps] + t[gaps + 1]))
    return t_out, {name: np.insert(v, at, np.nan) for name, v in out.items()}
