"""The recorded time series of one run, saved as npz (never pickle)."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from stewart.core.errors import ConfigError

# "interrupted": stopped by the caller (SIGINT/SIGTERM in the CLI) with the rows recorded so far.
STATUSES = ("ok", "failed", "interrupted")
# Arrays that every result has (shape (N, C) unless noted), then optional ones.
REQUIRED_ARRAYS = ("t", "ref", "ref_vel", "pos", "vel", "u")
OPTIONAL_ARRAYS = (
    "spool",
    "p1",
    "p2",
    "force",
    "pose_ref",
    "pose",
    "qpos",
    "qvel",
    "closure_error",
    "supply_pressure",
    "return_pressure",
    "cavitation_volume",
    "pos_measured",
    "vel_measured",
    "sensordata",
)


@dataclass(frozen=True)
class SimulationResult:
    """Time series of one run, one row per control step.

    t [s] (N,); ref, pos [m] and ref_vel, vel [m/s] (N, C); u [-] valve command (N, C);
    spool [-], p1, p2 [Pa], force [N] (N, C); pose_ref, pose (N, 7) position [m] + quaternion wxyz;
    qpos (N, nq), qvel (N, nv); closure_error [m] (N,); supply_pressure, return_pressure [Pa]
    (N,) at the valve ports; cavitation_volume [m^3] (N, C) the cavities the pressure floor holds per
    leg now (cap + rod; 0 once refilled; accumulated with HydraulicParams.cavitation = "lost");
    pos_measured [m], vel_measured [m/s] (N, C): the length and the
    estimated velocity the controller got (stewart.sim.sensors; None with exact signals); estimates: name -> (N, C); plant_models: the optional plant models
    of the run ("valve", "oil", "supply"; empty = the ideal ones); sensordata (N, nsensordata):
    MuJoCo's sensors per row (of the last mj_forward: the start of the last physics step; at row 0
    the set-up's), None when the model has none; sensors: {name: [first column, columns]} of it.
    """

    t: np.ndarray
    ref: np.ndarray
    ref_vel: np.ndarray
    pos: np.ndarray
    vel: np.ndarray
    u: np.ndarray
    physics_dt: float
    control_dt: float
    controller: str = ""
    status: str = "ok"
    error: str | None = None
    spool: np.ndarray | None = None
    p1: np.ndarray | None = None
    p2: np.ndarray | None = None
    force: np.ndarray | None = None
    pose_ref: np.ndarray | None = None
    pose: np.ndarray | None = None
    qpos: np.ndarray | None = None
    qvel: np.ndarray | None = None
    closure_error: np.ndarray | None = None
    supply_pressure: np.ndarray | None = None
    return_pressure: np.ndarray | None = None
    cavitation_volume: np.ndarray | None = None
    pos_measured: np.ndarray | None = None
    vel_measured: np.ndarray | None = None
    sensordata: np.ndarray | None = None
    estimates: dict[str, np.ndarray] = field(default_factory=dict)
    wall_time_s: float = 0.0
    plant_models: tuple[str, ...] = ()
    sensors: dict = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "plant_models", tuple(str(m) for m in self.plant_models))
        n = len(self.t)
        if self.status not in STATUSES:
            raise ConfigError(f"status must be one of {', '.join(STATUSES)}, got {self.status!r}", key="status")
        for name in REQUIRED_ARRAYS[1:] + OPTIONAL_ARRAYS:
            arr = getattr(self, name)
            if arr is not None and len(arr) != n:
                raise ConfigError(f"SimulationResult.{name} has {len(arr)} rows, t has {n}")
        for key, arr in self.estimates.items():
            if len(arr) != n:
                raise ConfigError(f"SimulationResult.estimates[{key!r}] has {len(arr)} rows, t has {n}")

    @property
    def n_channels(self) -> int:
        return self.ref.shape[1]

    @property
    def error_m(self) -> np.ndarray:
        """Tracking error pos - ref [m], (N, C)."""
        return self.pos - self.ref

    def npz_arrays(self) -> dict[str, np.ndarray]:
        """The arrays (and the metadata as a JSON string) that `save_npz` writes."""
        arrays = {
            name: getattr(self, name)
            for name in REQUIRED_ARRAYS + OPTIONAL_ARRAYS
            if getattr(self, name) is not None
        }
        for key, arr in self.estimates.items():
            arrays[f"estimate_{key}"] = arr
        meta = {
            "physics_dt": self.physics_dt,
            "control_dt": self.control_dt,
            "controller": self.controller,
            "status": self.status,
            "error": self.error,
            "wall_time_s": self.wall_time_s,
            "plant_models": list(self.plant_models),
            "sensors": {k: list(v) for k, v in self.sensors.items()},
        }
        arrays["meta_json"] = np.array(json.dumps(meta))
        return arrays

    def save_npz(self, path: str | Path) -> None:
        np.savez_compressed(path, **self.npz_arrays())

    @classmethod
    def load_npz(cls, path: str | Path) -> SimulationResult:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta_json"]))
            kwargs = {name: data[name] for name in REQUIRED_ARRAYS}
            for name in OPTIONAL_ARRAYS:
                if name in data:
                    kwargs[name] = data[name]
            estimates = {
                key[len("estimate_"):]: data[key] for key in data.files if key.startswith("estimate_")
            }
        return cls(**kwargs, estimates=estimates, **meta)

    def truncated(self, n: int) -> SimulationResult:
        """The first n rows (used to keep what was recorded before a failure)."""
        changes = {}
        for name in REQUIRED_ARRAYS + OPTIONAL_ARRAYS:
            arr = getattr(self, name)
            if arr is not None:
                changes[name] = arr[:n]
        changes["estimates"] = {k: v[:n] for k, v in self.estimates.items()}
        return dataclasses.replace(self, **changes)
