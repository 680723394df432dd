"""The platform's limits in the form the MPC cueing and the workspace metrics use.

Leg lengths l(q) of the pose offsets q = (x, y, z, roll, pitch, yaw) about home are linearised at
home, l ~ l_0 + J q, with J the leg Jacobian from Pinocchio (stewart.physics.kinematics: at home
the Euler-angle rates are the angular velocity, so J is the twist Jacobian). The stroke bounds
are [retracted + margin, retracted + stroke - margin]. `PlatformLimits.leg_lengths` gives the
exact lengths (the joint points from the model), with which the MPC corrects its linearisation
each step, and `joint_coordinates` the universal and spherical joints' (the mechanical limits of
stewart.physics.mechanical_limits), treated the same way. The leg speed limit is the
valve's no-load flow with the whole supply across it, Q_rated sqrt((p_s - p_t) / dp_rated),
into the cap side, v_max = Q / A_cap: an upper bound no loaded leg reaches, so the MPC keeps a
fraction of it (`leg_speed_fraction`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stewart.core.errors import ConfigError

__all__ = ["PlatformLimits", "no_load_speed_m_s", "platform_limits"]


@dataclass(frozen=True)
class PlatformLimits:
    """home_lengths_m (6,), jacobian (6, 6) [m per m or rad] of the offsets, stroke bounds
    min_length_m / max_length_m [m] (margin taken), leg speed limit max_speed_m_s [m/s] (the
    no-load speed), retracted_length_m and stroke_m of the legs."""

    home_lengths_m: np.ndarray
    jacobian: np.ndarray
    min_length_m: float
    max_length_m: float
    max_speed_m_s: float
    retracted_length_m: float
    stroke_m: float
    base_points_m: np.ndarray | None = None  # (6, 3) base joint centres, world
    top_points_m: np.ndarray | None = None  # (6, 3) top joint centres, platform frame
    home_position_m: np.ndarray | None = None  # (3,) platform frame origin at home, world
    barrel_rotations: np.ndarray | None = None  # (6, 3, 3) universal joints' frames at zero angles
    top_axes: np.ndarray | None = None  # (6, 3) spherical joints' housing axes, platform frame
    universal_max_rad: float = math.inf  # [rad] each hinge (stewart.physics.mechanical_limits)
    spherical_max_rad: float = math.inf  # [rad] the spherical joints' cone

    def __post_init__(self):
        for name in ("home_lengths_m", "jacobian", "base_points_m", "top_points_m", "home_position_m",
                     "barrel_rotations", "top_axes"):
            if getattr(self, name) is None:
                continue
            a = np.array(getattr(self, name), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        if not self.min_length_m < self.max_length_m:
            raise ConfigError("the stroke margin leaves no stroke; give a smaller stroke_margin_m",
                              key="stroke_margin_m")


    def _axes(self, offsets):
        """(leg vectors top - base (K, 6, 3), platform rotations (K, 3, 3)) at the pose offsets."""
        q = np.atleast_2d(np.asarray(offsets, dtype=float))
        cr, sr = np.cos(q[:, 3]), np.sin(q[:, 3])
        cp, sp = np.cos(q[:, 4]), np.sin(q[:, 4])
        cy, sy = np.cos(q[:, 5]), np.sin(q[:, 5])
        rot = np.stack([np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
                        np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
                        np.stack([-sp, cp * sr, cp * cr], -1)], axis=1)
        tops = np.einsum("kij,lj->kli", rot, self.top_points_m) + (self.home_position_m + q[:, :3])[:, None, :]
        return tops - self.base_points_m[None], rot

    def leg_lengths(self, offsets) -> np.ndarray:
        """Exact leg lengths (K, 6) [m] at pose offsets (K, 6) (x, y, z, roll, pitch, yaw) about an
        upright home (needs the joint points)."""
        d, _ = self._axes(offsets)
        return np.linalg.norm(d, axis=2)

    def joint_coordinates(self, offsets) -> np.ndarray:
        """(K, 36) smooth joint coordinates at the pose offsets, each 0 at home: the universal
        hinge angles q1 (6), q2 (6) [rad] (as stewart.physics.mechanical_limits.joint_angles) and,
        per spherical joint, the leg axis's components along four directions of the housing's
        tangent plane (24): the joint stays inside its cone when all four are within
        sin(cone) cos(pi/8) (an inscribed octagon)."""
        d, rot = self._axes(offsets)
        e = d / np.linalg.norm(d, axis=2, keepdims=True)
        local = np.einsum("lji,klj->kli", self.barrel_rotations, e)
        q2 = np.arcsin(np.clip(local[..., 0], -1.0, 1.0))
        q1 = np.arctan2(-local[..., 1], local[..., 2])
        in_platform = np.einsum("kji,klj->kli", rot, e)  # R_p^T e
        proj = np.einsum("kli,ldi->kld", in_platform, self._tangents()).reshape(e.shape[0], -1)
        return np.concatenate([q1, q2, proj], axis=1)

    def joint_bounds(self, margin_rad: float) -> np.ndarray:
        """(36,) bounds of |joint_coordinates| for the limits less margin_rad."""
        u = max(self.universal_max_rad - margin_rad, 0.0)
        s = math.sin(max(self.spherical_max_rad - margin_rad, 0.0)) * math.cos(math.pi / 8.0)
        return np.concatenate([np.full(12, u), np.full(24, s)])

    def _tangents(self) -> np.ndarray:
        """(6, 4, 3): four unit directions 45 deg apart in each housing's tangent plane."""
        out = np.empty((6, 4, 3))
        for k, n in enumerate(self.top_axes):
            a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
            a /= np.linalg.norm(a)
            b = np.cross(n, a)
            out[k] = [a, (a + b) / math.sqrt(2.0), b, (b - a) / math.sqrt(2.0)]
        return out


def no_load_speed_m_s(hydraulics) -> float:
    """The valve's no-load extension speed [m/s] of one leg (HydraulicParams)."""
    q = hydraulics.rated_flow_m3_per_s * math.sqrt(
        (hydraulics.supply_pressure_pa - hydraulics.tank_pressure_pa) / hydraulics.rated_pressure_drop_pa)
    return q / hydraulics.cap_area_m2


def platform_limits(platform, hydraulics, stroke_margin_m: float = 0.03, mechanical=None) -> PlatformLimits:
    """The limits of a loaded `stewart.physics.platform_model.Platform` with the true plant's
    HydraulicParams; stroke_margin_m [m] kept from each end of the stroke; mechanical: the joint
    limits (stewart.physics.mechanical_limits.MechanicalLimits, default its defaults)."""
    from stewart.physics.kinematics import PlatformKinematics, pose_from_array
    from stewart.physics.mechanical_limits import JointGeometry, MechanicalLimits

    mechanical = mechanical or MechanicalLimits()
    joints = JointGeometry.from_platform(platform)

    kin = PlatformKinematics.from_platform(platform)
    pose = pose_from_array(np.concatenate([platform.home_position, platform.home_quaternion]))
    jac = kin.leg_jacobian(pose)
    home = kin.leg_lengths(pose)
    lo = platform.retracted_length_m + stroke_margin_m
    hi = platform.retracted_length_m + platform.stroke_m - stroke_margin_m
    if not np.allclose(platform.home_quaternion, [1.0, 0.0, 0.0, 0.0], atol=1e-9):
        raise ConfigError("cueing needs an upright home pose (identity home quaternion); this model's is "
                          f"{list(platform.home_quaternion)}", key="platform")
    return PlatformLimits(home_lengths_m=np.asarray(home, dtype=float), jacobian=jac, min_length_m=lo,
                          max_length_m=hi, max_speed_m_s=no_load_speed_m_s(hydraulics),
                          retracted_length_m=platform.retracted_length_m, stroke_m=platform.stroke_m,
                          base_points_m=np.asarray(platform.base_points, dtype=float),
                          top_points_m=np.asarray(platform.top_points, dtype=float),
                          home_position_m=np.asarray(platform.home_position, dtype=float),
                          barrel_rotations=joints.barrel_rotations, top_axes=joints.top_axes,
                          universal_max_rad=float(mechanical.universal_joint_max_rad),
                          spherical_max_rad=float(mechanical.spherical_joint_max_rad))
