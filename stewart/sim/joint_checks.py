"""Joint effects measured in the co-simulation, each beside its closed form (stewart.sim.joint_modes):
heave free decays with joint damping or friction, the heave mode on compliant mounts, the lost
motion of axial play under a load reversal (docs/model.md "Joint effects"; the table:
benchmarks/joint_effects_study.py; the tests: tests/test_joint_effects.py).

Each returns (predicted, measured, ...) at physics step dt [s], the default platform at home with
the valves held at their hold bias and no Coulomb/Stribeck leg friction (linear decays).
"""

from __future__ import annotations

import mujoco
import numpy as np

from controllers.constant import ConstantCommand
from stewart.motion import Hold
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.hydraulics import hold_point
from stewart.physics.platform_model import load_platform
from stewart.sim import joint_modes
from stewart.sim.disturbances import Disturbances, WrenchPulse
from stewart.sim.loop import equilibrium_leg_forces, simulate
from stewart.sim.modal import heave_free_decay

__all__ = ["coulomb", "mount", "play", "viscous"]

# Linear decay: no Coulomb or Stribeck leg friction (the slides' viscous friction stays).
PARAMS = HydraulicParams().replace(coulomb_friction_n=0.0, static_friction_n=0.0)
NO_VISCOUS = PARAMS.replace(viscous_friction_n_s_per_m=0.0)
# Heave overdamped (damping ratio ~1.5), so that the pull's steps do not ring: the legs cross
# their play slowly, where the stops act as stops (a fast impact penetrates ~0.37 v tc, tc = 2 dt).
# (as MuJoCo joint damping: integrated implicitly, stable on the 15 kg barrel of a mount where the
# explicit leg-force friction is limited to b < 2 m / dt, stewart.sim.friction_stability)
OVERDAMPED = PARAMS.replace(viscous_friction_n_s_per_m=1e5, viscous_friction="joint_damping")


def platform(dt, params=PARAMS, **effects):
    return load_platform(timestep_s=dt, slide_damping_n_s_per_m=params.viscous_friction_n_s_per_m,
                         slide_frictionloss_n=0.0, **effects)


def viscous(dt, b_u=0.0, b_s=0.0):
    base = heave_free_decay(platform(dt), PARAMS)[0]
    on = platform(dt, universal_joint_damping_n_m_s_per_rad=b_u, spherical_joint_damping_n_m_s_per_rad=b_s)
    fit = heave_free_decay(on, PARAMS)[0]
    pred = joint_modes.added_heave_damping(on, PARAMS, universal_n_m_s_per_rad=b_u, spherical_n_m_s_per_rad=b_s)
    return pred, fit.damping_ratio - base.damping_ratio, base.damping_ratio


def held_run(p, params, duration_s, disturbances):
    data = mujoco.MjData(p.model)
    p.reset_home(data)
    static = equilibrium_leg_forces(p, data)
    x0 = data.qpos[np.asarray(p.slide_qpos_adr)]
    u0 = np.array([hold_point(float(x0[k]), float(static[k]), params)[2] for k in range(6)])
    dt = float(p.model.opt.timestep)
    hold = Hold(home_position=p.home_position, home_quaternion=p.home_quaternion)
    return simulate(p, hold, ConstantCommand(6, dt, u0), duration_s=duration_s, hydraulics=params,
                    disturbances=disturbances)


def coulomb(dt, t_u=0.0, t_s=0.0, amplitude_m=1e-3):
    """Free heave decay from a 2 ms pulse of ~amplitude_m, Coulomb joint friction only (no viscous
    leg friction); the peak map of z minus the unpulsed run."""
    p = platform(dt, NO_VISCOUS, universal_joint_friction_n_m=t_u, spherical_joint_friction_n_m=t_s)
    omega, _phi, mass, _ = joint_modes.heave_mode(p, NO_VISCOUS)
    force = mass[2, 2] * amplitude_m * omega / 2e-3
    pulse = Disturbances(wrenches=(WrenchPulse(start_s=0.0, duration_s=2e-3, force_n=(0.0, 0.0, force)),))
    z0 = held_run(p, NO_VISCOUS, 0.5, Disturbances()).pose[:, 2]
    res = held_run(p, NO_VISCOUS, 0.5, pulse)
    keep = res.t > 4e-3
    a, delta = joint_modes.peak_decrement(res.t[keep], (res.pose[:, 2] - z0)[keep])
    pred = joint_modes.coulomb_decrement_per_cycle(p, NO_VISCOUS, universal_n_m=t_u, spherical_n_m=t_s)
    return pred, delta, a


def mount(dt, k):
    rigid = heave_free_decay(platform(dt), PARAMS)[0].frequency_hz
    p = platform(dt, mount_stiffness_n_per_m=k)
    fit = heave_free_decay(p, PARAMS)[0]
    base = platform(dt)
    pred = joint_modes.mount_heave_frequency_hz(base, PARAMS, k)
    pred_rigid = joint_modes.mount_heave_frequency_hz(base, PARAMS, 1e15)
    return pred, fit.frequency_hz, pred / pred_rigid, fit.frequency_hz / rigid


def lift(weight_n, steps=40, start_s=0.05, ramp_s=0.2, end_s=1.0):
    """A vertical pull rising in `steps` equal steps to 2 x weight over ramp_s (a staircase, so that
    the legs cross their play slowly: MuJoCo's stops are soft for an impact, time constant 2 dt)."""
    rise = 2.0 * weight_n / steps
    return Disturbances(wrenches=tuple(
        WrenchPulse(start_s=start_s + ramp_s * i / steps, duration_s=end_s, force_n=(0.0, 0.0, rise))
        for i in range(steps)))


def play(dt, g, k=1e8):
    """Mean platform z over the last 0.1 s of a slow pull to 2 x weight (the legs go from
    compression to tension), with play minus without (both on mounts of stiffness k)."""
    out = []
    for effects in ({"mount_stiffness_n_per_m": k}, {"joint_play_m": g, "mount_stiffness_n_per_m": k}):
        p = platform(dt, OVERDAMPED, **effects)
        weight = float(np.sum(p.model.body_mass)) * 9.81
        res = held_run(p, OVERDAMPED, 0.45, lift(weight))
        late = res.t >= 0.35
        out.append(float(np.mean(res.pose[late, 2])))
    base = platform(dt)
    e = base.home_position + base.top_points - base.base_points
    e_z = float(np.mean(e[:, 2] / np.linalg.norm(e, axis=1)))
    return g / e_z, out[1] - out[0]
