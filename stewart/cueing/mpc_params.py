"""The MPC cueing's parameters (stewart.cueing.mpc): each with its unit, range, meaning and source
or the measurement behind its default (docs/cueing.md, "MPC cueing")."""

from __future__ import annotations

import math

from stewart.cueing.classical import CLASSICAL_PARAMS
from stewart.cueing.params import Param
from stewart.cueing.perception import ANGULAR_RATE_THRESHOLD_DEG_S, SPECIFIC_FORCE_THRESHOLD_M_S2

CUE_MARGIN = 0.9  # share of a perception threshold the cue bounds keep to (rate_cue_bound_deg_s)
_SRC_THRESH = "the perception thresholds (stewart.cueing.perception): an error of one threshold costs 1"
MPC_PARAMS: dict[str, Param] = {
    "horizon_s": Param(3.0, "s", 0.0, 60.0, "prediction horizon", "about the washout's time scale (1/w_b ~ 4 s)",
                       positive=True),
    "reference_decay_s": Param(1.0, "s", 0.0, 1e3, "time constant of the predicted decay of the cue's "
                               "transient part over the horizon", "design choice (no preview); measured in "
                               "docs/cueing.md", positive=True),
    "reference_persistence_s": Param(2.0, "s", 0.0, 1e3, "time constant of the low-pass whose output is "
                                     "predicted to persist", "design choice: a cue held for longer than this is "
                                     "treated as sustained (tilt coordination's time scale)", positive=True),
    "blocks": Param(10.0, "-", 2.0, 60.0, "number of intervals of the horizon (an integer)",
                    "measured: 10 keeps a solve under 1 ms (docs/cueing.md)"),
    "specific_force_scale": Param((1.0, 1.0, 1.0), "-", 0.0, 10.0, "gain on the vehicle's f - f_rest (the target)",
                                  "unit gain: the MPC keeps inside the limits itself"),
    "specific_force_error_m_s2": Param(SPECIFIC_FORCE_THRESHOLD_M_S2, "m/s^2", 0.0, 100.0,
                                       "specific-force error that costs 1", _SRC_THRESH, positive=True),
    "angular_rate_error_rad_s": Param(tuple(math.radians(v) for v in ANGULAR_RATE_THRESHOLD_DEG_S), "rad/s",
                                      0.0, 100.0, "angular-rate error that costs 1", _SRC_THRESH, positive=True),
    "position_scale_m": Param((0.15, 0.15, 0.10), "m", 0.0, 10.0, "translation that costs 1 (washout)",
                              "design choice: about half the stroke-limited excursion", positive=True),
    "velocity_scale_m_s": Param((0.3, 0.3, 0.3), "m/s", 0.0, 10.0, "translational velocity that costs 1",
                                "design choice: about half the leg speed limit", positive=True),
    "rotation_scale_rad": Param((0.1, 0.1, 0.1), "rad", 0.0, 10.0, "rotational-cue angle that costs 1",
                                "design choice: ~6 deg, a quarter of the stroke-limited tilt", positive=True),
    "acceleration_scale_m_s2": Param(20.0, "m/s^2", 0.0, 1e4, "acceleration (and angular acceleration "
                                     "in rad/s^2) that costs 1", "design choice: regularisation only",
                                     positive=True),
    "jerk_scale_m_s3": Param(5.0, "m/s^3", 0.0, 1e5, "jerk (and angular jerk in rad/s^3) that costs 1: the "
                             "change of acceleration between intervals", "design choice: without it the surge "
                             "and pitch accelerations chatter in the null space of the head's cue "
                             "(a_x + r_z pitch''), measured 69 m/s^3 RMS", positive=True),
    "acceleration_limit_m_s2": Param(9.81, "m/s^2", 0.0, 1e3, "bound on the translational accelerations",
                                     "1 g", positive=True),
    "angular_acceleration_limit_rad_s2": Param(10.0, "rad/s^2", 0.0, 1e4, "bound on the rotational cue's "
                                               "angular accelerations", "design choice", positive=True),
    "tilt_limit_deg": CLASSICAL_PARAMS["tilt_limit_deg"],
    "tilt_rate_limit_deg_s": CLASSICAL_PARAMS["tilt_rate_limit_deg_s"],
    "tilt_acceleration_limit_deg_s2": CLASSICAL_PARAMS["tilt_acceleration_limit_deg_s2"],
    "rate_cue_bound_deg_s": Param(tuple(CUE_MARGIN * v for v in ANGULAR_RATE_THRESHOLD_DEG_S), "deg/s", 0.0, 1e3,
                                  "largest roll, pitch, yaw rate (tilt included) not backed by a vehicle rate "
                                  "of its sign", "90 % of the perception thresholds (no false rotational cue): a "
                                  "bound at the threshold itself is crossed wherever it is active (the quintic "
                                  "between the 10 ms states overshoots it by up to 6 %, the legs' error adds)",
                                  positive=True),
    "total_tilt_limit_deg": Param(15.0, "deg", 0.0, 60.0, "largest total roll and pitch (tilt plus rotational "
                                  "cue), a soft bound", "the tilt limit: without it the rotational cue held 3-5 deg "
                                  "of extra tilt at 2-3 deg/s on the take-off (a tilt limit of 20 deg in effect); "
                                  "13.0 deg keeps the tilt's heave deficit g (1 - cos) under 90 % of the heave "
                                  "threshold (docs/cueing.md)"),
    "reference_preview": Param(0.0, "-", 0.0, 1.0, "1: the vehicle's future cue is known over the horizon "
                               "(a scripted or recorded manoeuvre); 0: predicted from its past (no preview)",
                               "0: a simulator with a pilot in the loop does not know the future"),
    "stroke_margin_m": Param(0.02, "m", 0.0, 1.0, "stroke kept free at each end of every leg",
                             "design choice: covers the linearised leg lengths (measured on the bundled "
                             "manoeuvres, tests/test_cueing_mpc.py)"),
    "joint_margin_deg": Param(1.0, "deg", 0.0, 30.0, "kept from the universal and spherical joints' limits",
                              "design choice: the chain's tracking error is ~0.1 deg"),
    "leg_speed_fraction": Param(0.5, "-", 0.0, 1.0, "share of the valve's no-load speed a leg may use",
                                "design choice: the loaded legs' flow is below the no-load flow", positive=True),
}

__all__ = ["CUE_MARGIN", "MPC_PARAMS"]
