"""The energy and oil-volume audit over issue 16's rig effects (stewart.sim.energy_audit,
energy_audit_hose, energy_audit_mechanism): each effect on heave_sine (0.15 s; cushions 0.25 s) closes within the
derived tolerance with its own terms, and each has a negative control that can fail: its term left
out of the balance (the residual grows by exactly that term, far beyond the tolerance), or the
audit told the plant without the effect (play, flow saturation, oil temperature)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import scenario_path
from test_energy_audit import audited_run

from stewart.physics import mechanism_forces as mf
from stewart.scenario.schema import parse_scenario
from stewart.sim.energy_audit import EnergyAudit

BASE = open(scenario_path("heave_sine")).read()
# each effect strong enough that its terms are >> the tolerance; legs at x = 0.250..0.256 m of a
# 0.5 m stroke, so a 0.249 m cushion zone is entered by up to 5 mm
EFFECTS = {
    "hoses": ("[hose]\nlength_m = 2.0\n", ("hose_line", "hose_resistance", "hose_transport")),
    # 0.2 m: a line mode the step cannot resolve, its terms backward Euler (hose.line_theta)
    "short hoses": ("[hose]\nlength_m = 0.2\n", ("hose_line", "hose_resistance", "hose_transport")),
    "hoses, aerated oil, supply": ("[hose]\nlength_m = 2.0\n\n[oil]\nair_fraction = 0.005\npressure_slope = 6.0\n"
                                   "\n[supply]\n", ("hose_line", "hose_resistance", "hose_transport")),
    "cushions": ("[cushion]\nlength_m = 0.249\nstiffness_n_per_m = 1e7\ndamping_n_s_per_m = 1e5\n",
                 ("cushion", "cushion_damping", "explicit_springs")),
    "joint friction": ("[platform]\nuniversal_joint_friction_n_m = 5.0\nuniversal_joint_damping_n_m_s_per_rad = 50.0\n"
                       "spherical_joint_friction_n_m = 5.0\nspherical_joint_damping_n_m_s_per_rad = 50.0\n",
                       ("joint_friction",)),
    "mount compliance": ("[platform]\nmount_stiffness_n_per_m = 1e8\nmount_damping_n_s_per_m = 1e6\n",
                         ("mount_spring", "mount_damping")),
    "play": ("[platform]\nmount_stiffness_n_per_m = 1e8\nmount_damping_n_s_per_m = 1e6\njoint_play_m = 1e-4\n",
             ("mount_spring", "explicit_springs")),
    "flow saturation": ("[valve]\nmax_edge_flow_m3_per_s = 3e-5\n", ()),
    "oil temperature": ("[oil_temperature]\ntemperature_c = 20.0\n", ()),
}


def effect_scenario(name, duration_s=None):
    """heave_sine with the effect's tables, 0.15 s (the cushions 0.25 s: the legs enter the zone at 0.1 s)."""
    duration_s = duration_s or (0.25 if name == "cushions" else 0.15)
    text = BASE.replace("[trajectory]", EFFECTS[name][0] + "\n[trajectory]", 1)
    return parse_scenario(text, "x.toml").with_overrides(duration_s=duration_s)


def _run(name, audit=None):
    audit = EnergyAudit() if audit is None else audit
    _, balance = audited_run(effect_scenario(name), audit=audit)
    return balance, audit


@pytest.mark.parametrize("name", list(EFFECTS))
def test_each_effect_balances_with_its_own_terms(name):
    """The residual within the tolerance (the flows' midpoint-rule error plus rounding, as without
    the effects; measured residual/tolerance <= 0.6), the oil volume of every leg within 1e-12 of
    the port volume; each of the effect's terms more than 10 x the tolerance, and leaving it out
    moves the residual by exactly its contribution (to rounding)."""
    b, audit = _run(name)
    assert b.closes, (b.worst_residual_j, b.tolerance_j, b.worst_volume_residual_m3, b.volume_tolerance_m3)
    for term in EFFECTS[name][1]:
        part = b.contribution(term)
        size = float(np.max(np.abs(part)))
        assert size > 10 * b.tolerance_j, (term, size, b.tolerance_j)
        dropped = audit.balance(drop=(term,))
        # rounding: 1e-9 of the term, or of the kJ sums the residual is the difference of (1e-3 of
        # the tolerance, which holds 1e-12 of them)
        np.testing.assert_allclose(dropped.residual_j - b.residual_j, -part, rtol=0,
                                   atol=max(1e-9 * size, 1e-3 * b.tolerance_j))
        assert not dropped.closes
    if name in ("hoses", "short hoses"):
        # the lumped line's transport term: h q [(p_v - p) - (h(p_v) - h(p))] ~ -(p / E) of the
        # line's work (h(p) = E (exp(p/E) - 1), constant E), the line's pressures below the supply:
        # at most p_s / E of the resistance's dissipation (plus the line's kinetic energy's share,
        # 20 %); measured 0.016 (2 m) and 0.012 (0.2 m) against p_s / E = 0.021
        p = effect_scenario(name).hydraulics
        ratio = abs(b.put_in["hose_transport"][-1]) / b.dissipated["hose_resistance"][-1]
        assert 0.1 * p.supply_pressure_pa / p.bulk_modulus_pa < ratio < 1.2 * p.supply_pressure_pa / p.bulk_modulus_pa


def test_an_audit_told_no_play_does_not_close():
    """Negative control of the play: the audit's dead-zone spring without its gap (the mount's
    force and energy as a plain spring) explains the run less well by far: residual > 10 x."""
    b, audit = _run("play")
    c = audit.mechanism.c.copy()
    c[mf._HALF] = 0.0
    wrong, _ = _run("play", EnergyAudit(mechanism=c))
    assert b.closes and wrong.worst_residual_j > 10 * wrong.tolerance_j


def test_an_audit_told_no_flow_saturation_does_not_close():
    """Negative control of the valve's flow saturation: the audit's edges unsaturated. The flows
    it then books exceed those the kernel passed: the oil volume misses by more than 1e6 x its
    tolerance and the energy by more than 10 x."""
    b, _ = _run("flow saturation")
    valve = effect_scenario("flow saturation").valve
    wrong, _ = _run("flow saturation", EnergyAudit(valve=dataclasses.replace(valve, max_edge_flow_m3_per_s=math.inf)))
    assert b.closes
    assert wrong.worst_volume_residual_m3 > 1e6 * wrong.volume_tolerance_m3
    assert wrong.worst_residual_j > 10 * wrong.tolerance_j


def test_an_audit_told_the_reference_temperature_does_not_close():
    """Negative control of the oil temperature (20 degC: the leakages of the thicker oil, below half
    the 40 degC ones): the audit given the 40 degC [hydraulics] books the 40 degC leakage flows, which
    the kernel did not pass: the oil volume misses by more than 1e6 x its tolerance, the energy by
    more than 10 x, and its leakage energy is more than twice the run's (measured 170 J against 58 J
    over 0.25 s)."""
    sc = effect_scenario("oil temperature")
    b, _ = _run("oil temperature")
    base = parse_scenario(BASE, "x.toml").hydraulics  # the [hydraulics] as given: at 40 degC
    assert sc.hydraulics.internal_leakage_m3_per_s_pa < 0.5 * base.internal_leakage_m3_per_s_pa
    wrong, _ = _run("oil temperature", EnergyAudit(params=base))
    assert b.closes
    assert wrong.worst_volume_residual_m3 > 1e6 * wrong.volume_tolerance_m3
    assert wrong.worst_residual_j > 10 * wrong.tolerance_j
    assert wrong.dissipated["leakage"][-1] > 2 * b.dissipated["leakage"][-1]
