"""From a vehicle motion to the platform's set-point trajectory (no scenario file needed).

    vehicle = car_manoeuvre("lane_change")                     # or read_vehicle_csv(path)
    traj = cueing_trajectory(vehicle, "classical", period_s=1e-3, duration_s=12.0,
                             home_position=platform.home_position)
    samples = traj.sample(t)   # PoseSamples, as any stewart.motion trajectory

The algorithm runs causally, one step per cueing period, on the vehicle's signal sampled at the
step's start (held over the step); the result is a `CueingTrajectory`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from stewart.core.errors import ConfigError
from stewart.cueing.classical import ClassicalWashout
from stewart.cueing.trajectory import CueingTrajectory
from stewart.cueing.vehicle import GRAVITY_M_S2, VehicleMotion

ALGORITHMS = ("classical", "mpc")

__all__ = ["ALGORITHMS", "cueing_trajectory", "make_algorithm"]


def make_algorithm(algorithm: str, params: Mapping[str, Any] | None, period_s: float, *, limits=None,
                   reference_point_m=(0.0, 0.0, 0.0), gravity_m_s2: float = GRAVITY_M_S2):
    """The stepped algorithm object (`step(f, omega) -> (q, qd, qdd)`); params validated."""
    params = dict(params or {})
    if algorithm == "classical":
        return ClassicalWashout.from_dict(params, period_s, gravity_m_s2)
    if algorithm == "mpc":
        from stewart.cueing.mpc import MpcCueing

        if limits is None:
            raise ConfigError("mpc cueing needs the platform's limits (stewart.cueing.workspace.platform_limits)",
                              key="algorithm")
        return MpcCueing.from_dict(params, period_s, limits=limits, reference_point_m=reference_point_m,
                                   gravity_m_s2=gravity_m_s2)
    raise ConfigError(f"algorithm = {algorithm!r}; use one of {', '.join(ALGORITHMS)}", key="algorithm")


def cueing_trajectory(vehicle: VehicleMotion, algorithm: str = "classical", params: Mapping[str, Any] | None = None,
                      *, period_s: float = 1e-3, duration_s: float | None = None,
                      home_position: Sequence[float] = (0.0, 0.0, 0.0),
                      home_quaternion: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
                      reference_point_m: Sequence[float] = (0.0, 0.0, 0.0), limits=None,
                      gravity_m_s2: float = GRAVITY_M_S2) -> CueingTrajectory:
    """Run `algorithm` ("classical" or "mpc") with `params` over the vehicle's motion from t = 0 to
    duration_s [s] (default: the vehicle's last sample) at period_s [s].

    reference_point_m (3,) [m]: the pilot's head in the platform frame (the MPC tracks the cue
    there; the classical washout ignores it, the metrics use it); limits: the platform's
    (stewart.cueing.workspace.PlatformLimits, required for "mpc"). The trajectory's `info` records
    the algorithm, its parameters and the measured compute time per step [s]."""
    if not (isinstance(period_s, (int, float)) and math.isfinite(period_s) and period_s > 0):
        raise ConfigError(f"period_s = {period_s!r}; give a cueing period > 0 [s]", key="period_s")
    end = vehicle.duration_s if duration_s is None else float(duration_s)
    if not (math.isfinite(end) and end > 0):
        raise ConfigError(f"duration_s = {duration_s!r}; give a duration > 0 [s]", key="duration_s")
    n = int(math.floor(end / period_s + 1e-9)) + 1
    n = max(n, 2)
    if n > 5_000_000:
        raise ConfigError(f"{n} cueing steps (duration {end:g} s at {period_s:g} s); give a longer period_s",
                          key="period_s")
    t = np.arange(n) * float(period_s)
    if t[-1] < end - 1e-12:  # one more step so the trajectory covers the whole run
        t = np.append(t, t[-1] + period_s)
    if not np.allclose(np.asarray(home_quaternion, dtype=float), [1.0, 0.0, 0.0, 0.0], atol=1e-9):
        raise ConfigError("cueing needs an upright home pose (home_quaternion = [1, 0, 0, 0]): the washout's "
                          "gravity is along -z of the home frame", key="home_quaternion")
    algo = make_algorithm(algorithm, params, float(period_s), limits=limits,
                          reference_point_m=reference_point_m, gravity_m_s2=gravity_m_s2)
    f, w = vehicle.at(t)
    algo.run(f[:0], w[:0])  # compiles or loads the compiled steps outside the timing (no step taken)
    start = time.perf_counter()
    q, qd, qdd = algo.run(f, w)
    wall = time.perf_counter() - start
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd)) and np.all(np.isfinite(qdd))):
        raise ConfigError(f"{algorithm} cueing produced non-finite set points; check its parameters", key="algorithm")
    info = {"algorithm": algorithm, "period_s": float(period_s), "params": dict(algo.params),
            "vehicle": vehicle.name, "reference_point_m": [float(v) for v in reference_point_m],
            "compute_s_per_step": wall / t.size, "steps": int(t.size)}
    info.update(getattr(algo, "stats", lambda: {})())
    return CueingTrajectory(home_position=home_position, home_quaternion=home_quaternion, t_s=t,
                            offsets_grid=q, rates_grid=qd, accelerations_grid=qdd, info=info)
