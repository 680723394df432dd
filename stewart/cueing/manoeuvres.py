"""Bundled vehicle manoeuvres from small documented models (docs/cueing.md "Vehicle models").

Car, lateral: the linear single-track ("bicycle") model at constant speed U (Rajamani, Vehicle
Dynamics and Control, 2nd ed. 2012, sec. 2.3; his example car: m = 1573 kg, I_z = 2873 kg m^2,
l_f = 1.1 m, l_r = 1.58 m, cornering stiffness 80 kN/rad front and rear):

    m (v_y' + U r) = F_f + F_r,   I_z r' = l_f F_f - l_r F_r,
    F_f = C_f (delta - (v_y + l_f r) / U),   F_r = C_r (-(v_y - l_r r) / U),

integrated exactly per step (matrix exponential, steering held over 1 ms). At the driver's head
d = (d_x, d_y, d_z) from the centre of mass (a rigid body: no roll or pitch of the body), in the
vehicle frame (x forward, y left, z up):

    f = (-r v_y - r' d_y - r^2 d_x,  v_y' + U r + r' d_x - r^2 d_y,  g),   omega = (0, 0, r).

lane_change: one period of sine steering (a single lane change); slalom: `cycles` periods; the
steering amplitude is scaled so that the peak lateral specific force equals `peak_lateral_m_s2`
(the lateral force is linear in it). Car, longitudinal (braking): a point mass decelerating at
`deceleration_m_s2` with a linear onset over `onset_s` from `speed_m_s` until it stops (the
deceleration then drops to 0 over `onset_s`, the stopping jerk softened), f = (-a, 0, g).
step: a sustained specific force (f_x, f_y) reached by a minimum-jerk ramp over `ramp_s`.
random: seeded band-limited Gaussian vehicle motion in all six cues (`_random`), for held-out tests.
Every manoeuvre starts with `lead_s` at rest and ends `tail_s` after the motion; samples at 1 ms.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.linalg import expm

from stewart.core.checks import show
from stewart.core.errors import ConfigError
from stewart.cueing.params import Param, parse
from stewart.cueing.vehicle import GRAVITY_M_S2, VehicleMotion

SAMPLE_S = 1e-3  # [s] the manoeuvres' sample period
MAX_MANOEUVRE_S = 600.0  # [s] longest manoeuvre (600k samples; longer vehicle motion comes as a CSV)
_CAR = "Rajamani 2012, sec. 2.3 example car"
_COMMON = {
    "lead_s": Param(1.0, "s", 0.0, 60.0, "time at rest before the manoeuvre", "design choice"),
    "tail_s": Param(4.0, "s", 0.0, 60.0, "time after the manoeuvre", "design choice: the washout's return"),
}
_LATERAL = {
    "speed_m_s": Param(20.0, "m/s", 0.0, 100.0, "constant forward speed U", "72 km/h, a country road",
                       positive=True),
    "peak_lateral_m_s2": Param(3.0, "m/s^2", 0.0, 9.0, "peak lateral specific force at the driver",
                               "0.3 g: a brisk lane change, in the linear-tyre range", positive=True),
    "period_s": Param(3.0, "s", 0.0, 60.0, "period of the sine steering", "a 3 s lane change at 72 km/h",
                      positive=True),
    "mass_kg": Param(1573.0, "kg", 0.0, 1e5, "vehicle mass m", _CAR, positive=True),
    "yaw_inertia_kg_m2": Param(2873.0, "kg m^2", 0.0, 1e6, "yaw inertia I_z", _CAR, positive=True),
    "front_axle_m": Param(1.1, "m", 0.0, 10.0, "centre of mass to front axle l_f", _CAR, positive=True),
    "rear_axle_m": Param(1.58, "m", 0.0, 10.0, "centre of mass to rear axle l_r", _CAR, positive=True),
    "front_stiffness_n_rad": Param(8e4, "N/rad", 0.0, 1e7, "front cornering stiffness C_f", _CAR, positive=True),
    "rear_stiffness_n_rad": Param(8e4, "N/rad", 0.0, 1e7, "rear cornering stiffness C_r", _CAR, positive=True),
    "driver_offset_m": Param((0.2, 0.37, 0.5), "m", -5.0, 5.0, "driver's head from the centre of mass",
                             "a left-hand-drive seat: 0.37 m left of the centre line"),
}
MANOEUVRES: dict[str, dict[str, Param]] = {
    "lane_change": {**_LATERAL, **_COMMON},
    "slalom": {**_LATERAL, "period_s": Param(2.4, "s", 0.0, 60.0, "steering period (two cones)",
                                             "a cone every 24 m at 20 m/s", positive=True),
               "cycles": Param(3.0, "-", 1.0, 100.0, "number of steering periods", "design choice"), **_COMMON},
    "braking": {"speed_m_s": Param(20.0, "m/s", 0.0, 100.0, "initial speed", "72 km/h", positive=True),
                "deceleration_m_s2": Param(6.0, "m/s^2", 0.0, 12.0, "braking deceleration",
                                           "0.6 g: firm braking on a dry road", positive=True),
                "onset_s": Param(0.4, "s", 0.0, 10.0, "linear rise (and fall) of the deceleration",
                                 "design choice: a brake pedal applied in 0.4 s", positive=True),
                **_COMMON},
    "step": {"f_x": Param(2.0, "m/s^2", -9.0, 9.0, "sustained longitudinal specific force", "the issue's check"),
             "f_y": Param(0.0, "m/s^2", -9.0, 9.0, "sustained lateral specific force", "design choice"),
             "ramp_s": Param(0.5, "s", 0.0, 60.0, "minimum-jerk ramp to the sustained value", "design choice"),
             "hold_s": Param(40.0, "s", 0.0, 540.0, "time the force is held", "the washout's return (~5/w_b)"),
             **_COMMON},
    "random": {"seed": Param(0.0, "-", 0.0, 2.0**31, "seed of the random generator (an integer)", "design choice"),
               "duration_s": Param(30.0, "s", 0.0, 540.0, "length of the random motion", "design choice",
                                   positive=True),
               "rms_m_s2": Param((1.0, 1.0, 0.3), "m/s^2", 0.0, 9.0, "RMS of f_x, f_y, f_z - g",
                                 "design choice: a brisk drive"),
               "rms_deg_s": Param((2.0, 2.0, 5.0), "deg/s", 0.0, 100.0, "RMS of the roll, pitch, yaw rate",
                                  "design choice"),
               "bandwidth_hz": Param(0.5, "Hz", 0.0, 20.0, "corner of the second-order low-pass (damping 0.7) "
                                     "that shapes the white noise", "design choice: driver and road inputs",
                                     positive=True),
               **_COMMON},
}

__all__ = ["MANOEUVRES", "SAMPLE_S", "manoeuvre"]


def _smooth(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * u * (10.0 + u * (-15.0 + 6.0 * u))


def _bicycle(p: dict, steer: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(v_y, r, and their derivatives (N, 2)) for the steering angle samples [rad] held over h."""
    m, iz, lf, lr = p["mass_kg"], p["yaw_inertia_kg_m2"], p["front_axle_m"], p["rear_axle_m"]
    cf, cr, u = p["front_stiffness_n_rad"], p["rear_stiffness_n_rad"], p["speed_m_s"]
    a = np.array([[-(cf + cr) / (m * u), -(cf * lf - cr * lr) / (m * u) - u],
                  [-(cf * lf - cr * lr) / (iz * u), -(cf * lf * lf + cr * lr * lr) / (iz * u)]])
    b = np.array([cf / m, cf * lf / iz])
    aug = np.zeros((3, 3))
    aug[:2, :2], aug[:2, 2] = a * h, b * h
    e = expm(aug)
    phi, gam = e[:2, :2], e[:2, 2]
    x = np.zeros(2)
    states = np.empty((steer.size, 2))
    for k, d in enumerate(steer):
        states[k] = x
        x = phi @ x + gam * d
    rates = states @ a.T + steer[:, None] * b[None, :]
    return states, rates, a


def _head_cues(p: dict, steer: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(f (N, 3), omega (N, 3)) at the driver's head for the steering samples [rad]."""
    states, rates, _ = _bicycle(p, steer, h)
    u = p["speed_m_s"]
    dx, dy, _dz = p["driver_offset_m"]
    vy, r = states[:, 0], states[:, 1]
    vyd, rd = rates[:, 0], rates[:, 1]
    f = np.stack([-r * vy - rd * dy - r * r * dx, vyd + u * r + rd * dx - r * r * dy,
                  np.full(steer.size, GRAVITY_M_S2)], axis=1)
    omega = np.stack([np.zeros(steer.size), np.zeros(steer.size), r], axis=1)
    return f, omega


def _lateral(p: dict, name: str) -> VehicleMotion:
    h = SAMPLE_S
    cycles = 1.0 if name == "lane_change" else p["cycles"]
    dur = p["lead_s"] + cycles * p["period_s"] + p["tail_s"]
    t = np.arange(int(round(dur / h)) + 1) * h
    phase = (t - p["lead_s"]) / p["period_s"]
    unit = np.where((phase >= 0) & (phase <= cycles), np.sin(2 * np.pi * phase), 0.0)  # 1 rad amplitude
    states, rates, _ = _bicycle(p, unit, h)
    # The lateral force's linear part v_y' + U r + r' d_x is linear in the steering: scale it once
    # (the -r^2 d_y term adds < 1 % at the bundled peaks).
    linear = rates[:, 0] + p["speed_m_s"] * states[:, 1] + rates[:, 1] * p["driver_offset_m"][0]
    amplitude_rad = p["peak_lateral_m_s2"] / float(np.max(np.abs(linear)))
    f, omega = _head_cues(p, amplitude_rad * unit, h)
    return VehicleMotion(t, f, omega, name=name)


def _braking(p: dict) -> VehicleMotion:
    h = SAMPLE_S
    a, on, v0 = p["deceleration_m_s2"], p["onset_s"], p["speed_m_s"]
    t_stop = v0 / a  # the rise and the fall each lose a on / 2: in all a t_stop = v0
    dur = p["lead_s"] + t_stop + on + p["tail_s"]
    t = np.arange(int(round(dur / h)) + 1) * h
    tb = t - p["lead_s"]
    rise = np.clip(tb / on, 0.0, 1.0)
    fall = np.clip((t_stop + on - tb) / on, 0.0, 1.0)  # the deceleration ends over one onset at the stop
    decel = a * np.minimum(rise, fall) * (tb >= 0)
    f = np.stack([-decel, np.zeros(t.size), np.full(t.size, GRAVITY_M_S2)], axis=1)
    return VehicleMotion(t, f, np.zeros((t.size, 3)), name="braking")


def _step(p: dict) -> VehicleMotion:
    h = SAMPLE_S
    dur = p["lead_s"] + p["ramp_s"] + p["hold_s"] + p["tail_s"]
    t = np.arange(int(round(dur / h)) + 1) * h
    s = _smooth((t - p["lead_s"]) / p["ramp_s"]) if p["ramp_s"] > 0 else (t >= p["lead_s"]).astype(float)
    f = np.stack([p["f_x"] * s, p["f_y"] * s, np.full(t.size, GRAVITY_M_S2)], axis=1)
    return VehicleMotion(t, f, np.zeros((t.size, 3)), name="step")


def _random(p: dict) -> VehicleMotion:
    """Gaussian white noise through a second-order low-pass (exact discretisation, damping 0.7),
    scaled to the RMS per channel, faded in and out over 1 s (minimum jerk) inside the manoeuvre."""
    h = SAMPLE_S
    if float(p["seed"]) != int(p["seed"]):
        raise ConfigError(f"seed = {p['seed']!r}; give an integer", key="seed")
    dur = p["lead_s"] + p["duration_s"] + p["tail_s"]
    t = np.arange(int(round(dur / h)) + 1) * h
    w, z = 2.0 * np.pi * p["bandwidth_hz"], 0.7
    phi = expm(np.array([[0.0, 1.0], [-w * w, -2.0 * z * w]]) * h)
    noise = np.random.default_rng(int(p["seed"])).standard_normal((t.size, 6))
    x = np.zeros((2, 6))
    out = np.empty((t.size, 6))
    for k in range(t.size):
        out[k] = x[0]
        x = phi @ x + np.array([[0.0], [1.0]]) * noise[k]
    tm = t - p["lead_s"]
    fade = _smooth(tm / 1.0) * _smooth((p["duration_s"] - tm) / 1.0)
    inside = (tm >= 0) & (tm <= p["duration_s"])
    scale = np.concatenate([p["rms_m_s2"], np.radians(p["rms_deg_s"])])
    std = out[inside].std(axis=0)
    out = out / np.where(std > 0, std, 1.0) * scale * fade[:, None]
    f = out[:, :3] + np.array([0.0, 0.0, GRAVITY_M_S2])
    return VehicleMotion(t, f, out[:, 3:], name="random")


def manoeuvre(name: str, params: Mapping[str, Any] | None = None) -> VehicleMotion:
    """The bundled manoeuvre `name` (MANOEUVRES) with `params` over its defaults (validated)."""
    if not isinstance(name, str) or name not in MANOEUVRES:
        raise ConfigError(f"manoeuvre = {show(name, 30)}; use one of {', '.join(MANOEUVRES)}", key="manoeuvre")
    p = parse(MANOEUVRES[name], dict(params or {}), f"manoeuvre {name!r}")
    if name in ("lane_change", "slalom"):
        length = (1.0 if name == "lane_change" else p["cycles"]) * p["period_s"]
    elif name == "braking":
        length = p["speed_m_s"] / p["deceleration_m_s2"] + p["onset_s"]
    elif name == "random":
        length = p["duration_s"]
    else:
        length = p["ramp_s"] + p["hold_s"]
    if p["lead_s"] + length + p["tail_s"] > MAX_MANOEUVRE_S:
        raise ConfigError(f"manoeuvre {name!r} lasts {p['lead_s'] + length + p['tail_s']:g} s, above "
                          f"{MAX_MANOEUVRE_S:g} s; shorten it or give the vehicle motion as a CSV", key="manoeuvre")
    if name in ("lane_change", "slalom"):
        return _lateral(p, name)
    if name == "braking":
        return _braking(p)
    if name == "random":
        return _random(p)
    return _step(p)
