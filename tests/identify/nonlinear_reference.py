"""The in-memory fit of the nonlinear models (the code before issue 20's streaming passes), kept
as the tests' reference: every filtered row of the log held, ``xs`` and ``omega`` by variable
projection (a 25-point log-spaced scan of ``xs`` and golden section; the whole ``omega`` grid
of :mod:`servo_cli.identify.ripple` and golden section; ``xs``, ``omega``, ``xs``), the final
fit on the rows, and the nonlinear covariance from the Jacobian rows (central differences of
the prediction in ``xs``/``omega``) in a block sandwich.

With both ``xs`` and ``omega`` the code before stopped after ``xs``, ``omega``, ``xs``, which is
not the joint minimum of the residual (on the simulated axis its RSS is 3 % above it, omega
3 standard errors away); ``converge=True`` (the default) goes on alternating golden sections
(``omega`` within a grid step, ``log xs`` within a scan step, to 1e-9) until neither moves."""
from __future__ import annotations

import math

import numpy as np

from servo_cli.identify import ripple as ripple_mod
from servo_cli.identify.identify import IdentifyOptions, _fit_stribeck, _read, _Signals, _sums_from_signals
from servo_cli.identify.models import FrictionModel, named_parameters
from servo_cli.identify.regression import BlockSums, solve


def _predict(X: np.ndarray, theta: np.ndarray) -> np.ndarray:
    return np.einsum("ij,j->i", X, theta)


def _nl(model: FrictionModel) -> dict:
    return {"stribeck_velocity": model.stribeck_velocity, "ripple_omega": model.ripple_omega}


def nonlinear_cov(model: FrictionModel, sig, k, dt, block, theta: np.ndarray) -> tuple[np.ndarray, dict]:
    """Block sandwich covariance of (theta, xs, omega) from the Jacobian rows of the prediction."""
    _, X = _sums_from_signals(model, sig, k, dt, block)
    parts = [X]
    names = []
    for name in ("stribeck_velocity", "ripple_omega"):
        value = getattr(model, name)
        if value is None:
            continue
        h = 1e-4 * value
        up = FrictionModel(model.kind, **{**_nl(model), name: value + h})
        dn = FrictionModel(model.kind, **{**_nl(model), name: value - h})
        d = (_predict(_sums_from_signals(up, sig, k, dt, block)[1], theta)
             - _predict(_sums_from_signals(dn, sig, k, dt, block)[1], theta)) / (2 * h)
        parts.append(d)
        names.append(name)
    e = sig.uf - _predict(X, theta)
    sums = BlockSums(X.shape[1] + len(names))
    sums.add_rows(sig.time, block, parts, e, sig.used)
    A = sums.totals()[0]
    Ainv = np.linalg.pinv(A, hermitian=True)
    meat = sums.meat(np.zeros(A.shape[0]))
    G = sums.blocks
    cov = (G / (G - 1) if G > 1 else math.inf) * (Ainv @ meat @ Ainv)
    p = X.shape[1]
    return cov[:p, :p], {name: float(cov[p + i, p + i]) for i, name in enumerate(names)}


def _golden(f, lo: float, hi: float, tol: float) -> float:
    g = (math.sqrt(5) - 1) / 2
    a, b = lo, hi
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    while b - a > tol:
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
    return 0.5 * (a + b)


def rss_at(model: FrictionModel, sig, k, dt, block) -> float:
    return solve(_sums_from_signals(model, sig, k, dt, block, design=False)[0]).rss


def _alternate(model: FrictionModel, sig, k, dt, block, speeds, rounds: int = 50) -> FrictionModel:
    """Alternating golden sections of log xs and omega until neither moves (1e-9)."""
    x = sig.position[sig.used]
    om_step = 2 * math.pi / float(np.ptp(x)) / 4
    lx_step = (math.log(max(speeds[1], 4 * speeds[0])) - math.log(2 * speeds[0])) / 24
    lx, om = math.log(model.stribeck_velocity), model.ripple_omega
    for _ in range(rounds):
        om1 = _golden(lambda w: rss_at(FrictionModel("stribeck", math.exp(lx), w), sig, k, dt, block),
                      om - om_step, om + om_step, 1e-9 * om)
        lx1 = _golden(lambda u: rss_at(FrictionModel("stribeck", math.exp(u), om1), sig, k, dt, block),
                      lx - lx_step, lx + lx_step, 1e-9)
        done = abs(om1 - om) < 1e-8 * om and abs(lx1 - lx) < 1e-8
        lx, om = lx1, om1
        if done:
            break
    return FrictionModel("stribeck", math.exp(lx), om)


def identify_in_memory(path, options: IdentifyOptions, converge: bool = True):
    """Named parameters, standard errors, the model and the fit (relative force error, residual
    rms) of the nonlinear model of ``options``, in memory."""
    start_kind = "coulomb" if options.friction == "stribeck" else options.friction
    rd, _ = _read(str(path), FrictionModel(start_kind), options, keep=True, required=True)
    sig = _Signals.concat(rd.rows)
    k, dt, block = rd.k, rd.dt, rd.block
    speeds = (rd.min_speed, rd.max_speed)
    model = FrictionModel(start_kind)
    if options.friction == "stribeck":
        model = _fit_stribeck(FrictionModel("stribeck", 0.1), sig, k, dt, block, speeds)
    if options.ripple:
        omega = ripple_mod.find_omega(model, sig, k, dt, block, options.ripple_omega_range, _sums_from_signals)
        model = FrictionModel(model.kind, model.stribeck_velocity, omega)
        if model.kind == "stribeck":
            model = _fit_stribeck(model, sig, k, dt, block, speeds)
            if converge:
                model = _alternate(model, sig, k, dt, block, speeds)
    fit = solve(_sums_from_signals(model, sig, k, dt, block, design=False)[0])
    cov, nl_var = nonlinear_cov(model, sig, k, dt, block, fit.theta)
    values, errors = named_parameters(model, fit.theta, cov, nl_var)
    return values, errors, model, fit
