"""Online identification during a replay (``servo-cli replay --online-identify``): the processed
blocks (position scaled, voltage times the gain) fed through ``_core.OnlineIdentifier``
(cpp/include/servo_uio/online_identifier.hpp, docs/identify.md "On the drive: OnlineIdentifier"),
the loop in C++, the state carried across blocks.

``k`` and ``min_speed`` by identify's rules, from the same head of the log (:meth:`choose`):
``k`` is ``--k`` when given, else :func:`.choose_k.choose_k` with identify's wording (the log's
metadata ``k``, the UIO's, is not used: identify does not use it either); ``min_speed`` is
``--min-speed`` when given, else :func:`.min_speed.derive` (no constant in m/s). ``dt`` is the
replay's. Timing by the replay's rule (:func:`.timing.regular_or_intervals`, sample by sample):
an interval within 0.1 % of dt is stepped as dt, any other with its own length; a gap (an
interval over 2 dt, the identifier's limit) or a non-finite sample restarts the filters (estimates
and covariance kept).

As a sink of :func:`.pipeline.replay` it adds to each block, under :data:`BLOCK_KEY`, the
per-sample traces (``run(..., traces=True)``): each parameter with identify's name, its standard
error ``<name>_stderr``, and ``excited`` (bool); the output writers put them on the topic
``/online_identification`` (MCAP) or in ``online_<field>`` columns (CSV, Parquet). A sample not fed
(non-finite) holds the last values.
"""
from __future__ import annotations

import math

import numpy as np

from servo_cli import _core
from servo_cli.common.errors import ServoCliError
from servo_cli.replay import min_speed as min_speed_mod
from servo_cli.replay.choose_k import KChoice, choose_k
from servo_cli.replay.output import ONLINE_KEY
from servo_cli.replay.timing import regular_or_intervals

DEFAULT_FORGETTING = 0.9999
FRICTIONS = ("coulomb", "asymmetric")
#: The block's key of the traces (a dict of field -> array) that the sink adds (the writers read it).
BLOCK_KEY = ONLINE_KEY
#: The identifier takes intervals up to this many dt (cpp Chain::interval_ok); longer ones are gaps.
MAX_INTERVAL = 2.0


def parameter_names(friction: str) -> tuple[str, ...]:
    """identify's names of the estimated parameters, in the identifier's order (the binding's)."""
    if friction == "asymmetric":
        return ("b", "a", "friction_coulomb_positive", "friction_coulomb_negative")
    return ("b", "a", "friction_coulomb", "offset")


def trace_fields(friction: str) -> tuple[str, ...]:
    """The fields of a trace sample: the parameters, their ``<name>_stderr``, and ``excited``."""
    names = parameter_names(friction)
    return names + tuple(f"{n}_stderr" for n in names) + ("excited",)


class OnlineIdentification:
    """A replay sink: :meth:`choose` with the log's head, then call it with each processed block
    (the traces are added to the block), then read :meth:`as_dict`."""

    def __init__(self, forgetting: float = DEFAULT_FORGETTING, friction: str = "coulomb", k: float | None = None,
                 min_speed: float | None = None):
        if not (0.0 < forgetting <= 1.0) or not math.isfinite(forgetting):
            raise ServoCliError(f"--forgetting {forgetting:g}: must be in (0, 1]")
        if friction not in FRICTIONS:
            raise ServoCliError(f"--online-friction {friction!r}: choose coulomb or asymmetric")
        if min_speed is not None and not (math.isfinite(min_speed) and min_speed > 0):
            raise ServoCliError(f"invalid --min-speed {min_speed!r}: must be finite and > 0")
        self.forgetting = forgetting
        self.friction = friction
        self.k_option, self.min_speed_option = k, min_speed
        self.names = parameter_names(friction)
        self.fields = trace_fields(friction)
        self._id = None
        self._last_t: int | None = None
        self._recent = np.full(2, math.nan)  # the last two intervals fed (set by choose); its rows lag two samples
        self._held: np.ndarray | None = None  # the last trace row (parameters, stderr, excited)
        self.dt: float | None = None
        self.k_choice: KChoice | None = None
        self.min_speed_choice: min_speed_mod.MinSpeedChoice | None = None
        self.restarts = 0

    @property
    def k(self) -> float | None:
        return None if self.k_choice is None else self.k_choice.k

    @property
    def min_speed(self) -> float | None:
        return None if self.min_speed_choice is None else self.min_speed_choice.min_speed

    def choose(self, segments: list[tuple[np.ndarray, np.ndarray]], dt: float, duration: float,
               resolution: float | None, units, path: str = "log") -> None:
        """``k`` and ``min_speed`` from the log's head ``segments`` (``(time [s], position)``
        each, as :func:`.choose_k.head_segments` cuts them) by identify's rules, and the
        identifier at the replay's ``dt``."""
        self.dt = float(dt)
        self._recent = np.full(2, self.dt)
        self.k_choice = choose_k(segments, dt, duration, self.k_option, resolution, units.position)
        if not (math.isfinite(self.k_choice.k) and self.k_choice.k >= dt):
            raise ServoCliError(f"invalid --k {self.k_choice.k!r}: must be finite and >= the sample time {dt:g} s")
        if self.min_speed_option is not None:
            self.min_speed_choice = min_speed_mod.given(self.min_speed_option, units.velocity)
        else:
            self.min_speed_choice = min_speed_mod.derive(segments, dt, self.k_choice.noise, resolution, units.velocity)
            if self.min_speed_choice is None:
                raise ServoCliError(f"{path}: no motion in the log's head to derive the online identifier's "
                                    f"min_speed from (give --min-speed)")
        self._id = _core.OnlineIdentifier(k=self.k_choice.k, dt=self.dt, forgetting=self.forgetting,
                                          friction=self.friction, offset=self.friction == "coulomb",
                                          min_speed=self.min_speed_choice.min_speed)

    def __call__(self, blk: dict) -> None:
        if self._id is None:
            raise ServoCliError("online identification: k and min_speed not chosen (OnlineIdentification.choose)")
        t = np.asarray(blk["log_time"], np.int64)
        x = np.asarray(blk["position"], float)
        u = np.asarray(blk["voltage"], float)
        n, p = len(t), len(self.names)
        est, se = np.full((n, p), np.nan), np.full((n, p), np.nan)
        exc = np.zeros(n, bool)
        fed = np.zeros(n, bool)
        if n == 0:
            return
        dt_ns = self.dt * 1e9
        d = np.diff(t, prepend=int(t[0]) - int(round(dt_ns)) if self._last_t is None else self._last_t)
        h = d * 1e-9
        self._last_t = int(t[-1])
        bad = ~(np.isfinite(x) & np.isfinite(u) & (d > 0) & (d <= MAX_INTERVAL * dt_ns))
        # segments between the bad samples (a gap or a non-finite sample: restart after it)
        cuts = np.flatnonzero(bad)
        starts = np.concatenate(([0], cuts))
        ends = np.concatenate((cuts, [n]))
        for i, (a, b) in enumerate(zip(starts, ends)):
            a, b = int(a), int(b)
            hs = h[a:b].copy()
            if i > 0:  # a gap before sample a, or a non-finite one (skipped): restart there
                self._id.restart()
                self._recent = np.full(2, self.dt)  # the restart seeds the delay line at dt
                self.restarts += 1
                if not (np.isfinite(x[a]) and np.isfinite(u[a])):
                    a, hs = a + 1, hs[1:]
                if b <= a:
                    continue
                hs[0] = self.dt  # the seeding sample's interval is not used
            iv = regular_or_intervals(hs, self.dt)
            if iv is None and bool(np.any(self._recent != self.dt)):
                iv = np.full(len(hs), self.dt)  # an irregular interval still in the delay line (two back)
            out = self._id.run(x[a:b], u[a:b], iv, traces=True)["traces"]
            self._recent = np.concatenate([self._recent, np.full(len(hs), self.dt) if iv is None else iv])[-2:]
            est[a:b], se[a:b], exc[a:b] = out["parameters"], out["stderr"], out["excited"]
            fed[a:b] = True
        self._hold(est, se, exc, fed)
        blk[BLOCK_KEY] = {**{name: est[:, j] for j, name in enumerate(self.names)},
                          **{f"{name}_stderr": se[:, j] for j, name in enumerate(self.names)}, "excited": exc}

    def _hold(self, est: np.ndarray, se: np.ndarray, exc: np.ndarray, fed: np.ndarray) -> None:
        """The samples not fed take the last fed sample's values (the previous block's before the
        first; NaN and not excited before any)."""
        if not fed.all():
            idx = np.maximum.accumulate(np.where(fed, np.arange(len(fed)), -1))
            if self._held is not None:
                est[idx < 0], se[idx < 0], exc[idx < 0] = self._held[0], self._held[1], bool(self._held[2][0])
            take = idx >= 0
            est[take], se[take], exc[take] = est[idx[take]], se[idx[take]], exc[idx[take]]
        if fed.any() or self._held is not None:
            self._held = (est[-1].copy(), se[-1].copy(), np.array([exc[-1]]))

    def as_dict(self) -> dict:
        """The final ``{"parameters", "stderr"}`` with identify's names, and how they were obtained
        (``k`` and ``min_speed`` with their source and reason)."""
        if self._id is None:
            return {"parameters": {}, "stderr": {}, "excited": False, "updates": 0}
        k, ms = self.k_choice, self.min_speed_choice
        return {"parameters": self._id.parameters, "stderr": self._id.stderr, "excited": self._id.excited,
                "updates": self._id.updates, "forgetting": self.forgetting, "friction": self.friction,
                "k": k.k, "k_source": k.source, "k_reason": k.reason, "k_warnings": list(k.warnings),
                "k_choice": k.as_dict(), "min_speed": ms.min_speed, "min_speed_source": ms.source,
                "min_speed_reason": ms.reason, "min_speed_choice": ms.as_dict(),
                "dt": self.dt, "restarts": self.restarts}
