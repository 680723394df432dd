"""The co-simulation loop: six controller channels, six valve-cylinder legs, one MuJoCo model.

Rates: the physics step h = model.opt.timestep; the control period is a whole multiple of h
(checked). Per physics step the coupling is staggered (Gauss-Seidel, hydraulics.md 5.3):

    1. ctrl = F_n (leg forces from the pressures at t_n, minus the Stribeck excess at v_n)
    2. mj_step                                   -> x_{n+1}, v_{n+1}
    3. hydraulics over [t_n, t_{n+1}] with v_{n+1} -> pressures and F_{n+1}

Coulomb friction sits in the slide joints' frictionloss (a MuJoCo constraint); the hydraulics
kernel adds the Stribeck excess and the viscous friction b v to the leg force, explicitly from
v_{n+1} (HydraulicParams.viscous_friction = "explicit"; the old "joint_damping" puts b into the
slide joints' damping, which implicitfast integrates implicitly).

Loop timing (docs/loop_timing.md): the measurement is sampled at the control instant t_k and the
command u_k computed from it is applied at t_k + tau (tau = control_latency_s, default one control
period: the controller computes between sampling and output). tau is a whole multiple m of the
physics step h (refused otherwise): u_k drives the physics steps that start at t_k + tau and later,
until u_{k+1} takes over. Before the first command arrives the valves get the hold command (the
spool bias of the hold point). tau = 0 is the loop without delay (bit-identical to before the
latency existed).

Only this module (with its set-up and events, stewart.sim.run_setup, and the compiled loop it
dispatches to, stewart.sim.fast_loop) touches MjData during a run.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time

import mujoco
import numpy as np

from stewart.core.errors import ConfigError, SimulationError
from stewart.physics import mechanism_forces
from stewart.physics.cushion import CushionParams
from stewart.physics.hose import HoseParams
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.hydraulics import HydraulicLegs
from stewart.physics.kinematics import PlatformKinematics
from stewart.physics.oil import OilParams
from stewart.physics.supply import SupplyParams
from stewart.physics.valve import ValveParams
from stewart.sim import plant_effects
from stewart.sim.disturbances import Disturbances
from stewart.sim.friction_stability import check_explicit_friction
from stewart.sim.references import LegReferences, control_times, leg_references
from stewart.sim.result import SimulationResult
from stewart.sim.run_setup import (
    _apply_events,
    _bad_command_message,
    _interrupted_message,
    _non_finite_message,
    _Run,
    _setup,
    _warning_message,
    equilibrium_leg_forces,
)
from stewart.sim.sensors import measure
from stewart.sim.timing import latency_steps, steps_per_control

LOOPS = ("auto", "reference", "fast")
__all__ = ["LOOPS", "equilibrium_leg_forces", "simulate", "slide_joint_damping"]


def slide_joint_damping(hydraulics: HydraulicParams) -> float:
    """MuJoCo damping [N s/m] of the slide joints for the true plant: 0 when the viscous seal
    friction is in the leg force (viscous_friction = "explicit", the default: MuJoCo's implicit
    damping under-damps the heave mode at 2 ms, docs/hydraulics.md 9.3), else b."""
    if hydraulics.viscous_friction == "explicit":
        return 0.0
    return hydraulics.viscous_friction_n_s_per_m


def _has_compute(controller) -> bool:
    """Whether a controller implements the unchecked `compute` (controllers.base.Controller)."""
    from controllers.base import Controller

    return isinstance(controller, Controller) and type(controller).compute is not Controller.compute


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
    references: LegReferences | None = None,
    hold_forces_n=None,
    progress=None,
    should_stop=None,
    control_latency_s: float | None = None,
    valve: ValveParams | None = None,
    oil: OilParams | None = None,
    supply: SupplyParams | None = None,
    cushion: CushionParams | None = None,
    hose: HoseParams | None = None,
    oil_temperature=None,
    loop: str = "auto",
    audit=None,
    series_sink=None,
) -> SimulationResult:
    """Run the closed loop for `duration_s` [s] and return the recorded time series.

    platform: a loaded `stewart.physics.platform_model.Platform`; trajectory: a pose trajectory
    (`stewart.motion`); controller: a `controllers.Controller` with 6 channels whose `dt` equals
    the control period; hydraulics: the TRUE plant's parameters (the controller holds its own
    nominal model); references: the leg references of this trajectory at the control instants
    (`stewart.sim.references.leg_references`), computed here when not given; hold_forces_n (6,)
    [N]: the static leg forces at the start pose, computed here when not given. The run works on its
    own copy of the model, so runs on one platform may overlap (threads). Raises SimulationError
    (with `.partial`) when the run fails.
    should_stop: a callable checked once per control step; when it returns True the run stops
    there and returns the rows so far with status "interrupted".

    control_latency_s [s]: time from sampling to applying a command, a whole multiple of the physics
    step, >= 0; None = one control period (the scenario default); 0 = no delay. valve, oil, supply:
    the true plant's optional servo-valve, oil and shared-supply models (stewart.physics.valve,
    .oil, .supply; docs/hydraulics.md section 8); None = the ideal ones (bit-identical to a run
    without them). cushion: end-stop cushions (stewart.physics.cushion); None = the plain stop.
    hose: a line per chamber between valve and cylinder (stewart.physics.hose; its resistance and
    inertance from the oil of oil_temperature, a stewart.physics.oil_temperature.OilTemperature,
    default VG 46 at 40 degC; the hydraulics are expected already at that temperature,
    OilTemperature.apply); None = the valve on the chambers.
    The platform's own joint effects (platform.joint_effects, from load_platform) are applied
    too: what MuJoCo's joints cannot carry is applied by stewart.physics.mechanism_forces.

    loop: "auto" (default) runs the compiled loop (stewart.sim.fast_loop) when every part has a
    compiled form (the controller's `compiled_step()`, see controllers.base.CompiledStep) and the
    readable Python loop below otherwise; "reference" forces the Python loop, "fast" the compiled
    one (ConfigError naming what has no compiled form). Both give the same series (tests/test_fast_loop.py).
    With the compiled loop, should_stop is checked at every event and every max(1, rows // 100)
    control rows instead of every row (progress is reported at the same rows as here).

    audit: a stewart.sim.energy_audit.EnergyAudit observing every physics step (energy and oil
    volume balance); it needs the readable loop ("auto" runs it; "fast" is refused).

    series_sink: an observer of the recorded series while it is recorded (stewart.output.npz_stream
    writes timeseries.npz meanwhile): `begin(result)` before the first row, with a result whose
    arrays are the recorder's buffers (every row, filled as the run goes), then, with the compiled
    loop, `rows_done(stop)` after each segment once rows [0, stop) are final.
    """
    if loop not in LOOPS:
        raise ConfigError(f"loop = {loop!r} is out of range; valid: {', '.join(LOOPS)}")
    if audit is not None:
        if loop == "fast":
            raise ConfigError("an energy audit observes every physics step in Python: use loop = "
                              "'auto' or 'reference' with audit")
        loop = "reference"
    if not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s) and duration_s > 0):
        raise ConfigError(f"duration_s must be a finite number > 0 [s], got {duration_s!r}")
    hydraulics = hydraulics or HydraulicParams()
    disturbances = disturbances or Disturbances()
    model = platform.model
    physics_dt = float(model.opt.timestep)
    control_dt = physics_dt if control_dt_s is None else float(control_dt_s)
    substeps = steps_per_control(physics_dt, control_dt)
    delay = latency_steps(physics_dt, control_dt if control_latency_s is None else control_latency_s)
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

    if references is None:
        kinematics = kinematics or PlatformKinematics.from_platform(platform)
        references = leg_references(kinematics, trajectory, control_times(duration_s, control_dt))
    refs = references
    n_rows = len(control_times(duration_s, control_dt))
    if len(refs.t) < n_rows or (n_rows > 1 and abs(refs.control_dt - control_dt) > 1e-12):
        raise ConfigError(
            f"references have {len(refs.t)} rows at {refs.control_dt:g} s, the run needs {n_rows} "
            f"at {control_dt:g} s; compute them with control_times(duration_s, control_dt_s)"
        )
    if len(refs.t) != n_rows:
        refs = refs.head(n_rows)

    if not np.array_equal(np.asarray(platform.actuator_ids), np.arange(6)) or model.nu != 6:
        raise ConfigError("the model's actuators must be the six leg forces, in leg order")
    # This run's own model (a copy costs ~1 ms): the true plant's seal friction goes into the
    # slide joints (Coulomb: frictionloss, a constraint; viscous: in the leg force from the
    # hydraulics kernel, or as joint damping integrated implicitly with the old
    # viscous_friction = "joint_damping") and payload changes into the payload body, without
    # touching the caller's model.
    own = dataclasses.replace(platform, model=copy.copy(model))
    slide_v = np.asarray(platform.slide_dof_adr)
    own.model.dof_damping[slide_v] = slide_joint_damping(hydraulics)
    own.model.dof_frictionloss[slide_v] = hydraulics.coulomb_friction_n
    check_explicit_friction(own, hydraulics)  # h b / m < 2 (stewart.sim.friction_stability)
    legs = plant_effects.make_legs(hydraulics, valve=valve, oil=oil, supply=supply, hose=hose,
                                   oil_temperature=oil_temperature)
    mechanism = plant_effects.mechanism_constants(own, hydraulics, cushion)
    return _run(own, controller, refs, substeps, legs, disturbances, seed, progress, hold_forces_n,
                delay, should_stop, loop, mechanism=mechanism, cushion=cushion, audit=audit,
                series_sink=series_sink)


def _reference_rows(r: _Run, progress, should_stop):
    """The readable loop: one Python iteration per control row. Returns (complete_rows, error,
    interrupted): rows with state AND command recorded, the failure message or None, the
    interruption message or None."""
    model, data, controller, rec, legs = r.model, r.data, r.controller, r.rec, r.legs
    t, n_rows, substeps, delay, lag, split = r.t, r.n_rows, r.substeps, r.delay, r.lag, r.split
    slide_q, slide_v, ctrl_force, u_hold = r.slide_q, r.slide_v, r.ctrl_force, r.u_hold
    # Built-in controllers: the unchecked law (this loop guarantees shapes and finiteness).
    step = controller.compute if _has_compute(controller) else controller.update
    wants_pressures = bool(getattr(controller, "uses_pressures", False))
    # Controllers that declare `uses_reference_forces` get f_ref= (the plan's inverse dynamics).
    wants_forces = bool(getattr(controller, "uses_reference_forces", False))
    if wants_forces and r.refs.force is None:
        raise ConfigError(f"controller {controller.name!r} needs the reference leg forces; pass "
                          "references with force (stewart.sim.references.reference_forces)")
    has_estimates = bool(controller.estimates())
    s_cfg, s_noise, s_state = r.sensor_cfg, r.sensor_noise, r.sensor_state
    i_p1, i_p2 = r.pressure_columns
    u = np.zeros(6)
    computed = rec.u
    ref_len, ref_rate, ref_acc = r.refs.length, r.refs.rate, r.refs.acceleration
    mj_step = mujoco.mj_step
    advance = legs.advance_from_joints
    qpos, qvel, state = data.qpos, data.qvel, legs.state
    readout = plant_effects.pressure_readout(legs)  # the controllers' p1, p2 (hoses: a choice)
    mech, qfrc, mech_step = r.mechanism, r.qfrc, mechanism_forces.mechanism_forces_into
    warning_stats, warnings_before = r.warning_stats, r.warnings_before
    audit = getattr(r, "audit", None)
    row = 0
    complete_rows = 0  # rows with state AND command recorded
    error = None
    report_every = r.report_every
    interrupted = None
    try:
        for row in range(n_rows):
            tk = t[row]
            if should_stop is not None and should_stop():
                interrupted = _interrupted_message(tk)
                break
            # Events, aligned to control instants.
            _apply_events(r, tk)

            # Record the true state at t_k ...
            if not rec.record(row, data, r.n_connect, state, ctrl_force, slide_q, slide_v,
                              r.retracted, r.free_q, legs):
                raise SimulationError(_non_finite_message(tk))
            rec.record_sensors(row, data)
            # ... what the sensors make of it (stewart.sim.sensors) ...
            x_meas, v_meas, p1_meas, p2_meas = measure(row, s_cfg, s_noise, rec.pos, rec.vel, readout[:, i_p1],
                                                       readout[:, i_p2], s_state)
            rec.pos_meas[row] = x_meas
            rec.vel_meas[row] = v_meas
            # ... and the command computed from that.
            extra = {}
            if wants_pressures:
                extra["p1"], extra["p2"] = p1_meas, p2_meas
            if wants_forces:
                extra["f_ref"] = r.refs.force[row]
            u = step(tk, ref_len[row], ref_rate[row], ref_acc[row], x_meas, v_meas, **extra)
            u = np.ascontiguousarray(u, dtype=float)
            if u.shape != (6,) or not np.isfinite(u).all():
                raise SimulationError(_bad_command_message(controller, u, tk))
            rec.u[row] = u
            if has_estimates:
                rec.record_estimates(row, controller.estimates())
            complete_rows = row + 1

            if row == n_rows - 1:
                break
            # Physics at the fast rate: MuJoCo, then the legs with the new joint state, driven by
            # the command that has arrived at the valves (the latency).
            if delay == 0:
                for _ in range(substeps):
                    mj_step(model, data)
                    advance(qpos, qvel, slide_q, slide_v, u, ctrl_force)
                    if audit is not None:
                        audit.after_step()
                    if mech is not None:
                        mech_step(qpos, qvel, qfrc, mech)
            else:
                k = row - lag
                u_late = computed[k - 1] if k >= 1 else u_hold
                u_now = computed[k] if k >= 0 else u_hold
                for i in range(substeps):
                    mj_step(model, data)
                    advance(qpos, qvel, slide_q, slide_v, u_late if i < split else u_now, ctrl_force)
                    if audit is not None:
                        audit.after_step()
                    if mech is not None:
                        mech_step(qpos, qvel, qfrc, mech)

            if sum(w.number for w in warning_stats) > warnings_before:
                raise SimulationError(_warning_message(r, t[row + 1]))
            if progress is not None and row % report_every == 0:
                progress(row, n_rows)
    except SimulationError as exc:
        error = str(exc)
    return complete_rows, error, interrupted


def _sensor_layout(model: mujoco.MjModel) -> dict:
    """{sensor name: [first column, columns]} of MuJoCo's sensordata (the recorded `sensordata`)."""
    out = {}
    for i in range(model.nsensor):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SENSOR, i) or f"sensor{i}"
        out[name] = [int(model.sensor_adr[i]), int(model.sensor_dim[i])]
    return out


def _run(platform, controller, refs: LegReferences, substeps: int, legs: HydraulicLegs, disturbances,
         seed, progress, hold_forces_n=None, delay: int = 0, should_stop=None,
         loop: str = "reference", mechanism=None, cushion=None, audit=None, series_sink=None) -> SimulationResult:
    """The loop of `simulate` (arguments validated there); one row per control instant refs.t.
    delay: physics steps between sampling and applying a command (the latency)."""
    r = _setup(platform, controller, refs, substeps, legs, disturbances, seed, hold_forces_n, delay,
               mechanism)
    r.audit = audit
    if audit is not None:
        audit.start(r)
    fast = None
    if loop != "reference":
        from stewart.sim import fast_loop

        r.loop = loop
        fast, why = fast_loop.prepare(r)
        if fast is None and loop == "fast":
            raise ConfigError(f"loop = 'fast' is not available for this run: {why}")
    if series_sink is not None:  # the recorder's buffers, rows final as the loop passes them
        series_sink.begin(_result(r, cushion, "ok", None, 0.0))
    r.background.wait()  # the noise and the recorder's pages (run_setup._Background)
    wall_start = time.perf_counter()
    if fast is not None:
        complete_rows, error, interrupted = fast_loop.run_rows(r, fast, progress, should_stop,
                                                               series_sink)
    else:
        complete_rows, error, interrupted = _reference_rows(r, progress, should_stop)
    wall = time.perf_counter() - wall_start
    if progress is not None:
        progress(r.n_rows, r.n_rows)
    result = _result(r, cushion, "ok" if error is None else "failed", error, wall)
    if interrupted is not None and error is None:
        return dataclasses.replace(result.truncated(complete_rows), status="interrupted", error=interrupted)
    if error is not None:
        # Keep every complete row recorded before the failure.
        partial = result.truncated(complete_rows)
        raise SimulationError(error, partial=partial)
    return result


def _result(r: _Run, cushion, status: str, error: str | None, wall_s: float) -> SimulationResult:
    """The run's SimulationResult over the recorder's buffers (all rows)."""
    rec, refs, legs, platform = r.rec, r.refs, r.legs, r.platform
    return SimulationResult(
        t=r.t,
        ref=refs.length,
        ref_vel=refs.rate,
        pos=rec.pos,
        vel=rec.vel,
        u=rec.u,
        spool=rec.spool,
        p1=rec.p1,
        p2=rec.p2,
        force=rec.force,
        pose_ref=refs.pose,
        pose=rec.pose,
        qpos=rec.qpos,
        qvel=rec.qvel,
        closure_error=rec.closure,
        supply_pressure=rec.supply_pressure,
        return_pressure=rec.return_pressure,
        cavitation_volume=rec.cavitation_volume,
        pos_measured=None if r.sensor.ideal else rec.pos_meas,
        vel_measured=None if r.sensor.ideal else rec.vel_meas,
        sensordata=rec.sensordata if rec.sensordata.shape[1] else None,
        sensors=_sensor_layout(r.model),
        estimates=rec.estimates,
        physics_dt=r.physics_dt,
        control_dt=r.control_dt,
        controller=r.controller.name,
        status=status,
        error=error,
        wall_time_s=wall_s,
        plant_models=tuple(name for name, opt in (("valve", legs.valve), ("oil", legs.oil),
                                                  ("supply", legs.supply),
                                                  ("joints", platform.joint_effects),
                                                  ("cushion", cushion),
                                                  ("hose", getattr(legs, "hose", None)))
                           if opt is not None),
    )
