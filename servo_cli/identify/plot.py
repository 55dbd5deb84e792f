"""``identify --plot``: measured vs predicted force, residual against velocity and position,
and the friction curve (needs matplotlib)."""
from __future__ import annotations

from typing import IO

import numpy as np

from servo_cli.common.line_breaks import break_lines
from servo_cli.common.units import LINEAR
from servo_cli.identify.models import friction_curve


def plot_identification(result, fh: IO, *, dpi: int = 110) -> None:
    """Four panels into ``fh`` (format from matplotlib's ``savefig.format``): (a) the filtered
    force ``H u`` and its prediction over time, (b) the residual against the velocity, (c)
    against the position (where ripple shows), (d) the friction curve with the residual added
    back to it at the used samples."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    s = result.signals
    u = getattr(result, "units", LINEAR)
    f, F = u.force, u.force_name
    t, y, yhat, used = s["time"], s["force"], s["prediction"], s["used"]
    r = y - yhat
    stride = max(1, t.size // 20000)
    fig, axes = plt.subplots(2, 2, figsize=(13, 8.5))
    (a, b), (c, d) = axes
    # the lines break at gaps in time (servo_cli.common.line_breaks: e.g. between combined runs)
    tl, lines = break_lines(t[::stride], {"y": y[::stride], "yhat": yhat[::stride]})
    a.plot(tl, lines["y"], lw=0.8, label="measured H u")
    a.plot(tl, lines["yhat"], lw=0.8, label="predicted")
    a.plot(t[~used][::stride], y[~used][::stride], ".", ms=1.5, color="0.6", label="not used")
    a.set_xlabel("time [s]")
    a.set_ylabel(f"{F} (filtered) [{f}]")
    a.set_title(f"relative {F} error {100 * result.relative_force_error:.3g} %")
    a.legend(loc="upper right", fontsize=8)
    v, x = s["velocity"][used], s["position"][used]
    b.plot(v[::stride], r[used][::stride], ".", ms=1.5)
    b.set_xlabel(f"velocity [{u.velocity}]")
    b.set_ylabel(f"residual [{f}]")
    b.set_title(f"residual rms {result.residual_rms:.3g} {f}")
    c.plot(x[::stride], r[used][::stride], ".", ms=1.5)
    c.set_xlabel(f"position [{u.position}]")
    c.set_ylabel(f"residual [{f}]")
    c.set_title("residual against position (ripple shows here)")
    grid = np.linspace(float(np.min(v)), float(np.max(v)), 801) if len(v) else np.zeros(1)
    d.plot(grid, friction_curve(result.friction, result.parameters, grid), "k", lw=1.2, label="F_model - a v")
    d.set_xlabel(f"velocity [{u.velocity}]")
    d.set_ylabel(f"friction incl. viscous [{f}]")
    d.set_title(f"friction model: {result.friction}")
    d.legend(loc="upper left", fontsize=8)
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"servo-cli identify {result.source}", fontsize=10)
    fig.tight_layout()
    fig.savefig(fh, dpi=dpi)
    plt.close(fig)
