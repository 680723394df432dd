"""The compiled production step of N legs with hoses (stewart.physics.hose): the hoseless kernel's
spool step and valve (stewart.physics.hydraulic_kernel, the same constants vector `c` and the same
arithmetic), then per leg the line and chamber step of stewart.physics.hose_step.hose_step (its
numpy twin; tests/test_hose.py): the two chambers' linearly implicit (p_v, q, p) systems, coupled
through the cross-piston leakage (implicit, as the hoseless kernel: the flow that leaves one
chamber enters the other), cavities held and refilled at every node, states clipped, the leg force
from the chamber pressures. The hoseless kernel's options apply: the pressure update (chamber
volumes at the step's midpoint, the oil modulus at the mid-pressure), the cavitation choice, an
oil model E(p) (the line's oil the chambers') and the shared supply.

Hose constants `hc` (HC_*): [C_v (m^3/Pa), L (kg/m^4), R (Pa s/m^3), valve-port sensing 0/1, theta
of the line terms (stewart.physics.hose.line_theta), the viscous friction coefficient applied in
the leg force (N s/m; the hoseless kernel's explicit viscous term, else 0), half the line's volume
V_h/2 (m^3)]. Hose state (n, 6) (HS_*): [p_v1, p_v2 [Pa], q1, q2 [m^3/s], the valve-port nodes'
cavities [m^3]] (the chamber nodes' cavities are the hoseless ones, HydraulicLegs.aux). What the
controllers read (`HoseLegs.pressure_readout`) is a view of either the chamber columns of `state`
or the port columns of the hose state.
"""

from __future__ import annotations

import math

from numba import njit

from stewart.physics import supply as supply_model
from stewart.physics.hydraulic_kernel import (
    _A1,
    _A2,
    _A11,
    _A12,
    _A21,
    _A22,
    _ALPHA,
    _B1,
    _B2,
    _BETA,
    _C0,
    _CE,
    _CI,
    _CURVEON,
    _DT,
    _FSC,
    _HH,
    _KL,
    _KSLOPE,
    _KV,
    _LAP,
    _LEAKON,
    _MIDP,
    _NCONST,
    _NPOLY,
    _OIL,
    _PATM,
    _PCR2,
    _PLAYON,
    _PMAX,
    _PMIN,
    _PS,
    _PT,
    _QMAX,
    _REFILL,
    _ROW_EXTEND,
    _ROW_RETRACT,
    _S,
    _SATON,
    _SLEW,
    _SLEWON,
    _SUPBASE,
    _SUPPLY,
    _V01,
    _V02,
    _VALVE,
    _VE,
    _VS,
    _XBACK,
    _curve,
    _drop_stale_kernel_cache,
    _refill,
    _saturated_valve,
    _sq,
    _sq_slope,
)
from stewart.physics.oil import beta_eff

# this kernel compiles in the hoseless kernel's helpers and the oil modulus, and freezes in the supply
# block's layout (its step is hydraulic_kernel._advance_supply, called after this kernel)
_drop_stale_kernel_cache("hose_kernel", ("hydraulic_kernel", "valve", "oil", "supply"))

HC_CV, HC_L, HC_R, HC_SENSE, HC_THETA, HC_BEXP, HC_VHALF = range(7)
N_HOSE_CONSTANTS = 7
# columns of the hose state (HoseLegs.hose_state)
HS_PV1, HS_PV2, HS_Q1, HS_Q2, HS_CAV_V1, HS_CAV_V2 = range(6)
N_HOSE_STATE = 6


@njit(cache=True, nogil=True)
def _line_sweep(pv, q, p, qv, dqv, cv, cc, lo, res, piston, leak, kdiag, kcross, h, th, hold_v, hold_c):
    """Forward sweep of one chamber's linearly implicit step in (p_v, q, p) (stewart.physics.
    hose_step.hose_step): returns (c1, d1, c2, d2, a, b) with the chamber's increment
    dp = a + b dp_other (the cross-piston leakage kcross couples the two chambers) and the others
    by back-substitution, dq = d2 - c2 dp, dp_v = d1 - c1 dq. A node holding a cavity (hold_v:
    the valve port, hold_c: the chamber) keeps its pressure."""
    m11 = 1.0 - h * dqv / cv
    m12 = h * th / cv
    r1 = h * (qv - q) / cv
    if hold_v:
        m11, m12, r1 = 1.0, 0.0, 0.0
    m21 = -h * th / lo
    m22 = 1.0 + h * th * res / lo
    m23 = h * th / lo
    r2 = h * (pv - p - res * q) / lo
    c1 = m12 / m11
    d1 = r1 / m11
    den2 = m22 - m21 * c1
    c2 = m23 / den2
    d2 = (r2 - m21 * d1) / den2
    if hold_c:
        return c1, d1, c2, d2, 0.0, 0.0
    m32 = -h * th / cc
    m33 = 1.0 + h * kdiag / cc
    r3 = h * (q + piston - leak) / cc
    den3 = m33 - m32 * c2
    return c1, d1, c2, d2, (r3 - m32 * d2) / den3, (h * kcross / cc) / den3


@njit(cache=True, nogil=True)
def _solve_leg(pa, qa, p1, pb, qb, p2, qv1, dqv1, qv2, dqv2, cv1, cv2, cc1, cc2, lo, res, pis1,
               pis2, leak1, leak2, kdiag, ci, h, th, hv1, hc1, hv2, hc2):
    """Increments (dp_v1, dq1, dp1, dp_v2, dq2, dp2) of one leg's step: both chambers' sweeps,
    the 2x2 of the chamber pressures through the cross-piston leakage, back-substitution."""
    c11, d11, c21, d21, a1, b1 = _line_sweep(pa, qa, p1, qv1, dqv1, cv1, cc1, lo, res, pis1, leak1,
                                             kdiag, ci, h, th, hv1, hc1)
    c12, d12, c22, d22, a2, b2 = _line_sweep(pb, qb, p2, qv2, dqv2, cv2, cc2, lo, res, pis2, leak2,
                                             kdiag, ci, h, th, hv2, hc2)
    dp1 = (a1 + b1 * a2) / (1.0 - b1 * b2)
    dp2 = a2 + b2 * dp1
    dq1 = d21 - c21 * dp1
    dq2 = d22 - c22 * dp2
    return d11 - c11 * dq1, dq1, dp1, d12 - c12 * dq2, dq2, dp2


@njit(cache=True, nogil=True)
def _clip_booked(p, pmin, pmax, cap, floor_store, k_floor, ceiling_store, k_ceiling):
    """p clipped to [pmin, pmax]; the clipped volume cap |dp| [m^3] added to floor_store[k_floor]
    (a cavity) or ceiling_store[k_ceiling] (the relief, HydraulicLegs.aux)."""
    if p < pmin:
        floor_store[k_floor] += (pmin - p) * cap
        return pmin
    if p > pmax:
        ceiling_store[k_ceiling] += (p - pmax) * cap
        return pmax
    return p


@njit(cache=True, nogil=True)
def _advance_hose_kernel(state, hose, x, v, u_cmd, force_out, c, hc):
    """In-place step of all legs with hoses; force_out = A1 p1 - A2 p2 - Stribeck excess(v) - b v.

    As the hoseless kernel: chamber volumes at x - c[_XBACK] v, the oil modulus E(p) of every node
    (with c[_OIL]; at the step's mid-pressure with c[_MIDP]), cavities kept and refilled
    (c[_REFILL]: the chamber node's in HydraulicLegs.aux, the valve port's in hose[:, 4:6]),
    the legs' summed port flows left in the supply block for `_advance_supply` (c[_SUPPLY]), which
    the caller calls next."""
    ps, pt, beta, a1, a2, stroke = c[_PS], c[_PT], c[_BETA], c[_A1], c[_A2], c[_S]
    ci, ce, kv, kl, pcr2 = c[_CI], c[_CE], c[_KV], c[_KL], c[_PCR2]
    pmin, pmax, h = c[_PMIN], c[_PMAX], c[_DT]
    valve_on = c[_VALVE] != 0.0
    play_on = valve_on and c[_PLAYON] != 0.0
    slew_on = valve_on and c[_SLEWON] != 0.0
    leak_on = valve_on and c[_LEAKON] != 0.0
    curve_on = valve_on and c[_CURVEON] != 0.0
    oil_on = c[_OIL] != 0.0
    supply_on = c[_SUPPLY] != 0.0
    refill = c[_REFILL] != 0.0
    mid_modulus = c[_MIDP] != 0.0
    slew, hh, lap, c0 = c[_SLEW], c[_HH], c[_LAP], c[_C0]
    cv, lo, res, th, vh = hc[HC_CV], hc[HC_L], hc[HC_R], hc[HC_THETA], hc[HC_VHALF]
    q_draw = 0.0
    q_ret = 0.0
    for i in range(state.shape[0]):
        # ---- spool (as stewart.physics.hydraulic_kernel._advance_kernel) ----
        uc = u_cmd[i]
        if play_on:
            ue = c[_NCONST + 4 * i + 0]
            if ue < uc - hh:
                ue = uc - hh
            elif ue > uc + hh:
                ue = uc + hh
            c[_NCONST + 4 * i + 0] = ue
            uc = ue
        xs0 = state[i, 2]
        xr0 = state[i, 3]
        xs = c[_A11] * xs0 + c[_A12] * xr0 + c[_B1] * uc
        xr = c[_A21] * xs0 + c[_A22] * xr0 + c[_B2] * uc
        if slew_on:
            lim = slew * h
            dx = xs - xs0
            if dx > lim or dx < -lim or xr > slew or xr < -slew:
                if dx > lim:
                    dx = lim
                elif dx < -lim:
                    dx = -lim
                xs = xs0 + dx
                if xr > slew:
                    xr = slew
                elif xr < -slew:
                    xr = -slew
        if xs > 1.0:
            xs = 1.0
            xr = 0.0
        elif xs < -1.0:
            xs = -1.0
            xr = 0.0
        # ---- valve at the port pressures (as the hoseless kernel at the chambers) ----
        pa = hose[i, 0]
        pb = hose[i, 1]
        d1s = ps - pa
        d1t = pa - pt
        d2s = ps - pb
        d2t = pb - pt
        s1s = _sq(d1s, pcr2)
        s1t = _sq(d1t, pcr2)
        s2s = _sq(d2s, pcr2)
        s2t = _sq(d2t, pcr2)
        if valve_on:
            o_p = xs - lap
            o_m = -xs - lap
            up = 0.0
            um = 0.0
            if o_p > 0.0:
                up = _curve(o_p, c, _ROW_EXTEND) if curve_on else o_p
            if o_m > 0.0:
                um = _curve(o_m, c, _ROW_RETRACT) if curve_on else o_m
            klp = kl
            klm = kl
            if leak_on:
                if o_p < 0.0:
                    klp = kl * c0 / (c0 - o_p)
                if o_m < 0.0:
                    klm = kl * c0 / (c0 - o_m)
        else:
            up = xs if xs > 0.0 else 0.0
            um = -xs if xs < 0.0 else 0.0
            klp = kl
            klm = kl
        if valve_on and c[_SATON] != 0.0:  # the valve's flow saturation, as the hoseless kernel
            qv1, qv2, dqv1, dqv2, qp, qt = _saturated_valve(kv, up, um, klp, klm, d1s, d1t, d2s, d2t,
                                                            pcr2, c[_QMAX])
        else:
            qv1 = kv * (up * s1s - um * s1t) + (klp * d1s - klm * d1t)
            qv2 = kv * (um * s2s - up * s2t) + (klm * d2s - klp * d2t)
            dqv1 = -kv * (up * _sq_slope(d1s, pcr2) + um * _sq_slope(d1t, pcr2)) - (klp + klm)
            dqv2 = -kv * (um * _sq_slope(d2s, pcr2) + up * _sq_slope(d2t, pcr2)) - (klm + klp)
            qp = kv * (up * s1s + um * s2s) + klp * d1s + klm * d2s
            qt = kv * (um * s1t + up * s2t) + klm * d1t + klp * d2t
        if supply_on:  # the port flows at the step's start (the supply one step behind)
            q_draw += qp
            q_ret += qt
        # ---- lines and chambers ----
        vi = v[i]
        xi = x[i] - c[_XBACK] * vi  # chamber volumes at the step's midpoint
        if xi < 0.0:
            xi = 0.0
        elif xi > stroke:
            xi = stroke
        vol1 = c[_V01] + a1 * xi
        vol2 = c[_V02] + a2 * (stroke - xi)
        p1 = state[i, 0]
        p2 = state[i, 1]
        qa = hose[i, 2]
        qb = hose[i, 3]
        qi = ci * (p1 - p2)
        leak1 = qi + ce * p1
        leak2 = -qi + ce * p2
        cav1 = _NCONST + 4 * i + 1
        cav2 = _NCONST + 4 * i + 2
        hc1 = refill and c[cav1] > 0.0  # a node holding a cavity stays at the floor
        hc2 = refill and c[cav2] > 0.0
        hv1 = refill and hose[i, 4] > 0.0
        hv2 = refill and hose[i, 5] > 0.0
        if oil_on:  # capacitances V/E(p) of the four nodes (the line's oil is the chambers')
            cva = vh / beta_eff(pa, beta, c[_KSLOPE], c[_ALPHA], c[_NPOLY], c[_PATM])
            cvb = vh / beta_eff(pb, beta, c[_KSLOPE], c[_ALPHA], c[_NPOLY], c[_PATM])
            cc1 = (vol1 + vh) / beta_eff(p1, beta, c[_KSLOPE], c[_ALPHA], c[_NPOLY], c[_PATM])
            cc2 = (vol2 + vh) / beta_eff(p2, beta, c[_KSLOPE], c[_ALPHA], c[_NPOLY], c[_PATM])
        else:
            cva = cv
            cvb = cv
            cc1 = vol1 / beta + cv
            cc2 = vol2 / beta + cv
        dpa, dqa, dp1, dpb, dqb, dp2 = _solve_leg(
            pa, qa, p1, pb, qb, p2, qv1, dqv1, qv2, dqv2, cva, cvb, cc1, cc2, lo, res, -a1 * vi,
            a2 * vi, leak1, leak2, ci + ce, ci, h, th, hv1, hc1, hv2, hc2)
        if oil_on and mid_modulus:  # again with the moduli at the step's mid-pressures
            cva = vh / beta_eff(pa + 0.5 * dpa, beta, c[_KSLOPE], c[_ALPHA], c[_NPOLY], c[_PATM])
            cvb = vh / beta_eff(pb + 0.5 * dpb, beta, c[_KSLOPE], c[_ALPHA], c[_NPOLY], c[_PATM])
            cc1 = (vol1 + vh) / beta_eff(p1 + 0.5 * dp1, beta, c[_KSLOPE], c[_ALPHA], c[_NPOLY], c[_PATM])
            cc2 = (vol2 + vh) / beta_eff(p2 + 0.5 * dp2, beta, c[_KSLOPE], c[_ALPHA], c[_NPOLY], c[_PATM])
            dpa, dqa, dp1, dpb, dqb, dp2 = _solve_leg(
                pa, qa, p1, pb, qb, p2, qv1, dqv1, qv2, dqv2, cva, cvb, cc1, cc2, lo, res, -a1 * vi,
                a2 * vi, leak1, leak2, ci + ce, ci, h, th, hv1, hc1, hv2, hc2)
        q1 = qa + dqa
        q2 = qb + dqb
        p1n = p1 + dp1
        p2n = p2 + dp2
        pan = pa + dpa
        pbn = pb + dpb
        # a held node's step inflow fills its cavity first (hydraulic_kernel._refill)
        if hc1:
            p1n = _refill(c, cav1, h * (qa + th * dqa - a1 * vi - leak1 + ci * dp2), 1.0 / cc1,
                          -h * (ci + ce) / cc1, pmin)
        if hc2:
            p2n = _refill(c, cav2, h * (qb + th * dqb + a2 * vi - leak2 + ci * dp1), 1.0 / cc2,
                          -h * (ci + ce) / cc2, pmin)
        row = hose[i]
        if hv1:
            pan = _refill(row, 4, h * (qv1 - qa - th * dqa), 1.0 / cva, h * dqv1 / cva, pmin)
        if hv2:
            pbn = _refill(row, 5, h * (qv2 - qb - th * dqb), 1.0 / cvb, h * dqv2 / cvb, pmin)
        # clip the states; the clipped volume C dp is the node's cavity (floor) or the relief
        p1 = _clip_booked(p1n, pmin, pmax, cc1, c, cav1, c, _NCONST + 4 * i + 3)
        p2 = _clip_booked(p2n, pmin, pmax, cc2, c, cav2, c, _NCONST + 4 * i + 3)
        state[i, 0] = p1
        state[i, 1] = p2
        state[i, 2] = xs
        state[i, 3] = xr
        hose[i, 0] = _clip_booked(pan, pmin, pmax, cva, row, 4, c, _NCONST + 4 * i + 3)
        hose[i, 1] = _clip_booked(pbn, pmin, pmax, cvb, row, 5, c, _NCONST + 4 * i + 3)
        hose[i, 2] = q1
        hose[i, 3] = q2
        w = vi / c[_VS]
        force_out[i] = a1 * p1 - a2 * p2 - c[_FSC] * math.exp(-w * w) * math.tanh(vi / c[_VE]) \
            - hc[HC_BEXP] * vi
    if supply_on:  # the step's summed port flows, for hydraulic_kernel._advance_supply
        c[_SUPBASE + supply_model.Q_DRAW] = q_draw
        c[_SUPBASE + supply_model.Q_RETURN] = q_ret


@njit(cache=True, nogil=True)
def _advance_hose_from_joints(state, hose, qpos, qvel, q_index, v_index, u_cmd, force_out, c, hc,
                              x_buf, v_buf):
    """`_advance_hose_kernel` reading the slides from MuJoCo's qpos/qvel (as _advance_from_joints)."""
    for i in range(state.shape[0]):
        x_buf[i] = qpos[q_index[i]]
        v_buf[i] = qvel[v_index[i]]
    _advance_hose_kernel(state, hose, x_buf, v_buf, u_cmd, force_out, c, hc)
