"""MPC cueing (stewart.cueing.mpc): its constraints hold on the exact kinematics, its compiled
kernel equals the numpy twin, and it beats the classical washout where it should."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stewart.cueing import cueing_trajectory, manoeuvre, platform_limits, pose_cues
from stewart.cueing.mpc import MpcCueing
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.kinematics import PlatformKinematics
from stewart.physics.mechanical_limits import JointGeometry, MechanicalLimits, joint_angles
from stewart.physics.platform_model import load_platform

HEAD = (0.0, 0.0, 1.0)


@pytest.fixture(scope="module")
def setup():
    platform = load_platform()
    return platform, platform_limits(platform, HydraulicParams())


@pytest.fixture(scope="module")
def lane(setup):
    platform, limits = setup
    vehicle = manoeuvre("lane_change", {"tail_s": 1.0})
    kw = dict(home_position=platform.home_position, reference_point_m=HEAD, limits=limits)
    mpc = cueing_trajectory(vehicle, "mpc", period_s=0.01, **kw)
    classical = cueing_trajectory(vehicle, "classical", period_s=1e-3, **kw)
    return vehicle, mpc, classical


def test_kernel_equals_the_numpy_twin(setup):
    _platform, limits = setup
    m = MpcCueing.from_dict({}, 0.01, limits=limits, reference_point_m=HEAD)
    pose = np.random.default_rng(1).uniform(-1, 1, (10, 6)) * [0.2, 0.2, 0.1, 0.2, 0.2, 0.2]
    lengths, joints = m._exact(pose)
    assert np.allclose(lengths, limits.leg_lengths(pose), rtol=0, atol=1e-12)
    assert np.allclose(joints, limits.joint_coordinates(pose[m._joint_blocks]), rtol=0, atol=1e-12)


def test_joint_coordinates_are_the_mechanical_limits_angles(setup):
    platform, limits = setup
    q = np.random.default_rng(2).uniform(-1, 1, (40, 6)) * [0.2, 0.2, 0.1, 0.25, 0.25, 0.25]
    c = limits.joint_coordinates(q)
    from stewart.motion.base import _rpy_quaternion

    q1, q2, cone = joint_angles(JointGeometry.from_platform(platform), platform.home_position + q[:, :3],
                                _rpy_quaternion(q[:, 3], q[:, 4], q[:, 5]))
    assert np.allclose(c[:, :6], q1, atol=1e-12) and np.allclose(c[:, 6:12], q2, atol=1e-12)
    proj = c[:, 12:].reshape(-1, 6, 4)
    # Two of the four directions are orthogonal: their norm is sin(cone) (rounding).
    assert np.allclose(np.arcsin(np.hypot(proj[..., 0], proj[..., 2])), cone, atol=1e-10)


def test_constraints_hold_on_the_exact_kinematics(setup, lane):
    platform, _limits = setup
    vehicle, traj, _ = lane
    assert traj.info["fallback_steps"] == 0
    t = np.arange(0.0, vehicle.duration_s, 2e-3)
    s = traj.sample(t)
    kin = PlatformKinematics.from_platform(platform)
    x = (kin.leg_lengths_many(s.position, s.quaternion) - platform.retracted_length_m) / platform.stroke_m
    margin = traj.info["params"]["stroke_margin_m"] / platform.stroke_m
    # Inside the stroke less the margin, up to the interpolation between the 10 ms states (0.2 %).
    assert x.min() > margin - 2e-3 and x.max() < 1 - margin + 2e-3
    q1, q2, cone = joint_angles(JointGeometry.from_platform(platform), s.position, s.quaternion)
    lim = MechanicalLimits()
    assert np.abs(q1).max() < lim.universal_joint_max_rad and np.abs(q2).max() < lim.universal_joint_max_rad
    assert cone.max() < lim.spherical_joint_max_rad
    _q, qd, _qdd = traj.offsets(traj.t_s)
    rate = math.radians(3.0)
    tilt_rate = np.abs(traj.rates_grid[:, 3:5]).max()
    assert tilt_rate <= rate * (1 + 1e-9) + 0.02  # tilt + rotational cue; tilt alone is clipped exactly
    # The lane change has no roll or pitch rate: the total roll and pitch rates stay within
    # rate_cue_bound_deg_s (90 % of the perception thresholds) up to OSQP's tolerance (eps 1e-3).
    bound = np.radians(traj.info["params"]["rate_cue_bound_deg_s"])[:2]
    assert np.all(np.abs(qd[:, 3:5]).max(axis=0) < bound + 2e-3)
    # ... and between the 10 ms states too (the quintic overshoots the states' bound by up to 6 %),
    # so the commanded cue at 1 ms never crosses the roll and pitch thresholds (3.0, 3.6 deg/s):
    # the bound sat at the roll threshold itself before, and 15 % of the lane change's samples
    # crossed it (a false roll cue).
    _f, w_cmd = pose_cues(traj.sample(np.arange(0.0, vehicle.duration_s, 1e-3)), HEAD)
    assert np.all(np.degrees(np.abs(w_cmd[:, :2]).max(axis=0)) < (3.0, 3.6))


def test_mpc_beats_classical_on_the_lane_change(lane):
    """The commanded cue at the head against the vehicle's (the whole chain: docs/cueing.md)."""
    vehicle, mpc, classical = lane
    t = np.arange(0.0, vehicle.duration_s, 1e-2)
    f_v, _ = vehicle.at(t)
    err = {}
    for name, traj in (("mpc", mpc), ("classical", classical)):
        f, _w = pose_cues(traj.sample(t), HEAD)
        err[name] = np.sqrt(np.mean(np.sum((f - f_v) ** 2, axis=1)))
    assert err["mpc"] < 0.85 * err["classical"], err
    assert mpc.info["solve_s_median"] > 0 and mpc.info["iterations_max"] <= 200


def _step_traj(setup, params, f_x=3.5, hold_s=5.0):
    platform, limits = setup
    vehicle = manoeuvre("step", {"f_x": f_x, "hold_s": hold_s, "tail_s": 1.0})
    return cueing_trajectory(vehicle, "mpc", params, period_s=0.01, home_position=platform.home_position,
                             reference_point_m=HEAD, limits=limits)


def test_total_tilt_bound_keeps_the_rotational_cue_from_adding_tilt(setup):
    """A sustained 3.5 m/s^2 asks for asin(3.5 / g) = 20.9 deg of tilt: the tilt stops at its 15 deg
    limit and, without the total bound, the rotational cue's pitch adds to it (a false heave cue
    g (1 - cos) the linear cue model does not see); with it the total pitch stays at 15 deg."""
    free = _step_traj(setup, {"total_tilt_limit_deg": 30.0})
    held = _step_traj(setup, {})
    pitch_free = np.degrees(np.abs(free.offsets_grid[:, 4]).max())
    pitch_held = np.degrees(np.abs(held.offsets_grid[:, 4]).max())
    # A soft bound (slack weighted 1e4 x a heave error) on the rows from the tilt's stopping time
    # on, as the tilt's own (which allow the stopping distance 3^2 / (2 10) = 0.45 deg beyond the
    # limit): within 0.5 deg of it, measured 15.45 deg (30 deg allowed: 20.9 asked for).
    assert pitch_held < 15.5 < pitch_free - 1.0, (pitch_held, pitch_free)
    assert held.info["fallback_steps"] == 0


def test_preview_of_a_constant_cue_is_the_persistent_prediction(setup):
    """The preview's linear cost of a cue constant over the horizon equals the no-preview
    predictor's with the whole cue in its persistent part (the same QP)."""
    _platform, limits = setup
    m = MpcCueing.from_dict({"reference_preview": 1.0}, 0.01, limits=limits, reference_point_m=HEAD)
    cue = np.array([1.5, -0.7, 0.3, 0.02, -0.01, 0.05])
    a = m._qr_preview @ np.tile(cue, m.tau.size)
    b = m._qr @ np.concatenate([np.zeros(6), cue])
    assert np.allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())


def test_preview_uses_the_future_of_a_braking(setup):
    """Knowing the braking ahead lowers the commanded cue's error (measured 3.24 -> 2.55 m/s^2 on
    the default braking; asserted at 10 %, far from both)."""
    platform, limits = setup
    vehicle = manoeuvre("braking")
    err = {}
    for preview in (0.0, 1.0):
        traj = cueing_trajectory(vehicle, "mpc", {"reference_preview": preview}, period_s=0.01,
                                 home_position=platform.home_position, reference_point_m=HEAD, limits=limits)
        t = np.arange(0.0, vehicle.duration_s, 1e-2)
        f, _w = pose_cues(traj.sample(t), HEAD)
        err[preview] = np.sqrt(np.mean(np.sum((f - vehicle.at(t)[0]) ** 2, axis=1)))
    assert err[1.0] < 0.9 * err[0.0], err


def test_fallback_brakes_to_rest(setup):
    """With no QP solution the first step replays the plan, the next ones brake every axis to
    rest at its bound (replaying the shifted plan would repeat its last input for ever)."""
    from types import SimpleNamespace

    _platform, limits = setup
    m = MpcCueing.from_dict({}, 0.01, limits=limits, reference_point_m=HEAD)
    m.vel = np.array([0.05, -0.05, 0.02, 0.01, -0.01, 0.01, 0.0, 0.0])
    failed = SimpleNamespace(info=SimpleNamespace(status_val=-3, iter=0), x=None)
    m._solver.solve = lambda raise_error=False: failed
    for _ in range(2):
        m.step(np.array([0.0, 0.0, 9.81]), np.zeros(3))
    free = [0, 1, 2, 5, 6, 7]  # |v| / h is under these axes' acceleration bounds: at rest at once
    assert np.abs(m.vel[free]).max() < 1e-12
    # The tilt brakes at its acceleration limit (10 deg/s^2: 0.1 deg/s per 10 ms step).
    for _ in range(8):
        m.step(np.array([0.0, 0.0, 9.81]), np.zeros(3))
    assert m.stats()["fallback_steps"] == 10
    assert np.abs(m.vel).max() < 1e-12
