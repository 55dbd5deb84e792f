"""Output-path policy shared by every command that writes a file."""
from __future__ import annotations

import os

from .errors import OutputExistsError, ServoCliError


def check_output(path: str, *, force: bool, inputs: tuple[str, ...] = ()) -> None:
    """Refuses to overwrite an input, or an existing file unless ``force``; checks the folder."""
    target = os.path.realpath(path)
    for src in inputs:
        if os.path.exists(src) and os.path.realpath(src) == target:
            raise ServoCliError(f"{path}: refusing to overwrite the input file")
    if os.path.isdir(path):
        raise ServoCliError(f"{path}: is a directory")
    if os.path.exists(path) and not force:
        raise OutputExistsError(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise ServoCliError(f"{path}: folder {folder} does not exist")
