"""The run's references, computed many samples at a time, against the one-sample-per-call paths.

Pinocchio batched (stewart.sim.pinocchio_batch) against Pinocchio one call per sample; the compiled
leg arithmetic against its numpy twin and against the closed form of stewart.physics.leg_geometry;
the compiled joint angles against the numpy `joint_angles` and the choice between them on a cold cache;
the lazy reference forces.
"""

import numpy as np
import pinocchio as pin
import pytest

from stewart.assets import scenarios_dir
from stewart.motion import SumOfSines
from stewart.physics.kinematics import PlatformKinematics
from stewart.physics.mechanical_limits import (
    JointGeometry,
    angles_and_distances,
    joint_angles,
    leg_axis_distances,
)
from stewart.physics.platform_model import load_platform
from stewart.scenario.plan import prepare
from stewart.scenario.schema import load_scenario
from stewart.sim import references as refs_mod
from stewart.sim.pinocchio_batch import PlatformBatch
from stewart.sim.references import control_times, leg_motion_numpy, leg_references, reference_forces

# Every quantity below is a few products and sums of O(1) numbers [m, rad, s]: rounding is a few
# 1e-16 of the largest (lengths ~1 m, accelerations ~10 m/s^2). 1e-12 leaves room for the different
# operation order and still fails any wrong term (the smallest term, w x (w x r), is ~1e-3 here).
TOL = 1e-12


@pytest.fixture(scope="module")
def setup():
    platform = load_platform()
    kin = PlatformKinematics.from_platform(platform)
    traj = SumOfSines(components={"x": [(0.04, 0.5, 0.1)], "z": [(0.06, 0.7, 0.0)], "roll": [(0.06, 0.6, 0.3)],
                                  "pitch": [(0.05, 0.45, 0.0)], "yaw": [(0.07, 0.35, 1.0)]},
                      fade_in_s=0.5, home_position=platform.home_position, home_quaternion=platform.home_quaternion)
    t = control_times(3.0, 0.01)  # 301 samples: not a multiple of the batch (the padding is used)
    return platform, kin, traj, t, traj.sample(t)


def _free_flyer(samples):
    return np.hstack([samples.position, samples.quaternion[:, 1:], samples.quaternion[:, :1]])


def test_batched_placements_and_rnea_equal_one_call_per_sample(setup):
    _, kin, _, _, s = setup
    q = _free_flyer(s)
    rng = np.random.default_rng(1)
    v, a = rng.normal(size=(len(q), 6)), rng.normal(size=(len(q), 6))
    batch = PlatformBatch(kin.model)
    assert len(q) % batch.batch
    rot, trans = batch.placements(q)
    tau = batch.rnea(q, v, a)
    for i in range(len(q)):
        pin.forwardKinematics(kin.model, kin.data, q[i])
        placement = kin.data.oMi[1]
        assert np.abs(rot[i] - placement.rotation).max() < TOL
        assert np.abs(trans[i] - placement.translation).max() < TOL
        # forces ~1e3 N (the platform's weight): rounding ~1e-13 N
        assert np.abs(tau[i] - pin.rnea(kin.model, kin.data, q[i], v[i], a[i])).max() < 1e-9


def test_leg_references_equal_the_per_sample_pinocchio_path_and_the_closed_form(setup):
    _, kin, traj, t, s = setup
    refs = leg_references(kin, traj, t)
    twist = np.hstack([s.linear_velocity, s.angular_velocity])
    accel = np.hstack([s.linear_acceleration, s.angular_acceleration])
    for other in (kin.leg_references(s.position, s.quaternion, twist, accel),
                  kin.leg_references_closed_form(s.position, s.quaternion, twist, accel)):
        for mine, theirs in zip((refs.length, refs.rate, refs.acceleration), other):
            assert np.abs(mine - theirs).max() < TOL
    assert np.ptp(refs.acceleration) > 0.1  # the motion is not trivial


def test_compiled_leg_motion_equals_its_numpy_twin(setup):
    _, kin, _, _, s = setup
    rng = np.random.default_rng(2)
    n = len(s)
    rot = s.rotation_matrices()
    twist, accel = rng.normal(size=(n, 6)), rng.normal(size=(n, 6))
    top = refs_mod._top_points_local(kin)
    base = np.ascontiguousarray(kin.base_points)
    out = [np.empty((n, 6)) for _ in range(3)]
    refs_mod._leg_motion_rows(rot, np.ascontiguousarray(s.position), twist, accel, top, base, *out)
    for mine, theirs in zip(out, leg_motion_numpy(rot, s.position, twist, accel, top, base)):
        assert np.abs(mine - theirs).max() < TOL


def test_compiled_jointangles_and_distances_equal_the_numpy_ones(setup):
    platform, _, _, _, s = setup
    geometry = JointGeometry.from_platform(platform)
    q1, q2, cone, dist = angles_and_distances(geometry, s.position, s.quaternion)
    n1, n2, ncone = joint_angles(geometry, s.position, s.quaternion)
    assert np.abs(q1 - n1).max() < TOL and np.abs(q2 - n2).max() < TOL  # atan2 / asin of O(1) values
    # the cone angle is acos(c) with c ~ 1 at the home pose, where a rounding of c by 1e-16 moves the
    # angle by up to sqrt(2e-16) ~ 1e-8 rad: compare the cosines, which both sides round alike
    assert np.abs(np.cos(cone) - np.cos(ncone)).max() < TOL
    assert np.abs(dist - leg_axis_distances(geometry, s.position, s.quaternion)).max() < TOL
    # the numpy path of angles_and_distances itself (a first run's, while numba's cache lacks the kernels)
    m1, m2, mcone, mdist = angles_and_distances(geometry, s.position, s.quaternion, compiled=False)
    assert np.abs(q1 - m1).max() < TOL and np.abs(q2 - m2).max() < TOL
    assert np.abs(np.cos(cone) - np.cos(mcone)).max() < TOL
    assert mdist.shape == dist.shape and np.abs(dist - mdist).max() < TOL


def test_limit_checks_compile_nothing_on_a_cold_cache_unless_the_run_is_long(setup, monkeypatch):
    """compiled=None: numpy while the kernels are neither compiled nor in numba's cache and the
    samples are few (a first run's checks compile nothing); the kernels past COLD_NUMPY_SAMPLES."""
    from stewart.physics import mechanical_limits as ml

    platform, _, _, _, s = setup
    geometry = JointGeometry.from_platform(platform)
    called = []

    def kernel(name):
        def run(*args):
            called.append(name)
        return run

    monkeypatch.setattr(ml, "is_ready", lambda dispatcher, args: False)
    monkeypatch.setattr(ml, "_angle_rows", kernel("angles"))
    monkeypatch.setattr(ml, "_pair_distances", kernel("pairs"))
    q1, _, _, dist = angles_and_distances(geometry, s.position, s.quaternion)
    assert called == [] and np.isfinite(q1).all() and np.isfinite(dist).all()
    monkeypatch.setattr(ml, "COLD_NUMPY_SAMPLES", s.position.shape[0] - 1)
    angles_and_distances(geometry, s.position, s.quaternion)
    assert called == ["angles", "pairs"]
    called.clear()
    monkeypatch.setattr(ml, "COLD_NUMPY_SAMPLES", 10 ** 9)
    monkeypatch.setattr(ml, "is_ready", lambda dispatcher, args: True)  # in the cache: the kernels
    angles_and_distances(geometry, s.position, s.quaternion)
    assert called == ["angles", "pairs"]


def test_reference_forces_equal_one_pinocchio_call_per_sample(setup):
    _, kin, traj, t, s = setup
    force = reference_forces(kin, traj, t, samples=s)
    twist = np.hstack([s.linear_velocity, s.angular_velocity])
    accel = np.hstack([s.linear_acceleration, s.angular_acceleration])
    wrench = kin.platform_wrenches(s.position, s.quaternion, twist, accel)  # one RNEA per sample
    jac = kin.leg_jacobian_many(s.position, s.quaternion)
    expected = np.linalg.solve(np.swapaxes(jac, 1, 2), wrench[:, :, None])[:, :, 0]
    # leg forces ~1e3-1e4 N through J^-T (condition ~10): rounding ~1e-11 N
    assert np.abs(force - expected).max() < 1e-8


def test_reference_forces_are_computed_once_and_only_when_read(monkeypatch):
    calls = []
    real = refs_mod.reference_forces

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr("stewart.scenario.plan.reference_forces", counting)
    scenario = load_scenario(scenarios_dir() / "heave_sine.toml").with_overrides(duration_s=0.5)
    plan = prepare(scenario, ["afsmc"])  # reads no reference force
    assert calls == [] and plan.references.has_force
    f = plan.references.force
    assert calls == [1] and f.shape == plan.references.length.shape and not f.flags.writeable
    assert plan.references.force is f and plan.references.head(3).force.shape == (3, 6)
    assert calls == [1]
    plan = prepare(scenario, ["afsmc", "cascade"])  # cascade reads them: computed in prepare
    assert calls == [1, 1]
