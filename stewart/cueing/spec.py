"""The scenario's [cueing] table: vehicle motion in, the algorithm and its keys, the reference point.

    [cueing]
    algorithm = "classical"                    # or "mpc"
    input = { manoeuvre = "lane_change", speed_m_s = 25.0 }   # or { path = "vehicle.csv" }
    reference_point_m = [0.0, 0.0, 1.0]        # the pilot's head in the platform frame [m]
    tilt_rate_limit_deg_s = 3.0                # any key of the algorithm (CLASSICAL_PARAMS, MPC_PARAMS)

`parse_cueing` validates the table without the model (the CSV is read here, confined like the
pose CSV to the scenario's folder, --data-dir folders or the bundled data); `build_cueing` runs
the algorithm for a loaded platform. Every ConfigError carries the key inside the table.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from stewart.assets import BUNDLED_PREFIX, scenarios_dir
from stewart.core import checks
from stewart.core.checks import show
from stewart.core.errors import ConfigError
from stewart.cueing.build import ALGORITHMS, cueing_trajectory
from stewart.cueing.classical import CLASSICAL_PARAMS
from stewart.cueing.manoeuvres import MANOEUVRES, manoeuvre
from stewart.cueing.mpc import MPC_PARAMS
from stewart.cueing.params import parse
from stewart.cueing.perception import ANGULAR_RATE_THRESHOLD_DEG_S, SPECIFIC_FORCE_THRESHOLD_M_S2
from stewart.cueing.vehicle import VehicleMotion, read_vehicle_csv

ALGORITHM_PARAMS = {"classical": CLASSICAL_PARAMS, "mpc": MPC_PARAMS}
COMMON_KEYS = {
    "algorithm": "'classical' (default) or 'mpc'",
    "input": "table: { path = \"vehicle.csv\" } or { manoeuvre = NAME, ...its keys } (required)",
    "reference_point_m": "the pilot's head in the platform frame, 3 numbers [m] (required)",
    "period_s": "cueing period [s] > 0 (default: classical the control period, mpc 0.01)",
    "threshold_specific_force_m_s2": "perception thresholds for false cues, 3 numbers [m/s^2] "
                                     f"(default {list(SPECIFIC_FORCE_THRESHOLD_M_S2)})",
    "threshold_angular_rate_deg_s": "perception thresholds for false cues, 3 numbers [deg/s] "
                                    f"(default {list(ANGULAR_RATE_THRESHOLD_DEG_S)})",
}
DEFAULT_MPC_PERIOD_S = 0.01
MAX_PERIOD_S = 1.0

__all__ = ["ALGORITHM_PARAMS", "COMMON_KEYS", "CueingSetup", "CueingSpec", "build_cueing", "parse_cueing"]


@dataclass(frozen=True)
class CueingSpec:
    """A validated [cueing] table: algorithm, its parameters (validated, defaults filled), the
    vehicle motion, its label, the reference point [m], the period [s] (None: the default) and
    the perception thresholds [m/s^2], [deg/s]."""

    algorithm: str
    params: Mapping[str, Any]
    vehicle: VehicleMotion
    input_label: str
    reference_point_m: tuple[float, float, float]
    period_s: float | None
    threshold_specific_force_m_s2: tuple[float, float, float]
    threshold_angular_rate_deg_s: tuple[float, float, float]


@dataclass(frozen=True)
class CueingSetup:
    """What a run plan keeps of its [cueing]: the spec and the platform's limits (PlatformLimits)."""

    spec: CueingSpec
    limits: Any


def _input(raw: Any, base_dir, data_dirs) -> tuple[VehicleMotion, str]:
    if not isinstance(raw, Mapping):
        raise ConfigError(f"input = {show(raw)}; give a table {{ path = \"vehicle.csv\" }} or "
                          f"{{ manoeuvre = \"lane_change\" }} (manoeuvres: {', '.join(MANOEUVRES)})", key="input")
    if ("path" in raw) == ("manoeuvre" in raw):
        raise ConfigError("input: give exactly one of path (a vehicle CSV) or manoeuvre (a bundled vehicle "
                          "model)", key="input")
    if "path" in raw:
        extra = [k for k in raw if k != "path"]
        if extra:
            raise ConfigError(f"input: unknown key {show(extra[0], 30)} next to path; give only path",
                              key=f"input.{str(extra[0])[:40]}")
        path = _resolve(raw["path"], base_dir, data_dirs)
        try:
            return read_vehicle_csv(path), f"csv {Path(path).name}"
        except ConfigError as exc:
            raise ConfigError(exc.message, key="input.path") from None
    name = raw["manoeuvre"]
    params = {k: v for k, v in raw.items() if k != "manoeuvre"}
    try:
        vehicle = manoeuvre(name, params)
    except ConfigError as exc:
        key = "input.manoeuvre" if exc.key == "manoeuvre" else f"input.{exc.key}" if exc.key else "input"
        raise ConfigError(exc.message, key=key) from None
    return vehicle, f"manoeuvre {name}"


def _resolve(raw: Any, base_dir, data_dirs) -> Path:
    from stewart.motion.csv_poses import resolve_csv_path

    if data_dirs is not None:
        try:
            return resolve_csv_path(raw, base_dir if base_dir is not None else Path.cwd(), data_dirs)
        except ConfigError as exc:
            raise ConfigError(exc.message, key="input.path") from None
    if isinstance(raw, str) and raw.startswith(BUNDLED_PREFIX):
        return scenarios_dir() / raw[len(BUNDLED_PREFIX):]
    if not isinstance(raw, (str, os.PathLike)):
        raise ConfigError(f"input.path = {show(raw)}; give the CSV file path", key="input.path")
    path = Path(raw)
    return Path(base_dir) / path if base_dir is not None and not path.is_absolute() else path


def parse_cueing(table: Mapping[str, Any], *, base_dir=None, data_dirs: Sequence | None = None) -> CueingSpec:
    """Validate a [cueing] table (module docstring); data_dirs None: any CSV path (the Python API)."""
    if not isinstance(table, Mapping):
        raise ConfigError(f"cueing = {show(table)} is not a table; give [cueing] with algorithm, input and "
                          "reference_point_m")
    algorithm = table.get("algorithm", "classical")
    if algorithm not in ALGORITHMS:
        raise ConfigError(f"algorithm = {show(algorithm, 30)}; use one of {', '.join(ALGORITHMS)}", key="algorithm")
    spec = ALGORITHM_PARAMS[algorithm]
    unknown = [k for k in table if k not in COMMON_KEYS and k not in spec]
    if unknown:
        raise ConfigError(f"unknown key {show(unknown[0], 40)} for algorithm = {algorithm!r}; valid keys are "
                          f"{', '.join([*COMMON_KEYS, *spec])}", key=str(unknown[0])[:60])
    for required in ("input", "reference_point_m"):
        if required not in table:
            raise ConfigError(f"{required} is required: {COMMON_KEYS[required]}", key=required)
    vehicle, label = _input(table["input"], base_dir, data_dirs)
    ref = checks.vector(table["reference_point_m"], "reference_point_m", 3, unit="[m]", maximum=10.0)
    period = table.get("period_s")
    if period is not None:
        period = checks.number(period, "period_s", positive=True, maximum=MAX_PERIOD_S, unit="[s]")
    thr_f = checks.vector(table.get("threshold_specific_force_m_s2", SPECIFIC_FORCE_THRESHOLD_M_S2),
                          "threshold_specific_force_m_s2", 3, unit="[m/s^2]", maximum=100.0)
    thr_w = checks.vector(table.get("threshold_angular_rate_deg_s", ANGULAR_RATE_THRESHOLD_DEG_S),
                          "threshold_angular_rate_deg_s", 3, unit="[deg/s]", maximum=1e3)
    if min(thr_f) <= 0 or min(thr_w) <= 0:
        raise ConfigError("perception thresholds must be > 0", key="threshold_specific_force_m_s2"
                          if min(thr_f) <= 0 else "threshold_angular_rate_deg_s")
    params = parse(spec, {k: v for k, v in table.items() if k in spec}, f"cueing ({algorithm})")
    return CueingSpec(algorithm=algorithm, params=params, vehicle=vehicle, input_label=label,
                      reference_point_m=ref, period_s=period, threshold_specific_force_m_s2=thr_f,
                      threshold_angular_rate_deg_s=thr_w)


def build_cueing(spec: CueingSpec, platform, hydraulics, *, control_dt_s: float, duration_s: float,
                 mechanical=None):
    """(CueingTrajectory, PlatformLimits) of the spec on a loaded platform with the true plant's
    HydraulicParams and the scenario's MechanicalLimits, over duration_s [s]."""
    from stewart.cueing.workspace import platform_limits

    limits = platform_limits(platform, hydraulics, mechanical=mechanical)
    period = spec.period_s or (control_dt_s if spec.algorithm == "classical" else DEFAULT_MPC_PERIOD_S)
    trajectory = cueing_trajectory(spec.vehicle, spec.algorithm, spec.params, period_s=period,
                                   duration_s=duration_s, home_position=platform.home_position,
                                   home_quaternion=platform.home_quaternion,
                                   reference_point_m=spec.reference_point_m, limits=limits)
    trajectory.info["input"] = spec.input_label
    return trajectory, limits
