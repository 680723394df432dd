"""The mechanism effects' own terms in the energy audit (issue 16; stewart.sim.energy_audit):
the explicit forces of stewart.physics.mechanism_forces recomputed per effect with its numpy twin
from the step's start state (what the loop wrote into qfrc_applied for the step), and MuJoCo's
joint friction, damping and springs split by the joints they act on.

- spherical-joint friction: its work h v1 . F is dissipated ("joint_friction", >= 0 to first order);
- the mount's dead-zone spring (play and stiffness): stored 1/2 k dz(d)^2 ("mount_spring"); the
  explicit step's defect against its work, U(q1) - U(q0) + h v1 . F(q0), is put in
  ("explicit_springs": the symplectic Euler error of an explicit spring, second order in dq);
- end-stop cushions, F = k_end (e/d) e - c_end (e/d) v: the spring part stored, k_end e^3 / (3 d)
  ("cushion"), its defect in "explicit_springs", the damper's -h v1 . F_c dissipated ("cushion_damping");
- MuJoCo's frictionloss rows and joint damping on the universal-joint hinges ("joint_friction"),
  on the mount slides ("mount_damping"), the rest (the cylinders' seals) "friction"; the mount
  slides' MuJoCo springs (compliance without play) are taken out of "potential" into "mount_spring".
"""

from __future__ import annotations

import numpy as np

from stewart.physics import mechanism_forces as mf

__all__ = ["MechanismTerms"]


class MechanismTerms:
    """Per-effect terms of one run; `constants`: the loop's mechanism constants (or None)."""

    def __init__(self, platform, model, constants):
        self.c = None if constants is None else np.array(constants, dtype=float)
        self.nv = model.nv
        self.hinge = np.asarray(platform.hinge_dof_adr, dtype=int).reshape(-1)
        mount_dof = getattr(platform, "mount_dof_adr", None)
        mount_q = getattr(platform, "mount_qpos_adr", None)
        self.mount = np.zeros(0, dtype=int) if mount_dof is None else np.asarray(mount_dof, dtype=int)
        self.mount_q = np.zeros(0, dtype=int) if mount_q is None else np.asarray(mount_q, dtype=int)
        jnt = model.dof_jntid[self.mount] if self.mount.size else np.zeros(0, dtype=int)
        self.mount_k = model.jnt_stiffness[jnt] if jnt.size else np.zeros(0)
        self.mount_ref = model.qpos_spring[self.mount_q] if self.mount_q.size else np.zeros(0)
        self.slide_q = np.asarray(platform.slide_qpos_adr, dtype=int)
        self.slide_v = np.asarray(platform.slide_dof_adr, dtype=int)
        self._only = {}
        if self.c is not None:
            for flag in (mf._SPH, mf._MOUNT, mf._CUSH):
                if self.c[flag]:
                    only = self.c.copy()
                    only[[mf._SPH, mf._MOUNT, mf._CUSH]] = 0.0
                    only[flag] = 1.0
                    self._only[flag] = only

    def mujoco_spring_energy(self, qpos) -> float:
        """The mount slides' MuJoCo spring energy [J] (part of MjData.energy[0])."""
        if not self.mount_q.size:
            return 0.0
        d = qpos[self.mount_q] - self.mount_ref
        return 0.5 * float(np.sum(self.mount_k * d * d))

    def dead_zone_energy(self, qpos) -> float:
        c = self.c
        if c is None or mf._MOUNT not in self._only:
            return 0.0
        d, half = qpos[self.mount_q], c[mf._HALF]
        dz = np.where(d > half, d - half, np.where(d < -half, d + half, 0.0))
        return 0.5 * c[mf._KM] * float(np.sum(dz * dz))

    def cushion_energy(self, qpos) -> float:
        c = self.c
        if c is None or mf._CUSH not in self._only:
            return 0.0
        x, d = qpos[self.slide_q], c[mf._CLEN]
        e = np.maximum(d - x, 0.0) + np.maximum(x - (c[mf._STROKE] - d), 0.0)
        return c[mf._CK] * float(np.sum(e**3)) / (3.0 * d)

    def terms(self, term: dict, qpos0, qvel0, qpos1, qvel1, h) -> None:
        """Add the explicit effects' terms of one step [J] to term."""
        for flag, only in self._only.items():
            force = mf.mechanism_forces(qpos0, qvel0, only, self.nv)
            work = h * float(qvel1 @ force)
            if flag == mf._SPH:
                term["joint_friction"] -= work
            elif flag == mf._MOUNT:
                term["explicit_springs"] += work + self.dead_zone_energy(qpos1) - self.dead_zone_energy(qpos0)
            else:  # the cushion: spring and damper parts
                c, x0, v0 = self.c, qpos0[self.slide_q], qvel0[self.slide_v]
                d = c[mf._CLEN]
                e_lo, e_hi = np.maximum(d - x0, 0.0), np.maximum(x0 - (c[mf._STROKE] - d), 0.0)
                spring = c[mf._CK] * (e_lo**2 - e_hi**2) / d
                damper = -c[mf._CC] * (e_lo + e_hi) / d * v0
                v1 = qvel1[self.slide_v]
                term["cushion_damping"] -= h * float(v1 @ damper)
                term["explicit_springs"] += h * float(v1 @ spring) + self.cushion_energy(qpos1) \
                    - self.cushion_energy(qpos0)

    def split_dissipation(self, per_dof) -> tuple[float, float, float]:
        """(seals and the rest, universal hinges, mounts) [J] of a per-dof dissipation (nv,)."""
        hinge, mount = float(np.sum(per_dof[self.hinge])), float(np.sum(per_dof[self.mount]))
        return float(np.sum(per_dof)) - hinge - mount, hinge, mount
