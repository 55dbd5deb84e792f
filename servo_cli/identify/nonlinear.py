"""The nonlinear models (``--friction stribeck``: ``xs``; ``--ripple``: ``omega``) in a bounded
number of passes over the log, memory flat in its length (docs/identify.md, "Memory and speed").

For fixed ``xs`` and ``omega`` the model is linear (variable projection); the passes, each a
read of the log through the identification's reader (:func:`servo_cli.identify.identify._read`:
the replay pipeline, :class:`~servo_cli.identify.filters.SignalFilters`), hold block sums only:

1. the linear model without the nonlinear columns (``coulomb`` for ``stribeck``), and the
   statistics that set the grids: the travel of the used rows and a histogram of their speed
   (log-spaced, ``SPEED_BINS_PER_DECADE`` bins a decade: the median and the 99th percentile
   to 0.23 %). The first ``KEEP_LIMIT`` rows from the first used one (the *head*) are kept;
   on them the in-memory search of before runs (a 25-point log-spaced scan of ``xs`` over
   ``[2 min_speed, max |v|]`` and golden section; the ``omega`` scan of
   :mod:`.ripple` over the whole-log grid and golden section; with both ``xs``, ``omega``,
   ``xs``): the coarse estimate ``(xs_h, omega_h)``.
2. A local grid on the whole log around it: ``LOCAL_XS`` values of ``log xs`` over
   +-``LOCAL_WIDTH`` coarse steps (of the 25-point scan), ``LOCAL_OMEGA`` values of ``omega``
   over +-``LOCAL_WIDTH`` steps of the ripple grid (``pi / (2 travel)``). The columns of every
   grid value are filtered side by side in C++ (``_core.NonlinearScan``, chain states carried
   across chunks) and only the sums of the refits are held: ``X0^T S_i``, ``S_i^T S_i``,
   ``S_i^T y``, the same for the ripple pairs ``R_j``, and, with both, ``S_i^T R_j`` on the
   cross through the head's point (``xs`` scanned at ``omega_h``, ``omega`` at ``xs_h``). The
   residual sum of squares on the grid, its minimum along each line refined by a parabola
   through its neighbours: ``(xs_2, omega_2)``.
3. The final fit from ``(xs_2, omega_2)``: one pass with the model's columns ``X`` there (the
   identification's filters) and the derivative columns of the nonlinear ones, first ``D``
   (``dS/dxs``, ``dR/domega``) and second ``D2`` (analytic derivatives of the columns'
   interval means, ``NonlinearScan(derivatives=True, second=True)``), in per-block sums
   (:class:`~servo_cli.identify.regression.BlockSums`). With ``theta`` of X alone (exact at
   the point), the Jacobian of the prediction is ``J = D T(theta)`` (``theta_exc dS/dxs``,
   ``theta_c dR_sin/domega + theta_s dR_cos/domega``): its sums are the transformed ones.
   The step of ``(theta, xs, omega)`` is Newton's (the Gauss-Newton matrix of ``[X, J]`` less
   the residual's products with the second derivatives of the prediction, from the same
   sums; Gauss-Newton if that is not positive definite); the result is the stepped point, the
   covariance the block sandwich of ``[X, J]`` about its Gauss-Newton solution (the in-memory
   fit's, tests/identify/nonlinear_reference.py, from block sums). When the step exceeds
   ``NEWTON_TOLERANCE`` standard errors (``GN_TOLERANCE`` for a Gauss-Newton step), a 4th pass
   repeats step 3 from the stepped point. Newton converges quadratically: on the simulated
   logs a first step of 9 standard errors leaves 0.01, the next 1e-8.

The columns' per-sample intervals: ``Rows.intervals`` when the filters give them (irregularly
sampled logs, filtered per interval), else the fixed sample time.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np

from servo_cli import _core
from servo_cli.common.errors import ServoCliError
from servo_cli.identify import ripple as ripple_mod
from servo_cli.identify.filters import SPEED_BINS_PER_DECADE, VELOCITY_K_SAMPLES, WARMUP_K, Rows, SignalFilters
from servo_cli.identify.filters import SpeedHistogram as _SpeedHistogram
from servo_cli.identify.identify import (KEEP_LIMIT, IdentifyOptions, _check_log, _fit_stribeck, _read, _Reader,
                                         _Signals, _sums_from_signals, position_force_terms)
from servo_cli.identify.models import FrictionModel
from servo_cli.identify.regression import BlockSums, Fit, _estimate, condition_number

#: Points of the coarse log-spaced xs scan on the head (as the in-memory search).
STRIBECK_GRID = 25
#: Points of the local grids on the whole log (pass 2).
LOCAL_XS = 9
LOCAL_OMEGA = 17
#: Half-width of the local grids, in steps of the coarse grids.
LOCAL_WIDTH = 2.0
#: A Newton step below this share of the standard error ends the refinement (the error left
#: is of the order of the step squared over the basin's width: ~1e-3 of it); a Gauss-Newton
#: step (when Newton's matrix is not positive definite), below GN_TOLERANCE (linear rate).
NEWTON_TOLERANCE = 1.0
GN_TOLERANCE = 0.01
#: Passes of step 3 at most (the second only when the first's step is not negligible).
MAX_FINAL_PASSES = 2


class _PassReader(_Reader):
    """The identification's reader with a consumer of every :class:`Rows` (after its sums)."""

    def __init__(self, model: FrictionModel, options: IdentifyOptions, keep: bool, required: bool,
                 consumer: Callable[["_PassReader", Rows], None], own_sums: bool = True, **kw) -> None:
        super().__init__(model, options, keep, required, **kw)
        self.consumer, self.own_sums = consumer, own_sums

    def _feed(self, rows: Rows | None) -> None:
        if self.own_sums:
            super()._feed(rows)
        if rows is not None and len(rows.time):
            self.consumer(self, rows)


def _head_search(base: FrictionModel, sig: _Signals, k, dt, block, speeds, grid, stribeck: bool,
                 ripple: bool) -> FrictionModel:
    """The nonlinear parameters on signals in memory (the head): ``xs`` by a 25-point log-spaced
    scan and golden section, ``omega`` by the ripple scan over ``grid`` and golden section,
    then ``xs`` again with the ripple in."""
    model = base
    if stribeck:
        model = _fit_stribeck(dataclasses.replace(base, kind="stribeck", stribeck_velocity=0.1), sig, k, dt, block,
                              speeds)
    if ripple:
        scan = ripple_mod._Scan(model, sig, k, dt, block, _sums_from_signals)
        model = dataclasses.replace(model, ripple_omega=ripple_mod._search(scan, grid))
        del scan
        if stribeck:
            model = _fit_stribeck(model, sig, k, dt, block, speeds)
    return model


def _head_signals(rd: _Reader, base: FrictionModel, options: IdentifyOptions, k: float, dt: float,
                  **filters) -> _Signals:
    """The head's samples (``rd.raw_head``) through the identification's filters with other
    settings (``filters``: SignalFilters' keywords), as signals in memory."""
    f = SignalFilters(base, k=k, dt=dt, min_speed=options.min_speed, max_low_weight=options.max_low_weight, **filters)
    rows = []
    for time, x, u, restart in rd.raw_head:
        if restart:
            f.restart()
        r = f.push(time, x, u)
        if r is not None and len(r.time):
            rows.append(r)
    return _Signals.concat(rows)


def _head_refits(rd: _Reader, base: FrictionModel, options: IdentifyOptions, k, dt, block, speeds, grid,
                 stribeck: bool, ripple: bool) -> dict:
    """The systematic part's refits for the nonlinear models (servo_cli/identify/uncertainty.py),
    on the log's head (its first KEEP_LIMIT samples), each the whole fit (the nonlinear
    parameters searched again, then the linear ones): with every filter at 2 k, with the
    velocity estimate at 2 k_v, on the stricter selection; and the same fit with the filters of
    the identification (``base``), which the refits are compared with. Named parameters and
    their standard errors each (the nonlinear parameters' NaN: held in the linear part's
    sandwich); a refit whose head has too few used rows is left out (None)."""
    from servo_cli.identify.models import named_parameters
    from servo_cli.identify.regression import solve
    from servo_cli.identify.uncertainty import STRICT_SPEED_FACTOR, STRICT_WEIGHT_DIVISOR

    strict = (STRICT_SPEED_FACTOR * options.min_speed, options.max_low_weight / STRICT_WEIGHT_DIVISOR)
    variants = {"base": (k, {}), "k": (2 * k, {}), "velocity": (k, {"velocity_samples": 2 * VELOCITY_K_SAMPLES}),
                "selection": (k, {"strict": strict})}
    need = 10 * (len(base.column_names()) + 3)
    out: dict = {}
    for name, (kk, kw) in variants.items():
        sig = _head_signals(rd, base, options, kk, dt, **kw)
        if name == "selection" and sig.used_strict is not None:
            sig = dataclasses.replace(sig, used=sig.used_strict)
        if int(sig.used.sum()) < need:
            out[name] = None
            continue
        model = _head_search(base, sig, kk, dt, block, speeds, grid, stribeck, ripple)
        sums = _sums_from_signals(model, sig, kk, dt, block, design=False)[0]
        if sums.blocks < 4:
            out[name] = None
            continue
        f = solve(sums)
        out[name] = None if f.rank_deficient else named_parameters(model, f.theta, f.cov, {})
    return out


def row_intervals(rows: Rows) -> np.ndarray | None:
    """The interval ending at each row [s] when the filters discretise per interval
    (``Rows.intervals``), else ``None`` (the fixed sample time)."""
    return getattr(rows, "intervals", None)


def _base_design(model: FrictionModel, rows: Rows) -> np.ndarray:
    base = [rows.acc] + ([rows.vel] if model.has_velocity_column else [])
    return np.column_stack(base + [rows.columns])


class _Head:
    """The first ``KEEP_LIMIT`` rows from the first chunk with a used row (the coarse search's
    data); a head that starts inside a segment restarts there, its first ``8 k`` unused."""

    def __init__(self, limit: int) -> None:
        self.limit, self.rows, self.kept = limit, [], 0

    def add(self, rd: _Reader, rows: Rows) -> None:
        if self.kept >= self.limit or (not self.rows and not rows.used.any()):
            return
        rows = rows.head(self.limit - self.kept)
        if not self.rows and not rows.restart:
            used = rows.used.copy()
            used[:int(np.ceil(WARMUP_K * rd.k / rd.dt))] = False
            rows = dataclasses.replace(rows, used=used, restart=True,
                                       used_strict=None if rows.used_strict is None
                                       else rows.used_strict & used)
        self.rows.append(rows)
        self.kept += len(rows.time)


def fit(path: str, options: IdentifyOptions, on_progress: Callable[[float], None] | None = None):
    """Fits the nonlinear model of ``options`` from the log ``path`` in passes (module notes).

    Returns ``(reader, replayed, model, fit, cov, nonlinear_var, info)``: the first pass's
    reader (its ``rows``: the residual-periodicity check's head, or every row with
    ``options.keep_signals``) and replay result, the model with ``xs``/``omega`` fitted, the
    fit (theta at them, after the last Newton step), the covariance of ``theta`` and the
    variances of the nonlinear parameters (the Jacobian sandwich), and ``info`` (passes, the
    head's estimate, the grids, the last step, ``warnings``)."""
    start_kind = "coulomb" if options.friction == "stribeck" else options.friction
    base = FrictionModel(start_kind, position_force=position_force_terms(options))
    stribeck, ripple = options.friction == "stribeck", options.ripple
    total = 4.0

    def progress(i: int):
        if on_progress is None:
            return None
        return lambda f: on_progress(min((i + f) / total, 1.0))

    # Pass 1: the linear base model, the grids' statistics, the head.
    stats, head = _SpeedHistogram(), _Head(KEEP_LIMIT)

    def first(rd: _Reader, rows: Rows) -> None:
        stats.add(rows)
        head.add(rd, rows)

    # k from the log's head (when --k is not given), the stricter selection's weights in the rows
    rd = _PassReader(base, options, keep=True, required=options.keep_signals, consumer=first, choose=True, strict=True)
    rd.raw_limit = KEEP_LIMIT  # the head's samples, for the refits of the systematic part
    rd, replayed = _read(path, base, options, keep=True, on_progress=progress(0), reader=rd)
    _check_log(path, rd, options)
    k, dt, block = rd.k, rd.dt, rd.block
    options = dataclasses.replace(options, k=k, min_speed=rd.min_speed)  # the later passes at pass 1's k, min_speed
    info: dict = {"passes": 1}

    # The coarse search on the head (in memory, as before on the whole log).
    hsig = _Signals.concat(head.rows)
    head.rows = []
    if int(hsig.used.sum()) < 10 * (len(base.column_names()) + 3):
        raise ServoCliError(f"{path}: too few usable samples at the start of the log to search the nonlinear "
                            f"parameters ({int(hsig.used.sum())} in the first {len(hsig.time)} rows)")
    speeds = (options.min_speed, rd.max_speed)
    xs_lo, xs_hi = math.log(2 * speeds[0]), math.log(max(speeds[1], 4 * speeds[0]))
    xs_step = (xs_hi - xs_lo) / (STRIBECK_GRID - 1)
    travel = stats.travel
    v50, v99 = stats.percentile(50), stats.percentile(99)
    grid = ripple_mod.omega_grid_from(travel, v50, v99, dt, k, options.ripple_omega_range) if ripple else None
    if ripple and len(grid) < 2:
        raise ServoCliError("--ripple: the motion covers too little travel to find a spatial frequency")
    model = _head_search(base, hsig, k, dt, block, speeds, grid, stribeck, ripple)
    del hsig
    info["head_refits"] = _head_refits(rd, base, options, k, dt, block, speeds, grid, stribeck, ripple)
    rd.raw_head = []
    info["head"] = {"stribeck_velocity": model.stribeck_velocity, "ripple_omega": model.ripple_omega}
    info["grid_statistics"] = {"travel": travel, "v50": v50, "v99": v99}
    info["stats"] = stats

    # Pass 2: the local grids on the whole log.
    xs_grid = (np.exp(math.log(model.stribeck_velocity) + np.linspace(-LOCAL_WIDTH, LOCAL_WIDTH, LOCAL_XS) * xs_step)
               if stribeck else np.empty(0))
    om_step = 2 * math.pi / travel / 4 if ripple else 0.0
    om_grid = (model.ripple_omega + np.linspace(-LOCAL_WIDTH, LOCAL_WIDTH, LOCAL_OMEGA) * om_step
               if ripple else np.empty(0))
    if ripple:
        om_grid = om_grid[om_grid > 0]
    p0 = len(base.column_names())
    both = stribeck and ripple  # a cross through the head's point, not the whole 2-D grid
    scan2 = _core.NonlinearScan(k, dt, p0, list(xs_grid), float(om_grid[0]) if ripple else 0.0,
                                float(om_grid[1] - om_grid[0]) if len(om_grid) > 1 else 0.0, len(om_grid),
                                False, both)

    def second(rd2: _Reader, rows: Rows) -> None:
        scan2.push(rows.position, rows.velocity, bool(rows.restart), np.asarray(rows.used, np.uint8),
                   _base_design(base, rows), rows.uf, row_intervals(rows), False)

    rd2, _ = _read(path, base, options, keep=False, on_progress=progress(1),
                   reader=_PassReader(base, options, keep=False, required=False, consumer=second))
    info["passes"] = 2
    A0, b0, yty = rd2.sums.totals()
    rss = _grid_rss(A0, b0, yty, scan2.sums(), len(xs_grid), len(om_grid))[0]
    ic, jc = (len(xs_grid) // 2, len(om_grid) // 2) if both else (0, 0)
    i = int(np.argmin(rss[:, jc]))
    j = int(np.argmin(rss[ic, :]))
    xs2 = math.exp(_parabola(np.log(xs_grid), rss[:, jc], i)) if stribeck else None
    om2 = _parabola(om_grid, rss[ic, :], j) if ripple else None
    model = FrictionModel(options.friction, xs2, om2, base.position_force)
    edge = [name for name, on, at, size in (("stribeck_velocity", stribeck, i, len(xs_grid)),
                                            ("ripple_omega", ripple, j, len(om_grid))) if on and at in (0, size - 1)]
    info["grid"] = {"stribeck_velocity": [float(xs_grid[0]), float(xs_grid[-1])] if stribeck else None,
                    "ripple_omega": [float(om_grid[0]), float(om_grid[-1])] if ripple else None, "at_edge": edge}
    info["warnings"] = [f"{name}: the whole log's best value is at the edge of the local grid around the estimate "
                        f"from the log's start (is the start representative?): the fit is the minimum nearest it"
                        for name in edge]

    # Pass 3 (and 4): the sums at the refined point with the derivative columns, a Newton step
    # (within a trust region of the local grid's half-width: xs by at most a factor
    # exp(LOCAL_WIDTH xs_step), omega by LOCAL_WIDTH om_step; a limited step asks for a pass more).
    for final in range(MAX_FINAL_PASSES):
        fit_, cov, nl_var, step, newton = _final_pass(path, options, model, progress(2 + final))
        info["passes"] += 1
        info["step"] = dict(step)
        info["newton"] = newton
        limited = False
        xs_new = om_new = None
        if stribeck:
            xs = model.stribeck_velocity
            lo, hi = xs * math.exp(-LOCAL_WIDTH * xs_step), xs * math.exp(LOCAL_WIDTH * xs_step)
            xs_new = min(max(xs + step["stribeck_velocity"], lo), hi)
            limited |= xs_new != xs + step["stribeck_velocity"]
        if ripple:
            om = model.ripple_omega
            om_new = min(max(om + step["ripple_omega"], om - LOCAL_WIDTH * om_step), om + LOCAL_WIDTH * om_step)
            limited |= om_new != om + step["ripple_omega"]
        model = dataclasses.replace(model, stribeck_velocity=xs_new, ripple_omega=om_new)
        tol = NEWTON_TOLERANCE if newton else GN_TOLERANCE
        converged = not limited and all(abs(step[n]) <= tol * math.sqrt(nl_var[n]) for n in step if nl_var[n] > 0)
        if converged:
            break
    if not converged and (limited or not newton):
        info["warnings"].append(
            f"the nonlinear parameters did not converge in {info['passes']} passes (last step: "
            + ", ".join(f"{n} {v:.3g}" for n, v in step.items())
            + ("; limited to the local grid" if limited else "; Gauss-Newton") + "): the fit is approximate")
    if on_progress is not None:
        on_progress(1.0)
    return rd, replayed, model, fit_, cov, nl_var, info


def _parabola(grid: np.ndarray, values: np.ndarray, i: int) -> float:
    """The minimum of the parabola through the grid's point ``i`` and its neighbours (within
    half a step of it; the point itself at an edge)."""
    if not 0 < i < len(grid) - 1:
        return float(grid[i])
    f0, f1, f2 = values[i - 1], values[i], values[i + 1]
    den = f0 - 2 * f1 + f2
    if not den > 0:
        return float(grid[i])
    off = min(max(0.5 * (f0 - f2) / den, -0.5), 0.5)
    h = 0.5 * (grid[i + 1] - grid[i - 1])
    return float(grid[i] + off * h)


def _grid_rss(A0, b0, yty, sums: dict, ns: int, no: int) -> tuple[np.ndarray, np.ndarray]:
    """RSS (ns', no') and solutions (ns', no', P) of the refits of ``[X0, S_i, R_j]`` on the
    grid (ns' = max(ns, 1), no' = max(no, 1); without S or R, no such column), columns in the
    order X0, S, (R sin, R cos), the least squares of ``_estimate`` (scaled, minimum norm)."""
    p = len(b0)
    P = p + (1 if ns else 0) + (2 if no else 0)
    I, J = max(ns, 1), max(no, 1)
    A = np.zeros((I, J, P, P))
    b = np.zeros((I, J, P))
    A[:, :, :p, :p] = A0
    b[:, :, :p] = b0
    col = p
    if ns:
        XS = sums["xs"]
        A[:, :, :p, col] = XS[:, None, :]
        A[:, :, col, :p] = XS[:, None, :]
        A[:, :, col, col] = sums["ss"][:, None]
        b[:, :, col] = sums["sy"][:, None]
        cs, col = col, col + 1
    if no:
        XR = sums["xr"]  # (no, p, 2)
        A[:, :, :p, col:col + 2] = XR[None]
        A[:, :, col:col + 2, :p] = np.swapaxes(XR, 1, 2)[None]
        rr = sums["rr"]
        RR = np.stack([rr[:, [0, 1]], rr[:, [1, 2]]], axis=1)
        A[:, :, col:col + 2, col:col + 2] = RR[None]
        b[:, :, col:col + 2] = sums["ry"][None]
        if ns:
            A[:, :, cs, col:col + 2] = sums["sr"]
            A[:, :, col:col + 2, cs] = sums["sr"]
    scale = np.sqrt(np.einsum("...ii->...i", A))
    scale[scale == 0] = 1.0
    An = A / (scale[..., :, None] * scale[..., None, :])
    pinv = np.linalg.pinv(An, rcond=1e-12, hermitian=True)
    sol = np.einsum("...ij,...j->...i", pinv, b / scale) / scale
    rss = yty - 2 * np.einsum("...i,...i->...", sol, b) + np.einsum("...i,...ij,...j->...", sol, A, sol)
    return rss, sol


def _final_pass(path: str, options: IdentifyOptions, model: FrictionModel, on_progress):
    """One pass at ``model``: the block sums of ``[X, D, D2]`` (D: the derivative columns
    dS/dxs, dR_sin/domega, dR_cos/domega; D2 the second derivatives). With ``theta`` of X alone
    (exact at the model) the Jacobian of the prediction is ``J = D T(theta)``, whose sums are the
    transformed ones (``W^T A W``, ``W^T b``, the meat ``W^T meat(W z) W``, ``W = diag(I, T)``).
    The step is Newton's on ``||y - X(nu) theta||^2`` in ``(theta, nu)``: the Gauss-Newton
    matrix of ``[X, J]`` less the residual's products with the second derivatives of the
    prediction (``r^T D`` for theta and nu, ``r^T D2 T`` for nu twice), from the same sums;
    Gauss-Newton when that is not positive definite. Returns the fit at the stepped point
    (theta), the covariance of theta (the Gauss-Newton sandwich), the nonlinear parameters'
    variances, the step and whether it was Newton's."""
    names = model.column_names()
    idx = {n: i for i, n in enumerate(names)}
    stribeck, ripple = model.kind == "stribeck", model.ripple_omega is not None
    nl = (["stribeck_velocity"] if stribeck else []) + (["ripple_omega"] if ripple else [])
    q = (1 if stribeck else 0) + (2 if ripple else 0)
    m = len(nl)
    state: dict = {}
    p = len(names)
    sums = BlockSums(p + 2 * q)

    def consume(rd: _Reader, rows: Rows) -> None:
        if "scan" not in state:
            state["scan"] = _core.NonlinearScan(rd.k, rd.dt, 0, [model.stribeck_velocity] if stribeck else [],
                                                float(model.ripple_omega) if ripple else 0.0, 0.0,
                                                1 if ripple else 0, True, False, True)
        D = state["scan"].push(rows.position, rows.velocity, bool(rows.restart), None, None, None,
                               row_intervals(rows), True)
        base = [rows.acc] + ([rows.vel] if model.has_velocity_column else [])
        sums.add_rows(rows.time, rd.block, base + [rows.columns, D], rows.uf, rows.used)

    _read(path, model, options, keep=False, on_progress=on_progress,
          reader=_PassReader(model, options, keep=False, required=False, consumer=consume, own_sums=False))
    A, b, yty = sums.totals()
    AX = A[:p, :p]
    cond = condition_number(AX)
    theta = _estimate(AX, b[:p])[0]
    # (coefficient, derivative column, nonlinear parameter) of the prediction's nonlinear terms
    pairs = []
    if stribeck:
        pairs.append((idx["stribeck_excess"], 0, 0))
    if ripple:
        c = 1 if stribeck else 0
        pairs += [(idx["ripple_cos"], c, m - 1), (idx["ripple_sin"], c + 1, m - 1)]  # sin column: cos coefficient
    W = np.zeros((p + q, p + m))
    W[:p, :p] = np.eye(p)
    for k, col, l in pairs:
        W[p + col, p + l] = theta[k]
    P = slice(0, p + q)
    Aj, bj = W.T @ A[P, P] @ W, W.T @ b[P]
    r_d = b[p:p + q] - A[p:p + q, :p] @ theta  # r^T D
    r_d2 = b[p + q:] - A[p + q:, :p] @ theta  # r^T D2
    H = Aj.copy()
    for k, col, l in pairs:
        H[k, p + l] -= r_d[col]
        H[p + l, k] -= r_d[col]
        H[p + l, p + l] -= theta[k] * r_d2[col]
    z0 = np.concatenate([theta, np.zeros(m)])
    g = bj - Aj @ z0  # [X J]^T r
    scale = np.sqrt(np.diag(Aj))
    scale[scale == 0] = 1.0
    Hn = H / np.outer(scale, scale)
    newton = bool(np.all(np.isfinite(Hn))) and float(np.linalg.eigvalsh(Hn)[0]) > 1e-12 * float(np.max(np.abs(Hn)))
    z_gn, Ainv = _estimate(Aj, bj)
    if newton:
        delta = np.linalg.solve(Hn, g / scale) / scale
        z = z0 + delta
        # the RSS at the stepped point to second order: RSS(z0) - g^T delta (Newton's model;
        # Gauss-Newton's linearised RSS misses the residual's curvature, which is what makes
        # its steps short on a large residual)
        rss = float(yty - 2 * theta @ b[:p] + theta @ AX @ theta) - float(g @ delta)
    else:
        z = z_gn
        rss = float(yty - 2 * z_gn @ bj + z_gn @ Aj @ z_gn)
    # The sandwich: about the Gauss-Newton solution of [X, J] (its scores sum to zero, as the
    # exact residual's at the minimum; Newton's linearised residual's do not).
    G = sums.blocks
    factor = G / (G - 1) if G > 1 else math.inf
    Wf = np.zeros((p + 2 * q, p + m))
    Wf[:p + q] = W
    cov_full = factor * (Ainv @ (Wf.T @ sums.meat(Wf @ z_gn) @ Wf) @ Ainv)
    fit_ = Fit(theta=z[:p], cov=cov_full[:p, :p], rss=rss, yty=yty, samples=sums.samples, blocks=G, condition=cond,
               rank_deficient=not np.isfinite(cond) or cond > 1e8)
    nl_var = {n: float(cov_full[p + i, p + i]) for i, n in enumerate(nl)}
    step = {n: float(z[p + i]) for i, n in enumerate(nl)}
    return fit_, cov_full[:p, :p], nl_var, step, newton
