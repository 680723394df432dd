"""Classical washout vs MPC cueing through the whole chain (cueing -> Pinocchio leg references ->
controllers -> hydraulics -> MuJoCo -> the accelerometer and gyro at the pilot's head).

    .venv/bin/python benchmarks/cueing_compare.py                       # the bundled pairs, arc
    .venv/bin/python benchmarks/cueing_compare.py --controllers arc,cascade --json out.json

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
from stewart.scenario.overrides import with_values  # noqa: E402
from stewart.scenario.runner import prepare, run_prepared  # noqa: E402
from stewart.scenario.schema import load_scenario  # noqa: E402

PAIRS = ("lane_change", "braking", "takeoff")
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
            "stroke_use": ws["stroke_use"], "velocity_use": ws["velocity_use"],
            "valve_use": ws["valve_opening_use"], "binding": ws["binding"], "limit_hit": ws["limit_hit"],
            "solver": m.get("solver"), "compute_s_per_step": m.get("compute_s_per_step"),
            "period_s": m.get("period_s")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--controllers", default="arc")
    ap.add_argument("--pairs", default=",".join(PAIRS))
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    rows = []
    print(f"load average before: {load_avg()}", flush=True)
    bare = None
    for name in args.pairs.split(","):
        base = load_scenario(ROOT / "scenarios" / f"cueing_{name}.toml")
        mpc = load_scenario(ROOT / "scenarios" / f"cueing_{name}_mpc.toml")
        top = float(dict(base.cueing).get("specific_force_scale", 1.0)) if not isinstance(
            dict(base.cueing).get("specific_force_scale", 1.0), list) else float(dict(base.cueing)["specific_force_scale"][0])
        for ctrl in args.controllers.split(","):
            print(f"{name} / {ctrl}: classical scale search from {top}", flush=True)
            scale, m_c = classical_fit(base, ctrl, max(top, 1.0))
            rows.append(row(name, ctrl, "classical", scale, m_c))
            m_m, plan, _status = run(mpc, ctrl)
            rows.append(row(name, ctrl, "mpc", 1.0, m_m))
            if bare is None:
                bare = bare_step_us(plan)
    print(f"load average after: {load_avg()}; bare mj_step {bare:.1f} us (same process)\n")
    print("| manoeuvre | controller | algorithm | gain | f RMSE felt [m/s²] (x, y, z) | f false cues | ω RMSE felt [deg/s] "
          "| ω false cues | binding (use) | limit hit | MPC solve median / p99 / max [ms] |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        s = r["solver"] or {}
        solve = (f"{1e3 * s['solve_s_median']:.2f} / {1e3 * s['solve_s_p99']:.2f} / {1e3 * s['solve_s_max']:.1f}"
                 if s else "-")
        xyz = ", ".join(f"{v:.3f}" for v in r["f_rmse_xyz"])
        print(f"| {r['manoeuvre']} | {r['controller']} | {r['algorithm']} | {r['scale']:.2f} | {r['f_rmse']:.3f} ({xyz}) | "
              f"{r['f_false']:.3f} | {np.degrees(r['w_rmse']):.2f} | {r['w_false']:.3f} | {r['binding']} "
              f"({max(r['stroke_use'], r['velocity_use'], r['valve_use']):.2f}) | {'yes' if r['limit_hit'] else 'no'} "
              f"| {solve} |")
    print("\nMPC vs classical (felt specific-force RMSE):")
    for i in range(0, len(rows), 2):
        c, m = rows[i], rows[i + 1]
        print(f"  {c['manoeuvre']} / {c['controller']}: {100 * (1 - m['f_rmse'] / c['f_rmse']):+.1f} % "
              f"(false cues f {c['f_false']:.3f} -> {m['f_false']:.3f}, omega {c['w_false']:.3f} -> {m['w_false']:.3f})")
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "bare_mj_step_us": bare, "load": load_avg()}, indent=1))


if __name__ == "__main__":
    main()
