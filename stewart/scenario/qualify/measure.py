"""Per test of the battery: its figures from one run (stewart.scenario.qualify.analysis on the
recorded signals). Each function takes the run's motion (analysis.platform_motion of the achieved
and of the commanded pose), the run (battery.TestRun), the SimulationResult and the RunPlan, and
returns a JSON-ready dict. docs/qualification.md defines every figure."""

from __future__ import annotations

import math

import numpy as np

from stewart.scenario.freqresp import analyse, figures_of_merit
from stewart.scenario.qualify import analysis
from stewart.scenario.qualify.analysis import G

__all__ = ["MEASURES", "commanded_motion"]

DELAY_LEVEL = 0.1  # the transport delay: the response's first 10 % of the commanded acceleration step
THRESHOLD_LEVEL = 1.0 - math.exp(-1.0)  # AGARD's dynamic threshold: 63 % of the step
CROSSING_HOLD_S = 0.002  # [s] a crossing counts when the response stays beyond it this long (4 samples;
# the 100 Hz low-pass already smooths single-sample spikes; AGARD: the first time it reaches 63 %)


def commanded_motion(plan, run, t: np.ndarray) -> dict:
    """The commanded offsets, rates and accelerations (N, 6) of the run's trajectory at t, in the
    trajectories' coordinates (its own exact derivatives, not differences)."""
    q, qd, qdd = plan.trajectory.offsets(t)
    return {"t": t, "position": q, "velocity": qd, "acceleration": qdd}


def _along(x: np.ndarray, d) -> np.ndarray:
    """How far (N,) the motion x (N, 6) has gone along d (6,) with every moving degree of freedom:
    per sample the ratio x_i / d_i closest to zero over the components of d (a single-axis d: that
    axis' value)."""
    d = np.asarray(d, dtype=float)
    moving = np.abs(d) > 1e-9 * np.abs(d).max()
    r = x[:, moving] / d[moving]
    return r[np.arange(len(r)), np.argmin(np.abs(r), axis=1)]


def _project(x: np.ndarray, d) -> np.ndarray:
    """The least-squares share (N,) of d (6,) in x (N, 6)."""
    d = np.asarray(d, dtype=float)
    return x @ d / float(d @ d)


def _window(t: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return (t >= lo - 1e-12) & (t < hi - 1e-12)


def excursion(motion, command, run, result, plan) -> dict:
    t, d = motion["t"], run.info["direction"]
    p = _along(motion["position"], d)
    achieved = [float(np.mean(p[_window(t, *w)])) for w in run.info["hold_windows"]]
    hi, lo = achieved
    return {"achieved": [lo, hi], "commanded": [run.info["targets"][1], run.info["targets"][0]],
            "peak": [float(p.min()), float(p.max())]}


def velocity(motion, command, run, result, plan) -> dict:
    d = run.info["direction"]
    v, a = _along(motion["velocity"], d), _project(motion["acceleration"], d)
    vc = _along(command["velocity"], d)
    # the other degrees of freedom: the saturated valve lets its leg fall behind while the others
    # keep tracking, so the motion may leave the axis; how far [m], [rad]
    still = np.abs(np.asarray(d, dtype=float)) == 0.0
    err = np.abs(motion["position"] - command["position"])
    off = [float(err[:, k][:, still[k]].max()) if still[k].any() else 0.0 for k in (slice(0, 3), slice(3, 6))]
    return {"velocity_range": [analysis.plateau(v, a, -1.0), analysis.plateau(v, a, 1.0)],
            "velocity_peak": [float(v.min()), float(v.max())],
            "acceleration_range": [float(a.min()), float(a.max())],
            "commanded_velocity_peak": float(np.abs(vc).max()), "off_axis_m_rad": off}


def _dof_index(run) -> int:
    from stewart.scenario.freqresp import DOFS

    return DOFS.index(run.dof)


def describing_function(motion, command, run, result, plan) -> dict:
    i = _dof_index(run)
    lines = np.asarray(run.info["lines"])
    res = analyse(motion["t"], command["position"][:, i], motion["position"][:, i], run.info["df_hz"], lines,
                  run.info["t_start"])
    res.update(figures_of_merit(res["frequency_hz"], res["gain_db"], res["phase_deg"]))
    res["amplitude_per_line"] = run.info["amplitude"]
    return res


def noise(motion, command, run, result, plan) -> dict:
    i, f = _dof_index(run), run.info["f_hz"]
    t = motion["t"]
    w = analysis.whole_periods(t, run.info["t_start"], f)
    a, tt = motion["acceleration"][w, i], t[w]
    amp, _, _ = analysis.fundamental(tt, a, f)
    bump, elsewhere = analysis.turnaround_bump(tt, a, command["velocity"][w, i], f)
    commanded = run.info["amplitude"] * (2 * math.pi * f) ** 2
    return {"f_hz": f, "ratio": analysis.noise_ratio(tt, a, f), "acceleration_amplitude": amp,
            "commanded_acceleration_amplitude": commanded, "turnaround_bump": bump,
            "turnaround_elsewhere": elsewhere}


def hysteresis(motion, command, run, result, plan) -> dict:
    i, f = _dof_index(run), run.info["f_hz"]
    w = analysis.whole_periods(motion["t"], run.info["t_start"], f, periods=1)
    h = analysis.hysteresis(command["position"][w, i], motion["position"][w, i], command["velocity"][w, i])
    return {"f_hz": f, "amplitude": run.info["amplitude"], "hysteresis": h}


def _step(motion, run) -> tuple[np.ndarray, np.ndarray]:
    """(t, acceleration) of the step's response: the run's velocity minus its baseline's (held at
    home, the same sensor noise: the platform's background vibration cancels), differenced
    causally, each difference at its interval's midpoint (no filter: a zero-phase one would move a
    response ahead of the step)."""
    i = _dof_index(run)
    v = motion["velocity"][:, i] - motion["baseline"]["velocity"][:, i]
    t = motion["t"]
    return 0.5 * (t[1:] + t[:-1]), np.diff(v) / np.diff(t)


def threshold(motion, command, run, result, plan) -> dict:
    t, a = _step(motion, run)
    a0 = run.info["acceleration"]
    d = analysis.crossing_time(t, a, run.info["t_step"], THRESHOLD_LEVEL * a0, hold_s=CROSSING_HOLD_S)
    return {"acceleration": a0, "dynamic_threshold_s": d}


def delay(motion, command, run, result, plan) -> dict:
    t, a = _step(motion, run)
    a0 = run.info["acceleration"]
    d = analysis.crossing_time(t, a, run.info["t_step"], DELAY_LEVEL * a0, hold_s=CROSSING_HOLD_S)
    return {"acceleration": a0, "transport_delay_s": d}


def leg_balance(motion, command, run, result, plan) -> dict:
    t = motion["t"]
    force = np.asarray(result.force)
    hold = force[_window(t, *run.info["hold_window"])].mean(axis=0)
    predicted = np.asarray(plan.hold_forces_n)
    kin = plan.kinematics
    from stewart.physics.kinematics import pose_from_array

    pose0 = pose_from_array(plan.references.pose[0])
    platform_only = kin.balancing_leg_forces(pose0, kin.gravity_wrench(pose0))
    w = analysis.whole_periods(t, run.info["t_start"], run.info["f_hz"])
    err = np.asarray(result.pos)[w] - np.asarray(result.ref)[w]
    rms = np.sqrt(np.mean(err**2, axis=0))
    amp = np.array([analysis.fundamental(t[w], force[w, k], run.info["f_hz"])[0] for k in range(force.shape[1])])
    return {"hold_force_n": hold.tolist(), "statics_force_n": predicted.tolist(),
            "platform_statics_force_n": platform_only.tolist(),
            "hold_spread": float((hold.max() - hold.min()) / abs(hold.mean())),
            "hold_vs_statics_max": float(np.max(np.abs(hold - predicted) / np.abs(predicted))),
            "heave_amplitude_m": run.info["amplitude"], "heave_f_hz": run.info["f_hz"],
            "heave_force_amplitude_n": amp.tolist(),
            "heave_force_spread": float((amp.max() - amp.min()) / amp.mean()) if amp.mean() > 0 else math.nan,
            "heave_error_rms_m": rms.tolist(),
            "heave_error_spread": float((rms.max() - rms.min()) / rms.mean()) if rms.mean() > 0 else math.nan}


def repeatability(motion, command, run, result, plan) -> dict:
    t, period = motion["t"], run.info["period_s"]
    start = run.info["t_start"]
    first = _window(t, start, start + period)
    second = _window(t, start + period, start + 2 * period)
    n = min(first.sum(), second.sum())
    a1 = motion["acceleration"][first][:n, :3]
    a2 = motion["acceleration"][second][:n, :3]
    diff = np.abs(a2 - a1)
    return {"repeatability_g": float(diff.max() / G), "rms_difference_g": (np.sqrt(np.mean(diff**2, axis=0)) / G).tolist(),
            "peak_linear_acceleration_g": (np.abs(a1).max(axis=0) / G).tolist(),
            "input": run.info["input"], "scaled_down": run.info["scaled_down"]}


MEASURES = {"excursion": excursion, "combined_excursion": excursion, "velocity": velocity,
            "combined_velocity": velocity, "df_small": describing_function, "df_large": describing_function,
            "noise": noise, "hysteresis": hysteresis, "threshold": threshold, "delay": delay,
            "leg_balance": leg_balance, "repeatability": repeatability}
