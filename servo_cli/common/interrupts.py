"""Clean interrupts: SIGINT and SIGTERM unwind the run like an error, so every output's
``with`` block and ``finally`` removes its staging file and aborts its upload, and the workers
of a local pool die with their client (docs/errors.md, "Interrupts").

- In the client (:func:`install`): SIGINT raises ``KeyboardInterrupt`` (Python's default),
  SIGTERM raises :class:`Terminated` (a ``KeyboardInterrupt``, so the same clean-up runs).
  ``servo-cli`` prints ``interrupted`` and exits 130 (SIGINT) or ``interrupted (SIGTERM)`` and
  143 (SIGTERM: 128 + 15, the shell's convention).
- In a pool worker (:func:`init_worker`): SIGINT is ignored (a Ctrl-C reaches the whole process
  group; the client decides and stops the pool), SIGTERM unwinds the running task (its staging
  file goes) and ends the process, and ``prctl(PR_SET_PDEATHSIG, SIGTERM)`` (Linux) sends it
  SIGTERM when the client dies, however it dies (SIGKILL included).
"""
from __future__ import annotations

import os
import signal
import sys
from typing import Any, Callable

__all__ = ["EXIT_SIGINT", "EXIT_SIGTERM", "Terminated", "exit_status", "init_worker", "install", "message",
           "run_in_worker"]

EXIT_SIGINT = 130
EXIT_SIGTERM = 143
_PR_SET_PDEATHSIG = 1


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the process runs, like ``KeyboardInterrupt`` for SIGINT."""

    signum = signal.SIGTERM


def _raise_terminated(signum, frame) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # one unwinding; a second SIGTERM does not cut it short
    raise Terminated()


def install():
    """In the main thread of the client: SIGTERM raises :class:`Terminated`. Returns the
    previous handler (for :func:`restore`), or None when not in the main thread."""
    try:
        return signal.signal(signal.SIGTERM, _raise_terminated)
    except ValueError:  # pragma: no cover - not the main thread (embedded use)
        return None


def restore(previous) -> None:
    """Puts back the SIGTERM handler :func:`install` replaced."""
    if previous is not None:
        try:
            signal.signal(signal.SIGTERM, previous)
        except ValueError:  # pragma: no cover
            pass


def exit_status(exc: BaseException) -> int:
    return EXIT_SIGTERM if isinstance(exc, Terminated) else EXIT_SIGINT


def message(exc: BaseException) -> str:
    return "interrupted (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"


_in_task = False


def _worker_sigterm(signum, frame) -> None:
    if _in_task:  # unwind the task: its outputs' staging files are removed
        _raise_terminated(signum, frame)
    os._exit(EXIT_SIGTERM)  # idle: nothing to clean up


def init_worker(parent: int | None = None) -> None:
    """In a pool worker, once: SIGINT ignored, SIGTERM unwinds, SIGTERM when ``parent`` dies."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _worker_sigterm)
    if sys.platform.startswith("linux"):
        try:
            import ctypes  # here: only pool workers need it (the CLI's start-up does not)

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover
            pass
    if parent is not None and os.getppid() != parent:  # the client died before prctl
        os._exit(EXIT_SIGTERM)


def run_in_worker(fn: Callable[[Any], Any], task: Any) -> Any:
    """Runs one task in a pool worker; a SIGTERM during it unwinds it, then ends the worker."""
    global _in_task
    _in_task = True
    try:
        return fn(task)
    except Terminated:
        os._exit(EXIT_SIGTERM)  # the task's clean-up has run
    finally:
        _in_task = False
