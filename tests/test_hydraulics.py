"""Valve algebra, pressure rates, the production step and parameter validation (hydraulics.md 2.7)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stewart.core.errors import ConfigError
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.hydraulics import (
    HydraulicLegs,
    applied_leg_force,
    chamber_force,
    chamber_volumes,
    friction_force,
    hold_point,
    linearly_implicit_step,
    pressure_jacobian,
    pressure_rates,
    signed_sqrt,
    signed_sqrt_slope,
    spool_zoh_matrices,
    steady_pressures,
    stribeck_excess,
    valve_edge_flows,
    valve_flows,
)

P = HydraulicParams()


# ---------------------------------------------------------------- parameters
def test_defaults_and_derived_values():
    # closed forms of hydraulics.md 3.2: A1 = 1.963e-3, A2 = 1.348e-3, alpha = 0.686, Kv = 3.56e-7
    assert P.cap_area_m2 == pytest.approx(math.pi * 0.05**2 / 4, rel=1e-15)
    assert P.rod_area_m2 == pytest.approx(math.pi * (0.05**2 - 0.028**2) / 4, rel=1e-15)
    assert P.area_ratio == pytest.approx(0.6864, rel=1e-12)
    assert P.valve_coefficient == pytest.approx((40 / 60000) / math.sqrt(3.5e6), rel=1e-15)
    assert P.pressure_ceiling_pa() == pytest.approx(1.1 * 21e6)
    assert P.replace(max_pressure_pa=25e6).pressure_ceiling_pa() == 25e6


@pytest.mark.parametrize("field,value,fragment", [
    ("bulk_modulus_pa", -1.0, "bulk_modulus_pa"),
    ("dead_volume_cap_m3", 0.0, "dead_volume_cap_m3"),
    ("rod_diameter_m", 0.06, "rod_diameter_m"),
    ("tank_pressure_pa", 22e6, "tank_pressure_pa"),
    ("max_pressure_pa", 10e6, "max_pressure_pa"),
    ("min_pressure_pa", -2e5, "min_pressure_pa"),
    ("static_friction_n", 100.0, "static_friction_n"),
    ("internal_leakage_m3_per_s_pa", -1e-13, "internal_leakage_m3_per_s_pa"),
    ("supply_pressure_pa", float("nan"), "supply_pressure_pa"),
    ("stroke_m", "0.5", "stroke_m"),
    ("pressure_update", "end", "pressure_update .* not one of 'midpoint', 'end_volume'"),
    ("cavitation", 1.0, "cavitation"),
    ("viscous_friction", "implicit", "viscous_friction .* 'explicit', 'joint_damping'"),
])
def test_validation_names_parameter_and_range(field, value, fragment):
    with pytest.raises(ConfigError, match=fragment):
        P.replace(**{field: value})


def test_integration_choices_before_issue_16():
    old = HydraulicParams.before_issue_16(supply_pressure_pa=2e7)
    assert (old.pressure_update, old.cavitation, old.viscous_friction) == ("end_volume", "lost", "joint_damping")
    assert old.supply_pressure_pa == 2e7
    assert (P.pressure_update, P.cavitation, P.viscous_friction) == ("midpoint", "refill", "explicit")
    assert HydraulicParams.from_dict(old.to_dict()) == old


def test_unknown_names_list_valid_ones():
    with pytest.raises(ConfigError, match="bulk_modulus_pa"):
        P.replace(bulk_modulus=1e9)
    with pytest.raises(ConfigError, match="'supply_pa'.*valid: supply_pressure_pa"):
        HydraulicParams.from_dict({"supply_pa": 1e7})
    with pytest.raises(ConfigError):
        HydraulicParams.from_dict([("supply_pressure_pa", 1e7)])
    q = HydraulicParams.from_dict({"supply_pressure_pa": 1.4e7, "stroke_m": 0.3})
    assert (q.supply_pressure_pa, q.stroke_m, q.bulk_modulus_pa) == (1.4e7, 0.3, 1e9)
    assert HydraulicParams.from_dict(P.to_dict()) == P


# ---------------------------------------------------------------- valve algebra
def test_rated_flow():
    # u = 1 and dp_N/2 across one edge gives Q_N; p_cr -> 1e-3 Pa makes the regularisation error
    # (p_cr/dp)^2/4 ~ 1e-20, so 1e-9 tests the Kv derivation only
    q = P.replace(transition_pressure_pa=1e-3)
    dpe = q.rated_pressure_drop_pa / 2
    q_pa, _, _, q_bt = valve_edge_flows(1.0, q.supply_pressure_pa - dpe, q.tank_pressure_pa + dpe, q)
    assert q_pa == pytest.approx(q.rated_flow_m3_per_s, rel=1e-9)
    assert q_bt == pytest.approx(q.rated_flow_m3_per_s, rel=1e-9)


def test_null_gives_leakage_only():
    p1, p2 = 7e6, 12e6
    q1, q2 = valve_flows(0.0, p1, p2, P)
    kl, ps, pt = P.valve_null_leakage_m3_per_s_pa, P.supply_pressure_pa, P.tank_pressure_pa
    assert q1 == pytest.approx(kl * (ps - 2 * p1 + pt), rel=1e-14)
    assert q2 == pytest.approx(kl * (ps - 2 * p2 + pt), rel=1e-14)


def test_odd_symmetry_and_mirrored_edges():
    rng = np.random.default_rng(1)
    u = rng.uniform(-1, 1, 50)
    p1, p2 = rng.uniform(0, 23e6, 50), rng.uniform(0, 23e6, 50)
    q1, q2 = valve_flows(u, p1, p2, P)
    m1, m2 = valve_flows(-u, p2, p1, P)  # mirror: reverse spool, swap the chambers
    np.testing.assert_allclose(m1, q2, rtol=1e-13, atol=1e-20)
    np.testing.assert_allclose(m2, q1, rtol=1e-13, atol=1e-20)
    d = rng.uniform(-3e7, 3e7, 50)
    np.testing.assert_array_equal(signed_sqrt(-d, 2e5), -signed_sqrt(d, 2e5))


def test_reverse_flow_when_chamber_above_supply():
    # overrunning load: p1 > ps with u > 0 pushes oil back into the supply line
    ps = P.supply_pressure_pa
    q_pa, q_at, _, _ = valve_edge_flows(0.5, ps + 2e6, 5e6, P)
    expected = -P.valve_coefficient * 0.5 * 2e6 / (4e12 + P.transition_pressure_pa**2) ** 0.25
    assert q_pa < 0 and q_pa == pytest.approx(expected, rel=1e-14)
    assert q_at == 0.0


def test_finite_slope_at_zero_and_continuity():
    pcr = P.transition_pressure_pa
    assert float(signed_sqrt_slope(0.0, pcr)) == pytest.approx(1 / math.sqrt(pcr), rel=1e-15)
    h = 1e-3
    fd = (signed_sqrt(h, pcr) - signed_sqrt(-h, pcr)) / (2 * h)  # slope bounded by 1/sqrt(p_cr)
    assert fd == pytest.approx(1 / math.sqrt(pcr), rel=1e-9)
    d = np.linspace(-5e6, 5e6, 2001)
    assert np.all(signed_sqrt_slope(d, pcr) <= 1 / math.sqrt(pcr) * (1 + 1e-12))
    # far from p_cr the regularised root equals sqrt within (p_cr/dp)^2/4
    assert float(signed_sqrt(1e7, pcr)) == pytest.approx(math.sqrt(1e7), rel=(pcr / 1e7) ** 2 / 4 * 1.01)


def test_analytic_jacobian_matches_finite_differences():
    rng = np.random.default_rng(2)
    q = P.replace(external_leakage_m3_per_s_pa=3e-13)
    for _ in range(30):
        p1, p2 = rng.uniform(0, 23e6, 2)
        x, v, u = rng.uniform(0, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-1, 1)
        jac = np.array(pressure_jacobian(p1, p2, x, u, q), dtype=float).reshape(2, 2)
        h = 1.0  # Pa; central differences, truncation ~ h^2 f''' << 1e-6 relative
        fd = np.zeros((2, 2))
        for j, (d1, d2) in enumerate([(h, 0), (0, h)]):
            fp = np.array(pressure_rates(p1 + d1, p2 + d2, x, v, u, q))
            fm = np.array(pressure_rates(p1 - d1, p2 - d2, x, v, u, q))
            fd[:, j] = (fp - fm) / (2 * h)
        np.testing.assert_allclose(jac, fd, rtol=1e-6, atol=1e-6 * np.max(np.abs(jac)))


def test_volumes_never_below_dead_volume():
    v1, v2 = chamber_volumes(np.array([-0.1, 0.0, 0.25, 0.5, 0.7]), P)
    assert np.all(v1 >= P.dead_volume_cap_m3) and np.all(v2 >= P.dead_volume_rod_m3)
    assert v1[0] == P.dead_volume_cap_m3 and v2[-1] == P.dead_volume_rod_m3


def test_friction_parts():
    v = np.array([-0.1, -0.003, 0.0, 0.002, 0.05])
    full = friction_force(v, P)
    # full = Fc tanh + viscous + excess; at |v| >> v_s it is Fc sign(v) + b v
    np.testing.assert_allclose(
        full, P.coulomb_friction_n * np.tanh(v / P.friction_regularization_velocity_m_per_s)
        + P.viscous_friction_n_s_per_m * v + stribeck_excess(v, P), rtol=1e-14, atol=1e-12)
    assert full[-1] == pytest.approx(150 + 2000 * 0.05, rel=1e-12)
    assert np.all(np.sign(full) == np.sign(v))
    legs = HydraulicLegs(P, 5)
    np.testing.assert_array_equal(legs.friction_force(v), full)
    np.testing.assert_array_equal(legs.stribeck_excess(v), stribeck_excess(v, P))


# ---------------------------------------------------------------- spool
def test_spool_zoh_is_exact_step_response():
    w, z, dt = P.spool_omega_rad_s, P.spool_damping_ratio, 5e-4
    ad, bd = spool_zoh_matrices(w, z, dt)
    s = np.zeros(2)
    wd = w * math.sqrt(1 - z * z)
    for n in range(1, 41):
        s = ad @ s + bd * 1.0
        t = n * dt  # closed-form unit step response of an underdamped 2nd-order system
        y = 1 - math.exp(-z * w * t) * (math.cos(wd * t) + z / math.sqrt(1 - z * z) * math.sin(wd * t))
        assert s[0] == pytest.approx(y, abs=1e-13)


def test_spool_clipped_and_rate_zeroed():
    legs = HydraulicLegs(P, 1, dt=5e-4)
    f = np.zeros(1)
    for _ in range(100):  # zeta = 0.7 overshoots 4.6 %, so the stop is hit
        legs.advance_into(np.array([0.25]), np.zeros(1), np.array([1.0]), f)
        assert abs(legs.state[0, 2]) <= 1.0
    assert legs.state[0, 2] == 1.0 or abs(legs.state[0, 2] - 1.0) < 1e-3


# ---------------------------------------------------------------- production kernel
def _random_case(rng, n):
    state = np.column_stack([rng.uniform(-1e6, 25e6, n), rng.uniform(-1e6, 25e6, n),
                             rng.uniform(-1, 1, n), rng.uniform(-300, 300, n)])
    return state, rng.uniform(-0.05, 0.55, n), rng.uniform(-0.8, 0.8, n), rng.uniform(-1.2, 1.2, n)


@pytest.mark.parametrize("q", [P.replace(external_leakage_m3_per_s_pa=1e-13),
                               HydraulicParams.before_issue_16(external_leakage_m3_per_s_pa=1e-13)],
                         ids=["default", "before issue 16"])
def test_kernel_matches_numpy_reference(q):
    rng = np.random.default_rng(3)
    for dt in (1e-3, 5e-4, 1e-4):
        legs = HydraulicLegs(q, 64, dt=dt)
        state, x, v, u = _random_case(rng, 64)
        legs.state[:] = state
        out = np.zeros(64)
        legs.advance_into(x, v, u, out)
        ref = linearly_implicit_step(state, x, v, u, dt, q)
        np.testing.assert_allclose(legs.state, ref, rtol=1e-12, atol=0)
        f_ref = applied_leg_force(ref[:, 0], ref[:, 1], v, q)
        np.testing.assert_allclose(out, f_ref, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(legs.applied_force(v), f_ref, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(legs.chamber_force(), chamber_force(ref[:, 0], ref[:, 1], q),
                                   rtol=1e-12, atol=1e-9)


def test_step_is_linearly_implicit_euler():
    # unclipped case: p_{n+1} = p_n + (I - dt J)^-1 dt f, built here from the public rate/Jacobian
    dt, x, v, u_cmd = 1e-3, 0.3, 0.05, 0.2
    s0 = np.array([[8e6, 9e6, 0.1, 5.0]])
    s1 = linearly_implicit_step(s0, np.array([x]), np.array([v]), np.array([u_cmd]), dt, P)
    ad, bd = spool_zoh_matrices(P.spool_omega_rad_s, P.spool_damping_ratio, dt)
    sp = ad @ s0[0, 2:] + bd * u_cmd
    xm = x - 0.5 * dt * v  # the chamber volumes at the step's midpoint (x is x_{n+1})
    f = np.array(pressure_rates(8e6, 9e6, xm, v, sp[0], P), dtype=float)
    jac = np.array(pressure_jacobian(8e6, 9e6, xm, sp[0], P), dtype=float).reshape(2, 2)
    dp = np.linalg.solve(np.eye(2) - dt * jac, dt * f)
    np.testing.assert_allclose(s1[0, :2], s0[0, :2] + dp, rtol=1e-14)
    np.testing.assert_allclose(s1[0, 2:], sp, rtol=1e-14)


def test_advance_validates_and_changes_dt():
    legs = HydraulicLegs(P, 2)
    with pytest.raises(ConfigError, match="dt"):
        legs.prepare(-1.0)
    with pytest.raises(ConfigError, match="u_cmd"):
        legs.advance([0.1, 0.1], [0, 0], [np.nan, 0], 1e-3)
    with pytest.raises(ConfigError, match="n_legs"):
        HydraulicLegs(P, 0)
    f = legs.advance(0.25, 0.0, 0.0, 1e-3)
    assert f.shape == (2,) and legs.dt == 1e-3


def test_supply_pressure_change_moves_relief_and_null():
    legs = HydraulicLegs(P, 1, dt=5e-4)
    legs.set_supply_pressure(14e6)
    assert legs.pressure_ceiling_pa == pytest.approx(1.1 * 14e6)
    with pytest.raises(ConfigError, match="supply_pressure_pa"):
        legs.set_supply_pressure(-1.0)
    # closed valve, fixed piston: both pressures relax to the new null (ps + pT)/2 (Ci, Kl only)
    f, x, z = np.zeros(1), np.array([0.25]), np.zeros(1)
    for _ in range(40000):  # 20 s: the leakage pole beta (2 Kl + Ci) / V is ~1.1 1/s here
        legs.advance_into(x, z, z, f)
    np.testing.assert_allclose(legs.state[0, :2], [7e6, 7e6], rtol=1e-6)


# ---------------------------------------------------------------- hold point
@pytest.mark.parametrize("force", [0.0, 3100.0, -8000.0, 20000.0])
def test_hold_point_is_reached_dynamically(force):
    legs = HydraulicLegs(P, 3, dt=1e-2)  # large dt: fixed points do not depend on dt, L-stable
    x = np.array([0.02, 0.25, 0.48])
    u0 = legs.set_hold(x, force)
    held = legs.state.copy()
    np.testing.assert_allclose(legs.chamber_force(), force, atol=1e-6)  # by construction
    # independent: from wrong pressures, the leg held at v = 0 with spool command u0 relaxes to
    # the same pressures (dynamics of the production step, not the root solver)
    legs.state[:, :2] = [[3e6, 15e6]] * 3
    f = np.zeros(3)
    for _ in range(6000):  # 60 s; slowest (pressure-level) pole ~ 1 1/s near x = 0.48
        legs.advance_into(x, np.zeros(3), u0, f)
    np.testing.assert_allclose(legs.state[:, :2], held[:, :2], rtol=1e-6, atol=1.0)
    np.testing.assert_allclose(f, force, atol=0.1)  # [N]: ~ A1 x the 1e-6 pressure tolerance
    # the residual v = 0 pressure rates are zero at the hold point
    d1, d2 = pressure_rates(held[:, 0], held[:, 1], x, 0.0, u0, P)
    assert np.max(np.abs(d1)) < 1e-3 and np.max(np.abs(d2)) < 1e-3  # [Pa/s]


def test_hold_point_out_of_range_and_no_leakage():
    with pytest.raises(ConfigError, match="force"):
        hold_point(0.25, 1e6, P)
    q = P.replace(valve_null_leakage_m3_per_s_pa=0, internal_leakage_m3_per_s_pa=0)
    p1, p2, u0 = hold_point(0.25, 3000.0, q)
    assert u0 == 0.0 and q.cap_area_m2 * p1 - q.rod_area_m2 * p2 == pytest.approx(3000.0)


# ---------------------------------------------------------------- stiff robustness (2.7.11)
@pytest.mark.parametrize("dt", [5e-4, 1e-3])
@pytest.mark.parametrize("u,x", [(1.0, 0.5), (-1.0, 0.0)])
def test_saturated_stall_at_end_stop(dt, u, x):
    q = P.replace(transition_pressure_pa=1e4)
    legs = HydraulicLegs(q, 1, dt=dt)
    legs.set_hold(np.array([x]), 0.0)
    f = np.zeros(1)
    for _ in range(int(0.3 / dt)):
        legs.advance_into(np.array([x]), np.zeros(1), np.array([u]), f)
    ps, pt = q.supply_pressure_pa, q.tank_pressure_pa
    hi, lo = (0, 1) if u > 0 else (1, 0)
    # leakage Kl (ps - pT) + Ci (ps - pT) must pass the open edge in its laminar zone (d << p_cr):
    # Kv d / sqrt(p_cr) = that flow gives the offset of each chamber from ps or pT; the neglected
    # (d/p_cr)^2/4 and Kl d terms are ~1 %
    leak = (q.valve_null_leakage_m3_per_s_pa + q.internal_leakage_m3_per_s_pa) * (ps - pt)
    d = leak * math.sqrt(q.transition_pressure_pa) / q.valve_coefficient
    assert ps - legs.state[0, hi] == pytest.approx(d, rel=0.03)
    assert legs.state[0, lo] - pt == pytest.approx(d, rel=0.03)
    p_ss = steady_pressures(x, 0.0, u, q, p_init=legs.state[0, :2])  # Newton on dp/dt = 0
    np.testing.assert_allclose(legs.state[0, :2], p_ss, atol=1.0)  # [Pa]


# ---------------------------------------------------------------- bounds (2.7.12)
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), dt=st.sampled_from([1e-4, 5e-4, 1e-3, 2e-3]),
       amp=st.floats(0.0, 3.0))
def test_bounds_under_random_commands(seed, dt, amp):
    rng = np.random.default_rng(seed)
    q = P.replace(transition_pressure_pa=float(rng.choice([1e3, 1e4, 2e5])))
    legs = HydraulicLegs(q, 6, dt=dt)
    x = rng.uniform(0, 0.5, 6)
    legs.state[:, :2] = rng.uniform(q.min_pressure_pa, legs.pressure_ceiling_pa, (6, 2))
    f = np.zeros(6)
    for _ in range(200):
        x = x + rng.normal(0, 0.02, 6)  # positions may even leave [0, S]
        v = rng.normal(0, 1.0, 6)
        legs.advance_into(x, v, amp * rng.uniform(-1, 1, 6), f)
        s = legs.state
        assert np.all(np.isfinite(s)) and np.all(np.isfinite(f))
        assert np.all(s[:, :2] >= q.min_pressure_pa) and np.all(s[:, :2] <= legs.pressure_ceiling_pa)
        assert np.all(np.abs(s[:, 2]) <= 1.0)
