"""Exceptions raised by the MCAP log reader and writer."""

from __future__ import annotations

import os

__all__ = ["FieldError", "LogFormatError", "UnsupportedChannelError", "one_line"]


def one_line(text: str) -> str:
    """``text`` with every line break and other unprintable character escaped (``\\n``,
    ``\\x00``, ...), so that a message quoting bytes from a file stays one line."""
    if text.isprintable():
        return text
    return "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in text)


class LogFormatError(ValueError):
    """A file is not a well-formed MCAP log (bad magic, truncation, CRC or length mismatch...).

    Parameters
    ----------
    path : str or os.PathLike
        The file that was being read.
    problem : str
        What is wrong with it, in words.
    """

    def __init__(self, path: str | os.PathLike[str], problem: str) -> None:
        self.path = os.fspath(path)
        self.problem = problem
        super().__init__(one_line(f"{self.path}: {problem}"))

    def __reduce__(self):  # keep pickling (multiprocessing) working with two arguments
        return (type(self), (self.path, self.problem))


class UnsupportedChannelError(ValueError):
    """A channel's messages cannot be decoded by the bulk (fixed-layout CDR) decoder.

    Parameters
    ----------
    topic : str
        The channel's topic.
    reason : str
        Why the channel is not supported (schema not fixed-layout, encoding not ``cdr``, ...).
    path : str or os.PathLike, optional
        The file, when known (the reader adds it): the message then starts with it.
    """

    def __init__(self, topic: str, reason: str, path: str | os.PathLike[str] | None = None) -> None:
        self.topic = topic
        self.reason = reason
        self.path = None if path is None else os.fspath(path)
        where = "" if self.path is None else f"{self.path}: "
        super().__init__(one_line(f"{where}channel {topic!r}: {reason}"))

    def __reduce__(self):
        return (type(self), (self.topic, self.reason, self.path))


class FieldError(ValueError):
    """A decoder cannot take a wanted field from a message (no such field, not a number): the
    message's schema, not the file's bytes, is at fault. Its text names the field; the reader
    puts the file and the topic in front (no offsets: the same holds for every message)."""
