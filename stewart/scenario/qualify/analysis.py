"""The qualification figures from recorded signals: pure functions of arrays, each checked on a
signal with a known answer (tests/test_qualify_analysis.py). Conventions: uniformly sampled time t
(N,) [s]; a degree of freedom's position [m or rad], velocity and acceleration in the home frame.

- `platform_motion(result, platform, pose0)`: the platform frame's offset from pose0 per degree of
  freedom in the trajectories' coordinates (x, y, z; roll, pitch, yaw of R0^T R, which are the
  rotation angles of a single-axis motion), its rates (MuJoCo's free-joint velocity in the home
  frame, Euler rates from the angular velocity) and their accelerations (central differences,
  low-passed at `band_hz`: the accelerometer's band).
- `fundamental(t, x, f)`: least-squares amplitude and phase at f, with an offset.
- `noise_ratio`: RMS of what is not the fundamental over the RMS of the fundamental (AGARD's
  acceleration noise), on a window of whole periods.
- `turnaround_bump`: the largest |acceleration - fundamental| within +-1/8 period of the commanded
  velocity's reversals, and the same outside those windows (so a bump can be told from noise).
- `hysteresis`: the width of the achieved-vs-commanded loop at the command's mid level (rising
  minus falling) over the loop's peak-to-peak height. A pure phase lag phi gives sin(phi).
- `plateau`: the steady velocity of a saturated move (the median over its low-acceleration part).
- `crossing_time`: the first time after t0 at which a signal reaches a fraction of a step and
  stays there for `hold_s` (dynamic threshold: 63 %; transport delay: 10 %).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from scipy.signal import butter, sosfiltfilt
from scipy.spatial.transform import Rotation

from stewart.core.rotations import quat_conj, quat_mul, quat_to_matrix

__all__ = ["ACCELERATION_BAND_HZ", "G", "crossing_time", "euler_rates", "fundamental", "hysteresis", "lowpass",
           "noise_ratio", "plateau", "platform_motion", "pose_offsets", "turnaround_bump", "whole_periods"]

G = 9.81  # [m/s^2] the model's gravity, for figures given in g
# The accelerometer's band [Hz]: above the platform's hydraulic and structural modes (20-50 Hz on
# the bundled platform), below the differencing noise near the Nyquist frequency (1 kHz at 0.5 ms).
ACCELERATION_BAND_HZ = 100.0


def lowpass(x: np.ndarray, dt: float, band_hz: float | None) -> np.ndarray:
    """Zero-phase 4th-order Butterworth low-pass at band_hz [Hz] along axis 0 (None: unchanged)."""
    if band_hz is None or band_hz >= 0.5 / dt or len(x) < 30:
        return np.asarray(x, dtype=float)
    sos = butter(4, band_hz, fs=1.0 / dt, output="sos")
    return sosfiltfilt(sos, np.asarray(x, dtype=float), axis=0)


def pose_offsets(pose: np.ndarray, pose0) -> np.ndarray:
    """(N, 6) offsets of poses (N, 7) from pose0 (7,) in its axes, in the trajectories' coordinates
    (stewart.motion.base): position [m], roll, pitch, yaw [rad] of R0^T R = Rz(yaw) Ry(pitch) Rx(roll)."""
    pose = np.asarray(pose, dtype=float)
    pose0 = np.asarray(pose0, dtype=float)
    rel = quat_mul(np.broadcast_to(quat_conj(pose0[3:]), (len(pose), 4)), pose[:, 3:])
    ypr = Rotation.from_quat(rel, scalar_first=True).as_euler("ZYX")
    return np.hstack([(pose[:, :3] - pose0[:3]) @ quat_to_matrix(pose0[3:]), ypr[:, ::-1]])


def euler_rates(angles: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Rates (N, 3) of (roll, pitch, yaw) from the angular velocity omega (N, 3) in the parent
    frame: omega = E(pitch, yaw) rates, the map of stewart.motion.base._rpy_rates, inverted."""
    th, ps = angles[:, 1], angles[:, 2]
    ct, st, cp, sp = np.cos(th), np.sin(th), np.cos(ps), np.sin(ps)
    e = np.zeros((len(angles), 3, 3))
    e[:, 0, 0], e[:, 0, 1] = cp * ct, -sp
    e[:, 1, 0], e[:, 1, 1] = sp * ct, cp
    e[:, 2, 0], e[:, 2, 2] = -st, 1.0
    return np.linalg.solve(e, omega[:, :, None])[:, :, 0]


def platform_motion(result, platform, pose0, *, band_hz: float | None = ACCELERATION_BAND_HZ) -> dict:
    """{"t", "position", "velocity", "acceleration"}: (N,) and three (N, 6) arrays of the platform
    frame's offset from pose0 (7,) in the trajectories' coordinates (`pose_offsets`) and their
    rates (module docstring)."""
    t = np.asarray(result.t, dtype=float)
    pose = np.asarray(result.pose, dtype=float)
    pose0 = np.asarray(pose0, dtype=float)
    r0 = quat_to_matrix(pose0[3:])
    position = pose_offsets(pose, pose0)
    d = platform.free_dof_adr
    qvel = np.asarray(result.qvel, dtype=float)
    rot = quat_to_matrix(pose[:, 3:])  # MuJoCo's free joint: angular velocity in the body frame
    omega = np.einsum("nij,nj->ni", rot, qvel[:, d + 3:d + 6]) @ r0
    velocity = np.hstack([qvel[:, d:d + 3] @ r0, euler_rates(position[:, 3:], omega)])
    dt = float(t[1] - t[0]) if len(t) > 1 else 1.0
    acceleration = lowpass(np.gradient(velocity, dt, axis=0), dt, band_hz) if len(t) > 2 \
        else np.zeros_like(velocity)
    return {"t": t, "position": position, "velocity": velocity, "acceleration": acceleration}


def whole_periods(t: np.ndarray, t_start: float, f_hz: float, periods: int | None = None) -> slice:
    """The samples of the largest whole number of periods of f (or `periods` of them) from t_start."""
    dt = float(t[1] - t[0])
    i0 = int(np.searchsorted(t, t_start - 1e-9))
    n_period = 1.0 / (f_hz * dt)
    available = (len(t) - i0) / n_period
    k = int(math.floor(available + 1e-9)) if periods is None else int(periods)
    if k < 1 or k > available + 1e-9:
        raise ValueError(f"the record holds {available:.2f} periods of {f_hz:g} Hz after {t_start:g} s")
    return slice(i0, i0 + int(round(k * n_period)))


def fundamental(t: np.ndarray, x: np.ndarray, f_hz: float) -> tuple[float, float, np.ndarray]:
    """(amplitude, phase [rad], fitted (N,)) of x ~ c + A sin(2 pi f t + phase), least squares."""
    w = 2.0 * math.pi * f_hz
    basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    c, *_ = np.linalg.lstsq(basis, x, rcond=None)
    return float(math.hypot(c[0], c[1])), float(math.atan2(c[1], c[0])), basis @ c


def noise_ratio(t: np.ndarray, a: np.ndarray, f_hz: float) -> float:
    """RMS(a - fundamental) / RMS(fundamental) over t (whole periods of f; the offset is removed
    with the fundamental)."""
    amp, _, fit = fundamental(t, a, f_hz)
    if amp == 0.0:
        return math.inf
    return float(np.sqrt(np.mean((a - fit) ** 2)) / (amp / math.sqrt(2.0)))


def turnaround_bump(t: np.ndarray, a: np.ndarray, v_command: np.ndarray, f_hz: float) -> tuple[float, float]:
    """(peak |a - fundamental| within +-1/(8 f) of the commanded velocity's sign changes, the same
    outside those windows) [units of a]; nan when the command never reverses in the window."""
    _, _, fit = fundamental(t, a, f_hz)
    residual = np.abs(a - fit)
    s = np.sign(v_command)
    flips = np.flatnonzero(s[1:] * s[:-1] < 0)
    if flips.size == 0:
        return math.nan, float(residual.max())
    near = np.zeros(len(t), dtype=bool)
    half = 1.0 / (8.0 * f_hz)
    for i in flips:
        near |= np.abs(t - t[i]) <= half
    inside = float(residual[near].max())
    outside = float(residual[~near].max()) if (~near).any() else math.nan
    return inside, outside


def hysteresis(x_command: np.ndarray, y: np.ndarray, v_command: np.ndarray) -> float:
    """(y rising - y falling at the command's mid level) / peak-to-peak of y over one period or
    more; rising / falling by the sign of the commanded velocity; the width of the loop's crossings
    is averaged over the crossings found."""
    mid = 0.5 * (float(np.max(x_command)) + float(np.min(x_command)))
    c = x_command - mid
    idx = np.flatnonzero(c[:-1] * c[1:] <= 0)
    rising, falling = [], []
    for i in idx:
        if c[i] == c[i + 1]:
            continue
        frac = c[i] / (c[i] - c[i + 1])
        value = y[i] + frac * (y[i + 1] - y[i])
        (rising if v_command[i] > 0 else falling).append(value)
    height = float(np.max(y) - np.min(y))
    if not rising or not falling or height == 0.0:
        return math.nan
    return float((np.mean(falling) - np.mean(rising)) / height)


def plateau(v: np.ndarray, a: np.ndarray, sign: float, *, speed_share: float = 0.5,
            acceleration_share: float = 0.05) -> float:
    """The steady velocity of a saturated move toward `sign`: the median of v over the samples
    with sign v >= speed_share of its peak and |a| <= acceleration_share of the peak |a| (the
    plateau, without the overshoot at its start or the braking at its end); nan without one."""
    vs = sign * np.asarray(v, dtype=float)
    peak_v, peak_a = float(vs.max()), float(np.abs(a).max())
    if peak_v <= 0.0:
        return math.nan
    steady = (vs >= speed_share * peak_v) & (np.abs(a) <= acceleration_share * peak_a)
    return float(sign * np.median(vs[steady])) if steady.any() else math.nan


def crossing_time(t: np.ndarray, x: np.ndarray, t0: float, level: float, *, hold_s: float = 0.0) -> float:
    """The first time after t0 at which x reaches `level` (toward its sign) and stays beyond it for
    hold_s, minus t0 [s]; nan when it never does."""
    after = t >= t0 - 1e-12
    xs = x * math.copysign(1.0, level)  # toward the level's sign
    beyond = (xs >= abs(level)) & after
    idx = np.flatnonzero(beyond)
    if idx.size == 0:
        return math.nan
    dt = float(t[1] - t[0])
    need = max(1, int(round(hold_s / dt)))
    run_start, run = idx[0], 1
    for prev, cur in itertools.pairwise(idx):
        if run >= need:
            break
        if cur == prev + 1:
            run += 1
        else:
            run_start, run = cur, 1
    if run < need:
        return math.nan
    i = run_start
    if i > 0 and after[i - 1]:  # interpolate between the samples either side of the level
        x0, x1 = xs[i - 1], xs[i]
        frac = (abs(level) - x0) / (x1 - x0) if x1 != x0 else 0.0
        return float(t[i - 1] + frac * dt - t0)
    return float(t[i] - t0)
