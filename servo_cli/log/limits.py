"""Limits on what one chunk may decompress to (issue 21: no file can exhaust memory).

A Chunk record claims its ``uncompressed_size``; the reader refuses, before reading the chunk's
records or allocating anything for them, a claim above :attr:`DecompressionLimits.max_chunk_bytes`
and a claim more than :attr:`DecompressionLimits.max_ratio` times the compressed size (chunks of
at most :data:`RATIO_FREE_BYTES` are exempt from the ratio: their memory is negligible). The
decompressors (:mod:`servo_cli.log.compression`) then never produce more than the claim.

Both are set by environment variables, read when a file is opened (docs/log-format.md):
``SERVO_UIO_MAX_CHUNK_BYTES`` (default 64 MiB) and ``SERVO_UIO_MAX_CHUNK_RATIO`` (default 1000),
or per reader with ``LogReader(..., limits=DecompressionLimits(...))``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

from servo_cli.common.errors import ServoCliError

__all__ = [
    "DEFAULT_MAX_CHUNK_BYTES",
    "DEFAULT_MAX_RATIO",
    "MAX_CHUNK_BYTES_ENV",
    "MAX_RATIO_ENV",
    "RATIO_FREE_BYTES",
    "DecompressionLimits",
]

MAX_CHUNK_BYTES_ENV = "SERVO_UIO_MAX_CHUNK_BYTES"
MAX_RATIO_ENV = "SERVO_UIO_MAX_CHUNK_RATIO"
#: Largest uncompressed chunk read (this package writes chunks of about 2 MiB; the official
#: writers' defaults are 1 to 4 MiB). 64 MiB: walking a chunk without a MessageIndex costs up to
#: about 6 times its size when its records are tiny (468 MB peak for 64 MiB of 9-byte records),
#: so a chunk at the limit stays under 500 MB (docs/errors.md, "Decompression bombs").
DEFAULT_MAX_CHUNK_BYTES = 64 << 20
#: Largest uncompressed/compressed size of a chunk. This project's logs: 1.75 to 4.2 (zstd level
#: 1, a 1 min drive-10khz log); messages of constant zero payloads: 11 (zstd 1), 14 (zstd 19), 4
#: (lz4); a chunk of zeros: about 30000 with zstd, 255 with lz4 (docs/errors.md, "Decompression
#: bombs").
DEFAULT_MAX_RATIO = 1000.0
#: Chunks claiming at most this many bytes are not held to the ratio.
RATIO_FREE_BYTES = 1 << 20


def _env_number(name: str, default: float, kind: type) -> float:
    text = os.environ.get(name, "").strip()
    if not text:
        return default
    try:
        value = kind(text)
    except ValueError:
        value = 0
    if not value > 0 or value != value or value == float("inf"):
        raise ServoCliError(
            f"environment variable {name}={text!r}: must be a finite number > 0"
            + (" (an integer)" if kind is int else "")
        )
    return value


@dataclass(frozen=True)
class DecompressionLimits:
    """What one chunk may claim. ``max_chunk_bytes``: its ``uncompressed_size``; ``max_ratio``:
    ``uncompressed_size / compressed_size`` (for claims above :data:`RATIO_FREE_BYTES`)."""

    max_chunk_bytes: int = DEFAULT_MAX_CHUNK_BYTES
    max_ratio: float = DEFAULT_MAX_RATIO

    @classmethod
    def from_env(cls) -> DecompressionLimits:
        """The defaults, overridden by ``SERVO_UIO_MAX_CHUNK_BYTES`` and ``SERVO_UIO_MAX_CHUNK_RATIO``.

        Raises
        ------
        ServoCliError
            For a value that is not a positive number.
        """
        return cls(
            int(_env_number(MAX_CHUNK_BYTES_ENV, DEFAULT_MAX_CHUNK_BYTES, int)),
            float(_env_number(MAX_RATIO_ENV, DEFAULT_MAX_RATIO, float)),
        )

    def refusal(self, uncompressed_size: int, compressed_size: int, compression: str) -> str | None:
        """Why a chunk with these sizes is refused, or None."""
        if uncompressed_size > self.max_chunk_bytes:
            return (
                f"uncompressed_size {uncompressed_size} bytes is above the limit of "
                f"{self.max_chunk_bytes} ({MAX_CHUNK_BYTES_ENV})"
            )
        if (
            compression
            and uncompressed_size > RATIO_FREE_BYTES
            and uncompressed_size > self.max_ratio * max(compressed_size, 1)
        ):
            return (
                f"uncompressed_size {uncompressed_size} bytes from {compressed_size} compressed "
                f"(ratio {uncompressed_size / max(compressed_size, 1):.0f}) is above the limit of "
                f"{self.max_ratio:g} ({MAX_RATIO_ENV})"
            )
        return None
