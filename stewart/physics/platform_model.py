"""The MuJoCo model of the platform: loading with overrides, indices, geometry and assembly.

`load_platform` compiles ``models/scene.xml`` (or another MJCF that follows the same naming and
leg conventions, see ``docs/model.md``), applies overrides through `mujoco.MjSpec` and returns a
`Platform`: the `MjModel`, the geometry read from the model's sites, the indices the simulation
needs, and helpers that read leg lengths, leg rates, the platform pose and the loop-closure
residual from an `MjData`, and that assemble a closed configuration for a platform pose.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from stewart.assets import model_path
from stewart.core.errors import ConfigError
from stewart.physics import joint_effects as joints
from stewart.physics.joint_effects import JointEffects
from stewart.physics.platform import N_LEGS, Platform, _readonly

__all__ = ["DEFAULT_MODEL_PATH", "N_LEGS", "Platform", "load_platform"]

DEFAULT_MODEL_PATH = model_path("scene.xml")
CUE_SITE = "cue_reference"  # the site of the accelerometer and gyro that record the motion felt

# Tolerances of the structural checks on the leg chain [m] / [-]: the XML writes numbers with
# 4-6 decimals, a convention break is a far larger mismatch.
_GEOM_TOL = 1e-9
# Stored home keyframe vs inverse kinematics [m or rad]: the script writes 15 significant digits.
_KEY_TOL = 1e-9


# --------------------------------------------------------------------- loading
def _as_vec(value, n: int, name: str, fix: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be {n} numbers, got {value!r}; {fix}") from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be {n} finite numbers, got {value!r}; {fix}")
    return arr


def _positive(value, name: str, fix: str, *, allow_zero: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a number, got {value!r}; {fix}") from None
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        kind = "non-negative" if allow_zero else "positive"
        raise ConfigError(f"{name} must be {kind} and finite, got {value!r}; {fix}")
    return v


def _payload_inertia(value) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(diag (3,), None) or (None, full (6,) ixx iyy izz ixy ixz iyz) from (3,) or (3, 3)."""
    fix = "give 3 principal moments or a symmetric positive-definite 3x3 matrix [kg m^2]"
    arr = np.asarray(value, dtype=float)
    if arr.shape == (3,):
        full = np.diag(arr)
    elif arr.shape == (3, 3):
        full = arr
    else:
        raise ConfigError(f"payload_inertia_kg_m2 has shape {arr.shape}; {fix}")
    if not np.all(np.isfinite(full)) or not np.allclose(full, full.T, rtol=0, atol=1e-9 * np.abs(full).max()):
        raise ConfigError(f"payload_inertia_kg_m2 must be finite and symmetric; {fix}")
    ev = np.linalg.eigvalsh(full)
    # A rigid body's principal moments obey the triangle inequality I1 + I2 >= I3.
    if ev[0] <= 0 or ev[0] + ev[1] < ev[2] * (1 - 1e-9):
        raise ConfigError(
            f"payload_inertia_kg_m2 principal moments {ev} are not those of a rigid body "
            f"(positive, I1 + I2 >= I3); {fix}"
        )
    if arr.shape == (3,):
        return arr, None
    return None, np.array([full[0, 0], full[1, 1], full[2, 2], full[0, 1], full[0, 2], full[1, 2]])


def _apply_overrides(spec: mujoco.MjSpec, *, payload_mass_kg, payload_com_m, payload_inertia_kg_m2,
                     timestep_s, slide_damping_n_s_per_m, slide_frictionloss_n, reference_point_m=None) -> None:
    if reference_point_m is not None:  # the cueing's reference point: where the felt motion is sensed
        site = spec.site(CUE_SITE)
        if site is None:
            raise ConfigError(f"reference_point_m needs a site named {CUE_SITE!r} on the platform body "
                              "(models/stewart_platform.xml); add it to this model")
        site.pos = _as_vec(reference_point_m, 3, "reference_point_m", "give the pilot's head in the platform frame [m]")
    if any(v is not None for v in (payload_mass_kg, payload_com_m, payload_inertia_kg_m2)):
        payload = spec.body("payload")
        if payload is None:
            raise ConfigError("payload overrides need a body named 'payload' in the model")
        old_mass = float(payload.mass)
        if payload_mass_kg is not None:
            mass = _positive(payload_mass_kg, "payload_mass_kg", "give the payload mass in kg")
            payload.mass = mass
            if payload_inertia_kg_m2 is None:
                # Same shape of body, scaled: inertia proportional to mass.
                payload.inertia = np.asarray(payload.inertia) * (mass / old_mass)
        if payload_com_m is not None:
            com = _as_vec(payload_com_m, 3, "payload_com_m",
                          "give the payload CoM in the platform frame [m]")
            # The payload body frame is at its CoM; the drawn block moves with it.
            payload.pos = com
            payload.ipos = np.zeros(3)
        if payload_inertia_kg_m2 is not None:
            diag, full = _payload_inertia(payload_inertia_kg_m2)
            if diag is not None:
                payload.inertia = diag
                payload.iquat = [1.0, 0.0, 0.0, 0.0]
                payload.fullinertia = [np.nan, 0, 0, 0, 0, 0]
            else:
                payload.fullinertia = full
                payload.inertia = np.zeros(3)  # MjSpec: a zero diagonal means "not given"
        payload.explicitinertial = True

    if timestep_s is not None:
        dt = _positive(timestep_s, "timestep_s", "give the physics step in seconds, e.g. 5e-4")
        if dt > 2e-3:
            raise ConfigError(
                f"timestep_s = {dt} s is too coarse for the hydraulic coupling; use <= 2e-3 s "
                "(hydraulics.md 5.3 recommends 5e-4 s)"
            )
        dt_model = float(spec.option.timestep)
        spec.option.timestep = dt
        # Keep the loop closure as stiff as MuJoCo allows at every step: time constant 2 x timestep
        # (the smallest that refsafe lets through), damping ratio and solimp as in the model; with
        # the shipped 0.5 that is b = 1 / dt, k = 1 / dt^2 (docs/loop_closure.md). A direct
        # (negative) solref is a stiffness and a damping per unit violation, kept in the same
        # proportion to the step: k ~ 1 / dt^2, b ~ 1 / dt.
        for eq in spec.equalities:
            ref = np.array(eq.solref, dtype=float)
            if ref[0] > 0:
                ref[0] = 2.0 * dt
            else:
                ref[0] *= (dt_model / dt) ** 2
                ref[1] *= dt_model / dt
            eq.solref = ref

    for k in range(1, N_LEGS + 1):
        joint = spec.joint(f"leg{k}_slide")
        if slide_damping_n_s_per_m is not None:
            c = _positive(slide_damping_n_s_per_m, "slide_damping_n_s_per_m",
                          "give the viscous leg friction in N s/m (>= 0)", allow_zero=True)
            damping = np.array(joint.damping, dtype=float)
            damping[0] = c
            joint.damping = damping
        if slide_frictionloss_n is not None:
            joint.frictionloss = _positive(slide_frictionloss_n, "slide_frictionloss_n",
                                           "give the Coulomb leg friction in N (>= 0)",
                                           allow_zero=True)


def _id(model: mujoco.MjModel, objtype: mujoco.mjtObj, name: str) -> int:
    i = mujoco.mj_name2id(model, objtype, name)
    if i < 0:
        raise ConfigError(
            f"the model has no {objtype.name.removeprefix('mjOBJ_').lower()} named {name!r}; "
            "use an MJCF that follows the naming of models/stewart_platform.xml"
        )
    return i


def _check(cond: bool, what: str) -> None:
    if not cond:
        raise ConfigError(f"leg convention broken: {what}; see docs/model.md (leg chain)")


def load_platform(
    path: str | Path | None = None,
    *,
    payload_mass_kg: float | None = None,
    payload_com_m=None,
    payload_inertia_kg_m2=None,
    timestep_s: float | None = None,
    slide_damping_n_s_per_m: float | None = None,
    slide_frictionloss_n: float | None = None,
    reference_point_m=None,
    **joint_effects,
) -> Platform:
    """Compile the platform model and read its geometry and indices.

    path: MJCF file (default models/scene.xml). Overrides (applied with MjSpec before compiling):
    payload_mass_kg [kg] (inertia scaled with it unless given); payload_com_m (3,) payload CoM in
    the platform frame [m]; payload_inertia_kg_m2 (3,) principal moments or (3, 3) about the
    payload CoM [kg m^2]; timestep_s [s] (loop-closure time constant kept at 2 x timestep);
    slide_damping_n_s_per_m [N s/m] and slide_frictionloss_n [N] for all six slides;
    reference_point_m (3,) [m, platform frame]: moves the site `cue_reference` (the accelerometer and
    gyro of the motion felt, stewart.cueing) there.
    joint_effects: the fields of stewart.physics.joint_effects.JointEffects (universal and
    spherical joint friction, axial play, mount stiffness and damping; all 0 = ideal joints, the
    model exactly as the file has it). A mount (play or stiffness) adds one slide `legK_mount`
    per leg and drops the file's home keyframe (its qpos no longer fits).
    Raises ConfigError for a missing file, a bad override or a model that breaks the conventions,
    and when the stored home keyframe no longer matches the inverse kinematics.
    """
    path = DEFAULT_MODEL_PATH if path is None else Path(path)
    if not path.is_file():
        raise ConfigError(f"model file {path} does not exist; give the path of an MJCF file")
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # MuJoCo raises ValueError with the parser message
        raise ConfigError(f"cannot parse {path}: {exc}") from exc
    try:
        effects = JointEffects.from_dict(joint_effects)
    except ConfigError as exc:
        raise ConfigError(f"load_platform: {exc}", key=exc.key) from None
    _apply_overrides(
        spec,
        payload_mass_kg=payload_mass_kg,
        payload_com_m=payload_com_m,
        payload_inertia_kg_m2=payload_inertia_kg_m2,
        timestep_s=timestep_s,
        slide_damping_n_s_per_m=slide_damping_n_s_per_m,
        slide_frictionloss_n=slide_frictionloss_n,
        reference_point_m=reference_point_m,
    )
    joints.apply_to_spec(spec, effects, N_LEGS)
    if effects.has_mount:
        for key in list(spec.keys):
            spec.delete(key)
    try:
        model = spec.compile()
    except Exception as exc:
        raise ConfigError(f"cannot compile {path} with these overrides: {exc}") from exc
    return _build_platform(model, path, None if effects.is_ideal else effects)


def _build_platform(model: mujoco.MjModel, path: Path, effects: JointEffects | None = None) -> Platform:
    O = mujoco.mjtObj
    legs = range(1, N_LEGS + 1)
    base_sites = np.array([_id(model, O.mjOBJ_SITE, f"leg{k}_base") for k in legs])
    top_sites = np.array([_id(model, O.mjOBJ_SITE, f"leg{k}_top") for k in legs])
    rod_sites = np.array([_id(model, O.mjOBJ_SITE, f"leg{k}_rod_end") for k in legs])
    slides = [_id(model, O.mjOBJ_JOINT, f"leg{k}_slide") for k in legs]
    hinges = [[_id(model, O.mjOBJ_JOINT, f"leg{k}_u{j}") for j in (1, 2)] for k in legs]
    actuators = np.array([_id(model, O.mjOBJ_ACTUATOR, f"leg{k}_force") for k in legs])
    equalities = np.array([_id(model, O.mjOBJ_EQUALITY, f"leg{k}_connect") for k in legs])
    has_mount = effects is not None and effects.has_mount
    mounts = [_id(model, O.mjOBJ_JOINT, joints.MOUNT_JOINT.format(k=k)) for k in legs] if has_mount else []
    platform_id = _id(model, O.mjOBJ_BODY, "platform")
    free_id = _id(model, O.mjOBJ_JOINT, "platform_free")
    _check(model.jnt_type[free_id] == mujoco.mjtJoint.mjJNT_FREE
           and model.jnt_bodyid[free_id] == platform_id, "platform_free must be the platform's free joint")

    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)  # base is static: its sites are fixed in the world
    base_points = data.site_xpos[base_sites].copy()
    top_points = np.empty((N_LEGS, 3))
    barrel_rot0 = np.empty((N_LEGS, 3, 3))
    retracted = np.empty(N_LEGS)
    strokes = np.empty(N_LEGS)
    for i, k in enumerate(legs):
        _check(model.site_bodyid[top_sites[i]] == platform_id, f"leg{k}_top must be on the platform")
        top_points[i] = model.site_pos[top_sites[i]]
        u1, u2 = hinges[i]
        barrel = model.jnt_bodyid[u1]
        rod = model.jnt_bodyid[slides[i]]
        _check(model.body_dofnum[barrel] == 2 + has_mount and model.jnt_bodyid[u2] == barrel
               and model.jnt_type[u1] == mujoco.mjtJoint.mjJNT_HINGE
               and model.jnt_type[u2] == mujoco.mjtJoint.mjJNT_HINGE,
               f"leg{k}_u1 and leg{k}_u2 must be the two hinges of the barrel")
        _check(np.allclose(model.jnt_axis[u1], [1, 0, 0]) and np.allclose(model.jnt_axis[u2], [0, 1, 0])
               and np.allclose(model.jnt_pos[[u1, u2]], 0, atol=_GEOM_TOL),
               f"leg{k} hinges must be about the barrel's x then y axes, at its origin")
        _check(model.body_parentid[rod] == barrel and model.body_dofnum[rod] == 1
               and model.jnt_type[slides[i]] == mujoco.mjtJoint.mjJNT_SLIDE
               and np.allclose(model.jnt_axis[slides[i]], [0, 0, 1]),
               f"leg{k}_rod must be the barrel's child on a slide along the barrel z axis")
        _check(np.allclose(model.body_pos[rod][:2], 0, atol=_GEOM_TOL)
               and np.allclose(model.body_quat[rod], [1, 0, 0, 0])
               and model.site_bodyid[rod_sites[i]] == rod
               and np.allclose(model.site_pos[rod_sites[i]], 0, atol=_GEOM_TOL),
               f"leg{k}_rod frame must lie on the barrel z axis with leg{k}_rod_end at its origin")
        _check(np.allclose(data.xpos[barrel], base_points[i], atol=_GEOM_TOL),
               f"leg{k}_barrel must sit at site leg{k}_base")
        _check(model.jnt_range[slides[i], 0] == 0 and model.jnt_limited[slides[i]],
               f"leg{k}_slide range must start at 0 (full retraction)")
        retracted[i] = model.body_pos[rod][2]
        strokes[i] = model.jnt_range[slides[i], 1]
        barrel_rot0[i] = data.xmat[barrel].reshape(3, 3)  # hinge angles are 0 at qpos0
        _check(model.eq_type[equalities[i]] == mujoco.mjtEq.mjEQ_CONNECT
               and model.eq_objtype[equalities[i]] == O.mjOBJ_SITE
               and {model.eq_obj1id[equalities[i]], model.eq_obj2id[equalities[i]]}
               == {rod_sites[i], top_sites[i]},
               f"leg{k}_connect must connect sites leg{k}_rod_end and leg{k}_top")
        _check(model.actuator_trnid[actuators[i], 0] == slides[i],
               f"leg{k}_force must act on leg{k}_slide")
    _check(np.ptp(retracted) < _GEOM_TOL and np.ptp(strokes) < _GEOM_TOL,
           "all legs must have the same retracted length and stroke")

    fa, fd = int(model.jnt_qposadr[free_id]), int(model.jnt_dofadr[free_id])
    home_position = model.qpos0[fa : fa + 3].copy()
    home_quat = model.qpos0[fa + 3 : fa + 7].copy()
    platform = Platform(
        model=model,
        path=path,
        base_points=_readonly(base_points),
        top_points=_readonly(top_points),
        retracted_length_m=float(retracted[0]),
        stroke_m=float(strokes[0]),
        home_position=_readonly(home_position),
        home_quaternion=_readonly(home_quat),
        home_qpos=_readonly(model.qpos0),  # replaced below by the assembled configuration
        home_leg_forces_n=_readonly(np.zeros(N_LEGS)),
        slide_qpos_adr=_readonly(model.jnt_qposadr[slides]).astype(int),
        slide_dof_adr=_readonly(model.jnt_dofadr[slides]).astype(int),
        hinge_qpos_adr=_readonly(model.jnt_qposadr[np.array(hinges)]).astype(int),
        hinge_dof_adr=_readonly(model.jnt_dofadr[np.array(hinges)]).astype(int),
        actuator_ids=actuators,
        equality_ids=equalities,
        base_site_ids=base_sites,
        top_site_ids=top_sites,
        rod_end_site_ids=rod_sites,
        platform_body_id=int(platform_id),
        free_qpos_adr=fa,
        free_dof_adr=fd,
        _barrel_rot0=_readonly(barrel_rot0),
        joint_effects=effects,
        mount_qpos_adr=_readonly(model.jnt_qposadr[mounts]).astype(int) if has_mount else None,
        mount_dof_adr=_readonly(model.jnt_dofadr[mounts]).astype(int) if has_mount else None,
    )
    for arr in (platform.slide_qpos_adr, platform.slide_dof_adr, platform.hinge_qpos_adr,
                platform.hinge_dof_adr, actuators, equalities, base_sites, top_sites, rod_sites,
                *((platform.mount_qpos_adr, platform.mount_dof_adr) if has_mount else ())):
        arr.setflags(write=False)

    platform.assemble(data, np.concatenate([home_position, home_quat]))
    home_qpos = data.qpos.copy()
    forces = platform.static_leg_forces(data)
    object.__setattr__(platform, "home_qpos", _readonly(home_qpos))
    object.__setattr__(platform, "home_leg_forces_n", _readonly(forces))

    key = mujoco.mj_name2id(model, O.mjOBJ_KEY, "home")
    if key >= 0:
        stored = model.key_qpos[key]
        if np.max(np.abs(stored - home_qpos)) > _KEY_TOL:
            raise ConfigError(
                f"the home keyframe of {path} does not match the inverse kinematics of the "
                f"platform pose (max difference {np.max(np.abs(stored - home_qpos)):.3g}); "
                "run scripts/make_home_keyframe.py"
            )
        # The hold forces depend on the (possibly overridden) masses: keep the keyframe consistent.
        model.key_ctrl[key, actuators] = forces
    return platform
