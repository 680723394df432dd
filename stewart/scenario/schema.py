"""Scenario files: the validated scenario (frozen dataclasses) and the documented key table.

    scenario = load_scenario("scenarios/heave_sine.toml")     # raises ScenarioError
    scenario = scenario.with_overrides(duration_s=2.0, seed=3)  # the CLI's --duration / --seed

Every error is a `stewart.core.errors.ScenarioError` whose one-line message names the file, the key
(e.g. ``[trajectory.components]``, also its `key` field) and the fix; the CLI turns it into exit
code 2. The schema is documented key by key in docs/scenarios.md; `SCHEMA` below is the single
source of the valid keys of the tables this package owns (the others come from `HydraulicParams`,
`stewart.motion`, `stewart.sim.disturbances`, `stewart.output.metrics.EXPECTATIONS` and
`controllers.registry`).

Modules: schema (this: the dataclasses, the key table, the memory estimate), reader (TOML text and
files, their limits, typed access, `parse_scenario` / `load_scenario`), sections (one parser per
table). Checks done when reading (static, no model): file size and type, TOML nesting depth and
integer size, unknown keys (the valid ones are listed), types, ranges (so that no later arithmetic
overflows), a control period that is not a whole multiple of the physics timestep, the
trajectory's own parameters (built once around an identity home pose, so a CSV file is read here
too, confined to the scenario's folder and --data-dir), controller and parameter names and types,
disturbance times inside the run, run names usable in a report, the run's memory estimate, and at
least one expectation. Checks that need the model (reachability, payload inertia, controller gains
on the nominal leg model, the hold point of the legs) are `stewart.scenario.runner.prepare`'s and
`stewart.scenario.feasibility`'s.
"""

from __future__ import annotations

import dataclasses
import math
import re
import types
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from stewart.core.errors import ConfigError, ScenarioError
from stewart.physics.cushion import CushionParams
from stewart.physics.hose import HoseParams
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.mechanical_limits import MechanicalLimits
from stewart.physics.oil import OilParams
from stewart.physics.oil_temperature import OilTemperature
from stewart.physics.supply import SupplyParams
from stewart.physics.valve import ValveParams
from stewart.scenario.plant_tables import PLANT_SCHEMA, PLANT_TOP_LEVEL
from stewart.sim.disturbances import Disturbances
from stewart.sim.timing import check_control_period

KINDS = ("platform", "single_channel")

# Documentation of the keys this module owns: table -> key -> one line (unit, default). The valid
# keys of [hydraulics], [nominal_hydraulics], [trajectory], the disturbances, [controller.params]
# and the expectation limits come from the modules that define them.
SCHEMA: dict[str, dict[str, str]] = {
    "": {
        "name": "scenario name, letters/digits/_-. (string; default: the file name without .toml)",
        "description": "one line shown by `stewart scenarios` and in the report (string; default '')",
        "kind": "'platform' (default: the six-leg platform) or 'single_channel' (the paper's eq. 23/24 plant)",
        "duration_s": "simulated time [s] > 0 (required)",
        "physics_dt_s": "MuJoCo and hydraulics timestep [s] > 0, <= 2e-3 (default: the model's, 5e-4; platform only)",
        "control_dt_s": "controller sample period [s], a whole multiple of physics_dt_s "
                        "(default: physics_dt_s; single_channel: 1e-4)",
        "seed": "integer >= 0 seeding the sensor-noise generator (default 0)",
        "platform": "table: the TRUE plant's payload (platform only)",
        "nominal_platform": "table: the payload the controllers' model assumes (default: the model's "
                            "bundled payload, whatever [platform] says; platform only)",
        "hydraulics": "table: the TRUE plant's hydraulic parameters (platform only)",
        "nominal_hydraulics": "table: the controller's nominal hydraulic parameters (platform only)",
        "trajectory": "table: the pose trajectory (platform only, required there unless [cueing] is given)",
        "cueing": "table: vehicle motion and the motion-cueing algorithm that drive the platform instead of "
                  "[trajectory] (platform only; docs/cueing.md)",
        "disturbances": "table: wrench, supply, payload arrays of tables and the sensor table (platform only)",
        "controller": "table: name and params of the controller",
        "compare": "table: controllers of `stewart compare` when --controllers is not given",
        "single_channel": "table: cases and controllers (kind = 'single_channel' only)",
        "expectations": "table: the metrics window, the convergence band and the limits (required)",
    },
    "platform": {
        "payload_mass_kg": "payload mass [kg] > 0 (default: the model's; inertia scales with it)",
        "payload_com_m": "payload centre of mass in the platform frame, 3 numbers [m] (default: the model's)",
        "payload_inertia_kg_m2": "3 principal moments or a 3x3 matrix about the payload CoM [kg m^2] "
                                 "(default: the model's, scaled with the mass)",
        # joint effects (stewart.physics.joint_effects.JointEffects; docs/model.md "Joint effects")
        "universal_joint_friction_n_m": "Coulomb torque of each base universal-joint hinge [N m] >= 0 (default 0)",
        "universal_joint_damping_n_m_s_per_rad": "viscous torque of each base hinge [N m s/rad] >= 0 (default 0)",
        "spherical_joint_friction_n_m": "Coulomb torque of each top spherical joint [N m] >= 0 (default 0)",
        "spherical_joint_damping_n_m_s_per_rad": "viscous torque of each top spherical joint [N m s/rad] >= 0 "
                                                 "(default 0)",
        "spherical_joint_friction_velocity_rad_s": "regularisation of the spherical Coulomb torque [rad/s] > 0 "
                                                   "(default 1e-3)",
        "joint_play_m": "axial clearance of each leg's joints, total width [m] >= 0 (default 0)",
        "mount_stiffness_n_per_m": "axial stiffness of each leg's base mount [N/m] >= 0, 0 = rigid (default 0)",
        "mount_damping_n_s_per_m": "axial damping of each leg's base mount [N s/m] >= 0, needs play or a "
                                   "stiffness (default 0)",
    },
    "nominal_platform": {
        "payload_mass_kg": "payload mass the controllers assume [kg] > 0 (default: the model's)",
        "payload_com_m": "payload centre of mass they assume, platform frame, 3 numbers [m] (default: the model's)",
        "payload_inertia_kg_m2": "3 principal moments or a 3x3 matrix about that CoM [kg m^2] "
                                 "(default: the model's, scaled with the mass)",
    },
    "disturbances": {
        "wrench": "array of tables [[disturbances.wrench]]: external force/torque steps and pulses",
        "supply": "array of tables [[disturbances.supply]]: supply-pressure changes",
        "payload": "array of tables [[disturbances.payload]]: payload mass changes",
        "sensor": "table [disturbances.sensor]: the signals the controllers get (stewart.sim.sensors)",
    },
    "disturbances.wrench": {
        "start_s": "time the wrench starts [s] >= 0, before duration_s (required)",
        "duration_s": "how long it acts [s] > 0 (default: to the end of the run, a step)",
        "force_n": "force on the platform CoM, world frame, 3 numbers [N] (default [0, 0, 0])",
        "torque_n_m": "torque, world frame, 3 numbers [N m] (default [0, 0, 0])",
    },
    "disturbances.supply": {
        "time_s": "time of the change [s] >= 0, before duration_s (required)",
        "supply_pressure_pa": "the new supply pressure [Pa] > the tank pressure (required)",
        "ramp_s": "linear ramp to the new value [s] >= 0 (default 0: a step)",
    },
    "disturbances.payload": {
        "time_s": "time of the change [s] >= 0, before duration_s (required)",
        "added_mass_kg": "mass joining the payload at its CoM [kg]; negative removes (required)",
    },
    "disturbances.sensor": {
        "ideal": "true: exact length, joint velocity and pressures, no other key allowed (default false)",
        "position_noise_m": "white noise on the measured leg length, 1 sigma [m] >= 0 (default 5e-7)",
        "quantization_m": "resolution of the leg-length transducer [m] >= 0 (default 1e-6; 0: none)",
        "position_delay_s": "transport delay of the length signal [s] >= 0, whole control periods (default 0)",
        "velocity_cutoff_hz": "cutoff of the velocity estimator [Hz] > 0, <= a quarter of the control "
                              "rate (default 250, at most an eighth of the rate)",
        "velocity_noise_m_s": "extra white noise on the estimated velocity, 1 sigma [m/s] >= 0 (default 0)",
        "pressure_noise_pa": "white noise on the measured pressures, 1 sigma [Pa] >= 0 "
                             "(default 2.5e4: 0.1 % of 250 bar)",
        "pressure_bandwidth_hz": "bandwidth of the pressure transducers [Hz] > 0 (default 1000)",
    },
    "controller": {
        "name": "afsmc, afsmc_paper, pid, smc, pff, cascade, arc or module:Class (default 'afsmc')",
        "params": "table of the controller's parameters (default: the controller's defaults)",
    },
    "compare": {
        "controllers": "array of controller names (default ['afsmc', 'pid', 'smc', 'pff'])",
    },
    "single_channel": {
        "cases": "array of case names ('nominal', 'perturbed') or tables of case fields "
                 "(default ['nominal', 'perturbed'])",
        "controllers": "array of controller names (default: afsmc, afsmc_paper, pid, smc, pff)",
    },
    "expectations": {
        "metrics_window_start_s": "metrics use t >= this [s], >= 0 and < duration_s (default 0: the whole run)",
        "convergence_band_m": "|e| below this counts as converged [m] > 0 (default 1e-3)",
    },
}

PLATFORM_ONLY = ("physics_dt_s", "platform", "nominal_platform", "hydraulics", "nominal_hydraulics", "trajectory",
                 "disturbances", "cueing")
SCHEMA[""].update(PLANT_TOP_LEVEL)  # control_latency_s, [valve], [oil], [supply], [mechanical_limits]
SCHEMA.update(PLANT_SCHEMA)  # (stewart.scenario.plant_tables)
DEFAULT_COMPARE = ("afsmc", "pid", "smc", "pff")
DEFAULT_METRICS_WINDOW_START_S = 0.0
DEFAULT_CONVERGENCE_BAND_M = 1e-3
DEFAULT_SINGLE_CHANNEL_DT_S = 1e-4
NAME_RE = re.compile(r"^[A-Za-z0-9_.\-]+$")
MAX_NAME_CHARS = 200  # a scenario name becomes a folder name <name>-<YYYYmmdd-HHMMSS>[-k] (<= 255)
MAX_DESCRIPTION_CHARS = 500
# Memory estimate of a run (docs/safety.md): every recorded and reference series of one control
# step is ~175 float64 numbers (~1.4 kB; leg series, pressures, forces, poses, qpos/qvel,
# estimates) on the platform, ~30 (~0.25 kB) on the single channel; sampling, metrics and the
# report's writing hold up to about three times that again. A run whose estimate exceeds
# MAX_MEMORY_BYTES is refused before it starts.
ROW_BYTES = {"platform": 4096, "single_channel": 1024}
MAX_MEMORY_BYTES = 8 * 2**30  # 8 GiB
DEFAULT_PHYSICS_DT_S = 5e-4  # the bundled model's timestep, for the estimate when physics_dt_s is not given


def _frozen(mapping: Mapping) -> Mapping:
    return types.MappingProxyType(dict(mapping))


@dataclass(frozen=True)
class ControllerSpec:
    """Controller name (controllers.registry name or 'module:Class') and its parameters."""

    name: str = "afsmc"
    params: Mapping[str, Any] = field(default_factory=lambda: _frozen({}))


@dataclass(frozen=True)
class SingleChannelSpec:
    """The paper's single channel: the cases (stewart.sim.single_channel.SingleChannelCase) run under
    each controller; run names are '<controller>/<case>'."""

    cases: tuple = ()
    controllers: tuple[str, ...] = ()


@dataclass(frozen=True)
class Expectations:
    """Upper limits on metrics (names of stewart.output.metrics.EXPECTATIONS), judged on the window
    t >= metrics_window_start_s [s]; a channel has converged when |e| < convergence_band_m [m]."""

    metrics_window_start_s: float = DEFAULT_METRICS_WINDOW_START_S
    convergence_band_m: float = DEFAULT_CONVERGENCE_BAND_M
    limits: Mapping[str, float] = field(default_factory=lambda: _frozen({}))
    note: str = ""  # why the limits are not judged (a --duration that ends before the window)

    # Short names used by stewart.scenario.runner.
    @property
    def metrics_start_s(self) -> float:
        return self.metrics_window_start_s

    @property
    def band_m(self) -> float:
        return self.convergence_band_m


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. Times in s, masses in kg, pressures in Pa (see docs/scenarios.md).

    physics_dt_s / control_dt_s are None where the file leaves them to the model / the defaults.
    platform and trajectory are read-only mappings of the TOML tables (the trajectory table is
    turned into a trajectory by stewart.motion.from_dict around the model's home pose).
    """

    path: str
    name: str
    description: str
    kind: str
    duration_s: float
    physics_dt_s: float | None
    control_dt_s: float | None
    seed: int
    platform: Mapping[str, Any]  # the TRUE plant's payload keys (load_platform's)
    hydraulics: HydraulicParams
    nominal_hydraulics: HydraulicParams
    trajectory: Mapping[str, Any]
    disturbances: Disturbances
    controller: ControllerSpec
    compare_controllers: tuple[str, ...]
    single_channel: SingleChannelSpec
    expectations: Expectations
    text: str = ""
    data_dirs: tuple[str, ...] = ()  # folders besides the scenario's own that its CSV may come from
    # Loop timing and plant options (stewart.scenario.plant_tables): latency [s] (None = one
    # control period), the true plant's valve / oil / supply models (None = ideal), joint limits.
    control_latency_s: float | None = None
    valve: ValveParams | None = None
    oil: OilParams | None = None
    supply: SupplyParams | None = None
    mechanical_limits: MechanicalLimits = field(default_factory=MechanicalLimits)
    # The payload keys the controllers' model assumes ([nominal_platform]; empty = the model's own).
    nominal_platform: Mapping[str, Any] = field(default_factory=lambda: _frozen({}))
    cushion: CushionParams | None = None  # end-stop cushions (None = the plain stop)
    # The oil's temperature (None = the [hydraulics] values as given); `hydraulics` is already the
    # true plant at this temperature (leakages and viscous friction scaled with the viscosity).
    oil_temperature: OilTemperature | None = None
    hose: HoseParams | None = None  # a line per chamber between valve and cylinder (None: none)
    # The [cueing] table (read-only) when the platform is driven by vehicle motion (stewart.cueing);
    # the trajectory table is then empty.
    cueing: Mapping[str, Any] | None = None

    def with_settings(self, values: Mapping[str, Any]) -> Scenario:
        """A copy with scenario keys set, what `stewart run --set KEY=VALUE` does:
        `scenario.with_settings({"hydraulics.bulk_modulus_pa": 8e8, "controller.name": "pid"})`.
        Keys are dotted paths into the TOML tables ([i] for an array element); the result is
        validated like a file (ScenarioError naming the key). stewart.scenario.overrides.with_values."""
        from stewart.scenario.overrides import with_values

        return with_values(self, values)

    def with_overrides(self, *, duration_s: float | None = None, seed: int | None = None) -> Scenario:
        """A copy with the command line's --duration [s] / --seed; ConfigError naming the option."""
        changes: dict[str, Any] = {}
        if duration_s is not None:
            if isinstance(duration_s, bool) or not isinstance(duration_s, (int, float)) \
                    or not math.isfinite(duration_s) or duration_s <= 0:
                raise ConfigError(f"--duration must be a finite time > 0 [s], got {duration_s!r}")
            start = self.expectations.metrics_window_start_s
            if start >= duration_s:
                # A quick look: the run and its report still happen, the limits are not judged.
                changes["expectations"] = dataclasses.replace(
                    self.expectations, metrics_window_start_s=0.0, limits=_frozen({}),
                    note=(f"expectations not judged: --duration {duration_s:g} s ends before the "
                          f"metrics window starts ({start:g} s); metrics cover the whole run"))
            changes["duration_s"] = float(duration_s)
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
                raise ConfigError(f"--seed must be an integer in [0, 2**63), got {seed!r}")
            changes["seed"] = seed
        out = dataclasses.replace(self, **changes) if changes else self
        if duration_s is not None:
            check_memory(out, option="--duration")
        return out


def memory_estimate_bytes(kind: str, duration_s: float, control_dt_s: float, n_runs: int = 1) -> float:
    """Estimated peak memory [bytes] of `n_runs` runs of `duration_s` [s] at `control_dt_s` [s]."""
    rows = math.floor(duration_s / control_dt_s) + 1
    return float(rows) * ROW_BYTES.get(kind, ROW_BYTES["platform"]) * max(1, n_runs)


def check_memory(scenario: Scenario, n_runs: int = 1, *, option: str | None = None) -> None:
    """Refuse a scenario whose `n_runs` runs would need more than MAX_MEMORY_BYTES, or that is shorter
    than one control period (no sample to judge) (ScenarioError naming duration_s, or `option`
    (e.g. "--duration") where the command line set the duration)."""
    if scenario.kind == "single_channel":
        dt = scenario.control_dt_s or DEFAULT_SINGLE_CHANNEL_DT_S
        n_runs = max(n_runs, len(scenario.single_channel.cases) * max(1, len(scenario.single_channel.controllers)))
    else:
        dt = scenario.control_dt_s or scenario.physics_dt_s or DEFAULT_PHYSICS_DT_S
    if scenario.duration_s < dt:
        what = f"{option} {scenario.duration_s:g} s" if option else f"= {scenario.duration_s:g} s"
        raise ScenarioError(f"{what} is shorter than one control period ({dt:g} s), so not one sample would be "
                            f"recorded; give at least {dt:g} s", path=scenario.path,
                            key=None if option else "duration_s")
    need = memory_estimate_bytes(scenario.kind, scenario.duration_s, dt, n_runs)
    if need > MAX_MEMORY_BYTES:
        per_s = memory_estimate_bytes(scenario.kind, 1.0, dt, n_runs)
        longest = max(0.0, MAX_MEMORY_BYTES / per_s)
        runs = f" for {n_runs} runs" if n_runs > 1 else ""
        what = f"{option} {scenario.duration_s:g} s" if option else f"= {scenario.duration_s:g} s"
        raise ScenarioError(
            f"{what} at a control period of {dt:g} s needs about {need / 2**30:.3g} GiB{runs}, above the "
            f"limit of {MAX_MEMORY_BYTES / 2**30:g} GiB; give at most {longest:.4g} s or a longer control_dt_s",
            path=scenario.path, key=None if option else "duration_s")


def load_scenario(path: str | Path, *, data_dirs=None) -> Scenario:
    """Read and validate a scenario file (stewart.scenario.reader.load_scenario); a bare name that
    is no file here, e.g. "heave_sine", is the bundled scenario of that name (as on the command
    line; `stewart scenarios` lists them)."""
    from stewart.assets import bundled_scenario
    from stewart.scenario.reader import load_scenario as load

    if isinstance(path, (str, Path)) and not Path(path).exists():
        path = bundled_scenario(str(path)) or path
    return load(path, data_dirs=data_dirs)


def parse_scenario(text: str, path: str = "<string>", *, data_dirs=None) -> Scenario:
    """Validate a scenario given as TOML text (stewart.scenario.reader.parse_scenario)."""
    from stewart.scenario.reader import parse_scenario as parse

    return parse(text, path, data_dirs=data_dirs)


def scenario_error(scenario: Scenario, table: str, exc: Exception) -> ScenarioError:
    """A one-line ScenarioError for a check done after loading (e.g. in the runner), at the key of
    `table` that `exc` carries (ConfigError.key), else at `table`."""
    if isinstance(exc, ConfigError):
        return exc.within(table, path=scenario.path)
    return ScenarioError(" ".join(str(exc).split()), path=scenario.path, key=table)


__all__ = [
    "KINDS",
    "MAX_MEMORY_BYTES",
    "SCHEMA",
    "ControllerSpec",
    "Expectations",
    "Scenario",
    "SingleChannelSpec",
    "check_control_period",
    "check_memory",
    "load_scenario",
    "memory_estimate_bytes",
    "parse_scenario",
    "scenario_error",
]
