"""The energy and oil-volume audit (stewart.sim.energy_audit, issue 16): it closes on every bundled
platform scenario within its derived tolerance, it does not change the run, and it fails where
the physics does not conserve (the pressure step before issue 16, cavitated oil lost)."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from conftest import SCENARIO_FILES, scenario_path

from controllers.base import Controller
from stewart.motion import Hold
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.hydraulics import HydraulicLegs
from stewart.physics.oil import OilParams, effective_bulk_modulus
from stewart.physics.oil_energy import OilEnergy
from stewart.scenario.runner import prepare
from stewart.scenario.schema import load_scenario
from stewart.sim.energy_audit import EnergyAudit
from stewart.sim.loop import simulate

PLATFORM_SCENARIOS = [p.stem for p in SCENARIO_FILES if load_scenario(p).kind == "platform"]


def with_events_inside(scenario, window_s: float):
    """The scenario shortened to window_s, its disturbance events moved inside the window (a
    wrench from 0.3 to 0.5 of it, a supply change at 0.3 with at most 0.2 of ramp, a payload change
    at 0.5), so that the audit sees each kind of event."""
    d = scenario.disturbances
    d = dataclasses.replace(
        d,
        wrenches=tuple(dataclasses.replace(w, start_s=0.3 * window_s, duration_s=0.2 * window_s)
                       for w in d.wrenches),
        supply_changes=tuple(dataclasses.replace(c, time_s=0.3 * window_s,
                                                 ramp_s=min(c.ramp_s, 0.2 * window_s))
                             for c in d.supply_changes),
        payload_changes=tuple(dataclasses.replace(c, time_s=0.5 * window_s) for c in d.payload_changes))
    return dataclasses.replace(scenario.with_overrides(duration_s=window_s), disturbances=d)


def audited_run(scenario, audit=None, **hydraulics):
    name = scenario.controller.name
    if hydraulics:
        scenario = dataclasses.replace(scenario, hydraulics=scenario.hydraulics.replace(**hydraulics))
    plan = prepare(scenario, [name])
    audit = EnergyAudit() if audit is None else audit
    result = simulate(plan.platform, plan.trajectory, plan.controller(name),
                      duration_s=scenario.duration_s, hydraulics=scenario.hydraulics,
                      control_dt_s=plan.control_dt_s, disturbances=scenario.disturbances,
                      seed=scenario.seed, references=plan.references, hold_forces_n=plan.hold_forces_n,
                      control_latency_s=plan.control_latency_s, valve=scenario.valve, oil=scenario.oil,
                      supply=scenario.supply, cushion=scenario.cushion, hose=scenario.hose,
                      oil_temperature=scenario.oil_temperature, audit=audit)
    return result, audit.balance()


@pytest.mark.parametrize("name", PLATFORM_SCENARIOS)
def test_every_bundled_scenario_balances(name):
    """0.12 s of each bundled platform scenario under its own controller, events moved inside. The
    energy residual stays within the sum of the flows' midpoint-rule errors plus rounding (the
    derived tolerance, docs/hydraulics.md 9.6; measured residual/tolerance <= 0.3 over 1 s of
    every scenario), the oil volume of every leg within 1e-12 of the port volume, no oil created."""
    scenario = with_events_inside(load_scenario(scenario_path(name)), 0.12)
    result, balance = audited_run(scenario)
    assert result.status == "ok"
    assert balance.worst_residual_j <= balance.tolerance_j, (balance.worst_residual_j, balance.tolerance_j)
    assert balance.worst_volume_residual_m3 <= balance.volume_tolerance_m3
    assert balance.created_volume_m3 == 0.0 and balance.closes
    totals = balance.totals()
    assert totals["supplied"] > 0.0 and totals["valve"] > 0.0  # the valves pass oil: not vacuous
    d = scenario.disturbances
    if d.wrenches:
        assert totals["external"] != 0.0
    if d.payload_changes:
        assert totals["events"] != 0.0


def test_the_audit_does_not_change_the_run():
    scenario = load_scenario(scenario_path("six_dof_sine")).with_overrides(duration_s=0.1)
    plan = prepare(scenario, ["afsmc"])
    kw = dict(duration_s=0.1, references=plan.references, hold_forces_n=plan.hold_forces_n,
              control_latency_s=plan.control_latency_s)
    plain = simulate(plan.platform, plan.trajectory, plan.controller("afsmc"), loop="reference", **kw)
    audited = simulate(plan.platform, plan.trajectory, plan.controller("afsmc"), audit=EnergyAudit(), **kw)
    for key in ("pos", "vel", "p1", "p2", "spool", "force", "u", "qpos", "qvel"):
        np.testing.assert_array_equal(getattr(audited, key), getattr(plain, key), err_msg=key)


def test_the_audit_fails_on_the_pressure_step_before_issue_16():
    """Negative control: with the end-of-step chamber volume the oil gains energy the flows do not
    explain: heave_sine, 0.25 s: residual 4.5e-4 J, 375 x its tolerance (the midpoint step: 3.2e-7
    J, 0.27 x). The audit's mechanical side closes to 1e-11 J either way."""
    scenario = load_scenario(scenario_path("heave_sine")).with_overrides(duration_s=0.25)
    _, new = audited_run(scenario)
    _, old = audited_run(scenario, pressure_update="end_volume")
    assert new.closes
    assert old.worst_residual_j > 10 * old.tolerance_j
    assert old.worst_residual_j > 100 * new.worst_residual_j


class _BangBang(Controller):
    name = "bang_bang"

    def __init__(self, n_channels, dt, bias, amplitude, freq_hz):
        super().__init__(n_channels, dt)
        self.bias, self.amplitude, self.w = np.asarray(bias, float), float(amplitude), 2 * math.pi * freq_hz

    def compute(self, t, x_ref, v_ref, a_ref, x, v, p1=None, p2=None):
        return self.bias + self.amplitude * np.sign(math.sin(self.w * t))


@pytest.mark.parametrize("cavitation", ["refill", "lost"])
def test_the_audit_sees_cavitated_oil_lost(nominal_platform, nominal_static_force, cavitation):
    """A +-0.5 spool square wave at 4 Hz: the cap chambers reach the 0 Pa floor at each reversal
    (0.019 mL cavities). With the refill the cavities close and both balances hold; with the old
    'lost' model the floor's volume is oil created from nothing, kept while the chambers are far
    above the floor: the audit flags it."""
    platform = nominal_platform
    params = HydraulicParams(cavitation=cavitation)
    data = mujoco.MjData(platform.model)
    platform.assemble(data, platform.home_pose)
    bias = HydraulicLegs(params, 6).set_hold(data.qpos[platform.slide_qpos_adr], nominal_static_force)
    hold = Hold(home_position=platform.home_position, home_quaternion=platform.home_quaternion)
    audit = EnergyAudit()
    result = simulate(platform, hold, _BangBang(6, 5e-4, bias, 0.5, 4.0), duration_s=0.3,
                      hydraulics=params, hold_forces_n=nominal_static_force, audit=audit)
    balance = audit.balance()
    assert np.max(result.cavitation_volume) > 1e-8  # the floor was reached
    assert balance.worst_residual_j <= balance.tolerance_j
    assert balance.worst_volume_residual_m3 <= balance.volume_tolerance_m3
    if cavitation == "refill":
        assert balance.closes and np.all(result.cavitation_volume[-1] == 0.0)
    else:
        assert balance.created_volume_m3 > 1e-8 and not balance.closes


@pytest.mark.parametrize("oil", [None, OilParams(air_fraction=0.005, pressure_slope=6.0)],
                         ids=["constant modulus", "air and slope"])
def test_oil_energy_obeys_the_chamber_model(oil):
    """u(0) = 0, h' = 1 + h/E and u' = h/E (central differences over +-10 Pa: measured within
    1e-7 relative, checked to 1e-6; the spline's rounding in log p shows below 10 Pa), so that
    d(V u)/dt = h Q - p dV/dt for dp/dt = E/V (Q - dV/dt); constant modulus: the closed form
    beta (exp(p/beta) - 1) and u ~ p^2 / (2 beta)."""
    beta = 1e9
    energy = OilEnergy(beta, oil, -9e4, 25e6)
    assert float(energy.energy_density(0.0)) == 0.0 and float(energy.enthalpy(0.0)) == 0.0
    p = np.array([-5e4, 1e5, 2e6, 1e7, 2.2e7])
    dp = 10.0
    e = effective_bulk_modulus(p, beta, oil)
    h, u = energy.enthalpy(p), energy.energy_density(p)
    dh = (energy.enthalpy(p + dp) - energy.enthalpy(p - dp)) / (2 * dp)
    du = (energy.energy_density(p + dp) - energy.energy_density(p - dp)) / (2 * dp)
    np.testing.assert_allclose(dh, 1.0 + h / e, rtol=1e-6)
    np.testing.assert_allclose(du, h / e, rtol=1e-6, atol=1e-12)
    assert np.all(u >= 0.0)
    if oil is None:
        np.testing.assert_allclose(h, beta * np.expm1(p / beta), rtol=1e-15)
        np.testing.assert_allclose(u, p**2 / (2 * beta), rtol=0.01)


@pytest.mark.slow
@pytest.mark.parametrize("name", PLATFORM_SCENARIOS)
def test_every_bundled_scenario_balances_over_two_seconds(name):
    scenario = with_events_inside(load_scenario(scenario_path(name)), 2.0)
    _, balance = audited_run(scenario)
    assert balance.closes, (balance.worst_residual_j, balance.tolerance_j)
