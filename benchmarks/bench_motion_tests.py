"""Cost of `stewart qualify` and `stewart omct` against a bare mj_step loop on the same model.

    python benchmarks/bench_motion_tests.py [--controller cascade] [--full]

Times, in one process: a Python loop of `mujoco.mj_step` on the bundled platform (the baseline);
the qualification battery (`--quick --dofs z` by default: 13 runs; `--full`: all six DOFs, 70 runs)
on six_dof_sine; the OMCT (`--quick --tests pitch` by default: 4 runs; `--full`: 8 tests x 12
frequencies) on cueing_lane_change. Prints wall and CPU time of each, its simulated time, and the
ratio of its wall time to the bare loop's time for the same number of physics steps (the battery's
prepare, references, controllers, hydraulics and analysis all included), with the load average.
Not a test: a shared machine moves the absolute numbers; the ratio moves less.
"""

from __future__ import annotations

import argparse
import os
import time

import mujoco

from stewart.assets import scenarios_dir
from stewart.physics.platform_model import load_platform
from stewart.scenario.omct import plan_omct, run_omct
from stewart.scenario.qualify import plan_battery, run_battery
from stewart.scenario.schema import load_scenario


def bare_step_s(n: int = 20_000) -> float:
    """Seconds per bare mj_step of the bundled platform (a Python loop, the home keyframe)."""
    platform = load_platform()
    data = mujoco.MjData(platform.model)
    platform.reset_home(data)
    step, model = mujoco.mj_step, platform.model
    t0 = time.perf_counter()
    for _ in range(n):
        step(model, data)
    return (time.perf_counter() - t0) / n


def _timed(fn):
    w0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w0, time.process_time() - c0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="cascade")
    ap.add_argument("--full", action="store_true", help="the whole battery and the whole OMCT (minutes)")
    args = ap.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    bare = bare_step_s()
    rows = []
    sc = load_scenario(scenarios_dir() / "six_dof_sine.toml")
    dofs = ("x", "y", "z", "roll", "pitch", "yaw") if args.full else ("z",)
    battery, wall_p, cpu_p = _timed(lambda: plan_battery(sc, args.controller, dofs=dofs, quick=not args.full))
    _, wall, cpu = _timed(lambda: run_battery(battery))
    rows.append(("qualify" + (" (full)" if args.full else " --quick --dofs z"), len(battery.runs), battery.simulated_s,
                 wall_p + wall, cpu_p + cpu, battery.control_dt_s))
    sc = load_scenario(scenarios_dir() / "cueing_lane_change.toml")
    tests = tuple(__import__("stewart.scenario.omct", fromlist=["TESTS"]).TESTS) if args.full else ("pitch",)
    plan, wall_p, cpu_p = _timed(lambda: plan_omct(sc, args.controller, tests=tests, quick=not args.full))
    _, wall, cpu = _timed(lambda: run_omct(plan))
    rows.append(("omct" + (" (full)" if args.full else " --quick --tests pitch"), len(plan.runs), plan.simulated_s,
                 wall_p + wall, cpu_p + cpu, plan.control_dt_s))
    print(f"bare mj_step: {bare * 1e6:.1f} us per step (physics step 0.5 ms)")
    print(f"{'command':<34} {'runs':>5} {'simulated [s]':>14} {'wall [s]':>9} {'cpu [s]':>8} {'x bare':>8}")
    for name, n, sim, wall, cpu, _dt in rows:
        steps = sim / 5e-4  # physics steps (the bundled model's timestep)
        print(f"{name:<34} {n:>5} {sim:>14.0f} {wall:>9.1f} {cpu:>8.1f} {wall / (steps * bare):>8.2f}")
    print(f"load average after: {os.getloadavg()[0]:.2f} (machine shared)")


if __name__ == "__main__":
    main()
