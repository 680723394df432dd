"""Scenario files: TOML loaded with tomllib into frozen dataclasses, validated before any simulation.

Every error names the file, the key and the fix (ScenarioError; the CLI exits with code 2). The
schema is documented key by key in docs/scenarios.md; `SCHEMA` below is the single source of the
valid top-level keys.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from stewart.disturbances import (
    Disturbances,
    PayloadChange,
    SensorModel,
    SupplyPressureChange,
    WrenchPulse,
)
from stewart.errors import ConfigError, ScenarioError
from stewart.hydraulic_params import HydraulicParams

KINDS = ("platform", "single_channel")
TOP_LEVEL_KEYS = {
    "name": "scenario name (string; default: the file name)",
    "description": "one-line description (string)",
    "kind": "'platform' (default) or 'single_channel' (the paper's eq. 23 plant)",
    "duration_s": "simulated time [s] > 0",
    "physics_dt_s": "MuJoCo and hydraulics timestep [s] > 0 (default: the model's, 5e-4)",
    "control_dt_s": "controller sample period [s], a whole multiple of physics_dt_s (default: physics_dt_s)",
    "seed": "integer seed of the sensor-noise generator (default 0)",
    "platform": "table of platform overrides (payload mass, centre of mass, inertia)",
    "hydraulics": "table of the TRUE plant's hydraulic parameters (HydraulicParams fields)",
    "nominal_hydraulics": "table of the controller's nominal hydraulic parameters (default: the defaults)",
    "trajectory": "table: the pose trajectory (type = hold|sines|chirp|steps|waypoints|csv)",
    "disturbances": "table with arrays of tables wrench, supply, payload",
    "sensor": "table: position_noise_m, quantization_m, velocity_noise_m_s",
    "controller": "table: name (afsmc, afsmc_paper, pid, smc, pff or module:Class) and params",
    "compare": "table: controllers = [names] for `stewart compare` (default: afsmc, pid, pff)",
    "single_channel": "table (kind = single_channel): cases, controllers",
    "expectations": "table of limits judged on the run (see docs/scenarios.md)",
}
PLATFORM_KEYS = ("payload_mass_kg", "payload_com_m", "payload_inertia_kg_m2")
DISTURBANCE_KEYS = ("wrench", "supply", "payload")
CONTROLLER_KEYS = ("name", "params")
COMPARE_KEYS = ("controllers",)
SINGLE_CHANNEL_KEYS = ("cases", "controllers")
EXPECTATION_SETTINGS = ("metrics_start_s", "band_m")


@dataclass(frozen=True)
class ControllerSpec:
    name: str = "afsmc"
    params: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Expectations:
    """Limits on the metrics (stewart.metrics.evaluate_expectations names), judged on the window
    t >= metrics_start_s [s]; convergence is |e| < band_m [m]."""

    metrics_start_s: float = 1.0
    band_m: float = 1e-3
    limits: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Scenario:
    path: str
    name: str
    description: str
    kind: str
    duration_s: float
    physics_dt_s: float | None
    control_dt_s: float | None
    seed: int
    platform: Mapping[str, Any]
    hydraulics: HydraulicParams
    nominal_hydraulics: HydraulicParams
    trajectory: Mapping[str, Any]
    disturbances: Disturbances
    controller: ControllerSpec
    compare_controllers: tuple[str, ...]
    single_channel: Mapping[str, Any]
    expectations: Expectations
    text: str = ""

    def with_overrides(self, **changes) -> "Scenario":
        return dataclasses.replace(self, **changes)


class _Reader:
    """Typed access to a TOML table that remembers the file and key path for messages."""

    def __init__(self, path: str):
        self.path = path

    def fail(self, key: str, message: str) -> ScenarioError:
        return ScenarioError(message, path=self.path, key=key)

    def check_keys(self, table: Mapping, valid, where: str) -> None:
        unknown = [k for k in table if k not in valid]
        if unknown:
            prefix = f"{where}." if where else ""
            raise self.fail(
                prefix + unknown[0],
                f"unknown key {unknown[0]!r}; valid keys{' in [' + where + ']' if where else ''}: "
                + ", ".join(sorted(valid)),
            )

    def table(self, parent: Mapping, key: str, where: str) -> dict:
        value = parent.get(key, {})
        if not isinstance(value, dict):
            raise self.fail(where, f"must be a table, got {type(value).__name__}")
        return value

    def number(self, value, key: str, *, positive=False, nonnegative=False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(key, f"must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise self.fail(key, f"must be finite, got {value!r}")
        if positive and value <= 0:
            raise self.fail(key, f"must be > 0, got {value!r}")
        if nonnegative and value < 0:
            raise self.fail(key, f"must be >= 0, got {value!r}")
        return value

    def string(self, value, key: str) -> str:
        if not isinstance(value, str):
            raise self.fail(key, f"must be a string, got {value!r}")
        return value

    def numbers_deep(self, value, key: str):
        """Reject non-finite numbers anywhere inside a nested table or array."""
        if isinstance(value, dict):
            for k, v in value.items():
                self.numbers_deep(v, f"{key}.{k}")
        elif isinstance(value, list):
            for i, v in enumerate(value):
                self.numbers_deep(v, f"{key}[{i}]")
        elif isinstance(value, float) and not math.isfinite(value):
            raise self.fail(key, f"must be finite, got {value!r}")


def _hydraulics(reader: _Reader, table: dict, where: str) -> HydraulicParams:
    try:
        return HydraulicParams.from_dict(table)
    except ScenarioError:
        raise
    except (ConfigError, TypeError, ValueError) as exc:
        raise reader.fail(where, str(exc)) from None


def _disturbances(reader: _Reader, raw: dict, sensor_raw: dict) -> Disturbances:
    reader.check_keys(raw, DISTURBANCE_KEYS, "disturbances")
    built: dict[str, list] = {"wrench": [], "supply": [], "payload": []}
    kinds = {"wrench": WrenchPulse, "supply": SupplyPressureChange, "payload": PayloadChange}
    for key, cls in kinds.items():
        items = raw.get(key, [])
        if isinstance(items, dict):
            items = [items]
        if not isinstance(items, list):
            raise reader.fail(f"disturbances.{key}", "must be an array of tables ([[disturbances.%s]])" % key)
        valid = [f.name for f in dataclasses.fields(cls)]
        for i, item in enumerate(items):
            where = f"disturbances.{key}[{i}]"
            if not isinstance(item, dict):
                raise reader.fail(where, "must be a table")
            reader.check_keys(item, valid, where)
            reader.numbers_deep(item, where)
            try:
                built[key].append(cls(**item))
            except (ConfigError, TypeError, ValueError) as exc:
                raise reader.fail(where, str(exc)) from None
    reader.check_keys(sensor_raw, [f.name for f in dataclasses.fields(SensorModel)], "sensor")
    try:
        sensor = SensorModel(**sensor_raw)
    except (ConfigError, TypeError, ValueError) as exc:
        raise reader.fail("sensor", str(exc)) from None
    return Disturbances(
        wrenches=tuple(built["wrench"]),
        supply_changes=tuple(built["supply"]),
        payload_changes=tuple(built["payload"]),
        sensor=sensor,
    )


def parse_scenario(text: str, path: str = "<string>") -> Scenario:
    """Validate a scenario given as TOML text (static checks only: keys, types, ranges)."""
    reader = _Reader(path)
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"not valid TOML ({exc}); fix the syntax at that line", path=path) from None
    reader.check_keys(raw, TOP_LEVEL_KEYS, "")
    reader.numbers_deep(raw, "scenario")

    name = reader.string(raw.get("name", Path(path).stem), "name")
    description = reader.string(raw.get("description", ""), "description")
    kind = reader.string(raw.get("kind", "platform"), "kind")
    if kind not in KINDS:
        raise reader.fail("kind", f"must be one of {', '.join(KINDS)}, got {kind!r}")
    if "duration_s" not in raw:
        raise reader.fail("duration_s", "is required: the simulated time [s], e.g. duration_s = 10.0")
    duration = reader.number(raw["duration_s"], "duration_s", positive=True)
    physics_dt = raw.get("physics_dt_s")
    if physics_dt is not None:
        physics_dt = reader.number(physics_dt, "physics_dt_s", positive=True)
    control_dt = raw.get("control_dt_s")
    if control_dt is not None:
        control_dt = reader.number(control_dt, "control_dt_s", positive=True)
    if physics_dt is not None and control_dt is not None:
        ratio = control_dt / physics_dt
        if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
            raise reader.fail(
                "control_dt_s",
                f"{control_dt:g} s is not a whole multiple of physics_dt_s = {physics_dt:g} s; "
                f"use e.g. {max(1, round(ratio)) * physics_dt:g}",
            )
    seed = raw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise reader.fail("seed", f"must be an integer >= 0, got {seed!r}")

    platform = reader.table(raw, "platform", "platform")
    reader.check_keys(platform, PLATFORM_KEYS, "platform")
    hydraulics = _hydraulics(reader, reader.table(raw, "hydraulics", "hydraulics"), "hydraulics")
    nominal = _hydraulics(
        reader, reader.table(raw, "nominal_hydraulics", "nominal_hydraulics"), "nominal_hydraulics"
    )
    trajectory = reader.table(raw, "trajectory", "trajectory")
    if kind == "platform" and "type" not in trajectory:
        raise reader.fail("trajectory.type", "is required: one of hold, sines, chirp, steps, waypoints, csv")
    disturbances = _disturbances(
        reader,
        reader.table(raw, "disturbances", "disturbances"),
        reader.table(raw, "sensor", "sensor"),
    )

    ctrl = reader.table(raw, "controller", "controller")
    reader.check_keys(ctrl, CONTROLLER_KEYS, "controller")
    ctrl_name = reader.string(ctrl.get("name", "afsmc"), "controller.name")
    ctrl_params = ctrl.get("params", {})
    if not isinstance(ctrl_params, dict):
        raise reader.fail("controller.params", "must be a table of the controller's parameters")
    compare = reader.table(raw, "compare", "compare")
    reader.check_keys(compare, COMPARE_KEYS, "compare")
    compare_names = compare.get("controllers", ["afsmc", "pid", "pff"])
    if not isinstance(compare_names, list) or not all(isinstance(c, str) for c in compare_names):
        raise reader.fail("compare.controllers", "must be an array of controller names")
    single = reader.table(raw, "single_channel", "single_channel")
    reader.check_keys(single, SINGLE_CHANNEL_KEYS, "single_channel")

    exp = reader.table(raw, "expectations", "expectations")
    settings = {k: exp[k] for k in EXPECTATION_SETTINGS if k in exp}
    limits = {}
    from stewart.metrics import EXPECTATIONS  # the metric names live with the metrics

    valid = tuple(EXPECTATIONS) + EXPECTATION_SETTINGS
    reader.check_keys(exp, valid, "expectations")
    for key, value in exp.items():
        if key in EXPECTATION_SETTINGS:
            continue
        limits[key] = reader.number(value, f"expectations.{key}", nonnegative=True)
    expectations = Expectations(
        metrics_start_s=reader.number(settings.get("metrics_start_s", 1.0), "expectations.metrics_start_s", nonnegative=True),
        band_m=reader.number(settings.get("band_m", 1e-3), "expectations.band_m", positive=True),
        limits=limits,
    )
    if expectations.metrics_start_s >= duration:
        raise reader.fail(
            "expectations.metrics_start_s",
            f"{expectations.metrics_start_s} s is not before the end of the run ({duration} s); lower it",
        )
    return Scenario(
        path=path,
        name=name,
        description=description,
        kind=kind,
        duration_s=duration,
        physics_dt_s=physics_dt,
        control_dt_s=control_dt,
        seed=seed,
        platform=platform,
        hydraulics=hydraulics,
        nominal_hydraulics=nominal,
        trajectory=trajectory,
        disturbances=disturbances,
        controller=ControllerSpec(ctrl_name, ctrl_params),
        compare_controllers=tuple(compare_names),
        single_channel=single,
        expectations=expectations,
        text=text,
    )


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(
            "no such file; give a path to a .toml scenario (see `stewart scenarios`)", path=str(path)
        )
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"cannot be read ({exc})", path=str(path)) from None
    return parse_scenario(text, str(path))
