"""numpy twin of the compiled hose step (stewart.physics.hose_kernel): the line and chamber step of
legs with hoses (stewart.physics.hose), after the spool step, with the same arithmetic.

Per leg and chamber j the unknowns (dp_vj, dq_j, dp_j) of (I - h A) dy = h f(y_n): the valve-port
node C_v dp_v = h (Q_v + Q_v' dp_v - (q + th dq)), the line L dq = h (p_v - p - R q + th (dp_v -
dp - R dq)), the chamber node C_j dp = h (q + th dq -/+ A v - leak(p + dp)), the cross-piston
leakage Ci (p1 + dp1 - p2 - dp2) implicit in both chambers (the same flow leaves one and enters
the other). Nodes holding a cavity (HydraulicParams.cavitation = "refill") keep the floor while
the step's inflow refills them (stewart.physics.pressure_step.refill_cavity).
"""

from __future__ import annotations

import math

import numpy as np

from stewart.physics import valve as valve_model
from stewart.physics.hose import HoseLumped, line_theta
from stewart.physics.hydraulic_equations import chamber_volumes, signed_sqrt, signed_sqrt_slope
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.oil import OilParams, effective_bulk_modulus
from stewart.physics.pressure_step import refill_cavity, step_volume_position
from stewart.physics.valve import ValveParams

__all__ = ["hose_step", "valve_terms"]


def valve_terms(xs, pa, pb, ps, pt, params: HydraulicParams, valve: ValveParams | None):
    """Net valve flows (Q1, Q2) into the two lines at port pressures pa, pb, their slopes
    dQ1/dpa, dQ2/dpb, and the port flows (Q_P, Q_T), with the kernel's arithmetic."""
    kv, kl, pcr = params.valve_coefficient, params.valve_null_leakage_m3_per_s_pa, params.transition_pressure_pa
    if valve is None:
        up, um = np.maximum(xs, 0.0), np.maximum(-xs, 0.0)
        klp = klm = np.full_like(xs, kl)
    else:
        o_p, o_m = xs - valve.lap_fraction, -xs - valve.lap_fraction
        up, um = np.maximum(o_p, 0.0), np.maximum(o_m, 0.0)
        if not valve.is_linear_curve:
            up = np.where(o_p > 0, valve_model.flow_curve(up, valve.flow_curve_opening, valve.flow_curve_extend), 0.0)
            um = np.where(o_m > 0, valve_model.flow_curve(um, valve.flow_curve_opening, valve.flow_curve_retract), 0.0)
        klp = valve_model.edge_leakage_conductance(o_p, kl, valve.leakage_decay_fraction)
        klm = valve_model.edge_leakage_conductance(o_m, kl, valve.leakage_decay_fraction)
    d1s, d1t, d2s, d2t = ps - pa, pa - pt, ps - pb, pb - pt
    s1s, s1t, s2s, s2t = (signed_sqrt(d, pcr) for d in (d1s, d1t, d2s, d2t))
    if valve is not None and math.isfinite(valve.max_edge_flow_m3_per_s):  # the kernel's _saturated_valve
        qmax = valve.max_edge_flow_m3_per_s
        (e_pa, g_pa), (e_at, g_at), (e_pb, g_pb), (e_bt, g_bt) = (
            valve_model.saturate_edge_flow(kv * a * sq, qmax) for a, sq in ((up, s1s), (um, s1t), (um, s2s), (up, s2t)))
        q1 = (e_pa - e_at) + (klp * d1s - klm * d1t)
        q2 = (e_pb - e_bt) + (klm * d2s - klp * d2t)
        dq1 = -(g_pa * kv * up * signed_sqrt_slope(d1s, pcr) + g_at * kv * um * signed_sqrt_slope(d1t, pcr)) \
            - (klp + klm)
        dq2 = -(g_pb * kv * um * signed_sqrt_slope(d2s, pcr) + g_bt * kv * up * signed_sqrt_slope(d2t, pcr)) \
            - (klm + klp)
        return q1, q2, dq1, dq2, e_pa + e_pb + klp * d1s + klm * d2s, e_at + e_bt + klm * d1t + klp * d2t
    q1 = kv * (up * s1s - um * s1t) + (klp * d1s - klm * d1t)
    q2 = kv * (um * s2s - up * s2t) + (klm * d2s - klp * d2t)
    dq1 = -kv * (up * signed_sqrt_slope(d1s, pcr) + um * signed_sqrt_slope(d1t, pcr)) - (klp + klm)
    dq2 = -kv * (um * signed_sqrt_slope(d2s, pcr) + up * signed_sqrt_slope(d2t, pcr)) - (klm + klp)
    q_p = kv * (up * s1s + um * s2s) + klp * d1s + klm * d2s
    q_t = kv * (um * s1t + up * s2t) + klm * d1t + klp * d2t
    return q1, q2, dq1, dq2, q_p, q_t



def _sweep(pv, q, p, qv, dqv, cv, cc, lo, res, piston, leak, kdiag, kcross, h, th, hold_v, hold_c):
    """Forward sweep of one chamber's system (hose_kernel._line_sweep): (c1, d1, c2, d2, a, b)."""
    m11 = np.where(hold_v, 1.0, 1.0 - h * dqv / cv)
    m12 = np.where(hold_v, 0.0, h * th / cv)
    r1 = np.where(hold_v, 0.0, h * (qv - q) / cv)
    m21 = -h * th / lo
    m22 = 1.0 + h * th * res / lo
    m23 = h * th / lo
    r2 = h * (pv - p - res * q) / lo
    c1 = m12 / m11
    d1 = r1 / m11
    den2 = m22 - m21 * c1
    c2 = m23 / den2
    d2 = (r2 - m21 * d1) / den2
    m32 = -h * th / cc
    m33 = 1.0 + h * kdiag / cc
    r3 = h * (q + piston - leak) / cc
    den3 = m33 - m32 * c2
    a = np.where(hold_c, 0.0, (r3 - m32 * d2) / den3)
    b = np.where(hold_c, 0.0, (h * kcross / cc) / den3)
    return c1, d1, c2, d2, a, b


def _solve(nodes, flows, caps, hose, th, dt, kdiag, ci, holds):
    """(dp_v1, dq1, dp1, dp_v2, dq2, dp2) of hose_kernel._solve_leg, for arrays of legs."""
    (pa, qa, p1, pb, qb, p2), (qv1, dqv1, qv2, dqv2, pis1, pis2, leak1, leak2) = nodes, flows
    (cva, cvb, cc1, cc2), (hv1, hc1, hv2, hc2) = caps, holds
    lo, res = hose.inertance_kg_m4, hose.resistance_pa_s_per_m3
    c11, d11, c21, d21, a1, b1 = _sweep(pa, qa, p1, qv1, dqv1, cva, cc1, lo, res, pis1, leak1, kdiag, ci,
                                        dt, th, hv1, hc1)
    c12, d12, c22, d22, a2, b2 = _sweep(pb, qb, p2, qv2, dqv2, cvb, cc2, lo, res, pis2, leak2, kdiag, ci,
                                        dt, th, hv2, hc2)
    dp1 = (a1 + b1 * a2) / (1.0 - b1 * b2)
    dp2 = a2 + b2 * dp1
    dq1 = d21 - c21 * dp1
    dq2 = d22 - c22 * dp2
    return d11 - c11 * dq1, dq1, dp1, d12 - c12 * dq2, dq2, dp2


def hose_step(state, hose_state, x, v, xs, dt, params: HydraulicParams, hose: HoseLumped,
              supply_pressure_pa=None, tank_pressure_pa=None, valve: ValveParams | None = None,
              pressure_ceiling_pa=None, aux=None, theta=None, oil: OilParams | None = None):
    """The hose kernel's line and chamber step after the spool step (xs: the new spool positions):
    returns (state (n, 4), hose_state (n, 6)) new. hose_state columns [p_v1, p_v2, q1, q2, cav_v1,
    cav_v2] [Pa, Pa, m^3/s, m^3/s, m^3, m^3]. The spool columns of state are set to xs (the caller's
    rate column is kept). theta: of the line terms (default line_theta). States clipped to [floor,
    ceiling] (floor: oil.cavitation_pressure_pa or min_pressure_pa); the clipped volumes C |dp|
    become the nodes' cavities (the chambers' in aux[:, 1] cap, aux[:, 2] rod, updated in place;
    the valve ports' in hose_state[:, 4:6]) or the relief (aux[:, 3]). Without aux the chambers
    keep no cavity between calls. oil: E(p) of every node (the hose's modulus is then the oil's)."""
    ps = params.supply_pressure_pa if supply_pressure_pa is None else supply_pressure_pa
    pt = params.tank_pressure_pa if tank_pressure_pa is None else tank_pressure_pa
    s = np.array(state, dtype=float, copy=True)
    hs = np.array(hose_state, dtype=float, copy=True)
    n = s.shape[0]
    cav = np.zeros((n, 4)) if aux is None else aux
    a1, a2 = params.cap_area_m2, params.rod_area_m2
    v = np.asarray(v, dtype=float)
    vol1, vol2 = chamber_volumes(step_volume_position(x, v, dt, params), params)
    beta = params.bulk_modulus_pa
    ci, ce = params.internal_leakage_m3_per_s_pa, params.external_leakage_m3_per_s_pa
    cv, vh = hose.port_capacitance_m3_per_pa, 0.5 * hose.volume_m3
    th = line_theta(hose, dt) if theta is None else theta
    p1, p2 = s[:, 0], s[:, 1]
    pa, pb, qa, qb = hs[:, 0], hs[:, 1], hs[:, 2], hs[:, 3]
    qv1, qv2, dqv1, dqv2, _, _ = valve_terms(np.asarray(xs, dtype=float), pa, pb, ps, pt, params, valve)
    qi = ci * (p1 - p2)
    flows = (qv1, dqv1, qv2, dqv2, -a1 * v, a2 * v, qi + ce * p1, -qi + ce * p2)
    refill = params.cavitation == "refill"
    holds = (refill & (hs[:, 4] > 0), refill & (cav[:, 1] > 0), refill & (hs[:, 5] > 0), refill & (cav[:, 2] > 0))
    variable = oil is not None and not oil.is_constant_modulus

    def capacitances(qa_, qb_, q1_, q2_):
        if not variable:
            return cv, cv, vol1 / beta + cv, vol2 / beta + cv
        e = [effective_bulk_modulus(p, beta, oil) for p in (qa_, qb_, q1_, q2_)]
        return vh / e[0], vh / e[1], (vol1 + vh) / e[2], (vol2 + vh) / e[3]

    nodes = (pa, qa, p1, pb, qb, p2)
    caps = capacitances(pa, pb, p1, p2)
    d = _solve(nodes, flows, caps, hose, th, dt, ci + ce, ci, holds)
    if variable and params.pressure_update == "midpoint":  # the moduli at the mid-pressures
        caps = capacitances(pa + 0.5 * d[0], pb + 0.5 * d[3], p1 + 0.5 * d[2], p2 + 0.5 * d[5])
        d = _solve(nodes, flows, caps, hose, th, dt, ci + ce, ci, holds)
    dpa, dqa, dp1, dpb, dqb, dp2 = d
    cva, cvb, cc1, cc2 = (np.broadcast_to(c_, (n,)) for c_ in caps)
    pmax = params.pressure_ceiling_pa(ps) if pressure_ceiling_pa is None else pressure_ceiling_pa
    pmin = params.min_pressure_pa if oil is None else oil.cavitation_pressure_pa
    n1, n2, na, nb = p1 + dp1, p2 + dp2, pa + dpa, pb + dpb
    hv1, hc1, hv2, hc2 = holds
    kd = -dt * (ci + ce)
    with np.errstate(divide="ignore", invalid="ignore"):
        n1 = np.where(hc1, refill_cavity(cav[:, 1], dt * (qa + th * dqa - a1 * v - flows[6] + ci * dp2),
                                         1.0 / cc1, kd / cc1, pmin, hc1), n1)
        n2 = np.where(hc2, refill_cavity(cav[:, 2], dt * (qb + th * dqb + a2 * v - flows[7] + ci * dp1),
                                         1.0 / cc2, kd / cc2, pmin, hc2), n2)
        cav_a, cav_b = hs[:, 4].copy(), hs[:, 5].copy()
        na = np.where(hv1, refill_cavity(cav_a, dt * (qv1 - qa - th * dqa), 1.0 / cva, dt * dqv1 / cva, pmin, hv1), na)
        nb = np.where(hv2, refill_cavity(cav_b, dt * (qv2 - qb - th * dqb), 1.0 / cvb, dt * dqv2 / cvb, pmin, hv2), nb)
    for p, cap, store, col in ((n1, cc1, cav, 1), (n2, cc2, cav, 2), (na, cva, None, 0), (nb, cvb, None, 1)):
        if store is not None:
            store[:, col] += np.where(p < pmin, (pmin - p) * cap, 0.0)
        else:
            (cav_a if col == 0 else cav_b)[:] += np.where(p < pmin, (pmin - p) * cap, 0.0)
        cav[:, 3] += np.where(p > pmax, (p - pmax) * cap, 0.0)
    s[:, 0], s[:, 1] = np.clip(n1, pmin, pmax), np.clip(n2, pmin, pmax)
    hs[:, 0], hs[:, 1] = np.clip(na, pmin, pmax), np.clip(nb, pmin, pmax)
    hs[:, 2], hs[:, 3], hs[:, 4], hs[:, 5] = qa + dqa, qb + dqb, cav_a, cav_b
    s[:, 2] = xs
    return s, hs
