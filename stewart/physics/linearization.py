"""Linearisation of one valve-cylinder leg driving a mass (hydraulics.md sections 2.1-2.3, 2.5).

`linearize(params, x0, u0, mass_kg, load_force_n)` solves the consistent moving operating point
(v0, p10, p20 from dp/dt = 0 and dv/dt = 0 at spool u0, position frozen at x0) and returns the
valve coefficients, the hydraulic stiffness, omega_h, xi_h, the velocity gain and the linear
state-space models. Load convention: F_L [N] resists extension, m dv/dt = A1 p1 - A2 p2 - F_f - F_L.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stewart.core.errors import ConfigError
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.hydraulics import (
    chamber_volumes,
    friction_force,
    pressure_rates,
    signed_sqrt,
    signed_sqrt_slope,
)

__all__ = [
    "Linearization",
    "friction_slope",
    "hydraulic_stiffness",
    "linearize",
    "min_stiffness_position",
]


@dataclass(frozen=True)
class Linearization:
    """Linear model of one leg at an operating point. Units in brackets.

    States of (a, b): [x [m], v [m/s], p1 [Pa], p2 [Pa]] (deviations), input spool [-].
    States of (a_full, b_full): the same plus [spool [-], spool rate [1/s]], input u_cmd [-].
    kc1, kc2 include the valve edges, the valve null leakage (2 Kl) and external leakage Ce.
    """

    x0: float  # [m]
    u0: float  # [-]
    v0: float  # [m/s]
    p10: float  # [Pa]
    p20: float  # [Pa]
    load_force_n: float  # [N]
    mass_kg: float  # [kg]
    damping_n_s_per_m: float  # b used in the linear model [N s/m]
    Kq1: float  # dQ1/du [m^3/s]
    Kq2: float  # -dQ2/du [m^3/s]
    kc1: float  # -dQ1/dp1 + Ce [m^3/(s Pa)]
    kc2: float  # -dQ2/dp2 + Ce [m^3/(s Pa)]
    ci: float  # internal leakage [m^3/(s Pa)]
    V1: float  # [m^3]
    V2: float  # [m^3]
    k_h: float  # beta (A1^2/V1 + A2^2/V2) [N/m]
    omega_h: float  # [rad/s]
    xi_h: float  # [-]
    K_v: float  # DC velocity gain [m/s per unit spool]
    x_star: float  # position of minimum stiffness [m]
    omega_h_min: float  # omega_h at x_star [rad/s]
    a: np.ndarray
    b: np.ndarray
    a_full: np.ndarray
    b_full: np.ndarray

    def reduced_tf(self):
        """(num, den) of x/u ~ K_v w^2 / (s (s^2 + 2 xi w s + w^2)) (spool excluded)."""
        w, z = self.omega_h, self.xi_h
        return np.array([self.K_v * w * w]), np.array([1.0, 2 * z * w, w * w, 0.0])

    def eigenvalues(self, full: bool = False) -> np.ndarray:
        return np.linalg.eigvals(self.a_full if full else self.a)


def hydraulic_stiffness(x, params: HydraulicParams):
    """k_h(x) = beta (A1^2/V1 + A2^2/V2) [N/m] (two chamber springs in parallel)."""
    v1, v2 = chamber_volumes(x, params)
    return params.bulk_modulus_pa * (params.cap_area_m2**2 / v1 + params.rod_area_m2**2 / v2)


def min_stiffness_position(params: HydraulicParams) -> float:
    """x* [m] where V2 = alpha^(3/2) V1, the minimum of k_h(x), clipped into [0, S]."""
    r = params.area_ratio**1.5
    xs = (params.dead_volume_rod_m3 + params.rod_area_m2 * params.stroke_m - r * params.dead_volume_cap_m3) / (
        params.rod_area_m2 + r * params.cap_area_m2)
    return float(min(max(xs, 0.0), params.stroke_m))


def friction_slope(v: float, params: HydraulicParams) -> float:
    """dF_f/dv of the full friction model [N s/m]."""
    fc, fs = params.coulomb_friction_n, params.static_friction_n
    vs, ve = params.stribeck_velocity_m_per_s, params.friction_regularization_velocity_m_per_s
    e = math.exp(-((v / vs) ** 2))
    g = fc + (fs - fc) * e
    dg = -(fs - fc) * 2.0 * v / vs**2 * e
    th = math.tanh(v / ve)
    return dg * th + g * (1.0 - th * th) / ve + params.viscous_friction_n_s_per_m


def _steady_guess(params: HydraulicParams, u0: float, load: float):
    """Closed form of hydraulics.md 1.7 (no leakage) as the starting point."""
    ps, pt, al = params.supply_pressure_pa, params.tank_pressure_pa, params.area_ratio
    kv, a1 = params.valve_coefficient, params.cap_area_m2
    pl = load / a1
    if u0 > 0:
        d = max((ps - al * pt - pl) / (1 + al**3), 0.0)
        p1 = ps - d
        p2 = pt + al**2 * d
        v = kv * u0 / a1 * math.sqrt(d)
    elif u0 < 0:
        d = max((al * ps - pt + pl) / (1 + al**3), 0.0)
        p1 = pt + d
        p2 = ps - al**2 * d
        v = -kv * abs(u0) / a1 * math.sqrt(d)
    else:
        a2 = params.rod_area_m2
        p1 = (load + a2 * (ps + pt)) / (a1 + a2)
        p2, v = ps + pt - p1, 0.0
    return v, p1, p2


def linearize(params: HydraulicParams, x0: float, u0: float, mass_kg: float,
              load_force_n: float = 0.0, friction: str = "viscous") -> Linearization:
    """Linear model at the consistent moving point (x0 [m], spool u0 [-], mass [kg], load [N]).

    friction="viscous": only b enters (steady balance and damping) - the co-simulation's view,
    where Coulomb friction is MuJoCo's frictionloss; "full": the whole friction model, with its
    slope at v0 as the damping.
    """
    p = params
    if friction not in ("viscous", "full"):
        raise ConfigError(f"friction = {friction!r} is not valid; valid: 'viscous', 'full'")
    if not (0.0 <= x0 <= p.stroke_m):
        raise ConfigError(f"x0 = {x0!r} is out of range; valid: [0, {p.stroke_m}] m")
    if not (-1.0 <= u0 <= 1.0):
        raise ConfigError(f"u0 = {u0!r} is out of range; valid: [-1, 1]")
    if not (mass_kg > 0 and math.isfinite(mass_kg)):
        raise ConfigError(f"mass_kg = {mass_kg!r} is out of range; valid: finite > 0")
    a1, a2 = p.cap_area_m2, p.rod_area_m2
    ps, pt, beta = p.supply_pressure_pa, p.tank_pressure_pa, p.bulk_modulus_pa
    kv, kl, pcr = p.valve_coefficient, p.valve_null_leakage_m3_per_s_pa, p.transition_pressure_pa
    ci, ce, bvisc = p.internal_leakage_m3_per_s_pa, p.external_leakage_m3_per_s_pa, p.viscous_friction_n_s_per_m
    v1, v2 = (float(q) for q in chamber_volumes(x0, p))

    def ff(v):
        return float(friction_force(v, p)) if friction == "full" else bvisc * v

    vs_, ps_ = 0.1, 1e7  # scaling of the unknowns (velocity, pressure)

    def res(z):
        v, q1, q2 = z[0] * vs_, z[1] * ps_, z[2] * ps_
        d1, d2 = pressure_rates(q1, q2, x0, v, u0, p)
        return [float(d1) * v1 / (beta * a1 * vs_), float(d2) * v2 / (beta * a1 * vs_),
                (a1 * q1 - a2 * q2 - ff(v) - load_force_n) / (a1 * ps_)]

    # imported here: `stewart run` does not linearize (~0.5 s of import off the run path)
    from scipy.optimize import fsolve

    g = _steady_guess(p, u0, load_force_n)
    z, _info, _ier, msg = fsolve(res, [g[0] / vs_, g[1] / ps_, g[2] / ps_], xtol=1e-14, full_output=True)
    if max(abs(r) for r in res(z)) > 1e-10:  # fsolve's xtol warning alone is harmless
        raise ConfigError(f"linearize: no steady operating point at x0={x0}, u0={u0}, load={load_force_n} ({msg})")
    v0, p10, p20 = z[0] * vs_, z[1] * ps_, z[2] * ps_

    up, um = max(u0, 0.0), max(-u0, 0.0)
    if u0 >= 0.0:  # at u0 = 0 the right derivative (extension branch) is used
        Kq1 = kv * float(signed_sqrt(ps - p10, pcr))
        Kq2 = kv * float(signed_sqrt(p20 - pt, pcr))
    else:
        Kq1 = kv * float(signed_sqrt(p10 - pt, pcr))
        Kq2 = kv * float(signed_sqrt(ps - p20, pcr))
    kc1 = kv * (up * float(signed_sqrt_slope(ps - p10, pcr)) + um * float(signed_sqrt_slope(p10 - pt, pcr))) + 2 * kl + ce
    kc2 = kv * (um * float(signed_sqrt_slope(ps - p20, pcr)) + up * float(signed_sqrt_slope(p20 - pt, pcr))) + 2 * kl + ce
    b = friction_slope(v0, p) if friction == "full" else bvisc

    k_h = beta * (a1**2 / v1 + a2**2 / v2)
    m = float(mass_kg)
    w = math.sqrt(k_h / m)
    # each chamber leak acts as a Maxwell element on the oil spring (hydraulics.md 2.3)
    xi = (b + beta**2 / w**2 * (kc1 * a1**2 / v1**2 + kc2 * a2**2 / v2**2
                                + ci * (a1 / v1 + a2 / v2) ** 2)) / (2 * m * w)
    K_v = (a1 * Kq1 / kc1 + a2 * Kq2 / kc2) / (a1**2 / kc1 + a2**2 / kc2 + b)
    xs = min_stiffness_position(p)
    w_min = math.sqrt(float(hydraulic_stiffness(xs, p)) / m)

    g1, g2 = beta / v1, beta / v2
    a = np.array([
        [0.0, 1.0, 0.0, 0.0],
        [0.0, -b / m, a1 / m, -a2 / m],
        [0.0, -g1 * a1, -g1 * (kc1 + ci), g1 * ci],
        [0.0, g2 * a2, g2 * ci, -g2 * (kc2 + ci)],
    ])
    bvec = np.array([0.0, 0.0, g1 * Kq1, -g2 * Kq2])
    wv, zv = p.spool_omega_rad_s, p.spool_damping_ratio
    a_full = np.zeros((6, 6))
    a_full[:4, :4] = a
    a_full[:4, 4] = bvec
    a_full[4, 5] = 1.0
    a_full[5, 4], a_full[5, 5] = -wv * wv, -2 * zv * wv
    b_full = np.zeros(6)
    b_full[5] = wv * wv
    return Linearization(
        x0=float(x0), u0=float(u0), v0=float(v0), p10=float(p10), p20=float(p20),
        load_force_n=float(load_force_n), mass_kg=m, damping_n_s_per_m=float(b),
        Kq1=Kq1, Kq2=Kq2, kc1=kc1, kc2=kc2, ci=ci, V1=v1, V2=v2, k_h=float(k_h), omega_h=w,
        xi_h=float(xi), K_v=float(K_v), x_star=xs, omega_h_min=w_min,
        a=a, b=bvec, a_full=a_full, b_full=b_full)
