"""Hydraulic Stewart-platform simulator: MuJoCo rigid bodies, valve-cylinder legs, Pinocchio kinematics."""

from stewart.errors import (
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
