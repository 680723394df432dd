"""The valve-cylinder equations as plain numpy functions, vectorised over legs (hydraulics.md
sections 1 and 5): regularised orifice flows, valve edges and leakage, chamber volumes, pressure
rates and their Jacobian, chamber and friction forces, the spool's exact ZOH and the steady
pressures. Tests, the linearisation, the hold point and the numpy production step
(stewart.physics.pressure_step, the compiled kernel's twin) use them.

Conventions (docs/ARCHITECTURE.md): x [m] piston position from full retraction, v [m/s] > 0
extending; p1 cap side, p2 rod side [Pa gauge]; spool in [-1, 1], u > 0 connects P->A and B->T.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import scipy.linalg

from stewart.core.errors import ConfigError
from stewart.physics import valve as valve_model
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.oil import OilParams, effective_bulk_modulus
from stewart.physics.valve import ValveParams

_ATM_PA = 101325.0

__all__ = [
    "applied_leg_force",
    "chamber_force",
    "chamber_volumes",
    "friction_force",
    "port_flows",
    "pressure_jacobian",
    "pressure_rates",
    "signed_sqrt",
    "signed_sqrt_slope",
    "spool_zoh_matrices",
    "steady_pressures",
    "stribeck_excess",
    "valve_edge_flows",
    "valve_flows",
    "valve_leakage",
]


# ---------------------------------------------------------------------------------------------
# numpy reference functions
# ---------------------------------------------------------------------------------------------
def signed_sqrt(dp, p_cr):
    """Regularised sign(dp) sqrt|dp| = dp / (dp^2 + p_cr^2)^(1/4) [sqrt(Pa)] (Simscape / Modelica regRoot).

    Odd, C-infinity, slope 1/sqrt(p_cr) at 0, within (p_cr/dp)^2/4 relative of sqrt for |dp| >> p_cr.
    """
    dp = np.asarray(dp, dtype=float)
    return dp / np.sqrt(np.sqrt(dp * dp + p_cr * p_cr))


def signed_sqrt_slope(dp, p_cr):
    """d signed_sqrt / d dp = (dp^2/2 + p_cr^2) / (dp^2 + p_cr^2)^(5/4) [1/sqrt(Pa)], always > 0."""
    dp = np.asarray(dp, dtype=float)
    s = dp * dp + p_cr * p_cr
    return (0.5 * dp * dp + p_cr * p_cr) / (s * np.sqrt(np.sqrt(s)))


def _pressures(params: HydraulicParams, supply_pressure_pa, tank_pressure_pa):
    ps = params.supply_pressure_pa if supply_pressure_pa is None else supply_pressure_pa
    pt = params.tank_pressure_pa if tank_pressure_pa is None else tank_pressure_pa
    return ps, pt


def _edge_gains(spool, valve: ValveParams | None):
    """Effective turbulent openings (a_p, a_m) [-]: a_p of the P->A / B->T edges, a_m of the
    P->B / A->T edges. No valve: (max(u, 0), max(-u, 0)) of the clipped spool."""
    u = np.clip(np.asarray(spool, dtype=float), -1.0, 1.0)
    if valve is None:
        return np.maximum(u, 0.0), np.maximum(-u, 0.0)
    o_pa, o_at, _, _ = valve_model.edge_openings(u, valve.lap_fraction)
    a_p = np.maximum(o_pa, 0.0)
    a_m = np.maximum(o_at, 0.0)
    if not valve.is_linear_curve:
        a_p = valve_model.flow_curve(a_p, valve.flow_curve_opening, valve.flow_curve_extend)
        a_m = valve_model.flow_curve(a_m, valve.flow_curve_opening, valve.flow_curve_retract)
    return a_p, a_m


def valve_leakage(spool, params: HydraulicParams, valve: ValveParams | None = None):
    """Laminar leakage conductances (kl_p, kl_m) [m^3/(s Pa)] of the P->A / B->T and the
    P->B / A->T edges: Kl, or Kl c0/(c0 + cover) with the valve's leakage decay."""
    kl = params.valve_null_leakage_m3_per_s_pa
    u = np.clip(np.asarray(spool, dtype=float), -1.0, 1.0)
    if valve is None:
        return np.full_like(u, kl), np.full_like(u, kl)
    o_pa, o_at, _, _ = valve_model.edge_openings(u, valve.lap_fraction)
    return (valve_model.edge_leakage_conductance(o_pa, kl, valve.leakage_decay_fraction),
            valve_model.edge_leakage_conductance(o_at, kl, valve.leakage_decay_fraction))


def valve_edge_flows(spool, p1, p2, params: HydraulicParams, supply_pressure_pa=None, *,
                     valve: ValveParams | None = None, tank_pressure_pa=None):
    """Turbulent flows of the four metering edges (Q_PA, Q_AT, Q_PB, Q_BT) [m^3/s].

    Signed: a reversed pressure drop gives reverse flow (e.g. Q_PA < 0 when p1 > ps). The spool
    opening is clipped to [-1, 1]; with a `valve`, lap and flow curves shape the openings.
    """
    ps, pt = _pressures(params, supply_pressure_pa, tank_pressure_pa)
    kv, pcr = params.valve_coefficient, params.transition_pressure_pa
    a_p, a_m = _edge_gains(spool, valve)
    p1, p2 = np.asarray(p1, dtype=float), np.asarray(p2, dtype=float)
    q_pa = kv * a_p * signed_sqrt(ps - p1, pcr)
    q_at = kv * a_m * signed_sqrt(p1 - pt, pcr)
    q_pb = kv * a_m * signed_sqrt(ps - p2, pcr)
    q_bt = kv * a_p * signed_sqrt(p2 - pt, pcr)
    if valve is not None and math.isfinite(valve.max_edge_flow_m3_per_s):  # flow saturation
        q_pa, q_at, q_pb, q_bt = (valve_model.saturate_edge_flow(q, valve.max_edge_flow_m3_per_s)[0]
                                  for q in (q_pa, q_at, q_pb, q_bt))
    return q_pa, q_at, q_pb, q_bt


def valve_flows(spool, p1, p2, params: HydraulicParams, supply_pressure_pa=None, *,
                valve: ValveParams | None = None, tank_pressure_pa=None):
    """Net valve inflows (Q1, Q2) into the cap and rod chambers [m^3/s], incl. laminar null leakage.

    Q1 = Q_PA - Q_AT + Kl (ps - p1) - Kl (p1 - pT), likewise Q2 (hydraulics.md 1.1); with a
    valve, each edge has its own leakage conductance (valve_leakage).
    """
    ps, pt = _pressures(params, supply_pressure_pa, tank_pressure_pa)
    q_pa, q_at, q_pb, q_bt = valve_edge_flows(spool, p1, p2, params, ps, valve=valve,
                                              tank_pressure_pa=pt)
    p1, p2 = np.asarray(p1, dtype=float), np.asarray(p2, dtype=float)
    if valve is None:
        kl = params.valve_null_leakage_m3_per_s_pa
        q1 = q_pa - q_at + kl * ((ps - p1) - (p1 - pt))
        q2 = q_pb - q_bt + kl * ((ps - p2) - (p2 - pt))
        return q1, q2
    kl_p, kl_m = valve_leakage(spool, params, valve)
    q1 = q_pa - q_at + (kl_p * (ps - p1) - kl_m * (p1 - pt))
    q2 = q_pb - q_bt + (kl_m * (ps - p2) - kl_p * (p2 - pt))
    return q1, q2


def port_flows(spool, p1, p2, params: HydraulicParams, supply_pressure_pa=None, *,
               valve: ValveParams | None = None, tank_pressure_pa=None):
    """(Q_P, Q_T) [m^3/s]: flow drawn from the supply port and delivered to the return port by
    each valve (edges + laminar leakage); the supply model's inputs (summed over the legs)."""
    ps, pt = _pressures(params, supply_pressure_pa, tank_pressure_pa)
    q_pa, q_at, q_pb, q_bt = valve_edge_flows(spool, p1, p2, params, ps, valve=valve,
                                              tank_pressure_pa=pt)
    kl_p, kl_m = valve_leakage(spool, params, valve)
    p1, p2 = np.asarray(p1, dtype=float), np.asarray(p2, dtype=float)
    q_p = q_pa + q_pb + kl_p * (ps - p1) + kl_m * (ps - p2)
    q_t = q_at + q_bt + kl_m * (p1 - pt) + kl_p * (p2 - pt)
    return q_p, q_t


def chamber_volumes(x, params: HydraulicParams):
    """(V1, V2) [m^3]: V1 = V01 + A1 x, V2 = V02 + A2 (S - x), x clipped into [0, S] so V_i >= V0i."""
    xc = np.clip(np.asarray(x, dtype=float), 0.0, params.stroke_m)
    v1 = params.dead_volume_cap_m3 + params.cap_area_m2 * xc
    v2 = params.dead_volume_rod_m3 + params.rod_area_m2 * (params.stroke_m - xc)
    return v1, v2


def pressure_rates(p1, p2, x, v, spool, params: HydraulicParams, supply_pressure_pa=None, *,
                   valve: ValveParams | None = None, oil: OilParams | None = None,
                   tank_pressure_pa=None, modulus=None):
    """(dp1/dt, dp2/dt) [Pa/s] of hydraulics.md 1.3/1.8 (continuity, internal and external leakage).

    With `oil`, beta = E(p_i) of stewart.physics.oil per chamber; `modulus` (E1, E2) [Pa] given
    overrides both (the production step takes E at the step's mid-pressure).
    """
    q1, q2 = valve_flows(spool, p1, p2, params, supply_pressure_pa, valve=valve,
                         tank_pressure_pa=tank_pressure_pa)
    v1, v2 = chamber_volumes(x, params)
    p1, p2, v = (np.asarray(a, dtype=float) for a in (p1, p2, v))
    qi = params.internal_leakage_m3_per_s_pa * (p1 - p2)
    ce = params.external_leakage_m3_per_s_pa
    b1, b2 = modulus if modulus is not None else _moduli(p1, p2, params, oil)
    dp1 = b1 / v1 * (q1 - params.cap_area_m2 * v - qi - ce * p1)
    dp2 = b2 / v2 * (q2 + params.rod_area_m2 * v + qi - ce * p2)
    return dp1, dp2


def pressure_jacobian(p1, p2, x, spool, params: HydraulicParams, supply_pressure_pa=None, *,
                      valve: ValveParams | None = None, oil: OilParams | None = None,
                      tank_pressure_pa=None, modulus=None):
    """Analytic d(dp1/dt, dp2/dt)/d(p1, p2): (J11, J12, J21, J22) [1/s] (hydraulics.md 5.2).

    With `oil` the modulus is frozen at E(p_i) (its slope dE/dp is left out: that is the
    Jacobian the production step uses; the step stays consistent, first order)."""
    ps, pt = _pressures(params, supply_pressure_pa, tank_pressure_pa)
    kv, pcr = params.valve_coefficient, params.transition_pressure_pa
    ci, ce = params.internal_leakage_m3_per_s_pa, params.external_leakage_m3_per_s_pa
    a_p, a_m = _edge_gains(spool, valve)
    kl_p, kl_m = valve_leakage(spool, params, valve)
    p1, p2 = np.asarray(p1, dtype=float), np.asarray(p2, dtype=float)
    g_pa = g_at = g_pb = g_bt = 1.0  # an edge at its flow limit has no pressure slope
    if valve is not None and math.isfinite(valve.max_edge_flow_m3_per_s):
        qmax = valve.max_edge_flow_m3_per_s
        g_pa, g_at, g_pb, g_bt = (valve_model.saturate_edge_flow(kv * a * signed_sqrt(d, pcr), qmax)[1]
                                  for a, d in ((a_p, ps - p1), (a_m, p1 - pt), (a_m, ps - p2), (a_p, p2 - pt)))
    dq1 = -kv * (g_pa * a_p * signed_sqrt_slope(ps - p1, pcr) + g_at * a_m * signed_sqrt_slope(p1 - pt, pcr)) \
        - (kl_p + kl_m)
    dq2 = -kv * (g_pb * a_m * signed_sqrt_slope(ps - p2, pcr) + g_bt * a_p * signed_sqrt_slope(p2 - pt, pcr)) \
        - (kl_m + kl_p)
    v1, v2 = chamber_volumes(x, params)
    b1, b2 = modulus if modulus is not None else _moduli(p1, p2, params, oil)
    return (b1 / v1 * (dq1 - ci - ce), b1 / v1 * ci, b2 / v2 * ci, b2 / v2 * (dq2 - ci - ce))


def _moduli(p1, p2, params: HydraulicParams, oil: OilParams | None):
    if oil is None:
        return params.bulk_modulus_pa, params.bulk_modulus_pa
    return (effective_bulk_modulus(p1, params.bulk_modulus_pa, oil),
            effective_bulk_modulus(p2, params.bulk_modulus_pa, oil))


def chamber_force(p1, p2, params: HydraulicParams):
    """A1 p1 - A2 p2 [N], positive extending."""
    return params.cap_area_m2 * np.asarray(p1, dtype=float) - params.rod_area_m2 * np.asarray(p2, dtype=float)


def friction_force(v, params: HydraulicParams):
    """Seal friction [N] opposing v: [Fc + (Fs - Fc) exp(-(v/vs)^2)] tanh(v/v_eps) + b v (hydraulics.md 1.4)."""
    v = np.asarray(v, dtype=float)
    fc, fs = params.coulomb_friction_n, params.static_friction_n
    vs, ve = params.stribeck_velocity_m_per_s, params.friction_regularization_velocity_m_per_s
    return (fc + (fs - fc) * np.exp(-((v / vs) ** 2))) * np.tanh(v / ve) + params.viscous_friction_n_s_per_m * v


def stribeck_excess(v, params: HydraulicParams):
    """friction_force - b v - Fc tanh(v/v_eps) = (Fs - Fc) exp(-(v/vs)^2) tanh(v/v_eps) [N].

    The co-simulation gives b to MuJoCo joint damping and Fc to frictionloss, and applies only this.
    """
    v = np.asarray(v, dtype=float)
    fc, fs = params.coulomb_friction_n, params.static_friction_n
    vs, ve = params.stribeck_velocity_m_per_s, params.friction_regularization_velocity_m_per_s
    return (fs - fc) * np.exp(-((v / vs) ** 2)) * np.tanh(v / ve)


def applied_leg_force(p1, p2, v, params: HydraulicParams):
    """The leg force [N] the co-simulation applies over the next step (the kernel's force_out):
    A1 p1 - A2 p2 - stribeck_excess(v), and - b v when params.viscous_friction = "explicit" (with
    "joint_damping" MuJoCo's slide-joint damping carries b; Coulomb is its frictionloss always)."""
    f = chamber_force(p1, p2, params) - stribeck_excess(v, params)
    if params.viscous_friction == "explicit":
        f = f - params.viscous_friction_n_s_per_m * np.asarray(v, dtype=float)
    return f


def spool_zoh_matrices(omega_rad_s: float, zeta: float, dt: float):
    """Exact ZOH discretisation of x_v'' = w^2 (u - x_v) - 2 z w x_v': (Ad (2,2), Bd (2,)).

    [x_v, x_v']_{n+1} = Ad [x_v, x_v']_n + Bd u_n, exact for u constant over the step.
    """
    if not (dt > 0 and math.isfinite(dt)):
        raise ConfigError(f"dt = {dt!r} is out of range; valid: finite > 0 [s]")
    ad, bd = _spool_zoh(float(omega_rad_s), float(zeta), float(dt))
    return ad.copy(), bd.copy()


@functools.lru_cache(maxsize=64)
def _spool_zoh(omega_rad_s: float, zeta: float, dt: float):
    """spool_zoh_matrices, computed once per (omega, zeta, dt): scipy's expm costs ~5-8 ms a call,
    which every run paid in its set-up."""
    a = np.array([[0.0, 1.0, 0.0], [-omega_rad_s**2, -2 * zeta * omega_rad_s, omega_rad_s**2],
                  [0.0, 0.0, 0.0]])
    e = scipy.linalg.expm(a * dt)  # augmented-matrix trick: [[Ad, Bd], [0, 1]]
    return e[:2, :2].copy(), e[:2, 2].copy()


def steady_pressures(x, v, spool, params: HydraulicParams, supply_pressure_pa=None, p_init=None,
                     tol_pa=1e-6, max_iter=100, *, valve: ValveParams | None = None):
    """(p1, p2) [Pa] with dp/dt = 0 at given x, v, spool (scalars), by damped Newton on the 2x2 system.

    Raises ConfigError when no steady state exists within [p_min, p_max] (e.g. no leakage at null).
    """
    p = np.array(p_init if p_init is not None else
                 [0.5 * (params.supply_pressure_pa + params.tank_pressure_pa)] * 2, dtype=float)
    def res(q):
        return np.array(pressure_rates(q[0], q[1], x, v, spool, params, supply_pressure_pa,
                                       valve=valve))
    r = res(p)
    for _ in range(max_iter):
        j11, j12, j21, j22 = pressure_jacobian(p[0], p[1], x, spool, params, supply_pressure_pa,
                                               valve=valve)
        jac = np.array([[j11, j12], [j21, j22]], dtype=float)
        step = np.linalg.solve(jac, -r)
        lam = 1.0
        while True:  # backtracking keeps Newton safe across the sqrt knee at p_cr
            q = p + lam * step
            rq = res(q)
            if np.linalg.norm(rq) < np.linalg.norm(r) or lam < 1e-6:
                break
            lam *= 0.5
        p, r = q, rq
        if np.max(np.abs(lam * step)) < tol_pa:
            return float(p[0]), float(p[1])
    raise ConfigError(f"steady_pressures: no steady state at x={x}, v={v}, spool={spool}")
