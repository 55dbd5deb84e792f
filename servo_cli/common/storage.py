"""Paths that may be URLs: local files, or any filesystem fsspec knows (``s3://``, ``gs://``,
``az://``, ``http(s)://``, ``file://``, ``memory://``), for every file a command reads or writes.

- A plain path (no ``scheme://``) and a ``file://`` URL are local files: they are opened with
  the built-in ``open`` (:func:`local_path`), fsspec is not involved.
- Anything else goes through fsspec (``pip install "servo-uio[cloud]"`` brings ``s3fs``; Google
  Cloud Storage needs ``gcsfs``, Azure ``adlfs``, HTTP ``aiohttp``). Credentials and endpoints
  come from each filesystem's usual environment and configuration (``AWS_*`` variables and
  ``~/.aws``, ``FSSPEC_S3_ENDPOINT_URL`` or fsspec's config files, ...), never from a command
  line or a log.
- Reading (:func:`open_input`): an MCAP log is read as its footer and summary at the end, then
  whole chunks at the offsets the summary gives, with a background thread fetching the next
  chunk (``LogReader(prefetch=True)``). Each read becomes one HTTP range request; fsspec's
  ``readahead`` cache (:data:`READ_CACHE`, :data:`READ_BLOCK`) serves the small reads
  (magic, header, footer, a forward scan of a log without a summary) from one request each
  block instead of one per record (docs/scale.md has the measurements).
- Writing (:func:`open_output`, :class:`Staging`): a local output is written to a temporary
  file next to it and renamed when complete (as :func:`servo_cli.common.outputs.atomic_file`);
  a remote one is written to a local temporary file and uploaded when complete, so an object
  appears whole or not at all (object stores make an upload visible only once it has ended),
  and a failure leaves nothing in the store. Without ``--force`` the upload is conditional
  (S3: ``If-None-Match: *``; :mod:`servo_cli.common.publish`), and an interrupt aborts a
  multipart upload.
- :func:`expand` expands glob patterns on any filesystem (``'s3://bucket/runs/2026-*/*.mcap'``).
"""
from __future__ import annotations

import contextlib
import errno
import functools
import os
import posixpath
import re
from collections.abc import Iterator
from typing import IO, Sequence
from urllib.parse import unquote, urlsplit

from servo_cli.common.errors import OutputExistsError, ServoCliError
from servo_cli.common.publish import OutputAppearedError, conflict_name, exclusive, finish_local
from servo_cli.common.tempfiles import create_temp

__all__ = ["READ_BLOCK", "READ_CACHE", "Staging", "check_remote_output", "exists", "expand", "is_local",
           "check_not_input", "input_conflict", "input_key", "inside", "local_path", "open_input", "open_output", "parent", "protocol", "safe_name", "same_file",
           "stem"]

#: fsspec's cache for remote logs (``cache_type``), and its block (read-ahead) size in bytes.
READ_CACHE = "readahead"
READ_BLOCK = 4 << 20
#: Environment variable: the part size of S3 multipart uploads in MiB (at least 5; default
#: s3fs's, 50 MiB: a file of twice the part size or more is uploaded in parts).
UPLOAD_PART_ENV = "SERVO_UIO_UPLOAD_PART_MIB"
#: Read-only protocols (no output there).
READ_ONLY = ("http", "https")
CLOUD_HINT = 'pip install "servo-uio[cloud]" (s3fs; gcsfs for gs://, adlfs for az://)'

_SCHEME = re.compile(r"^([A-Za-z][A-Za-z0-9+.\-]+)://")  # two letters at least: "C:\" is a path
_GLOB = re.compile(r"[*?\[]")


def protocol(path: str | os.PathLike[str]) -> str | None:
    """The URL scheme of ``path`` (lower case), or None for a plain path."""
    m = _SCHEME.match(os.fspath(path))
    return m.group(1).lower() if m else None


def local_path(path: str | os.PathLike[str]) -> str | None:
    """The local file system path of ``path`` (a plain path, or a ``file://`` URL), else None."""
    text = os.fspath(path)
    proto = protocol(text)
    if proto is None:
        return text
    if proto in ("file", "local"):
        return unquote(urlsplit(text).path) or "/"
    return None


def is_local(path: str | os.PathLike[str]) -> bool:
    """True for a plain path or a ``file://`` URL (opened without fsspec)."""
    return local_path(path) is not None


def _fs(path: str):
    """(fsspec filesystem, path inside it) for a URL; a clear error when its package is missing."""
    try:
        import fsspec
    except ImportError:  # pragma: no cover - fsspec is a dependency
        raise ServoCliError(f"{path}: URLs need fsspec: {CLOUD_HINT}") from None
    try:
        return fsspec.core.url_to_fs(path)
    except ImportError as exc:
        raise ServoCliError(f"{path}: {protocol(path)}:// needs a package that is not installed ({exc}): "
                            f"{CLOUD_HINT}") from None
    except ValueError as exc:  # unknown protocol
        raise ServoCliError(f"{path}: {exc}") from None


def _named(exc: OSError, path: str) -> OSError:
    """A store's ``FileNotFoundError``/``PermissionError`` (whose text is often only the key or
    'Forbidden') as ``OSError(errno, reason, path)``: printed as ``PATH: reason (detail)``."""
    detail = " ".join(str(exc).split())
    if not isinstance(exc, (FileNotFoundError, PermissionError)):
        # any other store error (bad credentials: "The AWS Access Key Id you provided does not
        # exist in our records", an expired token, ...): the text, naming the URL (issue 21)
        code = exc.errno if isinstance(exc.errno, int) else errno.EIO
        reason = " ".join((exc.strerror or "").split()) or detail or type(exc).__name__
        if exc.strerror and detail and exc.strerror not in detail:
            reason = f"{reason} ({detail})"
        return OSError(code, reason, path)
    code, reason = (errno.ENOENT, "No such file or directory") if isinstance(exc, FileNotFoundError) else \
        (errno.EACCES, "Permission denied")
    if detail and detail not in (path, _fs_path(path)):
        reason = f"{reason} ({detail})"
    return type(exc)(code, reason, path)


def _fs_path(url: str) -> str:
    parts = urlsplit(url)
    return f"{parts.netloc}{parts.path}"


def open_input(path: str | os.PathLike[str], *, cache_type: str | None = None,
               block_size: int | None = None) -> IO[bytes]:
    """A binary file object on ``path`` for seek/read (local: the built-in ``open``); remote,
    fsspec's file with ``cache_type`` and ``block_size`` (default :data:`READ_CACHE`,
    :data:`READ_BLOCK`)."""
    text = os.fspath(path)
    local = local_path(text)
    if local is not None:
        return open(local, "rb")
    fs, inner = _fs(text)
    try:
        return fs.open(inner, "rb", cache_type=cache_type or READ_CACHE, block_size=block_size or READ_BLOCK)
    except OSError as exc:  # a store's error, bad credentials included: named
        raise _named(exc, text) from None


def exists(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` exists (a file or, locally, a folder)."""
    text = os.fspath(path)
    local = local_path(text)
    if local is not None:
        return os.path.exists(local)
    fs, inner = _fs(text)
    fs.invalidate_cache(inner)  # another process may have written it since we listed
    return fs.exists(inner)


#: Schemes that name the same store: ``s3a://`` and ``s3n://`` (Hadoop's names) are ``s3://``,
#: ``gcs://`` is ``gs://``, ``abfs://`` is ``az://`` (fsspec maps each to one filesystem).
SCHEME_ALIASES = {"s3a": "s3", "s3n": "s3", "gcs": "gs", "abfs": "az", "adl": "az", "local": "file"}


def _url_parts(url: str) -> tuple[str, str, str, str]:
    """(scheme, bucket or host, path, query) of a URL. For a store (``s3://``, ``gs://``, ...)
    the path is everything after the bucket, as fsspec reads it: ``#`` and ``?`` are characters
    of an object key, not a fragment or a query, except s3fs's ``?versionId=V`` (the query);
    ``http(s)://`` has queries (and fragments, dropped)."""
    proto = protocol(url) or ""
    if proto in READ_ONLY:
        parts = urlsplit(url)
        return proto, parts.netloc, parts.path, parts.query
    rest = url[len(proto) + 3:]
    bucket, _, key = rest.partition("/")
    version = ""
    if SCHEME_ALIASES.get(proto, proto) == "s3":  # s3fs: a version of the object, not a key
        key, _, version = key.partition("?versionId=")
        version = version and f"versionId={version}"
    return proto, bucket, "/" + key, version


def _url_name(url: str) -> tuple[str, str]:
    """(file name, folder name) of a URL's object."""
    path = _url_parts(url)[2]
    return posixpath.basename(path), posixpath.basename(posixpath.dirname(path))


_UNSAFE_NAME = re.compile(r"[\x00-\x1f\x7f/\\]")


def safe_name(name: str) -> str:
    """``name`` as one path component: each path separator (``/``, ``\\``) and control character
    replaced by ``_``, and a name that is empty or only dots (``.``, ``..``) replaced by as many
    ``_`` (at least one). What ``{stem}`` and ``{parent}`` are filled with (docs/scale.md)."""
    name = _UNSAFE_NAME.sub("_", name)
    if name.strip(".") == "":
        name = "_" * max(1, len(name))
    return name


def stem(path: str | os.PathLike[str]) -> str:
    """The file name without its extension: ``s3://b/runs/a.mcap`` -> ``a``; a store's key is
    read as fsspec reads it (``s3://b/runs/a#1.mcap`` -> ``a#1``), and the result is a safe
    path component (:func:`safe_name`)."""
    text = os.fspath(path)
    name = _url_name(text)[0] if protocol(text) else os.path.basename(text.rstrip("/" + os.sep) or text)
    return safe_name(os.path.splitext(name)[0])


def parent(path: str | os.PathLike[str]) -> str:
    """The name of the folder holding the file: ``s3://b/runs/2026-01-02/a.mcap`` ->
    ``2026-01-02``; a safe path component (:func:`safe_name`: a key ``runs/../a.mcap`` gives
    ``__``, not ``..``)."""
    text = os.fspath(path)
    if protocol(text):
        return safe_name(_url_name(text)[1])
    return safe_name(os.path.basename(os.path.dirname(os.path.abspath(text))))


def input_key(path: str | os.PathLike[str]) -> str:
    """What a path or URL names, so that two names of one file compare equal: a local path (or a
    ``file://`` URL) resolved through its links (``os.path.realpath``); a URL with its scheme's
    alias (``s3a://`` -> ``s3://``, :data:`SCHEME_ALIASES`), and its key normalised (``a//b``,
    ``a/./b``, ``a/x/../b`` and a trailing ``/``)."""
    text = os.fspath(path)
    local = local_path(text)
    if local is not None:
        return os.path.realpath(local)
    return _normal_url(text)


def same_file(a: str, b: str) -> bool:
    """Whether two paths or URLs name the same file (:func:`input_key`)."""
    return input_key(a) == input_key(b)


def inside(path: str, folder: str) -> bool:
    """Whether ``path`` is ``folder`` or lies inside it (both by :func:`input_key`)."""
    p, f = input_key(path), input_key(folder)
    if p == f:
        return True
    return p.startswith(f.rstrip("/" + os.sep) + ("/" if "://" in f else os.sep))


def _normal_url(url: str) -> str:
    proto, netloc, path, query = _url_parts(url)
    proto = SCHEME_ALIASES.get(proto, proto)
    # an object's version is the object (a write replaces its latest version)
    query = f"?{query}" if query and proto != "s3" else ""
    return f"{proto}://{netloc}{posixpath.normpath(path or '/').replace('//', '/')}{query}"


def expand(patterns: Sequence[str]) -> list[str]:
    """Paths, URLs and glob patterns to a list of files, in order, without repeats.

    A pattern (``*``, ``?``, ``[``) is expanded on its filesystem (sorted; files only, and local
    rosbag2 directories; a local path that exists as it is is kept; an ``http(s)://`` URL is never a pattern); one that
    matches nothing is an error. A plain path or URL is kept as it is (a missing file is
    reported when it is read).
    """
    out: list[str] = []
    seen: set[str] = set()
    for arg in patterns:
        arg = os.fspath(arg)
        # http(s) has no listing (and "?" starts a query there): its URLs are kept as they are
        matches = _glob(arg) if _GLOB.search(arg) and protocol(arg) not in READ_ONLY else [arg]
        for path in matches:
            key = input_key(path)
            if key not in seen:
                seen.add(key)
                out.append(path)
    return out


def _is_bag(path: str) -> bool:
    """A local rosbag2 directory (its ``metadata.yaml``): one log, matched by globs like a file."""
    return os.path.isfile(os.path.join(path, "metadata.yaml"))


def _glob(pattern: str) -> list[str]:
    local = local_path(pattern)
    if local is not None:
        if os.path.exists(local):
            return [pattern]
        import glob  # (the imports of this module stay few: a log reader's start-up)

        matches = sorted(p for p in glob.glob(local) if os.path.isfile(p) or _is_bag(p))
        if protocol(pattern):  # file://: keep the URL form
            matches = [f"file://{p}" for p in matches]
    else:
        fs, inner = _fs(pattern)
        try:
            found = fs.glob(inner, detail=True)
        except OSError as exc:  # a listing refused (bad credentials, no permission): named
            raise _named(exc, pattern) from None
        matches = sorted(fs.unstrip_protocol(p) for p, info in found.items() if info.get("type") == "file")
    if not matches:
        raise ServoCliError(f"{pattern}: no log matches the pattern")
    return matches


@functools.lru_cache(maxsize=4)
def _input_keys(inputs: tuple[str, ...]) -> tuple[dict[str, str], tuple[tuple[str, str], ...]]:
    """The inputs by :func:`input_key` (files), and the local directories (bags) as
    ``(name, key)``: resolved once per set of inputs, so checking N outputs against N logs
    costs N look-ups, not N**2 ``realpath`` calls."""
    files: dict[str, str] = {}
    dirs = []
    for src in inputs:
        local = local_path(src)
        key = input_key(src)
        if local is not None and os.path.isdir(local):
            dirs.append((src, key))
        else:
            files.setdefault(key, src)
    return files, tuple(dirs)


def input_conflict(output: str, inputs: Sequence[str]) -> str | None:
    """Why ``output`` would overwrite an input (one line naming both), or None. Every file a log
    is read from counts: the file, or for a local directory (a rosbag2 bag: its
    ``metadata.yaml`` and split files) everything inside it; names are compared by
    :func:`input_key` (links resolved, ``s3a://`` = ``s3://``, ``file://`` = its path)."""
    files, dirs = _input_keys(tuple(os.fspath(src) for src in inputs))
    key = input_key(output)
    for src, folder in dirs:
        if key == folder or key.startswith(folder.rstrip(os.sep) + os.sep):
            return f"{output}: refusing to write inside the input bag {src} (its files are the log's)"
    src = files.get(key)
    if src is not None:
        named = "" if src == output else f" {src}"
        return f"{output}: refusing to overwrite the input file{named}"
    return None


def check_not_input(output: str, inputs: Sequence[str]) -> None:
    """Raises :class:`ServoCliError` when ``output`` is an input (:func:`input_conflict`),
    whatever ``--force`` says."""
    problem = input_conflict(output, inputs)
    if problem is not None:
        raise ServoCliError(problem)


def check_remote_output(path: str, *, force: bool, inputs: Sequence[str] = ()) -> None:
    """The output policy of :func:`servo_cli.common.outputs.check_output` for a URL: never an
    input, a writable filesystem, an existing object only with ``force``."""
    check_not_input(path, inputs)
    if protocol(path) in READ_ONLY:
        raise ServoCliError(f"{path}: {protocol(path)}:// is read-only: write the output elsewhere")
    if path.endswith("/"):
        raise ServoCliError(f"{path}: is a directory")
    if not force and exists(path):
        raise OutputExistsError(path)


@contextlib.contextmanager
def local_input(path: str | os.PathLike[str]) -> Iterator[str]:
    """A local path for an input that a reader needs on disk (a ``.mat`` or CSV recording):
    the path itself, or for a URL a temporary copy (same file name) removed afterwards; a
    :class:`ServoCliError` raised inside names the URL, not the copy."""
    text = os.fspath(path)
    local = local_path(text)
    if local is not None:
        yield local
        return
    import shutil
    import tempfile

    folder = tempfile.mkdtemp(prefix="servo-uio-download-")
    copy = os.path.join(folder, posixpath.basename(urlsplit(text).path) or "input")
    try:
        fs, inner = _fs(text)
        try:
            fs.get_file(inner, copy)
        except OSError as exc:  # a store's error, bad credentials included: named
            raise _named(exc, text) from None
        try:
            yield copy
        except ServoCliError as exc:
            raise type(exc)(str(exc).replace(copy, text)) from None
    finally:
        shutil.rmtree(folder, ignore_errors=True)


class Staging:
    """Where a writer that needs a local path writes an output to ``target``.

    ``local`` is ``target`` itself for a local target (the writer makes it atomic, as every
    writer here does), else a file in a fresh local temporary folder. :meth:`commit` uploads
    it (remote) and :meth:`discard` removes it; either cleans up the temporary folder.
    """

    def __init__(self, target: str) -> None:
        self.target = os.fspath(target)
        local = local_path(self.target)
        self.remote = local is None
        if self.remote:
            import shutil  # noqa: F401 (loaded now for _cleanup, which may run while unwinding)
            import tempfile

            self._dir: str | None = tempfile.mkdtemp(prefix="servo-uio-upload-")
            self.local = os.path.join(self._dir, stem(self.target) + os.path.splitext(urlsplit(self.target).path)[1])
        else:
            self._dir = None
            self.local = local

    def commit(self) -> None:
        """Uploads the finished local file (remote targets); the temporary folder goes."""
        if not self.remote:
            return
        try:
            fs, inner = _fs(self.target)
            if not exclusive(self.target):
                _upload(fs, self.local, inner, create=False)
                return
            try:
                _upload(fs, self.local, inner, create=True)
            except FileExistsError:  # the object appeared meanwhile: keep this result next to it
                kept = None
                for n in range(100):
                    candidate = conflict_name(self.target, n)
                    try:
                        _upload(fs, self.local, _fs(candidate)[1], create=True)
                        kept = candidate
                        break
                    except FileExistsError:
                        continue
                raise OutputAppearedError(self.target, kept) from None
        except OSError as exc:  # a store's error, bad credentials included: named
            raise _named(exc, self.target) from None
        finally:
            self._cleanup()

    def discard(self) -> None:
        """Forgets the output: nothing is uploaded, the temporary folder goes."""
        if self.remote:
            self._cleanup()

    def _cleanup(self) -> None:
        if self._dir is not None:
            import shutil

            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None


def _is_s3(fs) -> bool:
    return "s3" in (fs.protocol if isinstance(fs.protocol, (tuple, list)) else (fs.protocol,))


def _upload(fs, local: str, inner: str, *, create: bool) -> None:
    """Uploads ``local`` to ``inner``; ``create``: only if no object is there (S3: the
    conditional ``IfNoneMatch: *`` of s3fs's ``mode="create"``; another store: a check just
    before the upload, docs/scale.md) else ``FileExistsError``. An interrupt (Ctrl-C, SIGTERM)
    during a multipart upload aborts the upload (no incomplete upload is left in the bucket)."""
    s3 = _is_s3(fs)
    if create and not s3:
        fs.invalidate_cache(inner)
        if fs.exists(inner):
            raise FileExistsError(errno.EEXIST, "File exists", inner)
    if not s3:
        try:
            fs.put_file(local, inner)
        finally:
            fs.invalidate_cache(inner)
        return
    import asyncio
    import time

    before = _upload_ids(fs, inner)  # others' incomplete uploads of this key are not ours to abort
    # on s3fs's own loop, so that an interrupt can cancel the upload (fsspec's sync wrapper
    # would leave it running in its I/O thread) before its multipart upload is aborted
    part = os.environ.get(UPLOAD_PART_ENV, "").strip()
    extra = {"chunksize": max(5, int(part)) << 20} if part.isdigit() else {}
    fut = asyncio.run_coroutine_threadsafe(
        fs._put_file(local, inner, mode="create" if create else "overwrite", **extra), fs.loop)
    try:
        fut.result()
    except BaseException as exc:
        if not isinstance(exc, Exception):  # interrupted: s3fs aborts only on errors
            fut.cancel()
            time.sleep(0.2)
            abort_uploads(fs, inner, keep=before)
        raise
    finally:
        fs.invalidate_cache(inner)


def _upload_ids(fs, inner: str) -> set[str] | None:
    """The ids of the incomplete multipart uploads of key ``inner`` (None: unknown)."""
    bucket, _, key = inner.partition("/")
    try:
        listing = fs.call_s3("list_multipart_uploads", Bucket=bucket, Prefix=key)
    except Exception:  # noqa: BLE001 - e.g. no s3:ListBucketMultipartUploads permission
        return None
    return {up["UploadId"] for up in listing.get("Uploads", []) if up.get("Key") == key}


def abort_uploads(fs, inner: str, *, keep: set[str] | None) -> int:
    """Aborts the incomplete S3 multipart uploads of key ``inner`` except those in ``keep``
    (there before this run's upload began; ``None``: unknown, then none is aborted: they may
    be another writer's); returns how many."""
    if keep is None:
        return 0
    bucket, _, key = inner.partition("/")
    aborted = 0
    for upload_id in (_upload_ids(fs, inner) or set()) - keep:
        try:
            fs.call_s3("abort_multipart_upload", Bucket=bucket, Key=key, UploadId=upload_id)
            aborted += 1
        except Exception:  # noqa: BLE001 - best effort while exiting
            pass
    return aborted


@contextlib.contextmanager
def open_output(path: str | os.PathLike[str], mode: str = "wb") -> Iterator[IO]:
    """A file object for the output ``path``, complete at ``path`` when the ``with`` block ends
    normally, absent (or the previous one untouched) if it raises: local, a temporary file
    renamed into place after ``fsync``; remote, a local temporary file uploaded at the end."""
    staging = Staging(os.fspath(path))
    fd, tmp = create_temp(staging.local)
    fh = os.fdopen(fd, mode)
    try:
        yield fh
        fh.flush()
        os.fsync(fh.fileno())
        fh.close()
        finish_local(tmp, staging.local)
    except BaseException:
        fh.close()
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        staging.discard()
        raise
    staging.commit()
