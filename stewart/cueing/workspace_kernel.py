"""Leg lengths and joint coordinates at pose offsets, compiled (numba): the numpy methods
`PlatformLimits.leg_lengths` and `PlatformLimits.joint_coordinates` (workspace.py) are the readable
twins; tests/test_cueing_mpc.py checks that both give the same numbers (1e-12). The MPC evaluates
them along its plan every cueing period (~5 us here against ~1 ms of small numpy calls).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["lengths_and_joints"]


@njit(cache=True)
def lengths_and_joints(offsets, joint_rows, home, base, top, barrel, tangents, lengths_out, joints_out):
    """Leg lengths (K, 6) into lengths_out and the joint coordinates (len(joint_rows), 36) of the
    rows `joint_rows` into joints_out, for pose offsets (K, 6) about the home position (3,)."""
    k_all = offsets.shape[0]
    rot = np.empty((3, 3))
    e = np.empty((6, 3))
    j = 0
    for k in range(k_all):
        cr, sr = math.cos(offsets[k, 3]), math.sin(offsets[k, 3])
        cp, sp = math.cos(offsets[k, 4]), math.sin(offsets[k, 4])
        cy, sy = math.cos(offsets[k, 5]), math.sin(offsets[k, 5])
        rot[0, 0], rot[0, 1], rot[0, 2] = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
        rot[1, 0], rot[1, 1], rot[1, 2] = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
        rot[2, 0], rot[2, 1], rot[2, 2] = -sp, cp * sr, cp * cr
        for leg in range(6):
            norm2 = 0.0
            for i in range(3):
                d = (rot[i, 0] * top[leg, 0] + rot[i, 1] * top[leg, 1] + rot[i, 2] * top[leg, 2]
                     + home[i] + offsets[k, i] - base[leg, i])
                e[leg, i] = d
                norm2 += d * d
            length = math.sqrt(norm2)
            lengths_out[k, leg] = length
            for i in range(3):
                e[leg, i] /= length
        if j < joint_rows.shape[0] and joint_rows[j] == k:
            for leg in range(6):
                lx = barrel[leg, 0, 0] * e[leg, 0] + barrel[leg, 1, 0] * e[leg, 1] + barrel[leg, 2, 0] * e[leg, 2]
                ly = barrel[leg, 0, 1] * e[leg, 0] + barrel[leg, 1, 1] * e[leg, 1] + barrel[leg, 2, 1] * e[leg, 2]
                lz = barrel[leg, 0, 2] * e[leg, 0] + barrel[leg, 1, 2] * e[leg, 1] + barrel[leg, 2, 2] * e[leg, 2]
                joints_out[j, 6 + leg] = math.asin(min(max(lx, -1.0), 1.0))
                joints_out[j, leg] = math.atan2(-ly, lz)
                px = rot[0, 0] * e[leg, 0] + rot[1, 0] * e[leg, 1] + rot[2, 0] * e[leg, 2]
                py = rot[0, 1] * e[leg, 0] + rot[1, 1] * e[leg, 1] + rot[2, 1] * e[leg, 2]
                pz = rot[0, 2] * e[leg, 0] + rot[1, 2] * e[leg, 1] + rot[2, 2] * e[leg, 2]
                for d in range(4):
                    joints_out[j, 12 + 4 * leg + d] = (px * tangents[leg, d, 0] + py * tangents[leg, d, 1]
                                                        + pz * tangents[leg, d, 2])
            j += 1
