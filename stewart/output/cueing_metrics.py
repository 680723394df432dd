"""The motion felt against the vehicle's: the cue series of a run and report.json's `cueing` section.

Series (timeseries.npz, each (N, 3), cab = platform frame, x forward, y left, z up, at the control
rows): cue_f_vehicle, cue_omega_vehicle (the vehicle's specific force [m/s^2] and angular rate
[rad/s] at the reference point), cue_f_command, cue_omega_command (what the cueing's set points
give there, stewart.cueing.cues), cue_f_platform, cue_omega_platform (MuJoCo's accelerometer and
gyro at the reference point's site: what the pilot feels; like the recorder's other MuJoCo
quantities they are those of the start of the last physics step, one physics step before the row;
row 0 is NaN: the sensors need a physics step of the run).

Metrics per axis, for the felt cue and for the command, each against the vehicle's over the
whole run (rows >= 1): RMSE; normalised (Pearson) correlation; delay, the lag in [0, MAX_DELAY_S]
of the cross-correlation's peak (positive: the cue lags the vehicle); false-cue share, the share
of rows whose cue exceeds the perception threshold while the vehicle's is below it or of the
opposite sign (specific force as deviations from rest, f - (0, 0, g)). Workspace use, each in
[0, 1] with 1 at the limit: stroke (the legs' farthest excursion from mid-stroke over half the
stroke), velocity (the fastest leg over the valve's no-load speed, stewart.cueing.workspace: for
information, since a loaded leg can exceed it), valve opening (the largest |spool|); `binding`
names the larger of the two hard limits, stroke and valve opening, and `limit_hit` is true when
one of them reaches LIMIT_USE.
"""

from __future__ import annotations

import math

import numpy as np

from stewart.cueing.cues import pose_cues
from stewart.cueing.vehicle import GRAVITY_M_S2

MAX_DELAY_S = 1.0  # [s] delays searched (the cross-correlation's lag)
LIMIT_USE = 0.98  # share of a limit that counts as hitting it (stroke: 5 mm from an end of 0.5 m)
AXES = ("x", "y", "z")
CUE_KEYS = ("cue_f_vehicle", "cue_omega_vehicle", "cue_f_command", "cue_omega_command", "cue_f_platform",
            "cue_omega_platform")
ACCEL_SENSOR, GYRO_SENSOR = "cue_accelerometer", "cue_gyro"

__all__ = ["CUE_KEYS", "LIMIT_USE", "axis_metrics", "cue_series", "cueing_record", "workspace_use"]


def cue_series(setup, result, trajectory, gravity_m_s2: float = GRAVITY_M_S2) -> dict[str, np.ndarray]:
    """The six cue series (module docstring) of a run; the felt ones NaN when the model lacks the
    sensors."""
    t = np.asarray(result.t, dtype=float)
    f_v, w_v = setup.spec.vehicle.at(t)
    f_c, w_c = pose_cues(trajectory.sample(t), setup.spec.reference_point_m, gravity_m_s2)
    f_p = np.full((t.size, 3), np.nan)
    w_p = np.full((t.size, 3), np.nan)
    sens, layout = result.sensordata, result.sensors or {}
    if sens is not None and ACCEL_SENSOR in layout and GYRO_SENSOR in layout:
        a, g = layout[ACCEL_SENSOR][0], layout[GYRO_SENSOR][0]
        f_p, w_p = np.array(sens[:, a:a + 3]), np.array(sens[:, g:g + 3])
        f_p[:1] = np.nan  # the set-up's values, before any physics step of the run
        w_p[:1] = np.nan
    return {"cue_f_vehicle": f_v, "cue_omega_vehicle": w_v, "cue_f_command": f_c, "cue_omega_command": w_c,
            "cue_f_platform": f_p, "cue_omega_platform": w_p}


def _delay(cue: np.ndarray, ref: np.ndarray, dt: float) -> float | None:
    """Lag [s] in [0, MAX_DELAY_S] maximising the cross-correlation of cue with ref (None if flat)."""
    a, b = cue - cue.mean(), ref - ref.mean()
    if not (np.std(a) > 1e-12 and np.std(b) > 1e-12):
        return None
    n = min(a.size - 1, int(round(MAX_DELAY_S / dt)))
    lags = np.arange(0, n + 1)
    xc = np.array([np.dot(a[k:], b[:a.size - k]) for k in lags])
    return float(lags[int(np.argmax(xc))] * dt)


def axis_metrics(cue: np.ndarray, ref: np.ndarray, rest: np.ndarray, threshold: np.ndarray, dt: float) -> dict:
    """{axis: {rmse, correlation, delay_s, false_cue_share}} and the vector RMSE, for cue and ref
    (N, 3) (rows with NaN dropped), rest (3,) the at-rest value removed for false cues."""
    ok = np.all(np.isfinite(cue), axis=1) & np.all(np.isfinite(ref), axis=1)
    cue, ref = cue[ok], ref[ok]
    out: dict = {}
    if cue.shape[0] < 2:
        return {"rows": int(cue.shape[0])}
    for i, name in enumerate(AXES):
        c, r = cue[:, i], ref[:, i]
        cd, rd = c - rest[i], r - rest[i]
        corr = float(np.corrcoef(c, r)[0, 1]) if np.std(c) > 1e-12 and np.std(r) > 1e-12 else None
        false = (np.abs(cd) > threshold[i]) & ((np.abs(rd) < threshold[i]) | (np.sign(cd) != np.sign(rd)))
        out[name] = {"rmse": float(np.sqrt(np.mean((c - r) ** 2))), "correlation": corr,
                     "delay_s": _delay(c, r, dt), "false_cue_share": float(np.mean(false))}
    out["rmse"] = float(np.sqrt(np.mean(np.sum((cue - ref) ** 2, axis=1))))
    out["false_cue_share"] = float(np.mean([out[a]["false_cue_share"] for a in AXES]))
    out["rows"] = int(cue.shape[0])
    return out


def workspace_use(result, limits) -> dict:
    """Stroke, velocity and valve-opening use in [0, 1] (module docstring) and the binding one."""
    x = (np.asarray(result.pos) - limits.retracted_length_m) / limits.stroke_m
    use = {"stroke": float(np.nanmax(np.abs(x - 0.5)) / 0.5),
           "velocity": float(np.nanmax(np.abs(result.vel)) / limits.max_speed_m_s),
           "valve_opening": float(np.nanmax(np.abs(result.spool))) if result.spool is not None else math.nan}
    # The stroke and the valve opening are hard limits; the no-load speed is not (a loaded leg
    # retracting with the cap pressure above the supply is faster), so it is reported only.
    finite = {k: v for k, v in use.items() if math.isfinite(v) and k != "velocity"}
    binding = max(finite, key=finite.get) if finite else None
    return {**{f"{k}_use": v for k, v in use.items()}, "binding": binding,
            "limit_hit": bool(any(v >= LIMIT_USE for v in finite.values())),
            "stroke_min_share": float(np.nanmin(x)), "stroke_max_share": float(np.nanmax(x))}


def cueing_record(setup, result, trajectory, gravity_m_s2: float = GRAVITY_M_S2) -> dict:
    """{"arrays": the cue series, "metrics": report.json's cueing section} of one run."""
    arrays = cue_series(setup, result, trajectory, gravity_m_s2)
    spec = setup.spec
    dt = float(result.control_dt)
    rest_f = np.array([0.0, 0.0, gravity_m_s2])
    thr_f = np.asarray(spec.threshold_specific_force_m_s2, dtype=float)
    thr_w = np.radians(np.asarray(spec.threshold_angular_rate_deg_s, dtype=float))
    rows = slice(1, None)  # row 0 has no felt cue

    def both(kind: str, name: str, rest, thr):
        return axis_metrics(arrays[f"cue_{kind}_{name}"][rows], arrays[f"cue_{kind}_vehicle"][rows], rest, thr, dt)

    info = dict(getattr(trajectory, "info", {}) or {})
    solver = {k: v for k, v in info.items() if k.startswith(("solve_", "iterations_", "fallback", "unfinished"))}
    metrics = {
        "algorithm": spec.algorithm, "input": spec.input_label,
        "reference_point_m": list(spec.reference_point_m), "period_s": info.get("period_s"),
        "compute_s_per_step": info.get("compute_s_per_step"), "solver": solver or None,
        "thresholds": {"specific_force_m_s2": list(spec.threshold_specific_force_m_s2),
                       "angular_rate_deg_s": list(spec.threshold_angular_rate_deg_s)},
        "felt": {"specific_force": both("f", "platform", rest_f, thr_f),
                 "angular_rate": both("omega", "platform", np.zeros(3), thr_w)},
        "command": {"specific_force": both("f", "command", rest_f, thr_f),
                    "angular_rate": both("omega", "command", np.zeros(3), thr_w)},
        "workspace": workspace_use(result, setup.limits),
    }
    return {"arrays": arrays, "metrics": metrics}


def cueing_markdown(m: dict) -> list[str]:
    """report.md lines of a run's cueing metrics (felt and commanded, per axis)."""

    def cell(v, scale=1.0, digits=3):
        return "-" if v is None else f"{v * scale:.{digits}g}"

    lines = [f"Motion cueing: `{m['algorithm']}` on {m['input']}, reference point {m['reference_point_m']} m, "
             f"period {cell(m['period_s'])} s.", "",
             "| cue | axis | RMSE felt | RMSE command | correlation felt | delay felt [ms] | false cues felt |",
             "|---|---|---|---|---|---|---|"]
    for kind, unit, scale in (("specific_force", "m/s²", 1.0), ("angular_rate", "deg/s", 180.0 / math.pi)):
        felt, cmd = m["felt"][kind], m["command"][kind]
        for a in AXES:
            if a not in felt:
                continue
            lines.append(f"| {kind.replace('_', ' ')} [{unit}] | {a} | {cell(felt[a]['rmse'], scale)} | "
                         f"{cell(cmd[a]['rmse'], scale)} | {cell(felt[a]['correlation'])} | "
                         f"{cell(felt[a]['delay_s'], 1e3)} | {cell(felt[a]['false_cue_share'])} |")
    w = m["workspace"]
    lines += ["", f"Workspace use: stroke {w['stroke_use']:.3f}, velocity {w['velocity_use']:.3f}, valve opening "
              f"{w['valve_opening_use']:.3f} (1 = the limit); binding: {w['binding']}; "
              f"limit hit: {'yes' if w['limit_hit'] else 'no'}.", ""]
    return lines
