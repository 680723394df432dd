"""The qualification battery's plan: the envelope from first principles and the list of runs
(test signals, durations), every check and the memory and time estimate made before any run.

    battery = plan_battery(scenario, "cascade", quick=False)
    battery.runs, battery.simulated_s, battery.memory_bytes, battery.estimate_s

The test signals are sized from the envelope of each degree of freedom (X: the smaller of its two
kinematic excursions, V and A likewise for the velocity and acceleration limits), so that the
battery fits any platform, not only the bundled one. The numbers (fractions, frequencies) are the
module's constants below; docs/qualification.md gives each with its reason.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from stewart.core.errors import ConfigError, ReachabilityError
from stewart.motion.periodic import SumOfSines
from stewart.physics.mechanical_limits import JointGeometry
from stewart.scenario.freqresp import DOFS, MULTISINE_BYTES, design_multisine
from stewart.scenario.plan import prepare
from stewart.scenario.qualify import envelope, signals
from stewart.scenario.schema import MAX_MEMORY_BYTES, memory_estimate_bytes

__all__ = ["Battery", "DofEnvelope", "TestRun", "dof_envelope", "plan_battery", "quiet_scenario"]

STROKE_MARGIN_M = 0.005  # [m] of leg stroke kept at both ends when the excursion is driven in the sim
SPAN = {"m": 2.0, "rad": 1.5}  # [m], [rad] search span of the kinematic excursion
EXCURSION_SPEED = 0.2  # slow steps to the limits: peak velocity this share of V
SATURATING_DEMAND = 2.0  # fast steps: commanded peak velocity this many times V
FAST_STEP_SHARE = 0.4  # fast steps go to this share of each excursion
DF = {"f_min": 0.2, "f_max": 20.0, "lines": 16, "small_m": 2.5e-4, "small_rad": 5e-4, "large_share": 0.25}
DF_QUICK = {**DF, "f_min": 0.5, "lines": 8}
NOISE_HZ, NOISE_HZ_QUICK = (0.5, 1.0, 2.0, 5.0), (0.5, 2.0)
NOISE_SHARE = 0.1  # sine amplitude: this share of X, V / w and A / w^2, whichever is smallest
HYSTERESIS_HZ, HYSTERESIS_HZ_QUICK, HYSTERESIS_SHARE = 0.1, 0.25, 0.1
THRESHOLD_STEP = {"m": 0.1, "rad": math.radians(0.5)}  # [m/s^2], [rad/s^2]: small (near perception)
DELAY_STEP = {"m": 1.0, "rad": math.radians(5.0)}  # [m/s^2], [rad/s^2]: clear of the noise
REPEAT_PERIOD_S = 5.0
# Part 60's repeatability input minima: 0.3 g linear acceleration, 10 deg/s rate (5 deg/s^2 follows)
REPEAT_LINEAR_M_S2, REPEAT_RATE_RAD_S = 0.3 * 9.81, math.radians(10.0)
# multiples of 1/5 s, incommensurate within the period; the linear ones high enough that 0.3 g
# needs little stroke and speed (at 2.4 Hz: 13 mm, 0.2 m/s)
REPEAT_HZ = {"x": 2.0, "y": 2.2, "z": 2.4, "roll": 1.0, "pitch": 1.2, "yaw": 0.8}
REPEAT_SHARE = 0.3  # at most this share of each axis' X, V, A (scaled down otherwise, and said)
BALANCE_HZ, BALANCE_SHARE, BALANCE_HOLD_S = 0.5, 0.1, 1.0
SCREEN_DT_S = 2e-3  # [s] the reachability screen's grid
ROWS_PER_S = 40_000.0  # control rows per second of one core (compiled loop; BENCHMARKS.md class)
PREPARE_S = 0.3  # [s] per run: the model, the leg references, the controller


@dataclass(frozen=True)
class DofEnvelope:
    """Kinematic excursion [min, max], velocity and acceleration limits [-, +] of one degree of
    freedom (m or rad, per s, per s^2), each with what binds it."""

    excursion: tuple[envelope.Limit, envelope.Limit]
    velocity: tuple[envelope.Limit, envelope.Limit]
    acceleration: tuple[envelope.Limit, envelope.Limit]

    @property
    def x(self) -> float:
        return min(self.excursion[0].value, self.excursion[1].value)

    @property
    def v(self) -> float:
        return min(self.velocity[0].value, self.velocity[1].value)

    @property
    def a(self) -> float:
        return min(self.acceleration[0].value, self.acceleration[1].value)


@dataclass(frozen=True)
class TestRun:
    """One simulation of the battery: test name, degree of freedom (None: several), duration [s],
    the trajectory (a [trajectory] table or a trajectory object) and what the analysis needs."""

    test: str
    dof: str | None
    duration_s: float
    trajectory: object
    info: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Battery:
    scenario: object
    controller: str
    params: dict
    dofs: tuple[str, ...]
    quick: bool
    envelope: dict  # DOF -> DofEnvelope
    combined: dict  # the combined case's directions and analytic fractions
    runs: tuple[TestRun, ...]
    control_dt_s: float
    home_pose: np.ndarray

    @property
    def simulated_s(self) -> float:
        """[s] every run's, a baseline's twice."""
        return float(sum(r.duration_s * (2 if r.info.get("baseline") else 1) for r in self.runs))

    @property
    def memory_bytes(self) -> float:
        lines = (DF_QUICK if self.quick else DF)["lines"]
        worst = max(r.duration_s for r in self.runs)
        rows = worst / self.control_dt_s + 1
        return memory_estimate_bytes("platform", worst, self.control_dt_s) + rows * lines * MULTISINE_BYTES

    @property
    def estimate_s(self) -> float:
        """Wall time [s] on one core of a quiet machine of the benchmarks' class."""
        n = sum(2 if r.info.get("baseline") else 1 for r in self.runs)
        return self.simulated_s / self.control_dt_s / ROWS_PER_S + PREPARE_S * n


def _unit(dof: str) -> str:
    return "m" if DOFS.index(dof) < 3 else "rad"


def _direction(dof: str, sign: float = 1.0) -> np.ndarray:
    d = np.zeros(6)
    d[DOFS.index(dof)] = sign
    return d


def dof_envelope(plan, scenario, dof: str, u_max: float) -> DofEnvelope:
    """The analytic envelope of one degree of freedom on a plan's platform (module envelope)."""
    kin, geo = plan.kinematics, JointGeometry.from_platform(plan.platform)
    home = np.asarray(plan.references.pose[0])
    x0 = plan.references.length[0] - plan.platform.retracted_length_m
    pump = scenario.supply.pump_max_flow_m3_per_s if scenario.supply is not None else None
    ex, vel, acc = [], [], []
    for sign in (-1.0, 1.0):
        d = _direction(dof, sign)
        ex.append(envelope.excursion(kin, geo, scenario.mechanical_limits, home, d, span=SPAN[_unit(dof)]))
        vel.append(envelope.velocity_limit(kin, home, d, scenario.hydraulics, plan.hold_forces_n, x0,
                                           u_max=u_max, pump_flow_m3_s=pump))
        acc.append(envelope.acceleration_limit(kin, home, d, scenario.hydraulics, plan.hold_forces_n))
    return DofEnvelope(tuple(ex), tuple(vel), tuple(acc))


def _margin_excursion(plan, scenario, direction) -> float:
    kin, geo = plan.kinematics, JointGeometry.from_platform(plan.platform)
    home = np.asarray(plan.references.pose[0])
    return envelope.excursion(kin, geo, scenario.mechanical_limits, home, direction, span=3.0,
                              stroke_margin_m=STROKE_MARGIN_M).value


def _excursion_run(test, dof, direction, lo, hi, rate_limit) -> TestRun:
    """Slow minimum-jerk steps to hi, lo (shares of `direction`) and back, each held 1 s; the
    peak rate EXCURSION_SPEED times rate_limit (the direction's velocity limit)."""
    d = np.asarray(direction, dtype=float)
    blend = max(1.0, signals.MJ_PEAK_VELOCITY * (hi - lo) / (EXCURSION_SPEED * rate_limit))
    hold = 1.0
    table, times = signals.steps_table([hi * d, lo * d, 0 * d], start_s=0.5, blend_s=blend, hold_s=hold)
    windows = [(t + blend + 0.5 * hold, t + blend + hold) for t in times[:2]]
    return TestRun(test, dof, times[-1] + blend + 0.5, table,
                   {"direction": d.tolist(), "targets": [hi, lo], "hold_windows": windows})


def _velocity_run(test, dof, direction, hi, lo, rate_limit) -> TestRun:
    """Fast minimum-jerk steps to hi, lo (shares of `direction`) and back, commanding
    SATURATING_DEMAND times the velocity limit; each held 1 s."""
    d = np.asarray(direction, dtype=float)
    blend = signals.MJ_PEAK_VELOCITY * hi / (SATURATING_DEMAND * rate_limit)
    table, times = signals.steps_table([hi * d, lo * d, 0 * d], start_s=0.5, blend_s=blend, hold_s=1.0)
    return TestRun(test, dof, times[-1] + blend + 1.0, table,
                   {"direction": d.tolist(), "targets": [hi, lo], "blend_s": blend})


def _df_runs(dof, env: DofEnvelope, cfg: dict) -> list[TestRun]:
    df, lines = design_multisine(cfg["f_min"], cfg["f_max"], cfg["lines"])
    f = lines * df
    w = 2 * math.pi * f
    n = len(lines)
    small = np.full(n, cfg["small_m"] if _unit(dof) == "m" else cfg["small_rad"])
    share = cfg["large_share"]
    large = np.minimum.reduce([np.full(n, share * env.x), share * env.v / w, share * env.a / w**2]) / math.sqrt(n)
    large = np.maximum(large, small)
    phases = -math.pi * np.arange(1, n + 1) * np.arange(n) / n  # Schroeder (freqresp.schroeder_phases)
    fade, settle = 0.5, 1.5
    out = []
    for name, amp in (("small", small), ("large", large)):
        table = signals.sine_table({dof: list(zip(amp, f, phases))}, fade_in_s=fade)
        out.append(TestRun(f"df_{name}", dof, fade + settle + 1.0 / df, table,
                           {"df_hz": df, "lines": lines.tolist(), "amplitude": amp.tolist(), "t_start": fade + settle}))
    return out


def _sine_amplitude(env: DofEnvelope, f_hz: float, share: float) -> float:
    w = 2 * math.pi * f_hz
    return min(share * env.x, share * env.v / w, share * env.a / w**2)


def _noise_runs(dof, env: DofEnvelope, freqs) -> list[TestRun]:
    out = []
    for f in freqs:
        amp = _sine_amplitude(env, f, NOISE_SHARE)
        fade = max(0.5, 1.0 / f)
        window = max(2.0, 2.0 / f)
        table = signals.sine_table({dof: [(amp, f, 0.0)]}, fade_in_s=fade)
        out.append(TestRun("noise", dof, fade + 0.5 + window, table,
                           {"f_hz": f, "amplitude": amp, "t_start": fade + 0.5, "window_s": window}))
    return out


def _hysteresis_run(dof, env: DofEnvelope, f: float) -> TestRun:
    amp = _sine_amplitude(env, f, HYSTERESIS_SHARE)
    fade = 1.0 / f / 4.0
    table = signals.sine_table({dof: [(amp, f, 0.0)]}, fade_in_s=fade)
    return TestRun("hysteresis", dof, fade + 0.5 + 1.0 / f, table,
                   {"f_hz": f, "amplitude": amp, "t_start": fade + 0.5})


def _step_runs(dof, env: DofEnvelope, home) -> list[TestRun]:
    """The small (threshold) and large (delay) acceleration doublets, each with a baseline: the same
    run held at home (same duration, same sensor noise), subtracted so that the platform's
    background vibration is not taken for a response (info["baseline"])."""
    out = []
    for test, size in (("threshold", THRESHOLD_STEP), ("delay", DELAY_STEP)):
        a = min(size[_unit(dof)], 0.2 * env.a)
        pulse = min(1.0, math.sqrt(0.2 * env.x / a), 0.5 * env.v / a)
        traj = signals.AccelerationDoublet(direction=tuple(_direction(dof)), acceleration=a, start_s=0.5,
                                           pulse_s=pulse, home_position=tuple(home[:3]),
                                           home_quaternion=tuple(home[3:]))
        out.append(TestRun(test, dof, 0.5 + pulse, traj,
                           {"acceleration": a, "t_step": 0.5, "pulse_s": pulse, "baseline": True}))
    return out


def _repeat_run(env_by_dof: dict) -> TestRun:
    comps, achieved, scaled = {}, {}, []
    for dof, env in env_by_dof.items():
        f = REPEAT_HZ[dof]
        w = 2 * math.pi * f
        want = REPEAT_LINEAR_M_S2 / w**2 if _unit(dof) == "m" else REPEAT_RATE_RAD_S / w
        amp = min(want, _sine_amplitude(env, f, REPEAT_SHARE))
        if amp < want * (1 - 1e-9):
            scaled.append(dof)
        comps[dof] = [(amp, f, 0.0)]
        achieved[dof] = {"amplitude": amp, "rate": amp * w, "acceleration": amp * w * w}
    fade = 1.0
    return TestRun("repeatability", None, fade + 3 * REPEAT_PERIOD_S, signals.sine_table(comps, fade_in_s=fade),
                   {"period_s": REPEAT_PERIOD_S, "t_start": fade + REPEAT_PERIOD_S, "input": achieved,
                    "scaled_down": scaled})


def _balance_run(env_z: DofEnvelope, home) -> TestRun:
    """Hold BALANCE_HOLD_S, then a heave sine (faded in over one period) for two periods."""
    amp = _sine_amplitude(env_z, BALANCE_HZ, BALANCE_SHARE)
    inner = SumOfSines(components={"z": [(amp, BALANCE_HZ, 0.0)]}, fade_in_s=1.0 / BALANCE_HZ)
    traj = signals.Delayed(inner=inner, delay_s=BALANCE_HOLD_S, home_position=tuple(home[:3]),
                           home_quaternion=tuple(home[3:]))
    t_start = BALANCE_HOLD_S + 1.0 / BALANCE_HZ
    return TestRun("leg_balance", "z", t_start + 2.0 / BALANCE_HZ, traj,
                   {"amplitude": amp, "f_hz": BALANCE_HZ, "t_start": t_start,
                    "hold_window": (0.5 * BALANCE_HOLD_S, BALANCE_HOLD_S)})


def plan_battery(scenario, controller: str, *, params: dict | None = None, dofs=DOFS,
                 quick: bool = False) -> Battery:
    """The battery for `scenario` (a platform scenario: its model, hydraulics, plant options,
    control period and latency; its trajectory and disturbances other than sensor noise are
    replaced by the test signals) under `controller`; ConfigError on a bad request (before any run)."""
    if scenario.kind != "platform":
        raise ConfigError(f"{scenario.path}: qualify needs a platform scenario (kind = {scenario.kind!r}); "
                          "give a platform scenario")
    bad = [d for d in dofs if d not in DOFS]
    if bad or not dofs:
        raise ConfigError(f"degrees of freedom {', '.join(bad) or '(none)'}: valid are {', '.join(DOFS)}")
    dofs = tuple(d for d in DOFS if d in dofs)
    scenario = quiet_scenario(scenario, {"type": "hold"}, 1.0)
    plan = prepare(scenario, [controller], params={controller: params} if params else None)
    ctrl = plan.controller(controller, _params(plan, controller, params))
    u_max = float(getattr(ctrl, "u_max", 1.0))
    home = np.asarray(plan.references.pose[0])
    env = {dof: dof_envelope(plan, scenario, dof, u_max) for dof in DOFS}
    runs: list[TestRun] = []
    cfg = DF_QUICK if quick else DF
    for dof in dofs:
        e = env[dof]
        d = _direction(dof)
        lo = -_margin_excursion(plan, scenario, -d)
        hi = _margin_excursion(plan, scenario, d)
        runs.append(_excursion_run("excursion", dof, d, lo, hi, e.v))
        runs.append(_velocity_run("velocity", dof, d, FAST_STEP_SHARE * e.excursion[1].value,
                                  -FAST_STEP_SHARE * e.excursion[0].value, e.v))
        runs += _df_runs(dof, e, cfg)
        runs += _noise_runs(dof, e, NOISE_HZ_QUICK if quick else NOISE_HZ)
        runs.append(_hysteresis_run(dof, e, HYSTERESIS_HZ_QUICK if quick else HYSTERESIS_HZ))
        runs += _step_runs(dof, e, home)
    combined = _combined(plan, scenario, env, u_max)
    d, s_x, s_v = np.asarray(combined["direction"]), combined["excursion"][1].value, combined["velocity"].value
    runs.append(_excursion_run("combined_excursion", None, d, -combined["excursion_margin"][0],
                               combined["excursion_margin"][1], s_v))
    runs.append(_velocity_run("combined_velocity", None, d, FAST_STEP_SHARE * s_x,
                              -FAST_STEP_SHARE * combined["excursion"][0].value, s_v))
    runs.append(_balance_run(env["z"], home))
    runs.append(_repeat_run(env))
    _check_reachable(plan, scenario, runs)
    battery = Battery(scenario=scenario, controller=controller, params=dict(params or {}), dofs=dofs, quick=quick,
                      envelope=env, combined=combined, runs=tuple(runs), control_dt_s=plan.control_dt_s,
                      home_pose=home)
    if battery.memory_bytes > MAX_MEMORY_BYTES:
        raise ConfigError(f"{scenario.path}: the battery's longest run ({max(r.duration_s for r in runs):.3g} s at "
                          f"a control period of {plan.control_dt_s:g} s) needs about "
                          f"{battery.memory_bytes / 2**30:.3g} GiB, above the limit of "
                          f"{MAX_MEMORY_BYTES / 2**30:g} GiB; give a longer control_dt_s or use --quick")
    return battery


def _check_reachable(plan, scenario, runs) -> None:
    """Every run's set points inside the stroke and the joint limits, before any run (the plan of
    each run checks again): ConfigError naming the test otherwise."""
    from stewart.motion import from_dict
    from stewart.physics.mechanical_limits import check_mechanical_limits
    from stewart.sim.references import control_times

    home = plan.platform
    geo = JointGeometry.from_platform(plan.platform)
    for run in runs:
        traj = run.trajectory if not isinstance(run.trajectory, dict) else from_dict(
            run.trajectory, home_position=home.home_position, home_quaternion=home.home_quaternion)
        # every 2 ms (a screen: the plan of each run checks every control row): the signals keep
        # margins far above what a 2 ms grid can miss of a 20 Hz line's peak (0.8 % of its amplitude)
        t = control_times(run.duration_s, max(plan.control_dt_s, SCREEN_DT_S))
        s = traj.sample(t)
        try:
            plan.kinematics.check_reachable(t, plan.kinematics.leg_lengths_many(s.position, s.quaternion))
            check_mechanical_limits(t, s.position, s.quaternion, geo, scenario.mechanical_limits)
        except ReachabilityError as exc:
            raise ConfigError(f"{scenario.path}: the qualification's {run.test} test{' of ' + run.dof if run.dof else ''} "
                              f"leaves this platform's workspace ({exc}); the test signals are sized from the "
                              "envelope at home, so this platform's workspace is not star-shaped there: run fewer "
                              "--dofs or report it") from None


def _params(plan, controller: str, params: dict | None) -> dict:
    return {**plan.controller_params(controller), **(params or {})}


def quiet_scenario(scenario, trajectory, duration_s: float):
    """The scenario with another motion and duration, without its wrenches, supply and payload
    events (the battery measures the base; sensor noise stays: it is part of the rig)."""
    quiet = dataclasses.replace(scenario.disturbances, wrenches=(), supply_changes=(), payload_changes=())
    table = trajectory if isinstance(trajectory, dict) else {"type": "hold"}
    return dataclasses.replace(scenario, trajectory=table, duration_s=float(duration_s), disturbances=quiet)


def _combined(plan, scenario, env: dict, u_max: float) -> dict:
    """The combined case: the six degrees of freedom together in proportion to their positive
    kinematic excursions, offset s d with d = (X+ of each); the analytic limits of s [-, +],
    of its rate and of its acceleration (per unit s)."""
    kin, geo = plan.kinematics, JointGeometry.from_platform(plan.platform)
    home = np.asarray(plan.references.pose[0])
    x0 = plan.references.length[0] - plan.platform.retracted_length_m
    pump = scenario.supply.pump_max_flow_m3_per_s if scenario.supply is not None else None
    d = np.array([env[dof].excursion[1].value for dof in DOFS])
    lims = scenario.mechanical_limits
    ex = [envelope.excursion(kin, geo, lims, home, sign * d, span=1.0) for sign in (-1.0, 1.0)]
    margin = [envelope.excursion(kin, geo, lims, home, sign * d, span=1.0, stroke_margin_m=STROKE_MARGIN_M).value
              for sign in (-1.0, 1.0)]
    vel = [envelope.velocity_limit(kin, home, sign * d, scenario.hydraulics, plan.hold_forces_n, x0, u_max=u_max,
                                   pump_flow_m3_s=pump) for sign in (-1.0, 1.0)]
    acc = [envelope.acceleration_limit(kin, home, sign * d, scenario.hydraulics, plan.hold_forces_n)
           for sign in (-1.0, 1.0)]
    return {"direction": d.tolist(), "excursion": ex, "excursion_margin": margin,
            "velocity": min(vel, key=lambda lim: lim.value), "velocity_both": vel,
            "acceleration": min(acc, key=lambda lim: lim.value), "acceleration_both": acc}
