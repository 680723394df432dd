"""The qualification battery's test signals: trajectory tables of stewart.motion (steps, sines) and
one trajectory of its own, the acceleration doublet of the step tests.

All offsets are per degree of freedom in the home frame, x, y, z [m], roll, pitch, yaw [rad].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stewart.motion.base import AXES, _AxisTrajectory

__all__ = ["AccelerationDoublet", "Delayed", "minimum_jerk_peaks", "sine_table", "steps_table"]

# Minimum-jerk blend of a distance D over T: peak velocity 15/8 D/T, peak acceleration
# 10/sqrt(3) D/T^2 (at u = 1/2 and u = (3 - sqrt(3))/6 of s = 10u^3 - 15u^4 + 6u^5).
MJ_PEAK_VELOCITY = 15.0 / 8.0
MJ_PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)


def minimum_jerk_peaks(distance: float, blend_s: float) -> tuple[float, float]:
    """(peak velocity, peak acceleration) of a minimum-jerk move of `distance` over `blend_s` [s]."""
    return MJ_PEAK_VELOCITY * abs(distance) / blend_s, MJ_PEAK_ACCELERATION * abs(distance) / blend_s**2


def steps_table(offsets, *, start_s: float, blend_s: float, hold_s: float) -> tuple[dict, list[float]]:
    """A [trajectory] table of minimum-jerk steps through the offsets (K, 6) in turn, each blended
    over blend_s and held for hold_s, the first starting at start_s; and the steps' start times."""
    steps, times, t = [], [], start_s
    for off in np.atleast_2d(np.asarray(offsets, dtype=float)):
        steps.append({"time_s": t, **{ax: float(v) for ax, v in zip(AXES, off)}})
        times.append(t)
        t += blend_s + hold_s
    return {"type": "steps", "blend_s": blend_s, "steps": steps}, times


def sine_table(components: dict[str, list[tuple[float, float, float]]], *, fade_in_s: float) -> dict:
    """A [trajectory] table of sums of sines: {axis: [(amplitude, frequency_hz, phase_rad), ...]}."""
    comps = {ax: [[float(a), float(f), float(p)] for a, f, p in rows] for ax, rows in components.items()}
    return {"type": "sines", "fade_in_s": fade_in_s, "components": comps}


@dataclass(frozen=True, kw_only=True)
class AccelerationDoublet(_AxisTrajectory):
    """A step of acceleration along one direction that returns to rest where it started: from
    start_s the offset's acceleration is +a for pulse_s, -a for 2 pulse_s, +a for pulse_s, then 0
    (velocity a pulse_s at most, offset a pulse_s^2 at most, both back to zero at the end).

    direction (6,): the unit offset (x, y, z [m], roll, pitch, yaw [rad]); acceleration [m/s^2 or
    rad/s^2 per unit direction] > 0; start_s >= 0 and pulse_s > 0 [s]. The steps of acceleration
    are exact (the leg references' acceleration feedforward sees them as steps)."""

    direction: tuple = (0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    acceleration: float = 0.1
    start_s: float = 0.5
    pulse_s: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        d = np.asarray(self.direction, dtype=float)
        if d.shape != (6,) or not np.all(np.isfinite(d)):
            raise ValueError(f"direction must be 6 finite numbers, got {self.direction!r}")
        if not (self.acceleration > 0 and self.pulse_s > 0 and self.start_s >= 0):
            raise ValueError("acceleration and pulse_s must be > 0, start_s >= 0")
        object.__setattr__(self, "direction", tuple(float(v) for v in d))

    def profile(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(offset, rate, acceleration) (N,) of the scalar motion along the direction."""
        a, T = self.acceleration, self.pulse_s
        u = np.asarray(t, dtype=float) - self.start_s
        # piecewise constant acceleration; integrate exactly on each piece
        edges = np.array([0.0, T, 3 * T, 4 * T])
        accel = np.array([a, -a, a])
        s, v, x = np.zeros_like(u), np.zeros_like(u), np.zeros_like(u)
        v0 = x0 = 0.0
        for k in range(3):
            lo, hi = edges[k], edges[k + 1]
            inside = (u >= lo) & (u < hi)
            tau = u[inside] - lo
            s[inside] = accel[k]
            v[inside] = v0 + accel[k] * tau
            x[inside] = x0 + v0 * tau + 0.5 * accel[k] * tau**2
            dt = hi - lo
            x0, v0 = x0 + v0 * dt + 0.5 * accel[k] * dt**2, v0 + accel[k] * dt
        return x, v, s

    def _axes(self, t):
        x, v, s = self.profile(t)
        d = np.asarray(self.direction)
        return x[:, None] * d, v[:, None] * d, s[:, None] * d

    @property
    def duration_hint(self) -> float | None:
        return self.start_s + 4.0 * self.pulse_s


@dataclass(frozen=True, kw_only=True)
class Delayed(_AxisTrajectory):
    """Another axis trajectory's offsets started delay_s [s] later; the home pose before that (the
    inner one must be at rest at its own t <= 0, like sums of sines with a fade-in)."""

    inner: _AxisTrajectory | None = None
    delay_s: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.inner is None or not self.delay_s >= 0:
            raise ValueError("Delayed needs an inner axis trajectory and delay_s >= 0")

    def _axes(self, t):
        q, qd, qdd = self.inner.offsets(t - self.delay_s)
        before = (t < self.delay_s)[:, None]
        return np.where(before, 0.0, q), np.where(before, 0.0, qd), np.where(before, 0.0, qdd)

    @property
    def duration_hint(self) -> float | None:
        inner = self.inner.duration_hint
        return None if inner is None else self.delay_s + inner
