"""A run plan: everything a scenario's runs need, computed and checked once, before any simulation.

    plan = prepare(scenario, controllers=["afsmc", "pff"])   # every check; ScenarioError names file + key
    ctrl = plan.controller("afsmc")                          # six fresh channels for one run

The plan holds the loaded model, the trajectory, the leg references over the whole run (Pinocchio,
reachability checked), the hold forces at the start pose, the controllers' nominal leg plant and a
controller factory. Every run of a comparison (and every draw of a sweep that keeps the trajectory)
shares the same references.
"""

from __future__ import annotations

from collections.abc import Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from controllers import HydraulicLeg, NominalPlant, ParameterError, make_controller
from stewart.core.errors import ConfigError, ReachabilityError, ScenarioError
from stewart.cueing.spec import CueingSetup, build_cueing, parse_cueing
from stewart.motion import from_dict as trajectory_from_dict
from stewart.physics.joint_effects import check_platform_stability
from stewart.physics.kinematics import PlatformKinematics, pose_from_array
from stewart.physics.mechanical_limits import (
    JointGeometry,
    angles_and_distances,
    check_mechanical_limits,
)
from stewart.physics.platform_model import Platform, load_platform
from stewart.scenario.feasibility import check_hold_point, check_payload_changes
from stewart.scenario.schema import DEFAULT_SINGLE_CHANNEL_DT_S, Scenario
from stewart.sim.leg_control import leg_defaults, nominal_hydraulic_leg, nominal_leg_plant
from stewart.sim.loop import equilibrium_leg_forces, simulate
from stewart.sim.references import LegReferences, control_times, leg_references, reference_forces
from stewart.sim.timing import check_control_period, latency_steps

__all__ = ["RunPlan", "prepare"]


@dataclass(frozen=True, eq=False)
class RunPlan:
    """What the runs of one scenario share. Platform-kind fields are None for the single channel.

    control_dt_s [s]; references: leg references at the control instants, with the reference leg
    forces of the NOMINAL platform; hold_forces_n (6,) [N] static leg forces at the start pose of
    the TRUE model (where the run starts; never given to a controller); nominal_hold_forces_n (6,)
    [N] those of the nominal platform ([nominal_platform]); nominal_plant: the controllers' model
    of one leg (NOMINAL hydraulics, the nominal static load, the derived lag); nominal_leg: the
    controllers' nominal hydraulic leg (controllers.HydraulicLeg: nominal hydraulics, modal masses
    of the nominal payload); model_info: keyword arguments of load_platform (stored in the report
    for the video).
    """

    scenario: Scenario
    control_dt_s: float
    platform: Platform | None = None
    trajectory: object | None = None
    kinematics: PlatformKinematics | None = None
    references: LegReferences | None = None
    hold_forces_n: np.ndarray | None = None
    nominal_plant: NominalPlant | None = None
    model_info: dict = field(default_factory=dict)
    nominal_leg: HydraulicLeg | None = None
    # {controller name: {parameter: value}} from a parameter file (`--params`, `stewart tune`),
    # over the scenario's own [controller.params].
    param_overrides: dict = field(default_factory=dict)
    control_latency_s: float | None = None
    mechanical_extremes: dict = field(default_factory=dict)  # worst joint angles [rad], clearance [m]
    nominal_hold_forces_n: np.ndarray | None = None
    cueing: CueingSetup | None = None  # [cueing]: the spec, the platform's limits (the trajectory is `trajectory`)

    def controller_params(self, name: str) -> dict:
        """The scenario's [controller.params] for its own controller (none for the others), with
        the parameter file's values for `name` over them."""
        spec = self.scenario.controller
        own = dict(spec.params) if name == spec.name else {}
        return {**own, **dict(self.param_overrides.get(name, {}))}

    def controller(self, name: str, params: dict | None = None):
        """Fresh controller channels named `name` with `params` over its leg defaults (platform) or
        the paper's nominal plant (single channel); ScenarioError naming the key on bad values."""
        scenario = self.scenario
        params = self.controller_params(name) if params is None else dict(params)
        try:
            if self.platform is None:
                return make_controller(name, 1, self.control_dt_s, plant=NominalPlant.paper(), **params)
            platform = self.platform
            plant = self.nominal_plant
            lag_rate = params.pop("lag_rate", None)  # [1/s] of the nominal leg model (a plan key)
            if lag_rate is not None:
                plant = nominal_leg_plant(scenario.nominal_hydraulics,
                                          float(np.mean(self.nominal_hold_forces_n)), lag_rate)
            mid = platform.retracted_length_m + 0.5 * platform.stroke_m
            merged = {**leg_defaults(name, plant, mid, platform.stroke_m, leg=self.nominal_leg), **params}
            return make_controller(name, 6, self.control_dt_s, plant=plant, **merged)
        except (ParameterError, ConfigError, TypeError) as exc:
            key = "controller.params" if params else "controller"
            raise ScenarioError(str(exc), path=scenario.path, key=key) from None


    def simulate(self, controller, *, duration_s: float | None = None, disturbances=None, progress=None,
                 should_stop=None, loop: str = "auto", series_sink=None):
        """One run of `controller` on this plan's TRUE plant: the one place a plan becomes a
        stewart.sim.loop.simulate call, so that every command (run, compare, sweep, tune, freqresp,
        qualify, omct, the stability battery) simulates the same plant: the scenario's hydraulics
        and every plant model ([valve] [oil] [supply] [cushion] [hose] [oil_temperature]), the control
        latency, the disturbances and seed, the plan's references and hold forces.

        duration_s [s]: the scenario's when None; disturbances: the scenario's when None; loop:
        simulate's ("auto", "fast", "reference"); series_sink: simulate's (the series written while
        it is recorded, stewart.output.npz_stream)."""
        sc = self.scenario
        return simulate(
            self.platform, self.trajectory, controller,
            duration_s=sc.duration_s if duration_s is None else duration_s,
            hydraulics=sc.hydraulics, control_dt_s=self.control_dt_s,
            disturbances=sc.disturbances if disturbances is None else disturbances, seed=sc.seed,
            references=self.references, hold_forces_n=self.hold_forces_n,
            progress=progress, should_stop=should_stop, control_latency_s=self.control_latency_s,
            valve=sc.valve, oil=sc.oil, supply=sc.supply, cushion=sc.cushion, hose=sc.hose,
            oil_temperature=sc.oil_temperature, loop=loop, series_sink=series_sink)


def _platform_kwargs(scenario: Scenario) -> dict:
    kwargs = dict(scenario.platform)
    if scenario.physics_dt_s is not None:
        kwargs["timestep_s"] = scenario.physics_dt_s
    if scenario.cueing is not None:  # the accelerometer and gyro of the motion felt sit there
        kwargs["reference_point_m"] = [float(v) for v in scenario.cueing["reference_point_m"]]
    return kwargs


# [platform] keys that describe the payload: the TRUE plant's. The controllers' model takes the
# [nominal_platform] table's instead (the model's own payload where it says nothing).
_PAYLOAD_KEYS = ("payload_mass_kg", "payload_com_m", "payload_inertia_kg_m2")


def _nominal_kwargs(scenario: Scenario, kwargs: dict) -> dict:
    """load_platform's keyword arguments of the NOMINAL platform: the true ones without the payload,
    with [nominal_platform]'s payload."""
    out = {k: v for k, v in kwargs.items() if k not in _PAYLOAD_KEYS}
    if scenario is not None:  # None: the model's own payload (benchmarks/bench_loop.py)
        out.update(dict(scenario.nominal_platform))
    return out


def _with_reference_forces(scenario, kwargs, platform, kinematics, trajectory, references, samples=None):
    """(references with the reference leg forces, modal masses (6,) [kg], rod mass [kg], static leg
    forces (6,) [N]) of the NOMINAL platform: RNEA along the reference (stewart.sim.references.
    reference_forces), the legs' static share and the static forces at the start pose from MuJoCo
    statics of the nominal model. The forces are computed on first read of `references.force`
    (`_check_controllers` reads them when a controller of the plan uses them), so a plan of
    controllers that do not read them does not pay for them."""
    nominal_kwargs = _nominal_kwargs(scenario, kwargs)
    if nominal_kwargs == kwargs:
        nominal, nkin = platform, kinematics
    else:
        try:
            nominal = load_platform(**nominal_kwargs)
        except ConfigError as exc:
            raise ScenarioError(str(exc), path=scenario.path, key="nominal_platform") from None
        nkin = PlatformKinematics.from_platform(nominal)
    pose0 = pose_from_array(references.pose[0])
    data = mujoco.MjData(nominal.model)
    nominal.assemble(data, references.pose[0])
    static_all = nominal.static_leg_forces(data)
    static_platform = nkin.balancing_leg_forces(pose0, nkin.gravity_wrench(pose0))
    m = nominal.model
    rod_mass = float(m.body_mass[m.body("leg1_rod").id])
    t, acceleration = references.t, references.acceleration

    def force():  # the samples are kept (not resampled): ~0.2 kB per control sample
        return reference_forces(nkin, trajectory, t, static_leg_share_n=static_all - static_platform,
                                axial_mass_kg=rod_mass, leg_acceleration=acceleration, samples=samples)

    modal = np.linalg.eigvalsh(nkin.leg_space_mass_matrix(pose0))
    return references.with_force(force), modal, rod_mass, static_all


def _check_controllers(plan: RunPlan, names, params_source: str | None) -> None:
    """Build every controller once (its parameter checks); when one reads the reference forces,
    compute them now, so that nothing of the checks is left for the runs."""
    for name in names:
        try:
            ctrl = plan.controller(name, plan.controller_params(name))
        except ScenarioError as exc:
            if params_source is None or name not in plan.param_overrides:
                raise
            raise ConfigError(f"{params_source} [{name}]: {exc}") from None
        if getattr(ctrl, "uses_reference_forces", False) and plan.references is not None:
            plan.references.force  # noqa: B018  (computed here, once, before any run)


def _same_motion(a: Scenario, b: Scenario) -> bool:
    """Whether two scenarios load the same model and move it along the same leg references (with
    [cueing], the same table and the same true hydraulics: the MPC's leg-speed limit is the valve's)."""
    same_cueing = (a.cueing is None and b.cueing is None) or (
        a.cueing is not None and b.cueing is not None and dict(a.cueing) == dict(b.cueing)
        and a.hydraulics == b.hydraulics)
    return (a.kind == b.kind == "platform" and dict(a.platform) == dict(b.platform)
            and dict(a.nominal_platform) == dict(b.nominal_platform) and a.physics_dt_s == b.physics_dt_s and a.control_dt_s == b.control_dt_s
            and a.duration_s == b.duration_s and dict(a.trajectory) == dict(b.trajectory)
            and same_cueing and Path(a.path).parent == Path(b.path).parent)


def prepare(scenario: Scenario, controllers: Iterable[str] | None = None, *,
            reuse: RunPlan | None = None, params: dict | None = None,
            params_source: str | None = None, trajectory=None) -> RunPlan:
    """Load the model with the scenario's overrides, build the trajectory and its leg references
    (reachability, joint limits, leg clearance), the hold forces and hold point, and check the
    control period, the latency and every controller that will run (default: the scenario's own);
    raises ScenarioError naming the key.

    reuse: a plan of a scenario with the same model, timing and trajectory (a sweep's unmodified
    scenario, when a draw changes only the hydraulics or the controllers): its model, trajectory
    and leg references are shared instead of rebuilt (the costly part); every check that depends
    on the rest (latency, stroke, limits, hold point, nominal plant, controllers) is still made.
    Ignored when the model or the motion differ.
    params: {controller: {parameter: value}} over the scenario's (a parameter file, named by
    params_source in the messages).
    trajectory: a trajectory object (stewart.motion's `sample(t)`, about the model's home pose)
    that replaces the scenario's [trajectory] table (the qualification battery's test signals);
    every check is made on it as on the table's."""
    names = [scenario.controller.name] if controllers is None else list(controllers)
    overrides = {k: dict(v) for k, v in (params or {}).items()}
    if reuse is not None and trajectory is None and reuse.platform is not None \
            and _same_motion(reuse.scenario, scenario):
        # The same motion, another plant: the nominal leg keeps the modal masses, takes this
        # scenario's nominal hydraulics.
        leg = nominal_hydraulic_leg(scenario.nominal_hydraulics,
                                    retracted_length_m=reuse.platform.retracted_length_m,
                                    modal_masses_kg=[reuse.nominal_leg.mass_min, reuse.nominal_leg.mass_max])
        shared = (reuse.platform, reuse.control_dt_s, reuse.trajectory, reuse.kinematics, reuse.references,
                  reuse.model_info, leg, reuse.nominal_hold_forces_n)
        return _finish(scenario, names, *shared, overrides=overrides, params_source=params_source,
                       cueing=reuse.cueing)
    if scenario.kind == "single_channel":
        plan = RunPlan(scenario=scenario, control_dt_s=scenario.control_dt_s or DEFAULT_SINGLE_CHANNEL_DT_S,
                       param_overrides=overrides)
        _check_controllers(plan, names, params_source)
        return plan

    kwargs = _platform_kwargs(scenario)
    try:
        platform = load_platform(**kwargs)
    except ConfigError as exc:
        raise ScenarioError(str(exc), path=scenario.path, key="platform") from None
    physics_dt = float(platform.model.opt.timestep)
    control_dt = scenario.control_dt_s or physics_dt
    try:
        check_control_period(physics_dt, control_dt)
    except ConfigError as exc:
        key = "control_dt_s" if scenario.control_dt_s is not None else "physics_dt_s"
        raise ScenarioError(str(exc), path=scenario.path, key=key) from None
    cueing = None
    motion_key = "trajectory" if scenario.cueing is None else "cueing"
    try:
        if trajectory is None and scenario.cueing is None:
            trajectory = trajectory_from_dict(
                dict(scenario.trajectory),
                home_position=platform.home_position,
                home_quaternion=platform.home_quaternion,
                base_dir=Path(scenario.path).parent,
            )
        elif trajectory is None:  # vehicle motion -> the cueing's set points (stewart.cueing)
            spec = parse_cueing(dict(scenario.cueing), base_dir=Path(scenario.path).parent,
                                data_dirs=scenario.data_dirs)
            trajectory, limits = build_cueing(spec, platform, scenario.hydraulics, control_dt_s=control_dt,
                                              duration_s=scenario.duration_s,
                                              mechanical=scenario.mechanical_limits)
            cueing = CueingSetup(spec=spec, limits=limits)
    except ConfigError as exc:
        if scenario.cueing is None:
            raise ScenarioError(str(exc), path=scenario.path, key="trajectory") from None
        raise exc.within("cueing", path=scenario.path) from None

    kinematics = PlatformKinematics.from_platform(platform)
    geometry = JointGeometry.from_platform(platform)
    try:
        t = control_times(scenario.duration_s, control_dt)
        samples = trajectory.sample(t)  # once: for the leg references and the reference forces
        # The joint angles and leg clearances (compiled, the GIL released) beside the references
        # (Pinocchio, then compiled): a second core does them meanwhile; checked in _finish.
        with ThreadPoolExecutor(1) as pool:
            angles = pool.submit(_limit_arrays, geometry, samples)
            references = leg_references(kinematics, trajectory, t, samples=samples)
            angles = angles.result()
    except ReachabilityError as exc:
        raise ScenarioError(_hint(exc, scenario), path=scenario.path, key=motion_key) from None
    model_info = {k: (list(v) if isinstance(v, (tuple, np.ndarray)) else v) for k, v in kwargs.items()}
    references, modal_masses, rod_mass, nominal_hold = _with_reference_forces(
        scenario, kwargs, platform, kinematics, trajectory, references, samples)
    nominal_leg = nominal_hydraulic_leg(scenario.nominal_hydraulics,
                                        retracted_length_m=platform.retracted_length_m,
                                        modal_masses_kg=modal_masses, axial_mass_kg=rod_mass)
    return _finish(scenario, names, platform, control_dt, trajectory, kinematics, references, model_info,
                   nominal_leg, nominal_hold, overrides=overrides, params_source=params_source,
                   limits=(geometry, angles), cueing=cueing)


def _hint(exc: Exception, scenario: Scenario) -> str:
    """A reachability or joint-limit message, with what to change when the cueing produced the pose."""
    if scenario.cueing is None:
        return f"{exc}"
    fix = ("lower specific_force_scale / angular_rate_scale or raise the washout frequencies"
           if scenario.cueing.get("algorithm", "classical") == "classical" else "raise stroke_margin_m")
    return f"{exc} (the cueing's set points leave the workspace: {fix})"


def _limit_arrays(geometry: JointGeometry, samples):
    """angles_and_distances of the pose samples, their quaternions normalised as the references'
    are (stewart.sim.references), so that the check sees the same poses."""
    quat = np.asarray(samples.quaternion, dtype=float)
    quat = quat / np.sqrt(np.einsum("ni,ni->n", quat, quat))[:, None]
    return angles_and_distances(geometry, samples.position, quat)


def _finish(scenario: Scenario, names: list[str], platform: Platform, control_dt: float, trajectory,
            kinematics: PlatformKinematics, references: LegReferences, model_info: dict,
            nominal_leg: HydraulicLeg, nominal_hold: np.ndarray, *, overrides: dict,
            params_source: str | None, limits=None, cueing: CueingSetup | None = None) -> RunPlan:
    """The checks of `prepare` that follow the model and the leg references (with their reference
    forces); nominal_leg: the controllers' hydraulic leg (nominal hydraulics, modal masses);
    nominal_hold (6,) [N]: the nominal platform's static leg forces at the start pose; limits:
    (JointGeometry, angles_and_distances arrays) when prepare computed them."""

    physics_dt = float(platform.model.opt.timestep)
    latency = control_dt if scenario.control_latency_s is None else scenario.control_latency_s
    try:
        latency_steps(physics_dt, latency)
    except ConfigError as exc:
        raise ScenarioError(str(exc), path=scenario.path, key="control_latency_s") from None
    if abs(scenario.hydraulics.stroke_m - platform.stroke_m) > 1e-9:
        raise ScenarioError(
            f"stroke_m = {scenario.hydraulics.stroke_m} m differs from the model's slide range "
            f"{platform.stroke_m} m; give both the same stroke", path=scenario.path, key="hydraulics.stroke_m")
    try:  # the sensor model's timing needs the control period (stewart.sim.sensors)
        scenario.disturbances.sensor.config(control_dt)
    except ConfigError as exc:
        raise ScenarioError(str(exc), path=scenario.path, key=f"disturbances.sensor.{exc.key}") from None
    try:  # the mount's barrel mode against the step (stewart.physics.joint_effects)
        check_platform_stability(platform, scenario.hydraulics)
    except ConfigError as exc:
        raise ScenarioError(str(exc), path=scenario.path, key=f"platform.{exc.key}") from None
    try:  # joint angles and leg clearance over the whole reference (mechanical_limits)
        geometry, angles = limits if limits is not None else (JointGeometry.from_platform(platform), None)
        extremes = check_mechanical_limits(references.t, references.pose[:, :3], references.pose[:, 3:],
                                           geometry, scenario.mechanical_limits, angles=angles)
    except ReachabilityError as exc:
        raise ScenarioError(_hint(exc, scenario), path=scenario.path,
                            key="trajectory" if scenario.cueing is None else "cueing") from None

    data = mujoco.MjData(platform.model)
    platform.assemble(data, references.pose[0])
    hold = equilibrium_leg_forces(platform, data)
    x0 = data.qpos[platform.slide_qpos_adr].copy()
    # The true legs must have a hold point at the start pose (the run starts from it), and every
    # payload change must leave a positive mass (stewart.scenario.feasibility).
    check_hold_point(scenario.hydraulics, x0, hold, path=scenario.path, table="hydraulics",
                     valve=scenario.valve, oil=scenario.oil, supply=scenario.supply)
    check_payload_changes(scenario, platform)
    try:  # the nominal static load: the controllers' velocity gains never see the true payload
        plant = nominal_leg_plant(scenario.nominal_hydraulics, float(np.mean(nominal_hold)),
                                  1.0 / nominal_leg.velocity_lag_s())
    except ConfigError as exc:
        raise ScenarioError(str(exc), path=scenario.path, key="nominal_hydraulics.supply_pressure_pa") from None

    plan = RunPlan(
        scenario=scenario,
        control_dt_s=control_dt,
        platform=platform,
        trajectory=trajectory,
        kinematics=kinematics,
        references=references,
        hold_forces_n=hold,
        nominal_plant=plant,
        model_info=model_info,
        nominal_leg=nominal_leg,
        param_overrides=overrides,
        control_latency_s=latency,
        mechanical_extremes=extremes,
        nominal_hold_forces_n=np.asarray(nominal_hold, dtype=float).copy(),
        cueing=cueing,
    )
    _check_controllers(plan, names, params_source)
    return plan
