"""The lossless free oscillation of the platform: valves closed, no leakage, no friction, so that
rigid body plus oil conserve their energy exactly, and the energy the integration creates shows as
a trend (issue 16, defect 2; docs/hydraulics.md 9.2).

    t, energy = free_oscillation_energy(platform, HydraulicParams())
    trend_j_per_s = energy_trend(t, energy)

The platform is held at home with the valves at null (with no leakage the hold point is the
spool at 0 and p1 + p2 = ps + pT), a 2 ms force and torque pulse through the platform body's
centre of mass starts the oscillation (heave ~1.8 mm peak to peak, and the rotations), and the
stored energy (MuJoCo's kinetic and potential energy of every body, the oil of the twelve chambers,
stewart.physics.oil_energy) is evaluated at every recorded row.
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np

from controllers.constant import ConstantCommand
from stewart.motion import Hold
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.hydraulics import HydraulicLegs, chamber_volumes
from stewart.physics.oil_energy import OilEnergy
from stewart.sim.disturbances import Disturbances, WrenchPulse
from stewart.sim.loop import equilibrium_leg_forces, simulate

__all__ = ["energy_trend", "free_oscillation_energy", "lossless", "stored_energy"]


def lossless(params: HydraulicParams) -> HydraulicParams:
    """`params` without any leakage or seal friction (its integration choices kept)."""
    return params.replace(valve_null_leakage_m3_per_s_pa=0.0, internal_leakage_m3_per_s_pa=0.0,
                          external_leakage_m3_per_s_pa=0.0, viscous_friction_n_s_per_m=0.0,
                          coulomb_friction_n=0.0, static_friction_n=0.0)


def stored_energy(platform, result, params: HydraulicParams, oil=None, rows=None) -> np.ndarray:
    """Kinetic + potential energy of the bodies plus the oil energy [J] at the rows (default:
    every row) of a SimulationResult (recomputed from its qpos, qvel and chamber pressures)."""
    model = copy.copy(platform.model)
    model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    data = mujoco.MjData(model)
    floor = params.min_pressure_pa if oil is None else oil.cavitation_pressure_pa
    energy = OilEnergy(params.bulk_modulus_pa, oil, floor, 1.2 * params.pressure_ceiling_pa())
    rows = np.arange(len(result.t)) if rows is None else np.asarray(rows)
    out = np.empty(len(rows))
    for j, i in enumerate(rows):
        data.qpos[:], data.qvel[:] = result.qpos[i], result.qvel[i]
        mujoco.mj_forward(model, data)
        v1, v2 = chamber_volumes(result.pos[i] - platform.retracted_length_m, params)
        out[j] = float(np.sum(data.energy)) + float(np.sum(energy.energy(result.p1[i], v1)
                                                           + energy.energy(result.p2[i], v2)))
    return out


def free_oscillation_energy(platform, params: HydraulicParams, *, duration_s: float = 1.0,
                            pulse_s: float = 2e-3, force_n=(0.0, 0.0, 1.2e5),
                            torque_n_m=(500.0, 300.0, 0.0)):
    """(t [s], stored energy [J]) of the lossless free oscillation (module docstring) on
    `platform` (its timestep is the physics step), with lossless(params), sampled every 1 ms
    (or every step if longer: the energy error oscillates at twice the modes' 10-31 Hz)."""
    params = lossless(params)
    data = mujoco.MjData(platform.model)
    platform.reset_home(data)
    static = equilibrium_leg_forces(platform, data)
    u0 = HydraulicLegs(params, 6).set_hold(data.qpos[platform.slide_qpos_adr], static)
    dt = float(platform.model.opt.timestep)
    hold = Hold(home_position=platform.home_position, home_quaternion=platform.home_quaternion)
    pulse = Disturbances(wrenches=(WrenchPulse(start_s=0.0, duration_s=pulse_s, force_n=force_n,
                                               torque_n_m=torque_n_m),))
    result = simulate(platform, hold, ConstantCommand(6, dt, u0), duration_s=duration_s,
                      hydraulics=params, disturbances=pulse, hold_forces_n=static)
    rows = np.arange(0, len(result.t), max(1, int(round(1e-3 / dt))))
    return result.t[rows], stored_energy(platform, result, params, rows=rows)


def energy_trend(t: np.ndarray, energy: np.ndarray, after_s: float = 0.01) -> float:
    """Least-squares slope [J/s] of the energy after the pulse (t > after_s)."""
    keep = t > after_s
    return float(np.polyfit(t[keep], energy[keep], 1)[0])
