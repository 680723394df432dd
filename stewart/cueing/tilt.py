"""Tilt coordination: the tilt that makes gravity supply a low-frequency specific force, and the
rate- and acceleration-limited tracker that brings the cab there below the canals' threshold.

Target (exact, not small-angle): with R = Rz(yaw) Ry(pitch) Rx(roll) the cab feels
R^T (0, 0, g) = g (-sin(pitch), cos(pitch) sin(roll), cos(pitch) cos(roll)), so a low-passed
specific force (f_x, f_y) is rendered by

    pitch* = -asin(f_x / g),        roll* = asin(f_y / (g cos(pitch*))),

each sine clipped to sin(tilt_limit). The targets' rates and accelerations follow by the chain
rule from the low-pass states (its output and two derivatives, stewart.cueing.filters), so the
tracker can feed them forward.

Tracker per axis (angle theta, rate theta'): the commanded acceleration

    theta'' = theta*'' + 2 w_t (theta*' - theta') + w_t^2 (theta* - theta)

is clipped to +-tilt_acceleration_limit and then to the interval that keeps |theta'| <= the tilt
rate limit at the end of the step; theta'' is held over the step and theta, theta' advance
exactly (theta' is linear inside the step), so |theta'| never exceeds the rate limit and
|theta''| never exceeds the acceleration limit (both intervals contain 0, so they always meet).
Inside both limits the tracker follows the target exactly (the feedforward), outside them it
recovers critically damped at w_t.
"""

from __future__ import annotations

import numpy as np

__all__ = ["tilt_targets", "tracker_step"]


def _asin_chain(v: np.ndarray, dv: np.ndarray, ddv: np.ndarray, limit_sin: float):
    """asin(v) and its two time derivatives; beyond +-limit_sin the angle holds (rates 0)."""
    clipped = np.abs(v) >= limit_sin
    vc = np.clip(v, -limit_sin, limit_sin)
    root = np.sqrt(1.0 - vc * vc)
    ang = np.arcsin(vc)
    rate = np.where(clipped, 0.0, dv / root)
    acc = np.where(clipped, 0.0, ddv / root + vc * dv * dv / root**3)
    return ang, rate, acc


def tilt_targets(fx, fy, g: float, limit_rad: float):
    """(roll*, pitch*) and their rates and accelerations [rad, rad/s, rad/s^2] from the low-passed
    specific force: fx, fy each a triple (value [m/s^2], rate, acceleration)."""
    s_lim = float(np.sin(limit_rad))
    (x, dx, ddx), (y, dy, ddy) = fx, fy
    p, dp, ddp = _asin_chain(np.asarray(x) / g, np.asarray(dx) / g, np.asarray(ddx) / g, s_lim)
    p, dp, ddp = -p, -dp, -ddp
    c = np.cos(p)
    dc = -np.sin(p) * dp
    ddc = -np.cos(p) * dp * dp - np.sin(p) * ddp
    gc = g * c
    v = y / gc
    dv = dy / gc - y * dc / (gc * c)
    ddv = ddy / gc - 2.0 * dy * dc / (gc * c) - y * ddc / (gc * c) + 2.0 * y * dc * dc / (gc * c * c)
    r, dr, ddr = _asin_chain(v, dv, ddv, s_lim)
    return (r, dr, ddr), (p, dp, ddp)


def tracker_step(angle, rate, target, target_rate, target_acc, *, h: float, omega: float,
                 rate_limit: float, acc_limit: float):
    """One step of the limited tracker (arrays per axis): returns (acceleration held over the step,
    angle and rate at the step's end)."""
    angle = np.asarray(angle, dtype=float)
    rate = np.asarray(rate, dtype=float)
    cmd = target_acc + 2.0 * omega * (target_rate - rate) + omega * omega * (target - angle)
    acc = np.clip(cmd, -acc_limit, acc_limit)
    acc = np.clip(acc, (-rate_limit - rate) / h, (rate_limit - rate) / h)
    return acc, angle + rate * h + 0.5 * acc * h * h, rate + acc * h
