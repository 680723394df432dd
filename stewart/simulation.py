"""The co-simulation loop: six controller channels, six valve-cylinder legs, one MuJoCo model.

Rates: the physics step h = model.opt.timestep; the control period is a whole multiple of h
(checked). Per physics step the coupling is staggered (Gauss-Seidel, hydraulics.md 5.3):

    1. ctrl = F_n (leg forces from the pressures at t_n, minus the Stribeck excess at v_n)
    2. mj_step                                   -> x_{n+1}, v_{n+1}
    3. hydraulics over [t_n, t_{n+1}] with v_{n+1} -> pressures and F_{n+1}

Viscous friction sits in the slide joints' damping (integrated implicitly by implicitfast) and
Coulomb friction in their frictionloss; the hydraulics adds only the Stribeck excess.

Only this module touches MjData during a run.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from stewart.disturbances import Disturbances
from stewart.errors import ConfigError, SimulationError
from stewart.hydraulic_params import HydraulicParams
from stewart.hydraulics import HydraulicLegs
from stewart.kinematics import PlatformKinematics
from stewart.result import SimulationResult

# MuJoCo warnings that mean the simulation can no longer be trusted.
_FATAL_WARNINGS = (
    mujoco.mjtWarning.mjWARN_INERTIA,
    mujoco.mjtWarning.mjWARN_CNSTRFULL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)


@dataclass(frozen=True)
class LegReferences:
    """Leg references at the control instants: length [m], rate [m/s], acceleration [m/s^2], (N, 6);
    and the pose reference (N, 7) (position, quaternion wxyz)."""

    t: np.ndarray
    length: np.ndarray
    rate: np.ndarray
    acceleration: np.ndarray
    pose: np.ndarray


def control_steps(physics_dt: float, control_dt: float) -> int:
    """Physics steps per control period; refuses a period that is not a whole multiple."""
    if not (math.isfinite(control_dt) and control_dt > 0):
        raise ConfigError(f"control period must be a finite number > 0 [s], got {control_dt!r}")
    ratio = control_dt / physics_dt
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ConfigError(
            f"control period {control_dt:g} s is not a whole multiple of the physics timestep "
            f"{physics_dt:g} s; use e.g. {max(1, n) * physics_dt:g} s"
        )
    return n


def leg_references(kinematics: PlatformKinematics, trajectory, t: np.ndarray, platform) -> LegReferences:
    """Sample the pose trajectory at times t [s] and map it to leg references by Pinocchio IK.

    Refuses (ReachabilityError) a trajectory that needs a leg outside its stroke."""
    samples = trajectory.sample(t)
    twist = np.hstack([samples.linear_velocity, samples.angular_velocity])
    accel = np.hstack([samples.linear_acceleration, samples.angular_acceleration])
    length, rate, acceleration = kinematics.leg_references(
        samples.position, samples.quaternion, twist, accel
    )
    kinematics.check_reachable(t, length)
    pose = np.hstack([samples.position, samples.quaternion])
    return LegReferences(t=t, length=length, rate=rate, acceleration=acceleration, pose=pose)


def equilibrium_leg_forces(platform, data: mujoco.MjData) -> np.ndarray:
    """Leg forces [N] (6,) holding the platform still at data's configuration (qvel set to 0):
    the constrained statics of the whole chain, leg weights included (Platform.static_leg_forces)."""
    data.qvel[:] = 0.0
    force = platform.static_leg_forces(data)
    data.ctrl[:] = force
    mujoco.mj_forward(platform.model, data)
    return force


def _scale_body_mass(model: mujoco.MjModel, body_id: int, added_mass_kg: float) -> None:
    """Add mass [kg] at a body's centre of mass; its inertia scales with the mass (same shape)."""
    mass = model.body_mass[body_id]
    new_mass = mass + added_mass_kg
    if new_mass <= 0:
        raise SimulationError(f"payload change of {added_mass_kg} kg leaves a mass of {new_mass} kg <= 0")
    model.body_inertia[body_id] *= new_mass / mass
    model.body_mass[body_id] = new_mass


def simulate(
    platform,
    trajectory,
    controller,
    *,
    duration_s: float,
    hydraulics: HydraulicParams | None = None,
    control_dt_s: float | None = None,
    disturbances: Disturbances | None = None,
    seed: int = 0,
    kinematics: PlatformKinematics | None = None,
    progress=None,
) -> SimulationResult:
    """Run the closed loop for `duration_s` [s] and return the recorded time series.

    platform: a loaded `stewart.platform_model.Platform`; trajectory: a pose trajectory
    (`stewart.trajectory`); controller: a `controllers.Controller` with 6 channels whose `dt` equals
    the control period; hydraulics: the TRUE plant's parameters (the controller holds its own
    nominal model). Raises SimulationError (with `.partial`) when the run fails.
    """
    if not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s) and duration_s > 0):
        raise ConfigError(f"duration_s must be a finite number > 0 [s], got {duration_s!r}")
    hydraulics = hydraulics or HydraulicParams()
    disturbances = disturbances or Disturbances()
    model = platform.model
    physics_dt = float(model.opt.timestep)
    control_dt = physics_dt if control_dt_s is None else float(control_dt_s)
    substeps = control_steps(physics_dt, control_dt)
    if abs(controller.dt - control_dt) > 1e-12:
        raise ConfigError(
            f"controller dt {controller.dt:g} s differs from the control period {control_dt:g} s; "
            "build the controller with dt equal to the control period"
        )
    if controller.n_channels != 6:
        raise ConfigError(f"the platform needs a 6-channel controller, got {controller.n_channels}")
    if abs(hydraulics.stroke_m - platform.stroke_m) > 1e-9:
        raise ConfigError(
            f"hydraulic stroke {hydraulics.stroke_m} m differs from the model's slide range "
            f"{platform.stroke_m} m; load the platform with the same stroke"
        )

    kinematics = kinematics or PlatformKinematics.from_platform(platform)
    n_rows = int(math.floor(duration_s / control_dt + 1e-9)) + 1
    t = np.arange(n_rows) * control_dt
    refs = leg_references(kinematics, trajectory, t, platform)

    data = mujoco.MjData(model)
    platform.assemble(data, refs.pose[0])
    static_force = equilibrium_leg_forces(platform, data)

    slide_q = np.asarray(platform.slide_qpos_adr)
    slide_v = np.asarray(platform.slide_dof_adr)
    retracted = platform.retracted_length_m
    legs = HydraulicLegs(hydraulics, n_legs=6)
    x = data.qpos[slide_q].copy()
    v = data.qvel[slide_v].copy()
    legs.set_hold(x, static_force)
    legs.prepare(physics_dt)
    force = legs.chamber_force() - legs.stribeck_excess(v)
    controller.reset()
    rng = np.random.default_rng(seed)

    nq, nv = model.nq, model.nv
    rec = {
        name: np.full((n_rows, 6), np.nan)
        for name in ("pos", "vel", "u", "spool", "p1", "p2", "force")
    }
    rec_pose = np.full((n_rows, 7), np.nan)
    rec_qpos = np.full((n_rows, nq), np.nan)
    rec_qvel = np.full((n_rows, nv), np.nan)
    rec_closure = np.full(n_rows, np.nan)
    estimates: dict[str, np.ndarray] = {}

    free_q = platform.free_qpos_adr
    body = platform.platform_body_id
    payload_changes = sorted(disturbances.payload_changes, key=lambda p: p.time_s)
    payload_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "payload")
    if payload_changes and payload_body < 0:
        raise ConfigError("payload changes need a body named 'payload' in the model")
    supply_nominal = hydraulics.supply_pressure_pa
    has_supply_changes = bool(disturbances.supply_changes)
    has_wrenches = bool(disturbances.wrenches)
    warnings_before = [data.warning[w].number for w in _FATAL_WARNINGS]
    u = np.zeros(6)
    mass_changes: list[tuple[int, float]] = []
    wall_start = time.perf_counter()
    row = 0
    error = None
    report_every = max(1, n_rows // 100)
    try:
        for row in range(n_rows):
            tk = t[row]
            # Events, aligned to control instants.
            while payload_changes and payload_changes[0].time_s <= tk + 1e-12:
                change = payload_changes.pop(0)
                _scale_body_mass(model, payload_body, change.added_mass_kg)
                mass_changes.append((payload_body, change.added_mass_kg))
            if has_supply_changes:
                legs.set_supply_pressure(disturbances.supply_pressure_at(tk, supply_nominal))
            if has_wrenches:
                wrench = disturbances.wrench_at(tk)
                data.xfrc_applied[body, :] = 0.0 if wrench is None else wrench

            # Sensors and control.
            x_true = data.qpos[slide_q] + retracted
            v_true = data.qvel[slide_v]
            x_meas, v_meas = disturbances.sensor.measure(rng, x_true, v_true)
            state = legs.state
            if controller.uses_pressures:
                u = controller.update(
                    tk, refs.length[row], refs.rate[row], refs.acceleration[row], x_meas, v_meas,
                    p1=state[:, 0].copy(), p2=state[:, 1].copy(),
                )
            else:
                u = controller.update(
                    tk, refs.length[row], refs.rate[row], refs.acceleration[row], x_meas, v_meas
                )
            if not np.all(np.isfinite(u)):
                raise SimulationError(f"controller {controller.name!r} returned a non-finite command at t = {tk:.4f} s")

            # Record the state at t_k with the command computed from it.
            rec["pos"][row] = x_true
            rec["vel"][row] = v_true
            rec["u"][row] = u
            rec["spool"][row] = state[:, 2]
            rec["p1"][row] = state[:, 0]
            rec["p2"][row] = state[:, 1]
            rec["force"][row] = force
            rec_pose[row] = data.qpos[free_q : free_q + 7]
            rec_qpos[row] = data.qpos
            rec_qvel[row] = data.qvel
            rec_closure[row] = platform.closure_error(data)
            for key, value in controller.estimates().items():
                if key not in estimates:
                    estimates[key] = np.full((n_rows, 6), np.nan)
                estimates[key][row] = value

            if row == n_rows - 1:
                break
            # Physics at the fast rate.
            for _ in range(substeps):
                data.ctrl[:] = force
                mujoco.mj_step(model, data)
                x[:] = data.qpos[slide_q]
                v[:] = data.qvel[slide_v]
                legs.advance_into(x, v, u, force)

            if not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(legs.state))):
                raise SimulationError(f"non-finite state at t = {t[row + 1]:.4f} s")
            for w, before in zip(_FATAL_WARNINGS, warnings_before):
                if data.warning[w].number > before:
                    raise SimulationError(
                        f"MuJoCo warning {mujoco.mjtWarning(w).name} at t = {t[row + 1]:.4f} s "
                        "(the physics diverged or the model is inconsistent)"
                    )
            if progress is not None and row % report_every == 0:
                progress(row, n_rows)
    except SimulationError as exc:
        error = str(exc)
    finally:
        # The model is shared between runs: undo payload changes made during this one.
        for body_id, dm in reversed(mass_changes):
            _scale_body_mass(model, body_id, -dm)
    wall = time.perf_counter() - wall_start
    if progress is not None:
        progress(n_rows, n_rows)

    result = SimulationResult(
        t=t,
        ref=refs.length,
        ref_vel=refs.rate,
        pos=rec["pos"],
        vel=rec["vel"],
        u=rec["u"],
        spool=rec["spool"],
        p1=rec["p1"],
        p2=rec["p2"],
        force=rec["force"],
        pose_ref=refs.pose,
        pose=rec_pose,
        qpos=rec_qpos,
        qvel=rec_qvel,
        closure_error=rec_closure,
        estimates=estimates,
        physics_dt=physics_dt,
        control_dt=control_dt,
        controller=controller.name,
        status="ok" if error is None else "failed",
        error=error,
        wall_time_s=wall,
    )
    if error is not None:
        # Keep every row recorded before the failure (row `row` was recorded completely).
        partial = result.truncated(row + 1)
        raise SimulationError(error, partial=partial)
    return result
