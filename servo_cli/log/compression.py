"""Chunk compression: ``zstd`` (zstandard), ``lz4`` (LZ4 frame, optional package) or ``""``."""

from __future__ import annotations

import threading
from collections.abc import Callable

import zstandard

__all__ = ["COMPRESSIONS", "make_compressor", "make_decompressor"]

#: The chunk compressions this package can write and read.
COMPRESSIONS = ("zstd", "lz4", "")


def _lz4_frame():
    try:
        import lz4.frame
    except ImportError:  # pragma: no cover - lz4 is installed in the test environment
        raise ValueError(
            "lz4 chunk compression needs the 'lz4' package (pip install lz4)"
        ) from None
    return lz4.frame


def make_compressor(compression: str, level: int | None = None) -> Callable[[memoryview], bytes]:
    """A deterministic compressor for chunk records, safe to call from several threads.

    Parameters
    ----------
    compression : {"zstd", "lz4", ""}
        The MCAP compression name.
    level : int, optional
        Compression level (zstd default 1, lz4 default 0).
    """
    if compression == "zstd":
        lvl = 1 if level is None else level
        local = threading.local()  # a ZstdCompressor must not be used by two threads at once

        def compress(data: memoryview) -> bytes:
            cctx = getattr(local, "cctx", None)
            if cctx is None:
                cctx = local.cctx = zstandard.ZstdCompressor(
                    level=lvl, write_content_size=True, threads=0
                )
            return cctx.compress(data)

        return compress
    if compression == "lz4":
        frame = _lz4_frame()
        lvl = 0 if level is None else level
        return lambda data: frame.compress(
            data, compression_level=lvl, content_checksum=False, store_size=True
        )
    if compression == "":
        return bytes
    raise ValueError(f"unknown chunk compression {compression!r}; expected one of {COMPRESSIONS}")


def make_decompressor(compression: str) -> Callable[[bytes | memoryview, int], bytes]:
    """``decompress(data, uncompressed_size) -> bytes`` for a compression name (thread-safe).

    Raises
    ------
    ValueError
        For an unknown compression name (the reader reports it as a format error).
    """
    if compression == "zstd":
        local = threading.local()

        def decompress(data: bytes | memoryview, size: int) -> bytes:
            dctx = getattr(local, "dctx", None)
            if dctx is None:
                dctx = local.dctx = zstandard.ZstdDecompressor()
            return dctx.decompress(data, max_output_size=size)

        return decompress
    if compression == "lz4":
        frame = _lz4_frame()
        return lambda data, size: frame.decompress(data)
    if compression == "":
        return lambda data, size: data
    raise ValueError(f"unknown chunk compression {compression!r}")
