"""Determinism, atomic writes, and the reader's errors on damaged or foreign files."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from logdata import SMALL_TOPICS, write_log

from servo_cli.log import LogDamageWarning, LogFormatError, LogReader, LogWriter, UnsupportedChannelError, topics
from servo_cli.log.records import MAGIC


def _chunk_offsets(path) -> list[int]:
    with LogReader(path) as reader:
        return sorted(s.offset for s in reader._segments)


# ----------------------------------------------------------------------------- writer


def test_same_inputs_same_bytes(tmp_path):
    a = write_log(tmp_path / "a.mcap", 10_000, chunk_size=64 * 1024)
    b = write_log(tmp_path / "b.mcap", 10_000, chunk_size=64 * 1024)
    assert a.path.read_bytes() == b.path.read_bytes()
    c = write_log(tmp_path / "c.mcap", 10_000, chunk_size=32 * 1024)  # the check can fail
    assert c.path.read_bytes() != a.path.read_bytes()


def test_exception_leaves_no_file_and_no_temp(tmp_path):
    target = tmp_path / "run.mcap"
    with pytest.raises(RuntimeError, match="boom"):
        with LogWriter(target) as log:
            d = log.add_channel("/drive", topics.DRIVE_SAMPLE)
            log.write(
                np.arange(10),
                {
                    d: {k: np.zeros(10) for k in ("position", "voltage")}
                    | {"encoder_counts": np.arange(10)}
                },
            )
            assert any(
                p.name.endswith(".tmp") for p in tmp_path.iterdir()
            )  # written to a temp file
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


def test_exception_keeps_previous_file(tmp_path):
    target = tmp_path / "run.mcap"
    old = write_log(target, 500)
    before = target.read_bytes()
    with pytest.raises(KeyboardInterrupt):
        with LogWriter(target) as log:
            log.add_channel("/drive", topics.DRIVE_SAMPLE)
            raise KeyboardInterrupt
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]
    with LogReader(old.path) as reader:
        assert reader.statistics.message_count == 4 * 500


def test_abort_and_unclosed_writer_clean_up(tmp_path):
    log = LogWriter(tmp_path / "a.mcap")
    log.abort()
    assert list(tmp_path.iterdir()) == []
    log = LogWriter(tmp_path / "b.mcap")
    del log  # never closed: the temporary file goes with it
    import gc

    gc.collect()
    assert list(tmp_path.iterdir()) == []


def test_close_replaces_an_existing_file(tmp_path):
    target = tmp_path / "run.mcap"
    target.write_bytes(b"old contents")
    write_log(target, 100)
    assert target.read_bytes().startswith(MAGIC)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]


# ----------------------------------------------------------------------------- reader errors


def test_crc_catches_a_flipped_byte_in_a_chunk(tmp_path):
    log = write_log(tmp_path / "flip.mcap", 2_000, compression="")
    data = bytearray(log.path.read_bytes())
    first = _chunk_offsets(log.path)[0]
    records = first + 9 + 28 + 4 + 8  # chunk prefix, times/size/crc, "" compression, length
    data[records + 35 + 8] ^= 0x01  # low byte of /drive.position in the first message
    log.path.write_bytes(bytes(data))
    with LogReader(log.path) as reader:  # opening reads only the summary: fine
        with pytest.raises(LogFormatError, match="CRC mismatch") as err:
            reader.read_all(list(SMALL_TOPICS))
    assert err.value.path == str(log.path)
    with LogReader(log.path, validate_crc=False) as reader:  # without the check the damage passes
        out = reader.read_all(list(SMALL_TOPICS))
    assert out["/drive"]["position"][0] != log.data["/drive"]["position"][0]
    assert np.array_equal(out["/drive"]["position"][1:], log.data["/drive"]["position"][1:])


@pytest.mark.parametrize("prefetch", [False, True])
def test_crc_of_a_later_chunk_with_and_without_read_ahead(tmp_path, prefetch):
    """The CRC is checked by the consumer when chunks are read ahead: a flipped byte in the
    sixth of many chunks still stops the read there, with the same error."""
    log = write_log(tmp_path / "later.mcap", 20_000, compression="", chunk_size=64 * 1024)
    offsets = _chunk_offsets(log.path)
    assert len(offsets) > 8
    data = bytearray(log.path.read_bytes())
    records = offsets[5] + 9 + 28 + 4 + 8
    data[records + 35 + 8] ^= 0x01
    log.path.write_bytes(bytes(data))
    seen = 0
    with LogReader(log.path, prefetch=prefetch) as reader:
        with pytest.raises(LogFormatError, match=f"Chunk at offset {offsets[5]}: CRC mismatch"):
            for block in reader.iter_blocks(list(SMALL_TOPICS)):
                seen += sum(len(b["log_time"]) for b in block.values())
    assert 0 < seen < len(log.times) * len(SMALL_TOPICS)


def test_damaged_zstd_chunk_is_a_format_error(tmp_path):
    log = write_log(tmp_path / "z.mcap", 2_000)
    data = bytearray(log.path.read_bytes())
    first = _chunk_offsets(log.path)[0]
    for k in range(80, 600, 37):
        data[first + k] ^= 0x5A
    log.path.write_bytes(bytes(data))
    with LogReader(log.path) as reader, pytest.raises(LogFormatError, match="Chunk at offset"):
        reader.read_all(list(SMALL_TOPICS))


@pytest.mark.parametrize("keep", [0, 5, 8, 20])
def test_cut_before_any_record_is_an_error(tmp_path, keep):
    log = write_log(tmp_path / "t.mcap", 1_000)
    log.path.write_bytes(log.path.read_bytes()[:keep])
    with pytest.raises(LogFormatError, match="empty file|truncated"):
        LogReader(log.path)


@pytest.mark.parametrize("keep", [0.3, 0.5, 0.9, -1, -8, -30, -200])
def test_truncated_file_is_recovered_up_to_the_cut(tmp_path, keep):
    """Every complete chunk is read; the damage says how much was lost; what is read is the
    start of each topic's messages, unchanged."""
    log = write_log(tmp_path / "t.mcap", 20_000, chunk_size=32 * 1024)
    data = log.path.read_bytes()
    cut = int(len(data) * keep) if isinstance(keep, float) else len(data) + keep
    log.path.write_bytes(data[:cut])
    with pytest.warns(LogDamageWarning, match="truncated") as caught:
        reader = LogReader(log.path)
    assert len(caught) == 1
    with reader:
        damage = reader.damage
        assert damage is not None and 0 <= damage.lost_bytes < cut
        got = reader.read_all(list(SMALL_TOPICS))
    first_lost = []
    for topic, cols in log.data.items():
        n = len(got[topic]["log_time"])
        assert np.array_equal(got[topic]["log_time"], log.times[:n])
        for name, column in cols.items():
            assert np.array_equal(got[topic][name], column[:n])
        if keep in (-1, -8, -30):  # the footer or summary cut: every message is there
            assert n == len(log.times)
        elif n < len(log.times):
            first_lost.append(int(log.times[n]))
    if isinstance(keep, float):  # a chunk cut: each topic lost at most its chunks after the cut
        assert first_lost
        if damage.time_span is not None:  # the cut Chunk's header survived: it holds the first
            # lost message of its topic (each topic has chunks of its own)
            assert any(damage.time_span[0] <= t <= damage.time_span[1] for t in first_lost)
        else:  # the cut is in the MessageIndex records after the last complete chunk
            assert "opcode 0x07" in damage.reason


def test_not_an_mcap_file(tmp_path):
    path = tmp_path / "notes.mcap"
    path.write_text("position,voltage\n0.1,2.0\n" * 20)
    with pytest.raises(LogFormatError, match="not an MCAP file"):
        LogReader(path)


def test_summary_crc(tmp_path):
    log = write_log(tmp_path / "s.mcap", 500)
    data = bytearray(log.path.read_bytes())
    summary_start = struct.unpack_from("<Q", data, len(data) - 8 - 20)[0]
    data[summary_start + 20] ^= 0x10  # inside the first summary Schema record's name
    log.path.write_bytes(bytes(data))
    with pytest.raises(LogFormatError, match="summary CRC"):
        LogReader(log.path)


def test_unknown_compression(tmp_path):
    log = write_log(tmp_path / "u.mcap", 500, compression="lz4")
    data = bytearray(log.path.read_bytes())
    first = _chunk_offsets(log.path)[0]
    at = first + 9 + 28 + 4  # opcode+length, times, size, crc, string length
    assert data[at : at + 3] == b"lz4"
    data[at : at + 3] = b"lz9"
    log.path.write_bytes(bytes(data))
    with (
        LogReader(log.path) as reader,
        pytest.raises(LogFormatError, match="unknown chunk compression 'lz9'"),
    ):
        reader.read_all([topics.DRIVE_TOPIC])


def test_bad_message_length(tmp_path):
    log = write_log(tmp_path / "len.mcap", 500, compression="")
    data = bytearray(log.path.read_bytes())
    first = _chunk_offsets(log.path)[0]
    records = first + 9 + 28 + 4 + 8  # chunk prefix, times/size/crc, "" compression, length
    op, length = struct.unpack_from("<BQ", data, records)
    assert op == 0x05
    struct.pack_into("<Q", data, records + 1, length + 1000)
    log.path.write_bytes(bytes(data))
    with (
        LogReader(log.path, validate_crc=False) as reader,
        pytest.raises(LogFormatError, match="bad length|do not match"),
    ):
        reader.read_all([topics.DRIVE_TOPIC])


# ----------------------------------------------------------------------------- foreign files


def _foxglove_file(path, *, messages, chunked=True, indexed=True, summary=True):
    """An MCAP written by foxglove's writer; messages: (topic, schema, [(t, payload bytes)])."""
    from mcap.writer import CompressionType, IndexType, Writer

    with open(path, "wb") as f:
        w = Writer(
            f,
            chunk_size=4096,
            compression=CompressionType.ZSTD,
            index_types=IndexType.ALL if indexed else IndexType.NONE,
            use_chunking=chunked,
            use_statistics=summary,
            repeat_channels=summary,
            repeat_schemas=summary,
            use_summary_offsets=summary,
            enable_data_crcs=True,
        )
        w.start("ros2", "foxglove test")
        ids = {}
        for topic, (name, text), _ in messages:
            sid = w.register_schema(name, "ros2msg", text.encode())
            ids[topic] = w.register_channel(topic, "cdr", sid)
        rows = sorted((t, topic, payload) for topic, _, items in messages for t, payload in items)
        for seq, (t, topic, payload) in enumerate(rows):
            w.add_message(ids[topic], log_time=t, data=payload, publish_time=t, sequence=seq)
        w.finish()


def _cdr(schema, values, big_endian=False):
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(schema.text, schema.name))
    cls = store.types[schema.name]
    n = len(next(iter(values.values())))
    return [
        bytes(
            store.serialize_cdr(
                cls(**{k: v[i].item() for k, v in values.items()}),
                schema.name,
                little_endian=not big_endian,
            )
        )
        for i in range(n)
    ]


@pytest.mark.parametrize(
    "layout",
    [
        dict(chunked=True, indexed=True, summary=True),
        dict(chunked=True, indexed=False, summary=True),  # no MessageIndex: record walk
        dict(chunked=True, indexed=False, summary=False),  # no summary: forward scan
        dict(chunked=False, indexed=False, summary=False),  # messages outside chunks
        dict(chunked=True, indexed=True, summary=True, big_endian=True),
    ],
    ids=["indexed", "unindexed", "no-summary", "unchunked", "big-endian"],
)
def test_reads_files_from_another_writer(tmp_path, layout):
    from logdata import ALL_TYPES, columns

    n = 1500
    drive = columns(topics.DRIVE_SAMPLE, n, 3)
    mixed = columns(ALL_TYPES, n // 3, 4)
    t_drive = np.arange(n, dtype=np.int64) * 1000
    t_mixed = np.arange(n // 3, dtype=np.int64) * 3000 + 500
    be = layout.pop("big_endian", False)
    messages = [
        (
            "/drive",
            (topics.DRIVE_SAMPLE.name, topics.DRIVE_SAMPLE.text),
            list(zip(t_drive.tolist(), _cdr(topics.DRIVE_SAMPLE, drive, be))),
        ),
        (
            "/mixed",
            (ALL_TYPES.name, ALL_TYPES.text),
            list(zip(t_mixed.tolist(), _cdr(ALL_TYPES, mixed, be))),
        ),
        (
            "/names",
            ("std_msgs/msg/String", "string data\n"),
            [(7, b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00")],
        ),
    ]
    path = tmp_path / "foreign.mcap"
    _foxglove_file(path, messages=messages, **layout)
    with LogReader(path) as reader:
        assert set(reader.topics) == {"/drive", "/mixed", "/names"}
        assert reader.channel("/drive").message_count == n
        out = reader.read_all(["/drive", "/mixed"])
        with pytest.raises(UnsupportedChannelError, match="'/names'.*not fixed-layout"):
            reader.read_all(["/drive", "/names"])
    assert np.array_equal(out["/drive"]["log_time"], t_drive)
    assert np.array_equal(out["/mixed"]["log_time"], t_mixed)
    for k, v in drive.items():
        assert np.array_equal(out["/drive"][k], v), k
    for k, v in mixed.items():
        assert np.array_equal(out["/mixed"][k], v), k


def test_record_walk_matches_a_plain_loop():
    """The vectorised record walk agrees with a one-record-at-a-time loop on irregular data."""
    from servo_cli.log.walk import walk_records

    rng = np.random.default_rng(5)
    parts, expected = [], []
    pos = 0
    pattern = [(5, 30), (5, 46), (7, 12)]
    for block in range(40):
        if block % 3 == 2:  # break the period with random records
            recs = [
                (int(rng.integers(1, 16)), int(rng.integers(0, 50)))
                for _ in range(int(rng.integers(1, 200)))
            ]
        else:
            recs = pattern * int(rng.integers(1, 300))
        for op, length in recs:
            parts.append(
                struct.pack("<BQ", op, length) + bytes(rng.integers(0, 256, length, dtype=np.uint8))
            )
            expected.append((pos, op, length))
            pos += 9 + length
    data = b"".join(parts)
    offsets, opcodes, lengths = walk_records(data)
    assert list(zip(offsets.tolist(), opcodes.tolist(), lengths.tolist())) == expected
    from servo_cli.log.records import RecordError

    with pytest.raises(RecordError, match="past the end"):
        walk_records(data[:-1])


def test_zero_filled_tail_of_a_crash_is_cut_there(tmp_path):
    """A filesystem that crashed can leave zeros after the last written byte."""
    log = write_log(tmp_path / "z.mcap", 20_000, chunk_size=32 * 1024)
    data = log.path.read_bytes()
    at = _chunk_offsets(log.path)[3]  # the records end after three chunks, then zeros
    log.path.write_bytes(data[:at] + bytes(4096))
    with pytest.warns(LogDamageWarning, match=r"unreadable bytes \(opcode 0x00\)"):
        reader = LogReader(log.path)
    with reader:
        assert reader.damage.lost_bytes == 4096 and reader.chunk_count == 3
        got = reader.read_all(["/drive"])["/drive"]["log_time"]
    assert 0 < len(got) < len(log.times) and np.array_equal(got, log.times[: len(got)])
