"""Single leg with a mass: steady motion, hold, invariants, convergence vs Radau (2.7.2, 2.7.3, 2.7.9, 2.7.10)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stewart.core.errors import ConfigError
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.hydraulics import chamber_volumes
from stewart.physics.single_leg import SingleLeg, convergence_study

P = HydraulicParams()
M, FL = 376.0, 3010.0  # hydraulics.md 3.2: per-leg effective mass [kg] and static leg load [N]
# leakage 0, friction 0, p_cr -> 1e3 Pa: the assumptions of the closed form of hydraulics.md 1.7
P_IDEAL = P.replace(valve_null_leakage_m3_per_s_pa=0.0, internal_leakage_m3_per_s_pa=0.0,
                    viscous_friction_n_s_per_m=0.0, coulomb_friction_n=0.0, static_friction_n=0.0,
                    transition_pressure_pa=1e3)


def _closed_form(p, u, load):
    """hydraulics.md 1.7: steady (v, p1, p2) of a symmetric valve on an asymmetric cylinder."""
    ps, pt, al, kv, a1 = (p.supply_pressure_pa, p.tank_pressure_pa, p.area_ratio,
                          p.valve_coefficient, p.cap_area_m2)
    pl = load / a1
    if u > 0:
        d = (ps - al * pt - pl) / (1 + al**3)
        return kv * u / a1 * math.sqrt(d), ps - d, pt + al**2 * d
    d = (al * ps - pt + pl) / (1 + al**3)
    return -kv * abs(u) / a1 * math.sqrt(d), pt + d, ps - al**2 * d


@pytest.mark.parametrize("u", [0.5, -0.5, 1.0, -1.0])
@pytest.mark.parametrize("load", [0.0, 8000.0])
def test_steady_speed_and_pressures_match_closed_form(u, load):
    leg = SingleLeg(P_IDEAL, M, load)
    a1, a2, ps = P.cap_area_m2, P.rod_area_m2, P.supply_pressure_pa
    p1 = (load + a2 * ps) / (a1 + a2)  # force-balanced start, spool already at u
    y0 = np.array([0.02 if u > 0 else 0.48, 0.0, p1, ps - p1, u, 0.0])
    run = leg.simulate(y0, lambda t: u, 0.25, 5e-4)
    v, q1, q2 = _closed_form(P_IDEAL, u, load)
    # 2.7.2: < 0.5 %; measured ~1e-7 (the transient has decayed, p_cr effect (1e3/5e6)^2 ~ 4e-8)
    assert run.v[-1] == pytest.approx(v, rel=5e-3)
    assert run.p1[-1] == pytest.approx(q1, rel=5e-3)
    assert run.p2[-1] == pytest.approx(q2, rel=5e-3)
    assert 0.0 < run.x[-1] < P.stroke_m  # still moving freely, not at a stop
    if load == 0.0 and abs(u) == 1.0:  # hydraulics.md 1.7 table: +0.72 / -0.60 m/s
        assert run.v[-1] == pytest.approx(0.72 if u > 0 else -0.60, abs=5e-3)


@pytest.mark.parametrize("load", [FL, -5000.0])
def test_hold_point_stays_at_rest(load):
    leg = SingleLeg(P, M, load)
    y0, u0 = leg.hold_state(0.25)
    assert P.cap_area_m2 * y0[2] - P.rod_area_m2 * y0[3] == pytest.approx(load, abs=1e-6)
    run = leg.simulate(y0, lambda t: u0, 1.0, 5e-4)
    assert np.max(np.abs(run.v)) < 1e-9  # [m/s]: equilibrium of the production scheme
    assert np.max(np.abs(run.x - 0.25)) < 1e-9
    # the stiff reference agrees (Coulomb friction excluded so it cannot mask a drift)
    leg_nc = SingleLeg(P.replace(coulomb_friction_n=0.0, static_friction_n=0.0), M, load)
    y0, u0 = leg_nc.hold_state(0.25)
    ref = leg_nc.reference(y0, lambda t: u0, 1.0)
    assert np.max(np.abs(ref.v)) < 1e-8 and np.max(np.abs(ref.x - 0.25)) < 1e-8


def _conservative():
    return P.replace(valve_null_leakage_m3_per_s_pa=0.0, internal_leakage_m3_per_s_pa=0.0,
                     external_leakage_m3_per_s_pa=0.0, viscous_friction_n_s_per_m=0.0,
                     coulomb_friction_n=0.0, static_friction_n=0.0)


def test_invariants_and_energy_with_closed_valve():
    p = _conservative()
    leg = SingleLeg(p, M, FL)
    beta = p.bulk_modulus_pa
    y0 = np.array([0.25, 0.05, 9.5e6, 11.5e6, 0.0, 0.0])  # moving, valve closed: oil-spring oscillation
    v10, v20 = chamber_volumes(0.25, p)
    c1, c2 = v10 * math.exp(y0[2] / beta), v20 * math.exp(y0[3] / beta)

    def invariants(y):
        v1, v2 = chamber_volumes(y[:, 0], p)
        return np.log(v1) + y[:, 2] / beta, np.log(v2) + y[:, 3] / beta

    def energy(y):
        v1, v2 = chamber_volumes(y[:, 0], p)
        return (0.5 * M * y[:, 1] ** 2 + FL * y[:, 0] + beta * v1 * (np.log(v1 / c1) - 1)
                + beta * v2 * (np.log(v2 / c2) - 1))

    t_end = 5 * 2 * math.pi / 177.3  # five oil-spring periods
    # the model conserves them exactly: the stiff reference keeps them to rounding level
    ref = leg.reference(y0, lambda t: 0.0, t_end)
    assert np.max(np.abs(invariants(ref.y)[0] - invariants(ref.y)[0][0])) < 1e-12
    assert np.max(np.abs(energy(ref.y) - energy(ref.y)[0])) < 1e-6  # [J]; kinetic energy 0.47 J
    drift_i, drift_e = [], []
    for dt in (1e-3, 5e-4, 2.5e-4):
        y = leg.simulate(y0, lambda t: 0.0, t_end, dt).y
        i1, i2 = invariants(y)
        drift_i.append(max(abs(i1[-1] - i1[0]), abs(i2[-1] - i2[0])))
        drift_e.append(np.max(np.abs(energy(y) - energy(y)[0])))
    # The pressure step takes the chamber volume at the step's midpoint: d(p/beta) = -dV/V_mid is
    # ln(V_n+1/V_n) to third order, (dV/V)^3/12 per step (dV/V <= 1.9e-4 here: <= 6e-13 per step,
    # 100 steps at 1 ms), so the invariants hold to rounding: measured 3.2e-14 / 1.4e-14 / 1.8e-15.
    # The end-of-step volume before issue 16 drifted at first order: 1.48e-6 / 7.34e-7 / 3.67e-7.
    assert max(drift_i) < 1e-11, drift_i
    # the energy error is the staggered (symplectic Euler) coupling's, first order and bounded:
    # halving dt halves it (measured ratios 2.10 / 2.04)
    r = np.array(drift_e[:-1]) / np.array(drift_e[1:])
    assert np.all((r > 1.8) & (r < 2.3)), r
    leg_old = SingleLeg(HydraulicParams.before_issue_16(**{
        k: getattr(p, k) for k in ("valve_null_leakage_m3_per_s_pa", "internal_leakage_m3_per_s_pa",
                                   "external_leakage_m3_per_s_pa", "viscous_friction_n_s_per_m",
                                   "coulomb_friction_n", "static_friction_n")}), M, FL)
    i1, i2 = invariants(leg_old.simulate(y0, lambda t: 0.0, t_end, 5e-4).y)
    assert max(abs(i1[-1] - i1[0]), abs(i2[-1] - i2[0])) > 5e-7  # the old drift, 7.3e-7
    assert drift_e[1] < 0.1 * 0.5 * M * 0.05**2  # < 10 % of the kinetic energy at 0.5 ms


def test_convergence_against_radau_is_first_order():
    rows = convergence_study(dts=(1e-3, 5e-4, 2.5e-4), t_end=0.3)
    for r in rows[1:]:
        # staggered mechanics/hydraulics + linearly implicit Euler: first order (measured p1: 0.86, 0.93;
        # x: 0.77, 0.89 over 0.3 s; both approach 1 for smaller dt, see docs/hydraulics.md)
        assert 0.8 < r["order_p1"] < 1.2
        assert 0.6 < r["order_x"] < 1.3  # x error is smallest (1 um) and least clean
    # absolute accuracy at the production dt 0.5 ms (measured 0.66 um, 4.7 kPa)
    assert rows[1]["x"] < 5e-6 and rows[1]["p1"] < 2e4


@pytest.mark.slow
def test_convergence_long_run_and_finer_steps():
    rows = convergence_study(dts=(1e-3, 5e-4, 2.5e-4, 1.25e-4), t_end=2.0)
    for r in rows[2:]:
        assert 0.85 < r["order_p1"] < 1.15


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), dt=st.sampled_from([2.5e-4, 5e-4, 1e-3]))
def test_bounds_single_leg_random_commands(seed, dt):
    rng = np.random.default_rng(seed)
    levels = rng.uniform(-1.5, 1.5, 20)  # piecewise-constant commands, saturating ones included
    leg = SingleLeg(P, float(rng.uniform(20, 2000)), float(rng.uniform(-2e4, 2e4)))
    y0 = np.array([rng.uniform(0, P.stroke_m), 0.0, 1.05e7, 1.05e7, 0.0, 0.0])
    run = leg.simulate(y0, lambda t: levels[min(int(t / 0.025), 19)], 0.5, dt)
    assert np.all(np.isfinite(run.y))
    assert np.all((run.x >= 0) & (run.x <= P.stroke_m))
    v1, v2 = chamber_volumes(run.x, P)
    assert np.all(v1 >= P.dead_volume_cap_m3) and np.all(v2 >= P.dead_volume_rod_m3)
    assert np.all((run.p1 >= P.min_pressure_pa) & (run.p1 <= P.pressure_ceiling_pa()))
    assert np.all((run.p2 >= P.min_pressure_pa) & (run.p2 <= P.pressure_ceiling_pa()))


def test_single_leg_validates():
    with pytest.raises(ConfigError, match="mass_kg"):
        SingleLeg(P, 0.0)
    with pytest.raises(ConfigError, match="params"):
        SingleLeg({"stroke_m": 0.5}, 10.0)
