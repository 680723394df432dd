"""Figures of the optional plant models of a run (stewart.physics.valve / .oil / .supply): the
supply and return pressure at the valve ports when the run had a supply model, and the cavitation
volume per leg when the pressure floor created oil. Part of a run's detail figures
(stewart.output.figures); each figure comes back under its name, as matplotlib Figures.
"""

from __future__ import annotations

import numpy as np

__all__ = ["plant_figures"]


def _figure(rows: int):
    from matplotlib.figure import Figure  # no pyplot: no global state, no GUI backend

    height = 1.2 + 1.9 * rows
    fig = Figure(figsize=(6.0, height))
    fig.subplots_adjust(left=0.14, right=0.98, bottom=0.5 / height, top=1.0 - 0.55 / height)  # no layout engine
    return fig


def plant_figures(result, title: str) -> dict[str, object]:
    """{'supply_pressure': Figure} when the run had a supply model (result.plant_models), plus
    {'cavitation_volume': Figure} when any leg's chambers cavitated; {} otherwise."""
    figs: dict[str, object] = {}
    t = np.asarray(result.t)
    models = getattr(result, "plant_models", ())
    if t.size and "supply" in models and result.supply_pressure is not None:
        fig = _figure(1)
        ax = fig.subplots()
        ax.plot(t, 1e-6 * np.asarray(result.supply_pressure), color="C0", label="supply (valve P ports)")
        if result.return_pressure is not None:
            ax.plot(t, 1e-6 * np.asarray(result.return_pressure), color="C1", label="return (valve T ports)")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("[MPa]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
        fig.suptitle(f"{title}: supply and return pressure")
        figs["supply_pressure"] = fig
    cav = result.cavitation_volume
    if t.size and cav is not None and np.nanmax(np.asarray(cav), initial=0.0) > 0.0:
        fig = _figure(1)
        ax = fig.subplots()
        for k in range(cav.shape[1]):
            ax.plot(t, 1e6 * np.asarray(cav)[:, k], lw=0.8, label=f"leg {k + 1}")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("[cm^3]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small", ncol=3)
        fig.suptitle(f"{title}: cavity volume at the pressure floor (cap + rod)")
        figs["cavitation_volume"] = fig
    return figs
