"""Bad logs through the real CLI (``servo-cli info``, ``replay``, ``plot``): one ``error:`` line
naming the file and the problem, exit status 1 (2 for usage errors), no traceback unless
``--debug``. docs/errors.md lists each case and its message."""
from __future__ import annotations

import pytest
from reliability_helpers import (
    cli,
    cli_process,
    drive_log,
    flip_byte_in_chunk,
    float64_payloads,
    foreign_log,
    json_payloads,
    one_line_error,
)

from servo_cli.log import LogReader, LogWriter, topics

REPLAY = ("replay", "--estimator", "uio", "-q")
PARAMS = ("--a", "-123", "--b", "0.69", "--k", "1e-2")


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad-logs")
    good = d / "good.mcap"
    assert cli("simulate", "--duration", "0.004", "-o", good, "-q").code == 0
    data = good.read_bytes()
    out = {"dir": d, "good": good}
    out["truncated"] = d / "truncated.mcap"  # cut in the middle of /drive's (only) chunk
    with LogReader(good) as reader:
        drive = reader.channel(topics.DRIVE_TOPIC).id
        chunk = next(s for s in reader._segments if drive in s.message_index_offsets)
    out["truncated"].write_bytes(data[: chunk.offset + chunk.length // 2])
    out["cut"] = d / "cut.mcap"  # the last byte lost
    out["cut"].write_bytes(data[:-1])
    out["zstd_flip"] = d / "zstd-flip.mcap"
    flip_byte_in_chunk(good, out["zstd_flip"])
    plain = drive_log(d / "plain.mcap", 400, compression="")
    out["crc_flip"] = d / "crc-flip.mcap"  # uncompressed chunk: only the CRC sees the flip
    flip_byte_in_chunk(plain, out["crc_flip"], where=0.7)
    out["not_mcap"] = d / "notes.mcap"
    out["not_mcap"].write_text("position,voltage\n0,1\n" * 20)
    out["empty"] = d / "empty.mcap"
    out["empty"].write_bytes(b"")
    out["foreign"] = foreign_log(d / "foreign.mcap", [
        ("/proto", "protobuf", "demo.Position", "protobuf", b"\x0a\x05demo", [b"\x09" + bytes(8)] * 20),
        ("/fb", "flatbuffer", "demo.Position", "flatbuffer", b"BFBS", [bytes(16)] * 20),
        ("/json", "json", "Position", "jsonschema", b'{"type": "object"}', json_payloads(20)),
        ("/float", "cdr", "std_msgs/msg/Float64", "ros2msg", b"float64 data\n", float64_payloads(20)),
    ])
    for n in (0, 1):
        out[f"drive{n}"] = drive_log(d / f"drive-{n}.mcap", n)
    # every topic of a simulation log, no message
    out["sim0"] = d / "sim-0.mcap"
    with LogWriter(out["sim0"]) as log:
        for topic, schema in topics.TOPIC_SCHEMAS.items():
            log.add_channel(topic, schema)
        log.add_metadata(topics.METADATA_NAME, {"sample_time": "1e-05"})
    return out


# ------------------------------------------------------------------------------- not a log


@pytest.mark.parametrize("case, problem", [
    ("not_mcap", "not an MCAP file"),
    ("empty", "empty file (0 bytes)"),
])
@pytest.mark.parametrize("command", ["info", "replay", "plot"])
def test_not_a_readable_log(logs, case, problem, command, tmp_path):
    path = logs[case]
    args = {"info": ("info", path), "replay": ("replay", path, "-q"),
            "plot": ("plot", path, "-o", tmp_path / "fig.png")}[command]
    line = one_line_error(cli(*args), str(path), problem)
    assert line.startswith(f"error: {path}: ")
    assert not (tmp_path / "fig.png").exists()


def _one_warning(run, path: str, *fragments: str) -> str:
    lines = [ln for ln in run.err.splitlines() if ln.startswith("warning: ")]
    assert len(lines) == 1, run.err
    assert lines[0].startswith(f"warning: {path}: truncated") and all(f in lines[0] for f in fragments), lines
    return lines[0]


@pytest.mark.parametrize("command", ["info", "replay", "plot"])
def test_a_truncated_log_is_read_up_to_its_cut_with_one_warning(logs, command, tmp_path):
    """The last byte lost (the footer cut): every message is recovered, one warning line."""
    path = logs["cut"]
    args = {"info": ("info", path), "replay": ("replay", path, "-q", "-o", tmp_path / "e.csv"),
            "plot": ("plot", path, "-o", tmp_path / "fig.png")}[command]
    r = cli(*args)
    assert r.code == 0, r.err
    _one_warning(r, str(path), "every message was recovered")
    if command == "info":
        assert " 400\n" in r.out.replace(" 400", " 400\n", 1) and "damaged:" in r.out


def test_info_check_fails_on_a_truncated_log(logs):
    for case in ("cut", "truncated"):
        r = cli("info", logs[case], "--check")
        assert r.code == 1 and "check: FAILED: the log is truncated" in r.out, (r.out, r.err)
        _one_warning(r, str(logs[case]), "lost")


def test_half_a_log_lost_says_which_chunk(logs):
    path = logs["truncated"]
    r = cli("info", path)
    assert r.code == 0
    _one_warning(r, str(path), "the Chunk at offset", "is cut", "lost", "messages from")
    r = cli("replay", path, "-q")  # nothing was left to replay: the warning, then the error
    _one_warning(r, str(path), "is cut")
    assert r.code == 1 and r.err.splitlines()[-1].startswith(f"error: {path}: "), r.err


def test_missing_file(tmp_path):
    for args in (("info", tmp_path / "none.mcap"), ("replay", tmp_path / "none.mcap"),
                 ("plot", tmp_path / "none.mcap", "-o", tmp_path / "f.png")):
        one_line_error(cli(*args), "none.mcap", "No such file")


# ------------------------------------------------------------------------------- damaged chunks


def test_flipped_byte_in_an_uncompressed_chunk_fails_its_crc(logs):
    path = logs["crc_flip"]
    # info reads the summary only: the file still looks whole
    assert cli("info", path).code == 0
    one_line_error(cli("info", path, "--check"), str(path), "Chunk at offset", "CRC mismatch")
    one_line_error(cli(*REPLAY, path), str(path), "CRC mismatch")
    one_line_error(cli("plot", path, "-o", logs["dir"] / "crc.png"), str(path), "CRC mismatch")


def test_flipped_byte_in_a_zstd_chunk(logs, tmp_path):
    path = logs["zstd_flip"]
    assert cli("info", path).code == 0
    for args in (("info", path, "--check"), (*REPLAY, path), ("plot", path, "-o", tmp_path / "f.png")):
        line = one_line_error(cli(*args), str(path), "Chunk at offset")
        assert "zstd decompression failed" in line or "CRC mismatch" in line, line


def test_info_check_passes_on_a_good_log(logs):
    r = cli("info", logs["good"], "--check")
    assert r.code == 0 and "CRCs and records OK" in r.out


# ------------------------------------------------------------------------------- topics and fields


def test_missing_topic(logs):
    path = logs["foreign"]
    line = one_line_error(cli(*REPLAY, path, "--position", "/nope:x", "--voltage", "/json:u", *PARAMS), str(path))
    assert "no topic '/nope'" in line and "/json" in line  # and lists the topics there are
    # a foreign log needs the mapping to be plotted, as to be replayed
    one_line_error(cli("plot", path, "-o", logs["dir"] / "x.png"), str(path), "give --position TOPIC:FIELD")


def test_log_without_servo_metadata_needs_the_mapping(logs):
    one_line_error(cli(*REPLAY, logs["foreign"]), str(logs["foreign"]), "--position")


@pytest.mark.parametrize("topic, encoding", [("/proto", "protobuf"), ("/fb", "flatbuffer")])
def test_unknown_encoding(logs, topic, encoding):
    path = logs["foreign"]
    r = cli("info", path)
    assert r.code == 0 and encoding in r.out  # info lists it
    line = one_line_error(cli(*REPLAY, path, "--position", f"{topic}:x", "--voltage", "/json:u", *PARAMS),
                          str(path), f"channel {topic!r}", f"message encoding {encoding!r}", "not supported")
    assert "supported: cdr/ros2msg and json" in line


def test_unparsable_ros2_schema_is_one_line(logs, tmp_path):
    path = foreign_log(tmp_path / "bad-schema.mcap", [
        ("/f", "cdr", "std_msgs/msg/Float64", "ros2msg", b"floa}64 data\nstring s\n", float64_payloads(5))])
    one_line_error(cli(*REPLAY, path, "--position", "/f:data", "--voltage", "/f:data", *PARAMS),
                   str(path), "cannot parse its ros2msg schema")


@pytest.mark.parametrize("spec, problem", [
    ("/json:nope", "the message has no field 'nope'"),
    ("/json:s", "leads to str 'text', not a number"),
    ("/json:x[0]", "is not indexable by 0"),
    ("/float:data[2]", "has no fields ['data[2]']; fields: ['data']"),  # fixed layout: plain names
])
def test_field_path_not_in_the_messages(logs, spec, problem):
    path = logs["foreign"]
    other = "/json:u" if spec.startswith("/json") else "/float:data"
    line = one_line_error(cli(*REPLAY, path, "--position", spec, "--voltage", other, *PARAMS), str(path), problem)
    assert spec.split(":")[0] in line  # the topic


def test_field_not_in_a_fixed_layout_schema(logs):
    path = logs["good"]
    one_line_error(cli(*REPLAY, path, "--position", "/drive:nope"), str(path), "topic '/drive' has no fields ['nope']",
                   "encoder_counts")


@pytest.mark.parametrize("spec", ["/json:x..", "/json:[", "/json:x y", "/json:" + "[" + "9" * 5000 + "]"])
def test_bad_field_path_syntax(logs, spec):
    r = cli(*REPLAY, logs["foreign"], "--position", spec, "--voltage", "/json:u", *PARAMS)
    # a bad option value: exit 1 today (FieldPathError), 2 if replay reports it as a usage error
    assert r.code in (1, 2), r.err
    assert "Traceback" not in r.err and "bad field path" in r.err and len(r.err.strip().splitlines()) <= 3


def test_topic_field_spec_without_colon(logs):
    one_line_error(cli(*REPLAY, logs["foreign"], "--position", "json", "--voltage", "/json:u", *PARAMS),
                   "--position", "TOPIC:FIELD")


# ------------------------------------------------------------------------------- zero or one sample


@pytest.mark.parametrize("n", [0, 1])
def test_zero_or_one_sample(logs, n):
    path = logs[f"drive{n}"]
    r = cli("info", path)
    assert r.code == 0 and "/drive" in r.out, r.err  # info describes it
    if n == 0:  # a topic without messages is named (replay, identify, plot)
        for args in (REPLAY, ("identify",), ("plot", "-o", logs["dir"] / "z.png")):
            one_line_error(cli(*args, path), str(path), "topic /drive has no messages")
        return
    one_line_error(cli(*REPLAY, path), str(path), "too few samples")
    one_line_error(cli("plot", path, "-o", logs["dir"] / "z.png"), str(path), f"{n} sample(s) of /drive:position: nothing to plot")


def test_simulation_log_without_samples(logs):
    path = logs["sim0"]
    assert cli("info", path).code == 0
    one_line_error(cli("plot", path, "-o", logs["dir"] / "z.png"), str(path), "nothing to plot")
    one_line_error(cli(*REPLAY, path, "--position", "/drive:position", "--voltage", "/drive:voltage", *PARAMS),
                   str(path), "topic /drive has no messages")


# ------------------------------------------------------------------------------- the real process


def test_real_process_one_line_and_debug_traceback(logs):
    path = logs["not_mcap"]
    r = cli_process("info", path)
    one_line_error(r, str(path), "not an MCAP file")
    r = cli_process("--debug", "info", path)
    assert r.code == 1 and "Traceback (most recent call last)" in r.err and "LogFormatError" in r.err


def test_debug_shows_the_traceback_in_process(logs):
    r = cli("--debug", "replay", logs["not_mcap"], "-q")
    assert "Traceback" in r.err and "LogFormatError" in r.err


def test_names_with_line_breaks_and_escapes_stay_one_printable_line(tmp_path):
    """A topic quoting raw bytes (a line feed, an ANSI escape) is escaped in the one line."""
    path = foreign_log(tmp_path / "odd.mcap", [
        ("/a\nb\x1b[2J", "protobuf", "demo.P", "protobuf", b"x", [b"\x00"] * 3),
        ("/json", "json", "P", "jsonschema", b"{}", json_payloads(3)),
    ])
    r = cli(*REPLAY, path, "--position", "/a\nb\x1b[2J:x", "--voltage", "/json:u", *PARAMS)
    line = one_line_error(r, str(path), "not supported")
    assert line.isprintable() and "\\n" in line
