"""Irregular sampling: the per-interval step of each estimator against scipy's exact
discretisation per interval, and replay of jittered logs (paths, accuracy, timing errors,
defaults)."""
from __future__ import annotations

import json

import numpy as np
import pytest
from scipy import signal

from servo_cli import _core
from servo_cli.cli.app import main
from servo_cli.log import LogWriter, topics
from servo_cli.replay.pipeline import ReplayOptions, ReplayParameters, replay, replay_arrays

A, B, K = -123.0, 0.69, 1e-3
RNG = np.random.default_rng(7)


def _intervals(n, dt, jitter):
    return dt * (1 + jitter * RNG.uniform(-1, 1, n))


def _per_interval(a_mat, b_foh, b_zoh, h, foh_in, zoh_in):
    """States of x' = A x + b_foh f(t) + b_zoh g(t), f linear between samples, g held over the
    interval ending at each sample, each interval discretised on its own by
    scipy.signal.cont2discrete ('foh' and 'zoh'; superposed, the system being linear)."""
    n = a_mat.shape[0]
    eye, zero = np.eye(n), np.zeros((n, 1))
    x = np.zeros(n)
    out = np.empty((len(h), n))
    prev_f = 0.0
    for i, hi in enumerate(h):
        ad, bz, *_ = signal.cont2discrete((a_mat, b_zoh[:, None], eye, zero), hi, method="zoh")
        _, bf, _, df, _ = signal.cont2discrete((a_mat, b_foh[:, None], eye, zero), hi, method="foh")
        # scipy's foh uses the state xi = x - D u: x_{k+1} = Ad (x_k - D f_k) + Bd f_k + D f_{k+1}
        d = df[:, 0]
        x = ad @ (x - d * prev_f) + bf[:, 0] * prev_f + d * foh_in[i] + bz[:, 0] * zoh_in[i]
        prev_f = foh_in[i]
        out[i] = x
    return out


@pytest.fixture(scope="module")
def inputs():
    n, dt = 150, 1e-4
    h = _intervals(n, dt, 0.4)
    t = np.cumsum(h)
    x = 0.01 * np.sin(2 * np.pi * 7 * t) + 0.02 * t
    v = 0.01 * 2 * np.pi * 7 * np.cos(2 * np.pi * 7 * t) + 0.02
    u = 3 * np.sin(2 * np.pi * 11 * t) + 0.5 * np.cos(0.9 * np.arange(n))
    return h, x, v, u


def _check(est, h, x, v, u, ref):
    got = est.run(x, v, u, h)
    scale = np.max(np.abs(ref))
    assert scale > 1
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9 * scale)
    # and the fixed-dt path on the same samples is clearly different (the test can fail)
    assert np.max(np.abs(type(est)(**_args(est)).run(x, v, u) - ref)) > 1e-3 * scale


def _args(est):
    names = {"Uio": ("a", "b", "k", "dt"), "UioPosition": ("a", "b", "k", "dt"), "Eso": ("a", "b", "p", "dt"),
             "Ndo": ("a", "b", "L", "dt")}[type(est).__name__]
    return {n: getattr(est, n) for n in names}


def test_uio_velocity_form_equals_cont2discrete_per_interval(inputs):
    h, x, v, u = inputs
    a_mat = np.diag([-1 / K, -1 / K])
    s = _per_interval(a_mat, np.array([1 / K, 0]), np.array([0, 1 / K]), h, v, u)
    ref = A * s[:, 0] + s[:, 1] - B * (v - s[:, 0]) / K
    _check(_core.Uio(a=A, b=B, k=K, dt=1e-4), h, x, v, u, ref)


def test_uio_position_form_equals_cont2discrete_per_interval(inputs):
    h, x, v, u = inputs
    chain = np.array([[-1 / K, 0], [1 / K, -1 / K]])
    a_mat = np.block([[chain, np.zeros((2, 2))], [np.zeros((2, 2)), chain]])
    s = _per_interval(a_mat, np.array([1 / K, 0, 0, 0]), np.array([0, 0, 1 / K, 0]), h, x, u)
    ref = -B / K**2 * (x - 2 * s[:, 0] + s[:, 1]) + A / K * (s[:, 0] - s[:, 1]) + s[:, 3]
    # the state starts at rest at 0 in both
    _check(_core.UioPosition(a=A, b=B, k=K, dt=1e-4), h, x, v, u, ref)


def test_eso_equals_cont2discrete_per_interval(inputs):
    h, x, v, u = inputs
    p = 1 / K
    a_mat = np.array([[-2 * p, -1 / B], [B * p * p, 0]])
    s = _per_interval(a_mat, np.array([A / B + 2 * p, -B * p * p]), np.array([1 / B, 0]), h, v, u)
    _check(_core.Eso(a=A, b=B, p=p, dt=1e-4), h, x, v, u, s[:, 1])


def test_ndo_equals_cont2discrete_per_interval(inputs):
    h, x, v, u = inputs
    L = 1 / K
    s = _per_interval(np.array([[-L]]), np.array([L * (A + L * B)]), np.array([L]), h, v, u)
    _check(_core.Ndo(a=A, b=B, L=L, dt=1e-4), h, x, v, u, s[:, 0] - L * B * v)


def test_refused_interval_names_the_sample_and_keeps_the_state(inputs):
    h, x, v, u = inputs
    est = _core.Uio(a=A, b=B, k=K, dt=1e-4)
    est.run(x[:10], v[:10], u[:10], h[:10])
    before = est.estimate
    bad = h[10:20].copy()
    bad[3] = 2 * K
    with pytest.raises(ValueError, match=r"dt\[3\] = 0.002 s refused: must be <= k"):
        est.run(x[10:20], v[10:20], u[10:20], bad)
    assert est.estimate == before


def test_long_intervals_are_split_exactly(inputs):
    """replay_arrays splits an interval above k into sub-steps: for the linear estimators the
    same as one exact step over it (scipy, one interval of 2.5 k)."""
    h, x, v, u = inputs
    h = h.copy()
    h[50] = 2.5 * K
    t = np.cumsum(h)
    x = 0.01 * np.sin(2 * np.pi * 7 * t)
    hh = h.copy()
    hh[0] = 1e-4  # the first sample: the estimators start at rest there
    # what the replay feeds (docs/replay.md): the backward difference over each interval,
    # re-timed from the interval's midpoint to t_n - dt/2 (none at the first two samples)
    raw = np.diff(x, prepend=x[0]) / hh
    prev, prev_h = np.concatenate([[0.0], raw[:-1]]), np.concatenate([[1e-4], hh[:-1]])
    vd = raw + 0.5 * (hh - 1e-4) * (raw - prev) / (0.5 * (hh + prev_h))
    vd[:2] = raw[:2]
    u_held = np.concatenate([[0.0], u[:-1]])
    got = replay_arrays(x, u, dt=1e-4, parameters={"a": A, "b": B, "k": K}, estimators=("uio",),
                        uio_form="velocity", intervals=h)["uio"]
    s = _per_interval(np.diag([-1 / K, -1 / K]), np.array([1 / K, 0]), np.array([0, 1 / K]), hh, vd, u_held)
    ref = A * s[:, 0] + s[:, 1] - B * (vd - s[:, 0]) / K
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9 * np.max(np.abs(ref)))
    # the position form: the position linear across the sub-steps (at rest at x[0] at the start)
    got = replay_arrays(x, u, dt=1e-4, parameters={"a": A, "b": B, "k": K}, estimators=("uio",),
                        uio_form="position", intervals=h)["uio"]
    chain = np.array([[-1 / K, 0], [1 / K, -1 / K]])
    a_mat = np.block([[chain, np.zeros((2, 2))], [np.zeros((2, 2)), chain]])
    xr = x - x[0]
    s = _per_interval(a_mat, np.array([1 / K, 0, 0, 0]), np.array([0, 0, 1 / K, 0]), hh, xr, u_held)
    ref = -B / K**2 * (xr - 2 * s[:, 0] + s[:, 1]) + A / K * (s[:, 0] - s[:, 1]) + s[:, 3]
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-8 * np.max(np.abs(ref)))


# ------------------------------------------------------------------------------------------
# Replay of jittered logs


def _plant(times_s):
    """The plant b x2' = a x2 + u - F on a 1 us grid (scipy lsim, exact for the held input),
    sampled at ``times_s``: voltage held from each sample to the next, F a smooth load."""
    grid = np.arange(0, times_s[-1] + 2e-6, 1e-6)
    idx = np.searchsorted(times_s, grid, side="right") - 1
    u_s = 20 * np.sin(2 * np.pi * 3 * times_s) + 4 * np.sin(2 * np.pi * 17 * times_s)
    force = lambda t: 15 * np.sin(2 * np.pi * 2 * t) + 5  # noqa: E731
    w = u_s[idx] - force(grid)
    sys = signal.StateSpace([[0, 1], [0, A / B]], [[0], [1 / B]], np.eye(2), np.zeros((2, 1)))
    _, y, _ = signal.lsim(sys, w, grid, interp=False)
    at = np.rint(times_s / 1e-6).astype(np.int64)
    return y[at, 0], u_s, force(times_s)


def _write_log(path, times_ns, x, u, f, metadata=True, chunk_size=None):
    with LogWriter(path, **({} if chunk_size is None else {"chunk_size": chunk_size})) as log:
        drive = log.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
        truth = log.add_channel(topics.TRUTH_FORCE_TOPIC, topics.DISTURBANCE)
        if metadata:
            log.add_metadata(topics.METADATA_NAME, {
                "position_topic": f"{topics.DRIVE_TOPIC}:position", "voltage_topic": f"{topics.DRIVE_TOPIC}:voltage",
                "truth_topic": f"{topics.TRUTH_FORCE_TOPIC}:total", "a": repr(A), "b": repr(B), "k": repr(K)})
        z = np.zeros(len(x))
        log.write(times_ns, {drive: {"encoder_counts": z.astype(np.int64), "position": x, "voltage": u},
                             truth: {"total": f, "friction": z, "ripple": z, "load": f, "position_force": z}})


@pytest.fixture(scope="module")
def jitter_logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("jitter")
    dt, n = 1e-4, 4000
    out = {}
    for name, jitter in (("regular", 0.0), ("irregular", 0.4)):
        h = _intervals(n, dt, jitter)
        h[0] = 0
        # on the 1 us grid of the plant simulation (its samples are exact there)
        t_ns = 10**9 + np.rint(np.cumsum(h) * 1e6).astype(np.int64) * 1000
        ts = (t_ns - t_ns[0]) * 1e-9
        x, u, f = _plant(ts)
        path = d / f"{name}.mcap"
        _write_log(path, t_ns, x, u, f)
        out[name] = (path, ts, x, u, f)
    return out


def test_jittered_log_takes_the_per_interval_path_and_keeps_its_accuracy(jitter_logs):
    opts = ReplayOptions(estimators=("uio",), uio_form="velocity", t_min=0.05)
    reg = replay(jitter_logs["regular"][0], opts)
    irr = replay(jitter_logs["irregular"][0], opts)
    assert reg.timing["path"] == "fixed-dt" and irr.timing["path"] == "mixed"
    # counted per interval (the first sample has none): those within 0.1 % of dt (the probed median:
    # on the 1 us grid, exactly it) are stepped as dt, all others with their own length
    d = np.diff(np.rint(jitter_logs["irregular"][1] * 1e6))
    assert irr.timing["fixed_dt_samples"] == int(np.count_nonzero(d == np.median(d[:1000]))) > 0
    assert irr.timing["per_interval_samples"] == irr.samples - 1 - irr.timing["fixed_dt_samples"]
    assert irr.irregular_intervals > 1000 and not irr.gaps
    e_reg, e_irr = reg.metrics["uio"]["rms"], irr.metrics["uio"]["rms"]
    assert e_irr <= 1.3 * e_reg
    # what the fixed-dt path alone (as before) gives on the irregular samples: many times worse
    _, ts, x, u, f = jitter_logs["irregular"]
    fixed = replay_arrays(x, u, dt=1e-4, parameters={"a": A, "b": B, "k": K}, estimators=("uio",),
                          uio_form="velocity")["uio"]
    w = ts >= 0.05
    e_fixed = float(np.sqrt(np.mean((f[w] - fixed[w]) ** 2)))
    assert e_fixed > 3 * e_irr


def test_position_form_and_all_estimators_on_a_jittered_log(jitter_logs):
    path = jitter_logs["irregular"][0]
    r = replay(path, ReplayOptions(t_min=0.05, parameters=ReplayParameters(sigma=60.0)))
    assert r.timing["path"] == "mixed" and r.timing["per_interval_samples"] > 0.95 * r.samples
    reg = replay(jitter_logs["regular"][0], ReplayOptions(t_min=0.05, parameters=ReplayParameters(sigma=60.0)))
    for name in ("uio", "eso", "ndo"):
        assert r.metrics[name]["rms"] <= 1.3 * reg.metrics[name]["rms"], name


def _log_1khz(path, median_ns=1_000_001, jitter_ns=200, n=3000):
    d = median_ns + RNG.choice([-jitter_ns, 0, jitter_ns], n)  # the median is median_ns
    d[0] = 0
    t_ns = 10**9 + np.cumsum(d)
    ts = (t_ns - t_ns[0]) * 1e-9
    x = 0.01 * np.sin(2 * np.pi * ts)
    u = np.sin(2 * np.pi * 3 * ts)
    _write_log(path, t_ns, x, u, np.zeros(n), metadata=False)
    return path


def test_k_equal_to_a_jittered_dt_is_accepted_and_k_below_it_is_explained(tmp_path, capsys):
    path = _log_1khz(tmp_path / "1khz.mcap")
    base = ["replay", str(path), "-q", "--position", "/drive:position", "--voltage", "/drive:voltage",
            "--a", "-123", "--b", "0.69", "--estimator", "uio", "--json"]
    assert main(base + ["--k", "1e-3"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["timing"]["path"] == "per-interval" and out["dt"] == pytest.approx(1.000001e-3, rel=1e-9)
    assert main(base + ["--k", "9.99e-4"]) == 1
    err = capsys.readouterr().err
    assert ("--k 0.000999 is below the log's sample interval (measured dt = 1.000001 ms, median of 1000 "
            "intervals): k must be >= 1.000001e-03 s") in err
    assert main(base[:-3] + ["--estimator", "eso", "--p", "1001"]) == 1
    assert "p must be <= 9.99999" in capsys.readouterr().err


def test_one_message_per_chunk_is_probed(tmp_path):
    path = tmp_path / "tiny_chunks.mcap"
    n = 400
    t_ns = 10**9 + np.arange(n, dtype=np.int64) * 100_000
    with LogWriter(path, chunk_size=1) as log:
        drive = log.add_channel(topics.DRIVE_TOPIC, topics.DRIVE_SAMPLE)
        log.write(t_ns, {drive: {"encoder_counts": np.zeros(n, np.int64), "position": np.zeros(n),
                                 "voltage": np.ones(n)}})
    r = replay(path, ReplayOptions(estimators=("uio",), position="/drive:position", voltage="/drive:voltage",
                                   parameters=ReplayParameters(a=A, b=B, k=K)))
    assert r.dt == pytest.approx(1e-4) and r.samples == n and r.timing["probe_intervals"] == n - 1


def test_defaults_for_a_foreign_log_with_only_k(jitter_logs, capsys):
    path = jitter_logs["regular"][0]
    base = ["replay", str(path), "-q", "--position", "/drive:position", "--voltage", "/drive:voltage",
            "--truth", "/truth/force:total", "--t-min", "0.05"]
    assert main(base + ["--a", "-123", "--b", "0.69", "--k", "1e-3", "--estimator", "all", "--json"]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assumed = out["assumed"]
    assert assumed["p"] == pytest.approx(1e3) and assumed["L"] == pytest.approx(1e3)
    assert assumed["smo_k"] == pytest.approx(1e-3)
    f = jitter_logs["regular"][4]
    # sigma above sup |F| (the SMO's condition), not absurdly so
    assert np.max(np.abs(f)) < assumed["sigma"] < 3 * np.max(np.abs(f))
    assert "assumed p = 1000, L = 1000, smo_k = 0.001, sigma = " in captured.err
    # with L = 1/k the NDO equals the UIO (velocity form) to rounding: the default is the tie
    assert out["metrics"]["smo"]["rms"] < 5.0



def test_missing_plant_parameter_points_to_identify(tmp_path, capsys):
    path = _log_1khz(tmp_path / "foreign.mcap")
    assert main(["replay", str(path), "-q", "--position", "/drive:position", "--voltage", "/drive:voltage",
                 "--b", "0.69", "--k", "2e-3", "--estimator", "uio"]) == 1
    err = capsys.readouterr().err
    assert "uio needs a: give --a" in err and "servo-cli identify" in err


def test_a_log_regular_then_jittered_mixes_the_paths(jitter_logs, tmp_path):
    """The regular first part is stepped as dt (the same estimates as the regular log's, bit for
    bit), the jittered rest with each interval's own length but those within 0.1 % of dt."""
    _, ts_r, x_r, u_r, f_r = jitter_logs["regular"]
    n = len(ts_r)
    h = _intervals(n, 1e-4, 0.4)
    h[: n // 2] = 1e-4
    h[0] = 0
    t_ns = 10**9 + np.rint(np.cumsum(h) * 1e6).astype(np.int64) * 1000
    ts = (t_ns - t_ns[0]) * 1e-9
    x, u, f = _plant(ts)
    path = tmp_path / "mixed.mcap"
    _write_log(path, t_ns, x, u, f, chunk_size=16 * 1024)  # blocks of a few hundred samples
    opts = ReplayOptions(estimators=("uio",), uio_form="velocity", t_min=0.05)
    mixed = replay(path, opts, keep=True)
    reg = replay(jitter_logs["regular"][0], opts, keep=True)
    assert mixed.timing["path"] == "mixed"
    assert mixed.timing["fixed_dt_samples"] == n // 2 - 1 + int(np.count_nonzero(np.rint(h[n // 2:] * 1e6) == 100))
    assert mixed.timing["per_interval_samples"] == n - 1 - mixed.timing["fixed_dt_samples"]
    first = n // 2  # the first irregular interval ends at sample n // 2
    np.testing.assert_array_equal(mixed.signals["uio"][:first], reg.signals["uio"][:first])
    assert mixed.metrics["uio"]["rms"] <= 1.3 * reg.metrics["uio"]["rms"]


@pytest.mark.parametrize("jitter_ns, path", [(500, "fixed-dt"), (900, "fixed-dt"), (999, "fixed-dt"), (1001, "mixed"),
                                            (1100, "mixed"), (2000, "mixed")])
def test_the_regularity_rule_is_0p1_percent_of_dt(tmp_path, jitter_ns, path):
    """Intervals within 0.1 % of dt (here 1 ms +- 0.05 %, +- 0.09 % and +- 0.0999 %) keep the fixed-dt path;
    +- 0.1001 %, +- 0.11 % and +- 0.2 % do not: those intervals (two thirds of them; the others are 1 ms)
    are stepped with their own length, counted sample by sample."""
    log = _log_1khz(tmp_path / "j.mcap", median_ns=1_000_000, jitter_ns=jitter_ns)
    r = replay(log, ReplayOptions(estimators=("uio",), position="/drive:position", voltage="/drive:voltage",
                                  parameters=ReplayParameters(a=A, b=B, k=2e-3)))
    assert r.timing["path"] == path and r.dt == pytest.approx(1e-3)
    off = r.timing["per_interval_samples"]
    assert r.timing["fixed_dt_samples"] + off == r.samples - 1
    assert (off == 0) if path == "fixed-dt" else (0.6 < off / r.samples < 0.73)


def test_dt_beyond_k_within_the_slack_steps_each_interval_with_its_own_length(tmp_path):
    """A median of 1.000001 ms with k = 1 ms (within LIMIT_SLACK): every interval is stepped with
    its own length, none rounded to the clipped dt although all are within 0.1 % of it; one above
    k is two equal sub-steps (position linear, voltage held). Against the
    position-form UIO stepped here through those sub-steps directly."""
    path = _log_1khz(tmp_path / "slack.mcap")  # 1 000 001 +- 200 ns
    r = replay(path, ReplayOptions(estimators=("uio",), uio_form="position", position="/drive:position",
                                   voltage="/drive:voltage", parameters=ReplayParameters(a=A, b=B, k=1e-3)), keep=True)
    assert r.timing["path"] == "per-interval" and r.dt == pytest.approx(1.000001e-3, rel=1e-9)
    t = r.signals["log_time"]
    x, u = r.signals["position"], r.signals["voltage"]
    d = np.diff(t) * 1e-9
    assert np.all(np.abs(d / 1e-3 - 1) <= 1e-3) and np.count_nonzero(d > 1e-3) > 1000  # "regular", many above k
    xs, us, ds, take = [x[0]], [0.0], [1e-3], [0]  # the first sample: at rest, interval dt
    for n in range(1, len(x)):
        parts = 2 if d[n - 1] > 1e-3 else 1
        for j in range(1, parts + 1):
            xs.append(x[n] if j == parts else x[n - 1] + (x[n] - x[n - 1]) * (j / parts))
            us.append(u[n - 1])
            ds.append(d[n - 1] / parts)
        take.append(len(xs) - 1)
    xs, us, ds = np.array(xs), np.array(us), np.array(ds)
    uio = _core.UioPosition(A, B, 1e-3, 1e-3)
    uio.reset(float(x[0]))
    ref = uio.run(xs, np.zeros(len(xs)), us, ds)[take]
    np.testing.assert_allclose(r.signals["uio"], ref, rtol=0, atol=1e-9 * np.max(np.abs(ref)))
    # stepped as the clipped dt instead, the estimates would differ by ~1e-6 of their size
    fixed = _core.UioPosition(A, B, 1e-3, 1e-3)
    fixed.reset(float(x[0]))
    rounded = fixed.run(x, np.zeros(len(x)), np.r_[0.0, u[:-1]])
    assert np.max(np.abs(rounded - ref)) > 1e-8 * np.max(np.abs(ref))


def test_dt_probe_is_the_median_of_positive_intervals_over_blocks():
    """probe_dt against the median computed here: every timestamp duplicated (zero intervals
    are not sample intervals), blocks of one sample out of order (sorted first), 1 ms +- 5 %
    jitter (median, not mean: one long interval does not move it)."""
    from servo_cli.replay.timing import PROBE_INTERVALS, probe_dt

    rng = np.random.default_rng(11)
    d = np.rint(1e6 * (1 + 0.05 * rng.uniform(-1, 1, 3000))).astype(np.int64)
    d[7] = 50_000_000  # one long pause
    t = 10**9 + np.cumsum(d)
    ref = float(np.median(np.diff(t)[:PROBE_INTERVALS])) * 1e-9
    doubled = np.repeat(t, 2)
    assert probe_dt([doubled], "f", "/x").dt == pytest.approx(ref, rel=1e-12)
    blocks = [t[i:i + 1] for i in range(PROBE_INTERVALS + 1)]
    blocks[3], blocks[4] = blocks[4], blocks[3]
    p = probe_dt(iter(blocks), "f", "/x")
    assert p.dt == pytest.approx(ref, rel=1e-12) and p.intervals == PROBE_INTERVALS
    assert abs(float(np.mean(np.diff(t)[:PROBE_INTERVALS])) * 1e-9 - ref) > 1e-5 * ref  # the mean would differ


def test_sigma_default_is_1p5_max_abs_of_the_uio_estimate(jitter_logs, tmp_path):
    """The derived sigma: 1.5 max |F_hat| of a UIO (position form) replay of the whole log, here
    with the load's sign flipped so that the largest |F_hat| is negative."""
    from servo_cli.replay.chain import sigma_from_estimate

    assert sigma_from_estimate(-30.0, 10.0) == 45.0 and sigma_from_estimate(-2.0, 4.0) == 6.0
    _, ts, x, u, f = jitter_logs["regular"]
    path = tmp_path / "flipped.mcap"
    t_ns = 10**9 + np.rint(ts * 1e6).astype(np.int64) * 1000
    _write_log(path, t_ns, -x, -u, -f)
    uio = replay(path, ReplayOptions(estimators=("uio",), uio_form="position"), keep=True).signals["uio"]
    assert -np.min(uio) > np.max(uio)
    r = replay(path, ReplayOptions(estimators=("smo",)))
    assert r.assumed["sigma"] == pytest.approx(1.5 * np.max(np.abs(uio)), rel=1e-12)
