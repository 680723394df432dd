"""Mechanical limits of the legs: base universal-joint hinge angles, top spherical-joint cone angle
and the clearance between leg axes, checked over pose samples (vectorised).

Geometry (models/stewart_platform.xml): leg k runs from its base joint centre B_k (world) to its top
joint centre P_k (platform frame). The base universal joint is the two hinges legK_u1 (about the
barrel frame's x axis) and legK_u2 (about the once-rotated y axis); the barrel frame's z axis is the
leg axis at zero hinge angles. With R_k the barrel frame at zero angles (world) and e the unit leg
axis, R_k^T e = (sin q2, -sin q1 cos q2, cos q1 cos q2), so

    q2 = asin(e_x'),   q1 = atan2(-e_y', e_z')          (e' = R_k^T e)

(exactly MuJoCo's hinge angles of an assembled chain; tests/test_mechanical_limits.py). The top
spherical joint (a rod-end bearing) tilts by the angle between the leg axis and its housing axis n_k,
the leg axis at the home pose expressed in the platform frame: cone = acos(e . R_p n_k). The leg
clearance is the minimum distance between the 15 pairs of leg-axis segments B_k P_k (segment-segment
distance, Ericson, Real-Time Collision Detection, 5.1.9).

Defaults (`MechanicalLimits()`), where they come from:
- universal joint: +-40 deg per hinge. The MJCF's u_joint class notes that a real clevis allows
  about +-0.7 rad (40 deg); hexapod universal joints of this size class are typically specified at
  +-35..45 deg. The hinges in the MJCF stay unlimited (a limit there would add constraint rows and
  change today's runs; this check refuses a trajectory before it runs instead).
- spherical joint: a 30 deg cone. Rod-end spherical bearings used on hexapod legs allow a tilt of
  typically 25-30 deg (own choice at the upper end of that range).
- leg clearance: 0.10 m between leg axes = two barrel-tube radii of the MJCF (2 x 45 mm) plus 10 mm.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numba import njit

from stewart.core.errors import ConfigError, ReachabilityError
from stewart.core.numba_ready import is_ready
from stewart.core.rotations import quat_to_matrix

__all__ = ["JointGeometry", "MechanicalLimits", "angles_and_distances", "check_mechanical_limits",
           "joint_angles", "leg_axis_distances"]

N_LEGS = 6
PAIRS = tuple((a, b) for a in range(N_LEGS) for b in range(a + 1, N_LEGS))


@dataclass(frozen=True)
class MechanicalLimits:
    """Joint and clearance limits (module docstring for the sources).

    universal_joint_max_rad   |hinge angle| of each base universal-joint hinge [rad], (0, pi/2).
    spherical_joint_max_rad   top spherical-joint cone angle [rad], (0, pi/2).
    leg_clearance_min_m       minimum distance between two leg axes [m], >= 0 (0 = unchecked).
    """

    universal_joint_max_rad: float = math.radians(40.0)
    spherical_joint_max_rad: float = math.radians(30.0)
    leg_clearance_min_m: float = 0.10

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            val = getattr(self, f.name)
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
                raise ConfigError(f"MechanicalLimits.{f.name} must be a finite number, got {val!r}")
            object.__setattr__(self, f.name, float(val))
        for name in ("universal_joint_max_rad", "spherical_joint_max_rad"):
            if not 0.0 < getattr(self, name) < 0.5 * math.pi:
                raise ConfigError(f"MechanicalLimits.{name} = {getattr(self, name)!r} is out of range; "
                                  "valid: (0, pi/2) [rad], e.g. 0.698 (40 deg)")
        if self.leg_clearance_min_m < 0.0:
            raise ConfigError(f"MechanicalLimits.leg_clearance_min_m = {self.leg_clearance_min_m!r} is "
                              "out of range; valid: >= 0 [m] (0 = unchecked)")

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> MechanicalLimits:
        if not isinstance(d, Mapping):
            raise ConfigError(f"MechanicalLimits.from_dict needs a mapping, got {type(d).__name__}")
        unknown = sorted(k for k in d if k not in cls.field_names())
        if unknown:
            raise ConfigError(f"unknown mechanical limit(s) {', '.join(map(repr, unknown))}; "
                              f"valid: {', '.join(cls.field_names())}")
        return cls(**dict(d))


@dataclass(frozen=True, eq=False)
class JointGeometry:
    """base_points (6, 3) world [m]; top_points (6, 3) platform frame [m]; barrel_rotations
    (6, 3, 3) barrel frames at zero hinge angles (world); top_axes (6, 3) spherical-joint housing
    axes (unit, platform frame)."""

    base_points: np.ndarray
    top_points: np.ndarray
    barrel_rotations: np.ndarray
    top_axes: np.ndarray

    @classmethod
    def from_platform(cls, platform) -> JointGeometry:
        """From a `stewart.physics.platform_model.Platform`: barrel frames from the MJCF (bodies
        legK_barrel at qpos0), housing axes from the leg axes at the home pose."""
        model = platform.model
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        rots = []
        for k in range(N_LEGS):
            bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"leg{k + 1}_barrel")
            if bid < 0:
                raise ConfigError(f"the model has no body 'leg{k + 1}_barrel' (the universal joint's frame)")
            rots.append(data.xmat[bid].reshape(3, 3).copy())
        base = np.array(platform.base_points, dtype=float)
        top = np.array(platform.top_points, dtype=float)
        r_home = quat_to_matrix(np.asarray(platform.home_quaternion, dtype=float)[None])[0]
        p_world = (r_home @ top.T).T + np.asarray(platform.home_position, dtype=float)
        d = p_world - base
        axes_world = d / np.linalg.norm(d, axis=1, keepdims=True)
        return cls(base, top, np.array(rots), (r_home.T @ axes_world.T).T)


def _leg_axes(geometry: JointGeometry, positions, quaternions):
    """Top points (N, 6, 3) world, unit leg axes (N, 6, 3), platform rotations (N, 3, 3)."""
    rot = quat_to_matrix(np.asarray(quaternions, dtype=float))
    top = geometry.top_points @ np.swapaxes(rot, 1, 2) + np.asarray(positions, dtype=float)[:, None, :]
    d = top - geometry.base_points
    return top, d / np.linalg.norm(d, axis=-1, keepdims=True), rot


def joint_angles(geometry: JointGeometry, positions, quaternions, *, axes=None):
    """(q1, q2, cone), each (N, 6) [rad]: universal-joint hinge angles u1, u2 and the spherical
    joint's cone angle for platform positions (N, 3) [m] and quaternions wxyz (N, 4); axes: their
    `_leg_axes` when the caller has them."""
    _, e, rot = _leg_axes(geometry, positions, quaternions) if axes is None else axes
    local = np.einsum("kji,nkj->nki", geometry.barrel_rotations, e)  # R_k^T e
    q2 = np.arcsin(np.clip(local[..., 0], -1.0, 1.0))
    q1 = np.arctan2(-local[..., 1], local[..., 2])
    housing = np.einsum("nij,kj->nki", rot, geometry.top_axes)
    cone = np.arccos(np.clip(np.einsum("nki,nki->nk", e, housing), -1.0, 1.0))
    return q1, q2, cone


def _dot(x, y):
    return x[..., 0] * y[..., 0] + x[..., 1] * y[..., 1] + x[..., 2] * y[..., 2]


def _segment_distance(p1, q1, p2, q2):
    """Minimum distance between segments p1-q1 and p2-q2, broadcast over leading axes (..., 3)."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = _dot(d1, d1)
    e = _dot(d2, d2)
    f = _dot(d2, r)
    c = _dot(d1, r)
    b = _dot(d1, d2)
    denom = a * e - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(denom > 1e-12 * a * e, np.clip((b * f - c * e) / denom, 0.0, 1.0), 0.0)
        t = (b * s + f) / e
        s = np.where(t < 0.0, np.clip(-c / a, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / a, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    gap = (p1 + d1 * s[..., None]) - (p2 + d2 * t[..., None])
    return np.sqrt(_dot(gap, gap))


@njit(cache=True, nogil=True)
def _pair_distances(base, top, ia, ib, out):
    """`_segment_distance` for every sample and pair, compiled (the same formulas, in scalars;
    tests compare the two): out (N, P) [m]."""
    for n in range(top.shape[0]):
        for j in range(ia.shape[0]):
            a, b = ia[j], ib[j]
            aa = ee = f = c = bb = 0.0
            for i in range(3):
                d1 = top[n, a, i] - base[a, i]
                d2 = top[n, b, i] - base[b, i]
                r = base[a, i] - base[b, i]
                aa += d1 * d1
                ee += d2 * d2
                f += d2 * r
                c += d1 * r
                bb += d1 * d2
            denom = aa * ee - bb * bb
            sv = min(max((bb * f - c * ee) / denom, 0.0), 1.0) if denom > 1e-12 * aa * ee else 0.0
            tv = (bb * sv + f) / ee
            if tv < 0.0:
                sv = min(max(-c / aa, 0.0), 1.0)
            elif tv > 1.0:
                sv = min(max((bb - c) / aa, 0.0), 1.0)
            tv = min(max(tv, 0.0), 1.0)
            g2 = 0.0
            for i in range(3):
                g = (base[a, i] + (top[n, a, i] - base[a, i]) * sv) - (base[b, i] + (top[n, b, i] - base[b, i]) * tv)
                g2 += g * g
            out[n, j] = math.sqrt(g2)


@njit(cache=True, nogil=True)
def _angle_rows(rot, trans, top_local, base, barrel_rot, top_axes, q1, q2, cone, top):
    """`joint_angles` in one pass, compiled (the same formulas, in scalars; tests compare the
    two): q1, q2, cone (N, 6) [rad] and the world top points top (N, 6, 3) [m] for platform
    rotations rot (N, 3, 3) and positions trans (N, 3)."""
    for n in range(rot.shape[0]):
        for k in range(top_local.shape[0]):
            for i in range(3):
                w = trans[n, i] + rot[n, i, 0] * top_local[k, 0] + rot[n, i, 1] * top_local[k, 1] \
                    + rot[n, i, 2] * top_local[k, 2]
                top[n, k, i] = w
            d0, d1, d2 = top[n, k, 0] - base[k, 0], top[n, k, 1] - base[k, 1], top[n, k, 2] - base[k, 2]
            ell = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            e0, e1, e2 = d0 / ell, d1 / ell, d2 / ell
            lx = barrel_rot[k, 0, 0] * e0 + barrel_rot[k, 1, 0] * e1 + barrel_rot[k, 2, 0] * e2  # R_k^T e
            ly = barrel_rot[k, 0, 1] * e0 + barrel_rot[k, 1, 1] * e1 + barrel_rot[k, 2, 1] * e2
            lz = barrel_rot[k, 0, 2] * e0 + barrel_rot[k, 1, 2] * e1 + barrel_rot[k, 2, 2] * e2
            q2[n, k] = math.asin(min(max(lx, -1.0), 1.0))
            q1[n, k] = math.atan2(-ly, lz)
            h0 = rot[n, 0, 0] * top_axes[k, 0] + rot[n, 0, 1] * top_axes[k, 1] + rot[n, 0, 2] * top_axes[k, 2]
            h1 = rot[n, 1, 0] * top_axes[k, 0] + rot[n, 1, 1] * top_axes[k, 1] + rot[n, 1, 2] * top_axes[k, 2]
            h2 = rot[n, 2, 0] * top_axes[k, 0] + rot[n, 2, 1] * top_axes[k, 1] + rot[n, 2, 2] * top_axes[k, 2]
            c = e0 * h0 + e1 * h1 + e2 * h2  # e . (R_p n_k), the housing axis in the world
            cone[n, k] = math.acos(min(max(c, -1.0), 1.0))


def leg_axis_distances(geometry: JointGeometry, positions, quaternions, *, axes=None) -> np.ndarray:
    """(N, 15) [m] minimum distance between the leg-axis segments of each pair in PAIRS; axes:
    their `_leg_axes` when the caller has them."""
    top, _, _ = _leg_axes(geometry, positions, quaternions) if axes is None else axes
    ia = np.array([a for a, _ in PAIRS], dtype=np.int64)
    ib = np.array([b for _, b in PAIRS], dtype=np.int64)
    out = np.empty((top.shape[0], ia.size))
    _pair_distances(np.ascontiguousarray(geometry.base_points, dtype=float), np.ascontiguousarray(top),
                    ia, ib, out)
    return out


# Samples below which `angles_and_distances` takes the numpy twins while numba's cache lacks the
# kernels: they cost ~4.4 us per sample more (2-core VM: 211 against 35 ms for 40k samples) where
# compiling the two kernels costs ~1.0 s of CPU once per machine, so a first run on a new install
# loses at most ~0.45 s by them and a short one saves the compilation (rent or buy).
COLD_NUMPY_SAMPLES = 100_000


def angles_and_distances(geometry: JointGeometry, positions, quaternions, *, compiled: bool | None = None):
    """(q1, q2, cone) as `joint_angles` and the distances of `leg_axis_distances`: compiled, one
    pass for the angles and the top points, one for the 15 pair distances; or their numpy twins
    (the same formulas, equal to rounding: tests/test_references.py). compiled=None: the kernels
    when numba's cache holds them (or this process compiled them) or there are more than
    COLD_NUMPY_SAMPLES samples, numpy otherwise (the first run after installing compiles nothing
    for its checks; the warm-up compiles them)."""
    rot = quat_to_matrix(np.asarray(quaternions, dtype=float))
    trans = np.ascontiguousarray(positions, dtype=float)
    n = trans.shape[0]
    q1, q2, cone, top = np.empty((n, N_LEGS)), np.empty((n, N_LEGS)), np.empty((n, N_LEGS)), np.empty((n, N_LEGS, 3))
    base = np.ascontiguousarray(geometry.base_points, dtype=float)
    ia = np.array([a for a, _ in PAIRS], dtype=np.int64)
    ib = np.array([b for _, b in PAIRS], dtype=np.int64)
    dist = np.empty((n, ia.size))
    angle_args = (rot, trans, np.ascontiguousarray(geometry.top_points, dtype=float), base,
                  np.ascontiguousarray(geometry.barrel_rotations, dtype=float),
                  np.ascontiguousarray(geometry.top_axes, dtype=float), q1, q2, cone, top)
    if compiled is None:
        compiled = n > COLD_NUMPY_SAMPLES or (
            is_ready(_angle_rows, angle_args) and is_ready(_pair_distances, (base, top, ia, ib, dist)))
    if not compiled:
        axes = _leg_axes(geometry, trans, np.asarray(quaternions, dtype=float))
        q1, q2, cone = joint_angles(geometry, trans, quaternions, axes=axes)
        top = axes[0]
        dist = _segment_distance(base[ia][None], top[:, ia], base[ib][None], top[:, ib])
        return q1, q2, cone, dist
    _angle_rows(*angle_args)
    _pair_distances(base, top, ia, ib, dist)
    return q1, q2, cone, dist


def check_mechanical_limits(t, positions, quaternions, geometry: JointGeometry,
                            limits: MechanicalLimits, *, angles=None) -> dict[str, float]:
    """Raise ReachabilityError at the first sample time (N,) [s] where a hinge, a spherical joint
    or a leg pair exceeds its limit (the message names the time, the joint or pair and the value);
    return the worst values otherwise: {'universal_joint_max_rad', 'spherical_joint_max_rad',
    'leg_clearance_min_m'}. angles: `angles_and_distances(geometry, positions, quaternions)` when
    the caller computed them already (e.g. beside other work: the kernels release the GIL)."""
    t = np.asarray(t, dtype=float).reshape(-1)
    q1, q2, cone, dist = angles_and_distances(geometry, positions, quaternions) if angles is None else angles
    hinge = np.maximum(np.abs(q1), np.abs(q2))
    found = []  # (row, message) of each kind's first violation
    bad = hinge > limits.universal_joint_max_rad
    if bad.any():
        i, k = np.argwhere(bad)[0]
        name, val = ("u1", q1[i, k]) if abs(q1[i, k]) >= abs(q2[i, k]) else ("u2", q2[i, k])
        found.append((i, f"leg {k + 1} universal joint hinge leg{k + 1}_{name} at {math.degrees(val):.2f} deg "
                         f"exceeds +-{math.degrees(limits.universal_joint_max_rad):.2f} deg "
                         "(mechanical_limits.universal_joint_max_rad)"))
    bad = cone > limits.spherical_joint_max_rad
    if bad.any():
        i, k = np.argwhere(bad)[0]
        found.append((i, f"leg {k + 1} spherical joint tilted {math.degrees(cone[i, k]):.2f} deg, beyond its "
                         f"{math.degrees(limits.spherical_joint_max_rad):.2f} deg cone "
                         "(mechanical_limits.spherical_joint_max_rad)"))
    bad = dist < limits.leg_clearance_min_m
    if bad.any():
        i, j = np.argwhere(bad)[0]
        a, b = PAIRS[j]
        found.append((i, f"legs {a + 1} and {b + 1} pass {1e3 * dist[i, j]:.1f} mm apart (leg axes), below "
                         f"the clearance {1e3 * limits.leg_clearance_min_m:.1f} mm "
                         "(mechanical_limits.leg_clearance_min_m)"))
    if found:
        i, message = min(found, key=lambda f: f[0])
        raise ReachabilityError(f"{message} at t = {t[i]:.4f} s; reduce the trajectory's amplitude or "
                                "move its centre towards the neutral pose")
    return {"universal_joint_max_rad": float(hinge.max(initial=0.0)),
            "spherical_joint_max_rad": float(cone.max(initial=0.0)),
            "leg_clearance_min_m": float(dist.min(initial=np.inf))}
