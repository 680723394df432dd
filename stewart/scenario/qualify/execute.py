"""Running the qualification battery: one simulation per TestRun (its own plan: the scenario's
model, hydraulics, plant options, control period and latency with the test signal), the figures of
each run (measure.py), and qualify.json's structure (docs/qualification.md)."""

from __future__ import annotations

import math

import numpy as np

from stewart.core.errors import ScenarioError, SimulationError
from stewart.output.folders import QUALIFY
from stewart.scenario.freqresp import DOFS
from stewart.scenario.plan import prepare
from stewart.scenario.qualify import analysis, measure
from stewart.scenario.qualify import battery as battery_mod

__all__ = ["SCHEMA", "run_battery"]

SCHEMA = QUALIFY.schema


def _simulate(b, run, trajectory, should_stop):
    """(plan, result) of one simulation of `run` with `trajectory` (a table or an object); a
    {"error": ...} dict instead of the plan when it could not run."""
    table = trajectory if isinstance(trajectory, dict) else None
    sc = battery_mod.quiet_scenario(b.scenario, table or {"type": "hold"}, run.duration_s)
    try:
        plan = prepare(sc, [b.controller], params={b.controller: b.params} if b.params else None,
                       trajectory=None if table is not None else trajectory)
    except ScenarioError as exc:
        return {"error": str(exc)}, None
    try:
        r = plan.simulate(plan.controller(b.controller), duration_s=run.duration_s, should_stop=should_stop)
    except SimulationError as exc:
        return {"error": f"the simulation failed: {exc}"}, None
    return plan, r


def _run_one(b, run, should_stop):
    """The figures of one run; None when it was interrupted; {"error": ...} when it failed. A run
    with info["baseline"] is simulated twice, with its trajectory and held at home, and the
    measure gets both motions."""
    plan, r = _simulate(b, run, run.trajectory, should_stop)
    if r is None:
        return plan
    if r.status == "interrupted":
        return None
    pose0 = np.asarray(plan.references.pose[0])
    motion = analysis.platform_motion(r, plan.platform, pose0)
    if run.info.get("baseline"):
        base_plan, base = _simulate(b, run, {"type": "hold"}, should_stop)
        if base is None:
            return base_plan
        if base.status == "interrupted":
            return None
        motion = {**motion, "baseline": analysis.platform_motion(base, base_plan.platform, pose0)}
    command = measure.commanded_motion(plan, run, np.asarray(r.t))
    return measure.MEASURES[run.test](motion, command, run, r, plan)


def run_battery(b, *, progress=None, should_stop=None) -> dict:
    """qualify.json's content for the battery `b` (battery.plan_battery): the runs in turn; a
    signal (should_stop) ends the battery after the runs finished so far, status "interrupted"."""
    done: list[tuple] = []
    status = "done"
    for k, run in enumerate(b.runs):
        if should_stop is not None and should_stop():
            status = "interrupted"
            break
        figures = _run_one(b, run, should_stop)
        if figures is None:
            status = "interrupted"
            break
        done.append((run, figures))
        if progress is not None:
            progress(k + 1, len(b.runs), run)
    return assemble(b, done, status)


def _signed(limits) -> list[float]:
    return [-limits[0].value, limits[1].value]


def _envelope_entry(env) -> dict:
    return {"excursion_kinematic": _signed(env.excursion), "excursion_binding": [lim.binding for lim in env.excursion],
            "velocity_limit": _signed(env.velocity), "velocity_binding": [lim.binding for lim in env.velocity],
            "acceleration_limit": _signed(env.acceleration),
            "acceleration_binding": [lim.binding for lim in env.acceleration]}


def _errors(done) -> list[dict]:
    return [{"test": run.test, "dof": run.dof, "error": fig["error"]} for run, fig in done if "error" in fig]


def _dof_entry(dof: str, done) -> dict:
    mine = [(run, fig) for run, fig in done if run.dof == dof and "error" not in fig]
    by_test: dict[str, list] = {}
    for run, fig in mine:
        by_test.setdefault(run.test, []).append(fig)
    out: dict = {}
    if "excursion" in by_test:
        e = by_test["excursion"][0]
        out.update(excursion=e["achieved"], excursion_commanded=e["commanded"], excursion_peak=e["peak"])
    if "velocity" in by_test:
        v = by_test["velocity"][0]
        out.update(velocity_max=min(-v["velocity_range"][0], v["velocity_range"][1]), velocity_range=v["velocity_range"],
                   acceleration_max=min(-v["acceleration_range"][0], v["acceleration_range"][1]),
                   acceleration_range=v["acceleration_range"], velocity_peak=v["velocity_peak"],
                   velocity_commanded_peak=v["commanded_velocity_peak"], saturated_off_axis=v["off_axis_m_rad"])
    df = {name: by_test[f"df_{name}"][0] for name in ("small", "large") if f"df_{name}" in by_test}
    if df:
        out["describing_function"] = df
    if "noise" in by_test:
        rows = sorted(by_test["noise"], key=lambda n: n["f_hz"])
        out["acceleration_noise_ratio"] = {
            "frequency_hz": [n["f_hz"] for n in rows], "ratio": [n["ratio"] for n in rows],
            "acceleration_amplitude": [n["acceleration_amplitude"] for n in rows],
            "commanded_acceleration_amplitude": [n["commanded_acceleration_amplitude"] for n in rows]}
        out.update(turnaround_bump_m_s2=rows[0]["turnaround_bump"], turnaround_elsewhere_m_s2=rows[0]["turnaround_elsewhere"],
                   turnaround_f_hz=rows[0]["f_hz"])
    if "hysteresis" in by_test:
        h = by_test["hysteresis"][0]
        out.update(hysteresis=h["hysteresis"], hysteresis_f_hz=h["f_hz"])
    if "threshold" in by_test:
        t = by_test["threshold"][0]
        out.update(dynamic_threshold_s=t["dynamic_threshold_s"], threshold_step=t["acceleration"])
    if "delay" in by_test:
        t = by_test["delay"][0]
        out.update(transport_delay_s=t["transport_delay_s"], delay_step=t["acceleration"])
    return out


def _combined_entry(b, done) -> dict:
    c = b.combined
    out = {"direction": c["direction"], "excursion_kinematic": _signed(c["excursion"]),
           "excursion_binding": [lim.binding for lim in c["excursion"]],
           "velocity_limit": c["velocity"].value, "velocity_binding": c["velocity"].binding,
           "acceleration_limit": c["acceleration"].value, "acceleration_binding": c["acceleration"].binding}
    for run, fig in done:
        if "error" in fig:
            continue
        if run.test == "combined_excursion":
            out.update(excursion=fig["achieved"], excursion_commanded=fig["commanded"])
        elif run.test == "combined_velocity":
            out.update(velocity_max=min(-fig["velocity_range"][0], fig["velocity_range"][1]),
                       velocity_range=fig["velocity_range"],
                       acceleration_max=min(-fig["acceleration_range"][0], fig["acceleration_range"][1]),
                       acceleration_range=fig["acceleration_range"])
    return out


def _one(done, test: str) -> dict | None:
    return next((fig for run, fig in done if run.test == test and "error" not in fig), None)


def assemble(b, done, status: str) -> dict:
    """qualify.json (module docstring) from the runs done."""
    dofs = {dof: _dof_entry(dof, done) for dof in b.dofs}
    delays = [d["transport_delay_s"] for d in dofs.values() if d.get("transport_delay_s") is not None
              and math.isfinite(d["transport_delay_s"])]
    rep = _one(done, "repeatability")
    bal = _one(done, "leg_balance")
    return {
        "schema": SCHEMA, "status": status, "scenario": b.scenario.name, "controller": b.controller,
        "params": b.params, "quick": b.quick, "control_dt_s": b.control_dt_s,
        "runs": {"planned": len(b.runs), "done": len(done),
                 "simulated_s": sum(r.duration_s * (2 if r.info.get("baseline") else 1) for r, _ in done)},
        "dofs": dofs,
        "transport_delay_s": max(delays) if delays else None,
        "repeatability_g": rep["repeatability_g"] if rep else None,
        "repeatability": rep, "leg_balance": bal, "combined": _combined_entry(b, done),
        "envelope": {dof: _envelope_entry(b.envelope[dof]) for dof in DOFS},
        "errors": _errors(done),
        "methods": methods(b),
    }


def methods(b) -> dict:
    """The battery's settings, for the report (the constants of battery.py and measure.py)."""
    m = battery_mod
    cfg = m.DF_QUICK if b.quick else m.DF
    return {"stroke_margin_m": m.STROKE_MARGIN_M, "excursion_speed_share": m.EXCURSION_SPEED,
            "saturating_demand": m.SATURATING_DEMAND, "fast_step_share": m.FAST_STEP_SHARE,
            "describing_function": cfg, "noise_hz": list(m.NOISE_HZ_QUICK if b.quick else m.NOISE_HZ),
            "noise_share": m.NOISE_SHARE, "hysteresis_hz": m.HYSTERESIS_HZ_QUICK if b.quick else m.HYSTERESIS_HZ,
            "hysteresis_share": m.HYSTERESIS_SHARE, "threshold_step": m.THRESHOLD_STEP, "delay_step": m.DELAY_STEP,
            "threshold_level": measure.THRESHOLD_LEVEL, "delay_level": measure.DELAY_LEVEL,
            "crossing_hold_s": measure.CROSSING_HOLD_S, "acceleration_band_hz": analysis.ACCELERATION_BAND_HZ,
            "repeat_period_s": m.REPEAT_PERIOD_S, "repeat_hz": m.REPEAT_HZ,
            "leg_balance": {"f_hz": m.BALANCE_HZ, "share": m.BALANCE_SHARE, "hold_s": m.BALANCE_HOLD_S}}
