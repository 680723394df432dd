"""The hold point of a leg: the v = 0 steady state that starts every run (pressures and spool bias
holding a force at a position, leakage included). HydraulicLegs.set_hold uses it; re-exported by
stewart.physics.hydraulics.
"""

from __future__ import annotations

import numpy as np

from stewart.core.errors import ConfigError
from stewart.physics.hydraulic_equations import pressure_jacobian, pressure_rates, steady_pressures
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.valve import ValveParams

__all__ = ["hold_point", "hold_points"]


def hold_point(x: float, force: float, params: HydraulicParams, *, valve: ValveParams | None = None):
    """(p1, p2, u0) [Pa, Pa, -]: v = 0 steady state with A1 p1 - A2 p2 = force [N] at position x [m].

    Outer brentq on the spool bias u0 (the force is monotonic in u0), inner Newton for the
    pressures. Without any leakage (Kl = Ci = Ce = 0) the null pressures are undetermined: u0 = 0
    and p1 + p2 = ps + pT is chosen (MTS actuator.c uses the same level for zero force).
    """
    p = params
    a1, a2 = p.cap_area_m2, p.rod_area_m2
    ps, pt = p.supply_pressure_pa, p.tank_pressure_pa
    if p.valve_null_leakage_m3_per_s_pa == 0 and p.internal_leakage_m3_per_s_pa == 0 \
            and p.external_leakage_m3_per_s_pa == 0 and (valve is None or valve.lap_fraction >= 0):
        p1 = (force + a2 * (ps + pt)) / (a1 + a2)
        p2 = ps + pt - p1
        if not (pt <= p1 <= ps and pt <= p2 <= ps):
            raise ConfigError(f"force = {force!r} N cannot be held; valid: [{a1*pt - a2*ps}, {a1*ps - a2*pt}]")
        return p1, p2, 0.0
    cache = {}

    def resid(u):
        p1, p2 = steady_pressures(x, 0.0, u, p, p_init=cache.get("p"), valve=valve)
        cache["p"] = (p1, p2)
        return a1 * p1 - a2 * p2 - force

    lo, hi = resid(-1.0), resid(1.0)
    if not (lo <= 0.0 <= hi):
        raise ConfigError(
            f"force = {force!r} N cannot be held at x = {x} m; valid: [{lo + force:.6g}, {hi + force:.6g}] N")
    cache.pop("p", None)
    # imported here: only when hold_points' Newton fails (~0.4 s of import off the run path)
    from scipy.optimize import brentq

    u0 = brentq(resid, -1.0, 1.0, xtol=1e-16, rtol=4 * np.finfo(float).eps, maxiter=200)
    p1, p2 = steady_pressures(x, 0.0, u0, p, valve=valve)
    return p1, p2, float(u0)


def hold_points(x, force, params: HydraulicParams, *, max_iter: int = 50,
                valve: ValveParams | None = None):
    """Vectorised `hold_point` for several legs: (p1, p2, u0) arrays, or None if Newton fails.

    Newton on the 3 x n system dp1/dt = 0, dp2/dt = 0 (v = 0), A1 p1 - A2 p2 = force, with the
    analytic pressure Jacobian and a central difference in u; ~1 ms for six legs instead of
    ~100 ms of per-leg root finding. Converged when the steps fall below 1e-6 Pa and 1e-14.
    """
    x = np.asarray(x, dtype=float)
    f = np.asarray(force, dtype=float)
    p = params
    a1, a2 = p.cap_area_m2, p.rod_area_m2
    level = p.supply_pressure_pa + p.tank_pressure_pa
    p1 = (f + a2 * level) / (a1 + a2)
    p2 = level - p1
    u = np.zeros_like(x)
    du = 1e-7
    for _ in range(max_iter):
        r1, r2 = pressure_rates(p1, p2, x, 0.0, u, p, valve=valve)
        r3 = a1 * p1 - a2 * p2 - f
        j11, j12, j21, j22 = pressure_jacobian(p1, p2, x, u, p, valve=valve)
        up1, up2 = pressure_rates(p1, p2, x, 0.0, u + du, p, valve=valve)
        um1, um2 = pressure_rates(p1, p2, x, 0.0, u - du, p, valve=valve)
        j13 = (up1 - um1) / (2 * du)
        j23 = (up2 - um2) / (2 * du)
        jac = np.empty((x.size, 3, 3))
        jac[:, 0] = np.stack([j11, j12, j13], axis=-1)
        jac[:, 1] = np.stack([j21, j22, j23], axis=-1)
        jac[:, 2] = np.stack([np.full_like(x, a1), np.full_like(x, -a2), np.zeros_like(x)], axis=-1)
        rhs = -np.stack([r1, r2, r3], axis=-1)[..., None]
        try:
            step = np.linalg.solve(jac, rhs)[..., 0]
        except np.linalg.LinAlgError:
            return None
        p1, p2, u = p1 + step[:, 0], p2 + step[:, 1], u + step[:, 2]
        if not np.all(np.isfinite(step)):
            return None
        if np.all(np.abs(step[:, :2]) < 1e-6) and np.all(np.abs(step[:, 2]) < 1e-14):
            ok = (np.abs(u) <= 1.0) & (p1 >= p.min_pressure_pa) & (p2 >= p.min_pressure_pa)
            return (p1, p2, u) if np.all(ok) else None
    return None
