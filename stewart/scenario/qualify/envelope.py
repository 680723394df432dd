"""The motion envelope from first principles: how far (stroke and joints), how fast (valve flow and
pump) and how hard (supply pressure) the platform can move along a direction of its six degrees of
freedom, about the home pose. The qualification battery measures the same figures in the
simulation and compares (docs/qualification.md, "Excursion limits").

Directions are offsets d (6,) in the home frame: x, y, z [m], roll, pitch, yaw [rad] (the
trajectories' convention, stewart.motion.base: R_off = Rz(yaw) Ry(pitch) Rx(roll)).

- `excursion(...)`: the largest s >= 0 with the pose at offset s d inside the workspace: every leg
  length in [retracted, retracted + stroke] (`stroke_margin_m` shrinks both ends) and the joint and
  clearance limits of stewart.physics.mechanical_limits; a scan along the ray refined 32-fold per
  round (the stroke-limited workspace of a hexapod is star-shaped about its neutral pose).
- `velocity_limit(...)`: the largest rate s' of the offset along d with every leg inside its
  steady valve-limited speed at full opening (u = +-u_max, the leg's static load; the steady
  operating point of stewart.physics.linearization.linearize), and, with a pump, the total oil
  flow (cap side for extending legs, rod side for retracting ones) within the pump's flow.
- `acceleration_limit(...)`: the largest s'' at rest with every leg force within the stall force
  of its cylinder (A1 ps - A2 pt extending, A1 pt - A2 ps retracting): the rigid body's inertia
  (Pinocchio RNEA about the home pose, J^-T) on top of the static load. The legs' own inertia and
  friction are left out (a few per cent of the payload's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from stewart.core.errors import ConfigError, ReachabilityError
from stewart.physics.kinematics import pose_from_array
from stewart.physics.linearization import linearize
from stewart.physics.mechanical_limits import check_mechanical_limits

__all__ = ["Limit", "acceleration_limit", "excursion", "offset_poses", "velocity_limit"]

_SCAN = 32  # steps along the ray per round
_ROUNDS = 8  # 32^-8 of the span: below 1e-12 m or rad


@dataclass(frozen=True)
class Limit:
    """A limit along a direction: value (>= 0) [m, rad, m/s, rad/s, m/s^2 or rad/s^2 per unit of
    the direction] and what binds it (e.g. 'leg 3 extension', 'valve of leg 2', 'pump')."""

    value: float
    binding: str


def offset_poses(home_pose, offsets) -> tuple[np.ndarray, np.ndarray]:
    """World positions (N, 3) [m] and quaternions wxyz (N, 4) of offsets (N, 6) from home_pose (7,)."""
    off = np.atleast_2d(np.asarray(offsets, dtype=float))
    home_pose = np.asarray(home_pose, dtype=float)
    r_home = Rotation.from_quat(home_pose[3:], scalar_first=True)
    r_off = Rotation.from_euler("ZYX", off[:, [5, 4, 3]])  # intrinsic z-y'-x'' = Rz Ry Rx
    pos = home_pose[:3] + r_home.apply(off[:, :3])
    quat = (r_home * r_off).as_quat(scalar_first=True)
    return pos, quat


def _violation(kinematics, geometry, limits, home_pose, offsets, margin_m: float) -> list[str | None]:
    """Per offset (N, 6): None inside the workspace, else what it violates (stroke first)."""
    pos, quat = offset_poses(home_pose, offsets)
    lengths = kinematics.leg_lengths_many(pos, quat)
    lo = kinematics.retracted_length_m + margin_m
    hi = kinematics.retracted_length_m + kinematics.stroke_m - margin_m
    out: list[str | None] = [None] * len(pos)
    inside = []
    for i in range(len(pos)):
        low, high = lengths[i] < lo, lengths[i] > hi
        if low.any() or high.any():
            k = int(np.argmax(np.maximum(lo - lengths[i], lengths[i] - hi)))
            out[i] = f"leg {k + 1} {'retraction' if lengths[i, k] < lo else 'extension'} (stroke)"
        else:
            inside.append(i)
    for i in inside:  # the joint and clearance limits only where the stroke holds
        try:
            check_mechanical_limits([0.0], pos[i:i + 1], quat[i:i + 1], geometry, limits)
        except ReachabilityError as exc:
            out[i] = str(exc).split(" at t = ")[0]
    return out


def excursion(kinematics, geometry, limits, home_pose, direction, *, span: float,
              stroke_margin_m: float = 0.0) -> Limit:
    """The largest s in [0, span] with home + s direction inside the workspace (module docstring);
    `span` bounds the search (e.g. 1 m or 1 rad per unit direction). ConfigError when the home pose
    itself is outside."""
    d = np.asarray(direction, dtype=float)
    if _violation(kinematics, geometry, limits, home_pose, [0.0 * d], stroke_margin_m)[0] is not None:
        raise ConfigError("the home pose is outside the workspace; no excursion can be measured from it")
    lo, hi, why = 0.0, float(span), None
    for _ in range(_ROUNDS):  # each round narrows [lo, hi] to one of _SCAN steps
        s = np.linspace(lo, hi, _SCAN + 1)
        bad = _violation(kinematics, geometry, limits, home_pose, s[1:, None] * d, stroke_margin_m)
        first = next((i for i, b in enumerate(bad) if b is not None), None)
        if first is None:
            if why is None:
                return Limit(float(span), "search span")
            lo = s[-1]
            break
        lo, hi, why = s[first], s[first + 1], bad[first]
        if hi - lo <= 1e-12 * max(1.0, span):
            break
    return Limit(float(lo), str(why))


def _steady_speeds(hydraulics, hold_forces_n, u_max: float, x0: np.ndarray) -> np.ndarray:
    """(6, 2): each leg's steady speed [m/s] at full opening, extending (> 0) and retracting (< 0)."""
    out = np.empty((len(hold_forces_n), 2))
    for k, (force, x) in enumerate(zip(hold_forces_n, x0)):
        x = min(max(float(x), 0.0), hydraulics.stroke_m)
        for j, u in enumerate((u_max, -u_max)):
            # mass only sets the linear model's dynamics, not the steady point; 1 kg is enough
            out[k, j] = linearize(hydraulics, x, u, 1.0, load_force_n=float(force)).v0
    return out


def velocity_limit(kinematics, home_pose, direction, hydraulics, hold_forces_n, piston_positions_m, *,
                   u_max: float = 1.0, pump_flow_m3_s: float | None = None) -> Limit:
    """The largest steady rate along `direction` (module docstring); hold_forces_n (6,) [N] the
    legs' static loads (pushing), piston_positions_m (6,) [m] at home, u_max the controller's
    output limit, pump_flow_m3_s the pump's largest flow (None: an ideal supply)."""
    pose = pose_from_array(home_pose)
    d = np.asarray(direction, dtype=float)
    # leg rates per unit rate along d: the Jacobian maps world twists; d is in the home frame
    rot = pose.rotation
    twist = np.concatenate([rot @ d[:3], rot @ d[3:]])  # small-offset rates: Euler rates = omega
    rates = kinematics.leg_jacobian(pose) @ twist
    speeds = _steady_speeds(hydraulics, hold_forces_n, u_max, piston_positions_m)
    best, why = math.inf, "none"
    for k, r in enumerate(rates):
        if abs(r) < 1e-12:
            continue
        v = speeds[k, 0] / r if r > 0 else speeds[k, 1] / r
        if v < best:
            best, why = v, f"valve flow of leg {k + 1} ({'extending' if r > 0 else 'retracting'})"
    if pump_flow_m3_s is not None:
        a1, a2 = hydraulics.cap_area_m2, hydraulics.rod_area_m2
        flow = float(np.sum(np.where(rates > 0, a1 * rates, -a2 * rates)))  # [m^3/s] per unit rate
        if flow > 0 and pump_flow_m3_s / flow < best:
            best, why = pump_flow_m3_s / flow, "pump flow"
    return Limit(float(best), why)


def acceleration_limit(kinematics, home_pose, direction, hydraulics, hold_forces_n) -> Limit:
    """The largest acceleration at rest along `direction` (module docstring)."""
    pose = pose_from_array(home_pose)
    d = np.asarray(direction, dtype=float)
    rot = pose.rotation
    acc = np.concatenate([rot @ d[:3], rot @ d[3:]])
    p, q = np.asarray(home_pose[:3])[None], np.asarray(home_pose[3:])[None]
    zero = np.zeros((1, 6))
    w_acc = kinematics.platform_wrenches(p, q, zero, acc[None])[0] - kinematics.platform_wrenches(p, q, zero, zero)[0]
    per_unit = np.linalg.solve(kinematics.leg_jacobian(pose).T, w_acc)  # leg forces [N] per unit acceleration
    ps, pt = hydraulics.supply_pressure_pa, hydraulics.tank_pressure_pa
    a1, a2 = hydraulics.cap_area_m2, hydraulics.rod_area_m2
    f_max, f_min = a1 * ps - a2 * pt, a1 * pt - a2 * ps
    best, why = math.inf, "none"
    for k, (f, hold) in enumerate(zip(per_unit, hold_forces_n)):
        if abs(f) < 1e-9:
            continue
        s = (f_max - hold) / f if f > 0 else (f_min - hold) / f
        if s < best:
            best, why = s, f"supply pressure on leg {k + 1} ({'pushing' if f > 0 else 'pulling'})"
    return Limit(float(max(best, 0.0)), why)
