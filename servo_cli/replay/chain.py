"""The estimator chain of a replay: construction from the parameters, the documented defaults,
and the state carried across blocks (last position, velocity and voltage).

Defaults, for a log without the parameters (docs/replay.md): ``p = L = 1/k`` (the tie the sweep
uses: the ESO and NDO then have the UIO's bandwidth), ``smo_k = k``, and ``sigma`` derived from
the data (:func:`sigma_from_estimate`). ``a`` and ``b`` have no default (``servo-cli identify``
gives them).
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from servo_cli import _core
from servo_cli.common.errors import ServoCliError
from servo_cli.replay.timing import REQUIRED, split_long_intervals

ESTIMATORS = ("uio", "eso", "ndo", "smo")
#: sigma = SIGMA_MARGIN * max |F_hat| of a first UIO pass (the SMO needs sigma > sup |F|).
SIGMA_MARGIN = 1.5


def apply_defaults(params: dict, estimators: Sequence[str]) -> dict[str, float]:
    """Fills ``p``, ``L``, ``smo_k`` from ``k`` where the chosen estimators need them; returns
    what was assumed (sigma is derived later, from the data)."""
    assumed: dict[str, float] = {}
    k = params.get("k")
    for key, est in (("p", "eso"), ("L", "ndo")):
        if params.get(key) is None and est in estimators and k is not None and k > 0:
            params[key] = 1.0 / k
            assumed[key] = params[key]
    if params.get("smo_k") is None and k is not None:
        params["smo_k"] = k  # also for a servo-cli log: the SMO filter is the UIO's unless given
        if "smo" in estimators:
            assumed["smo_k"] = k
    return assumed


def needs_k(params: dict, estimators: Sequence[str]) -> bool:
    """Whether ``k`` is wanted: by the UIO, or as the default of ``p``, ``L`` or ``smo_k``."""
    return "uio" in estimators or any(est in estimators and params.get(key) is None
                                      for key, est in (("p", "eso"), ("L", "ndo"), ("smo_k", "smo")))


def check_required(params: dict, estimators: Sequence[str], path: str, *, sigma_derivable: bool) -> None:
    """Raises for a parameter an estimator needs and nothing gives, naming the option."""
    for est in estimators:
        for key in REQUIRED[est]:
            if params.get(key) is not None or (key == "sigma" and sigma_derivable):
                continue
            if key in ("a", "b"):
                hint = f"give --{key}, or --model FILE from `servo-cli identify` (no default for the plant)"
            elif key in ("p", "L", "smo_k"):
                hint = f"give --{key.replace('_', '-')} or --k (then {key} = {'k' if key == 'smo_k' else '1/k'} is assumed)"
            else:
                hint = f"give --{key}"
            raise ServoCliError(f"{path}: {est} needs {key}: {hint} (the log's metadata has none)")


def sigma_from_estimate(f_min: float, f_max: float) -> float:
    """sigma for the SMO from the range of a first UIO pass's estimate: SIGMA_MARGIN times
    the largest |F_hat| seen (sigma must exceed sup |F| for the sliding mode to hold)."""
    peak = max(abs(f_min), abs(f_max))
    if not np.isfinite(peak) or peak <= 0:
        raise ServoCliError("cannot derive sigma: the first UIO pass gave no finite non-zero estimate; give --sigma")
    return SIGMA_MARGIN * peak


def make_estimators(names: Sequence[str], params: dict, dt: float, uio_form: str) -> dict:
    a, b = params["a"], params["b"]
    out = {}
    for name in names:
        if name == "uio":
            cls = _core.UioPosition if uio_form == "position" else _core.Uio
            out[name] = cls(a=a, b=b, k=params["k"], dt=dt)
        elif name == "eso":
            out[name] = _core.Eso(a=a, b=b, p=params["p"], dt=dt)
        elif name == "ndo":
            out[name] = _core.Ndo(a=a, b=b, L=params["L"], dt=dt)
        elif name == "smo":
            try:
                out[name] = _core.Smo(a=a, b=b, sigma=params["sigma"], k=params["smo_k"], dt=dt)
            except ValueError as exc:  # the C++ names its filter constant 'k': here it is smo_k
                raise ValueError(str(exc).replace("'k'", "'smo_k' (--smo-k, default k)")) from None
        else:
            raise ServoCliError(f"unknown estimator {name!r}: choose from {', '.join(ESTIMATORS)} or all")
    return out


class EstimatorChain:
    """The estimators plus the state a replay carries across blocks: the last position (for
    the velocity difference), the last velocity (for splitting a long interval) and the last
    voltage (held over the next interval).

    With ``model_force`` (:class:`servo_cli.common.model_force.ModelForce`, ``replay
    --compensate-model``) the estimators are fed ``u' = u - F_model`` instead of the voltage
    ``u``, so that they estimate what the model does not explain. ``F_model`` is taken per
    interval, as the voltage is: for the interval ending at sample n (whose voltage is
    ``u[n-1]``), at its midpoint, the position ``(x[n-1] + x[n])/2`` and the velocity
    ``(x[n] - x[n-1])/d[n]`` (the backward difference over the interval: its mean velocity, the
    midpoint's to second order; on the per-interval path over its own length ``d[n]``, not
    re-timed). Causal and per block: sample n needs only x[n-1] and x[n]. After a restart the
    first interval carries no motion (v = 0, ``sign(0) = 0``)."""

    def __init__(self, estimators: dict, dt: float, model_force=None) -> None:
        self.estimators = estimators
        self.dt = dt
        self.model_force = model_force
        self.limit = min((e.max_interval for e in estimators.values()), default=np.inf)
        self.last_x: float | None = None
        self.last_v = 0.0  # the velocity last fed
        self.last_raw = 0.0  # the last backward difference (before re-timing)
        self.last_d = dt
        self.unusable = 2  # samples from a restart on whose velocity slope is not real
        self.last_u = 0.0

    def restart(self, position: float) -> None:
        """Estimators to rest at ``position`` (start, or after a gap); the voltage stays held."""
        for est in self.estimators.values():
            if isinstance(est, _core.UioPosition):
                est.reset(position)
            else:
                est.reset()
        self.last_x = position
        self.last_v = 0.0
        self.last_raw = 0.0
        self.last_d = self.dt
        self.unusable = 2

    def run(self, x: np.ndarray, u: np.ndarray, intervals: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """F_hat per sample for positions ``x`` and logged voltages ``u``; ``intervals`` [s]
        (the interval ending at each sample) selects the per-interval path, else fixed dt."""
        if self.last_x is None:
            self.restart(float(x[0]))
        u_prev = np.empty_like(u)
        u_prev[0] = self.last_u
        u_prev[1:] = u[:-1]
        if self.model_force is not None:
            x_prev = np.empty_like(x)
            x_prev[0] = self.last_x
            x_prev[1:] = x[:-1]
            moved = x - x_prev
            u_prev -= self.model_force.evaluate(x_prev + 0.5 * moved, moved / (self.dt if intervals is None else intervals))
        if intervals is None:
            v = np.diff(x, prepend=self.last_x) / self.dt
            out = {name: est.run(x, v, u_prev) for name, est in self.estimators.items()}
            self.last_raw = float(v[-1])
            self.last_d = self.dt  # the interval last stepped, for the next block's re-timing
        else:
            v = self._retimed_velocity(x, intervals)
            xs, vs, us, ds, take = split_long_intervals(x, v, u_prev, intervals, self.last_x, self.last_v, self.limit)
            out = {name: est.run(xs, vs, us, ds) for name, est in self.estimators.items()}
            if take is not None:
                out = {name: f[take] for name, f in out.items()}
            self.last_d = float(intervals[-1])
        self.last_x = float(x[-1])
        self.last_v = float(v[-1])
        self.last_u = float(u[-1])
        self.unusable = max(0, self.unusable - len(x))
        return out

    def _retimed_velocity(self, x: np.ndarray, d: np.ndarray) -> np.ndarray:
        """The backward difference over each sample's own interval, re-timed to ``t_n - dt/2``.

        ``(x[n] - x[n-1]) / d[n]`` is the mean velocity over the interval, i.e. (to second
        order) the velocity at its midpoint ``t_n - d[n]/2``: on a regular log always half a
        sample (dt/2) before ``t_n``. On an irregular one that delay would follow the jitter
        and, through the estimators' direct velocity term (b/k for the UIO), modulate the
        estimate; so it is moved to the regular log's ``t_n - dt/2`` by linear interpolation
        between consecutive midpoints (no change where ``d[n] = dt``)."""
        raw = np.diff(x, prepend=self.last_x) / d
        prev = np.concatenate([[self.last_raw], raw[:-1]])
        prev_d = np.concatenate([[self.last_d], d[:-1]])
        usable = np.ones(len(x), bool)
        usable[: self.unusable] = False  # the restart sample's velocity is 0 by construction: no slope from it
        slope = (raw - prev) / (0.5 * (d + prev_d))
        self.last_raw = float(raw[-1])
        return raw + np.where(usable, 0.5 * (d - self.dt) * slope, 0.0)
