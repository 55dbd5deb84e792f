"""_core.OnlineIdentifier (cpp/include/servo_uio/online_identifier.hpp) against offline identify and
against the forgetting's theory.

- On a log of the independent closed-form simulator (exact_axis: Coulomb friction with sticking,
  a PD loop, a 0.1 um encoder), the final online estimates are within 2 % (b) and 3 % (a, the
  Coulomb level) of offline ``identify`` with the same friction model and the same k.
- A payload change (b +30 %) on a closed-form axis (a sum of sines, the voltage from the model at
  each interval's midpoint): the estimate of b tracks; the time to come within 5 % matches the
  exponential-forgetting prediction lambda^n = 0.05 b_new / (0.3 b_old) (old rows' weight
  fraction lambda^n under uniform excitation).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import exact_axis
from servo_cli import _core
from servo_cli.identify.identify import IdentifyOptions, identify


@pytest.fixture(scope="module")
def exact_log(tmp_path_factory):
    run = exact_axis.simulate(exact_axis.Axis(), dt=1e-3, duration=20.0, resolution=1e-7)
    path = tmp_path_factory.mktemp("online") / "exact.mcap"
    exact_axis.write(path, run, sample_time=1e-3)
    return path, run


@pytest.mark.parametrize("forgetting", [1.0, 0.9999])
def test_final_estimates_match_offline_identify(exact_log, forgetting):
    path, run = exact_log
    offline = identify(path, IdentifyOptions(friction="coulomb"))
    online = _core.OnlineIdentifier(k=offline.k, dt=offline.dt, forgetting=forgetting, min_speed=offline.min_speed)
    r = online.run(run.position, run.voltage)
    p, q = r["parameters"], offline.parameters
    assert set(p) == {"b", "a", "friction_coulomb", "offset"}
    assert r["excited"]
    assert abs(p["b"] / q["b"] - 1) < 0.02
    assert abs(p["a"] / q["a"] - 1) < 0.03
    assert abs(p["friction_coulomb"] / q["friction_coulomb"] - 1) < 0.03
    assert abs(p["offset"] - q["offset"]) < 0.03 * q["friction_coulomb"]
    # against the truth too (the simulator's parameters)
    truth = exact_axis.truth(exact_axis.Axis())
    assert abs(p["b"] / truth["b"] - 1) < 0.02
    assert abs(p["a"] / truth["a"] - 1) < 0.03
    # standard errors: positive and small against the values
    for name, se in r["stderr"].items():
        assert 0 < se < 0.05 * abs(q["friction_coulomb"] if name == "offset" else q[name])


def test_state_carries_over_chunks_and_traces(exact_log):
    _, run = exact_log
    whole = _core.OnlineIdentifier(k=1e-2, dt=1e-3).run(run.position, run.voltage, traces=True)
    chunked = _core.OnlineIdentifier(k=1e-2, dt=1e-3)
    h = len(run.position) // 3
    chunked.run(run.position[:h], run.voltage[:h])
    last = chunked.run(run.position[h:], run.voltage[h:])
    assert last["parameters"] == whole["parameters"]
    t = whole["traces"]
    assert t["names"] == ["b", "a", "friction_coulomb", "offset"]
    assert t["parameters"].shape == (len(run.position), 4)
    assert list(t["parameters"][-1]) == [whole["parameters"][n] for n in t["names"]]
    # per-interval run on a regular clock equals the nominal one (to rounding)
    dt = np.full(len(run.position), 1e-3)
    per = _core.OnlineIdentifier(k=1e-2, dt=1e-3).run(run.position, run.voltage, dt=dt)
    for n, v in whole["parameters"].items():
        assert per["parameters"][n] == pytest.approx(v, rel=1e-9)


def test_bad_parameters_and_intervals():
    with pytest.raises(ValueError, match="forgetting"):
        _core.OnlineIdentifier(k=1e-2, dt=1e-3, forgetting=1.5)
    with pytest.raises(ValueError, match="friction"):
        _core.OnlineIdentifier(k=1e-2, dt=1e-3, friction="stribeck")
    with pytest.raises(ValueError, match="offset"):
        _core.OnlineIdentifier(k=1e-2, dt=1e-3, friction="asymmetric")
    with pytest.raises(ValueError, match="'k'"):
        _core.OnlineIdentifier(k=1e-4, dt=1e-3)
    oi = _core.OnlineIdentifier(k=1e-2, dt=1e-3)
    with pytest.raises(ValueError, match=r"dt\[2\]"):
        oi.run(np.zeros(4), np.zeros(4), dt=np.array([1e-3, 1e-3, 5e-3, 1e-3]))
    assert oi.updates == 0  # a refused run changes nothing


B, A, FC, OFFSET = 2.0, -3.0, 0.8, 0.2


def _payload_axis(dt, t_switch, duration, b_after):
    """x = a sum of sines (closed form); u_n applied over [t_n, t_n+1), the model at the midpoint."""
    c = np.array([0.05, 0.02, 0.008])
    w = 2 * math.pi * np.array([1.3, 3.1, 7.3])
    p = np.array([0.0, 0.7, 1.9])
    t = np.arange(int(round(duration / dt)) + 1) * dt
    x = np.sin(np.outer(t, w) + p) @ c
    tm = t + dt / 2
    v = np.cos(np.outer(tm, w) + p) @ (c * w)
    acc = -np.sin(np.outer(tm, w) + p) @ (c * w * w)
    b = np.where(tm < t_switch, B, b_after)
    u = b * acc - A * v + FC * np.sign(v) + OFFSET
    return t, x, u


def test_payload_change_tracked_as_the_forgetting_predicts():
    dt, t_switch, lam = 1e-4, 4.0, 0.9999
    b_after = 1.3 * B
    t, x, u = _payload_axis(dt, t_switch, 8.0, b_after)
    oi = _core.OnlineIdentifier(k=5e-3, dt=dt, forgetting=lam)
    r = oi.run(x, u, traces=True)
    b_hat = r["traces"]["parameters"][:, 0]
    before = t < t_switch
    assert abs(b_hat[before][-1] / B - 1) < 0.005  # converged before the change
    assert abs(r["parameters"]["b"] / b_after - 1) < 0.005  # and after it
    outside = np.abs(b_hat / b_after - 1) > 0.05
    last_outside = np.nonzero(outside)[0][-1]
    track = t[last_outside + 1] - t_switch
    # old rows' weight fraction lambda^n: b_hat ~ b_new - 0.3 b_old lambda^n
    predicted = math.log(0.05 * b_after / (0.3 * B)) / math.log(lam) * dt
    print(f"payload +30 %: b within 5 % after {track:.3f} s (predicted {predicted:.3f} s, lambda {lam}, dt {dt})")
    assert 0.85 * predicted < track < 1.15 * predicted


def _invoke(*args):
    import contextlib
    import io

    from servo_cli.cli.app import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def test_cli_replay_online_identify(exact_log):
    """``replay --online-identify``: the JSON record with identify's names, within 2 % / 3 % of
    offline identify; the printed estimates; bad options: one line, non-zero exit."""
    import json
    path, _ = exact_log
    offline = identify(path, IdentifyOptions(friction="coulomb")).parameters
    code, out, err = _invoke("replay", path, "--a", -12, "--b", 0.69, "--estimator", "uio", "--online-identify",
                             "--forgetting", 1, "--json", "-q")
    assert code == 0, err
    o = json.loads(out)["online_identification"]
    assert set(o["parameters"]) == set(o["stderr"]) == {"b", "a", "friction_coulomb", "offset"}
    assert o["forgetting"] == 1.0 and o["excited"]
    assert abs(o["parameters"]["b"] / offline["b"] - 1) < 0.02
    assert abs(o["parameters"]["a"] / offline["a"] - 1) < 0.03
    assert abs(o["parameters"]["friction_coulomb"] / offline["friction_coulomb"] - 1) < 0.03
    code, out, _ = _invoke("replay", path, "--a", -12, "--b", 0.69, "--estimator", "uio", "--online-identify", "-q")
    assert code == 0
    assert "online identification (friction coulomb, forgetting 0.9999" in out and "friction_coulomb" in out
    assert "k chosen from the log: k = " in out and "min_speed chosen from the log: --min-speed auto: " in out
    lines = {line.split()[0]: line.split() for line in out.splitlines() if " +- " in line}
    assert {name: words[4:] for name, words in lines.items()} == {  # each estimate with its unit
        "b": ["kg"], "a": ["N", "s/m"], "friction_coulomb": ["N"], "offset": ["N"]}
    code, out, _ = _invoke("replay", path, "--a", -12, "--b", 0.69, "--estimator", "uio", "--online-identify", "-q",
                           "--units", "rotary")
    assert code == 0 and " rad/s, " in out
    assert [line.split()[-2:] for line in out.splitlines() if line.split()[:1] == ["b"]] == [["kg", "m^2"]]
    for args, message in ((("--online-identify", "--forgetting", 2), "--forgetting 2: must be in (0, 1]"),
                          (("--forgetting", 0.9), "--forgetting needs --online-identify")):
        code, out, err = _invoke("replay", path, "--a", -12, "--b", 0.69, *args, "-q")
        assert code != 0 and message in err and "Traceback" not in err
        assert len(err.strip().splitlines()) == 1


def test_recursion_equals_weighted_batch_least_squares(exact_log):
    """The UD recursion against numpy: the same rows (the chains through _core.DoublePoleFilter,
    the delay, the selection re-done here), the exponentially weighted batch solution with the
    prior p0 I, theta = (sum lam^(N-i) phi phi^T + lam^N / p0 I)^-1 sum lam^(N-i) phi y."""
    _, run = exact_log
    x, u = run.position[:6000], run.voltage[:6000]
    k, dt, lam, p0, min_speed = 1e-2, 1e-3, 0.9995, 1e6, 1e-3
    r = _core.OnlineIdentifier(k=k, dt=dt, forgetting=lam, p0=p0, min_speed=min_speed, trace_bound=1e300).run(x, u)

    def chain(signal, kk, hold, seed):
        f = _core.DoublePoleFilter(kk, dt, hold=hold, columns=1)
        f.reset(np.array([seed]))
        h, sh, s2h = f.run(signal.reshape(-1, 1))
        return h[:, 0], sh[:, 0], s2h[:, 0]

    n = len(x)
    v = chain(x, dt, "linear", x[0])[1]
    hx, shx, s2hx = chain(x, k, "linear", x[0])
    held_u = np.concatenate(([u[0]], u[:-1]))  # held over the interval ending at each sample
    hu = chain(held_u, k, "zero", u[0])[0]
    # sample d's friction input: the velocity estimate at sample d+1 (read two samples later)
    sgn = np.concatenate(([0.0], np.sign(v[2:]), [0.0]))[:n]
    low = np.concatenate(([1.0], (np.abs(v[2:]) <= min_speed).astype(float), [1.0]))[:n]
    hs = chain(sgn, k, "zero", 0.0)[0]
    hlow = chain(low, k, "zero", 1.0)[0]
    # the row at sample n is that of d = n - 2 (n >= 3: d >= 1), used while |v_n| > min_speed and
    # H[low]_d <= 0.1
    idx = np.arange(3, n)
    d = idx - 2
    used = (np.abs(v[idx]) > min_speed) & (hlow[d] <= 0.1)
    d = d[used]
    phi = np.column_stack([s2hx[d], -shx[d], hs[d], np.ones(len(d))])
    # the offset column H[1]: at rest at 1 from the start
    y = hu[d]
    m = len(d)
    assert m == r["updates"]
    w = lam ** np.arange(m - 1, -1, -1)
    A = (phi * w[:, None]).T @ phi + lam ** m / p0 * np.eye(4)
    theta = np.linalg.solve(A, (phi * w[:, None]).T @ y)
    online = [r["parameters"][n] for n in ("b", "a", "friction_coulomb", "offset")]
    np.testing.assert_allclose(online, theta, rtol=1e-9)

    # sigma^2: the forgotten mean of the squared a-priori errors e_i = y_i - phi_i theta_{i-1},
    # weight w_i = lam w_{i-1} + 1; theta_{i-1} the batch solution of the rows before i; and the
    # standard errors sqrt(P_ii sigma^2) with P = A^-1.
    info, rhs = np.eye(4) / p0, np.zeros(4)
    errors = np.empty(m)
    for i in range(m):
        errors[i] = y[i] - phi[i] @ np.linalg.solve(info, rhs)
        info = lam * info + np.outer(phi[i], phi[i])
        rhs = lam * rhs + phi[i] * y[i]
    sigma2 = float(np.sum(w * errors ** 2) / np.sum(w))
    p_diag = np.diag(np.linalg.inv(A))
    se = [r["stderr"][n] for n in ("b", "a", "friction_coulomb", "offset")]
    np.testing.assert_allclose(se, np.sqrt(p_diag * sigma2), rtol=1e-7)

    # excited(): every P_ii below excited_ratio p0, at the boundary of the largest P_ii / p0
    ratio = float(np.max(p_diag)) / p0
    for factor, excited in ((1.25, True), (0.8, False)):
        q = _core.OnlineIdentifier(k=k, dt=dt, forgetting=lam, p0=p0, min_speed=min_speed, trace_bound=1e300,
                                   excited_ratio=factor * ratio).run(x, u)
        assert q["excited"] is excited, factor
