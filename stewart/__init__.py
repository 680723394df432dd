"""Hydraulic Stewart-platform simulator: MuJoCo rigid bodies, valve-cylinder legs, Pinocchio kinematics.

    import stewart
    scenario = stewart.load_scenario("heave_sine")        # a bundled name, or a path to a .toml
    scenario = scenario.with_settings({"hydraulics.bulk_modulus_pa": 8e8})   # what --set does
    plan = stewart.prepare(scenario, ["afsmc", "pff"])    # every check; Pinocchio leg references, once
    outcome = stewart.run_prepared(plan, ["afsmc", "pff"])
    stewart.write_outcome(outcome, "runs/heave")

    platform = stewart.load_platform()                    # or the loop itself
    result = stewart.simulate(platform, trajectory, controller, duration_s=10.0)

The public names below are imported lazily (PEP 562), so `import stewart` and the command line stay
fast and a part you do not use is never loaded; `stewart.assets` (the bundled models, scenarios,
sweeps and docs) likewise.
"""

import importlib as _importlib
import os as _os

# Headless by default: MuJoCo picks its GL backend at first import, so choose EGL before anything
# imports mujoco when there is no display and the user has not chosen a backend.
if "MUJOCO_GL" not in _os.environ and not _os.environ.get("DISPLAY"):
    _os.environ["MUJOCO_GL"] = "egl"

from stewart.core.errors import (
    ConfigError,
    ReachabilityError,
    ScenarioError,
    SimulationError,
    StewartError,
)
from stewart.sim.numba_sources import ensure_fresh as _ensure_fresh

__version__ = "0.1.0"

# numba's cache=True misses a change in a callee's file: clear its cache of our kernels when their
# sources changed (an upgrade in place, an edit), before any kernel is loaded; ~1 ms when unchanged.
_NUMBA_CACHE = _ensure_fresh()  # what the check found ("unchanged", "same text", "cleared", "unchecked")

# public name -> module that defines it
_LAZY = {
    "load_platform": "stewart.physics.platform_model",
    "Platform": "stewart.physics.platform_model",
    "PlatformKinematics": "stewart.physics.kinematics",
    "HydraulicParams": "stewart.physics.hydraulic_params",
    "HydraulicLegs": "stewart.physics.hydraulics",
    "linearize": "stewart.physics.linearization",
    "simulate": "stewart.sim.loop",
    "equilibrium_leg_forces": "stewart.sim.loop",
    "SimulationResult": "stewart.sim.result",
    "platform_controllers": "stewart.sim.leg_control",
    "nominal_leg_plant": "stewart.sim.leg_control",
    "Disturbances": "stewart.sim.disturbances",
    "WrenchPulse": "stewart.sim.disturbances",
    "SupplyPressureChange": "stewart.sim.disturbances",
    "PayloadChange": "stewart.sim.disturbances",
    "SensorModel": "stewart.sim.disturbances",
    "Hold": "stewart.motion",
    "SumOfSines": "stewart.motion",
    "Chirp": "stewart.motion",
    "SmoothSteps": "stewart.motion",
    "Waypoints": "stewart.motion",
    "CsvPoses": "stewart.motion",
    "load_scenario": "stewart.scenario.schema",
    "prepare": "stewart.scenario.plan",
    "RunPlan": "stewart.scenario.plan",
    "run_prepared": "stewart.scenario.runner",
    "write_outcome": "stewart.scenario.runner",
    "LegReferences": "stewart.sim.references",
    "leg_references": "stewart.sim.references",
    "Scenario": "stewart.scenario.schema",
    "result_metrics": "stewart.output.metrics",
    "write_report": "stewart.output.report",
    "render_video": "stewart.output.video",
    "analytic_platform_modes": "stewart.sim.modal",
}

# subpackages reachable as attributes of `stewart` without their own import
_SUBPACKAGES = ("assets",)

__all__ = [
    "ConfigError",
    "ReachabilityError",
    "ScenarioError",
    "SimulationError",
    "StewartError",
    "__version__",
    "assets",
    *sorted(_LAZY),
]


def __getattr__(name):
    if name in _SUBPACKAGES:
        return _importlib.import_module(f"stewart.{name}")
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'stewart' has no attribute {name!r}")
    value = getattr(_importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY) | set(_SUBPACKAGES))
