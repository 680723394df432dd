"""The OMCT folder: omct.json (strict JSON; gains in SI per unit input, phases in degrees), report.md
with a table per test, and the standard's plots (gain and phase against frequency, one figure per
test: omct_<test>.png), written atomically (stewart.output.folders, kind OMCT)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from stewart.output.folders import OMCT, write_atomically
from stewart.scenario.qualify.report import _strict

__all__ = ["write_omct"]


def _f(v, digits=3) -> str:
    return "n/a" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{digits}g}"


def _table(name: str, e: dict) -> list[str]:
    pred = "predicted_gain" in e
    head = "| w [rad/s] | input | gain | phase [deg] | coherence |" + (" predicted gain | predicted phase [deg] |"
                                                                     if pred else "")
    rows = [f"### {name}: {e['label']} (gain in {e['unit']})", "", head,
            "|---|---|---|---|---|" + ("---|---|" if pred else "")]
    for i, w in enumerate(e["frequency_rad_s"]):
        line = (f"| {w:.3f} | {_f(e['input_amplitude'][i])} | {_f(e['gain'][i], 4)} | {_f(e['phase_deg'][i], 4)} | "
                f"{_f(e['coherence'][i], 4)} |")
        if pred:
            line += f" {_f(e['predicted_gain'][i], 4)} | {_f(e['predicted_phase_deg'][i], 4)} |"
        rows.append(line)
    return [*rows, ""]


def report_lines(result: dict) -> list[str]:
    runs = result["runs"]
    status = result["status"] if result["status"] == "done" else f"**{result['status']}**"
    lines = [f"# OMCT (ICAO 9625 Attachment F): {result['scenario']}, {result['algorithm']} cueing, "
             f"controller {result['controller']}", "",
             f"Status {status}: {runs['done']} of {runs['planned']} runs, {runs['simulated_s']:.0f} s simulated; "
             f"reference point {result['reference_point_m']} m, cueing period {result['cueing_period_s'] * 1e3:g} ms, "
             f"control period {result['control_dt_s'] * 1e3:g} ms{' (quick: 4 frequencies)' if result['quick'] else ''}. "
             "Input: a sine of the vehicle's specific force (about rest) or angular rate at the reference point; "
             "output: the accelerometer and gyro there (the motion felt), or the platform's angle for the "
             "cross-couplings. Predicted: the washout's closed form times the platform's measured response in the "
             "same run (classical only). Method, amplitudes and checks: docs/cueing.md, \"OMCT\".", ""]
    for name, e in result["tests"].items():
        lines += _table(name, e)
    if result.get("errors"):
        lines += ["## Runs that failed", ""] + [f"- {e['input']} at {e['omega_rad_s']:.3f} rad/s: {e['error'][:200]}"
                                                for e in result["errors"]]
    return lines


def _washout_curve(result: dict, name: str):
    """(w, gain, phase [deg]) of the classical washout's closed form on 100 frequencies spanning the
    test's, or None (MPC: no closed form)."""
    e = result["tests"][name]
    if result["algorithm"] != "classical" or not e["frequency_rad_s"]:
        return None
    from stewart.cueing import classical_response
    from stewart.scenario.omct.design import TESTS

    test = TESTS[name]
    kind, which = test.output
    key = which if kind == "angle" else ("f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z")[
        which + (3 if kind == "omega" else 0)]
    w = np.geomspace(min(e["frequency_rad_s"]) / 1.5, max(e["frequency_rad_s"]) * 1.5, 100)
    h = classical_response(w, result["cueing_params"], result["reference_point_m"]).get(key, test.input)
    return w, np.abs(h), np.degrees(np.unwrap(np.angle(h)))


def _figure(name: str, e: dict, curve=None):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 5.5), constrained_layout=True)
    ax_g, ax_p = fig.subplots(2, 1, sharex=True)
    w = e["frequency_rad_s"]
    if curve is not None:  # the washout's closed form on a fine grid
        ax_g.loglog(curve[0], curve[1], ls="--", color="0.5", label="washout (closed form)")
        ax_p.semilogx(curve[0], curve[2], ls="--", color="0.5")
    if "predicted_gain" in e:
        ax_g.loglog(w, e["predicted_gain"], color="C1", label="washout x measured platform")
        ax_p.semilogx(w, e["predicted_phase_deg"], color="C1")
    ax_g.loglog(w, e["gain"], ls="none", marker="o", color="C0", label="measured (whole chain)")
    ax_p.semilogx(w, e["phase_deg"], ls="none", marker="o", color="C0")
    ax_g.set_ylabel(f"gain [{e['unit']}]")
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel("frequency [rad/s]")
    ax_g.set_title(f"OMCT {name}: {e['label']}")
    for ax in (ax_g, ax_p):
        ax.grid(True, which="both", alpha=0.3)
    ax_g.legend(fontsize=8)
    return fig


def write_omct(result: dict, out_dir, *, overwrite: bool = False, figures: bool = True) -> Path:
    """omct.json, report.md and omct_<test>.png, written atomically into out_dir (an existing
    folder is replaced only with overwrite=True and only when it is an OMCT folder of stewart)."""
    result = _strict(result)
    text = json.dumps(result, indent=1, allow_nan=False)
    md = report_lines(result)

    def write(tmp: Path) -> None:
        (tmp / "omct.json").write_text(text)
        body = list(md)
        if figures:
            for name, e in result["tests"].items():
                if e["frequency_rad_s"]:
                    _figure(name, e, _washout_curve(result, name)).savefig(tmp / f"omct_{name}.png", dpi=100)
                    body += [f"![OMCT {name}](omct_{name}.png)", ""]
        (tmp / "report.md").write_text("\n".join(body))

    return write_atomically(out_dir, write, overwrite=overwrite, kind=OMCT)
