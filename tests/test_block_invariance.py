"""Replay and identify do not depend on how a log is cut (issue 26): the estimates, and the
identified model, are the same **bit for bit** whatever

- the MCAP writer's chunk size (``LogWriter(chunk_size=...)``; the reader hands the pipeline one
  block per chunk, so this is also the pipeline's block size: neither replay nor identify has a
  block-size constant of its own);
- the reader's block size, set independently of the chunks by re-cutting the blocks
  ``LogReader.iter_blocks`` yields into blocks of a drawn number of messages (monkeypatched);
- where bad spans (NaN, +-Inf, values beyond ``max_position``/``max_voltage``), gaps and
  irregular intervals fall, including exactly at block starts and ends,

against the same log written with the default chunk size and read as one block. Every state the
pipeline carries across blocks (the velocity difference, the held voltage, the estimators, the
bad-span restart, the per-interval path's re-timing and interval splitting, identify's filters
and its block sums) is exercised at a block boundary somewhere in these draws.

hypothesis: derandomized (the same examples on every run and machine), 25 examples each.
"""
from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import servo_cli as su
from servo_cli.identify.identify import IdentifyOptions, identify
from servo_cli.log import LogReader, LogWriter, topics
from servo_cli.replay.pipeline import ReplayOptions, ReplayParameters, replay

sys.path.insert(0, str(Path(__file__).parent / "identify"))
import exact_axis  # noqa: E402

#: Bytes of one /drive Message record in a chunk: opcode 1 + length 8 + channel 2 + sequence 4 +
#: log_time 8 + publish_time 8 (the MCAP spec's Message record), the 4-byte CDR header and the body.
ROW = 1 + 8 + 2 + 4 + 8 + 8 + 4 + topics.DRIVE_SAMPLE.dtype.itemsize
DT = 1e-4
N = 4000  # replay's log: 0.4 s at 10 kHz
SETTINGS = settings(max_examples=25, derandomize=True, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def drive():
    run = su.simulate(su.SCENARIOS["drive-10khz"].replace(duration=N * DT))
    return run.measured_position[:N].copy(), run.voltage[:N].copy()


@pytest.fixture(scope="module")
def axis():
    """The identification log: the exact Coulomb axis at 1 kHz, 6 s, a 1 um encoder."""
    return exact_axis.simulate(exact_axis.Axis(), dt=1e-3, duration=6.0, resolution=1e-6, seed=1)


def write_drive(path, t, x, u, meta, **writer_options):
    with LogWriter(path, **writer_options) as w:
        cid = w.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
        w.add_metadata(topics.METADATA_NAME, meta)
        w.write(np.asarray(t, np.int64), {cid: {"encoder_counts": np.zeros(len(t), np.int64), "position": x,
                                                "voltage": u}})
    return path


def rows_per_chunk(path) -> list[int]:
    """The messages of each chunk as the reader yields them (the pipeline's blocks)."""
    with LogReader(path) as r:
        return [len(b[topics.DRIVE_TOPIC]["log_time"]) for b in r.iter_blocks([topics.DRIVE_TOPIC])]


def reblocked(monkeypatch, size: int) -> None:
    """``LogReader.iter_blocks`` yields blocks of ``size`` messages per topic (the last shorter),
    whatever the chunks: the reader's blocks re-cut, each topic in order."""
    original = LogReader.iter_blocks

    def iter_blocks(self, topic_names, fields=None):
        blocks = original(self, topic_names, fields)  # raises at the call, as the original

        def cut():
            pending: dict[str, dict[str, np.ndarray]] = {}

            def take(final):
                while pending and (final or any(len(c["log_time"]) >= size for c in pending.values())):
                    if all(len(c["log_time"]) == 0 for c in pending.values()):
                        return
                    yield {t: {k: v[:size] for k, v in c.items()} for t, c in pending.items()}
                    for c in pending.values():
                        for k in c:
                            c[k] = c[k][size:]

            for block in blocks:
                for t, cols in block.items():
                    if t in pending:
                        pending[t] = {k: np.concatenate([pending[t][k], v]) for k, v in cols.items()}
                    else:
                        pending[t] = {k: v.copy() for k, v in cols.items()}
                yield from take(False)
            yield from take(True)

        return cut()

    monkeypatch.setattr(LogReader, "iter_blocks", iter_blocks)


def bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, np.float64).view(np.int64)


BAD_VALUES = {"nan": (np.nan, np.nan), "inf": (np.inf, np.inf), "-inf": (-np.inf, -np.inf),
              # beyond the bounds: |position| > 1e3 m (linear axis), |voltage| > 1e6
              "beyond": (2e3, 2e6)}


@st.composite
def cutting(draw, n: int, max_span: int = 40):
    """(chunk rows, reader block or None, spans): the spans (start, length, value kind, field),
    a third of them starting exactly at a block start, a third ending exactly at a block end."""
    chunk = draw(st.one_of(st.integers(1, 40), st.integers(41, n)))
    block = draw(st.one_of(st.none(), st.integers(1, 40), st.integers(41, n)))
    edge = block or chunk  # the blocks the pipeline sees start at multiples of this
    starts = list(range(0, n, edge))
    spans = []
    for _ in range(draw(st.integers(0, 4))):
        length = draw(st.integers(1, max_span))
        where = draw(st.sampled_from(["anywhere", "block start", "block end"]))
        j = draw(st.sampled_from(starts))
        s = {"anywhere": draw(st.integers(0, n - 1)), "block start": j, "block end": j + edge - length}[where]
        s = min(max(s, 0), n - 1)
        spans.append((s, min(length, n - s), draw(st.sampled_from(sorted(BAD_VALUES))),
                      draw(st.sampled_from(["position", "voltage", "both"]))))
    return chunk, block, spans


def spoil(x, u, spans):
    x, u = x.copy(), u.copy()
    for s, length, kind, field in spans:
        xv, uv = BAD_VALUES[kind]
        if field in ("position", "both"):
            x[s:s + length] = xv
        if field in ("voltage", "both"):
            u[s:s + length] = uv
    return x, u


def sample_times(n: int, kind: str, seed: int = 0, gaps=(), dt: float = DT) -> tuple[str, np.ndarray]:
    """Sample times [ns] at ``dt``: regular; ``jittered`` (every interval off dt by 5-40 %: each
    block then takes the per-interval path); or ``sub-tolerance`` (every interval off dt by up to
    0.09 %, within REGULAR_TOLERANCE, and one in 200 off by 5-40 %: some blocks are all regular and
    others are not, so a per-block timing rule would step the same interval two ways); with gaps
    (3 dt) before the samples ``gaps``."""
    rng = np.random.default_rng(seed)
    h = np.full(n, dt)
    if kind == "jittered":
        h *= 1 + rng.choice([-1.0, 1.0], n) * rng.uniform(0.05, 0.4, n)
    elif kind == "sub-tolerance":
        h *= 1 + rng.uniform(-9e-4, 9e-4, n)
        odd = rng.random(n) < 1 / 200
        h[odd] = dt * (1 + rng.choice([-1.0, 1.0], int(odd.sum())) * rng.uniform(0.05, 0.4, int(odd.sum())))
    for g in gaps:
        h[g] = 3 * dt
    return kind, 1_000_000_000 + np.concatenate([[0], np.cumsum(np.rint(h[1:] * 1e9).astype(np.int64))])


TIMINGS = ["regular", "jittered", "sub-tolerance"]


@st.composite
def timing(draw, n: int, dt: float = DT):
    return sample_times(n, draw(st.sampled_from(TIMINGS)), draw(st.integers(0, 2**32 - 1)),
                        draw(st.lists(st.integers(1, n - 1), max_size=2)), dt)


@SETTINGS
@given(cut=cutting(N), times=timing(N), k_samples=st.sampled_from([10.0, 1.2]),
       uio_form=st.sampled_from(["position", "velocity"]))
# always run: one-message blocks, jittered with sub-steps, spans and a gap on block edges
@example(cut=(1, None, [(0, 2, "nan", "position"), (7, 3, "beyond", "voltage")]),
         times=sample_times(N, "jittered", 3, [11]), k_samples=1.2, uio_form="position")
@example(cut=(1000, 37, [(37, 37, "inf", "both"), (963, 37, "-inf", "voltage"), (3999, 1, "nan", "both")]),
         times=sample_times(N, "jittered", 4, [74, 2000]), k_samples=1.2, uio_form="velocity")
@example(cut=(500, None, [(500, 5, "nan", "voltage"), (995, 5, "beyond", "position")]),
         times=sample_times(N, "regular", 0, [1500]), k_samples=10.0, uio_form="position")
# intervals within 0.1 % of dt in blocks with and without an irregular one (one-row to 40-row blocks)
@example(cut=(40, None, []), times=sample_times(N, "sub-tolerance", 5), k_samples=10.0, uio_form="velocity")
@example(cut=(7, 1, [(40, 3, "nan", "both")]), times=sample_times(N, "sub-tolerance", 6, [400]), k_samples=1.2,
         uio_form="position")
def test_replay_is_bit_identical_whatever_the_chunks_blocks_and_bad_spans(drive, tmp_path, monkeypatch, cut, times,
                                                                          k_samples, uio_form):
    """All four estimators, both UIO forms; k = 1.2 dt splits the jittered intervals above k
    (the per-interval path's sub-steps, carried across blocks)."""
    chunk, block, spans = cut
    kind, t = times
    x, u = spoil(*drive, spans)
    k = k_samples * DT
    meta = {"position_topic": "/drive:position", "voltage_topic": "/drive:voltage", "sample_time": repr(DT)}
    options = ReplayOptions(estimators=su.ESTIMATORS, uio_form=uio_form, t_min=0.0,
                            parameters=ReplayParameters(a=-123.0, b=0.69, k=k, p=1 / k, L=1 / k, sigma=100.0, smo_k=k))
    ref_path = write_drive(tmp_path / "ref.mcap", t, x, u, meta)
    assert rows_per_chunk(ref_path) == [N]  # the reference: one block
    ref = replay(ref_path, options, keep=True)
    path = write_drive(tmp_path / "cut.mcap", t, x, u, meta, chunk_size=chunk * ROW)
    if block is not None:
        reblocked(monkeypatch, block)
    else:
        assert rows_per_chunk(path)[:-1] == [chunk] * (-(-N // chunk) - 1)  # the writer's chunks as drawn
    got = replay(path, options, keep=True)
    monkeypatch.undo()
    assert got.samples == ref.samples == N
    for name in ("log_time", "time", *su.ESTIMATORS):
        assert np.array_equal(bits(got.signals[name]), bits(ref.signals[name])), (name, kind, chunk, block, spans)
    assert got.rejected == ref.rejected
    assert [(g.time, g.missing) for g in got.gaps] == [(g.time, g.missing) for g in ref.gaps]
    assert got.irregular_intervals == ref.irregular_intervals


def test_the_reblocking_helper_cuts_as_asked(drive, tmp_path, monkeypatch):
    """The monkeypatched reader yields blocks of the drawn size (the test above relies on it)."""
    x, u = drive
    path = write_drive(tmp_path / "log.mcap", 1_000_000_000 + np.arange(N) * 100_000, x, u,
                       {"position_topic": "/drive:position", "voltage_topic": "/drive:voltage"}, chunk_size=7 * ROW)
    assert rows_per_chunk(path)[:3] == [7, 7, 7]
    reblocked(monkeypatch, 999)
    sizes = rows_per_chunk(path)
    assert sizes == [999] * 4 + [4]
    with LogReader(path) as r:
        got = np.concatenate([b[topics.DRIVE_TOPIC]["position"] for b in r.iter_blocks([topics.DRIVE_TOPIC])])
    assert np.array_equal(got, x)


def write_axis(path, run, x, u, times=None, **writer_options):
    """The axis log with positions ``x`` and voltages ``u``; ``times`` [ns] (None: the
    simulation's regular times)."""
    exact_axis.write(path, replace(run, position=x, voltage=u), sample_time=1e-3, times_ns=times, **writer_options)
    return path


def identified(path, friction) -> str:
    """identify's whole JSON result, but its source (the file's name)."""
    result = identify(path, IdentifyOptions(k=1e-2, friction=friction)).as_dict()
    result.pop("source")
    return json.dumps(result, sort_keys=True)


@SETTINGS
@given(cut=cutting(6000, max_span=30), friction=st.sampled_from(["coulomb", "asymmetric"]),
       times=timing(6000, dt=1e-3))
@example(cut=(40, None, []), friction="coulomb", times=sample_times(6000, "sub-tolerance", 7, dt=1e-3))
@example(cut=(3, 50, [(50, 4, "nan", "position")]), friction="asymmetric",
         times=sample_times(6000, "sub-tolerance", 8, [2000], dt=1e-3))
def test_identify_is_bit_identical_whatever_the_chunks_blocks_and_bad_spans(axis, tmp_path, monkeypatch, cut,
                                                                            friction, times):
    """The identified parameters (and everything else of the JSON: intervals, fit, warnings,
    excluded spans) exactly equal; the regression's blocks (50 k = 0.5 s) straddle the reader's
    blocks in most draws. The times are the axis's regular ones, or re-stamped with jitter (the
    samples then do not follow the stamps: only the sameness is tested here)."""
    chunk, block, spans = cut
    kind, t = times
    t = None if kind == "regular" else t
    x, u = spoil(axis.position, axis.voltage, spans)
    ref = identified(write_axis(tmp_path / "ref.mcap", axis, x, u, t), friction)
    path = write_axis(tmp_path / "cut.mcap", axis, x, u, t, chunk_size=chunk * ROW)
    if block is not None:
        reblocked(monkeypatch, block)
    got = identified(path, friction)
    monkeypatch.undo()
    assert got == ref, (chunk, block, spans, kind)


def test_identify_rejects_what_replay_rejects(axis, tmp_path):
    """A span beyond max_position or max_voltage is excluded from the fit as a NaN span is:
    the same model, bit for bit (before the fix it was fitted: b came out ~1e-9 or ~537)."""
    span = slice(3000, 3003)
    results = {}
    for name, field, value in (("clean", "x", None), ("nan-x", "x", np.nan), ("beyond-x", "x", 2e3), ("nan-u", "u", np.nan),
                               ("beyond-u", "u", 2e6)):
        x, u = axis.position.copy(), axis.voltage.copy()
        if value is not None:
            (x if field == "x" else u)[span] = value
        r = identify(write_axis(tmp_path / f"{name}.mcap", axis, x, u), IdentifyOptions(k=1e-2))
        assert [e["samples"] for e in r.excluded] == ([] if value is None else [3])
        results[name] = r.parameters
    assert results["beyond-x"] == results["nan-x"]
    assert results["beyond-u"] == results["nan-u"]
    for name in ("beyond-x", "beyond-u"):  # three samples fewer than the clean log's fit: a small change
        for key, value in results["clean"].items():
            assert results[name][key] == pytest.approx(value, rel=1e-2), (name, key)


@pytest.mark.parametrize("chunk, block", [(40, None), (1, None), (3000, 7)])
def test_online_identification_is_bit_identical_whatever_the_chunks(axis, tmp_path, monkeypatch, chunk, block):
    """replay --online-identify on sub-tolerance jitter (intervals within 0.1 % of dt, one in 200
    beyond it) with a gap: the final estimates and their errors equal the one-block replay's."""
    from servo_cli.replay.online import OnlineIdentification

    _, t = sample_times(6000, "sub-tolerance", 9, [3100], dt=1e-3)
    options = ReplayOptions(estimators=("uio",), t_min=0.0, parameters=ReplayParameters(a=-12.0, b=0.69))

    def run(path):
        r = replay(path, options, online=OnlineIdentification())
        return json.dumps(r.online_identification, sort_keys=True)

    ref = run(write_axis(tmp_path / "ref.mcap", axis, axis.position, axis.voltage, t))
    path = write_axis(tmp_path / "cut.mcap", axis, axis.position, axis.voltage, t, chunk_size=chunk * ROW)
    if block is not None:
        reblocked(monkeypatch, block)
    got = run(path)
    monkeypatch.undo()
    assert got == ref
    assert json.loads(ref)["restarts"] >= 1  # the gap
