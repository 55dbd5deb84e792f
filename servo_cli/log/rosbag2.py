"""rosbag2 directories: the ``.mcap`` files of a bag, in order, read as one log.

``ros2 bag record`` writes a directory: ``metadata.yaml`` (``rosbag2_bagfile_information``) and
one or more ``.mcap`` files (split by ``--max-bag-size`` / ``--max-bag-duration``), listed in
``relative_file_paths`` in recording order. :func:`log_files` returns those files; the reader
opens each and reads them as one log (a topic's messages continue across the splits).

A directory without ``metadata.yaml`` (a recorder that died before writing it) is read from
its ``.mcap`` files in natural name order (``bag_2`` before ``bag_10``).

``metadata.yaml`` is untrusted input (a bag may come from anywhere), read as tar archives are by
PEP 706's ``data`` filter: at most :data:`MAX_METADATA_BYTES`, with a YAML loader that refuses
aliases and anchors (a "billion laughs" document expands nothing) and nests at most
:data:`MAX_YAML_DEPTH` levels; ``relative_file_paths`` must name files inside the bag (no
absolute path, no ``..``, no link that resolves outside it). Each refusal is one
:class:`LogFormatError` line naming the bag.
"""

from __future__ import annotations

import os
import re

from servo_cli.log.errors import LogFormatError

__all__ = ["MAX_METADATA_BYTES", "MAX_YAML_DEPTH", "METADATA_FILE", "input_files", "log_files"]

#: The bag's description, next to its storage files.
METADATA_FILE = "metadata.yaml"
#: The largest ``metadata.yaml`` read (a recorder's is a few KB, one entry per topic and file).
MAX_METADATA_BYTES = 1 << 20
#: The deepest nesting of ``metadata.yaml`` (a recorder's is 5 levels).
MAX_YAML_DEPTH = 64


def _natural_key(name: str) -> list:
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", name)]


def log_files(path: str | os.PathLike[str]) -> list[str]:
    """The MCAP files of a log: ``[path]`` for a file, the bag's files for a rosbag2 directory.

    Raises
    ------
    LogFormatError
        For a directory that is not a readable rosbag2 MCAP bag (naming the directory and why).
    """
    path = os.fspath(path)
    if not os.path.isdir(path):
        return [path]
    meta = os.path.join(path, METADATA_FILE)
    root = os.path.realpath(path)
    if os.path.exists(meta):
        _check_inside(path, root, METADATA_FILE, where=f"{METADATA_FILE} is")
        return _from_metadata(path, meta)
    names = sorted((n for n in os.listdir(path) if n.endswith(".mcap")), key=_natural_key)
    if not names:
        raise LogFormatError(
            path, f"a directory without {METADATA_FILE} or .mcap files: not a rosbag2 bag"
        )
    for name in names:
        _check_inside(path, root, name, where=f"the bag holds {name!r},")
    return [os.path.join(path, n) for n in names]


def input_files(path: str | os.PathLike[str]) -> list[str]:
    """Every file a log is read from: ``[path]`` for a file; a bag's ``metadata.yaml`` (when it
    has one) and its storage files."""
    path = os.fspath(path)
    files = log_files(path)
    if os.path.isdir(path) and os.path.exists(os.path.join(path, METADATA_FILE)):
        files = [os.path.join(path, METADATA_FILE), *files]
    return files


def _from_metadata(path: str, meta: str) -> list[str]:
    info = _bag_information(path, meta)
    storage = info.get("storage_identifier", "mcap")
    if storage != "mcap":
        raise LogFormatError(
            path, f"rosbag2 storage {storage!r} is not supported (only 'mcap'); "
            "convert the bag, e.g. ros2 bag convert"
        )
    mode = str(info.get("compression_mode") or "NONE").upper()
    if mode not in ("NONE", ""):
        what = "compressed whole" if mode == "FILE" else "compressed message by message"
        raise LogFormatError(
            path, f"the bag's files are {what} ({info.get('compression_format', '?')}, "
            f"compression_mode {mode}): decompress them first (ros2 bag decompress, or zstd -d "
            "and edit metadata.yaml)"
        )
    files = info.get("relative_file_paths")
    if not isinstance(files, list) or not files or not all(isinstance(f, str) for f in files):
        raise LogFormatError(path, f"{METADATA_FILE}: relative_file_paths is not a list of files")
    root = os.path.realpath(path)
    out = []
    for rel in files:
        _check_inside(path, root, rel)
        full = os.path.join(path, rel)
        if not os.path.isfile(full):
            raise LogFormatError(path, f"{METADATA_FILE} lists {rel!r}, which is not in the bag")
        out.append(full)
    return out


def _check_inside(path: str, root: str, rel: str, where: str | None = None) -> None:
    """``rel`` names a file inside the bag: relative, no ``..``, no link resolving outside."""
    why = None
    parts = rel.replace("\\", "/").split("/")
    if os.path.isabs(rel) or rel.startswith(("/", "\\")) or re.match(r"^[A-Za-z]:", rel):
        why = "an absolute path"
    elif ".." in parts:
        why = "a path with '..'"
    elif "\x00" in rel:
        why = "a path with a NUL character"
    else:
        real = os.path.realpath(os.path.join(path, rel))
        if os.path.commonpath([root, real]) != root:
            why = f"a link that resolves outside the bag ({real})"
        elif real == root:
            why = "the bag's directory itself, not a file in it"
    if why is not None:
        where = where or f"{METADATA_FILE} lists {rel!r},"
        raise LogFormatError(path, f"{where} {why}: a bag's files must be inside its directory")


def _safe_loader():
    """A ``yaml.SafeLoader`` without aliases and anchors, and with a nesting limit."""
    import yaml

    class NoAliasLoader(yaml.SafeLoader):
        depth = 0

        def compose_node(self, parent, index):
            event = self.peek_event()
            line = event.start_mark.line + 1
            if isinstance(event, yaml.AliasEvent):
                raise yaml.YAMLError(f"line {line}: alias *{event.anchor}: aliases and anchors are not allowed "
                                     "(a bag's metadata has none)")
            if getattr(event, "anchor", None) is not None:
                raise yaml.YAMLError(f"line {line}: anchor &{event.anchor}: aliases and anchors are not allowed "
                                     "(a bag's metadata has none)")
            self.depth += 1
            if self.depth > MAX_YAML_DEPTH:
                raise yaml.YAMLError(f"line {line}: nested more than {MAX_YAML_DEPTH} levels deep")
            try:
                return super().compose_node(parent, index)
            finally:
                self.depth -= 1

    return yaml, NoAliasLoader


def _bag_information(path: str, meta: str) -> dict:
    yaml, loader = _safe_loader()
    with open(meta, "rb") as fh:
        data = fh.read(MAX_METADATA_BYTES + 1)
    if len(data) > MAX_METADATA_BYTES:
        raise LogFormatError(path, f"{METADATA_FILE} is larger than {MAX_METADATA_BYTES} bytes: not a bag's "
                                   "description")
    try:
        doc = yaml.load(data.decode("utf-8"), Loader=loader)  # noqa: S506 - the loader is safe
    except (yaml.YAMLError, UnicodeDecodeError, RecursionError) as err:
        problem = " ".join(str(err).split())
        raise LogFormatError(path, f"{METADATA_FILE} is not readable YAML: {problem}") from None
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise LogFormatError(path, f"{METADATA_FILE} has no rosbag2_bagfile_information")
    return info
