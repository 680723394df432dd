"""Motion cueing: a vehicle's specific force and angular rate -> platform pose, velocity and
acceleration set points (a layer above stewart.physics | stewart.motion, below stewart.sim).

    vehicle = manoeuvre("lane_change")              # or read_vehicle_csv(path), VehicleMotion(t, f, w)
    traj = cueing_trajectory(vehicle, "classical", {"tilt_rate_limit_deg_s": 3.0}, period_s=1e-3,
                             duration_s=8.0, home_position=platform.home_position)
    traj.sample(t)                                  # PoseSamples, as stewart.motion's trajectories
    classical_response(omega_rad_s, params, reference_point_m)   # closed form of the linearised washout

Modules: vehicle (the signal, its CSV), manoeuvres (car and step models), filters (the washout's
linear blocks), tilt (tilt coordination), classical (+ classical_kernel, its compiled twin), mpc
(OSQP), workspace (the platform's limits), perception (thresholds), cues (the cue of a pose at a
point), trajectory (CueingTrajectory), build (run an algorithm), response (closed form), spec (the
scenario's [cueing] table). docs/cueing.md describes them.
"""

from stewart.cueing.build import ALGORITHMS, cueing_trajectory, make_algorithm
from stewart.cueing.classical import CLASSICAL_PARAMS, ClassicalWashout
from stewart.cueing.cues import pose_cues
from stewart.cueing.manoeuvres import MANOEUVRES, manoeuvre
from stewart.cueing.mpc import MPC_PARAMS, MpcCueing
from stewart.cueing.perception import ANGULAR_RATE_THRESHOLD_DEG_S, SPECIFIC_FORCE_THRESHOLD_M_S2
from stewart.cueing.response import ClassicalResponse, classical_response
from stewart.cueing.spec import CueingSetup, CueingSpec, build_cueing, parse_cueing
from stewart.cueing.trajectory import CueingTrajectory
from stewart.cueing.vehicle import (
    GRAVITY_M_S2,
    VEHICLE_COLUMNS,
    VehicleMotion,
    read_vehicle_csv,
    write_vehicle_csv,
)
from stewart.cueing.workspace import PlatformLimits, platform_limits

__all__ = [
    "ALGORITHMS",
    "ANGULAR_RATE_THRESHOLD_DEG_S",
    "CLASSICAL_PARAMS",
    "GRAVITY_M_S2",
    "MANOEUVRES",
    "MPC_PARAMS",
    "SPECIFIC_FORCE_THRESHOLD_M_S2",
    "VEHICLE_COLUMNS",
    "ClassicalResponse",
    "ClassicalWashout",
    "CueingSetup",
    "CueingSpec",
    "CueingTrajectory",
    "MpcCueing",
    "PlatformLimits",
    "VehicleMotion",
    "build_cueing",
    "classical_response",
    "cueing_trajectory",
    "make_algorithm",
    "manoeuvre",
    "parse_cueing",
    "platform_limits",
    "pose_cues",
    "read_vehicle_csv",
    "write_vehicle_csv",
]
