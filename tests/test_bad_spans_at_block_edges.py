"""Bad spans exactly at block edges (issue 26): a span that ends on a block's last sample with a
clean block after it, one that starts on a block's first sample, one that is a whole block, one
at the log's first samples and one at its end. The blocks are the writer's chunks (the reader
yields one block per chunk), here 1000 samples each.

docs/replay.md, "Bad samples": over the span the last good estimate is held; at the first good
sample after it the estimators restart, "so from there on the estimate is exactly that of a
fresh replay started at that sample", with the last good voltage held over its first interval.
Checked against estimators of the bindings run from that sample on (not through the replay
pipeline), and against the same log replayed as one block, bit for bit."""
from __future__ import annotations

import numpy as np
import pytest

import servo_cli as su
from servo_cli.log import LogReader, LogWriter, topics
from servo_cli.replay.pipeline import ReplayOptions, replay

DT = 1e-4
N = 4000
BLOCK = 1000  # samples per chunk = per block
#: Bytes of one /drive Message record (MCAP: opcode 1, length 8, channel 2, sequence 4, log_time 8,
#: publish_time 8; CDR header 4; the body): a chunk of BLOCK rows holds BLOCK messages.
ROW = 35 + topics.DRIVE_SAMPLE.dtype.itemsize
A, B, K, P, L, SIGMA = -123.0, 0.69, 1e-3, 1000.0, 1000.0, 100.0
META = {"position_topic": "/drive:position", "voltage_topic": "/drive:voltage", "sample_time": repr(DT),
        "a": repr(A), "b": repr(B), "k": repr(K), "p": repr(P), "L": repr(L), "sigma": repr(SIGMA)}


@pytest.fixture(scope="module")
def drive():
    run = su.simulate(su.SCENARIOS["drive-10khz"].replace(duration=N * DT))
    return run.measured_position[:N].copy(), run.voltage[:N].copy()


def write(path, x, u, **writer_options):
    t = 1_000_000_000 + np.arange(len(x), dtype=np.int64) * int(round(DT * 1e9))
    with LogWriter(path, **writer_options) as w:
        cid = w.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
        w.add_metadata(topics.METADATA_NAME, META)
        w.write(t, {cid: {"encoder_counts": np.zeros(len(t), np.int64), "position": x, "voltage": u}})
    return path


def fresh(x, u_prev, uio_form):
    """Estimators of the bindings started at rest at x[0], stepped over x with u_prev (the voltage
    held over each interval), the velocity by backward difference (0 at the first sample)."""
    v = np.diff(x, prepend=x[0]) / DT
    uio = su.UioPosition(a=A, b=B, k=K, dt=DT) if uio_form == "position" else su.Uio(a=A, b=B, k=K, dt=DT)
    if uio_form == "position":
        uio.reset(x[0])
    ests = {"uio": uio, "eso": su.Eso(a=A, b=B, p=P, dt=DT), "ndo": su.Ndo(a=A, b=B, L=L, dt=DT),
            "smo": su.Smo(a=A, b=B, sigma=SIGMA, k=K, dt=DT)}
    return {name: est.run(x, v, u_prev) for name, est in ests.items()}


SPANS = {
    "ends at a block's last sample, clean block after": (BLOCK - 10, BLOCK),
    "starts at a block's first sample": (BLOCK, BLOCK + 10),
    "a whole block, clean block after": (BLOCK, 2 * BLOCK),
    "ends one sample before a block's end": (2 * BLOCK - 6, 2 * BLOCK - 1),
    "the log's first samples (a block start)": (0, 5),
    "the log's last samples (a block end)": (N - 7, N),
}


@pytest.mark.parametrize("uio_form", ["position", "velocity"])
@pytest.mark.parametrize("where", ["position", "voltage"])
@pytest.mark.parametrize("name", list(SPANS))
def test_bad_span_at_a_block_edge_holds_then_restarts_fresh(drive, tmp_path, name, where, uio_form):
    s0, s1 = SPANS[name]
    x, u = drive[0].copy(), drive[1].copy()
    (x if where == "position" else u)[s0:s1] = np.nan
    path = write(tmp_path / "blocks.mcap", x, u, chunk_size=BLOCK * ROW)
    with LogReader(path) as r:  # the blocks the pipeline sees
        assert [len(b[topics.DRIVE_TOPIC]["log_time"]) for b in r.iter_blocks([topics.DRIVE_TOPIC])] == [BLOCK] * 4
    options = ReplayOptions(uio_form=uio_form)
    got = replay(path, options, keep=True)
    one = replay(write(tmp_path / "one.mcap", x, u), options, keep=True)  # one chunk: one block
    assert [(r["time"], r["samples"]) for r in got.rejected] == [(pytest.approx(s0 * DT), s1 - s0)]
    for est in su.ESTIMATORS:
        f = got.signals[est]
        assert np.array_equal(f, one.signals[est]), est  # the reference: the log as one block
        assert np.all(np.isfinite(f))
        held = f[s0 - 1] if s0 > 0 else 0.0  # before any good sample: the estimators' rest, 0
        assert np.all(f[s0:s1] == held), est
    if s1 < N:  # from the first good sample: fresh estimators, the last good voltage held first
        u_first = u[s0 - 1] if s0 > 0 else 0.0  # none before the log's start: 0 (docs/replay.md)
        u_prev = np.concatenate([[u_first], u[s1:-1]])
        for est, f in fresh(x[s1:], u_prev, uio_form).items():
            np.testing.assert_array_equal(got.signals[est][s1:], f, err_msg=est)
    if s0 > 0:  # before the span: the clean log's estimates
        clean = replay(write(tmp_path / "clean.mcap", *drive, chunk_size=BLOCK * ROW), options, keep=True)
        for est in su.ESTIMATORS:
            np.testing.assert_array_equal(got.signals[est][:s0], clean.signals[est][:s0], err_msg=est)


def test_spans_touching_across_a_block_boundary_are_one_span(drive, tmp_path):
    """A span ending on block 1's last sample and another starting on block 2's first touch:
    one span over the boundary, reported once (merged across the blocks), held throughout."""
    x, u = drive[0].copy(), drive[1].copy()
    x[BLOCK - 3:BLOCK] = np.nan
    x[BLOCK:BLOCK + 4] = np.nan
    got = replay(write(tmp_path / "b.mcap", x, u, chunk_size=BLOCK * ROW), keep=True)
    one = replay(write(tmp_path / "o.mcap", x, u), keep=True)
    assert got.rejected == one.rejected
    assert [(r["time"], r["samples"]) for r in got.rejected] == [(pytest.approx((BLOCK - 3) * DT), 7)]
    for est in su.ESTIMATORS:
        assert np.array_equal(got.signals[est], one.signals[est])
        assert np.all(got.signals[est][BLOCK - 3:BLOCK + 4] == got.signals[est][BLOCK - 4])
