"""Timestep convergence study of the co-simulation (the table in docs/model.md).

    python benchmarks/timestep_study.py [--scenario six_dof_sine] [--timesteps 1e-3,5e-4,2.5e-4,2e-4,1e-4]
        [--before-issue-16]

Runs one bundled scenario under its controller at each physics timestep (control at every step,
loop-closure time constant 2 x timestep, as load_platform keeps it) and prints worst leg RMS, leg
max, pose RMS and the maximum loop-closure error over the scenario's metrics window.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

from stewart.output.metrics import result_metrics
from stewart.physics.hydraulic_params import CHOICES
from stewart.scenario.runner import prepare, run_prepared
from stewart.scenario.schema import load_scenario

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="six_dof_sine")
    parser.add_argument("--timesteps", default="1e-3,5e-4,2.5e-4,2e-4,1e-4")
    parser.add_argument("--before-issue-16", action="store_true",
                        help="the integration choices before issue 16 (HydraulicParams.before_issue_16)")
    args = parser.parse_args(argv)
    base = load_scenario(SCENARIOS / f"{args.scenario}.toml")
    if args.before_issue_16:
        old = {k: v[1] for k, v in CHOICES.items()}
        base = dataclasses.replace(base, hydraulics=base.hydraulics.replace(**old))
    print("| timestep | worst leg RMS [mm] | leg max [mm] | pose RMS [mm / deg] | max closure error [mm] |")
    print("|---|---|---|---|---|")
    for dt in (float(x) for x in args.timesteps.split(",")):
        scenario = dataclasses.replace(base, physics_dt_s=dt, control_dt_s=dt)
        outcome = run_prepared(prepare(scenario), [scenario.controller.name])
        result = outcome.runs[0].result
        m = result_metrics(result, t_start=scenario.expectations.metrics_window_start_s)
        rms = max(c["rms_error_m"] for c in m["channels"])
        mx = max(c["max_error_m"] for c in m["channels"])
        pose = m["pose"]
        print(f"| {dt * 1e3:g} ms | {rms * 1e3:.3f} | {mx * 1e3:.3f} | {pose['position_rms_m'] * 1e3:.3f} / "
              f"{math.degrees(pose['orientation_rms_rad']):.4f} | {m['closure_error_max_m'] * 1e3:.3g} |")


if __name__ == "__main__":
    main()
