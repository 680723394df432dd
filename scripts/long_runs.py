"""Issue 17's long-run must-show: ARC and cascade with their defaults on long runs, at 1 ms latency
and at a 1 ms control period, with the rig's sensors (docs/stability.md "Long runs").

    python scripts/long_runs.py [--cases six_dof_60,lane_120,lane_120_1ms] [--controllers arc,cascade]

For each run: the worst-leg RMS of the first and the last 10 s window after the metrics start (a
drift raises the last), the largest leg's saturated share, the command RMS, and each adapted
estimate's range over the legs at the first control step and at the end (ARC: m_hat is the
design mass m + delta_m, b_hat, fc_hat, d_hat, q_hat). Deterministic; about 1 s of wall time per
10 s simulated on the compiled loop.
"""

from __future__ import annotations

import argparse

import numpy as np

from stewart.assets import scenarios_dir
from stewart.scenario.overrides import with_values
from stewart.scenario.plan import prepare
from stewart.scenario.runner import run_prepared
from stewart.scenario.schema import load_scenario

CASES = {
    "six_dof_60": ("six_dof_sine", {"duration_s": 60.0, "control_latency_s": 1e-3}),
    "lane_120": ("cueing_lane_change", {"duration_s": 120.0}),
    "lane_120_1ms": ("cueing_lane_change", {"duration_s": 120.0, "control_dt_s": 1e-3}),
    "braking_1ms": ("cueing_braking", {"control_dt_s": 1e-3}),
    "takeoff_1ms": ("cueing_takeoff", {"control_dt_s": 1e-3}),
    "mpc_random_1": ("cueing_lane_change_mpc", {"cueing.input": {"manoeuvre": "random", "seed": 1}, "duration_s": 35.0}),
}


def _span(a) -> str:
    a = np.asarray(a, dtype=float)
    return f"{a.min():.4g}" if np.ptp(a) <= 1e-9 * max(1.0, abs(a).max()) else f"{a.min():.4g}..{a.max():.4g}"


def row(case: str, controller: str) -> str:
    name, values = CASES[case]
    sc = with_values(load_scenario(scenarios_dir() / f"{name}.toml"), values)
    plan = prepare(sc, [controller])
    rec = run_prepared(plan, [controller]).runs[0]
    r = rec.result
    t, e = np.asarray(r.t), np.asarray(r.pos) - np.asarray(r.ref)
    t0 = sc.expectations.metrics_start_s

    def rms(lo: float, hi: float) -> float:
        w = (t >= lo) & (t < hi)
        return float(np.sqrt(np.mean(e[w] ** 2, axis=0)).max()) * 1e3

    u = np.asarray(r.u)
    after = t >= t0
    sat = float((np.abs(u[after]) >= 0.999 * (rec.u_max or 1.0)).mean(axis=0).max()) * 100
    est = "; ".join(f"{k} {_span(np.asarray(v)[0])} -> {_span(np.asarray(v)[-1])}" for k, v in r.estimates.items())
    status = "" if r.status == "ok" else f" ({r.status})"
    return (f"| {case} | {controller} | {rms(t0, t0 + 10):.3f} | {rms(t[-1] - 10, t[-1] + 1):.3f} | {sat:.2f} | "
            f"{float(np.sqrt(np.mean(u[after] ** 2))):.3f} | {est or '-'}{status} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES), help=f"comma list of {', '.join(CASES)}")
    ap.add_argument("--controllers", default="arc,cascade")
    args = ap.parse_args()
    print("| case | controller | first 10 s RMS [mm] | last 10 s RMS [mm] | worst leg saturated [%] | command RMS | "
          "estimates first -> last |")
    print("|---|---|---|---|---|---|---|")
    for case in args.cases.split(","):
        for c in args.controllers.split(","):
            print(row(case, c), flush=True)


if __name__ == "__main__":
    main()
