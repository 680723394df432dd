"""Hydraulic Stewart-platform simulator: MuJoCo rigid bodies, valve-cylinder legs, Pinocchio kinematics."""

import os as _os

# Headless by default: MuJoCo picks its GL backend at first import, so choose EGL before anything
# imports mujoco when there is no display and the user has not chosen a backend.
if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
    _os.environ["MUJOCO_GL"] = "egl"

from stewart.errors import (  # noqa: E402
    ConfigError,
    ReachabilityError,
    ScenarioError,
    SimulationError,
    StewartError,
)

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "ReachabilityError",
    "ScenarioError",
    "SimulationError",
    "StewartError",
    "__version__",
]
