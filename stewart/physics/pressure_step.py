"""One production pressure step as plain numpy (the twin of the compiled kernel,
stewart.physics.hydraulic_kernel), and the flows of such a step: the numpy reference the kernel is
tested against, and what the energy audit (stewart.sim.energy_audit) books a step's flows with.

Conventions (docs/ARCHITECTURE.md): x [m] piston position from full retraction, v [m/s] > 0
extending; p1 cap side, p2 rod side [Pa gauge]; spool in [-1, 1], u > 0 connects P->A and B->T.
"""

from __future__ import annotations

import numpy as np

from stewart.core.errors import ConfigError
from stewart.physics import valve as valve_model
from stewart.physics.hydraulic_equations import (
    _edge_gains,
    _pressures,
    chamber_volumes,
    pressure_jacobian,
    pressure_rates,
    signed_sqrt,
    signed_sqrt_slope,
    spool_zoh_matrices,
    valve_leakage,
)
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.oil import OilParams, effective_bulk_modulus
from stewart.physics.valve import ValveParams

__all__ = ["linearly_implicit_step", "refill_cavity", "step_flows", "step_volume_position"]


def linearly_implicit_step(state, x, v, u_cmd, dt, params: HydraulicParams, supply_pressure_pa=None,
                           spool_matrices=None, *, valve: ValveParams | None = None,
                           oil: OilParams | None = None, tank_pressure_pa=None, aux=None,
                           pressure_ceiling_pa=None):
    """numpy reference of the production step; returns the new state (n, 4) (input untouched).

    1. valve (optional): play on the command (state in aux[:, 0], updated in place);
    2. spool: exact ZOH step with u_cmd (slew-limited with a valve), then clip to [-1, 1] (rate
       zeroed at the stop);
    3. pressures: (I - dt J(p_n)) dp = dt f(p_n, x_m, v, spool_{n+1}) with the chamber volumes
       at x_m = step_volume_position(x, v, dt) (the step's midpoint) and, with a pressure-
       dependent oil modulus, E taken at the mid-pressure p_n + dp/2 of a first such step (then
       the step again: params.pressure_update = "midpoint"; E(p_n) with "end_volume"), then clip to
       [floor, ceiling]; floor = oil.cavitation_pressure_pa or min_pressure_pa. The clipped
       volumes dp/(E/V) are added to aux[:, 1] (cap, floor: the cavity), aux[:, 2] (rod, floor)
       and aux[:, 3] (both, ceiling). A chamber whose cavity aux[:, 1 or 2] is > 0 stays at the
       floor while the step's net inflow refills it (params.cavitation = "refill";
       refill_cavity). Without aux no cavity is kept between calls.
    """
    ps, pt = _pressures(params, supply_pressure_pa, tank_pressure_pa)
    ad, bd = spool_matrices if spool_matrices is not None else spool_zoh_matrices(
        params.spool_omega_rad_s, params.spool_damping_ratio, dt)
    s = np.array(state, dtype=float, copy=True)
    u = np.asarray(u_cmd, dtype=float)
    if valve is None:
        xs = ad[0, 0] * s[:, 2] + ad[0, 1] * s[:, 3] + bd[0] * u
        xr = ad[1, 0] * s[:, 2] + ad[1, 1] * s[:, 3] + bd[1] * u
        hit = np.abs(xs) > 1.0
        xs = np.clip(xs, -1.0, 1.0)
        xr = np.where(hit, 0.0, xr)
    else:
        if valve.hysteresis_fraction > 0.0:
            if aux is None:
                raise ConfigError("linearly_implicit_step: a valve with hysteresis needs aux (n, 4)")
            aux[:, 0] = valve_model.apply_play(aux[:, 0], u, valve.hysteresis_fraction)
            u = aux[:, 0].copy()
        xs, xr = valve_model.slew_limited_spool_step(s[:, 2], s[:, 3], u, ad, bd,
                                                     valve.spool_slew_rate_per_s, dt)
    p1, p2 = s[:, 0], s[:, 1]
    kw = dict(valve=valve, oil=oil, tank_pressure_pa=pt)
    x = step_volume_position(x, v, dt, params)
    n = s.shape[0]
    cav = np.zeros((n, 4)) if aux is None else aux
    refill = params.cavitation == "refill"
    hold1 = refill & (cav[:, 1] > 0.0)  # a chamber holding a cavity stays at the floor
    hold2 = refill & (cav[:, 2] > 0.0)

    def increments(b1, b2):
        f1, f2 = pressure_rates(p1, p2, x, v, xs, params, ps, modulus=(b1, b2), **kw)
        j11, j12, j21, j22 = pressure_jacobian(p1, p2, x, xs, params, ps, modulus=(b1, b2), **kw)
        m11, m12, m21, m22 = 1.0 - dt * j11, -dt * j12, -dt * j21, 1.0 - dt * j22
        r1, r2 = dt * f1, dt * f2
        m11, m12, r1 = np.where(hold1, 1.0, m11), np.where(hold1, 0.0, m12), np.where(hold1, 0.0, r1)
        m22, m21, r2 = np.where(hold2, 1.0, m22), np.where(hold2, 0.0, m21), np.where(hold2, 0.0, r2)
        det = m11 * m22 - m12 * m21
        return (m22 * r1 - m12 * r2) / det, (m11 * r2 - m21 * r1) / det, f1, f2, j11, j22

    b1 = effective_bulk_modulus(p1, params.bulk_modulus_pa, oil)
    b2 = effective_bulk_modulus(p2, params.bulk_modulus_pa, oil)
    d1, d2, f1, f2, j11, j22 = increments(b1, b2)
    if oil is not None and not oil.is_constant_modulus and params.pressure_update == "midpoint":
        b1 = effective_bulk_modulus(p1 + 0.5 * d1, params.bulk_modulus_pa, oil)  # at the mid-pressure
        b2 = effective_bulk_modulus(p2 + 0.5 * d2, params.bulk_modulus_pa, oil)
        d1, d2, f1, f2, j11, j22 = increments(b1, b2)
    pmax = params.pressure_ceiling_pa(ps) if pressure_ceiling_pa is None else pressure_ceiling_pa
    pmin = params.min_pressure_pa if oil is None else oil.cavitation_pressure_pa
    n1, n2 = p1 + d1, p2 + d2
    v1, v2 = chamber_volumes(x, params)
    g1, g2 = b1 / v1, b2 / v2
    if np.any(hold1) or np.any(hold2):  # the net inflow of the step fills the cavity first
        ci = params.internal_leakage_m3_per_s_pa
        n1 = np.where(hold1, refill_cavity(cav[:, 1], dt * (f1 / g1 + ci * d2), g1, dt * j11, pmin, hold1), n1)
        n2 = np.where(hold2, refill_cavity(cav[:, 2], dt * (f2 / g2 + ci * d1), g2, dt * j22, pmin, hold2), n2)
    cav[:, 1] += np.where(n1 < pmin, (pmin - n1) / g1, 0.0)
    cav[:, 2] += np.where(n2 < pmin, (pmin - n2) / g2, 0.0)
    cav[:, 3] += np.where(n1 > pmax, (n1 - pmax) / g1, 0.0) + np.where(n2 > pmax, (n2 - pmax) / g2, 0.0)
    s[:, 0] = np.clip(n1, pmin, pmax)
    s[:, 1] = np.clip(n2, pmin, pmax)
    s[:, 2], s[:, 3] = xs, xr
    return s


def step_volume_position(x, v, dt, params: HydraulicParams):
    """Piston position [m] at which a step takes its chamber volumes: x - v dt/2, the midpoint
    of the step [x_n, x_{n+1} = x_n + dt v] (params.chamber_volume = "midpoint"), or x itself,
    its end ("end", before issue 16)."""
    x = np.asarray(x, dtype=float)
    if params.pressure_update == "end_volume":
        return x
    return x - (0.5 * dt) * np.asarray(v, dtype=float)


def refill_cavity(cavity, inflow, g, hj, pmin, where):
    """End-of-step pressure [Pa] of chambers that start at the floor pmin [Pa] holding a cavity
    (cavity [m^3], updated in place where `where`): the step's net inflow volume [m^3] fills the
    cavity first; once it has closed, the rest compresses the oil over the rest of the step,
    linearly implicitly (g = E/V [Pa/m^3], hj = dt dp'/dp [-])."""
    rest = cavity - inflow
    closed = where & (rest < 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        rest_of_step = np.where(closed, -rest / inflow, 0.0)
        p = np.where(closed, pmin - rest * g / (1.0 - rest_of_step * hj), pmin)
    cavity[where] = np.where(closed, 0.0, rest)[where]
    return p


def step_flows(spool, p1, p2, dp1, dp2, params: HydraulicParams, supply_pressure_pa=None, *,
               valve: ValveParams | None = None, tank_pressure_pa=None) -> dict:
    """The flows [m^3/s] of one linearly implicit step from (p1, p2) to (p1 + dp1, p2 + dp2) with the
    spool held: each flow f(p_n) + f'(p_n) dp, the flows the step's continuity uses (its pressure
    change is (V/E) dp = dt (net inflow) exactly). Keys: the turbulent edges "PA", "AT", "PB", "BT"
    (signed, from P to A etc.), the laminar edge leakages "lPA", "lAT", "lPB", "lBT", the internal
    leakage "i" (cap to rod) and the external leakages "e1", "e2" (to the drain)."""
    ps, pt = _pressures(params, supply_pressure_pa, tank_pressure_pa)
    kv, pcr = params.valve_coefficient, params.transition_pressure_pa
    a_p, a_m = _edge_gains(spool, valve)
    kl_p, kl_m = valve_leakage(spool, params, valve)
    p1, p2, dp1, dp2 = (np.asarray(a, dtype=float) for a in (p1, p2, dp1, dp2))

    qmax = valve.max_edge_flow_m3_per_s if valve is not None else np.inf

    def edge(gain, drop, ddrop):  # an edge at its flow limit (ValveParams) has no pressure slope
        q, slope = valve_model.saturate_edge_flow(kv * gain * signed_sqrt(drop, pcr), qmax)
        return q + slope * kv * gain * signed_sqrt_slope(drop, pcr) * ddrop

    ci, ce = params.internal_leakage_m3_per_s_pa, params.external_leakage_m3_per_s_pa
    return {
        "PA": edge(a_p, ps - p1, -dp1), "AT": edge(a_m, p1 - pt, dp1),
        "PB": edge(a_m, ps - p2, -dp2), "BT": edge(a_p, p2 - pt, dp2),
        "lPA": kl_p * (ps - p1 - dp1), "lAT": kl_m * (p1 + dp1 - pt),
        "lPB": kl_m * (ps - p2 - dp2), "lBT": kl_p * (p2 + dp2 - pt),
        "i": ci * (p1 + dp1 - p2 - dp2), "e1": ce * (p1 + dp1), "e2": ce * (p2 + dp2),
    }
