"""Frequency response of the motion system per degree of freedom (the describing function of
AGARD-AR-144): a small multisine about the start pose, gain and phase of the achieved against the
commanded pose.

    result = frequency_response(scenario, ["cascade", "arc"], ["z", "roll"], f_min=0.1, f_max=20)
    write_freqresp(result, out_dir)        # freqresp.json, report.md with Bode plots

Excitation (per DOF, one run per controller and DOF): a multisine of `n_lines` lines on the grid
k df with df = the largest value <= f_min that puts 1 Hz on the grid as well (the measurement
window is one period 1/df, so every line is leakage-free), log-spaced from f_min to f_max,
Schroeder phases (low crest factor), equal amplitude per line (`amplitude_m` for x, y, z;
`amplitude_rad` for roll, pitch, yaw). The run fades the multisine in over `fade_in_s`, settles
for `settle_s` more and analyses the following 1/df seconds. Gain and phase are the DFT ratio Y/X
at each line of the pose deviation from the start pose (positions [m]; for the angles the rotation
vector of q_start^-1 q [rad], its DOF component). Coherence is estimated from the spectrum itself:
gamma^2 = |Y_k|^2 / (|Y_k|^2 + N_k) with N_k the mean power of the measured DOF in the nearest
non-excited DFT bins (noise, nonlinear distortion and transients all land there).

Limits, checked before any run (`check_request`): a platform scenario, 1e-6 <= f_min < f_max <=
1e4 Hz, 2 <= n_lines <= MAX_LINES (fewer when the grid has fewer lines in the range), amplitudes
> 0 and at most MAX_AMPLITUDE, and the memory of one run (the recorded series of
stewart.scenario.schema.memory_estimate_bytes plus the (samples x lines) arrays of the multisine)
within MAX_MEMORY_BYTES. The folder (`write_freqresp`) is written atomically (stewart.output.folders,
kind FREQRESP); freqresp.json is strict JSON (a gain that is not finite is null).

Figures of merit (`figures_of_merit`): bandwidth_hz = the first frequency where the gain leaves
+-3 dB (linear interpolation in log f between lines; None when it stays inside up to f_max),
peak_db = the largest gain, phase_at_1hz_deg = the phase at 1 Hz (a line when 1 Hz is in range).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from stewart.core.errors import ConfigError, SimulationError
from stewart.core.rotations import quat_conj, quat_mul, quat_to_rotvec
from stewart.output.folders import FREQRESP, write_atomically
from stewart.scenario.plan import prepare
from stewart.scenario.schema import DEFAULT_PHYSICS_DT_S, MAX_MEMORY_BYTES, memory_estimate_bytes

__all__ = ["DOFS", "MAX_LINES", "SCHEMA", "analyse", "check_request", "design_multisine", "figures_of_merit",
           "frequency_response", "write_freqresp"]

DOFS = ("x", "y", "z", "roll", "pitch", "yaw")
SCHEMA = FREQRESP.schema
F_MIN_HZ, F_MAX_HZ = 1e-6, 1e4  # the scenario reader's frequency limits
MAX_LINES = 1000  # far more than a Bode plot needs (24 by default); bounds the (samples x lines) arrays
MAX_AMPLITUDE = {"m": 1.0, "rad": 1.0}  # [m], [rad] per line; reachability is checked by prepare
MULTISINE_BYTES = 48  # per sample and line: the sine arguments, sines, cosines and their products


def design_multisine(f_min: float, f_max: float, n_lines: int = 24) -> tuple[float, np.ndarray]:
    """(df [Hz], line indices k (n,)): lines k df log-spaced in [f_min, f_max], 1 Hz among them
    when f_min <= 1 <= f_max; fewer than n_lines when the grid has fewer in the range."""
    if not (F_MIN_HZ <= f_min < f_max <= F_MAX_HZ):
        raise ConfigError(f"need {F_MIN_HZ:g} <= f_min < f_max <= {F_MAX_HZ:g} [Hz], got {f_min!r}, {f_max!r}")
    if not 2 <= n_lines <= MAX_LINES:
        raise ConfigError(f"n_lines must be in [2, {MAX_LINES}], got {n_lines}")
    df = 1.0 / math.ceil(1.0 / f_min - 1e-9)  # <= f_min, with 1 Hz on the grid
    k_lo, k_hi = max(1, round(f_min / df)), math.floor(f_max / df + 1e-9)
    n = min(n_lines, k_hi - k_lo + 1)
    k = np.unique(np.round(np.geomspace(k_lo, k_hi, n)).astype(int))
    if f_min <= 1.0 <= f_max:
        k = np.unique(np.append(k, round(1.0 / df)))
    return df, k


def schroeder_phases(n: int) -> np.ndarray:
    """Schroeder's phases -pi k (k - 1)/n for a flat multisine of n lines [rad]."""
    j = np.arange(1, n + 1)
    return -math.pi * j * (j - 1) / n


def _dof_signal(pose: np.ndarray, pose0: np.ndarray, dof: str) -> np.ndarray:
    i = DOFS.index(dof)
    if i < 3:
        return pose[:, i] - pose0[i]
    rel = quat_mul(np.broadcast_to(quat_conj(pose0[3:]), (pose.shape[0], 4)), pose[:, 3:])
    return quat_to_rotvec(rel)[:, i - 3]


def analyse(t: np.ndarray, x: np.ndarray, y: np.ndarray, df: float, lines: np.ndarray,
            t_start: float) -> dict:
    """Gain [dB], phase [deg] and coherence of y against x at the lines k df, from one period
    [t_start, t_start + 1/df) of uniformly sampled signals (module docstring)."""
    dt = float(t[1] - t[0])
    n = round(1.0 / (df * dt))
    i0 = int(np.searchsorted(t, t_start - 1e-9))
    if i0 + n > len(t):
        raise ConfigError(f"the record ends before one full period ({1 / df:g} s) after t = {t_start:g} s")
    xs, ys = np.fft.rfft(x[i0:i0 + n]), np.fft.rfft(y[i0:i0 + n])
    h = ys[lines] / xs[lines]
    excited = np.zeros(len(ys), dtype=bool)
    excited[lines] = True
    excited[0] = True
    free = np.flatnonzero(~excited)
    coherence = []
    for k in lines:
        near = free[np.argsort(np.abs(free - k))[:4]]
        noise = float(np.mean(np.abs(ys[near]) ** 2)) if near.size else 0.0
        sig = float(np.abs(ys[k]) ** 2)
        coherence.append(sig / (sig + noise) if sig + noise > 0 else 0.0)
    phase = np.degrees(np.unwrap(np.angle(h)))
    return {"frequency_hz": (lines * df).tolist(), "gain_db": (20 * np.log10(np.abs(h))).tolist(),
            "phase_deg": phase.tolist(), "coherence": coherence}


def figures_of_merit(frequency_hz, gain_db, phase_deg, band_db: float = 3.0) -> dict:
    """bandwidth_hz (first exit of +-band_db, log-interpolated; None if none), peak_db,
    phase_at_1hz_deg (interpolated in log f; None when 1 Hz is outside the lines)."""
    f, g, p = (np.asarray(a, dtype=float) for a in (frequency_hz, gain_db, phase_deg))
    bandwidth = None
    out = np.flatnonzero(np.abs(g) > band_db)
    if out.size:
        i = int(out[0])
        if i == 0:
            bandwidth = float(f[0])
        else:
            level = band_db if g[i] > 0 else -band_db
            frac = (level - g[i - 1]) / (g[i] - g[i - 1])
            bandwidth = float(10 ** (math.log10(f[i - 1]) + frac * (math.log10(f[i]) - math.log10(f[i - 1]))))
    phase_1 = None
    if f[0] <= 1.0 <= f[-1]:
        phase_1 = float(np.interp(0.0, np.log10(f), p))
    return {"bandwidth_hz": bandwidth, "peak_db": float(g.max()), "phase_at_1hz_deg": phase_1}


def _excitation(dof: str, df: float, lines: np.ndarray, amplitude: float, fade_in_s: float) -> dict:
    phases = schroeder_phases(len(lines))
    comps = [[amplitude, float(k * df), float(ph)] for k, ph in zip(lines, phases)]
    return {"type": "sines", "fade_in_s": fade_in_s, "components": {dof: comps}}


def check_request(scenario, dofs=DOFS, *, f_min: float = 0.1, f_max: float = 20.0, n_lines: int = 24,
                  amplitude_m: float = 2.5e-4, amplitude_rad: float = 5e-4, fade_in_s: float = 0.5,
                  settle_s: float = 1.5, options=None) -> tuple[float, np.ndarray, float]:
    """(df [Hz], line indices, run duration [s]) after every check of the module docstring;
    ConfigError naming the option (`options`: argument name -> option, e.g. {"f_min": "--f-min"})."""
    opt = {"f_min": "f_min", "f_max": "f_max", "n_lines": "n_lines", "amplitude_m": "amplitude_m",
           "amplitude_rad": "amplitude_rad", **(options or {})}
    if scenario.kind != "platform":
        raise ConfigError(f"{scenario.path}: freqresp needs a platform scenario (kind = {scenario.kind!r} has no "
                          "degrees of freedom to excite); give a platform scenario")
    bad = [d for d in dofs if d not in DOFS]
    if bad:
        raise ConfigError(f"unknown degree(s) of freedom {', '.join(bad)}; valid: {', '.join(DOFS)}")
    for name, value in (("f_min", f_min), ("f_max", f_max)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and F_MIN_HZ <= value <= F_MAX_HZ):
            raise ConfigError(f"{opt[name]} {value!r}: give a frequency in [{F_MIN_HZ:g}, {F_MAX_HZ:g}] Hz")
    if not f_min < f_max:
        raise ConfigError(f"{opt['f_max']} {f_max:g} Hz is not above {opt['f_min']} {f_min:g} Hz; give f_min < f_max")
    if isinstance(n_lines, bool) or not isinstance(n_lines, int) or not 2 <= n_lines <= MAX_LINES:
        raise ConfigError(f"{opt['n_lines']} {n_lines!r}: give 2 to {MAX_LINES} lines (24 by default)")
    for name, value, unit in (("amplitude_m", amplitude_m, "m"), ("amplitude_rad", amplitude_rad, "rad")):
        top = MAX_AMPLITUDE[unit]
        if not (isinstance(value, (int, float)) and math.isfinite(value) and 0 < value <= top):
            raise ConfigError(f"{opt[name]}: the amplitude per line must be > 0 and at most {top:g} {unit}, got "
                              f"{value!r} {unit} (a zero amplitude has no response to measure)")
    df, lines = design_multisine(f_min, f_max, n_lines)
    duration = fade_in_s + settle_s + 1.0 / df
    dt = min(x for x in (scenario.control_dt_s, scenario.physics_dt_s, DEFAULT_PHYSICS_DT_S) if x)
    samples = math.floor(duration / dt) + 1
    need = memory_estimate_bytes("platform", duration, dt) + float(samples) * len(lines) * MULTISINE_BYTES
    if need > MAX_MEMORY_BYTES:
        raise ConfigError(f"{opt['f_min']} {f_min:g} Hz with {len(lines)} lines needs runs of {duration:.6g} s "
                          f"(one period of {1 / df:g} s after the fade-in and settling) and about "
                          f"{need / 2**30:.3g} GiB, above the limit of {MAX_MEMORY_BYTES / 2**30:g} GiB; give a "
                          f"higher {opt['f_min']} or fewer lines")
    return df, lines, duration


def frequency_response(scenario, controllers, dofs=DOFS, *, f_min: float = 0.1, f_max: float = 20.0,
                       n_lines: int = 24, amplitude_m: float = 2.5e-4, amplitude_rad: float = 5e-4,
                       fade_in_s: float = 0.5, settle_s: float = 1.5, params: dict | None = None,
                       progress=None) -> dict:
    """{"controllers": {NAME: {"dofs": {DOF: {frequency_hz, gain_db, phase_deg, coherence,
    bandwidth_hz, peak_db, phase_at_1hz_deg}}}}, "excitation": {...}} for a platform scenario
    (its model, hydraulics and control period; its trajectory is replaced by the multisine about
    the platform's home pose). params: {controller: {param: value}} over the leg defaults."""
    df, lines, duration = check_request(scenario, dofs, f_min=f_min, f_max=f_max, n_lines=n_lines,
                                        amplitude_m=amplitude_m, amplitude_rad=amplitude_rad,
                                        fade_in_s=fade_in_s, settle_s=settle_s)
    t_start = fade_in_s + settle_s
    out = {"schema": SCHEMA, "controllers": {}, "excitation": {
        "type": "multisine (Schroeder phases), one DOF at a time, about the home pose",
        "df_hz": df, "lines": len(lines), "f_min_hz": float(lines[0] * df), "f_max_hz": float(lines[-1] * df),
        "amplitude_m": amplitude_m, "amplitude_rad": amplitude_rad, "analysis_start_s": t_start,
        "duration_s": duration, "scenario": scenario.name}}
    params = params or {}
    for name in controllers:
        out["controllers"][name] = {"dofs": {}}
    for dof in dofs:
        amp = amplitude_m if DOFS.index(dof) < 3 else amplitude_rad
        traj = _excitation(dof, df, lines, amp, fade_in_s)
        sc = dataclasses.replace(scenario, trajectory=traj, duration_s=duration,
                                 disturbances=dataclasses.replace(scenario.disturbances, wrenches=(),
                                                                  supply_changes=(), payload_changes=()))
        plan = prepare(sc, list(controllers))
        pose0 = np.asarray(plan.references.pose[0])
        for name in controllers:
            ctrl = plan.controller(name, params.get(name, plan.controller_params(name)))
            try:
                r = plan.simulate(ctrl, duration_s=duration)
            except SimulationError as exc:
                out["controllers"][name]["dofs"][dof] = {"error": str(exc)}
                continue
            x = _dof_signal(np.asarray(r.pose_ref), pose0, dof)
            y = _dof_signal(np.asarray(r.pose), pose0, dof)
            res = analyse(np.asarray(r.t), x, y, df, lines, t_start)
            res.update(figures_of_merit(res["frequency_hz"], res["gain_db"], res["phase_deg"]))
            out["controllers"][name]["dofs"][dof] = res
            if progress is not None:
                progress(name, dof)
    return out


def _bode_figure(result: dict, dof: str):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 5.5), constrained_layout=True)
    ax_g, ax_p = fig.subplots(2, 1, sharex=True)
    for name, entry in result["controllers"].items():
        d = entry["dofs"].get(dof)
        if not d or "error" in d:
            continue
        ax_g.semilogx(d["frequency_hz"], d["gain_db"], marker=".", label=name)
        ax_p.semilogx(d["frequency_hz"], d["phase_deg"], marker=".", label=name)
    for level in (-3, 3):
        ax_g.axhline(level, color="0.6", lw=0.8, ls="--")
    ax_g.set_ylabel("gain [dB]")
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel("frequency [Hz]")
    ax_g.set_title(f"{dof}: achieved / commanded pose")
    ax_g.grid(True, which="both", alpha=0.3)
    ax_p.grid(True, which="both", alpha=0.3)
    if ax_g.get_legend_handles_labels()[0]:
        ax_g.legend(fontsize=8)
    return fig


def _fmt(value, digits=2, none="> f_max") -> str:
    return none if value is None else f"{value:.{digits}f}"


def summary_table(result: dict) -> list[str]:
    """Markdown rows: controller, DOF, bandwidth, peak, phase at 1 Hz, lowest coherence."""
    rows = ["| controller | DOF | bandwidth (+-3 dB) [Hz] | peak [dB] | phase at 1 Hz [deg] | min coherence |",
            "|---|---|---|---|---|---|"]
    for name, entry in result["controllers"].items():
        for dof, d in entry["dofs"].items():
            if "error" in d:
                rows.append(f"| {name} | {dof} | failed: {d['error'][:60]} | | | |")
                continue
            rows.append(f"| {name} | {dof} | {_fmt(d['bandwidth_hz'], 1)} | {_fmt(d['peak_db'], 2, 'n/a')} | "
                        f"{_fmt(d['phase_at_1hz_deg'], 1, 'n/a')} | {min(d['coherence']):.3f} |")
    return rows


def _strict(value):
    """`value` with every float that is not finite as None (strict JSON), iteratively."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_strict(v) for v in value]
    return value


def write_freqresp(result: dict, out_dir, *, overwrite: bool = False, figures: bool = True) -> Path:
    """freqresp.json, report.md (table and Bode plots) and bode_<dof>.png, written atomically into
    out_dir (stewart.output.folders.write_atomically: an existing folder is replaced only with
    overwrite=True and only when it is a frequency-response folder of stewart)."""
    result = _strict({"schema": SCHEMA, **result})
    exc = result["excitation"]
    lines = [f"# Frequency response: {exc['scenario']}", "",
             f"Describing function (AGARD-AR-144) per degree of freedom: {exc['type']}; {exc['lines']} "
             f"lines {exc['f_min_hz']:g}-{exc['f_max_hz']:g} Hz (df {exc['df_hz']:g} Hz), "
             f"{exc['amplitude_m'] * 1e3:g} mm or {exc['amplitude_rad'] * 1e3:g} mrad per line; "
             f"analysed over [{exc['analysis_start_s']:g}, {exc['duration_s']:g}] s. Bandwidth: where "
             "the gain first leaves +-3 dB.", "", *summary_table(result), ""]
    dofs = sorted({d for e in result["controllers"].values() for d in e["dofs"]}, key=DOFS.index)
    text = json.dumps(result, indent=1, allow_nan=False)

    def write(tmp: Path) -> None:
        (tmp / "freqresp.json").write_text(text)
        md = list(lines)
        if figures:
            for dof in dofs:
                _bode_figure(result, dof).savefig(tmp / f"bode_{dof}.png", dpi=100)
                md += [f"![Bode {dof}](bode_{dof}.png)", ""]
        (tmp / "report.md").write_text("\n".join(md))

    return write_atomically(out_dir, write, overwrite=overwrite, kind=FREQRESP)
