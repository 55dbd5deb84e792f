"""Output-path policy shared by every command that writes a file (docs/errors.md, "Outputs").

- :func:`check_output`, before any work: never the input file, not a folder, the folder
  exists, and an existing file only with ``--force``.
- Every output is written to a temporary file ``.NAME.PID.RANDOM.tmp`` in the target folder
  and given the name ``NAME`` only when complete (:func:`servo_cli.common.publish.finish_local`:
  created exclusively unless the check was made with ``force``, else ``os.replace``; atomic on
  one file system), so a run that fails or is killed leaves either no ``NAME`` or the previous
  one untouched, and a ``NAME`` another run created meanwhile is never replaced. The writer
  holds an exclusive ``flock`` on its temporary file while it writes.
- A run killed by SIGKILL (or a power cut) cannot remove its temporary file. The next run
  that writes the same ``NAME`` removes such stale files: those whose PID is not a running
  process on this machine and whose lock nobody holds (:func:`remove_stale_temps`).
"""
from __future__ import annotations

import contextlib
import errno
import os
import re
import sys
from collections.abc import Iterator
from typing import IO

from servo_cli.common import publish, storage
from servo_cli.common.errors import OutputExistsError, ServoCliError, named_os_error
from servo_cli.common.redact import display

from servo_cli.common.tempfiles import TEMP_SUFFIX, create_temp

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no advisory locks, the PID test alone
    fcntl = None  # type: ignore[assignment]


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError as exc:  # EPERM: it exists, owned by someone else
        return exc.errno == errno.EPERM
    return True


def _locked(path: str) -> bool:
    """Whether another process holds the temporary file's lock."""
    if fcntl is None:
        return False
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return True  # vanished or unreadable: leave it
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        return exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES)
    finally:
        os.close(fd)
    return False


def stale_temps(path: str | os.PathLike[str]) -> list[tuple[str, int]]:
    """Temporary files of ``path`` left by dead processes: ``(file, pid)`` pairs."""
    folder, base = os.path.split(os.path.abspath(os.fspath(path)))
    pattern = re.compile(rf"\.{re.escape(base)}\.(\d+)\.[0-9a-f]+{re.escape(TEMP_SUFFIX)}")
    try:
        names = os.listdir(folder)
    except OSError:
        return []
    found = []
    for name in sorted(names):
        m = pattern.fullmatch(name)
        if m is None:
            continue
        pid = int(m.group(1))
        full = os.path.join(folder, name)
        if not _pid_alive(pid) and not _locked(full):
            found.append((full, pid))
    return found


def remove_stale_temps(path: str | os.PathLike[str], *, quiet: bool = False) -> list[str]:
    """Removes the temporary files of ``path`` that killed runs left (see :func:`stale_temps`);
    says so on stderr unless ``quiet``. Returns the files removed."""
    removed = []
    for full, pid in stale_temps(path):
        try:
            os.unlink(full)
        except OSError:
            continue
        removed.append(full)
        if not quiet:
            print(f"note: removed {display(full)}, a partial output left by an interrupted run (pid {pid})",
                  file=sys.stderr, flush=True)
    return removed


def check_output(path: str, *, force: bool, inputs: tuple[str, ...] = ()) -> None:
    """Refuses to overwrite an input, or an existing file unless ``force``; checks the folder.
    Then removes the stale temporary files of ``path`` (:func:`remove_stale_temps`). A URL
    (``s3://...``) is checked by :func:`servo_cli.common.storage.check_remote_output`."""
    if not storage.is_local(path):
        storage.check_remote_output(path, force=force, inputs=inputs)
        publish.declare(path, force=force)
        return
    storage.check_not_input(path, inputs)  # a bag's files, links, file:// and URL aliases
    path = storage.local_path(path)  # a file:// URL is its local path
    if os.path.isdir(path):
        raise ServoCliError(f"{path}: is a directory")
    if os.path.exists(path) and not force:
        raise OutputExistsError(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise ServoCliError(f"{path}: folder {folder} does not exist")
    remove_stale_temps(path)
    publish.declare(path, force=force)  # the final step creates it exclusively unless force


@contextlib.contextmanager
def atomic_file(path: str | os.PathLike[str], mode: str = "wb") -> Iterator[IO]:
    """A file object on a temporary file next to ``path``, renamed over ``path`` when the
    ``with`` block ends normally (after ``fsync``) and removed if it raises; for a URL
    (``s3://...``), a local file uploaded when the block ends normally (nothing otherwise)."""
    final = os.fspath(path)
    local = storage.local_path(final)  # a plain path, or the path of a file:// URL
    if local is None:  # a URL: staged locally, uploaded when the block ends
        with storage.open_output(final, mode) as fh:
            yield fh
        return
    fd, tmp = create_temp(local)
    fh = os.fdopen(fd, mode)
    try:
        yield fh
        fh.flush()
        os.fsync(fh.fileno())
        fh.close()
        publish.finish_local(tmp, local)
    except BaseException as exc:
        with contextlib.suppress(OSError):  # closing flushes: it can fail again (ENOSPC)
            fh.close()
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, OSError):  # e.g. ENOSPC from a write: name the output
            raise named_os_error(exc, final) from None
        raise


class TempOutput:
    """An output file written over several calls (a streaming writer's): a temporary file
    next to ``path`` (``file``), moved into place by :meth:`commit` (after ``fsync``) or
    removed by :meth:`discard`; an OS error names ``path`` (``OUT: No space left on device``).
    The streaming twin of :func:`atomic_file`."""

    def __init__(self, path: str | os.PathLike[str], mode: str = "wb", **open_options) -> None:
        self.path = os.fspath(path)
        fd, self._tmp = create_temp(self.path)
        self.file = os.fdopen(fd, mode, **open_options)

    def commit(self) -> None:
        try:
            self.file.flush()
            os.fsync(self.file.fileno())
            self.file.close()
            publish.finish_local(self._tmp, self.path)
        except OSError as exc:
            self.discard()
            raise named_os_error(exc, self.path) from None

    def discard(self) -> None:
        with contextlib.suppress(OSError):  # closing flushes: it can fail again (ENOSPC)
            self.file.close()
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self._tmp)
