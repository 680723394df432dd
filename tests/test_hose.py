"""Hoses between valve and cylinder (stewart.physics.hose, hose_kernel, hose_legs): the compiled
step against its numpy twin, the transmission-line mode and the oil column against their closed
forms, the hold, the scenario table and the loops (fast = reference)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import scenario_path

from stewart.core.errors import ConfigError, ScenarioError
from stewart.physics.hose import HoseParams, leg_linear_model, line_mode
from stewart.physics.hose_legs import HoseLegs, blocked_line_response, leg_free_decay
from stewart.physics.hose_step import hose_step
from stewart.physics.hydraulic_equations import spool_zoh_matrices
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.oil import OilParams
from stewart.physics.valve import ValveParams
from stewart.scenario.plan import prepare
from stewart.scenario.schema import load_scenario, parse_scenario
from stewart.sim.loop import simulate
from stewart.sim.modal import fit_free_decay

P = HydraulicParams()


OPTIONS = {
    "defaults": (P, None),
    "before issue 16 (lost, end volume)": (P.replace(cavitation="lost", pressure_update="end_volume"), None),
    "oil E(p), mid-pressure modulus": (P, OilParams(air_fraction=0.005, pressure_slope=6.0)),
    "no cross-piston leakage": (P.replace(internal_leakage_m3_per_s_pa=0.0), None),
}


@pytest.mark.parametrize("option", list(OPTIONS))
def test_compiled_step_equals_numpy_twin(option):
    """Random spool commands and piston speeds fast enough that nodes reach the floor: the
    compiled step equals stewart.physics.hose_step.hose_step, with the floor's cavities (the
    chambers' in aux, the valve ports' in the hose state) formed and, with the refill, closed."""
    params, oil = OPTIONS[option]
    rng = np.random.default_rng(1)
    seen = {"chamber": False, "port": False, "closed": False}
    for valve in (None, ValveParams(lap_fraction=0.01, leakage_decay_fraction=0.02,
                                    flow_curve_opening=(0.0, 0.3, 1.0), flow_curve_extend=(0.0, 0.2, 1.0),
                                    flow_curve_retract=(0.0, 0.4, 1.0), max_edge_flow_m3_per_s=6e-4)):
        legs = HoseLegs(params, 6, 5e-4, hose=HoseParams(length_m=2.0), valve=valve, oil=oil)
        x = rng.uniform(0.01, 0.49, 6)
        u0 = legs.set_hold(x, 3000.0)
        aux = legs.aux.copy()
        ad, bd = spool_zoh_matrices(P.spool_omega_rad_s, P.spool_damping_ratio, 5e-4)
        for _ in range(100):
            v = rng.normal(0.0, 1.0, 6)  # fast enough that chambers and ports hit the floor
            u = u0 + rng.normal(0.0, 0.3, 6)
            s0, h0 = legs.state.copy(), legs.hose_state.copy()
            xs = ad[0, 0] * s0[:, 2] + ad[0, 1] * s0[:, 3] + bd[0] * u
            if valve is not None:  # the default valve's slew limit, as the kernel
                xs = np.clip(xs, s0[:, 2] - valve.spool_slew_rate_per_s * 5e-4,
                             s0[:, 2] + valve.spool_slew_rate_per_s * 5e-4)
            xs = np.clip(xs, -1.0, 1.0)
            force = np.zeros(6)
            cav0 = np.c_[aux[:, 1:3], h0[:, 4:6]]
            legs.advance_into(x, v, u, force)
            s, h = hose_step(s0, h0, x, v, xs, 5e-4, params, legs.lumped, valve=valve, aux=aux, oil=oil)
            np.testing.assert_allclose(legs.aux, aux, rtol=1e-12, atol=1e-20)
            # 1e-12 relative: the same arithmetic (numpy vs numba), rounding only.
            np.testing.assert_allclose(legs.state[:, :3], s[:, :3], rtol=1e-12, atol=1e-9)
            np.testing.assert_allclose(legs.hose_state, h, rtol=1e-12, atol=1e-18)
            np.testing.assert_allclose(force, P.cap_area_m2 * s[:, 0] - P.rod_area_m2 * s[:, 1]
                                       - legs.stribeck_excess(v) - legs.hose_constants[5] * v,
                                       rtol=1e-12, atol=1e-6)
            cav1 = np.c_[aux[:, 1:3], h[:, 4:6]]
            seen["chamber"] |= bool(np.any(cav1[:, :2] > 0))
            seen["port"] |= bool(np.any(cav1[:, 2:] > 0))
            seen["closed"] |= bool(np.any((cav0 > 0) & (cav1 == 0)))
            x = np.clip(x + 5e-4 * v, 0.0, 0.5)
    assert seen["chamber"] and seen["port"]  # the floor's bookkeeping was exercised at both nodes
    assert seen["closed"] == (params.cavitation == "refill")  # and the refill


def test_transmission_line_mode_matches_its_closed_form():
    # Lossless but for the line's resistance (no valve or piston leakage): omega_0 = 1/sqrt(L C_e),
    # zeta = R/2 sqrt(C_e/L). At 1e-6 s the trapezoidal step's warp is (omega h)^2 / 12 = 2e-7 and
    # the fit's own error ~1e-6: 1e-4 on the frequency, 1 % on the small damping ratio (0.0047).
    params = P.replace(valve_null_leakage_m3_per_s_pa=0.0, internal_leakage_m3_per_s_pa=0.0)
    hose = HoseParams()
    t, pv, legs = blocked_line_response(1e-6, 0.02, params, hose)
    cc = legs.lumped.chamber_capacitance_m3_per_pa(P.dead_volume_cap_m3 + P.cap_area_m2 * 0.25, P.bulk_modulus_pa)
    omega, zeta = line_mode(legs.lumped, float(cc))
    fit = fit_free_decay(t[::20], pv[::20])  # 2e-5 s samples: 200 per period (a faster fit)
    assert 2 * math.pi * fit.frequency_hz == pytest.approx(omega * math.sqrt(1 - zeta**2), rel=1e-4)
    assert fit.damping_ratio == pytest.approx(zeta, rel=0.01)


def test_line_mode_at_the_physics_step_is_the_trapezoidal_warp():
    # At 0.5 ms (omega h = 0.79) the step keeps the damping (trapezoidal rule) and maps the
    # frequency to (2/h) atan(omega h / 2) (-4.9 %): measured within 0.3 % of that map.
    params = P.replace(valve_null_leakage_m3_per_s_pa=0.0, internal_leakage_m3_per_s_pa=0.0)
    t, pv, legs = blocked_line_response(5e-4, 0.3, params, HoseParams())
    cc = legs.lumped.chamber_capacitance_m3_per_pa(P.dead_volume_cap_m3 + P.cap_area_m2 * 0.25, P.bulk_modulus_pa)
    omega, zeta = line_mode(legs.lumped, float(cc))
    h = 5e-4
    warped = 2.0 / h * math.atan(omega * h / 2.0)
    fit = fit_free_decay(t, pv)
    assert 2 * math.pi * fit.frequency_hz == pytest.approx(warped, rel=3e-3)
    assert fit.damping_ratio == pytest.approx(zeta, rel=0.1)


@pytest.mark.parametrize("diameter_m", [0.010, 0.006])
def test_oil_column_with_hoses_matches_the_linearised_leg(diameter_m):
    """The hose volume softens the oil column and its resistance damps it: the decay of a leg with
    hoses against the eigenvalue of `leg_linear_model` (the 8-state linear leg). Coulomb/Stribeck
    friction off (linear); the valve's null leakage at u0 ~ 0 gives kc = 2 Kl per port. At 2e-5 s:
    the frequency within 0.5 %, the damping ratio within 3 % (the fit over ~8 periods)."""
    params = P.replace(coulomb_friction_n=0.0, static_friction_n=0.0)
    hose = HoseParams(inner_diameter_m=diameter_m)
    t, y, legs = leg_free_decay(params, hose, 2e-5)
    kc = 2.0 * params.valve_null_leakage_m3_per_s_pa
    eig = np.linalg.eigvals(leg_linear_model(params, legs.lumped, 0.25, 376.0, kc1=kc, kc2=kc))
    osc = eig[(eig.imag > 0) & (np.abs(eig) < 600)]  # the oil column (~28 Hz), not the lines
    assert osc.size == 1
    omega_d, zeta = osc[0].imag, -osc[0].real / abs(osc[0])
    fit = fit_free_decay(t, y)
    assert 2 * math.pi * fit.frequency_hz == pytest.approx(omega_d, rel=5e-3)
    assert fit.damping_ratio == pytest.approx(zeta, rel=0.03)


def test_hold_with_hoses_stays_put():
    legs = HoseLegs(P, 6, 5e-4, hose=HoseParams())
    x = np.full(6, 0.2)
    u0 = legs.set_hold(x, 3000.0)
    f = np.zeros(6)
    p0 = legs.state[:, :2].copy()
    for _ in range(2000):
        legs.advance_into(x, np.zeros(6), u0, f)
    # 1 s at rest: the chamber pressures settle 19 Pa from the hoseless hold (the ports sit R q =
    # 16 Pa above the chambers, which shifts the valve's leakage balance; the hold force moves by
    # 0.07 N): 30 Pa and 0.1 N bound that.
    assert np.max(np.abs(legs.state[:, :2] - p0)) < 30.0
    np.testing.assert_allclose(f, 3000.0, atol=0.1)


def test_bad_hoses_are_refused():
    with pytest.raises(ConfigError, match="pressure_sensing"):
        HoseParams(pressure_sensing="port")
    with pytest.raises(ConfigError, match="inner_diameter_m"):
        HoseParams(inner_diameter_m=0.0)
    with pytest.raises(ConfigError, match="bulk_modulus_pa"):  # the line's oil is the [oil] model's
        HoseLegs(P, 6, hose=HoseParams(bulk_modulus_pa=8e8), oil=OilParams(air_fraction=0.01))


def test_scenario_table_and_both_loops(tmp_path):
    base = scenario_path("heave_sine").read_text()
    text = base.replace("[trajectory]", "[hose]\nlength_m = 2.0\npressure_sensing = \"valve_port\"\n\n"
                        "[trajectory]", 1)
    sc = parse_scenario(text, str(tmp_path / "x.toml"))
    assert sc.hose == HoseParams(length_m=2.0, pressure_sensing="valve_port")
    with pytest.raises(ScenarioError, match=r"hose\.pressure_sensing"):
        parse_scenario(base.replace("[trajectory]", "[hose]\npressure_sensing = 1.0\n\n[trajectory]", 1), "x.toml")
    with pytest.raises(ScenarioError, match=r"hose\.bulk_modulus_pa"):
        parse_scenario(base.replace("[trajectory]", "[hose]\nbulk_modulus_pa = 8e8\n\n[oil]\nair_fraction = 0.01"
                                    "\n\n[trajectory]", 1), "x.toml")
    both = parse_scenario(base.replace("[trajectory]", "[hose]\n\n[oil]\n\n[supply]\n\n[trajectory]", 1), "x.toml")
    assert both.hose is not None and both.oil is not None and both.supply is not None
    sc = dataclasses.replace(sc, duration_s=0.3)
    plan = prepare(sc, ["cascade"])
    runs = {}
    for loop in ("reference", "fast"):
        ctrl = plan.controller("cascade")  # reads the pressures: here the valve ports'
        runs[loop] = simulate(plan.platform, plan.trajectory, ctrl, duration_s=sc.duration_s,
                              hydraulics=sc.hydraulics, control_dt_s=plan.control_dt_s,
                              references=plan.references, hold_forces_n=plan.hold_forces_n,
                              control_latency_s=plan.control_latency_s, hose=sc.hose, loop=loop)
    for key in ("pos", "u", "p1", "p2", "force", "qpos"):
        np.testing.assert_array_equal(getattr(runs["fast"], key), getattr(runs["reference"], key), err_msg=key)
    assert runs["fast"].plant_models == ("hose",)
    plain = load_scenario(scenario_path("heave_sine")).with_overrides(duration_s=0.3)
    assert plain.hose is None


def test_a_negligible_hose_is_the_hoseless_leg():
    """A 1 um line (its mode far beyond the step: theta 1, hose.line_theta) against the hoseless
    kernel under a random command sequence: the leg force's friction part, force - (A1 p1 - A2 p2),
    is the same function of v in both (1e-9 N: what the kernels compose the same way), and the
    pressures agree to 1e-6 relative at rest and moving (measured 5.2e-8 and 5.8e-8 after 200 steps
    of MPa swings each: the line's volume, 7.9e-11 m^3, is ~1e-7 of a chamber's; its own lag R C
    is ~1e-15 s; both kernels take the cross-piston leakage implicitly and the chamber volumes at
    the step's midpoint). (Before the kernels agreed on those two, 1.8e-5 at rest and 1e-3 moving.)"""
    from stewart.physics.hydraulics import HydraulicLegs

    rng = np.random.default_rng(4)
    hl = HoseLegs(P, 6, 5e-4, hose=HoseParams(length_m=1e-6))
    plain = HydraulicLegs(P, 6, 5e-4)
    assert hl.hose_constants[4] == 1.0
    x = rng.uniform(0.05, 0.45, 6)
    u0 = plain.set_hold(x, 3000.0)
    hl.set_hold(x, 3000.0)
    f1, f2 = np.zeros(6), np.zeros(6)
    a1, a2 = P.cap_area_m2, P.rod_area_m2
    for moving in (False, True):
        for _ in range(200):
            v = rng.normal(0.0, 0.05, 6) if moving else np.zeros(6)
            u = u0 + rng.normal(0.0, 0.05, 6)
            plain.advance_into(x, v, u, f1)
            hl.advance_into(x, v, u, f2)
            friction_plain = f1 - (a1 * plain.state[:, 0] - a2 * plain.state[:, 1])
            friction_hose = f2 - (a1 * hl.state[:, 0] - a2 * hl.state[:, 1])
            np.testing.assert_allclose(friction_hose, friction_plain, rtol=0, atol=1e-9)
        np.testing.assert_allclose(hl.state[:, :2], plain.state[:, :2], rtol=1e-6)


@pytest.mark.parametrize("cavitation", ["refill", "lost"])
def test_a_cavitated_valve_port_refills_as_a_chamber_does(cavitation):
    """Valve open (spool held at 0.2), piston blocked, no leakage: a valve-port node at the floor
    holding a 1 mL cavity, and a hoseless cap chamber holding the same cavity. The supply fills each
    cavity at the orifice flow Q = Kv x sqrt(p_s - p_floor) (the node at the floor, nothing else
    moving it: its line's chamber is at the floor too), so each leaves the floor at the closed
    form t = V_cav / Q (to one step h, the kernel's granularity), then both rise to the supply
    pressure (1e-6 relative: 0.5 s is > 200 of the slowest time constant C R_orifice). With the
    pre-issue-16 'lost' cavity the floor gives the volume away: both leave it at the first step."""
    from stewart.physics.hydraulic_equations import signed_sqrt
    from stewart.physics.hydraulics import HydraulicLegs

    params = P.replace(cavitation=cavitation, internal_leakage_m3_per_s_pa=0.0,
                       external_leakage_m3_per_s_pa=0.0, valve_null_leakage_m3_per_s_pa=0.0)
    dt, xs, v_cav = 5e-4, 0.2, 1e-6
    pmin, ps, pt = params.min_pressure_pa, params.supply_pressure_pa, params.tank_pressure_pa
    q_fill = params.valve_coefficient * xs * float(signed_sqrt(ps - pmin, params.transition_pressure_pa))
    t_closed = v_cav / q_fill
    hose = HoseLegs(params, 1, dt, hose=HoseParams(length_m=2.0))
    plain = HydraulicLegs(params, 1, dt)
    for legs in (hose, plain):
        legs.state[:] = [[pmin, pt, xs, 0.0]]
    hose.hose_state[:] = [[pmin, pt, 0.0, 0.0, v_cav, 0.0]]
    plain.aux[:, 1] = v_cav
    x, v, u, f = np.array([0.25]), np.zeros(1), np.array([xs]), np.zeros(1)
    left = {}
    for k in range(1000):
        for name, legs, node in (("port", hose, lambda: hose.hose_state[0, 0]),
                                 ("chamber", plain, lambda: plain.state[0, 0])):
            legs.advance_into(x, v, u, f)
            if name not in left and node() > pmin:
                left[name] = (k + 1) * dt  # the end of the first step above the floor
    if cavitation == "refill":
        for name in ("port", "chamber"):
            assert abs(left[name] - t_closed) <= dt, (name, left[name], t_closed)
        np.testing.assert_allclose([hose.hose_state[0, 0], hose.state[0, 0], plain.state[0, 0]], ps, rtol=1e-6)
        assert hose.cavitation_volume_m3[0] == 0.0 and plain.cavitation_volume_m3[0] == 0.0
    else:
        assert left["port"] == dt and left["chamber"] == dt


def test_hoses_with_aerated_oil_and_a_supply_both_loops():
    """[hose] with [oil] (E(p)) and [supply] together: the compiled loop equals the readable one
    bit for bit (one process computes both), and the supply sees the lines' port flows (its
    pressure droops below the setting as the valves open)."""
    base = open(scenario_path("heave_sine")).read()
    sc = parse_scenario(base.replace("[trajectory]", "[hose]\nlength_m = 2.0\n\n[oil]\nair_fraction = 0.005\n"
                                     "\n[supply]\n\n[trajectory]", 1), "x.toml").with_overrides(duration_s=0.2)
    plan = prepare(sc, ["cascade"])
    runs = {loop: simulate(plan.platform, plan.trajectory, plan.controller("cascade"), duration_s=sc.duration_s,
                           hydraulics=sc.hydraulics, control_dt_s=plan.control_dt_s, references=plan.references,
                           hold_forces_n=plan.hold_forces_n, control_latency_s=plan.control_latency_s,
                           oil=sc.oil, supply=sc.supply, hose=sc.hose, loop=loop)
            for loop in ("reference", "fast")}
    for key in ("pos", "u", "p1", "p2", "force", "qpos", "supply_pressure"):
        np.testing.assert_array_equal(getattr(runs["fast"], key), getattr(runs["reference"], key), err_msg=key)
    assert set(runs["fast"].plant_models) >= {"hose", "oil", "supply"}
    ps = runs["fast"].supply_pressure
    assert np.all(np.isfinite(ps)) and np.min(ps) < ps[0] - 1e3  # the lines' port flows reach the supply
