"""The last step of every output: the finished staged file gets its final name, exclusively.

``servo-cli`` checks an output before any work (:func:`servo_cli.common.outputs.check_output`),
but a run may take minutes, and another run may create the same name meanwhile. So the final
step creates the name *exclusively* unless the output is replaced on purpose (``--force``):

- local: ``renameat2(RENAME_NOREPLACE)`` (Linux, through ctypes), else ``os.link`` of the staged
  file to the final name (fails with ``EEXIST``) and the staged name removed; both are atomic;
- an object store: a conditional upload (``IfNoneMatch: *`` on S3's ``PutObject`` and
  ``CompleteMultipartUpload``: s3fs's ``mode="create"``); a store without one gets the check
  just before the upload (a race window, docs/scale.md).

When the name appeared meanwhile, nothing is lost: this run's result is kept under
``STEM.conflict-PID.EXT`` next to it (created exclusively too) and
:class:`OutputAppearedError` names both.

Which outputs are exclusive is declared by the check (:func:`declare`): ``check_output(path,
force=False)`` makes ``path`` exclusive in this process; a fleet carries the declarations to
its workers (:func:`exclusive_among`, :func:`declare_exclusive`). A library writer whose output
was never checked replaces, as before.
"""
from __future__ import annotations

import ctypes
import errno
import os
import posixpath
from typing import Iterable
from urllib.parse import urlsplit

from servo_cli.common.errors import ServoCliError

__all__ = ["OutputAppearedError", "conflict_name", "declare", "declare_exclusive", "exclusive",
           "exclusive_among", "finish_local"]

_EXCLUSIVE: set[str] = set()


class OutputAppearedError(ServoCliError):
    """The output's name was created by someone else while this run wrote it."""

    def __init__(self, path: str, kept: str | None) -> None:
        self.path, self.kept = path, kept
        where = f"this run's result is kept as {kept}" if kept else "this run's result was not kept"
        super().__init__(f"{path}: output appeared while this run was writing it (another run?); "
                         f"not replaced, {where} (pass --force to replace)")


def _key(path: str | os.PathLike[str]) -> str:
    from servo_cli.common.storage import local_path

    text = os.fspath(path)
    local = local_path(text)
    if local is not None:
        return os.path.realpath(os.path.abspath(local))
    parts = urlsplit(text)
    return f"{parts.scheme.lower()}://{parts.netloc}{posixpath.normpath(parts.path or '/')}"


def declare(path: str | os.PathLike[str], *, force: bool) -> None:
    """The policy of ``path``'s final step in this process: exclusive unless ``force``."""
    if force:
        _EXCLUSIVE.discard(_key(path))
    else:
        _EXCLUSIVE.add(_key(path))


def declare_exclusive(paths: Iterable[str]) -> None:
    """In a worker: the outputs the client declared exclusive."""
    for p in paths:
        _EXCLUSIVE.add(_key(p))


def exclusive(path: str | os.PathLike[str]) -> bool:
    """Whether the final step of ``path`` must not replace an existing file or object."""
    return _key(path) in _EXCLUSIVE


def exclusive_among(paths: Iterable[str | None]) -> tuple[str, ...]:
    """Those of ``paths`` that are exclusive here (to carry to a worker)."""
    return tuple(p for p in paths if p is not None and exclusive(p))


def conflict_name(path: str, n: int = 0) -> str:
    """``STEM.conflict-PID[-N].EXT`` next to ``path`` (a path or a URL)."""
    root, ext = os.path.splitext(path)
    return f"{root}.conflict-{os.getpid()}{f'-{n}' if n else ''}{ext}"


_RENAME_NOREPLACE = 1
_AT_FDCWD = -100
_renameat2 = None


def _load_renameat2():
    global _renameat2
    if _renameat2 is None:
        _renameat2 = False
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            fn = libc.renameat2
            fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
            fn.restype = ctypes.c_int
            _renameat2 = fn
        except (OSError, AttributeError):  # not glibc >= 2.28 / not Linux
            pass
    return _renameat2


def _rename_noreplace(src: str, dst: str) -> None:
    """Moves ``src`` to ``dst``; ``FileExistsError`` if ``dst`` exists (atomically)."""
    fn = _load_renameat2()
    if fn:
        if fn(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), _RENAME_NOREPLACE) == 0:
            return
        err = ctypes.get_errno()
        if err == errno.EEXIST:
            raise FileExistsError(err, os.strerror(err), dst)
        if err not in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):  # a file system without the flag
            raise OSError(err, os.strerror(err), dst)
    os.link(src, dst)  # FileExistsError when dst exists
    os.unlink(src)


def finish_local(tmp: str, final: str, *, replace: bool | None = None) -> None:
    """Gives the finished temporary file ``tmp`` its name ``final``: ``os.replace`` when the
    output may be replaced (``replace``, default: not :func:`exclusive`), else an exclusive
    rename; if ``final`` appeared meanwhile, ``tmp`` is kept as :func:`conflict_name` and
    :class:`OutputAppearedError` raised."""
    if replace is None:
        replace = not exclusive(final)
    if replace:
        os.replace(tmp, final)
        return
    try:
        _rename_noreplace(tmp, final)
        return
    except FileExistsError:
        pass
    kept = None
    for n in range(100):
        candidate = conflict_name(final, n)
        try:
            _rename_noreplace(tmp, candidate)
            kept = candidate
            break
        except FileExistsError:
            continue
    raise OutputAppearedError(final, kept)
