"""Figures of ``servo-cli sweep`` (error, noise and lag against a parameter) and ``servo-cli bode``."""
from __future__ import annotations

import itertools
import os

import numpy as np

from servo_cli.common.redact import display
from servo_cli.sim.fig1 import _LABELS, _pyplot

COLORS = {"uio": "tab:blue", "eso": "tab:orange", "ndo": "tab:green", "smo": "tab:red", "uio-position": "tab:purple"}
_UNITS = {"k": "s", "smo_k": "s", "p": "rad/s", "L": "1/s", "sigma": "N", "k1": "V s/m", "k2": "1/s",
          "reference_amplitude": "m", "encoder_resolution": "m", "a": "N s/m", "b": "kg", "dt": "s"}


def _save(fig, path: str | os.PathLike[str], dpi: int) -> None:
    """The figure into ``path`` (format by its extension), atomically, a local path or a URL."""
    from servo_cli.common.outputs import atomic_file

    fmt = os.path.splitext(os.fspath(path))[1].lstrip(".").lower() or "png"
    with atomic_file(path) as fh:
        fig.savefig(fh, format=fmt, dpi=dpi)


def plot_sweep(result, path: str | os.PathLike[str], *, dpi: int = 120) -> None:
    """rms error, noise and lag of each estimator against the first swept parameter (one line
    per value of the others), the best point starred, the model's prediction dashed."""
    plt = _pyplot()
    spec = result.spec
    swept = spec.swept
    if not swept:
        from servo_cli.common.errors import ServoCliError

        raise ServoCliError("nothing to plot: no parameter takes more than one value")
    xname, others = swept[0], swept[1:]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    groups = _sweep_groups(result, others)
    _plot_sweep_curves(axes, result, xname, groups)
    _plot_sweep_best(axes[0], result, xname, groups)
    _plot_sweep_models(axes, result, xname)
    _format_sweep_axes(axes, result, xname)
    tied = spec.tied()
    tied_text = ("; tied: " + ", ".join(f"{n} = {e}" for n, e in tied.items())) if tied else ""
    fig.suptitle(f"sweep of {display(result.source)} over {', '.join(swept)}{tied_text} (t >= {spec.t_min:g} s)")
    fig.tight_layout()
    _save(fig, path, dpi)
    plt.close(fig)


def _sweep_groups(result, others) -> list[tuple[int, str, list[int]]]:
    """One group per combination of the other swept parameters' values: ``(index, label
    suffix, indices of the points)``; a single group (empty suffix) when only one is swept."""
    spec = result.spec
    combos = list(itertools.product(*(spec.grids[n].values for n in others))) or [()]
    groups = []
    for ci, combo in enumerate(combos):
        sel = [i for i, p in enumerate(result.points) if all(p["parameters"][n] == v for n, v in zip(others, combo))]
        suffix = "" if not others else " " + ", ".join(f"{n}={v:g}" for n, v in zip(others, combo))
        groups.append((ci, suffix, sel))
    return groups


def _plot_sweep_curves(axes, result, xname: str, groups) -> None:
    """rms, noise and lag (ms) against the swept parameter, a line per estimator and group."""
    spec = result.spec
    several = len(spec.swept) > 1
    styles = ["-", "--", ":", "-."]
    x_all = np.array([p["parameters"][xname] for p in result.points], dtype=float)
    for ci, suffix, sel in groups:
        x = x_all[sel]
        order = np.argsort(x)
        for e in spec.estimators:
            label = _LABELS.get(e, e) + suffix
            # one line per estimator (the NDO, equal to the UIO at L = 1/k, dashed over it), or
            # a line style per value of the other swept parameters
            ls = styles[ci % len(styles)] if several else ("--" if e == "ndo" else "-")
            wide = e == "uio" and not several and "ndo" in spec.estimators
            marker = "" if e == "ndo" and not several else "."
            for ax, metric, scale in zip(axes, ("rms", "noise", "lag"), (1.0, 1.0, 1e3)):
                y = np.array([result.points[i]["estimators"][e][metric] for i in sel], dtype=float) * scale
                ax.plot(x[order], y[order], ls, marker=marker, color=COLORS.get(e),
                        lw=3.0 if wide else 1.2, label=label if ax is axes[0] else None)


def _plot_sweep_best(ax, result, xname: str, groups) -> None:
    """The best point (least rms): per estimator, and per value of the other swept parameters."""
    for _, _, sel in groups:
        for e in result.spec.estimators:
            rms = np.array([result.points[i]["estimators"][e]["rms"] for i in sel], dtype=float)
            if not np.isfinite(rms).any():
                continue
            j = sel[int(np.nanargmin(rms))]
            xb = result.points[j]["parameters"][xname]
            ax.plot([xb], [np.nanmin(rms)], "*", ms=14, color=COLORS.get(e), mec="k",
                    label=f"best {e}: {xname} = {xb:.3g}")


def _plot_sweep_models(axes, result, xname: str) -> None:
    """The lag-versus-noise model's rms and noise curves (dotted) and its optimum (dash-dot)."""
    for rec in result.recommendations:
        if rec["swept"] != xname:
            continue
        tau = np.array(rec["curve"]["tau"])
        xs = tau if rec["swept"] == "k" else 1.0 / tau
        group = "".join(f", {n}={v:g}" for n, v in rec.get("group", {}).items())
        color = COLORS.get(rec["estimator"])
        axes[0].plot(xs, rec["curve"]["rms"], ":", color=color, lw=1.5, alpha=0.8,
                     label=f"model {rec['estimator']}{group}: {xname}* = {rec['swept_star']:.3g}")
        axes[0].axvline(rec["swept_star"], color=color, ls="-.", lw=0.8)
        axes[1].plot(xs, rec["curve"]["noise"], ":", color=color, lw=1.5, alpha=0.8,
                     label=f"model {rec['estimator']}{group}: q/sqrt(12) ||h||_2")


def _format_sweep_axes(axes, result, xname: str) -> None:
    """Labels, titles, log scales (x: log grid or a wide positive range; y: all values > 0), legends."""
    spec = result.spec
    x_all = np.array([p["parameters"][xname] for p in result.points], dtype=float)
    logx = spec.grids[xname].spacing == "log" or (np.all(x_all > 0) and x_all.max() / x_all.min() >= 20)
    unit = _UNITS.get(xname, "")
    for ax, title in zip(axes, ("rms(F - F_hat) [N]", "noise: rms(F_hat - H F) [N]", "lag [ms]")):
        ax.set_xlabel(f"{xname}" + (f" [{unit}]" if unit else ""))
        ax.set_title(title)
        if logx:
            ax.set_xscale("log")
        ax.grid(alpha=0.3, which="both")
    for ax, metric in zip(axes, ("rms", "noise", "lag")):
        y = np.array([[p["estimators"][e][metric] for e in spec.estimators] for p in result.points], dtype=float)
        if np.all(np.isfinite(y)) and np.all(y > 0):
            ax.set_yscale("log")
    axes[0].legend(fontsize=7, loc="best")
    if result.recommendations:
        axes[1].legend(fontsize=7, loc="best")


def plot_bode(result, path: str | os.PathLike[str], *, dpi: int = 120) -> None:
    """Gain and phase of F_hat/F per estimator: analytic lines, measured markers."""
    plt = _pyplot()
    fig, (g, ph) = plt.subplots(2, 1, figsize=(9, 8), sharex=True)
    # NDO = UIO and ESO = position-form UIO at L = p = 1/k: dashed over solid, distinct markers
    lines = {"uio": ("-", "o", 2.2), "uio-position": ("-", "s", 2.2), "eso": ("--", "^", 1.3), "ndo": ("--", "x", 1.3),
             "smo": ("-", "d", 1.3)}
    f = np.asarray(result.frequencies)
    for e, r in result.responses.items():
        c = COLORS.get(e)
        ls, mk, lw = lines.get(e, ("-", "o", 1.3))
        label = r["label"]
        if r.get("analytic") is not None:
            g.semilogx(f, 20 * np.log10(np.abs(r["analytic"])), ls, color=c, lw=lw, label=f"{label}: {r['formula']}")
            ph.semilogx(f, np.degrees(np.unwrap(np.angle(r["analytic"]))), ls, color=c, lw=lw)
        if r.get("measured") is not None:
            m = np.asarray(r["measured"])
            with np.errstate(divide="ignore"):
                g.semilogx(f, 20 * np.log10(np.abs(m)), mk, color=c, ms=5, mfc="none")
            ph.semilogx(f, np.degrees(np.unwrap(np.angle(m))), mk, color=c, ms=5, mfc="none")
    g.plot([], [], "ko", mfc="none", label="markers: measured (C++ classes on the open-loop plant)")
    nyq = 0.5 / result.dt
    for ax in (g, ph):
        ax.axvline(nyq, color="k", lw=0.8, ls=":")
        ax.grid(alpha=0.3, which="both")
    g.set_ylabel("|F_hat / F| [dB]")
    ph.set_ylabel("phase [deg]")
    ph.set_xlabel("frequency [Hz]")
    g.legend(fontsize=8, loc="lower left")
    g.set_title(f"F_hat/F at {result.describe_parameters()}\n(dt = {result.dt:g} s, Nyquist dotted; measured with "
                f"F = {result.amplitude:g} sin(2 pi f t), {result.velocity} velocity)", fontsize=10)
    fig.tight_layout()
    _save(fig, path, dpi)
    plt.close(fig)
