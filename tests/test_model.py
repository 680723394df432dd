"""The MJCF model: census, names, settings, home keyframe, stepping, overrides, Platform helpers."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from stewart.core.errors import ConfigError
from stewart.physics.platform_model import DEFAULT_MODEL_PATH, load_platform

ROOT = Path(__file__).resolve().parents[1]
MECHANISM = ROOT / "models" / "stewart_platform.xml"


@pytest.fixture(scope="module")
def platform():
    return load_platform()


def _warnings(data) -> dict[str, int]:
    return {mujoco.mjtWarning(i).name: int(w.number) for i, w in enumerate(data.warning) if w.number}


def test_census(platform):
    m = platform.model
    # 12 leg bodies + base + platform + payload + world; 6 x (2 hinges + 1 slide) + 1 free joint;
    # sites: 6 base + 6 top + 6 rod ends + platform_imu + payload_com.
    census = dict(nq=m.nq, nv=m.nv, nu=m.nu, neq=m.neq, nsite=m.nsite, nbody=m.nbody,
                  njnt=m.njnt, nkey=m.nkey, ncam=m.ncam)
    assert census == dict(nq=25, nv=24, nu=6, neq=6, nsite=57, nbody=16, njnt=19, nkey=1, ncam=3)
    assert [m.camera(i).name for i in range(m.ncam)] == ["overview", "tracking", "side"]


def test_mechanism_file_compiles_alone():
    m = mujoco.MjModel.from_xml_path(str(MECHANISM))
    assert (m.nq, m.nu, m.neq) == (25, 6, 6)


def test_every_element_is_named_uniquely(platform):
    m = platform.model
    kinds = {
        "body": (m.nbody, mujoco.mjtObj.mjOBJ_BODY),
        "joint": (m.njnt, mujoco.mjtObj.mjOBJ_JOINT),
        "geom": (m.ngeom, mujoco.mjtObj.mjOBJ_GEOM),
        "site": (m.nsite, mujoco.mjtObj.mjOBJ_SITE),
        "actuator": (m.nu, mujoco.mjtObj.mjOBJ_ACTUATOR),
        "equality": (m.neq, mujoco.mjtObj.mjOBJ_EQUALITY),
        "camera": (m.ncam, mujoco.mjtObj.mjOBJ_CAMERA),
        "light": (m.nlight, mujoco.mjtObj.mjOBJ_LIGHT),
        "exclude": (m.nexclude, mujoco.mjtObj.mjOBJ_EXCLUDE),
    }
    for kind, (n, obj) in kinds.items():
        names = [mujoco.mj_id2name(m, obj, i) for i in range(n)]
        assert all(names), f"unnamed {kind}: {names}"
        assert len(set(names)) == n, f"duplicate {kind} names"


def test_solver_settings(platform):
    m = platform.model
    assert m.opt.timestep == 5e-4
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    for i in platform.equality_ids:
        # Nearly hard closures (docs/loop_closure.md): tau = 2 x timestep, damping ratio 0.5.
        np.testing.assert_array_equal(m.eq_solref[i], [2 * m.opt.timestep, 0.5])
        np.testing.assert_array_equal(m.eq_solimp[i][:3], [0.9999, 0.9999, 0.001])
    # Actuators: motors on the slides, gear 1, unlimited ctrl.
    assert not m.actuator_ctrllimited.any()
    np.testing.assert_array_equal(m.actuator_gear[:, 0], 1.0)
    # No leg part, the base or the platform can collide with another mechanism part.
    mech = [g for g in range(m.ngeom) if m.geom(g).name != "floor"]
    for g in mech:
        name = m.geom(g).name
        if not name.endswith("_collision"):
            assert m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0, name


def test_geometry_matches_reference(platform):
    # hydraulics.md 3.2: radii 1.2 / 0.8 m (to the 4 decimals of the B and P tables),
    # neutral height 1.1 m above the base-joint plane, retracted 1.099 m, stroke 0.5 m.
    np.testing.assert_allclose(np.linalg.norm(platform.base_points[:, :2], axis=1), 1.2, atol=1e-4)
    np.testing.assert_allclose(np.linalg.norm(platform.top_points[:, :2], axis=1), 0.8, atol=1e-4)
    np.testing.assert_allclose(platform.home_position[2] - platform.base_points[:, 2], 1.1, atol=0)
    assert platform.retracted_length_m == 1.099 and platform.stroke_m == 0.5
    assert platform.moving_mass_kg == pytest.approx(1500.0, rel=1e-12)


def test_platform_inertia_about_overall_com(platform):
    # hydraulics.md 3.2: overall CoM 0.30 m above the top-joint plane, Ixx = Iyy = 285, Izz = 480.
    m = platform.model
    d = mujoco.MjData(m)
    platform.reset_home(d)
    bodies = [platform.platform_body_id, m.body("payload").id]
    mass = sum(m.body_mass[b] for b in bodies)
    com = sum(m.body_mass[b] * d.xipos[b] for b in bodies) / mass
    total = np.zeros((3, 3))
    for b in bodies:
        r = d.xipos[b] - com
        rot = d.ximat[b].reshape(3, 3)
        total += rot @ np.diag(m.body_inertia[b]) @ rot.T + m.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
    assert com[2] - platform.home_position[2] == pytest.approx(0.30, abs=1e-12)
    np.testing.assert_allclose(np.diag(total), [285.0, 285.0, 480.0], rtol=1e-9)


def test_home_keyframe_closes_loops_and_matches_ik(platform):
    m = platform.model
    d = mujoco.MjData(m)
    key = m.key("home").id
    mujoco.mj_resetDataKeyframe(m, d, key)
    mujoco.mj_forward(m, d)
    assert platform.closure_error(d) < 1e-9
    # The stored keyframe is the IK of the platform body's XML pose (15 decimals written).
    np.testing.assert_allclose(m.key_qpos[key], platform.home_qpos, rtol=0, atol=1e-12)
    np.testing.assert_allclose(platform.leg_lengths(d), platform.retracted_length_m
                               + d.qpos[platform.slide_qpos_adr], rtol=0, atol=1e-12)


def test_keyframe_script_is_up_to_date():
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "make_home_keyframe.py"), "--check"],
                         capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stdout + out.stderr


def test_hold_home_for_one_second_without_warnings():
    # Constant slide forces = the static forces of the keyframe. Coulomb friction is switched off
    # so that it cannot hide a wrong hold force: a 1 % error in the heave force (~150 N) against
    # the 6 x 2000 N s/m leg damping (~0.66 projected) would drift ~2 cm in 1 s, while the expected
    # drift is only the static sag of the loop closures (measured 1.1e-8 m, closure 7e-9 m, since
    # the nearly hard closures of docs/loop_closure.md; tens of micrometres before).
    platform = load_platform(slide_frictionloss_n=0.0)
    m = platform.model
    d = mujoco.MjData(m)
    platform.reset_home(d)
    closure = 0.0
    for _ in range(round(1.0 / m.opt.timestep)):
        mujoco.mj_step(m, d)
        closure = max(closure, platform.closure_error(d))
    assert _warnings(d) == {}
    assert np.all(np.isfinite(d.qpos))
    drift = np.linalg.norm(platform.platform_pose(d)[:3] - platform.home_position)
    assert drift < 1e-6, drift
    assert closure < 5e-6, closure  # issue 10.1's closure target


def test_step_under_noise_without_warnings(platform):
    # menagerie habit: step under random actuation, fail on any warning or non-finite state.
    m = platform.model
    d = mujoco.MjData(m)
    platform.reset_home(d)
    rng = np.random.default_rng(0)
    for _ in range(2000):
        d.ctrl[:] = platform.home_leg_forces_n * (1 + 0.05 * rng.standard_normal(6))
        mujoco.mj_step(m, d)
    assert _warnings(d) == {}
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
    mujoco.mj_kinematics(m, d)
    assert platform.closure_error(d) < 1e-4


def test_leg_readers_agree_with_mujoco_sites(platform):
    m = platform.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    pose = platform.home_pose.copy()
    pose[:3] += [0.03, -0.02, 0.05]
    quat = np.empty(4)
    mujoco.mju_axisAngle2Quat(quat, np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8]), 0.07)
    pose[3:] = quat
    twist = rng.standard_normal(6) * [0.2, 0.2, 0.2, 0.3, 0.3, 0.3]
    platform.assemble(d, pose, twist)
    lengths = np.linalg.norm(d.site_xpos[platform.top_site_ids] - d.site_xpos[platform.base_site_ids], axis=1)
    np.testing.assert_allclose(platform.leg_lengths(d), lengths, rtol=0, atol=1e-14)
    np.testing.assert_allclose(platform.platform_pose(d), pose, rtol=0, atol=1e-15)
    # MuJoCo's own site velocities (mj_objectVelocity, world axes) give the leg rates e . v_top.
    e = (d.site_xpos[platform.top_site_ids] - d.site_xpos[platform.base_site_ids]) / lengths[:, None]
    vel = np.zeros(6)
    rates = np.empty(6)
    ends_match = []
    for k in range(6):
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, platform.top_site_ids[k], vel, 0)
        rates[k] = e[k] @ vel[3:]
        v_top = vel[3:].copy()
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, platform.rod_end_site_ids[k], vel, 0)
        ends_match.append(np.linalg.norm(vel[3:] - v_top))
    np.testing.assert_allclose(platform.leg_velocities(d), rates, rtol=0, atol=1e-13)
    np.testing.assert_allclose(platform.platform_twist(d), twist, rtol=0, atol=1e-14)
    # assemble() set the joint velocities consistently: rod ends move with the platform sites.
    assert max(ends_match) < 1e-12
    assert platform.closure_error(d) < 1e-12


def test_overrides_are_applied():
    base = load_platform()
    p = load_platform(payload_mass_kg=1800.0, payload_com_m=[0.05, 0.0, 0.40],
                      timestep_s=2e-4, slide_damping_n_s_per_m=3000.0, slide_frictionloss_n=0.0)
    m = p.model
    payload = m.body("payload").id
    assert p.moving_mass_kg == pytest.approx(1500.0 + 600.0)
    # Inertia scaled with the mass when not given.
    np.testing.assert_allclose(m.body_inertia[payload], base.model.body_inertia[payload] * 1.5)
    np.testing.assert_allclose(m.body_pos[payload], [0.05, 0.0, 0.40])
    assert m.opt.timestep == 2e-4
    np.testing.assert_allclose(m.eq_solref[p.equality_ids, 0], 4e-4)
    np.testing.assert_allclose(m.dof_damping[p.slide_dof_adr], 3000.0)
    np.testing.assert_allclose(m.dof_frictionloss[p.slide_dof_adr], 0.0)
    # More payload, more hold force; the pose and the keyframe qpos are unchanged.
    assert np.all(p.home_leg_forces_n > base.home_leg_forces_n)
    np.testing.assert_allclose(m.key_ctrl[0], p.home_leg_forces_n)
    np.testing.assert_allclose(p.home_qpos, base.home_qpos, atol=1e-15)
    full_inertia = np.array([[200.0, 5.0, 0.0], [5.0, 210.0, 0.0], [0.0, 0.0, 350.0]])
    full = load_platform(payload_inertia_kg_m2=full_inertia)
    # MuJoCo diagonalises a full inertia: its principal moments are the eigenvalues.
    np.testing.assert_allclose(np.sort(full.model.body_inertia[payload]),
                               np.linalg.eigvalsh(full_inertia), rtol=1e-9)


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        (dict(payload_mass_kg=-1.0), "payload_mass_kg"),
        (dict(payload_mass_kg="heavy"), "payload_mass_kg"),
        (dict(payload_com_m=[0.0, 0.3]), "payload_com_m"),
        (dict(payload_inertia_kg_m2=[1.0, 1.0, 5.0]), "rigid body"),
        (dict(payload_inertia_kg_m2=[[1, 2, 0], [0, 1, 0], [0, 0, 1]]), "symmetric"),
        (dict(timestep_s=0.0), "timestep_s"),
        (dict(timestep_s=0.01), "timestep_s"),
        (dict(slide_damping_n_s_per_m=-5.0), "slide_damping"),
        (dict(slide_frictionloss_n=float("nan")), "slide_frictionloss"),
    ],
)
def test_bad_overrides_raise_config_error(kwargs, fragment):
    with pytest.raises(ConfigError, match=fragment):
        load_platform(**kwargs)


def test_missing_file_and_broken_convention(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_platform(tmp_path / "nope.xml")
    # A barrel moved away from its base site breaks the single-geometry rule.
    text = MECHANISM.read_text().replace('name="leg3_barrel" pos="-0.4104 1.1276 0"',
                                         'name="leg3_barrel" pos="-0.4 1.1276 0"')
    bad = tmp_path / "bad.xml"
    bad.write_text(text)
    with pytest.raises(ConfigError, match="leg3_barrel must sit at site leg3_base"):
        load_platform(bad)
    # A hand-edited (stale) keyframe is refused.
    text = MECHANISM.read_text().replace('qpos="0 0 0.249788', 'qpos="0 0 0.259788', 1)
    stale = tmp_path / "stale.xml"
    stale.write_text(text)
    with pytest.raises(ConfigError, match="make_home_keyframe"):
        load_platform(stale)


def test_default_path_is_the_scene():
    assert DEFAULT_MODEL_PATH == ROOT / "models" / "scene.xml"
