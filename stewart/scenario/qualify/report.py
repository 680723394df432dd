"""The qualification folder: qualify.json (strict JSON, SI units: m, rad, s) and a datasheet-style
report.md (degrees for the angles) with the describing-function and noise figures, written
atomically (stewart.output.folders, kind QUALIFY)."""

from __future__ import annotations

import json
import math
from pathlib import Path

from stewart.output.folders import QUALIFY, write_atomically
from stewart.scenario.freqresp import DOFS

__all__ = ["datasheet", "write_qualify"]

_DEG = 180.0 / math.pi


def _strict(value):
    """Every float that is not finite as None (strict JSON)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _strict(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_strict(v) for v in value]
    return value


def _scale(dof: str) -> tuple[float, str]:
    return (1.0, "m") if DOFS.index(dof) < 3 else (_DEG, "deg")


def _f(value, scale: float = 1.0, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "n/a"
    return f"{value * scale:.{digits}g}"


def _pair(values, scale: float, digits: int = 3) -> str:
    if not values:
        return "n/a"
    return f"{_f(values[0], scale, digits)} / {_f(values[1], scale, digits)}"


def _envelope_rows(result: dict) -> list[str]:
    rows = ["| DOF | unit | excursion min / max (sim) | kinematic | binds | velocity max (sim) | limit - / + (valve, pump) "
            "| binds | off-axis while saturated [mm / deg] | acceleration peak - / + (sim) | pure-axis limit - / + "
            "(supply pressure) | binds |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for dof, d in result["dofs"].items():
        env = result["envelope"][dof]
        k, unit = _scale(dof)
        off = d.get("saturated_off_axis")
        off_s = f"{_f(off[0], 1e3, 2)} / {_f(off[1], _DEG, 2)}" if off else "n/a"
        rows.append(f"| {dof} | {unit}, {unit}/s, {unit}/s² | {_pair(d.get('excursion'), k)} | "
                    f"{_pair(env['excursion_kinematic'], k)} | {', '.join(env['excursion_binding'])} | "
                    f"{_f(d.get('velocity_max'), k)} | {_pair(env['velocity_limit'], k)} | "
                    f"{', '.join(env['velocity_binding'])} | {off_s} | {_pair(d.get('acceleration_range'), k)} | "
                    f"{_pair(env['acceleration_limit'], k)} | {', '.join(env['acceleration_binding'])} |")
    return rows


def _dynamics_rows(result: dict) -> list[str]:
    rows = ["| DOF | bandwidth small / large [Hz] | peak small / large [dB] | phase at 1 Hz small / large [deg] | "
            "noise ratio at f [Hz] | turn-around bump (elsewhere) | hysteresis | dynamic threshold [ms] | delay [ms] |",
            "|---|---|---|---|---|---|---|---|---|"]
    for dof, d in result["dofs"].items():
        k, unit = _scale(dof)
        df = d.get("describing_function", {})
        s, big = df.get("small", {}), df.get("large", {})
        noise = d.get("acceleration_noise_ratio", {})
        nr = ", ".join(f"{r:.2f} ({f:g})" for f, r in zip(noise.get("frequency_hz", []), noise.get("ratio", [])))
        bw = lambda e: "> f_max" if e and e.get("bandwidth_hz") is None else _f(e.get("bandwidth_hz"))  # noqa: E731
        rows.append(f"| {dof} | {bw(s)} / {bw(big)} | {_f(s.get('peak_db'))} / {_f(big.get('peak_db'))} | "
                    f"{_f(s.get('phase_at_1hz_deg'))} / {_f(big.get('phase_at_1hz_deg'))} | {nr or 'n/a'} | "
                    f"{_f(d.get('turnaround_bump_m_s2'), k)} ({_f(d.get('turnaround_elsewhere_m_s2'), k)}) {unit}/s² | "
                    f"{_f(d.get('hysteresis'))} | {_f(d.get('dynamic_threshold_s'), 1e3)} | "
                    f"{_f(d.get('transport_delay_s'), 1e3)} |")
    return rows


def datasheet(result: dict) -> list[str]:
    """report.md's lines."""
    m, runs = result["methods"], result["runs"]
    status = result["status"] if result["status"] == "done" else f"**{result['status']}**"
    lines = [f"# Motion-base qualification: {result['scenario']}, controller {result['controller']}", "",
             f"Status {status}: {runs['done']} of {runs['planned']} runs, {runs['simulated_s']:.1f} s simulated at "
             f"a control period of {result['control_dt_s'] * 1e3:g} ms{' (quick)' if result['quick'] else ''}. "
             "Methods, units and the checks behind each figure: docs/qualification.md. Angles in degrees here, "
             "radians in qualify.json.", "", "## Excursion limits (single axis)", "",
             f"Excursion: slow steps to the kinematic limit less {m['stroke_margin_m'] * 1e3:g} mm of leg stroke; "
             "velocity: the steady (plateau) velocity of steps commanding "
             f"{m['saturating_demand']:g} x the limit; acceleration: the peak of those steps (low-passed at "
             f"{m['acceleration_band_hz']:g} Hz). The limits are analytic at the home pose: valve flow at full "
             "opening under the static load (and the pump's flow when the scenario has one), stall force at the "
             "supply pressure for a pure single-axis acceleration. While a valve is saturated its leg falls behind "
             "and the others keep tracking, so the motion leaves the axis (the off-axis column): a sim figure "
             "above its analytic limit comes with that.", "", *_envelope_rows(result), ""]
    c = result.get("combined") or {}
    if c:
        lines += ["## Combined case", "",
                  "All six degrees of freedom together in proportion to their positive kinematic excursions "
                  f"(offset s d, d = {', '.join(f'{v:.3g}' for v in c['direction'])}): ", "",
                  "| | min / max (sim) | kinematic / analytic | binds |", "|---|---|---|---|",
                  f"| excursion s | {_pair(c.get('excursion'), 1.0)} | {_pair(c.get('excursion_kinematic'), 1.0)} | "
                  f"{', '.join(c.get('excursion_binding', []))} |",
                  f"| rate of s [1/s] | {_f(c.get('velocity_max'))} | {_f(c.get('velocity_limit'))} | "
                  f"{c.get('velocity_binding', '')} |",
                  f"| acceleration of s [1/s²] | {_pair(c.get('acceleration_range'), 1.0)} | "
                  f"{_f(c.get('acceleration_limit'))} | {c.get('acceleration_binding', '')} |", ""]
    lines += ["## Dynamics", "",
              f"Describing function: multisine, {m['describing_function']['lines']} lines "
              f"{m['describing_function']['f_min']:g}-{m['describing_function']['f_max']:g} Hz, small and large "
              f"amplitude; noise ratio: RMS of the acceleration other than the fundamental over the fundamental's; "
              f"turn-around bump at {', '.join(str(v) for v in m['noise_hz'][:1])} Hz; hysteresis at "
              f"{m['hysteresis_hz']:g} Hz; dynamic threshold: 63 % of a small acceleration step; transport delay "
              "(Part 60): 10 % of a large one.", "", *_dynamics_rows(result), ""]
    rep, bal = result.get("repeatability"), result.get("leg_balance")
    lines += ["## Part 60 motion-system checks", "",
              f"- Transport delay of the motion base (set point to motion), worst degree of freedom: "
              f"{_f(result.get('transport_delay_s'), 1e3)} ms (Part 60 Level C/D airplane: 150 ms end to end).",
              f"- Repeatability: {_f(result.get('repeatability_g'))} g largest difference of the platform's linear "
              "acceleration between two repetitions of the same input (Part 60: within +-0.05 g)"
              + (f"; input scaled down on {', '.join(rep['scaled_down'])} to fit the envelope" if rep and rep["scaled_down"]
                 else "") + "."]
    if bal:
        lines += [f"- Leg balance: hold forces {_f(min(bal['hold_force_n']), 1.0, 5)}-{_f(max(bal['hold_force_n']), 1.0, 5)} N "
                  f"(spread {_f(bal['hold_spread'])}, largest departure from the statics {_f(bal['hold_vs_statics_max'])}); "
                  f"heave sine {_f(bal['heave_amplitude_m'] * 1e3)} mm at {bal['heave_f_hz']:g} Hz: force amplitude "
                  f"spread {_f(bal['heave_force_spread'])}, tracking-error spread {_f(bal['heave_error_spread'])}."]
    if result.get("errors"):
        lines += ["", "## Tests that failed", ""] + [f"- {e['test']} {e['dof'] or ''}: {e['error'][:200]}"
                                                     for e in result["errors"]]
    return lines + [""]


def _df_figure(entry: dict, dof: str):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 5.5), constrained_layout=True)
    ax_g, ax_p = fig.subplots(2, 1, sharex=True)
    for name, d in entry.get("describing_function", {}).items():
        ax_g.semilogx(d["frequency_hz"], d["gain_db"], marker=".", label=f"{name} amplitude")
        ax_p.semilogx(d["frequency_hz"], d["phase_deg"], marker=".", label=f"{name} amplitude")
    for level in (-3, 3):
        ax_g.axhline(level, color="0.6", lw=0.8, ls="--")
    ax_g.set_ylabel("gain [dB]")
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel("frequency [Hz]")
    ax_g.set_title(f"{dof}: describing function (achieved / commanded)")
    for ax in (ax_g, ax_p):
        ax.grid(True, which="both", alpha=0.3)
    if ax_g.get_legend_handles_labels()[0]:
        ax_g.legend(fontsize=8)
    return fig


def _noise_figure(result: dict):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 4), constrained_layout=True)
    ax = fig.subplots()
    for dof, d in result["dofs"].items():
        n = d.get("acceleration_noise_ratio")
        if n and n["ratio"]:
            ax.loglog(n["frequency_hz"], [r if r and r > 0 else float("nan") for r in n["ratio"]], marker="o", label=dof)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("acceleration noise ratio [-]")
    ax.grid(True, which="both", alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    return fig


def write_qualify(result: dict, out_dir, *, overwrite: bool = False, figures: bool = True) -> Path:
    """qualify.json, report.md and the figures (df_<dof>.png, noise.png), written atomically into
    out_dir (an existing folder is replaced only with overwrite=True and only when it is a
    qualification folder written by stewart)."""
    result = _strict(result)
    text = json.dumps(result, indent=1, allow_nan=False)
    md = datasheet(result)

    def write(tmp: Path) -> None:
        (tmp / "qualify.json").write_text(text)
        body = list(md)
        if figures:
            for dof, entry in result["dofs"].items():
                if entry.get("describing_function"):
                    _df_figure(entry, dof).savefig(tmp / f"df_{dof}.png", dpi=100)
                    body += [f"![describing function {dof}](df_{dof}.png)", ""]
            if any(d.get("acceleration_noise_ratio") for d in result["dofs"].values()):
                _noise_figure(result).savefig(tmp / "noise.png", dpi=100)
                body += ["![acceleration noise](noise.png)", ""]
        (tmp / "report.md").write_text("\n".join(body))

    return write_atomically(out_dir, write, overwrite=overwrite, kind=QUALIFY)
