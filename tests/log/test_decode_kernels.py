"""The C++ Message-decoding kernels (``_core.message_heads``, ``_core.decode_fixed_layout``)
against a per-message reference written here with ``struct`` (the MCAP spec's Message record and
the plain CDR encapsulation), on valid and damaged buffers; and every status through the reader's
error words."""
from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from servo_cli import _core
from servo_cli.log.decode import FixedLayoutCdrDecoder
from servo_cli.log.records import RecordError
from servo_cli.log.schema import parse_ros2msg

HEAD = struct.Struct("<BQHIQQ")  # opcode, length, channel, sequence, log_time, publish_time


def reference_heads(buf: bytes, offsets, channel, index_times):
    """(status, index, times, payload offsets, payload lengths), one message at a time."""
    times, pos, lens = [], [], []
    for i, o in enumerate(offsets):
        if o < 0 or o + HEAD.size > len(buf):
            return 1, i, times, pos, lens
        op, length, ch, _seq, t, _pub = HEAD.unpack_from(buf, o)
        if op != 0x05 or ch != channel:
            return 2, i, times, pos, lens
        if length < 22 or length > len(buf) - o - 9:
            return 3, i, times, pos, lens
        if t >= 2**63:
            return 4, i, times, pos, lens
        if index_times is not None and int(index_times[i]) != t:
            return 5, i, times, pos, lens
        times.append(t)
        pos.append(o + 31)
        lens.append(length - 22)
    return 0, -1, times, pos, lens


def run_heads(buf: bytes, offsets, channel, index_times=None):
    n = len(offsets)
    out = [np.full(n, -7, np.int64) for _ in range(3)]
    idx = None if index_times is None else np.asarray(index_times, np.uint64)
    status, at = _core.message_heads(np.frombuffer(buf, np.uint8), np.asarray(offsets, np.int64), channel, idx, *out)
    return status, at, out


def message(channel: int, t: int, payload: bytes, op: int = 0x05, extra: int = 0) -> bytes:
    return HEAD.pack(op, 22 + len(payload) + extra, channel, 3, t, t + 1) + payload


def test_heads_of_valid_records():
    parts = [message(4, 1000 + 10 * i, bytes(range(i, i + 5 + i % 3))) for i in range(50)]
    buf = b"".join(parts)
    offsets = np.cumsum([0] + [len(p) for p in parts[:-1]])
    status, at, (t, po, pl) = run_heads(buf, offsets, 4)
    ref = reference_heads(buf, offsets.tolist(), 4, None)
    assert (status, at) == (0, -1) == ref[:2]
    assert t.tolist() == ref[2] and po.tolist() == ref[3] and pl.tolist() == ref[4]
    # strided index times (a column of the MessageIndex's (time, offset) pairs)
    pairs = np.stack([np.asarray(ref[2], np.uint64), offsets.astype(np.uint64)], axis=1)
    assert run_heads(buf, offsets, 4, pairs[:, 0])[:2] == (0, -1)


@pytest.mark.parametrize("damage, status", [
    ("outside", 1), ("negative", 1), ("opcode", 2), ("channel", 2), ("short", 3), ("long", 3),
    ("time", 4), ("index", 5),
])
def test_heads_report_the_first_bad_record(damage, status):
    parts = [message(2, 100 * i, b"\x00\x01\x00\x00abcd") for i in range(8)]
    bad = 5
    if damage == "opcode":
        parts[bad] = message(2, 100 * bad, b"\x00\x01\x00\x00abcd", op=0x06)
    elif damage == "channel":
        parts[bad] = message(3, 100 * bad, b"\x00\x01\x00\x00abcd")
    elif damage == "short":
        parts[bad] = HEAD.pack(5, 21, 2, 0, 500, 500) + b"\x00\x01\x00\x00abcd"
    elif damage == "long":
        parts[bad] = message(2, 100 * bad, b"\x00\x01\x00\x00abcd", extra=10_000)
    elif damage == "time":
        parts[bad] = message(2, 2**63, b"\x00\x01\x00\x00abcd")
    buf = b"".join(parts)
    offsets = [sum(len(p) for p in parts[:i]) for i in range(len(parts))]
    index = [100 * i for i in range(len(parts))]
    if damage == "outside":
        offsets[bad] = len(buf) - 30
    elif damage == "negative":
        offsets[bad] = -1
    elif damage == "index":
        index[bad] += 1
    elif damage == "time":
        index[bad] = 2**63
    got = run_heads(buf, offsets, 2, index)
    ref = reference_heads(buf, offsets, 2, index)
    assert got[:2] == ref[:2] == (status, bad)
    assert got[2][0][:bad].tolist() == ref[2]  # the records before it were written


@settings(max_examples=200, deadline=None)
@given(st.binary(min_size=0, max_size=400), st.lists(st.integers(-5, 420), max_size=12), st.integers(0, 3),
       st.booleans())
def test_heads_match_the_reference_on_any_bytes(buf, offsets, channel, with_index):
    index = [int.from_bytes(buf[o + 15:o + 23].ljust(8, b"\0"), "little") if 0 <= o else 0 for o in offsets]
    index = index if with_index else None
    got = run_heads(buf, offsets, channel, index)
    ref = reference_heads(buf, offsets, channel, index)
    assert got[:2] == ref[:2]
    k = len(ref[2])
    assert got[2][0][:k].tolist() == ref[2] and got[2][1][:k].tolist() == ref[3] and got[2][2][:k].tolist() == ref[4]


SCHEMA_TEXT = "int8 a\nuint16 b\nint32 c\nfloat32 d\nfloat64 e\nuint64 f\nbool g\n"


def _decoder():
    return FixedLayoutCdrDecoder(parse_ros2msg("test/msg/Mixed", SCHEMA_TEXT))


def _payload(values, little: bool, pad: int = 0) -> bytes:
    """Plain CDR by hand: each primitive aligned to its size after the 4-byte header."""
    end = "<" if little else ">"
    out = bytearray(b"\x00\x01\x00\x00" if little else b"\x00\x00\x00\x00")
    for fmt, v in zip("bHifdQ?", values):
        size = struct.calcsize(fmt)
        while (len(out) - 4) % size:
            out.append(0)
        out += struct.pack(end + fmt, v)
    return bytes(out) + b"\x00" * pad


def test_fixed_layout_matches_struct_both_byte_orders():
    dec = _decoder()
    rng = np.random.default_rng(3)
    rows = [(int(rng.integers(-128, 128)), int(rng.integers(0, 2**16)), int(rng.integers(-2**31, 2**31)),
             float(np.float32(rng.normal())), float(rng.normal()), int(rng.integers(0, 2**63)), bool(i % 2))
            for i in range(40)]
    payloads = [_payload(r, little=i % 3 != 0, pad=i % 4) for i, r in enumerate(rows)]
    assert all(len(p) - (i % 4) == dec.payload_size for i, p in enumerate(payloads))
    buf = b"".join(b"\xee" * 3 + p for p in payloads)  # junk between payloads
    offsets, at = [], 0
    for p in payloads:
        offsets.append(at + 3)
        at += 3 + len(p)
    out = dec.decode(np.frombuffer(buf, np.uint8), np.asarray(offsets, np.int64),
                     np.asarray([len(p) for p in payloads], np.int64), dec.field_names)
    for j, name in enumerate(dec.field_names):
        assert out[name].dtype.isnative
        assert out[name].tolist() == [r[j] for r in rows], name
    some = dec.decode(np.frombuffer(buf, np.uint8), np.asarray(offsets, np.int64),
                      np.asarray([len(p) for p in payloads], np.int64), ["e", "a"])
    assert list(some) == ["e", "a"] and some["e"].tolist() == [r[4] for r in rows]


@pytest.mark.parametrize("damage, words", [
    ("short", "do not match the"), ("padding", "do not match the"), ("encapsulation", "encapsulation 0x0002"),
    ("outside", "runs past"),
])
def test_fixed_layout_errors(damage, words):
    dec = _decoder()
    good = _payload((1, 2, 3, 4.0, 5.0, 6, True), little=True)
    payloads = [good] * 4
    lengths = [len(good)] * 4
    if damage == "short":
        lengths[2] -= 1
    elif damage == "padding":
        payloads[2] = good + b"\x00" * 8
        lengths[2] += 8
    elif damage == "encapsulation":
        payloads[2] = b"\x00\x02" + good[2:]
    buf = b"".join(payloads)
    offsets = np.cumsum([0] + [len(p) for p in payloads[:-1]])
    if damage == "outside":
        offsets[3] = len(buf) - 3
    with pytest.raises(RecordError, match=words):
        dec.decode(np.frombuffer(buf, np.uint8), offsets.astype(np.int64), np.asarray(lengths, np.int64),
                   dec.field_names)
