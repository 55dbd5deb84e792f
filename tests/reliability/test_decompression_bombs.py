"""Issue 21: decompression bombs. A small MCAP file whose one chunk decompresses to GiB must give
one ``error:`` line naming the file and the chunk, exit 1, and stay under 500 MB of peak RSS.

The bombs are built here, independently of the package's writer: the MCAP records by hand (the
spec's layout) and the compressed data with ``zstandard`` and ``lz4`` themselves. The files are a
few KB to a few MB; what they decompress to is never on disk nor in this process's memory.
"""
from __future__ import annotations

import json
import struct
import subprocess
import sys
import textwrap

import lz4.frame
import pytest
import zstandard

from servo_cli.log.compression import DecompressionLimitError, make_decompressor
from servo_cli.log.limits import DecompressionLimits
from servo_cli.common.errors import ServoCliError

MAGIC = b"\x89MCAP0\r\n"
GIB = 1 << 30
RSS_LIMIT_MB = 500


def _rec(op: int, content: bytes) -> bytes:
    return struct.pack("<BQ", op, len(content)) + content


def _s(text: str) -> bytes:
    raw = text.encode()
    return struct.pack("<I", len(raw)) + raw


SCHEMA = _rec(0x03, struct.pack("<H", 1) + _s("std_msgs/msg/Float64") + _s("ros2msg") + _s("float64 data")[0:0]
              + struct.pack("<I", 12) + b"float64 data")
CHANNEL = _rec(0x04, struct.pack("<HH", 1, 1) + _s("/x") + _s("cdr") + struct.pack("<I", 0))


def mcap_with_chunk(compression: str, data: bytes, claimed: int, *, truncated: bool = False) -> bytes:
    """Header, Schema, Channel, one Chunk (``data`` claiming ``claimed`` bytes, CRC 0: not stored,
    no MessageIndex), then DataEnd and a Footer without summary; or the file cut after the chunk
    (a recorder that died: the recovery scan)."""
    chunk = _rec(0x06, struct.pack("<QQQI", 0, 10**9, claimed, 0) + _s(compression)
                 + struct.pack("<Q", len(data)) + data)
    out = MAGIC + _rec(0x01, _s("ros2") + _s("bomb")) + SCHEMA + CHANNEL + chunk
    if not truncated:
        out += _rec(0x0F, struct.pack("<I", 0)) + _rec(0x02, struct.pack("<QQI", 0, 0, 0)) + MAGIC
    return out


def _zeros_zstd(size: int, declare: bool) -> bytes:
    cctx = zstandard.ZstdCompressor(level=1, write_content_size=declare)
    obj = cctx.compressobj(size=size if declare else -1)
    block = bytes(8 << 20)
    parts = [obj.compress(block) for _ in range(size // len(block))]
    return b"".join(parts) + obj.flush()


def _zeros_lz4(size: int, declare: bool) -> bytes:
    comp = lz4.frame.LZ4FrameCompressor()
    head = comp.begin(source_size=size if declare else 0)
    block = bytes(8 << 20)
    return head + b"".join(comp.compress(block) for _ in range(size // len(block))) + comp.flush()


@pytest.fixture(scope="module")
def bombs(tmp_path_factory):
    d = tmp_path_factory.mktemp("bombs")
    z3 = _zeros_zstd(3 * GIB, declare=True)           # 3 GiB of zeros, size in the frame header
    assert zstandard.frame_content_size(z3) == 3 * GIB and len(z3) < 200_000
    z_undeclared = _zeros_zstd(512 << 20, declare=False)
    assert zstandard.frame_content_size(z_undeclared) == -1
    l_undeclared = _zeros_lz4(512 << 20, declare=False)
    assert lz4.frame.get_frame_info(l_undeclared)["content_size"] == 0
    comp = lz4.frame.LZ4FrameCompressor()
    l_declares = comp.begin(source_size=3 * GIB) + comp.compress(bytes(1 << 20))  # header says 3 GiB
    assert lz4.frame.get_frame_info(l_declares)["content_size"] == 3 * GIB
    good = zstandard.ZstdCompressor().compress(bytes(100_000))
    cases = {
        # the 116 KB file: the chunk claims 1000 bytes, its frame declares 3 GiB
        "zstd_declares_3gib": ("zstd", z3, 1000),
        # a chunk honestly claiming its 3 GiB of zeros
        "zstd_3gib_zeros": ("zstd", z3, 3 * GIB),
        # a frame without its size: 512 MiB of zeros from a claim of 1000
        "zstd_undeclared": ("zstd", z_undeclared, 1000),
        # a claim under the size limit, at a ratio of zeros (about 30000)
        "zstd_ratio": ("zstd", z_undeclared, 60 << 20),
        "lz4_undeclared": ("lz4", l_undeclared, 1000),
        "lz4_declares_3gib": ("lz4", l_declares, 1000),
        "lz4_3gib_claimed": ("lz4", l_undeclared, 3 * GIB),
        "zstd_cut": ("zstd", good[: len(good) // 2], 100_000),
        "lz4_cut": ("lz4", lz4.frame.compress(bytes(200_000), store_size=True)[:-40], 200_000),
    }
    paths = {}
    for name, (comp_name, data, claimed) in cases.items():
        for truncated in (False, True):
            p = d / f"{name}{'_trunc' if truncated else ''}.mcap"
            p.write_bytes(mcap_with_chunk(comp_name, data, claimed, truncated=truncated))
            assert p.stat().st_size < 8 << 20
            paths[p.stem] = p
    return paths


_MEASURE = textwrap.dedent("""
    import json, resource, subprocess, sys
    p = subprocess.run([sys.executable, "-m", "servo_cli", *sys.argv[1:]], capture_output=True, text=True)
    rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(json.dumps({"code": p.returncode, "err": p.stderr, "rss_mb": rss}))
""")


def measured(*args) -> dict:
    """``servo-cli ARGS`` in a child of a fresh process: its exit status, stderr and peak RSS (MB;
    the wrapper has no other child, so ``RUSAGE_CHILDREN`` is this run's alone)."""
    out = subprocess.run([sys.executable, "-c", _MEASURE, *map(str, args)], capture_output=True,
                         text=True, timeout=120, check=True)
    return json.loads(out.stdout)


EXPECTED = {
    "zstd_declares_3gib": "its zstd frame declares 3221225472 bytes, more than the chunk's uncompressed_size 1000",
    "zstd_3gib_zeros": "uncompressed_size 3221225472 bytes is above the limit of 67108864 (SERVO_UIO_MAX_CHUNK_BYTES)",
    "zstd_undeclared": "its zstd frame decompresses past the chunk's uncompressed_size 1000",
    "zstd_ratio": "is above the limit of 1000 (SERVO_UIO_MAX_CHUNK_RATIO)",
    "lz4_undeclared": "its lz4 frame decompresses past the chunk's uncompressed_size 1000",
    "lz4_declares_3gib": "its lz4 frame declares 3221225472 bytes, more than the chunk's uncompressed_size 1000",
    "lz4_3gib_claimed": "uncompressed_size 3221225472 bytes is above the limit",
    "zstd_cut": "zstd decompression failed",
    "lz4_cut": "lz4 decompression failed: the frame is cut",
}


@pytest.mark.parametrize("truncated", [False, True], ids=["complete", "truncated"])
@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_bomb_is_one_line_under_500_mb(bombs, name, truncated):
    path = bombs[name + ("_trunc" if truncated else "")]
    commands = [("info", path)]
    if not truncated and name in ("zstd_declares_3gib", "zstd_3gib_zeros", "lz4_undeclared"):
        commands.append(("replay", path, "--estimator", "uio", "--position", "/x:data", "--voltage", "/x:data"))
    for cmd in commands:
        r = measured(*cmd)
        lines = r["err"].strip().splitlines()
        errors = [ln for ln in lines if ln.startswith("error:")]
        assert r["code"] == 1, (cmd[0], r)
        assert len(errors) == 1 and "Traceback" not in r["err"], (cmd[0], r["err"])
        assert errors[0].startswith(f"error: {path}: Chunk at offset "), errors[0]
        assert EXPECTED[name] in errors[0], errors[0]
        assert r["rss_mb"] <= RSS_LIMIT_MB, (cmd[0], name, r["rss_mb"])
        print(f"{name}{' (truncated)' if truncated else ''} {cmd[0]}: {r['rss_mb']:.0f} MB: {errors[0]}")


def test_limits_from_the_environment(monkeypatch):
    monkeypatch.setenv("SERVO_UIO_MAX_CHUNK_BYTES", "1000")
    monkeypatch.setenv("SERVO_UIO_MAX_CHUNK_RATIO", "5.5")
    assert DecompressionLimits.from_env() == DecompressionLimits(1000, 5.5)
    for bad in ("abc", "0", "-1", "nan", "inf"):
        monkeypatch.setenv("SERVO_UIO_MAX_CHUNK_RATIO", bad)
        with pytest.raises(ServoCliError, match="SERVO_UIO_MAX_CHUNK_RATIO"):
            DecompressionLimits.from_env()


def test_a_lowered_limit_refuses_a_normal_chunk(tmp_path, monkeypatch):
    import numpy as np

    noise = np.random.default_rng(0).integers(0, 4, (10_000, 200), dtype=np.uint8)
    raw = b"".join(_rec(0x05, struct.pack("<HIQQ", 1, i, i, i) + noise[i].tobytes()) for i in range(10_000))
    data = zstandard.ZstdCompressor().compress(raw)  # ratio about 3.5, as this project's logs
    p = tmp_path / "c.mcap"
    p.write_bytes(mcap_with_chunk("zstd", data, len(raw)))
    from servo_cli.log import LogReader

    with LogReader(p) as log:  # the defaults read it (the CRC is not stored, the records not checked)
        assert log.check() == {1: 10_000}
    monkeypatch.setenv("SERVO_UIO_MAX_CHUNK_RATIO", "2")
    with pytest.raises(ValueError, match=r"c\.mcap: Chunk at offset \d+: refused: uncompressed_size 2310000 .*SERVO_UIO_MAX_CHUNK_RATIO"):
        LogReader(p)
    monkeypatch.setenv("SERVO_UIO_MAX_CHUNK_RATIO", "1000")
    monkeypatch.setenv("SERVO_UIO_MAX_CHUNK_BYTES", str(1 << 20))
    with pytest.raises(ValueError, match=r"refused: uncompressed_size 2310000 bytes is above the limit of 1048576"):
        LogReader(p)
    with pytest.raises(ValueError, match=r"\) is above the limit of 1\.5 "):  # a reader option wins
        LogReader(p, limits=DecompressionLimits(100_000_000, 1.5))


def test_decompressors_never_exceed_the_claim():
    frame = zstandard.ZstdCompressor(write_content_size=False).compress(bytes(50_000))
    z = make_decompressor("zstd")
    assert z(frame, 50_000) == bytes(50_000)
    with pytest.raises(DecompressionLimitError, match="past"):
        z(frame, 49_999)
    declared = zstandard.ZstdCompressor().compress(bytes(50_000))
    with pytest.raises(DecompressionLimitError, match="declares 50000 bytes"):
        z(declared, 49_999)
    with pytest.raises(ValueError, match="not a zstd frame") as bad:
        z(b"not zstd at all", 10)
    assert not isinstance(bad.value, DecompressionLimitError)  # corrupt, not refused
    with pytest.raises(ValueError, match="not an lz4 frame"):
        make_decompressor("lz4")(b"not lz4 at all", 10)
    with pytest.raises(zstandard.ZstdError):  # cut, not past the claim: a decompression failure
        z(frame[: len(frame) // 2], 50_000)
    lz = make_decompressor("lz4")
    undeclared = lz4.frame.compress(bytes(50_000), store_size=False)
    assert lz(undeclared, 50_000) == bytes(50_000)
    with pytest.raises(DecompressionLimitError, match="past"):
        lz(undeclared, 49_999)
    with pytest.raises(DecompressionLimitError, match="declares 50000 bytes"):
        lz(lz4.frame.compress(bytes(50_000), store_size=True), 100)


@pytest.mark.parametrize("claim, problem", [
    (3 * GIB, "refused: uncompressed_size 3221225472 bytes is above the limit of 67108864"),
    (1000, r"refused: its zstd frame declares \d+ bytes, more than the chunk's uncompressed_size 1000"),
])
def test_the_read_ahead_thread_refuses_a_bomb_too(tmp_path, claim, problem):
    """An indexed log (summary, MessageIndex): a chunk is first decompressed by the read-ahead
    thread, whose refusal reaches the reader's caller as the same one-line error."""
    import re

    from reliability_helpers import cli

    from servo_cli.log import LogFormatError, LogReader

    path = tmp_path / "run.mcap"
    assert cli("simulate", "--scenario", "drive-10khz", "--duration", "12", "-o", path, "-q").code == 0
    with LogReader(path) as log:
        drive = log.channel("/drive").id
        chunks = [s for s in log._files[0].segments if drive in s.message_index_offsets]
    assert sum(s.length for s in chunks) > 2 << 20  # more than two read-ahead batches of 1 MiB
    victim = chunks[-1]
    raw = bytearray(path.read_bytes())
    at = victim.offset + 9 + 16  # prefix, start and end times: then uncompressed_size (u64)
    assert int.from_bytes(raw[at : at + 8], "little") > 1000
    raw[at : at + 8] = claim.to_bytes(8, "little")
    path.write_bytes(bytes(raw))
    with LogReader(path, prefetch=True) as log:
        with pytest.raises(LogFormatError, match=rf"Chunk at offset {victim.offset}: {problem}"):
            log.read_all(["/drive"])
    run = cli("replay", path, "--estimator", "uio")
    assert run.code == 1 and len(run.err.strip().splitlines()) == 1, run.err
    assert re.search(rf"^error: {re.escape(str(path))}: Chunk at offset {victim.offset}: {problem}", run.err)
