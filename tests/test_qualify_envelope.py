"""The motion envelope from first principles (stewart.scenario.qualify.envelope) against closed
forms on the bundled platform: the heave excursion from the leg-length equation, the valve-limited
leg speed from the steady orifice equations (hydraulics.md 1.7), the pump's share of the flow, and
the pressure-limited heave acceleration of a three-fold symmetric hexapod."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.kinematics import PlatformKinematics, pose_from_array
from stewart.physics.mechanical_limits import JointGeometry, MechanicalLimits
from stewart.physics.platform_model import load_platform
from stewart.scenario.qualify import envelope
from stewart.sim.loop import equilibrium_leg_forces

DOFS = ("x", "y", "z", "roll", "pitch", "yaw")


@pytest.fixture(scope="module")
def rig():
    import mujoco

    platform = load_platform()
    kin = PlatformKinematics.from_platform(platform)
    data = mujoco.MjData(platform.model)
    platform.assemble(data, platform.home_pose)
    hold = equilibrium_leg_forces(platform, data)
    x0 = kin.leg_lengths(pose_from_array(platform.home_pose)) - platform.retracted_length_m
    return platform, kin, JointGeometry.from_platform(platform), hold, x0


def _unit(i: int, sign: float = 1.0) -> np.ndarray:
    d = np.zeros(6)
    d[i] = sign
    return d


def test_heave_excursion_is_the_leg_length_equation(rig):
    # pure heave z: |c_k + z e_z| = L with c_k = p_home + t_k - b_k, so z = -c_z + sqrt(L^2 - c_x^2 - c_y^2)
    platform, kin, geo, _, _ = rig
    home = np.asarray(platform.home_pose)
    c = home[:3] + kin.top_points - kin.base_points
    horiz = c[:, 0] ** 2 + c[:, 1] ** 2

    def z_at(length):
        return -c[:, 2] + np.sqrt(length**2 - horiz)

    up = float(np.min(z_at(kin.retracted_length_m + kin.stroke_m)))
    down = float(np.max(z_at(kin.retracted_length_m)))
    lim_up = envelope.excursion(kin, geo, MechanicalLimits(), home, _unit(2), span=2.0)
    lim_down = envelope.excursion(kin, geo, MechanicalLimits(), home, _unit(2, -1.0), span=2.0)
    assert lim_up.value == pytest.approx(up, abs=1e-9)  # the search stops within 1e-12 of the edge
    assert -lim_down.value == pytest.approx(down, abs=1e-9)
    assert "extension" in lim_up.binding and "retraction" in lim_down.binding
    margin = envelope.excursion(kin, geo, MechanicalLimits(), home, _unit(2), span=2.0, stroke_margin_m=0.005)
    assert margin.value == pytest.approx(float(np.min(z_at(kin.retracted_length_m + kin.stroke_m - 0.005))), abs=1e-9)


@pytest.mark.parametrize("i", range(6))
def test_every_excursion_ends_at_a_limit(rig, i):
    platform, kin, geo, _, _ = rig
    home = np.asarray(platform.home_pose)
    lims = MechanicalLimits()
    for sign in (1.0, -1.0):
        d = _unit(i, sign)
        lim = envelope.excursion(kin, geo, lims, home, d, span=2.0)
        assert 0.1 < lim.value < 2.0  # a real hexapod limit, not the search span
        inside = envelope._violation(kin, geo, lims, home, [lim.value * d], 0.0)[0]
        beyond = envelope._violation(kin, geo, lims, home, [(lim.value + 1e-9) * d], 0.0)[0]
        assert inside is None and beyond == lim.binding
        if "stroke" in lim.binding:  # a leg sits on its end stop
            pos, quat = envelope.offset_poses(home, [lim.value * d])
            ln = kin.leg_lengths_many(pos, quat)[0]
            ends = np.minimum(np.abs(ln - kin.retracted_length_m), np.abs(ln - kin.retracted_length_m - kin.stroke_m))
            assert ends.min() < 1e-9


def _closed_form_speed(p: HydraulicParams, load_n: float, u: float) -> float:
    """Steady leg speed at spool u = +-1 (hydraulics.md 1.7, no leakage, turbulent edges), with the
    viscous seal friction in the load (a fixed point: the friction grows with the speed)."""
    kv, a1, al = p.valve_coefficient, p.cap_area_m2, p.area_ratio
    ps, pt, b = p.supply_pressure_pa, p.tank_pressure_pa, p.viscous_friction_n_s_per_m
    v = 0.0
    for _ in range(200):
        if u > 0:
            d = (ps - al * pt - (load_n + b * v) / a1) / (1 + al**3)
            v_new = kv * u / a1 * math.sqrt(d)
        else:
            d = (al * ps - pt + (load_n + b * v) / a1) / (1 + al**3)
            v_new = -kv * abs(u) / a1 * math.sqrt(d)
        if abs(v_new - v) < 1e-15:
            break
        v = v_new
    return v


def test_heave_velocity_is_the_valve_limited_leg_speed(rig):
    platform, kin, _, hold, x0 = rig
    p = HydraulicParams()
    home = np.asarray(platform.home_pose)
    rates = kin.leg_jacobian(pose_from_array(home))[:, 2]  # leg rate per unit heave rate
    for sign, u in ((1.0, 1.0), (-1.0, -1.0)):
        want = min(_closed_form_speed(p, float(f), u) / (sign * r) for f, r in zip(hold, rates))
        lim = envelope.velocity_limit(kin, home, _unit(2, sign), p, hold, x0, u_max=1.0)
        # the closed form has no leakage (internal 1e-13, null 2.5e-13 m^3/(s Pa) at ~10 MPa: ~1e-3 of the flow)
        assert lim.value == pytest.approx(want, rel=3e-3)
        assert "valve flow" in lim.binding
    # a controller limited to half the opening: half the orifice, a little more than half the
    # speed (less seal friction leaves more pressure drop)
    half = envelope.velocity_limit(kin, home, _unit(2), p, hold, x0, u_max=0.5)
    want = min(_closed_form_speed(p, float(f), 0.5) / r for f, r in zip(hold, rates))
    assert half.value == pytest.approx(want, rel=3e-3)


def test_a_small_pump_binds_with_the_flow_it_gives(rig):
    platform, kin, _, hold, x0 = rig
    p = HydraulicParams()
    home = np.asarray(platform.home_pose)
    d = _unit(0)  # surge: some legs extend, some retract
    rates = kin.leg_jacobian(pose_from_array(home)) @ d
    q_per_rate = float(np.sum(np.where(rates > 0, p.cap_area_m2 * rates, -p.rod_area_m2 * rates)))
    lim = envelope.velocity_limit(kin, home, d, p, hold, x0, pump_flow_m3_s=1e-4)
    assert lim.binding == "pump flow"
    assert lim.value == pytest.approx(1e-4 / q_per_rate, rel=1e-12)


def test_heave_acceleration_of_the_symmetric_hexapod(rig):
    # three-fold symmetry, CoM on the axis: a vertical acceleration a needs m a / (6 e_z) per leg
    platform, kin, _, hold, _ = rig
    p = HydraulicParams()
    home = np.asarray(platform.home_pose)
    e_z = kin.leg_jacobian(pose_from_array(home))[:, 2]
    mass = kin.model.inertias[1].mass
    f_push = p.cap_area_m2 * p.supply_pressure_pa - p.rod_area_m2 * p.tank_pressure_pa
    f_pull = p.cap_area_m2 * p.tank_pressure_pa - p.rod_area_m2 * p.supply_pressure_pa
    up = float(np.min((f_push - hold) * 6 * e_z.mean() / mass))
    down = float(np.min((hold - f_pull) * 6 * e_z.mean() / mass))
    # the MJCF's 4-decimal geometry breaks the symmetry at 4e-5 (e_z), the hold forces at 1e-4
    assert envelope.acceleration_limit(kin, home, _unit(2), p, hold).value == pytest.approx(up, rel=1e-3)
    assert envelope.acceleration_limit(kin, home, _unit(2, -1.0), p, hold).value == pytest.approx(down, rel=1e-3)
