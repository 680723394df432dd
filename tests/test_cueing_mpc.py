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
    # The lane change has no roll or pitch rate: the total roll and pitch rates stay within the
    # 3 deg/s bound (no false rotational cue) up to OSQP's tolerance (eps 1e-3).
    assert np.abs(qd[:, 3:5]).max() < rate + 2e-3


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
