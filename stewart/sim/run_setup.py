"""A run's state, set up once for both loops (the readable one in stewart.sim.loop, the compiled
one in stewart.sim.fast_loop): the assembled start pose and hold forces, the legs at their hold
point, the sensor model and its noise, the recorder, the event lists and the latency split; the
disturbance events both loops apply at control instants; the failure messages both give."""

from __future__ import annotations

import threading

import mujoco
import numpy as np

from stewart.core.errors import ConfigError, SimulationError
from stewart.physics import mechanism_forces
from stewart.physics.hydraulics import HydraulicLegs
from stewart.sim.recorder import Recorder
from stewart.sim.references import LegReferences
from stewart.sim.sensors import N_NOISE, PRESSURE_COLUMNS, draw_noise, new_state

# MuJoCo warnings that mean the simulation can no longer be trusted.
_FATAL_WARNINGS = (
    mujoco.mjtWarning.mjWARN_INERTIA,
    mujoco.mjtWarning.mjWARN_CNSTRFULL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)


def equilibrium_leg_forces(platform, data: mujoco.MjData) -> np.ndarray:
    """Leg forces [N] (6,) holding the platform still at data's configuration (qvel set to 0):
    the constrained statics of the whole chain, leg weights included (Platform.static_leg_forces)."""
    data.qvel[:] = 0.0
    force = platform.static_leg_forces(data)
    data.ctrl[:] = force
    mujoco.mj_forward(platform.model, data)
    return force


def _add_payload_mass(model: mujoco.MjModel, body_id: int, added_mass_kg: float) -> None:
    """Add mass [kg] at a body's centre of mass; its inertia scales with the mass (same shape)."""
    mass = model.body_mass[body_id]
    new_mass = mass + added_mass_kg
    if new_mass <= 0:
        raise SimulationError(f"payload change of {added_mass_kg} kg leaves a mass of {new_mass} kg <= 0")
    model.body_inertia[body_id] *= new_mass / mass
    model.body_mass[body_id] = new_mass


class _Background:
    """A run's sensor noise (draw_noise's numbers) and the first touch of its recorder's buffers, on
    another thread while the set-up goes on (numpy fills and writes without the GIL; a 40 s run's
    noise takes ~0.04 s, its ~100 MB of fresh pages 0.02-0.13 s on the 2-core VM). `wait()` before
    the first row: it re-raises what the thread raised."""

    def __init__(self, sensor, rng: np.random.Generator, n_rows: int, rec: Recorder):
        self.noise = np.empty((n_rows, N_NOISE)) if sensor.noisy else draw_noise(sensor, rng, n_rows)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._work, args=(sensor, rng, n_rows, rec), daemon=True,
                                        name="stewart-run-setup")
        self._thread.start()

    def _work(self, sensor, rng, n_rows, rec) -> None:
        try:
            if sensor.noisy:
                draw_noise(sensor, rng, n_rows, out=self.noise)
            rec.touch()
        except BaseException as exc:  # re-raised by wait(), in the run's thread
            self._error = exc

    def wait(self) -> None:
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        if self._error is not None:
            raise self._error


class _Run:
    """Everything a run's loop needs, set up once (shared by the reference loop here and the
    compiled loop of stewart.sim.fast_loop)."""


def _setup(platform, controller, refs: LegReferences, substeps: int, legs: HydraulicLegs, disturbances,
           seed, hold_forces_n=None, delay: int = 0, mechanism=None) -> _Run:
    """Initial state (assembly, hold point, hold forces), controller reset, recorder, event lists."""
    r = _Run()
    r.platform = platform
    r.model = model = platform.model
    r.physics_dt = float(model.opt.timestep)
    r.substeps = substeps
    r.control_dt = r.physics_dt * substeps
    r.refs = refs
    r.t = refs.t
    r.n_rows = len(r.t)
    r.slide_q = np.ascontiguousarray(platform.slide_qpos_adr, dtype=np.int64)
    r.slide_v = np.ascontiguousarray(platform.slide_dof_adr, dtype=np.int64)
    # The recorder and the whole run's sensor noise (stewart.sim.sensors: the same numbers for both
    # loops and for every controller of a scenario), prepared on another thread meanwhile.
    r.rec = Recorder(r.n_rows, 6, model.nq, model.nv, model.nsensordata)
    r.sensor = disturbances.sensor
    r.rng = np.random.default_rng(seed)
    r.background = _Background(r.sensor, r.rng, r.n_rows, r.rec)
    r.sensor_noise = r.background.noise
    r.data = data = mujoco.MjData(model)
    platform.assemble(data, refs.pose[0])
    if hold_forces_n is None:
        static_force = equilibrium_leg_forces(platform, data)
    else:
        static_force = np.array(hold_forces_n, dtype=float)
        data.ctrl[:] = static_force

    r.retracted = platform.retracted_length_m
    r.legs = legs
    hydraulics = legs.params
    x0 = data.qpos[r.slide_q].copy()
    v0 = data.qvel[r.slide_v].copy()
    u_hold = legs.set_hold(x0, static_force)  # applied until the first command arrives
    legs.prepare(r.physics_dt)
    r.ctrl_force = data.ctrl  # the hydraulics kernel writes the next leg forces [N] straight here
    r.ctrl_force[:] = legs.applied_force(v0)
    # Explicit mechanism forces (spherical friction, mount spring, cushions) into qfrc_applied,
    # like the leg forces from the state at the start of the next step; None: none is on.
    r.mechanism = mechanism
    r.qfrc = data.qfrc_applied
    if r.mechanism is not None:
        mechanism_forces.mechanism_forces_into(data.qpos, data.qvel, r.qfrc, r.mechanism)
    r.controller = controller
    controller.reset()
    r.disturbances = disturbances
    r.sensor_cfg = r.sensor.config(r.control_dt)
    r.sensor_state = new_state(6)
    r.pressure_columns = PRESSURE_COLUMNS
    r.n_connect = int(np.sum(model.eq_type == mujoco.mjtEq.mjEQ_CONNECT))

    r.free_q = platform.free_qpos_adr
    r.body = platform.platform_body_id
    r.payload_changes = sorted(disturbances.payload_changes, key=lambda p: p.time_s)
    r.payload_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "payload")
    if r.payload_changes and r.payload_body < 0:
        raise ConfigError("payload changes need a body named 'payload' in the model")
    r.supply_nominal = hydraulics.supply_pressure_pa
    r.has_supply_changes = bool(disturbances.supply_changes)
    r.has_wrenches = bool(disturbances.wrenches)
    r.warning_stats = [data.warning[w] for w in _FATAL_WARNINGS]
    r.warnings_before = sum(w.number for w in r.warning_stats)
    # Latency of `delay` physics steps = `lag` whole control periods plus `split` steps: during the
    # control period that starts at row k, the first `split` steps apply u_{k-lag-1}, the rest
    # u_{k-lag} (rows < 0: the hold command). The computed commands are kept in rec.u.
    r.delay = delay
    r.lag, r.split = divmod(delay, substeps)
    r.u_hold = np.ascontiguousarray(u_hold, dtype=float)
    r.report_every = max(1, r.n_rows // 100)
    return r


def _apply_events(r: _Run, tk: float) -> None:
    """The disturbance events at control instant tk: payload changes due by then, the supply
    pressure, the wrench on the platform (both loops call this; the compiled one only at the rows
    where something can change)."""
    while r.payload_changes and r.payload_changes[0].time_s <= tk + 1e-12:
        change = r.payload_changes.pop(0)
        _add_payload_mass(r.model, r.payload_body, change.added_mass_kg)  # this run's own model
    if r.has_supply_changes:
        r.legs.set_supply_pressure(r.disturbances.supply_pressure_at(tk, r.supply_nominal))
    if r.has_wrenches:
        wrench = r.disturbances.wrench_at(tk)
        r.data.xfrc_applied[r.body, :] = 0.0 if wrench is None else wrench


def _warning_message(r: _Run, t_next: float) -> str:
    names = [mujoco.mjtWarning(w).name for w, st in zip(_FATAL_WARNINGS, r.warning_stats) if st.number > 0]
    return (f"MuJoCo warning {', '.join(names)} at t = {t_next:.4f} s "
            "(the physics diverged or the model is inconsistent)")


def _non_finite_message(tk: float) -> str:
    return f"non-finite state at t = {tk:.4f} s (the simulation diverged)"


def _bad_command_message(controller, u, tk: float) -> str:
    return (f"controller {controller.name!r} returned a non-finite or mis-shaped command "
            f"{u!r} at t = {tk:.4f} s")


def _interrupted_message(tk: float) -> str:
    return f"interrupted at t = {tk:.4f} s (by a signal); the data up to there are kept"
