"""The temporary files every output is written to before it is renamed into place.

One naming scheme, ``.NAME.PID.RANDOM.tmp`` in the target folder, and one way to create them
(exclusively, with an advisory lock held while they are written), shared by the log writer
and the other outputs, so that ``servo_cli.common.outputs.remove_stale_temps`` recognises them all.
"""
from __future__ import annotations

import os

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no advisory locks, the PID test alone
    fcntl = None  # type: ignore[assignment]

__all__ = ["TEMP_SUFFIX", "create_temp", "lock_temp", "temp_path"]

#: The suffix of every temporary output file.
TEMP_SUFFIX = ".tmp"


def temp_path(path: str | os.PathLike[str]) -> str:
    """A fresh temporary name ``.NAME.PID.RANDOM.tmp`` next to ``path``."""
    folder, base = os.path.split(os.path.abspath(os.fspath(path)))
    import secrets  # here: its hashlib (OpenSSL) is slow to import, and a reader never names a file

    return os.path.join(folder, f".{base}.{os.getpid()}.{secrets.token_hex(4)}{TEMP_SUFFIX}")


def lock_temp(fd: int) -> None:
    """Marks an open temporary file as in use: a later run that finds it (this one killed)
    removes it only if nobody holds the lock; the kernel releases it when the process ends."""
    if fcntl is not None:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:  # a file system without locks: the PID test still protects it
            pass


def create_temp(path: str | os.PathLike[str]) -> tuple[int, str]:
    """Creates (exclusively) and locks a temporary file for ``path``; returns (fd, its path)."""
    while True:
        tmp = temp_path(path)
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0), 0o666)
            break
        except FileExistsError:  # pragma: no cover - 32 random bits collided
            continue
    lock_temp(fd)
    return fd, tmp
