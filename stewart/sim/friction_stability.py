"""Stability of the viscous seal friction applied explicitly in the leg force (issue 16).

The hydraulics kernel writes `- b v_{n+1}` into the leg force of the next step
(HydraulicParams.viscous_friction = "explicit"): for the piston's slide joints that is explicit
damping, stable while `h b lambda_max < 2`, lambda_max the largest eigenvalue of the slides' block
of the constrained inverse inertia `M^-1 - M^-1 Jc^T (Jc M^-1 Jc^T)^-1 Jc M^-1` (Jc: the six
loop closures, rigid): the inverse of the smallest mass a slide force accelerates. On the bundled
platform that mass is ~300 kg (platform, payload and rod shares: b up to ~3e5 N s/m at 2 ms); on a
compliant base mount it is about the 15 kg barrel. `check_explicit_friction` refuses a plant
beyond the limit with the key, the limit and the fix (docs/hydraulics.md 9.3).
"""

from __future__ import annotations

import mujoco
import numpy as np

from stewart.core.errors import ConfigError

__all__ = ["check_explicit_friction", "slide_inverse_mass"]


def slide_inverse_mass(platform) -> float:
    """lambda_max [1/kg] of the slides' constrained inverse inertia at the home pose."""
    model = platform.model
    data = mujoco.MjData(model)
    platform.reset_home(data)
    mujoco.mj_forward(model, data)
    nv = model.nv
    mass = np.zeros((nv, nv))
    mujoco.mj_fullM(model, data, mass)
    inv = np.linalg.inv(mass)
    rows = []
    jac_a, jac_b = np.zeros((3, nv)), np.zeros((3, nv))
    for eq in range(model.neq):
        if model.eq_type[eq] != mujoco.mjtEq.mjEQ_CONNECT or model.eq_objtype[eq] != mujoco.mjtObj.mjOBJ_SITE:
            continue
        mujoco.mj_jacSite(model, data, jac_a, None, int(model.eq_obj1id[eq]))
        mujoco.mj_jacSite(model, data, jac_b, None, int(model.eq_obj2id[eq]))
        rows.append(jac_a - jac_b)
    if rows:
        jc = np.vstack(rows)
        a = jc @ inv
        inv = inv - a.T @ np.linalg.solve(a @ jc.T, a)
    slides = np.asarray(platform.slide_dof_adr)
    block = inv[np.ix_(slides, slides)]
    return float(np.max(np.linalg.eigvalsh(0.5 * (block + block.T))))


def check_explicit_friction(platform, hydraulics) -> None:
    """ConfigError when the explicit viscous friction would be unstable on `platform` at its
    timestep (h b lambda_max >= 2, with a 10 % margin), naming the key, the limit and the fix."""
    if hydraulics.viscous_friction != "explicit" or hydraulics.viscous_friction_n_s_per_m == 0.0:
        return
    h = float(platform.model.opt.timestep)
    b_max = 0.9 * 2.0 / (h * slide_inverse_mass(platform))
    b = hydraulics.viscous_friction_n_s_per_m
    if b > b_max:
        raise ConfigError(
            f"hydraulics.viscous_friction_n_s_per_m = {b:g} is out of range for the explicit viscous "
            f"friction at physics_dt_s = {h:g}: valid <= {b_max:.3g} N s/m (h b / m < 2 with the "
            f"smallest mass a leg force moves, {1 / slide_inverse_mass(platform):.3g} kg); use a "
            f"smaller physics_dt_s or hydraulics.viscous_friction = \"joint_damping\"",
            key="viscous_friction_n_s_per_m")
