"""Hydraulic Stewart-platform simulator: MuJoCo rigid bodies, valve-cylinder legs, Pinocchio kinematics.

    import stewart
    platform = stewart.load_platform()
    result = stewart.simulate(platform, trajectory, controller, duration_s=10.0)

The public names below are imported lazily (PEP 562), so `import stewart` and the command line stay
fast and a part you do not use is never loaded.
"""

import importlib as _importlib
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

# public name -> module that defines it
_LAZY = {
    "load_platform": "stewart.platform_model",
    "Platform": "stewart.platform_model",
    "PlatformKinematics": "stewart.kinematics",
    "HydraulicParams": "stewart.hydraulic_params",
    "HydraulicLegs": "stewart.hydraulics",
    "linearize": "stewart.linearization",
    "simulate": "stewart.simulation",
    "equilibrium_leg_forces": "stewart.simulation",
    "SimulationResult": "stewart.result",
    "platform_controllers": "stewart.leg_control",
    "nominal_leg_plant": "stewart.leg_control",
    "Disturbances": "stewart.disturbances",
    "WrenchPulse": "stewart.disturbances",
    "SupplyPressureChange": "stewart.disturbances",
    "PayloadChange": "stewart.disturbances",
    "SensorModel": "stewart.disturbances",
    "Hold": "stewart.trajectory",
    "SumOfSines": "stewart.trajectory",
    "Chirp": "stewart.trajectory",
    "SmoothSteps": "stewart.trajectory",
    "Waypoints": "stewart.trajectory",
    "CsvPoses": "stewart.trajectory",
    "load_scenario": "stewart.scenario",
    "Scenario": "stewart.scenario",
    "result_metrics": "stewart.metrics",
    "write_report": "stewart.report",
    "render_video": "stewart.video",
    "analytic_platform_modes": "stewart.modal",
}

__all__ = [
    "ConfigError",
    "ReachabilityError",
    "ScenarioError",
    "SimulationError",
    "StewartError",
    "__version__",
    *sorted(_LAZY),
]


def __getattr__(name):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'stewart' has no attribute {name!r}")
    value = getattr(_importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
