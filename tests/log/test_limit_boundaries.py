"""Every bound of the log parsers at its boundary value and one past it (issue 26): a limit
tested only away from its boundary lets a `<` / `<=` swap through.

- DecompressionLimits.refusal: uncompressed_size exactly max_chunk_bytes (accepted) and one
  byte more (refused); the ratio exemption at exactly RATIO_FREE_BYTES and one byte more; the
  ratio exactly max_ratio (accepted) and one byte more (refused); uncompressed chunks exempt.
- FixedLayoutCdrDecoder: exactly MAX_TRAILING_PADDING bytes after the body (accepted, the
  fields read from the body) and one more (refused); one byte short of the layout (refused).
- rosbag2 metadata.yaml: exactly MAX_METADATA_BYTES (read) and one byte more (refused);
  nesting exactly MAX_YAML_DEPTH levels (parsed) and one more (refused).
"""
from __future__ import annotations

import struct

import numpy as np
import pytest

from servo_cli.log.decode import MAX_TRAILING_PADDING, FixedLayoutCdrDecoder
from servo_cli.log.limits import RATIO_FREE_BYTES, DecompressionLimits
from servo_cli.log.records import RecordError
from servo_cli.log.schema import MessageSchema
from servo_cli.log import rosbag2


def test_chunk_size_limit_at_its_boundary():
    lim = DecompressionLimits(max_chunk_bytes=5_000_000, max_ratio=1e9)
    assert lim.refusal(5_000_000, 4_000_000, "zstd") is None
    assert "above the limit of 5000000" in lim.refusal(5_000_001, 4_000_000, "zstd")
    assert lim.refusal(5_000_000, 5_000_000, "") is None
    assert lim.refusal(5_000_001, 5_000_001, "") is not None  # the size limit holds uncompressed too


def test_ratio_exemption_at_its_boundary():
    lim = DecompressionLimits(max_chunk_bytes=1 << 30, max_ratio=10.0)
    # at RATIO_FREE_BYTES a chunk may claim any ratio; one byte more and the ratio applies
    assert lim.refusal(RATIO_FREE_BYTES, 1, "zstd") is None
    assert "ratio" in lim.refusal(RATIO_FREE_BYTES + 1, 1, "zstd")
    assert lim.refusal(RATIO_FREE_BYTES + 1, 1, "") is None  # not compressed: no ratio


def test_ratio_limit_at_its_boundary():
    lim = DecompressionLimits(max_chunk_bytes=1 << 30, max_ratio=8.0)
    compressed = 1 << 18
    size = 8 * compressed  # 2 MiB > RATIO_FREE_BYTES: held to the ratio
    assert size > RATIO_FREE_BYTES
    assert lim.refusal(size, compressed, "lz4") is None
    assert "ratio" in lim.refusal(size + 1, compressed, "lz4")


SCHEMA = MessageSchema("test/msg/Pair", [("a", "float64"), ("b", "int32")])


def _payloads(extra: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Two little-endian CDR payloads of SCHEMA with `extra` bytes after the body (negative:
    that many bytes short)."""
    body = [struct.pack("<d", 1.5) + struct.pack("<i", -7), struct.pack("<d", -2.25) + struct.pack("<i", 9)]
    blobs = []
    for b in body:
        p = b"\x00\x01\x00\x00" + b
        p = p + b"\x00" * extra if extra >= 0 else p[:extra]
        blobs.append(p)
    data = np.frombuffer(b"".join(blobs), np.uint8)
    lengths = np.array([len(p) for p in blobs], np.int64)
    offsets = np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)
    return data, offsets, lengths


def test_cdr_trailing_padding_at_its_boundary():
    dec = FixedLayoutCdrDecoder(SCHEMA)
    data, offsets, lengths = _payloads(MAX_TRAILING_PADDING)
    out = dec.decode(data, offsets, lengths, ["a", "b"])
    np.testing.assert_array_equal(out["a"], [1.5, -2.25])
    np.testing.assert_array_equal(out["b"], [-7, 9])
    for bad in (MAX_TRAILING_PADDING + 1, -1):
        data, offsets, lengths = _payloads(bad)
        with pytest.raises(RecordError, match="do not match"):
            dec.decode(data, offsets, lengths, ["a"])


def test_metadata_yaml_size_at_its_boundary(tmp_path):
    meta = tmp_path / "metadata.yaml"
    head = b"rosbag2_bagfile_information:\n  version: 5\n"
    meta.write_bytes(head + b"#" * (rosbag2.MAX_METADATA_BYTES - len(head)))
    assert meta.stat().st_size == rosbag2.MAX_METADATA_BYTES
    doc = rosbag2._bag_information(str(tmp_path), str(meta))
    assert doc is not None
    meta.write_bytes(head + b"#" * (rosbag2.MAX_METADATA_BYTES - len(head) + 1))
    with pytest.raises(Exception, match=f"larger than {rosbag2.MAX_METADATA_BYTES} bytes"):
        rosbag2._bag_information(str(tmp_path), str(meta))


def _nested(depth: int) -> str:
    """A YAML document whose deepest node is `depth` nodes down (the root counted): flow lists."""
    return "[" * (depth - 1) + "1" + "]" * (depth - 1) + "\n"


def test_yaml_nesting_at_its_boundary():
    yaml, loader = rosbag2._safe_loader()
    value = yaml.load(_nested(rosbag2.MAX_YAML_DEPTH), Loader=loader)
    for _ in range(rosbag2.MAX_YAML_DEPTH - 1):
        value = value[0]
    assert value == 1
    with pytest.raises(yaml.YAMLError, match=f"nested more than {rosbag2.MAX_YAML_DEPTH} levels"):
        yaml.load(_nested(rosbag2.MAX_YAML_DEPTH + 1), Loader=loader)
