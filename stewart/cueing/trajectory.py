"""The cueing's set points as a pose trajectory of the same interface as stewart.motion's.

`CueingTrajectory` holds the cueing's output at its own instants t_k (period h): the six offsets
(x, y, z [m] in the home frame; roll, pitch, yaw [rad], R_off = Rz Ry Rx) with their first and
second time derivatives, each read off the algorithm's states. Between two instants each axis is
the quintic Hermite polynomial through both ends' value, rate and acceleration, so the pose is C2,
its rates and accelerations are the polynomial's exact derivatives (no differencing), and at every
t_k `sample` returns the cueing's states themselves. Before t_0 and after the last instant it
holds the end pose (rates and accelerations zero; the cueing starts and ends at neutral rest for
a vehicle at rest). `sample`, `pose_at`, `offsets` and `duration_hint` are those of
stewart.motion's trajectories (`_AxisTrajectory`), so Pinocchio's leg references and the
controllers take it unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stewart.core.errors import ConfigError
from stewart.motion.base import _AxisTrajectory

__all__ = ["CueingTrajectory", "quintic_hermite"]


def quintic_hermite(tau: np.ndarray, h: float, p0, v0, a0, p1, v1, a1):
    """Value, first and second time derivative at tau in [0, 1] of the quintic through (p, v, a)
    at both ends of an interval of length h [s] (arrays broadcast: (N,) tau with (N, 6) ends)."""
    tau = tau[:, None]
    c2 = 0.5 * h * h * a0
    big_p = p1 - p0 - h * v0 - c2
    big_v = h * (v1 - v0) - h * h * a0
    big_a = h * h * (a1 - a0)
    c3 = 10.0 * big_p - 4.0 * big_v + 0.5 * big_a
    c4 = -15.0 * big_p + 7.0 * big_v - big_a
    c5 = 6.0 * big_p - 3.0 * big_v + 0.5 * big_a
    c1 = h * v0
    val = p0 + tau * (c1 + tau * (c2 + tau * (c3 + tau * (c4 + tau * c5))))
    dval = (c1 + tau * (2.0 * c2 + tau * (3.0 * c3 + tau * (4.0 * c4 + tau * 5.0 * c5)))) / h
    ddval = (2.0 * c2 + tau * (6.0 * c3 + tau * (12.0 * c4 + tau * 20.0 * c5))) / (h * h)
    return val, dval, ddval


@dataclass(frozen=True, kw_only=True)
class CueingTrajectory(_AxisTrajectory):
    """Offsets (K, 6) [m, rad], rates (K, 6) and accelerations (K, 6) at the cueing instants t_s
    (K,) [s, evenly spaced by period_s]; `info` describes the algorithm (for reports)."""

    t_s: Any = None
    offsets_grid: Any = None
    rates_grid: Any = None
    accelerations_grid: Any = None
    info: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        super().__post_init__()
        t = np.array(self.t_s, dtype=float)
        if t.ndim != 1 or t.size < 2 or not np.all(np.diff(t) > 0):
            raise ConfigError("CueingTrajectory.t_s must be at least 2 increasing times [s]", key="t_s")
        h = np.diff(t)
        if not np.allclose(h, h[0], rtol=1e-9, atol=1e-12):
            raise ConfigError("CueingTrajectory.t_s must be evenly spaced (one cueing period)", key="t_s")
        for name in ("offsets_grid", "rates_grid", "accelerations_grid"):
            a = np.array(getattr(self, name), dtype=float)
            if a.shape != (t.size, 6) or not np.all(np.isfinite(a)):
                raise ConfigError(f"CueingTrajectory.{name} must be finite ({t.size}, 6)", key=name)
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        t.setflags(write=False)
        object.__setattr__(self, "t_s", t)

    @property
    def period_s(self) -> float:
        """The cueing period [s]."""
        return float(self.t_s[1] - self.t_s[0])

    @property
    def duration_hint(self) -> float | None:
        return float(self.t_s[-1])

    def _axes(self, t: np.ndarray):
        tk = self.t_s
        h = self.period_s
        q, qd, qdd = self.offsets_grid, self.rates_grid, self.accelerations_grid
        inside = (t >= tk[0]) & (t <= tk[-1])
        tc = np.clip(t, tk[0], tk[-1])
        k = np.clip(np.floor((tc - tk[0]) / h + 1e-9).astype(np.int64), 0, tk.size - 2)
        tau = np.clip((tc - tk[k]) / h, 0.0, 1.0)
        val, dval, ddval = quintic_hermite(tau, h, q[k], qd[k], qdd[k], q[k + 1], qd[k + 1], qdd[k + 1])
        on_grid = np.abs(tau) < 1e-12  # exactly the cueing's states at its own instants
        if np.any(on_grid):
            val[on_grid], dval[on_grid], ddval[on_grid] = q[k[on_grid]], qd[k[on_grid]], qdd[k[on_grid]]
        out = ~inside
        dval[out] = 0.0
        ddval[out] = 0.0
        return val, dval, ddval
