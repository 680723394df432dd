"""The cue a pose trajectory gives at a reference point: specific force and angular rate in the
cab (platform) frame.

For the platform frame's origin at p with attitude R, angular velocity omega and acceleration
alpha (world axes, stewart.motion's PoseSamples) and the reference point r in the platform frame:

    a_ref = p'' + alpha x (R r) + omega x (omega x (R r))      (the point's acceleration)
    f_cab = R^T (a_ref - g_world),  g_world = (0, 0, -g)       (what an accelerometer there reads)
    omega_cab = R^T omega                                       (what a gyro there reads)

This is what MuJoCo's accelerometer and gyro at a site compute from the simulated motion, so the
same function gives the commanded cue (from the set points) and checks the felt one.
"""

from __future__ import annotations

import numpy as np

from stewart.cueing.vehicle import GRAVITY_M_S2

__all__ = ["pose_cues"]


def pose_cues(samples, reference_point_m, gravity_m_s2: float = GRAVITY_M_S2) -> tuple[np.ndarray, np.ndarray]:
    """(specific force (N, 3) [m/s^2], angular rate (N, 3) [rad/s]) in the cab frame at the
    reference point (3,) [m, platform frame] of a PoseSamples."""
    rot = samples.rotation_matrices()
    r_w = rot @ np.asarray(reference_point_m, dtype=float)
    w = samples.angular_velocity
    acc = (samples.linear_acceleration + np.cross(samples.angular_acceleration, r_w)
           + np.cross(w, np.cross(w, r_w)))
    acc[:, 2] += gravity_m_s2
    f_cab = np.einsum("nji,nj->ni", rot, acc)
    w_cab = np.einsum("nji,nj->ni", rot, w)
    return f_cab, w_cab
