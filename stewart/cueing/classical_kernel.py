"""The classical washout's steps compiled (numba): `ClassicalWashout.step` (classical.py, numpy) is
its readable twin, operation for operation; tests/test_cueing_classical.py checks that both give
the same set points (rtol 1e-12). ~1 us per step against ~150 us for the numpy step.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["classical_steps"]


@njit(cache=True)
def _asin_chain(v, dv, ddv, limit_sin):
    if abs(v) >= limit_sin:
        return math.copysign(math.asin(limit_sin), v), 0.0, 0.0
    root = math.sqrt(1.0 - v * v)
    return math.asin(v), dv / root, ddv / root + v * dv * dv / root**3


@njit(cache=True)
def classical_steps(f, w, h, g, k_f, lim_f, k_w, lim_w, phi_t, gam_t, d_t, phi_r, gam_r, d_r, phi_l, gam_l, d_l,
                    w2, w_f, tilt_limit, omega_t, rate_limit, acc_limit, x_t, x_r, x_l, tilt, tilt_rate,
                    q_out, qd_out, qdd_out):
    """Steps k = 0 .. N-1 for the inputs f (N, 3) [m/s^2], w (N, 3) [rad/s]; the states x_t (3, 3),
    x_r (3, 3), x_l (2, 2), tilt (2,), tilt_rate (2,) are advanced in place."""
    n = f.shape[0]
    s_lim = math.sin(tilt_limit)
    f_s = np.empty(3)
    w_s = np.empty(3)
    a_in = np.empty(3)
    rate_in = np.empty(3)
    new_t = np.empty(3)
    new_r = np.empty(2)
    for k in range(n):
        for i in range(3):
            dev = k_f[i] * (f[k, i] - (g if i == 2 else 0.0))
            dev = min(max(dev, -lim_f[i]), lim_f[i])
            f_s[i] = dev + (g if i == 2 else 0.0)
            w_s[i] = min(max(k_w[i] * w[k, i], -lim_w[i]), lim_w[i])
        roll = w_f * x_r[0, 1] + tilt[0]
        pitch = w_f * x_r[1, 1] + tilt[1]
        yaw = w_f * x_r[2, 1]
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        cy, sy = math.cos(yaw), math.sin(yaw)
        a_in[0] = (cy * cp) * f_s[0] + (cy * sp * sr - sy * cr) * f_s[1] + (cy * sp * cr + sy * sr) * f_s[2]
        a_in[1] = (sy * cp) * f_s[0] + (sy * sp * sr + cy * cr) * f_s[1] + (sy * sp * cr - cy * sr) * f_s[2]
        a_in[2] = (-sp) * f_s[0] + (cp * sr) * f_s[1] + (cp * cr) * f_s[2] - g
        tp = math.tan(pitch)
        rate_in[0] = 1.0 * w_s[0] + (sr * tp) * w_s[1] + (cr * tp) * w_s[2]
        rate_in[1] = 0.0 * w_s[0] + cr * w_s[1] + (-sr) * w_s[2]
        rate_in[2] = 0.0 * w_s[0] + (sr / cp) * w_s[1] + (cr / cp) * w_s[2]
        for i in range(3):
            q_out[k, i] = x_t[i, 1]
            qd_out[k, i] = x_t[i, 2]
            qdd_out[k, i] = a_in[i] - (x_t[i, 0] * d_t[i, 0] + x_t[i, 1] * d_t[i, 1] + x_t[i, 2] * d_t[i, 2])
        for i in range(3):
            qd_out[k, 3 + i] = w_f * x_r[i, 2]
            qdd_out[k, 3 + i] = w_f * (rate_in[i] - (x_r[i, 0] * d_r[i, 0] + x_r[i, 1] * d_r[i, 1]
                                                    + x_r[i, 2] * d_r[i, 2]))
        # Tilt targets from the low-passed f_x, f_y (value, rate, acceleration inside the step).
        yx, dyx = w2 * x_l[0, 0], w2 * x_l[0, 1]
        ddyx = w2 * (f_s[0] - d_l[0] * x_l[0, 0] - d_l[1] * x_l[0, 1])
        yy, dyy = w2 * x_l[1, 0], w2 * x_l[1, 1]
        ddyy = w2 * (f_s[1] - d_l[0] * x_l[1, 0] - d_l[1] * x_l[1, 1])
        p, dp, ddp = _asin_chain(yx / g, dyx / g, ddyx / g, s_lim)
        p, dp, ddp = -p, -dp, -ddp
        c = math.cos(p)
        dc = -math.sin(p) * dp
        ddc = -math.cos(p) * dp * dp - math.sin(p) * ddp
        gc = g * c
        v = yy / gc
        dv = dyy / gc - yy * dc / (gc * c)
        ddv = ddyy / gc - 2.0 * dyy * dc / (gc * c) - yy * ddc / (gc * c) + 2.0 * yy * dc * dc / (gc * c * c)
        r, dr, ddr = _asin_chain(v, dv, ddv, s_lim)
        q_out[k, 3] = roll
        q_out[k, 4] = pitch
        q_out[k, 5] = yaw
        for j in range(2):
            target, target_rate, target_acc = (r, dr, ddr) if j == 0 else (p, dp, ddp)
            cmd = target_acc + 2.0 * omega_t * (target_rate - tilt_rate[j]) + omega_t * omega_t * (target - tilt[j])
            acc = min(max(cmd, -acc_limit), acc_limit)
            acc = min(max(acc, (-rate_limit - tilt_rate[j]) / h), (rate_limit - tilt_rate[j]) / h)
            qd_out[k, 3 + j] += tilt_rate[j]
            qdd_out[k, 3 + j] += acc
            tilt[j] = tilt[j] + tilt_rate[j] * h + 0.5 * acc * h * h
            tilt_rate[j] = tilt_rate[j] + acc * h
        # Advance the linear states (zero-order hold of the inputs).
        for i in range(3):
            for a in range(3):
                new_t[a] = (phi_t[i, a, 0] * x_t[i, 0] + phi_t[i, a, 1] * x_t[i, 1] + phi_t[i, a, 2] * x_t[i, 2]
                            + gam_t[i, a] * a_in[i])
            for a in range(3):
                x_t[i, a] = new_t[a]
            for a in range(3):
                new_t[a] = (phi_r[i, a, 0] * x_r[i, 0] + phi_r[i, a, 1] * x_r[i, 1] + phi_r[i, a, 2] * x_r[i, 2]
                            + gam_r[i, a] * rate_in[i])
            for a in range(3):
                x_r[i, a] = new_t[a]
        for i in range(2):
            for a in range(2):
                new_r[a] = phi_l[a, 0] * x_l[i, 0] + phi_l[a, 1] * x_l[i, 1] + gam_l[a] * f_s[i]
            for a in range(2):
                x_l[i, a] = new_r[a]
