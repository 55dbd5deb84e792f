"""Online identification during a replay (``servo-cli replay --online-identify``): the processed
blocks (position scaled, voltage times the gain) fed through ``_core.OnlineIdentifier``
(cpp/include/servo_uio/online_identifier.hpp, docs/identify.md "On the drive: OnlineIdentifier"),
the loop in C++, the state carried across blocks.

k = ``K_SAMPLES`` dt (identify's default, DEFAULT_K_SAMPLES), dt the median interval of the first
block; the regular blocks take the fixed-dt step, the others each interval its own; a gap (an
interval over 2 dt) or a non-finite sample restarts the filters (estimates and covariance kept).
"""
from __future__ import annotations

import math

import numpy as np

from servo_cli import _core
from servo_cli.common.errors import ServoCliError

K_SAMPLES = 10  # k = 10 dt, identify's default (servo_cli.identify.identify.DEFAULT_K_SAMPLES)
DEFAULT_FORGETTING = 0.9999


class OnlineIdentification:
    """A replay sink: call it with each processed block, then read :meth:`as_dict`."""

    def __init__(self, forgetting: float = DEFAULT_FORGETTING, friction: str = "coulomb"):
        if not (0.0 < forgetting <= 1.0) or not math.isfinite(forgetting):
            raise ServoCliError(f"--forgetting {forgetting:g}: must be in (0, 1]")
        self.forgetting = forgetting
        self.friction = friction
        self._id = None
        self._last_t: float | None = None
        self.dt: float | None = None
        self.k: float | None = None
        self.restarts = 0

    def __call__(self, blk: dict) -> None:
        t = np.asarray(blk["time"], float)
        x = np.asarray(blk["position"], float)
        u = np.asarray(blk["voltage"], float)
        if len(t) == 0:
            return
        if self._id is None:
            if len(t) < 2:
                return
            self.dt = float(np.median(np.diff(t)))
            self.k = K_SAMPLES * self.dt
            self._id = _core.OnlineIdentifier(k=self.k, dt=self.dt, forgetting=self.forgetting,
                                              friction=self.friction, offset=self.friction == "coulomb")
        h = np.diff(t, prepend=t[0] - self.dt if self._last_t is None else self._last_t)
        self._last_t = float(t[-1])
        bad = ~(np.isfinite(x) & np.isfinite(u) & (h > 0) & (h <= 2 * self.dt))
        # segments between the bad samples (a gap or a non-finite sample: restart after it)
        cuts = np.flatnonzero(bad)
        starts = np.concatenate(([0], cuts))
        ends = np.concatenate((cuts, [len(t)]))
        for i, (a, b) in enumerate(zip(starts, ends)):
            hs = h[a:b].copy()
            if i > 0:  # a gap before sample a, or a non-finite one (skipped): restart there
                self._id.restart()
                self.restarts += 1
                if not (np.isfinite(x[a]) and np.isfinite(u[a])):
                    a, hs = a + 1, hs[1:]
                if b <= a:
                    continue
                hs[0] = self.dt  # the seeding sample's interval is not used
            if np.all(np.abs(hs / self.dt - 1) <= 1e-3):
                self._id.run(x[a:b], u[a:b])
            else:
                self._id.run(x[a:b], u[a:b], dt=hs)

    def as_dict(self) -> dict:
        """``{"parameters", "stderr"}`` with identify's names, and how they were obtained."""
        if self._id is None:
            return {"parameters": {}, "stderr": {}, "excited": False, "updates": 0}
        return {"parameters": self._id.parameters, "stderr": self._id.stderr, "excited": self._id.excited,
                "updates": self._id.updates, "forgetting": self.forgetting, "friction": self.friction,
                "k": self.k, "dt": self.dt, "restarts": self.restarts}
