"""The systematic part of identify's intervals, and the sensitivity warnings.

The block-robust standard errors (:mod:`.regression`) hold the random part of the error only.
The equation-error fit also has deterministic errors that no amount of data averages out: the
friction model is wrong near zero velocity (stiction, the dwell at a reversal, a sign jump
between samples), the position noise biases ``b`` (errors in the acceleration column), and the
filter ``H`` weighs the unmodelled dynamics differently at each ``k``. They are estimated by
refitting the same log with one setting changed at a time, in the same pass over the log:

- **k**: the fit at ``2 k`` (every filter at ``2 k``). The difference ``|theta(2k) - theta(k)|``
  is the sensitivity to the filter constant (noise bias, which falls as ``k^-4``; the unmodelled
  dynamics; the discretisation, which falls as ``(dt/k)^2``).
- **velocity**: the fit with the velocity estimate of the friction columns at ``k_v = 2 dt``
  (read four samples later): where the friction jumps at a reversal depends on the velocity
  between samples, and the smoother estimate moves the crossings by about as much as the
  first's error (their mislocation grows with ``k_v``); ``|theta(2 k_v) - theta(k_v)|``.
- **selection**: the fit on a stricter selection of the samples near zero velocity (``4 x
  --min-speed``, ``--max-low-weight / 5``): the bias of the friction model near zero velocity
  falls as fewer such samples enter. Assuming the stricter selection at least halves that bias,
  the bias of the fit is at most ``2 |theta(strict) - theta(k)|`` (:data:`SELECTION_FACTOR`).
On a log longer than :data:`REFIT_SAMPLES` samples the refits take its first
``REFIT_SAMPLES`` and are compared with the fit of the same samples (the time of a long log's
identification stays about that of one fit).

- **noise** (``b`` only): the predicted bias ``beta |b|`` of :mod:`servo_cli.replay.choose_k` (the position
  noise's errors in variables at the chosen ``k``), a stated bound.

The systematic part of each parameter is the sum of its sources' bounds (not their root sum of
squares: they are not independent, the velocity and the selection refits both probe the
reversals; with the root sum of squares the coverage of ``b`` fell to 75 % on light-friction
logs, docs/identify.md) and the printed 95 % interval is ``value +- (t_{0.975} stderr +
systematic)``: the random part's 95 % half-width plus the bias bound. Derived parameters (``a`` of the asymmetric
model, ``friction_static``, ...) get their systematic part the same way, from their values in
each refit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

#: The refits take at most the log's first this many samples
#: (200 s at 10 kHz: all of most logs); on a longer log their difference to the fit of the same
#: samples is the bound (the bias of a stationary log is the same over all of it).
REFIT_SAMPLES = 2_000_000
#: The stricter selection: min_speed times this, max_low_weight divided by this.
STRICT_SPEED_FACTOR = 4.0
STRICT_WEIGHT_DIVISOR = 5.0
#: The selection's difference, scaled to a bound on the bias (the stricter fit at least halves it).
SELECTION_FACTOR = 2.0


@dataclass
class Uncertainty:
    """Statistical and systematic parts of each parameter's 95 % interval."""

    statistical: dict[str, float]  # 95 % half-width of the random part: t stderr
    systematic: dict[str, float]  # bias bound (the sum of the sources' bounds)
    sources: dict[str, dict[str, float]]  # source -> parameter -> its contribution
    notes: list[str] = field(default_factory=list)  # sources that could not be evaluated, and why
    variants: dict = field(default_factory=dict)  # the settings of the refits

    def half_width(self, name: str) -> float:
        return self.statistical[name] + self.systematic.get(name, 0.0)

    def interval(self, name: str, value: float) -> tuple[float, float]:
        h = self.half_width(name)
        return (value - h, value + h)

    def as_dict(self) -> dict:
        return {"statistical95": dict(self.statistical), "systematic": dict(self.systematic),
                "total95": {n: self.half_width(n) for n in self.statistical},
                "systematic_sources": {s: dict(v) for s, v in self.sources.items()},
                "variants": dict(self.variants), "notes": list(self.notes),
                "method": "total95 = t_0.975 stderr + systematic; systematic = the sum of the sources' "
                          "bounds: k = |theta(2k) - theta(k)|, velocity = |theta(k_v = 2 dt) - theta|, "
                          "selection = 2 |theta(strict) - theta(k)|, noise = the predicted position-noise "
                          "bias of b"}


def combine(values: dict[str, float], stderr: dict[str, float], t: float, refits: dict[str, dict[str, float] | None],
            noise_bias: float | None = None) -> Uncertainty:
    """The uncertainty of ``values`` from their standard errors and the refits' values
    (``refits``: source name -> the refit's named parameters, None when it could not be made)."""
    statistical = {n: t * stderr.get(n, math.nan) for n in values}
    sources: dict[str, dict[str, float]] = {}
    notes = []
    for source, refit in refits.items():
        if refit is None:
            continue
        scale = SELECTION_FACTOR if source == "selection" else 1.0
        sources[source] = {n: scale * abs(_difference(n, refit[n], v)) for n, v in values.items() if n in refit}
    if noise_bias is not None and math.isfinite(noise_bias) and "b" in values:
        sources["noise"] = {"b": abs(noise_bias * values["b"])}
    systematic = {}
    for n in values:
        parts = [src[n] for src in sources.values() if n in src and math.isfinite(src[n])]
        systematic[n] = sum(parts)
    return Uncertainty(statistical, systematic, sources, notes)


def _difference(name: str, refit: float, value: float) -> float:
    """``refit - value``; for a phase (a name ending in ``phase``) wrapped to ``[-pi, pi)``."""
    d = refit - value
    if name.endswith("phase") and math.isfinite(d):
        d = (d + math.pi) % (2 * math.pi) - math.pi
    return d


def disagreement_warning(source: str, values: dict[str, float], stderr: dict[str, float],
                         refit: dict[str, float], refit_stderr: dict[str, float], t: float, what: str) -> str | None:
    """A warning naming the parameters whose refit (``source``: "k" or "selection") disagrees
    with the fit beyond both 95 % intervals, or None."""
    names = []
    for n, v in values.items():
        if n not in refit:
            continue
        reach = t * (stderr.get(n, math.nan) + refit_stderr.get(n, math.nan))
        if math.isfinite(reach) and abs(_difference(n, refit[n], v)) > reach:
            names.append(f"{n} {v:.5g} vs {refit[n]:.5g}")
    if not names:
        return None
    return (f"{'; '.join(names)} at {what}: the fits disagree beyond their 95 % intervals (a systematic error: "
            f"{_CAUSES[source]}); the printed intervals include it")


_CAUSES = {
    "k": "position noise, unmodelled dynamics or a force the model lacks, weighed differently by the filter",
    "selection": "the friction model is wrong near zero velocity",
}
