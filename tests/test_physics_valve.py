"""Servo valve elements against their closed forms (stewart/physics/valve.py, in the leg kernel)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.hydraulics import (
    HydraulicLegs,
    port_flows,
    signed_sqrt,
    steady_pressures,
    valve_edge_flows,
    valve_flows,
    valve_leakage,
)
from stewart.physics.valve import (
    D633_SLEW_RATE_PER_S,
    ValveParams,
    flow_curve,
    full_stroke_time_s,
    slew_rate_for_full_stroke,
)

P = HydraulicParams()
W, Z = P.spool_omega_rad_s, P.spool_damping_ratio
WD = W * math.sqrt(1 - Z * Z)


def _unit_step(t):
    return 1 - np.exp(-Z * W * t) * (np.cos(WD * t) + Z / math.sqrt(1 - Z * Z) * np.sin(WD * t))


def _run_spool(valve, u_of_step, n_steps, dt, n_legs=1):
    legs = HydraulicLegs(P, n_legs, dt=dt, valve=valve)
    legs.state[:, 2:] = 0.0
    x, v, f = np.full(n_legs, 0.25), np.zeros(n_legs), np.zeros(n_legs)
    xs = np.empty((n_steps + 1, n_legs))
    xr = np.empty((n_steps + 1, n_legs))
    xs[0], xr[0] = legs.state[:, 2], legs.state[:, 3]
    u = np.zeros(n_legs)
    for k in range(n_steps):
        u[:] = u_of_step(k)
        legs.advance_into(x, v, u, f)
        xs[k + 1], xr[k + 1] = legs.state[:, 2], legs.state[:, 3]
    return xs, xr


def test_defaults_are_the_d633_class_valve():
    v = ValveParams()
    # 0-100 % in <= 12 ms (D633 data sheet) with the 80 Hz / 0.7 spool: 97.56 1/s (issue 16; the
    # 1/12 ms = 83.3 1/s before took 13.7 ms)
    assert v.spool_slew_rate_per_s == pytest.approx(slew_rate_for_full_stroke(0.012, W, Z), rel=1e-4)
    assert full_stroke_time_s(v.spool_slew_rate_per_s, W, Z) <= 0.012
    assert (v.lap_fraction, v.hysteresis_fraction) == (0.0, 0.0)
    assert math.isinf(v.leakage_decay_fraction) and v.is_linear_curve


# ---------------------------------------------------------------- spool dynamics
def test_small_signal_step_is_the_exact_second_order():
    # a 5 % step peaks at 0.05 * 0.46 w = 11.6 1/s, far below the 83 1/s slew limit: the exact
    # 80 Hz, zeta 0.7 step response at every sample (the slew branch must not touch it)
    dt = 5e-4
    xs, xr = _run_spool(ValveParams(), lambda k: 0.05, 60, dt)
    t = np.arange(61) * dt
    np.testing.assert_allclose(xs[:, 0], 0.05 * _unit_step(t), rtol=0, atol=1e-14)
    assert np.max(np.abs(xr)) < ValveParams().spool_slew_rate_per_s / 5


def test_small_signal_frequency_response_matches_the_transfer_function():
    # u = 0.02 sin(w t) at 10, 40, 80, 160 Hz (ZOH at dt = 1e-5 s); lock-in over whole periods
    # after the transient; G(jw) = w_v^2 / (w_v^2 - w^2 + 2 j z w_v w), times the ZOH delay e^(-jw dt/2)
    dt = 1e-5
    for f_hz in (10.0, 40.0, 80.0, 160.0):
        w = 2 * math.pi * f_hz
        per = int(round(1 / (f_hz * dt)))
        n = 12 * per
        xs, xr = _run_spool(ValveParams(), lambda k: 0.02 * math.sin(w * k * dt), n, dt)
        assert np.max(np.abs(xr)) < ValveParams().spool_slew_rate_per_s  # small signal
        # the sample at k + 1 responds to the staircase held from k: compare at t = (k + 1) dt
        t = (np.arange(n + 1)) * dt
        sel = slice(n + 1 - 8 * per, n + 1)
        a = np.column_stack([np.sin(w * t[sel]), np.cos(w * t[sel])])
        (cs, cc), *_ = np.linalg.lstsq(a, xs[sel, 0], rcond=None)
        meas = complex(cs, cc) / 0.02  # x = A Im(G e^{jwt}) = A (Re G sin + Im G cos)
        g = W**2 / (W**2 - w**2 + 2j * Z * W * w) * np.exp(-1j * w * dt / 2)
        assert abs(meas) == pytest.approx(abs(g), rel=2e-4)
        assert math.degrees(np.angle(meas / g)) == pytest.approx(0.0, abs=0.02)


@pytest.mark.parametrize("slew", [D633_SLEW_RATE_PER_S, 1 / 0.012], ids=["default", "before issue 16"])
def test_large_signal_step_ramps_at_the_slew_rate(slew):
    # full step 0 -> 1: accelerate (linear), ramp at exactly slew, then the linear approach once
    # w^2 e < 2 z w slew (e = 1 - x_v); closed form of each phase
    valve = ValveParams(spool_slew_rate_per_s=slew)
    slew, dt = valve.spool_slew_rate_per_s, 1e-5
    xs, xr = _run_spool(valve, lambda k: 1.0, 2000, dt)
    x = xs[:, 0]
    dx = np.diff(x)
    ramp = np.flatnonzero(xr[1:, 0] == slew)  # steps that end on the limit
    # ramp: one contiguous stretch, increments of exactly slew dt
    assert ramp.size > 700 and np.all(np.diff(ramp) == 1)  # 7.3 ms (default) or 9.0 ms (83.3 1/s)
    # (the entry step ends on the limit but its mean rate is still below it)
    np.testing.assert_allclose(dx[ramp[1:]], slew * dt, rtol=1e-9)
    # closed form phases
    t1 = brentq(lambda t: W / math.sqrt(1 - Z * Z) * math.exp(-Z * W * t) * math.sin(WD * t) - slew,
                0.0, 0.5 * math.pi / WD)
    x1 = float(_unit_step(np.array(t1)))
    e_star = 2 * Z * slew / W

    def e3(t):  # from (1 - e*, slew): e = 1 - x of the linear system
        return math.exp(-Z * W * t) * (e_star * math.cos(WD * t) + (Z * W * e_star - slew) / WD * math.sin(WD * t))

    t3 = brentq(e3, 1e-6, math.pi / WD)
    t_full = t1 + (1 - e_star - x1) / slew + t3
    k_full = int(np.argmax(x >= 1.0))
    assert k_full * dt == pytest.approx(t_full, abs=3 * dt)
    # the same closed form in the library; the default reaches 100 % at 12.000 ms (the data
    # sheet's <= 12 ms), the old 83.3 1/s at 13.720 ms (closed form 13.715)
    assert full_stroke_time_s(slew, W, Z) == pytest.approx(t_full, rel=1e-9)
    if slew == D633_SLEW_RATE_PER_S:
        assert k_full * dt <= 0.012 + 2 * dt
    assert ramp[0] * dt == pytest.approx(t1, abs=2 * dt)
    assert x[ramp[-1] + 1] == pytest.approx(1 - e_star, abs=2 * slew * dt)
    # ramp extrapolated over the full stroke: 1/slew
    assert 1.0 / (dx[ramp[1:]].mean() / dt) == pytest.approx(1 / slew, rel=1e-12)


# ---------------------------------------------------------------- lap
def test_overlap_is_a_dead_band_then_the_linear_shift():
    lap = 0.1
    q = P.replace(valve_null_leakage_m3_per_s_pa=0.0, transition_pressure_pa=1e-3)
    valve = ValveParams(lap_fraction=lap)
    p1, p2, ps = 8e6, 9e6, q.supply_pressure_pa
    u = np.linspace(-1, 1, 201)
    q_pa, q_at, q_pb, q_bt = valve_edge_flows(u, p1, p2, q, valve=valve)
    inside = np.abs(u) <= lap
    for e in (q_pa, q_at, q_pb, q_bt):
        assert np.all(e[inside] == 0.0)
    kv = q.valve_coefficient
    out_p = u > lap
    np.testing.assert_allclose(q_pa[out_p], kv * (u[out_p] - lap) * math.sqrt(ps - p1), rtol=1e-12)
    np.testing.assert_allclose(q_bt[out_p], kv * (u[out_p] - lap) * math.sqrt(p2), rtol=1e-12)
    out_m = u < -lap
    np.testing.assert_allclose(q_pb[out_m], kv * (-u[out_m] - lap) * math.sqrt(ps - p2), rtol=1e-12)
    # in the kernel: a blocked leg inside the dead band keeps its pressures (no flow at all)
    legs = HydraulicLegs(q.replace(internal_leakage_m3_per_s_pa=0.0), 1, dt=5e-4, valve=valve)
    legs.state[0] = (p1, p2, 0.0, 0.0)
    f = np.zeros(1)
    for _ in range(200):
        legs.advance_into(np.array([0.25]), np.zeros(1), np.array([0.09]), f)
    assert legs.state[0, 2] == pytest.approx(0.09, abs=1e-9)
    assert (legs.state[0, 0], legs.state[0, 1]) == (p1, p2)


@pytest.mark.parametrize("c0", [math.inf, 0.01, 0.03], ids=["constant leakage", "c0 1 %", "c0 3 %"])
def test_pressure_gain_inside_the_dead_band_follows_the_leakage_decay(c0):
    """Issue 16 ("Also"): inside an overlap's dead band only the covered edges' laminar leakage
    sets a blocked chamber's pressure, kl_PA (ps - p1) = kl_AT (p1 - pT) with kl = Kl c0/(c0 + cover),
    so p1(u) = (ps (c0 + lap + u) + pT (c0 + lap - u)) / (2 (c0 + lap)): the pressure gain is
    (ps - pT) / (2 (c0 + lap)) per unit spool (lap = c0 = 1 %: 525 MPa, i.e. 5.25 MPa per 1 % of
    stroke) and the null leakage per edge Kl c0/(c0 + lap). With constant leakage (c0 = inf, the
    default) the gain is 0 while every covered edge keeps the critically lapped valve's Kl."""
    lap = 0.01
    q = P.replace(internal_leakage_m3_per_s_pa=0.0)
    valve = ValveParams(lap_fraction=lap, leakage_decay_fraction=c0)
    ps, pt, kl = q.supply_pressure_pa, q.tank_pressure_pa, q.valve_null_leakage_m3_per_s_pa
    us = np.linspace(-0.9 * lap, 0.9 * lap, 7)
    p1 = np.array([steady_pressures(0.25, 0.0, u, q, valve=valve)[0] for u in us])
    c = c0 if math.isfinite(c0) else 1e300
    np.testing.assert_allclose(p1, (ps * (c + lap + us) + pt * (c + lap - us)) / (2 * (c + lap)), rtol=1e-9)
    gain = np.polyfit(us, p1, 1)[0]
    assert gain == pytest.approx((ps - pt) / (2 * (c + lap)), rel=1e-6, abs=1e-3)
    kl_p, kl_m = valve_leakage(0.0, q, valve)
    assert float(kl_p) == float(kl_m) == pytest.approx(kl * c / (c + lap), rel=1e-12)


def test_underlap_doubles_the_null_flow_gain():
    # critical-centre underlap: all four edges open by |lap| at null; at the symmetric null
    # pressures the gain dQ1/du is twice the critically centred valve's one-sided gain
    q = P.replace(valve_null_leakage_m3_per_s_pa=0.0, transition_pressure_pa=1e-3)
    ps = q.supply_pressure_pa
    under = ValveParams(lap_fraction=-0.02)
    du = 1e-4
    g_under = (valve_flows(du, ps / 2, ps / 2, q, valve=under)[0]
               - valve_flows(-du, ps / 2, ps / 2, q, valve=under)[0]) / (2 * du)
    g_zero = valve_flows(du, ps / 2, ps / 2, q)[0] / du
    assert g_under == pytest.approx(2 * g_zero, rel=1e-9)
    # null flow through the underlap: P->A and A->T both pass Kv |lap| sqrt(ps/2)
    q_pa, q_at, _, _ = valve_edge_flows(0.0, ps / 2, ps / 2, q, valve=under)
    assert q_pa == pytest.approx(q.valve_coefficient * 0.02 * math.sqrt(ps / 2), rel=1e-12)
    assert q_at == pytest.approx(q_pa, rel=1e-12)
    # and outside the underlap the gain is the critically centred one again
    g_out = (valve_flows(0.3 + du, ps / 2, ps / 2, q, valve=under)[0]
             - valve_flows(0.3 - du, ps / 2, ps / 2, q, valve=under)[0]) / (2 * du)
    assert g_out == pytest.approx(g_zero, rel=1e-6)


# ---------------------------------------------------------------- hysteresis
@pytest.mark.parametrize("h", [0.004, 0.02])
def test_hysteresis_loop_width_in_a_slow_triangle_sweep(h):
    # triangle -0.3 -> 0.3 -> -0.3 at r = 0.05 1/s; the spool tracks a ramp with the lag
    # 2 z r / w of the 2nd order, on opposite sides on the two branches, and the command held
    # over a step is the ramp r dt/2 late: at equal spool position the loop is
    # h + 4 z r / w - r dt wide (closed form), at every level
    dt, r, amp = 5e-4, 0.05, 0.3
    half = int(round(2 * amp / r / dt))

    def u_of(k):
        k = k % (2 * half)
        return -amp + r * dt * k if k < half else amp - r * dt * (k - half)

    valve = ValveParams(hysteresis_fraction=h)
    legs = HydraulicLegs(P, 1, dt=dt, valve=valve)
    legs.state[0, 2:] = (-amp + h / 2, 0.0)
    legs.aux[0, 0] = -amp + h / 2
    f, x, v = np.zeros(1), np.array([0.25]), np.zeros(1)
    cmd, pos = np.empty(2 * half), np.empty(2 * half)
    for k in range(2 * half):
        cmd[k] = u_of(k)
        legs.advance_into(x, v, np.array([cmd[k]]), f)
        pos[k] = legs.state[0, 2]
    up = slice(half // 4, half - 10)
    dn = slice(half + half // 4, 2 * half - 10)
    expected = h + 4 * Z * r / W - r * dt
    for level in (-0.1, 0.0, 0.1):
        u_up = np.interp(level, pos[up], cmd[up])
        u_dn = np.interp(level, pos[dn][::-1], cmd[dn][::-1])
        assert u_up - u_dn == pytest.approx(expected, abs=1e-7)
        assert u_up - u_dn == pytest.approx(h, rel=0.07)  # the lag terms are 1.3 % / 6.3 % of h


# ---------------------------------------------------------------- flow curve and leakage
def test_flow_gain_curve_per_direction_is_reproduced():
    q = P.replace(valve_null_leakage_m3_per_s_pa=0.0, transition_pressure_pa=1e-3)
    valve = ValveParams(flow_curve_opening=(0.0, 0.2, 0.6, 1.0), flow_curve_extend=(0.0, 0.05, 0.4, 1.0),
                        flow_curve_retract=(0.0, 0.1, 0.5, 0.85))
    dpe = q.rated_pressure_drop_pa / 2
    ps, qn = q.supply_pressure_pa, q.rated_flow_m3_per_s
    for u in (0.1, 0.2, 0.4, 0.6, 0.8, 1.0):
        g_e = np.interp(u, valve.flow_curve_opening, valve.flow_curve_extend)
        g_r = np.interp(u, valve.flow_curve_opening, valve.flow_curve_retract)
        q_pa, _, _, q_bt = valve_edge_flows(u, ps - dpe, dpe, q, valve=valve)
        _, q_at, q_pb, _ = valve_edge_flows(-u, dpe, ps - dpe, q, valve=valve)
        assert q_pa / qn == pytest.approx(g_e, rel=1e-9)  # rated drop: Q/Q_N = g(u)
        assert q_bt / qn == pytest.approx(g_e, rel=1e-9)
        assert q_pb / qn == pytest.approx(g_r, rel=1e-9)
        assert q_at / qn == pytest.approx(g_r, rel=1e-9)
    # beyond the last point: linear extrapolation of the last segment
    assert float(flow_curve(1.1, (0, 0.5, 1.0), (0, 0.2, 1.0))) == pytest.approx(1.16, rel=1e-12)


def test_null_leakage_peaks_at_null_and_falls_with_opening():
    # blocked ports (v = 0, no cross-piston leakage): the supply draw is the valve's leakage.
    # Zero lap, c0 = 2 %: once the open edges dominate (|u| >> Kl sqrt(p_cr)/Kv = 3e-4) the flow
    # goes through the two covered edges in series with the open ones: Q = 2 Kl c0/(c0 + |u|) ps
    q = P.replace(internal_leakage_m3_per_s_pa=0.0)
    c0 = 0.02
    valve = ValveParams(leakage_decay_fraction=c0)
    ps, kl = q.supply_pressure_pa, q.valve_null_leakage_m3_per_s_pa
    us = np.array([0.0, 0.005, 0.01, 0.02, 0.05, 0.1, 0.3])
    draw = []
    for u in us:
        for sign in (1.0, -1.0):
            init = None if u == 0 else ((ps, 0.0) if sign > 0 else (0.0, ps))
            p1, p2 = steady_pressures(0.25, 0.0, sign * u, q, valve=valve, p_init=init)
            q_p, q_t = port_flows(sign * u, p1, p2, q, valve=valve)
            assert q_p == pytest.approx(q_t, rel=1e-6)  # blocked ports: P in = T out
            draw.append(float(q_p)) if sign > 0 else None
    draw = np.array(draw)
    assert draw[0] == pytest.approx(kl * ps, rel=1e-6)  # null: Kl (ps - ps/2) x 2 edges
    # series path per chamber: open edge (turbulent Kv u sq(d) + laminar Kl d) into the covered
    # edge Kl c0/(c0 + u) (ps - d); both chambers alike by symmetry; Q = 2 klc (ps - d)
    kv, pcr = q.valve_coefficient, q.transition_pressure_pa
    closed = []
    for u in us[1:]:
        klc = kl * c0 / (c0 + u)
        d = brentq(lambda d: kv * u * float(signed_sqrt(d, pcr)) + kl * d - klc * (ps - d), 0.0, ps,
                   xtol=1e-9)
        closed.append(2 * klc * (ps - d))
    np.testing.assert_allclose(draw[1:], closed, rtol=1e-6)
    # and for |u| >> Kl sqrt(p_cr)/Kv the open edges do not matter: 2 Kl c0/(c0 + u) ps
    np.testing.assert_allclose(draw[-3:], 2 * kl * c0 / (c0 + us[-3:]) * ps, rtol=0.01)
    assert np.all(np.diff(draw[1:]) < 0)  # falls with opening
    # the conductances themselves
    kp, km = valve_leakage(np.array([0.0, 0.05, -0.05]), q, valve)
    np.testing.assert_allclose(kp, [kl, kl, kl * c0 / (c0 + 0.05)], rtol=1e-15)
    np.testing.assert_allclose(km, [kl, kl * c0 / (c0 + 0.05), kl], rtol=1e-15)
