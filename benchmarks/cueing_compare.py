"""Classical washout vs MPC cueing through the whole chain (cueing -> Pinocchio leg references ->
controllers -> hydraulics -> MuJoCo -> the accelerometer and gyro at the pilot's head).

    .venv/bin/python benchmarks/cueing_compare.py                       # bundled + held-out, arc
    .venv/bin/python benchmarks/cueing_compare.py --controllers arc,cascade --json out.json
    .venv/bin/python benchmarks/cueing_compare.py --held-out none --mpc reference_preview=1

Bundled: the three scenario pairs the MPC was designed on. Held-out (HELD_OUT): manoeuvres not
used while designing it, each run through the bundled pair's scenario with only [cueing].input
and duration_s changed: a slalom, a combined surge/sway step, a slower gentler lane change, a
gentler braking, and two seeds of random vehicle motion in all six cues.

Per bundled pair (cueing_<name>.toml classical, cueing_<name>_mpc.toml MPC) and controller:
  classical: the largest gain (specific_force_scale = angular_rate_scale, steps of 0.05 from 1
             down) with which the scenario loads (every leg reachable, joints in range) and the run
             hits no limit and keeps the MPC's stroke margin (STROKE_USE_MAX): the washout as a
             simulator engineer would fit it to the workspace;
  mpc:       its defaults.
Felt metrics (the sensors at the reference point) against the vehicle's over the whole run; the
MPC's compute time per cueing step (OSQP solve, median / 99th percentile / max) and a bare
`mujoco.mj_step` of the same model timed in the same process; `uptime` before and after.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from stewart.core.errors import ScenarioError  # noqa: E402
from stewart.scenario.overrides import parse_assignment, with_values  # noqa: E402
from stewart.scenario.runner import prepare, run_prepared  # noqa: E402
from stewart.scenario.schema import load_scenario  # noqa: E402

PAIRS = ("lane_change", "braking", "takeoff")
# (label, the pair whose scenarios carry it, the manoeuvre's input table)
HELD_OUT = (
    ("slalom", "lane_change", {"manoeuvre": "slalom"}),
    ("step 1.5/-1.0 m/s²", "braking", {"manoeuvre": "step", "f_x": 1.5, "f_y": -1.0, "hold_s": 10.0}),
    ("lane change 2 m/s² 30 m/s 4 s", "lane_change",
     {"manoeuvre": "lane_change", "peak_lateral_m_s2": 2.0, "speed_m_s": 30.0, "period_s": 4.0}),
    ("braking 0.3 g from 15 m/s", "braking", {"manoeuvre": "braking", "deceleration_m_s2": 3.0, "speed_m_s": 15.0}),
    ("random seed 1", "lane_change", {"manoeuvre": "random", "seed": 1}),
    ("random seed 2", "lane_change", {"manoeuvre": "random", "seed": 2}),
)
# The classical washout keeps the MPC's stroke margin (0.02 m from each end of the 0.5 m stroke), so
# both use the same workspace: stroke use <= 1 - 2 * 0.02 / 0.5.
STROKE_USE_MAX = 1.0 - 2 * 0.02 / 0.5


def load_avg() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def run(scenario, controller):
    plan = prepare(scenario, [controller])
    out = run_prepared(plan, [controller])
    rec = out.runs[0]
    return rec.cueing["metrics"], plan, rec.result.status


def command_fit(scenario, top: float, step: float = 0.05) -> float:
    """The largest gain (steps of `step` from top) whose set points keep STROKE_USE_MAX (no plant:
    the legs' lengths from the commanded pose); the chain's search starts one step above it."""
    from stewart.cueing import cueing_trajectory

    low = with_values(scenario, {"cueing.specific_force_scale": [0.1] * 3, "cueing.angular_rate_scale": [0.1] * 3})
    plan = prepare(low, ["arc"])  # for the vehicle, the limits and the period (a low gain always loads)
    spec, lim, traj = plan.cueing.spec, plan.cueing.limits, plan.trajectory
    s = top
    while s > 0.0999:
        p = dict(spec.params)
        p["specific_force_scale"] = p["angular_rate_scale"] = (s, s, s)
        tr = cueing_trajectory(spec.vehicle, "classical", p, period_s=traj.period_s, duration_s=float(traj.t_s[-1]),
                               home_position=plan.platform.home_position, reference_point_m=spec.reference_point_m,
                               limits=lim)
        off = tr.offsets(np.arange(0.0, float(tr.t_s[-1]), 1e-3))[0]
        x = (lim.leg_lengths(off) - lim.retracted_length_m) / lim.stroke_m
        if np.max(np.abs(x - 0.5)) / 0.5 <= STROKE_USE_MAX:
            return s
        s = round(s - step, 4)
    return s


def classical_fit(scenario, controller, top: float, step: float = 0.05):
    s = top
    while s > 0.0999:
        trial = with_values(scenario, {"cueing.specific_force_scale": [s, s, s], "cueing.angular_rate_scale": [s, s, s]})
        try:
            m, _plan, status = run(trial, controller)
        except ScenarioError as exc:
            print(f"    scale {s:.2f}: refused ({str(exc)[:90]})", flush=True)
            s = round(s - step, 4)
            continue
        ws = m["workspace"]
        if status == "ok" and not ws["limit_hit"] and ws["stroke_use"] <= STROKE_USE_MAX:
            return s, m
        print(f"    scale {s:.2f}: limit ({ws['binding']} {max(ws['stroke_use'], ws['valve_opening_use']):.3f})", flush=True)
        s = round(s - step, 4)
    raise RuntimeError("no scale fits")


def bare_step_us(plan, n: int = 4000) -> float:
    m = plan.platform.model
    d = mujoco.MjData(m)
    plan.platform.assemble(d, plan.references.pose[0])
    d.ctrl[:] = plan.hold_forces_n
    start = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(m, d)
    return (time.perf_counter() - start) / n * 1e6


def row(name, ctrl, algo, scale, m):
    f, w = m["felt"]["specific_force"], m["felt"]["angular_rate"]
    ws = m["workspace"]
    return {"manoeuvre": name, "controller": ctrl, "algorithm": algo, "scale": scale,
            "f_rmse": f["rmse"], "f_rmse_xyz": [f[a]["rmse"] for a in "xyz"],
            "f_false": f["false_cue_share"], "f_corr_xyz": [f[a]["correlation"] for a in "xyz"],
            "w_rmse": w["rmse"], "w_false": w["false_cue_share"],
            "f_rmse_command": m["command"]["specific_force"]["rmse"],
            "f_false_command": m["command"]["specific_force"]["false_cue_share"],
            "w_false_command": m["command"]["angular_rate"]["false_cue_share"],
            "stroke_use": ws["stroke_use"], "velocity_use": ws["velocity_use"],
            "valve_use": ws["valve_opening_use"], "binding": ws["binding"], "limit_hit": ws["limit_hit"],
            "solver": m.get("solver"), "compute_s_per_step": m.get("compute_s_per_step"),
            "period_s": m.get("period_s")}


def cases(pairs, held_out):
    """(label, set, classical scenario, mpc scenario) for the bundled pairs and the held-out set."""
    from stewart.cueing import manoeuvre

    for name in pairs:
        yield (name, "bundled", load_scenario(ROOT / "scenarios" / f"cueing_{name}.toml"),
               load_scenario(ROOT / "scenarios" / f"cueing_{name}_mpc.toml"))
    for label, pair, table in held_out:
        duration = manoeuvre(table["manoeuvre"], {k: v for k, v in table.items() if k != "manoeuvre"}).duration_s
        values = {"cueing.input": dict(table), "duration_s": float(duration)}
        yield (label, "held-out", with_values(load_scenario(ROOT / "scenarios" / f"cueing_{pair}.toml"),
                                              {**values, "cueing.specific_force_scale": [1.0] * 3,
                                               "cueing.angular_rate_scale": [1.0] * 3}),
               with_values(load_scenario(ROOT / "scenarios" / f"cueing_{pair}_mpc.toml"), values))


def verdict(c, m, tail: str = "") -> str:
    """The issue's target: >= 15 % lower specific-force RMSE, no more false cues, no limit hit;
    tail "" for the felt cue (the sensors), "_command" for the set points' cue at the head."""
    gain = 1 - m["f_rmse" + tail] / c["f_rmse" + tail]
    # The set points keep the stroke margin by construction (the MPC's rows; classical: the fitted
    # gain), so a limit hit (valve or stroke in the chain) judges only the felt cue.
    ok = (gain >= 0.15 and m["f_false" + tail] <= c["f_false" + tail] and m["w_false" + tail] <= c["w_false" + tail]
          and not (m["limit_hit"] and not tail))
    return "met" if ok else "not met"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--controllers", default="arc")
    ap.add_argument("--pairs", default=",".join(PAIRS))
    ap.add_argument("--held-out", default="all", help="all, none, or comma-separated indices into HELD_OUT")
    ap.add_argument("--mpc", action="append", default=[], help="KEY=VALUE set in the MPC's [cueing] (repeatable)")
    ap.add_argument("--json", default=None)
    ap.add_argument("--table-from", default=None, help="print the tables of a --json file (no runs)")
    args = ap.parse_args()
    if args.table_from:
        saved = json.loads(Path(args.table_from).read_text())
        print(f"from {args.table_from}: load {saved['load']}, bare mj_step {saved['bare_mj_step_us']:.1f} us, "
              f"MPC overrides {saved.get('mpc_overrides', [])}\n")
        tables(saved["rows"])
        return
    held = HELD_OUT if args.held_out == "all" else () if args.held_out == "none" else tuple(
        HELD_OUT[int(i)] for i in args.held_out.split(","))
    overrides = {}
    for kv in args.mpc:
        key, value = parse_assignment(kv)
        overrides[f"cueing.{key}"] = value
    rows = []
    print(f"load average before: {load_avg()}", flush=True)
    bare = None
    for name, group, base, mpc in cases([p for p in args.pairs.split(",") if p], held):
        mpc = with_values(mpc, overrides)
        top = command_fit(base, 1.0)
        for ctrl in args.controllers.split(","):
            start = min(1.0, round(top + 0.05, 4))
            print(f"{name} / {ctrl}: classical scale search from {start} (set points fit {top})", flush=True)
            scale, m_c = classical_fit(base, ctrl, start)
            rows.append({**row(name, ctrl, "classical", scale, m_c), "set": group})
            m_m, plan, _status = run(mpc, ctrl)
            rows.append({**row(name, ctrl, "mpc", 1.0, m_m), "set": group})
            if bare is None:
                bare = bare_step_us(plan)
    print(f"load average after: {load_avg()}; bare mj_step {bare:.1f} us (same process)\n")
    tables(rows)
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "bare_mj_step_us": bare, "load": load_avg(),
                                               "mpc_overrides": args.mpc}, indent=1))


def tables(rows) -> None:
    print("| set | manoeuvre | controller | algorithm | gain | f RMSE felt [m/s²] (x, y, z) | f false cues "
          "| ω RMSE felt [deg/s] | ω false cues | binding (use) | limit hit | MPC solve median / p99 / max [ms] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        s = r["solver"] or {}
        solve = (f"{1e3 * s['solve_s_median']:.2f} / {1e3 * s['solve_s_p99']:.2f} / {1e3 * s['solve_s_max']:.1f}"
                 if s else "-")
        xyz = ", ".join(f"{v:.3f}" for v in r["f_rmse_xyz"])
        print(f"| {r['set']} | {r['manoeuvre']} | {r['controller']} | {r['algorithm']} | {r['scale']:.2f} | "
              f"{r['f_rmse']:.3f} ({xyz}) | {r['f_false']:.3f} | {np.degrees(r['w_rmse']):.2f} | {r['w_false']:.3f} | "
              f"{r['binding']} ({max(r['stroke_use'], r['valve_use']):.2f}) | {'yes' if r['limit_hit'] else 'no'} "
              f"| {solve} |")
    print("\n| set | manoeuvre | controller | MPC vs classical: felt f RMSE | f false cues | ω false cues | target (felt) "
          "| set points' f RMSE | f / ω false cues | target (set points) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for i in range(0, len(rows), 2):
        c, m = rows[i], rows[i + 1]
        print(f"| {c['set']} | {c['manoeuvre']} | {c['controller']} | {100 * (m['f_rmse'] / c['f_rmse'] - 1):+.1f} % | "
              f"{c['f_false']:.3f} -> {m['f_false']:.3f} | {c['w_false']:.3f} -> {m['w_false']:.3f} | {verdict(c, m)} | "
              f"{100 * (m['f_rmse_command'] / c['f_rmse_command'] - 1):+.1f} % | "
              f"{c['f_false_command']:.3f} -> {m['f_false_command']:.3f} / {c['w_false_command']:.3f} -> "
              f"{m['w_false_command']:.3f} | {verdict(c, m, '_command')} |")


if __name__ == "__main__":
    main()
