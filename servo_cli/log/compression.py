"""Chunk compression: ``zstd`` (zstandard), ``lz4`` (LZ4 frame, optional package) or ``""``."""

from __future__ import annotations

import threading
from collections.abc import Callable

# zstandard is imported where a chunk is (de)compressed, not here: reading a log's summary
# (servo-cli info) needs none of it (tests/test_cli_startup.py)

__all__ = ["COMPRESSIONS", "DecompressionLimitError", "make_compressor", "make_decompressor"]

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
        import zstandard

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


class DecompressionLimitError(ValueError):
    """A chunk refused before (or while) it is decompressed: its claimed or declared size is
    above a limit (the reader adds the file name and the chunk's offset)."""


def _zstd_declared(data: bytes | memoryview) -> int:
    """The content size the first zstd frame header declares, or -1 when it does not say."""
    import zstandard

    try:
        return zstandard.frame_content_size(data)
    except zstandard.ZstdError:  # corrupt, not a limit: reported as a failed decompression
        raise ValueError("not a zstd frame (bad frame header)") from None


def make_decompressor(compression: str) -> Callable[[bytes | memoryview, int], bytes]:
    """``decompress(data, uncompressed_size) -> bytes`` for a compression name (thread-safe).

    Never produces, nor allocates for, more than ``uncompressed_size`` bytes (the Chunk
    record's claim, which the reader has checked against its limits, :mod:`servo_cli.log.limits`):
    a frame header declaring more is refused before anything is allocated (python-zstandard and
    lz4 would otherwise allocate what the header declares), and a frame that does not declare its
    size is decompressed with the claim as a hard cap on its output.

    Raises
    ------
    ValueError
        For an unknown compression name (the reader reports it as a format error).
    DecompressionLimitError
        For a frame declaring more than the claim, or decompressing past it.
    """
    if compression == "zstd":
        import zstandard

        local = threading.local()

        def decompress(data: bytes | memoryview, size: int) -> bytes:
            if not size and not len(data):
                return b""
            declared = _zstd_declared(data)
            if declared > size:
                raise DecompressionLimitError(
                    f"its zstd frame declares {declared} bytes, more than the chunk's "
                    f"uncompressed_size {size}"
                )
            dctx = getattr(local, "dctx", None)
            if dctx is None:
                dctx = local.dctx = zstandard.ZstdDecompressor()
            # a declared size (<= size, checked) is what zstandard allocates; an undeclared one
            # allocates max_output_size and fails if the frame does not fit
            try:
                return dctx.decompress(data, max_output_size=size)
            except zstandard.ZstdError as err:
                if declared < 0 and "did not decompress full frame" in str(err):
                    # past the cap, or cut short: a streaming read of at most size + 1 bytes says
                    if len(dctx.stream_reader(data).read(size + 1)) > size:
                        raise DecompressionLimitError(
                            f"its zstd frame decompresses past the chunk's uncompressed_size {size}"
                        ) from None
                raise

        return decompress
    if compression == "lz4":
        frame = _lz4_frame()

        def decompress_lz4(data: bytes | memoryview, size: int) -> bytes:
            if not size and not len(data):
                return b""
            try:
                declared = frame.get_frame_info(data)["content_size"]  # 0: not stored
            except RuntimeError:  # corrupt: reported as a failed decompression
                raise ValueError("not an lz4 frame (bad frame header)") from None
            if declared > size:
                raise DecompressionLimitError(
                    f"its lz4 frame declares {declared} bytes, more than the chunk's "
                    f"uncompressed_size {size}"
                )
            dctx = frame.LZ4FrameDecompressor()
            out = dctx.decompress(data, max_length=size + 1)  # one byte more: detects "past"
            if len(out) > size:
                raise DecompressionLimitError(
                    f"its lz4 frame decompresses past the chunk's uncompressed_size {size}"
                )
            if not dctx.eof:  # corrupt, not a limit: reported as a failed decompression
                raise ValueError(f"the frame is cut (ends after {len(out)} of {size} bytes)")
            return out

        return decompress_lz4
    if compression == "":
        return lambda data, size: data
    raise ValueError(f"unknown chunk compression {compression!r}")
