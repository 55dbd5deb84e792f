"""``servo-cli replay --online-identify`` end to end: the traces as a topic and as columns, the plot
of them, k and min_speed by identify's rules, and no wind-up over long standstills.

The logs are those of the independent closed-form simulator (:mod:`exact_axis`: Coulomb friction
with sticking under a PD loop, a 0.1 um encoder); the references are offline ``identify`` on the
same log, the simulator's true parameters, and a direct run of the identifier on the log's arrays.
"""
from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import struct

import numpy as np
import pytest

import exact_axis
from servo_cli import _core
from servo_cli.identify.identify import IdentifyOptions, identify
from servo_cli.log import LogReader

NAMES = ("b", "a", "friction_coulomb", "offset")
FIELDS = NAMES + tuple(f"{n}_stderr" for n in NAMES) + ("excited",)
TOPIC = "/online_identification"


def _invoke(*args):
    from servo_cli.cli.app import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def exact_log(tmp_path_factory):
    run = exact_axis.simulate(exact_axis.Axis(), dt=1e-3, duration=12.0, resolution=1e-7)
    path = tmp_path_factory.mktemp("online_replay") / "exact.mcap"
    exact_axis.write(path, run, sample_time=1e-3)
    return path, run


def _read_topic(path, topic, fields):
    with LogReader(str(path)) as reader:
        parts = [b[topic] for b in reader.iter_blocks([topic], {topic: list(fields)})]
    return {f: np.concatenate([p[f] for p in parts]) for f in ("log_time", *fields)}


def test_traces_topic_and_columns(exact_log, tmp_path):
    """-o out.mcap: /online_identification at the input's times, every field, the last sample the
    final estimates, and the same traces as the identifier run directly on the log's arrays with
    the k and min_speed reported; -o out.csv: the same numbers in online_* columns."""
    path, run = exact_log
    mcap, table = tmp_path / "out.mcap", tmp_path / "out.csv"
    code, out, err = _invoke("replay", path, "--a", -12, "--b", 0.69, "--estimator", "uio", "--online-identify",
                             "-o", mcap, "--json", "-q")
    assert code == 0, err
    o = json.loads(out)["online_identification"]
    topic = _read_topic(mcap, TOPIC, FIELDS)
    inputs = _read_topic(mcap, "/replay/input", ("position",))
    np.testing.assert_array_equal(topic["log_time"], inputs["log_time"])
    assert len(topic["log_time"]) == len(run.position)
    assert topic["excited"].dtype == np.bool_
    for name in NAMES:
        assert topic[name][-1] == o["parameters"][name]
        assert topic[f"{name}_stderr"][-1] == o["stderr"][name]
    # the identifier on the whole arrays at once (replay streams it block by block)
    direct = _core.OnlineIdentifier(k=o["k"], dt=o["dt"], forgetting=o["forgetting"], min_speed=o["min_speed"])
    tr = direct.run(run.position, run.voltage, traces=True)["traces"]
    assert tuple(tr["names"]) == NAMES
    for j, name in enumerate(NAMES):
        np.testing.assert_allclose(topic[name], tr["parameters"][:, j], rtol=1e-12, atol=0)
        np.testing.assert_allclose(topic[f"{name}_stderr"], tr["stderr"][:, j], rtol=1e-12, atol=0)
    np.testing.assert_array_equal(topic["excited"], tr["excited"])
    assert not topic["excited"][0] and topic["excited"][-1]

    code, _, err = _invoke("replay", path, "--a", -12, "--b", 0.69, "--estimator", "uio", "--online-identify",
                           "-o", table, "-q")
    assert code == 0, err
    with open(table, newline="") as fh:
        rows = list(csv.reader(fh))
    head, body = rows[0], np.array(rows[1:], dtype=float)
    assert head == ["time", "log_time_ns", "uio", *(f"online_{f}" for f in FIELDS)]
    for i, f in enumerate(FIELDS):
        col = body[:, 3 + i]
        np.testing.assert_array_equal(col, topic[f].astype(float))
    assert set(np.unique(body[:, -1])) == {0.0, 1.0}


def _png_size(path) -> tuple[int, int]:
    with open(path, "rb") as fh:
        head = fh.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", head[16:24])


def test_plot_draws_the_traces(exact_log, tmp_path):
    """plot on a replay output with /online_identification: an image with the online panels (one per
    parameter and the excited flag: 5 panels of 2 in more than without the topic)."""
    pytest.importorskip("matplotlib")
    path, _ = exact_log
    with_online, without = tmp_path / "with.mcap", tmp_path / "without.mcap"
    for out, extra in ((with_online, ("--online-identify",)), (without, ())):
        code, _, err = _invoke("replay", path, "--a", -12, "--b", 0.69, "--estimator", "uio", *extra, "-o", out, "-q")
        assert code == 0, err
    sizes = {}
    for log in (with_online, without):
        png = tmp_path / (log.stem + ".png")
        code, out, err = _invoke("plot", log, "-o", png)
        assert code == 0, err
        assert "(replay)" in out
        sizes[log.stem] = _png_size(png)
    (w1, h1), (w0, h0) = sizes["with"], sizes["without"]
    assert w1 == w0
    dpi = 100  # matplotlib's default savefig dpi ("figure" = rcParams figure.dpi, 100)
    assert abs((h1 - h0) - 5 * 2.0 * dpi) <= 2


def test_k_and_min_speed_as_identify_chooses_them(exact_log):
    """Without --k: identify's k and min_speed on the same log (the UIO's k from the metadata is not
    used); with --k: that k (source option); the reasons printed and in the JSON."""
    path, _ = exact_log
    offline = identify(path, IdentifyOptions(friction="coulomb"))
    code, out, err = _invoke("replay", path, "--a", -12, "--b", 0.69, "--k", 0.004, "--estimator", "uio",
                             "--online-identify", "--json", "-q")
    assert code == 0, err
    o = json.loads(out)["online_identification"]
    assert o["k"] == 0.004 and o["k_source"] == "option" and "(--k)" in o["k_reason"]
    assert o["min_speed"] == pytest.approx(offline.min_speed, rel=1e-12) and o["min_speed_source"] == "log"
    code, out, err = _invoke("replay", path, "--a", -12, "--b", 0.69, "--estimator", "uio", "--online-identify",
                             "--json", "-q")
    o = json.loads(out)["online_identification"]
    assert o["k"] == pytest.approx(offline.k, rel=1e-12) and o["k_source"] == "log"
    assert o["min_speed"] == pytest.approx(offline.min_speed, rel=1e-12)
    # the rule itself (docs/identify.md): max(0.1 % of the 99th-percentile speed, 3 sigma_v)
    ms = o["min_speed_choice"]
    assert o["min_speed"] == pytest.approx(max(1e-3 * ms["speed_p99"], 3 * ms["velocity_noise"]), rel=1e-12)
    # an independent speed scale: the true axis's 99th-percentile |v| from the measured position's
    # central difference, within 10 %
    _, run = exact_log
    v = np.gradient(run.true_position, run.time)
    assert ms["speed_p99"] == pytest.approx(np.percentile(np.abs(v), 99), rel=0.1)
    code, out, err = _invoke("replay", path, "--a", -12, "--b", 0.69, "--estimator", "uio", "--online-identify",
                             "--min-speed", 0.002, "-q")
    assert code == 0, err
    assert "min_speed given: --min-speed 0.002 m/s" in out
    code, _, err = _invoke("replay", path, "--a", -12, "--b", 0.69, "--min-speed", 0.002, "-q")
    assert code != 0 and "--min-speed needs --online-identify" in err and len(err.strip().splitlines()) == 1


# --------------------------------------------------------------------------- long standstills

DT = 1e-3
MOVE, STAND = 8.0, 20.0  # s of motion, s of standstill, s of motion


def _standstill_run(seed: int = 3) -> tuple[exact_axis.Run, float, float]:
    """The exact axis under the PD loop tracking a sum of sines that fades out (a cosine taper over
    1 s), holds still for STAND seconds, and fades in again; the dither fades with it, so the axis
    sticks (|u - offset| < Fc). Returns the run, the time it sticks and the time it moves again."""
    axis = exact_axis.Axis()
    rng = np.random.default_rng(seed)
    n = int((2 * MOVE + STAND) / DT)
    t = np.arange(n) * DT
    env = np.ones(n)
    fade_out = (t > MOVE - 1) & (t < MOVE)
    env[fade_out] = 0.5 * (1 + np.cos(math.pi * (t[fade_out] - (MOVE - 1))))
    env[(t >= MOVE) & (t < MOVE + STAND)] = 0.0
    fade_in = (t >= MOVE + STAND) & (t < MOVE + STAND + 1)
    env[fade_in] = 0.5 * (1 - np.cos(math.pi * (t[fade_in] - (MOVE + STAND))))
    freqs, amp = (0.7, 1.9, 4.3), 0.05
    ph = rng.uniform(0, 2 * math.pi, len(freqs))
    ref = env * sum(amp / (i + 1) * np.sin(2 * math.pi * f * t + p) for i, (f, p) in enumerate(zip(freqs, ph)))
    dref = np.gradient(ref, DT)
    wobble = env * np.sin(2 * math.pi * 37.0 * t + 1.0)
    xs, ys, us = np.empty(n), np.empty(n), np.empty(n)
    x = v = y_prev = 0.0
    for i in range(n):
        if i:
            x, v = exact_axis._advance(axis, x, v, us[i - 1], DT)
        y = 1e-7 * math.floor(x / 1e-7)
        vm = (y - y_prev) / DT if i else 0.0
        us[i] = 2000.0 * (ref[i] - y) + 60.0 * (dref[i] - vm) + wobble[i]
        xs[i], ys[i] = x, y
        y_prev = y
    run = exact_axis.Run(time=t, position=ys, voltage=us, true_position=xs)
    # the standstill: the true position constant from t_stick to t_move
    still = np.abs(np.diff(xs)) == 0
    i_move = int(np.flatnonzero(~still & (t[1:] > MOVE + STAND))[0])
    i_stick = i_move
    while i_stick > 0 and still[i_stick - 1]:
        i_stick -= 1
    return run, float(t[i_stick]), float(t[i_move])


@pytest.fixture(scope="module")
def standstill_log(tmp_path_factory):
    run, t_stick, t_move = _standstill_run()
    path = tmp_path_factory.mktemp("online_standstill") / "standstill.mcap"
    exact_axis.write(path, run, sample_time=DT)
    return path, run, t_stick, t_move


def test_no_windup_over_a_long_standstill(standstill_log, tmp_path):
    """Through ~20 s at rest (2e4 samples, twice the forgetting's memory 1/(1-lambda)): the estimates
    and standard errors at the end of the standstill equal those at its start (after the filters'
    decay, 0.5 s); without the selection the forgetting would have grown P by lambda^-n = e^2 there.
    Once moving again the standard errors stay near their level before the standstill, and the
    final estimates are within the targets (2 % b, 3 % a and Fc) of offline identify, and within 3 %
    of the truth."""
    path, run, t_stick, t_move = standstill_log
    assert t_stick < MOVE + 0.5 and t_move - t_stick > 0.9 * STAND  # the axis does stand still
    out = tmp_path / "est.mcap"
    code, text, err = _invoke("replay", path, "--a", -12, "--b", 0.69, "--estimator", "uio", "--online-identify",
                              "-o", out, "--json", "-q")
    assert code == 0, err
    o = json.loads(text)["online_identification"]
    tr = _read_topic(out, TOPIC, FIELDS)
    t = (tr["log_time"] - tr["log_time"][0]) * 1e-9
    start = int(np.searchsorted(t, t_stick + 0.5))
    end = int(np.searchsorted(t, t_move)) - 1
    assert end - start > 15000
    assert tr["excited"][start]
    lam = o["forgetting"]
    assert lam ** -(end - start) > 4  # what unguarded forgetting would have done to P
    for f in FIELDS:
        assert tr[f][end] == tr[f][start], f  # held exactly
        assert np.all(tr[f][start:end + 1] == tr[f][start]), f
    after = t > t_move
    for name in NAMES:
        se = tr[f"{name}_stderr"]
        assert np.all(np.isfinite(se[after]))
        assert se[after].max() < 2.0 * se[start], name
    offline = identify(path, IdentifyOptions(friction="coulomb")).parameters
    truth = exact_axis.truth(exact_axis.Axis())
    p = o["parameters"]
    print("standstill log: online", {k: round(v, 5) for k, v in p.items()},
          "offline", {k: round(v, 5) for k, v in offline.items()})
    # the targets, against offline identify with the same friction model
    assert abs(p["b"] / offline["b"] - 1) < 0.02
    assert abs(p["a"] / offline["a"] - 1) < 0.03
    assert abs(p["friction_coulomb"] / offline["friction_coulomb"] - 1) < 0.03
    # and the truth, within 3 % each (offline identify's own b is 1.5 % high on this log)
    for name in ("b", "a", "friction_coulomb"):
        assert abs(p[name] / truth[name] - 1) < 0.03, name


def test_asymmetric_parquet_and_smooth(exact_log, tmp_path):
    """--online-friction asymmetric with -o OUT.parquet and --smooth (the blocks replayed from the
    spill): the per-direction levels' columns, equal to the identifier run directly on the arrays."""
    pq = pytest.importorskip("pyarrow.parquet")
    path, run = exact_log
    out = tmp_path / "est.parquet"
    code, text, err = _invoke("replay", path, "--a", -12, "--b", 0.69, "--estimator", "uio", "--smooth",
                              "--online-identify", "--online-friction", "asymmetric", "-o", out, "--json", "-q")
    assert code == 0, err
    o = json.loads(text)["online_identification"]
    names = ("b", "a", "friction_coulomb_positive", "friction_coulomb_negative")
    assert tuple(o["parameters"]) == names and o["friction"] == "asymmetric"
    table = pq.read_table(out)
    assert table.schema.field("online_excited").type == "bool"
    direct = _core.OnlineIdentifier(k=o["k"], dt=o["dt"], friction="asymmetric", offset=False,
                                    min_speed=o["min_speed"]).run(run.position, run.voltage, traces=True)["traces"]
    for j, name in enumerate(names):
        np.testing.assert_allclose(table.column(f"online_{name}").to_numpy(), direct["parameters"][:, j], rtol=1e-12)
        np.testing.assert_allclose(table.column(f"online_{name}_stderr").to_numpy(), direct["stderr"][:, j],
                                   rtol=1e-12)
    # the levels against the simulator's: Fc +- offset (F = Fc sign(v) + offset)
    axis = exact_axis.Axis()
    assert o["parameters"]["friction_coulomb_positive"] == pytest.approx(axis.fc + axis.offset, rel=0.03)
    assert o["parameters"]["friction_coulomb_negative"] == pytest.approx(axis.fc - axis.offset, rel=0.03)


def test_a_sample_not_fed_holds_the_last_values(exact_log, tmp_path):
    """A non-finite position: the traces there repeat the previous sample's, the filters restart
    after it (restarts 1), and the traces go on (finite) after it."""
    path, run = exact_log
    i = 6000
    bad = exact_axis.Run(time=run.time, position=run.position.copy(), voltage=run.voltage,
                         true_position=run.true_position)
    bad.position[i] = np.nan
    log, out = tmp_path / "nan.mcap", tmp_path / "nan_est.mcap"
    exact_axis.write(log, bad, sample_time=1e-3)
    code, text, err = _invoke("replay", log, "--a", -12, "--b", 0.69, "--estimator", "uio", "--online-identify",
                              "--k", 0.01, "--min-speed", 1e-3, "-o", out, "--json", "-q")
    assert code == 0, err
    o = json.loads(text)["online_identification"]
    assert o["restarts"] == 1
    tr = _read_topic(out, TOPIC, FIELDS)
    for f in FIELDS:
        assert tr[f][i] == tr[f][i - 1], f
        assert np.all(np.isfinite(tr[f][i:].astype(float))), f
    # before the hole: the identifier on the first i samples alone
    head = _core.OnlineIdentifier(k=0.01, dt=1e-3, min_speed=1e-3).run(run.position[:i], run.voltage[:i], traces=True)
    np.testing.assert_allclose(tr["b"][:i], head["traces"]["parameters"][:, 0], rtol=1e-12)
