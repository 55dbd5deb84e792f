"""``replay --smooth``: a zero-lag (zero-phase) estimate of F for offline analysis.

The linear estimators give F through a known low-pass: the UIO (5) F/(ks+1), the position-form
UIO F/(ks+1)^2, the NDO F/(s/L+1), the ESO p^2/(s+p)^2 F = F/(s/p+1)^2. Running the same
low-pass once more **backward in time** over the causal estimate (a forward-backward pass, as
``scipy.signal.filtfilt``) cancels its phase: the smoothed estimate is F filtered by
``|1/(j w tau + 1)|^(2 order)``, real and positive, with no lag (docs/replay.md, "Zero-lag
estimate: --smooth"). The backward pass is the C++ ``_core.ReverseFilter``
(cpp/include/servo_uio/reverse_filter.hpp): each stage the exact first-order-hold step over each
interval's own length, so irregular timing is handled per interval; it restarts at rest at the
last sample of every segment (the log's end, before a gap or a bad span), as the causal
estimators restart at their first.

Streaming: the forward (causal) pass spills each block to ``.npy`` files in a temporary folder
(:class:`SmoothSpill`); the backward pass then reads them from the last block to the first,
carrying its state, and writes the smoothed column per block; the output is written last, in
forward order, block by block. Memory holds one block at a time, whatever the log's length.
"""
from __future__ import annotations

import os
import tempfile
from typing import Iterator, Sequence

import numpy as np

from servo_cli import _core
from servo_cli.common.errors import ServoCliError, named_os_error

#: The estimators whose estimate is a known linear low-pass of F (the SMO's is not).
SMOOTHABLE = ("uio", "eso", "ndo")
SUFFIX = "_smooth"
#: Flags per sample for the backward pass (``_core.ReverseFilter.run``).
ORDINARY, SEGMENT_START, BAD = 0, 1, 2
METHOD = ("forward-backward: the estimator's own low-pass run again backward in time over its causal estimate; "
          "F filtered by |1/(j w tau + 1)|^(2 order), zero phase")


def smooth_name(name: str) -> str:
    return name + SUFFIX


def check_smoothable(estimators: Sequence[str]) -> None:
    """One-line error for ``--smooth`` with an estimator it cannot smooth."""
    bad = [e for e in estimators if e not in SMOOTHABLE]
    if bad:
        raise ServoCliError(f"--smooth: {', '.join(bad)} not supported (the sliding-mode observer is not a linear "
                            f"filter of F, so no backward pass removes its lag): choose --estimator from "
                            f"{', '.join(SMOOTHABLE)}")


def smoothing_filters(estimators: Sequence[str], params: dict, uio_form: str) -> dict[str, tuple[float, int]]:
    """(tau, order) of each estimator's low-pass F_hat = F/(tau s + 1)^order."""
    check_smoothable(estimators)
    out = {}
    for name in estimators:
        if name == "uio":
            out[name] = (float(params["k"]), 2 if uio_form == "position" else 1)
        elif name == "eso":
            out[name] = (1.0 / float(params["p"]), 2)
        else:  # ndo
            out[name] = (1.0 / float(params["L"]), 1)
    return out


def flags_of(n: int, cuts: np.ndarray, good: np.ndarray | None, first_restarts: bool) -> np.ndarray:
    """The backward pass's flag per sample: BAD for a sample not fed, SEGMENT_START where the
    causal estimators (re)start (the first sample, after a gap, after a bad span)."""
    flags = np.zeros(n, np.int8)
    flags[np.asarray(cuts, np.int64)] = SEGMENT_START
    if first_restarts:
        flags[0] = SEGMENT_START
    if good is not None:
        flags[1:][good[1:] & ~good[:-1]] = SEGMENT_START
        flags[~good] = BAD
    return flags


class SmoothSpill:
    """The causal blocks kept on disk, then the backward pass, then the blocks in forward order
    with ``<name>_smooth`` added (a bad span holds the last smoothed value before it, as the
    causal estimate holds its own)."""

    def __init__(self, filters: dict[str, tuple[float, int]]) -> None:
        self.filters = filters
        self._dir = tempfile.TemporaryDirectory(prefix="servo-uio-smooth-")
        self._keys: list[tuple[str, ...]] = []

    def _file(self, i: int, key: str) -> str:
        return os.path.join(self._dir.name, f"{i}.{key}.npy")

    def _save(self, i: int, key: str, value) -> None:
        try:
            np.save(self._file(i, key), np.asarray(value), allow_pickle=False)
        except OSError as exc:  # e.g. ENOSPC in the temporary folder: named, one line in the CLI
            raise named_os_error(exc, f"{self._dir.name} (--smooth's temporary blocks; set TMPDIR)") from None

    def add(self, block: dict, h: np.ndarray, flags: np.ndarray) -> None:
        i = len(self._keys)
        for key, value in block.items():
            self._save(i, key, value)
        self._save(i, "_h", h)
        self._save(i, "_flags", flags)
        self._keys.append(tuple(block))

    def backward(self) -> None:
        passes = {name: _core.ReverseFilter(tau=tau, order=order) for name, (tau, order) in self.filters.items()}
        for i in range(len(self._keys) - 1, -1, -1):
            h = np.load(self._file(i, "_h"))
            flags = np.load(self._file(i, "_flags"))
            for name, rf in passes.items():
                self._save(i, smooth_name(name), rf.run(np.load(self._file(i, name)), h, flags))

    def blocks(self) -> Iterator[dict]:
        held = {name: 0.0 for name in self.filters}
        for i, keys in enumerate(self._keys):
            blk = {key: np.load(self._file(i, key)) for key in keys}
            bad = np.load(self._file(i, "_flags")) == BAD
            for name in self.filters:
                s = np.load(self._file(i, smooth_name(name)))
                if bad.any():  # hold the last good value over a bad span (vectorised forward fill)
                    idx = np.maximum.accumulate(np.where(bad, 0, np.arange(1, len(s) + 1)))
                    s = np.concatenate([[held[name]], s])[idx]
                held[name] = float(s[-1])
                blk[smooth_name(name)] = s
            for key in keys:
                os.remove(self._file(i, key))
            yield blk

    def close(self) -> None:
        self._dir.cleanup()
