"""Platform modes on the hydraulic legs: analytic J^T K J / M, and measured from the co-simulation.

The analytic modes treat each leg as its oil-column spring k_h(x) = beta (A1^2/V1 + A2^2/V2)
(hydraulics.md 2.3) acting along the leg, on the rigid moving mass (platform + payload) plus the
rods, which translate along their legs:

    K = J^T diag(k_h) J,   M = M_platform + J^T diag(m_rod) J,   K phi = omega^2 M phi

with J the leg Jacobian at the pose (twist: velocity of the platform frame origin and angular
velocity, world axes) and M_platform the spatial inertia about the frame origin in the same axes.
The barrels' rotation and the valve's flow-pressure coefficient are left out (both are small at a
closed valve: see the tolerance of the test).

The measured modes come from `stewart.sim.loop.simulate` itself: the valve held at its hold bias,
a short force/torque pulse along each mode's direction, and the frequency read from the zero
crossings of the modal coordinate. A soft MuJoCo loop closure lowers them (platform-findings.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
import scipy.linalg
import scipy.optimize

from controllers.constant import ConstantCommand
from stewart.motion import Hold
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.hydraulics import hold_point
from stewart.physics.kinematics import PlatformKinematics, pose_from_array
from stewart.physics.linearization import hydraulic_stiffness
from stewart.sim.disturbances import Disturbances, WrenchPulse
from stewart.sim.loop import equilibrium_leg_forces, simulate


@dataclass(frozen=True)
class PlatformModes:
    """Natural frequencies [Hz] (ascending) and mode shapes (6, 6) (columns, twist coordinates)."""

    frequencies_hz: np.ndarray
    shapes: np.ndarray
    stiffness: np.ndarray  # (6, 6) [N/m, N/rad, ...] K
    mass: np.ndarray  # (6, 6) M


def spatial_inertia_world(kinematics: PlatformKinematics, pose: pin.SE3) -> np.ndarray:
    """6x6 spatial inertia [kg, kg m, kg m^2] of the moving body about the platform frame origin,
    world axes, for twists (v_origin, omega)."""
    inertia = kinematics.model.inertias[1]
    m = inertia.mass
    c = pose.rotation @ inertia.lever
    i_c = pose.rotation @ inertia.inertia @ pose.rotation.T
    cx = pin.skew(c)
    top = np.hstack([m * np.eye(3), -m * cx])
    bottom = np.hstack([m * cx, i_c - m * cx @ cx])
    return np.vstack([top, bottom])


def analytic_platform_modes(platform, params: HydraulicParams, pose=None, *, rod_mass_kg=None) -> PlatformModes:
    """Modes of the platform on six oil-column springs at `pose` (7,) (default: home)."""
    kin = PlatformKinematics.from_platform(platform)
    pose = pose_from_array(platform.home_pose if pose is None else pose)
    jac = kin.leg_jacobian(pose)
    x = kin.leg_lengths(pose) - platform.retracted_length_m
    k = hydraulic_stiffness(x, params)
    if rod_mass_kg is None:
        rod_mass_kg = _rod_masses(platform)
    stiffness = jac.T @ np.diag(k) @ jac
    mass = spatial_inertia_world(kin, pose) + jac.T @ np.diag(rod_mass_kg) @ jac
    w2, shapes = scipy.linalg.eigh(stiffness, mass)
    return PlatformModes(np.sqrt(w2) / (2 * np.pi), shapes, stiffness, mass)


def _rod_masses(platform) -> np.ndarray:
    """Mass [kg] of each leg's sliding part (the body of its slide joint and its subtree)."""
    model = platform.model
    masses = []
    for k in range(6):
        jnt = model.dof_jntid[platform.slide_dof_adr[k]]
        body = model.jnt_bodyid[jnt]
        masses.append(model.body_subtreemass[body])
    return np.asarray(masses)


def free_response_frequency(t: np.ndarray, y: np.ndarray) -> float:
    """Frequency [Hz] of a decaying oscillation y(t) on a slow trend.

    Initial guess from the peak of the zero-padded, Hann-windowed spectrum of the detrended signal
    (independent of any model), refined by least squares on
    y = a + b t + exp(-sigma t) (c cos(w t) + d sin(w t)).
    """
    t = t - t[0]
    yd = y - np.polyval(np.polyfit(t, y, 1), t)
    n = len(t)
    dt = t[1] - t[0]
    spec = np.abs(np.fft.rfft(yd * np.hanning(n), 16 * n))
    freqs = np.fft.rfftfreq(16 * n, dt)
    spec[freqs < 2.0 / (t[-1] + dt)] = 0.0  # below two cycles in the window: trend, not a mode
    f0 = freqs[np.argmax(spec)]

    def residual(q):
        a, b, sigma, w, c, d = q
        return a + b * t + np.exp(-sigma * t) * (c * np.cos(w * t) + d * np.sin(w * t)) - y

    amp = np.max(np.abs(yd))
    sol = scipy.optimize.least_squares(
        residual, [np.mean(y), 0.0, 5.0, 2 * np.pi * f0, amp, 0.0], x_scale="jac"
    )
    return float(sol.x[3] / (2 * np.pi))


def simulated_platform_modes(
    platform,
    params: HydraulicParams,
    *,
    duration_s: float = 0.25,
    pulse_s: float = 2e-3,
    amplitude_m: float = 2e-5,
) -> tuple[PlatformModes, np.ndarray]:
    """Measure the six frequencies [Hz] in the co-simulation; returns (analytic, measured).

    For mode i, a pulse of wrench M phi_i * (A omega_i / pulse_s) gives a modal velocity amplitude
    of about A omega_i, i.e. a displacement of about A [m] (small signal); the valve is held at its
    hold bias. The modal coordinate is phi_i^T M (pose - home) (small-angle rotation vector).
    """
    modes = analytic_platform_modes(platform, params)
    import mujoco

    data = mujoco.MjData(platform.model)
    platform.reset_home(data)
    static = equilibrium_leg_forces(platform, data)
    x0 = data.qpos[np.asarray(platform.slide_qpos_adr)]
    u0 = np.array([hold_point(float(x0[k]), float(static[k]), params)[2] for k in range(6)])
    dt = float(platform.model.opt.timestep)
    home = pose_from_array(platform.home_pose)
    hold = Hold(home_position=platform.home_position, home_quaternion=platform.home_quaternion)

    def modal_displacements(disturbances):
        result = simulate(platform, hold, ConstantCommand(6, dt, u0), duration_s=duration_s,
                          hydraulics=params, disturbances=disturbances)
        dx = np.empty((len(result.t), 6))
        dx[:, :3] = result.pose[:, :3] - home.translation
        for j, q in enumerate(result.pose[:, 3:]):
            rot = pin.Quaternion(q[0], q[1], q[2], q[3]).toRotationMatrix()
            dx[j, 3:] = pin.log3(rot @ home.rotation.T)
        return result.t, dx

    # The hold bias leaves a slow leakage drift; a run without a pulse measures it, and the
    # small-signal response is the difference of the two runs (hydraulics.md 2.5).
    t, baseline = modal_displacements(Disturbances())
    c = _platform_com_offset(platform, data)
    measured = np.empty(6)
    for i in range(6):
        phi = modes.shapes[:, i]
        omega = 2 * np.pi * modes.frequencies_hz[i]
        # Scale so that the largest translation of a platform point 1 m from the origin is ~A.
        reach = np.max(np.abs(phi[:3])) + np.max(np.abs(phi[3:]))
        scale = amplitude_m / reach
        wrench = modes.mass @ phi * scale * omega / pulse_s
        # The wrench is about the frame origin; simulate applies forces at the platform body's
        # centre of mass, so move the moment there: tau_com = tau_o - (c - o) x f.
        torque = wrench[3:] - np.cross(c, wrench[:3])
        pulse = Disturbances(wrenches=(WrenchPulse(start_s=0.0, duration_s=pulse_s,
                                                    force_n=wrench[:3], torque_n_m=torque),))
        _, dx = modal_displacements(pulse)
        coord = (dx - baseline) @ (modes.mass @ phi)
        keep = t > 2 * pulse_s
        measured[i] = free_response_frequency(t[keep], coord[keep])
    return modes, measured


def _platform_com_offset(platform, data) -> np.ndarray:
    """World vector from the platform frame origin to the platform body's centre of mass [m]."""
    b = platform.platform_body_id
    return data.xipos[b] - data.xpos[b]


def mode_free_decays(platform, params: HydraulicParams, *, duration_s: float = 0.4,
                     pulse_s: float = 2e-3, amplitude_m: float = 2e-5):
    """Damped frequency and damping ratio of each of the six platform modes from free decays:
    (analytic PlatformModes, list of six DecayFit). As `simulated_platform_modes`: a wrench pulse
    along mode i, the modal coordinate phi_i^T M (pose - home) minus an unpulsed run, fitted by
    `fit_free_decay`. `params` should have no Coulomb or Stribeck friction (a linear decay), and
    the platform's slides no frictionloss."""
    modes = analytic_platform_modes(platform, params)
    import mujoco

    data = mujoco.MjData(platform.model)
    platform.reset_home(data)
    static = equilibrium_leg_forces(platform, data)
    x0 = data.qpos[np.asarray(platform.slide_qpos_adr)]
    u0 = np.array([hold_point(float(x0[k]), float(static[k]), params)[2] for k in range(6)])
    dt = float(platform.model.opt.timestep)
    home = pose_from_array(platform.home_pose)
    hold = Hold(home_position=platform.home_position, home_quaternion=platform.home_quaternion)

    def displacements(disturbances):
        result = simulate(platform, hold, ConstantCommand(6, dt, u0), duration_s=duration_s,
                          hydraulics=params, disturbances=disturbances)
        dx = np.empty((len(result.t), 6))
        dx[:, :3] = result.pose[:, :3] - home.translation
        for j, q in enumerate(result.pose[:, 3:]):
            rot = pin.Quaternion(q[0], q[1], q[2], q[3]).toRotationMatrix()
            dx[j, 3:] = pin.log3(rot @ home.rotation.T)
        return result.t, dx

    t, baseline = displacements(Disturbances())
    c = _platform_com_offset(platform, data)
    fits = []
    for i in range(6):
        phi = modes.shapes[:, i]
        omega = 2 * np.pi * modes.frequencies_hz[i]
        scale = amplitude_m / (np.max(np.abs(phi[:3])) + np.max(np.abs(phi[3:])))
        wrench = modes.mass @ phi * scale * omega / pulse_s
        torque = wrench[3:] - np.cross(c, wrench[:3])  # about the body's centre of mass
        pulse = Disturbances(wrenches=(WrenchPulse(start_s=0.0, duration_s=pulse_s,
                                                    force_n=wrench[:3], torque_n_m=torque),))
        _, dx = displacements(pulse)
        coord = (dx - baseline) @ (modes.mass @ phi)
        keep = t > 2 * pulse_s
        fits.append(fit_free_decay(t[keep], coord[keep]))
    return modes, fits


# --------------------------------------------------------------------------- heave free decay
@dataclass(frozen=True)
class DecayFit:
    """A damped sinusoid fitted to a free decay: damped frequency [Hz], damping ratio [-] (from the
    fitted decay rate), the log-decrement damping ratio of the successive positive peaks (a model-
    free cross-check), and the fit's RMS residual relative to the oscillation amplitude."""

    frequency_hz: float
    damping_ratio: float
    damping_ratio_logdec: float
    fit_rms_rel: float


def fit_free_decay(t: np.ndarray, y: np.ndarray) -> DecayFit:
    """Fit y = a + b t + exp(-sigma t) (c cos(w t) + d sin(w t)) (initial frequency from the
    spectrum, as in `free_response_frequency`); damping ratio sigma / sqrt(sigma^2 + w^2)."""
    t = t - t[0]
    yd = y - np.polyval(np.polyfit(t, y, 1), t)
    n, dt = len(t), t[1] - t[0]
    spec = np.abs(np.fft.rfft(yd * np.hanning(n), 16 * n))
    freqs = np.fft.rfftfreq(16 * n, dt)
    spec[freqs < 2.0 / (t[-1] + dt)] = 0.0
    f0 = freqs[np.argmax(spec)]
    amp = np.max(np.abs(yd))

    def residual(q):
        a, b, sigma, w, c, d = q
        return a + b * t + np.exp(-sigma * t) * (c * np.cos(w * t) + d * np.sin(w * t)) - y

    sol = scipy.optimize.least_squares(residual, [np.mean(y), 0.0, 3.0, 2 * np.pi * f0, amp, 0.0],
                                       x_scale="jac", xtol=1e-14, ftol=1e-14, gtol=1e-14)
    a, b, sigma, w = sol.x[:4]
    osc = y - a - b * t
    peaks = [i for i in range(1, n - 1)
             if osc[i] > osc[i - 1] and osc[i] >= osc[i + 1] and osc[i] > 0]
    zeta_log = float("nan")
    if len(peaks) >= 3:
        delta = -np.polyfit(np.arange(len(peaks)), np.log(osc[peaks]), 1)[0]  # per cycle
        zeta_log = float(delta / np.hypot(2 * np.pi, delta))
    return DecayFit(float(w / (2 * np.pi)), float(sigma / np.hypot(sigma, w)), zeta_log,
                    float(np.sqrt(np.mean(sol.fun**2)) / amp))


def heave_free_decay(
    platform,
    params: HydraulicParams,
    *,
    duration_s: float = 0.4,
    pulse_s: float = 2e-3,
    amplitude_m: float = 2e-5,
) -> tuple[DecayFit, float, float]:
    """The heave mode measured from a free decay in the co-simulation.

    Valves held at their hold commands (`ConstantCommand`), a vertical force pulse of `pulse_s`
    through the platform body's centre of mass (on the axis: only heave is excited), sized so that
    the heave amplitude is about `amplitude_m`; the platform heave minus that of an unpulsed run
    (the hold drift) from t = 2 pulse_s on is fitted by `fit_free_decay`. Returns (fit, analytic
    heave frequency [Hz], largest closure error of the pulsed run [m]). `params` should have no
    Coulomb or Stribeck friction (the decay must be linear) and the platform's slides the same
    friction as `params` (`simulate` sets them from params anyway).
    """
    import mujoco

    modes = analytic_platform_modes(platform, params)
    shapes = modes.shapes / np.linalg.norm(modes.shapes, axis=0)
    heave = int(np.argmax(np.abs(shapes[2, :])))
    omega = 2 * np.pi * modes.frequencies_hz[heave]
    data = mujoco.MjData(platform.model)
    platform.reset_home(data)
    static = equilibrium_leg_forces(platform, data)
    x0 = data.qpos[np.asarray(platform.slide_qpos_adr)]
    u0 = np.array([hold_point(float(x0[k]), float(static[k]), params)[2] for k in range(6)])
    dt = float(platform.model.opt.timestep)
    hold = Hold(home_position=platform.home_position, home_quaternion=platform.home_quaternion)
    force = modes.mass[2, 2] * amplitude_m * omega / pulse_s

    def run(disturbances):
        res = simulate(platform, hold, ConstantCommand(6, dt, u0), duration_s=duration_s,
                       hydraulics=params, disturbances=disturbances)
        return res.t, res.pose[:, 2], res.closure_error

    t, z0, _ = run(Disturbances())
    _, z1, closure = run(Disturbances(wrenches=(
        WrenchPulse(start_s=0.0, duration_s=pulse_s, force_n=(0.0, 0.0, force)),)))
    keep = t > 2 * pulse_s
    return fit_free_decay(t[keep], (z1 - z0)[keep]), float(modes.frequencies_hz[heave]), float(np.max(closure))
