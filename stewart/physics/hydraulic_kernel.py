"""The compiled (numba) production step of N hydraulic legs: exact ZOH spool step (with the valve
options), then one linearly implicit (Rosenbrock-Euler) pressure step with the analytic 2x2
Jacobian and the chamber volumes at the step's midpoint, pressure states clipped at the floor (the
clipped volume kept as a cavity that the chamber refills before its pressure rises again) and the
ceiling; the shared supply advanced after it by `_advance_supply` (a call of its own, which every
caller makes when c[_SUPPLY] is set). Equal to the numpy equations of
stewart.physics.hydraulic_equations to rounding (tests/test_hydraulics*.py).

The kernel reads its parameters from one constants vector `c`; its layout is defined here and
filled by stewart.physics.hydraulics.HydraulicLegs.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from stewart.physics import supply as supply_model
from stewart.physics import valve as valve_model
from stewart.physics.oil import beta_eff
from stewart.physics.supply import supply_step


# ---------------------------------------------------------------------------------------------
# compiled production kernel
# ---------------------------------------------------------------------------------------------
def _drop_stale_kernel_cache(module: str = "hydraulic_kernel",
                             deps: tuple[str, ...] = ("valve", "oil", "supply")) -> None:
    """numba's on-disk cache of a function is keyed by its own file only: the kernel below
    compiles in stewart/physics/{valve,oil,supply}.py functions and would keep a stale copy of
    them after an edit there. Delete `module`'s cache files when the sources it compiles in
    (`deps`, files of this package) change."""
    import hashlib
    import pathlib

    try:
        here = pathlib.Path(__file__).resolve()
        files = [here.parent / f"{name}.py" for name in deps]
        digest = hashlib.sha256(b"".join(d.read_bytes() for d in files)).hexdigest()
        cache = here.parent / "__pycache__"
        stamp = cache / f"{module}.deps.sha256"
        if stamp.is_file() and stamp.read_text() == digest:
            return
        for f in list(cache.glob(f"{module}.*.nbi")) + list(cache.glob(f"{module}.*.nbc")):
            f.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:  # read-only install or a concurrent cleaner: numba recompiles if needed
        pass


_drop_stale_kernel_cache()

# Layout of the constants vector `c` of the kernel.
_PS, _PT, _BETA, _A1, _A2, _S, _V01, _V02, _CI, _CE, _KV, _KL, _PCR2, _PMIN, _PMAX = range(15)
_FSC, _VS, _VE, _DT, _A11, _A12, _A21, _A22, _B1, _B2 = range(15, 25)
# integration choices (HydraulicParams.pressure_update / cavitation / viscous_friction): the
# chamber volume is taken at x - _XBACK v (_XBACK = dt/2: the step's midpoint; 0: its end), 1/0
# the oil modulus at the step's mid-pressure (else at its start), 1/0 refill the cavity, the
# viscous coefficient applied explicitly in the leg force (0: MuJoCo's joint damping has it)
_XBACK, _MIDP, _REFILL, _BEXP = range(25, 29)
# valve options (stewart.physics.valve): flags 0/1, then values; flow-curve table
_VALVE, _SLEWON, _SLEW, _PLAYON, _HH, _LAP, _LEAKON, _C0, _CURVEON, _NPTS = range(29, 39)
_TAB = 39  # opening[MAX], extend[MAX], retract[MAX]
# The flow-curve rows `_curve` reads, as int64 (not Python ints): numba would compile `_curve` once
# per literal row, a second time for nothing on every cold cache.
_ROW_EXTEND, _ROW_RETRACT = np.int64(1), np.int64(2)
_MAXP = valve_model.MAX_CURVE_POINTS
# oil options (stewart.physics.oil)
_OIL, _KSLOPE, _ALPHA, _NPOLY, _PATM = range(_TAB + 3 * _MAXP, _TAB + 3 * _MAXP + 5)
# valve flow saturation (ValveParams.max_edge_flow_m3_per_s): flag, limit [m^3/s]
_SATON, _QMAX = _PATM + 1, _PATM + 2
# supply (stewart.physics.supply): flag, then the supply block (constants and state)
_SUPPLY = _PATM + 3
_SUPBASE = _SUPPLY + 1
_NCONST = _SUPBASE + supply_model.NSUP
# columns of HydraulicLegs.aux
AUX_PLAY, AUX_CAV_CAP, AUX_CAV_ROD, AUX_CEILING = range(4)
# Where the supply and return pressures at the valve ports sit in `HydraulicLegs.constants`
# (read by the loop's compiled recorder).
CONST_SUPPLY_PRESSURE, CONST_RETURN_PRESSURE = _PS, _PT


@njit(cache=True, nogil=True)
def _sq(d, pcr2):
    return d / math.sqrt(math.sqrt(d * d + pcr2))


@njit(cache=True, nogil=True)
def _sq_slope(d, pcr2):
    s = d * d + pcr2
    return (0.5 * d * d + pcr2) / (s * math.sqrt(math.sqrt(s)))


@njit(cache=True, nogil=True)
def _curve(a, c, row):
    """Piecewise-linear flow curve of table row 1 (extend) or 2 (retract) at opening a > 0."""
    n = int(c[_NPTS])
    k = 1
    while k < n - 1 and a > c[_TAB + k]:
        k += 1
    a0 = c[_TAB + k - 1]
    g = _TAB + row * _MAXP
    return c[g + k - 1] + (a - a0) * ((c[g + k] - c[g + k - 1]) / (c[_TAB + k] - a0))


@njit(cache=True, nogil=True)
def _pressure_increments(g1, g2, n1, n2, k1, k2, ci, h, hold1, hold2):
    """(dp1, dp2) [Pa] of one linearly implicit step (I - h J) dp = h f with f_i = g_i n_i
    (g = E/V [Pa/m^3], n the net inflows [m^3/s]), J = [[g1 k1, g1 ci], [g2 ci, g2 k2]]; a
    chamber that holds a cavity (hold) keeps its pressure (dp = 0)."""
    m11 = 1.0 - h * g1 * k1
    m12 = -h * g1 * ci
    m21 = -h * g2 * ci
    m22 = 1.0 - h * g2 * k2
    r1 = h * (g1 * n1)
    r2 = h * (g2 * n2)
    if hold1:
        m11, m12, r1 = 1.0, 0.0, 0.0
    if hold2:
        m22, m21, r2 = 1.0, 0.0, 0.0
    det = m11 * m22 - m12 * m21
    return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m21 * r1) / det


@njit(cache=True, nogil=True)
def _edge(kv, a, d, pcr2, qmax):
    """(flow, pressure slope) of one metering edge at opening a and drop d, |flow| <= qmax."""
    q = kv * a * _sq(d, pcr2)
    if q > qmax:
        return qmax, 0.0
    if q < -qmax:
        return -qmax, 0.0
    return q, kv * a * _sq_slope(d, pcr2)


@njit(cache=True, nogil=True)
def _saturated_valve(kv, up, um, klp, klm, d1s, d1t, d2s, d2t, pcr2, qmax):
    """(Q1, Q2, dQ1/dp1, dQ2/dp2, Q_P, Q_T) of the valve with each edge's flow limited to qmax
    (hydraulic_equations.valve_edge_flows with a ValveParams.max_edge_flow_m3_per_s)."""
    pa, gpa = _edge(kv, up, d1s, pcr2, qmax)
    at, gat = _edge(kv, um, d1t, pcr2, qmax)
    pb, gpb = _edge(kv, um, d2s, pcr2, qmax)
    bt, gbt = _edge(kv, up, d2t, pcr2, qmax)
    q1 = (pa - at) + (klp * d1s - klm * d1t)
    q2 = (pb - bt) + (klm * d2s - klp * d2t)
    dq1 = -(gpa + gat) - (klp + klm)
    dq2 = -(gpb + gbt) - (klm + klp)
    return q1, q2, dq1, dq2, pa + pb + klp * d1s + klm * d2s, at + bt + klm * d1t + klp * d2t


@njit(cache=True, nogil=True)
def _refill(c, k, inflow, g, hj, pmin):
    """Pressure [Pa] at the end of a step of a chamber that starts at the floor pmin with a cavity
    of volume c[k] [m^3]: the net inflow volume [m^3] of the step fills the cavity first (c[k]
    updated); once it is closed, the rest of the inflow compresses the oil over the rest of the
    step (linearly implicit, hj = h dp'/dp of the chamber)."""
    rest = c[k] - inflow
    if rest >= 0.0:
        c[k] = rest
        return pmin
    rest_of_step = -rest / inflow  # = 1 - c[k]/inflow: the fraction after the cavity closed
    c[k] = 0.0
    return pmin - rest * g / (1.0 - rest_of_step * hj)


def _make_advance_kernel(options: bool):
    """The legs' kernel `_advance_kernel`; options=False: the same kernel without the code of the
    valve options (flow curves, lap, leakage decay, saturation) and the oil's E(p), for plants
    whose c[_VALVE] and c[_OIL] are 0 (`_advance_kernel_plain`). numba prunes a branch on the
    closure's constant before it types anything, so the plain kernel never compiles those callees
    (~1 s of a first run's CPU); every other operation is the full kernel's, in the same order (the
    same numbers bit for bit: tests/test_hydraulics_options.py). Each variant is cached by numba
    under its closure value."""

    @njit(cache=True, nogil=True)
    def _advance_kernel(state, x, v, u_cmd, force_out, c):
        """In-place production step of all legs; writes A1 p1 - A2 p2 - Stribeck excess(v) - b v
        (b: c[_BEXP], 0 when MuJoCo's joint damping has it) to force_out.

        Integration (HydraulicParams choices): chamber volumes at x - c[_XBACK] v (the step's
        midpoint), with an oil modulus E at the step's mid-pressure (c[_MIDP]), cavities kept and
        refilled (c[_REFILL]). Options (flags in c): valve (play, slew, lap, leakage decay, flow
        curves), oil (E(p), cavitation floor in c[_PMIN]), supply (the shared supply block advanced
        after the legs with their summed port flows, which the kernel leaves in the supply block for
        `_advance_supply`; the caller calls it next). With every option flag off and the integration before issue 16
        (HydraulicParams.before_issue_16) the arithmetic is the pre-option kernel's, operation for
        operation (tests/test_hydraulics_options.py).
        """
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
        slew, hh, lap, c0 = c[_SLEW], c[_HH], c[_LAP], c[_C0]
        refill = c[_REFILL] != 0.0
        mid_modulus = c[_MIDP] != 0.0
        q_draw = 0.0
        q_ret = 0.0
        for i in range(state.shape[0]):
            uc = u_cmd[i]
            if play_on:  # backlash of width 2 hh on the command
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
            vi = v[i]
            xi = x[i] - c[_XBACK] * vi  # where the chamber volumes are taken (the step's midpoint)
            if xi < 0.0:
                xi = 0.0
            elif xi > stroke:
                xi = stroke
            vol1 = c[_V01] + a1 * xi
            vol2 = c[_V02] + a2 * (stroke - xi)
            p1 = state[i, 0]
            p2 = state[i, 1]
            d1s = ps - p1
            d1t = p1 - pt
            d2s = ps - p2
            d2t = p2 - pt
            s1s = _sq(d1s, pcr2)
            s1t = _sq(d1t, pcr2)
            s2s = _sq(d2s, pcr2)
            s2t = _sq(d2t, pcr2)
            if options and valve_on:  # (pruned before typing when options is False)
                o_p = xs - lap  # P->A and B->T edges
                o_m = -xs - lap  # P->B and A->T edges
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
                if c[_SATON] != 0.0:  # each edge's flow limited to Q_max (stewart.physics.valve)
                    q1, q2, dq1, dq2, qp, qt = _saturated_valve(kv, up, um, klp, klm, d1s, d1t, d2s, d2t,
                                                                pcr2, c[_QMAX])
                    if supply_on:
                        q_draw += qp
                        q_ret += qt
                else:
                    q1 = kv * (up * s1s - um * s1t) + (klp * d1s - klm * d1t)
                    q2 = kv * (um * s2s - up * s2t) + (klm * d2s - klp * d2t)
                    dq1 = -kv * (up * _sq_slope(d1s, pcr2) + um * _sq_slope(d1t, pcr2)) - (klp + klm)
                    dq2 = -kv * (um * _sq_slope(d2s, pcr2) + up * _sq_slope(d2t, pcr2)) - (klm + klp)
                    if supply_on:
                        q_draw += kv * (up * s1s + um * s2s) + klp * d1s + klm * d2s
                        q_ret += kv * (um * s1t + up * s2t) + klm * d1t + klp * d2t
            else:
                up = xs if xs > 0.0 else 0.0
                um = -xs if xs < 0.0 else 0.0
                q1 = kv * (up * s1s - um * s1t) + kl * (d1s - d1t)
                q2 = kv * (um * s2s - up * s2t) + kl * (d2s - d2t)
                dq1 = -kv * (up * _sq_slope(d1s, pcr2) + um * _sq_slope(d1t, pcr2)) - 2.0 * kl
                dq2 = -kv * (um * _sq_slope(d2s, pcr2) + up * _sq_slope(d2t, pcr2)) - 2.0 * kl
                if supply_on:
                    q_draw += kv * (up * s1s + um * s2s) + kl * (d1s + d2s)
                    q_ret += kv * (um * s1t + up * s2t) + kl * (d1t + d2t)
            qi = ci * (p1 - p2)
            n1 = q1 - a1 * vi - qi - ce * p1  # net inflows [m^3/s] and their slopes d n_i / d p_i
            n2 = q2 + a2 * vi + qi - ce * p2
            k1 = dq1 - ci - ce
            k2 = dq2 - ci - ce
            cav1 = _NCONST + 4 * i + 1
            cav2 = _NCONST + 4 * i + 2
            hold1 = refill and c[cav1] > 0.0  # a chamber holding a cavity stays at the floor
            hold2 = refill and c[cav2] > 0.0
            if options and oil_on:
                g1 = beta_eff(p1, beta, c[_KSLOPE], c[_ALPHA], c[_NPOLY], c[_PATM]) / vol1
                g2 = beta_eff(p2, beta, c[_KSLOPE], c[_ALPHA], c[_NPOLY], c[_PATM]) / vol2
                d1, d2 = _pressure_increments(g1, g2, n1, n2, k1, k2, ci, h, hold1, hold2)
                if mid_modulus:  # again with the modulus at the step's mid-pressure
                    g1 = beta_eff(p1 + 0.5 * d1, beta, c[_KSLOPE], c[_ALPHA], c[_NPOLY], c[_PATM]) / vol1
                    g2 = beta_eff(p2 + 0.5 * d2, beta, c[_KSLOPE], c[_ALPHA], c[_NPOLY], c[_PATM]) / vol2
                    d1, d2 = _pressure_increments(g1, g2, n1, n2, k1, k2, ci, h, hold1, hold2)
            else:
                g1 = beta / vol1
                g2 = beta / vol2
                d1, d2 = _pressure_increments(g1, g2, n1, n2, k1, k2, ci, h, hold1, hold2)
            p1 = p1 + d1
            p2 = p2 + d2
            if hold1:  # the step's net inflow fills the cavity first
                p1 = _refill(c, cav1, h * (n1 + ci * d2), g1, h * g1 * k1, pmin)
            if hold2:
                p2 = _refill(c, cav2, h * (n2 + ci * d1), g2, h * g2 * k2, pmin)
            # clip the states, not just the output (anti-windup, hydraulics.md 1.5); the clipped
            # compressibility volume dp / (beta / V) is the cavity (floor) or the relief (ceiling) flow
            if p1 < pmin:
                c[cav1] += (pmin - p1) / g1
                p1 = pmin
            elif p1 > pmax:
                c[_NCONST + 4 * i + 3] += (p1 - pmax) / g1
                p1 = pmax
            if p2 < pmin:
                c[cav2] += (pmin - p2) / g2
                p2 = pmin
            elif p2 > pmax:
                c[_NCONST + 4 * i + 3] += (p2 - pmax) / g2
                p2 = pmax
            state[i, 0] = p1
            state[i, 1] = p2
            state[i, 2] = xs
            state[i, 3] = xr
            w = vi / c[_VS]
            force_out[i] = a1 * p1 - a2 * p2 - c[_FSC] * math.exp(-w * w) * math.tanh(vi / c[_VE]) \
                - c[_BEXP] * vi
        if supply_on:  # the step's summed port flows, for _advance_supply
            c[_SUPBASE + supply_model.Q_DRAW] = q_draw
            c[_SUPBASE + supply_model.Q_RETURN] = q_ret
    return _advance_kernel


_advance_kernel = _make_advance_kernel(True)
_advance_kernel_plain = _make_advance_kernel(False)


@njit(cache=True, nogil=True)
def _advance_supply(c):
    """The shared supply block (c[_SUPPLY] set) advanced over the step just taken by the legs'
    kernel, with the summed P- and T-port flows it left in the block; its p_supply / p_return
    become c[_PS] / c[_PT] for the next step. Called after the legs' kernel, not from it, so that
    a plant without a supply never compiles the supply's step (~1 s of a first run's CPU)."""
    sup = c[_SUPBASE:_NCONST]
    supply_step(sup, sup[supply_model.Q_DRAW], sup[supply_model.Q_RETURN], c[_DT])
    c[_PS] = sup[supply_model.P_SUPPLY]
    c[_PT] = sup[supply_model.P_RET]


@njit(cache=True, nogil=True)
def _advance_from_joints(state, qpos, qvel, q_index, v_index, u_cmd, force_out, c, x_buf, v_buf):
    """`_advance_kernel` reading piston positions and velocities straight from MuJoCo's qpos and
    qvel (slide joints at q_index / v_index): one compiled call per physics step, no gathering in
    Python. force_out may be MjData.ctrl itself."""
    _gather_joints(qpos, qvel, q_index, v_index, x_buf, v_buf)
    _advance_kernel(state, x_buf, v_buf, u_cmd, force_out, c)


@njit(cache=True, nogil=True)
def _advance_plain_from_joints(state, qpos, qvel, q_index, v_index, u_cmd, force_out, c, x_buf, v_buf):
    """`_advance_from_joints` with `_advance_kernel_plain` (c[_VALVE] = c[_OIL] = 0)."""
    _gather_joints(qpos, qvel, q_index, v_index, x_buf, v_buf)
    _advance_kernel_plain(state, x_buf, v_buf, u_cmd, force_out, c)


@njit(cache=True, nogil=True)
def _gather_joints(qpos, qvel, q_index, v_index, x_buf, v_buf):
    """Piston positions x_buf and velocities v_buf from the slide joints at q_index / v_index."""
    for i in range(x_buf.shape[0]):
        x_buf[i] = qpos[q_index[i]]
        v_buf[i] = qvel[v_index[i]]
