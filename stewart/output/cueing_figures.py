"""The cueing figure: vehicle vs commanded vs felt, specific force and angular rate per cab axis.

One function, one PNG (`cueing_figure`), so that an overview page can take it as a panel.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["cueing_figure"]

_MAX_POINTS = 4000


def cueing_figure(path: str | Path, t, arrays: dict, title: str = "") -> Path:
    """Write a 3 x 2 figure (f_x, f_y, f_z | omega_x, omega_y, omega_z) of the cue series
    (stewart.output.cueing_metrics.CUE_KEYS) against t [s] to `path` (PNG) and return it."""
    from matplotlib.figure import Figure  # no pyplot: no global state

    t = np.asarray(t, dtype=float)
    sl = slice(None, None, max(1, -(-t.size // _MAX_POINTS)))
    fig = Figure(figsize=(11.0, 7.5), layout="constrained")
    axes = fig.subplots(3, 2, sharex=True)
    series = (("vehicle", "k", 1.6, "-"), ("command", "tab:blue", 1.1, "--"), ("platform", "tab:orange", 1.1, "-"))
    for col, (kind, unit, scale) in enumerate((("f", "m/s²", 1.0), ("omega", "deg/s", 180.0 / np.pi))):
        for i, axis in enumerate("xyz"):
            ax = axes[i, col]
            for name, color, width, style in series:
                y = np.asarray(arrays[f"cue_{kind}_{name}"])[:, i] * scale
                label = "felt (sensors)" if name == "platform" else name
                ax.plot(t[sl], y[sl], color=color, lw=width, ls=style, label=label)
            sym = "f" if kind == "f" else "ω"
            ax.set_ylabel(f"{sym}_{axis} [{unit}]")
            ax.grid(True, alpha=0.3)
            ax.ticklabel_format(axis="y", useOffset=False)
    axes[0, 0].legend(loc="best", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(title or "motion cueing: vehicle vs command vs felt at the reference point")
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path
