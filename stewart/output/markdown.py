"""report.md: the report as Markdown (tables of the metrics, expectations, figures)."""

from __future__ import annotations

import math
from pathlib import Path

__all__ = ["markdown"]


def _fmt(v, scale=1.0, digits=3):
    if v is None:
        return "—"
    return f"{v * scale:.{digits}g}"


def _md_channels(channels: list[dict]) -> list[str]:
    lines = [
        "| channel | RMS error [mm] | max error [mm] | mean abs error [mm] | convergence time [s] "
        "| chattering TV [1/s] | saturation [%] |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in channels:
        conv = "not converged" if c["convergence_time_s"] is None else _fmt(c["convergence_time_s"])
        lines.append(
            f"| {c['name']} | {_fmt(c['rms_error_m'], 1e3)} | {_fmt(c['max_error_m'], 1e3)} "
            f"| {_fmt(c['mean_abs_error_m'], 1e3)} | {conv} | {_fmt(c['chattering_tv_per_s'])} "
            f"| {_fmt(c['saturation_fraction'], 100)} |"
        )
    return lines


def _md_pose(pose: dict) -> list[str]:
    deg = 180.0 / math.pi
    return [
        "| quantity | RMS | max | x RMS | y RMS | z RMS |",
        "|---|---|---|---|---|---|",
        f"| position error [mm] | {_fmt(pose['position_rms_m'], 1e3)} | {_fmt(pose['position_max_m'], 1e3)} | "
        + " | ".join(_fmt(pose[f"position_{a}_rms_m"], 1e3) for a in "xyz") + " |",
        f"| orientation error [deg] | {_fmt(pose['orientation_rms_rad'], deg)} "
        f"| {_fmt(pose['orientation_max_rad'], deg)} | "
        + " | ".join(_fmt(pose[f"orientation_{a}_rms_rad"], deg) for a in "xyz") + " |",
    ]


def _md_expectations(ev: list[dict]) -> list[str]:
    lines = ["| metric | limit | value | result |", "|---|---|---|---|"]
    for e in ev:
        lines.append(f"| {e['metric']} | {_fmt(e['limit'], digits=4)} | {_fmt(e['value'], digits=4)} "
                     f"| {'pass' if e['passed'] else '**FAIL**'} |")
    return lines


def _markdown(report: dict, figures: dict[str, list[str]]) -> str:
    status = report["status"]
    verdict = "PASSED" if report["passed"] else "NOT PASSED"
    if len(report["runs"]) > 1:  # every run is judged against the same expectations
        failing = report.get("failed_expectations") or []
        verdict += " (every run judged" + (f"; failing: {', '.join(failing)})" if failing else ")")
    lines = [f"# {report['scenario']}", ""]
    if report.get("description"):
        lines += [report["description"], ""]
    lines += [
        f"**Status:** {status} — **{verdict}**" + (f" — error: `{report['error']}`" if report["error"] else ""),
        "",
        f"Primary run `{report['runs'][0]['name']}` (controller `{report['controller']}`); simulated "
        f"{_fmt(report['duration_s'], digits=4)} s, physics step {_fmt(report['physics_dt_s'])} s, control period "
        f"{_fmt(report['control_dt_s'])} s, wall time {_fmt(report['wall_time_s'])} s, real-time factor "
        f"{_fmt(report['real_time_factor'])}; seed {report['seed']}.",
        "",
        f"Metrics over t >= {report['metrics_window_start_s']} s; convergence band ±"
        f"{_fmt(report['convergence_band_m'], 1e3)} mm (convergence time looks at the whole run); "
        f"saturation = |u| >= 0.999 × {report['command_limit']}.",
        "",
    ]
    if report.get("findings"):
        lines += ["## What reproduced", ""] + [f"- {f}" for f in report["findings"]] + [""]
    if report["expectations"]:
        lines += ["## Expectations (primary run)", ""] + _md_expectations(report["expectations"]) + [""]
    if len(report["runs"]) > 1:
        lines += ["## Runs", "", "| run | controller | case | status | passed | worst RMS [mm] | worst max [mm] |",
                  "|---|---|---|---|---|---|---|"]
        for r in report["runs"]:
            rms = [c["rms_error_m"] for c in r["channels"] if c["rms_error_m"] is not None]
            mx = [c["max_error_m"] for c in r["channels"] if c["max_error_m"] is not None]
            lines.append(f"| {r['name']} | {r['controller']} | {r['case'] or ''} | {r['status']} | "
                         f"{'yes' if r['passed'] else 'no'} | {_fmt(max(rms) if rms else None, 1e3)} | "
                         f"{_fmt(max(mx) if mx else None, 1e3)} |")
        lines.append("")
    for r in report["runs"]:
        lines += [f"## Run `{r['name']}`", "",
                  f"Controller `{r['controller']}`" + (f", case `{r['case']}`" if r["case"] else "")
                  + f", status {r['status']}" + (f" (error: `{r['error']}`)" if r["error"] else "") + ".", ""]
        lines += _md_channels(r["channels"]) + [""]
        if len(report["runs"]) > 1 and r.get("expectations"):
            lines += [f"Expectations: {'passed' if r['passed'] else '**not passed**'}", ""]
            lines += _md_expectations(r["expectations"]) + [""]
        if r["pose"]:
            lines += ["Platform pose:", ""] + _md_pose(r["pose"]) + [""]
        if r["closure_error_max_m"] is not None:
            lines += [f"Max closure error: {_fmt(r['closure_error_max_m'], 1e3)} mm.", ""]
        if r.get("cueing"):
            from stewart.output.cueing_metrics import cueing_markdown

            lines += cueing_markdown(r["cueing"])
        for rel in figures.get(r["name"], []):
            lines += [f"![{Path(rel).stem}]({rel})", ""]
    if figures.get("comparison"):
        lines += ["## Comparison", ""]
        for rel in figures["comparison"]:
            lines += [f"![{Path(rel).stem}]({rel})", ""]
    return "\n".join(lines)


markdown = _markdown
