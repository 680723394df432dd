"""What a user waits for: whole `stewart run` / `stewart compare` processes against a bare mj_step loop.

    python benchmarks/bench_end_to_end.py                 # the two must-show figures, then the phase tables
    python benchmarks/bench_end_to_end.py --repeat 5 --no-phases
    python benchmarks/bench_end_to_end.py --cold          # also the first run on an empty numba cache
    python benchmarks/bench_end_to_end.py --cold-only --repeat 3   # only that (from an installed wheel:
                                                          # run it with that venv's python)
    PYTHONPATH=/path/to/other/checkout python benchmarks/bench_end_to_end.py   # another version

Must-show figures (issue 14), each a median over --repeat, processes and bare loop interleaved:
1. Marginal cost of a long run: wall time of `stewart run six_dof_sine --no-figures --duration 40`
   minus the same with `--duration 2`, whole processes (imports, prepare, loop, metrics, writing), as
   a ratio to a bare Python `mujoco.mj_step` loop of the same model for the same 38 s of steps, timed
   in this process between the two (goal <= 1.3x); also (fastest long - fastest short) / fastest
   bare loop: a shared VM's speed changes by up to 1.6x from one process to the next, and the
   fastest of each kind is the least disturbed (use --repeat 9 or more).
2. Figures of a 10 s run: `stewart run heave_sine` minus `stewart run heave_sine --no-figures`
   (goal <= 1.5 s); and the same for `stewart compare heave_sine` (its [compare] controllers).

Phase tables: a fresh child process per command times each phase the CLI goes through (imports,
prepare, the loop, metrics, writing report.json/report.md/timeseries.npz (for `run` the series streamed
while the loop runs, as the CLI does), figures, video with
--video) and prints it per second of simulated time and as a ratio to the bare loop of the same
steps (times the number of runs for compare). Not a test: a shared machine moves the absolute
numbers; the ratios (bare loop timed alongside) move less. The load average is printed with each.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_STEWART = [sys.executable, "-m", "stewart"]
os.environ.setdefault("STEWART_NO_WARMUP", "1")  # no background compilation beside the timed processes


def _load() -> str:
    a = os.getloadavg()
    return f"{a[0]:.2f} {a[1]:.2f} {a[2]:.2f}"


def _bare_loop_s(seconds: float, scenario: str = "six_dof_sine") -> tuple[float, int]:
    """Wall time [s] of a Python mj_step loop (one ctrl write per step, as bench_loop.py) over
    `seconds` of the scenario's model at its timestep, and the step count."""
    import mujoco

    from stewart.assets import scenarios_dir
    from stewart.physics.platform_model import load_platform
    from stewart.scenario.schema import load_scenario

    sc = load_scenario(scenarios_dir() / f"{scenario}.toml")
    kwargs = dict(sc.platform)
    if sc.physics_dt_s is not None:
        kwargs["timestep_s"] = sc.physics_dt_s
    platform = load_platform(**kwargs)
    model = platform.model
    n = int(round(seconds / model.opt.timestep))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    from stewart.sim.loop import equilibrium_leg_forces

    hold = equilibrium_leg_forces(platform, data)
    ctrl = data.ctrl
    start, cpu = time.perf_counter(), time.process_time()
    for _ in range(n):
        ctrl[:] = hold
        mujoco.mj_step(model, data)
    _LAST_CPU[0] = time.process_time() - cpu
    return time.perf_counter() - start, n


_LAST_CPU = [0.0]  # CPU seconds of the last bare loop / process (see _children_cpu)


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)  # waited-for descendants: figure workers too
    return r.ru_utime + r.ru_stime


def _process_s(args: list[str], env=None) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        start, cpu = time.perf_counter(), _children_cpu()
        # cwd: a folder without a checkout, so that `-m stewart` imports the stewart of PYTHONPATH or the
        # environment (the way to time another version: PYTHONPATH=/path/to/its/source)
        proc = subprocess.run([*_STEWART, *args, "--quiet", "--out", str(Path(tmp) / "out")],
                              capture_output=True, text=True, env=env, cwd=tmp)
        wall = time.perf_counter() - start
        _LAST_CPU[0] = _children_cpu() - cpu
    if proc.returncode not in (0, 1):  # 1: an expectation failed (a short run may miss one)
        raise SystemExit(f"{' '.join(args)} exited {proc.returncode}:\n{proc.stderr[-2000:]}")
    return wall


def must_show(repeat: int, long_s: float, short_s: float, commands=("run", "compare")) -> None:
    """Wall-time figures (what the issue asks, on an idle machine) and CPU-time figures (user +
    system of the processes and of the bare loop: what a loaded machine distorts least)."""
    print(f"## Must-show figures (median of {repeat}; load average before: {_load()})")
    _warm_loops(["afsmc"])  # the compiled loop in numba's cache (a cold one runs the reference loop)
    _process_s(["run", "heave_sine", "--no-figures", "--duration", "0.1"])  # page cache
    wall, cpu, shorts, longs, bares = [], [], [], [], []
    for _ in range(repeat):
        t_short = _process_s(["run", "six_dof_sine", "--no-figures", "--duration", f"{short_s:g}"])
        c_short = _LAST_CPU[0]
        bare, n = _bare_loop_s(long_s - short_s)
        c_bare = _LAST_CPU[0]
        t_long = _process_s(["run", "six_dof_sine", "--no-figures", "--duration", f"{long_s:g}"])
        wall.append((t_long - t_short) / bare)
        cpu.append((_LAST_CPU[0] - c_short) / c_bare)
        shorts.append(t_short), longs.append(t_long), bares.append(bare)
    print(f"stewart run six_dof_sine --no-figures, ({long_s:g} s run - {short_s:g} s run) / bare mj_step loop of "
          f"the {long_s - short_s:g} s ({n} steps, last {1e6 * bare / n:.1f} us/step wall):")
    print(f"  marginal cost, wall time {statistics.median(wall):.2f}x (each: {', '.join(f'{r:.2f}' for r in wall)}); "
          f"CPU time {statistics.median(cpu):.2f}x (each: {', '.join(f'{r:.2f}' for r in cpu)}); goal <= 1.3x")
    # A shared VM's speed changes from second to second (the same process's steps vary little, one
    # process to the next up to 1.6x, docs: BENCHMARKS.md); the fastest of each kind is what the
    # code costs with the least interference: (fastest long - fastest short) / fastest bare loop.
    print(f"  fastest of each: {long_s:g} s run {min(longs):.2f} s (slowest {max(longs):.2f}), {short_s:g} s run "
          f"{min(shorts):.2f} s ({max(shorts):.2f}), bare loop {min(bares):.2f} s ({max(bares):.2f}): marginal cost "
          f"{(min(longs) - min(shorts)) / min(bares):.2f}x")
    for cmd in commands:
        dw, dc = [], []
        for _ in range(repeat):
            plain = _process_s([cmd, "heave_sine", "--no-figures"])
            c_plain = _LAST_CPU[0]
            figs = _process_s([cmd, "heave_sine"])
            dw.append(figs - plain)
            dc.append(_LAST_CPU[0] - c_plain)
        print(f"stewart {cmd} heave_sine (10 s) minus the same with --no-figures: figures cost "
              f"{statistics.median(dw):.2f} s wall (each: {', '.join(f'{x:.2f}' for x in dw)}), "
              f"{statistics.median(dc):.2f} s CPU of all processes (each: {', '.join(f'{x:.2f}' for x in dc)})"
              + ("; goal <= 1.5 s" if cmd == "run" else ""))
    print(f"load average after: {_load()}\n")


def _warm_loops(controllers, env=None) -> None:
    """Compile these controllers' loops into numba's cache (stewart.scenario.warmup.warm)."""
    code = f"from stewart.scenario.warmup import warm; warm({list(controllers)!r})"
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, "-c", code], check=True, env=env, cwd=tmp, capture_output=True)


# What a first run does on an empty cache: the default, and the two older behaviours.
COLD_MODES = (
    ("default: reference loop, pieces compiled by the helper", {}),
    ("reference loop, no helper (STEWART_NO_WARMUP=1)", {"STEWART_NO_WARMUP": "1"}),
    ("compile the loop at once, no helper (as before: + STEWART_COLD_BUDGET_STEPS=0)",
     {"STEWART_NO_WARMUP": "1", "STEWART_COLD_BUDGET_STEPS": "0"}),
)


def cold_start(repeat: int = 1, scenario: str = "heave_sine", duration: float = 1.0) -> None:
    """The first run after installing: `stewart run SCENARIO --no-figures --duration D` on an empty
    numba cache (NUMBA_CACHE_DIR and STEWART_CACHE_DIR fresh folders: the installed package's own
    cache stays as it is), whole process with its helper, against the same run once numba's cache
    holds its compiled loop (`warm(["afsmc"])`): the difference is what compiling costs the user.
    The process is the console script's (`console_main`) with a timer around the wait for the
    helper and one at its start, so the table also gives the critical path on two free cores:
    max(the main process's CPU before it waits, its CPU when it started the helper + the helper's
    CPU) + the main process's CPU after (the helper's start was left out before 2026-12-17, which
    understated the path by the time the run took to start it); on a loaded machine the wall time
    shows the load, not the parallel compilation."""
    base = {k: v for k, v in os.environ.items() if k != "STEWART_NO_WARMUP"}
    args = ["run", scenario, "--no-figures", "--duration", f"{duration:g}"]
    print(f"## First run after install: `stewart {' '.join(args)}` on an empty numba cache "
          f"(median of {repeat}; load average before {_load()}; {os.cpu_count()} CPUs)")
    rows = {label: [] for label, _ in COLD_MODES}
    warm_runs = []
    for _ in range(repeat):
        for label, extra in COLD_MODES:
            with tempfile.TemporaryDirectory() as cache:
                env = {**base, **extra, "NUMBA_CACHE_DIR": cache, "STEWART_CACHE_DIR": cache,
                       "STEWART_NO_WARMUP": extra.get("STEWART_NO_WARMUP", "0")}
                rows[label].append(_first_run(args, env))
        with tempfile.TemporaryDirectory() as cache:
            env = {**base, "NUMBA_CACHE_DIR": cache, "STEWART_CACHE_DIR": cache, "STEWART_NO_WARMUP": "1"}
            _warm_loops(["afsmc"], env=env)
            warm_runs.append(_first_run(args, env))

    def med(runs, key):
        return statistics.median(r[key] for r in runs)

    w_wall, w_path = med(warm_runs, "wall"), med(warm_runs, "path")
    print("| first run on an empty cache | wall [s] | CPU, all processes [s] | main CPU before the wait / "
          "helper started at / helper CPU / main CPU after [s] | critical path on 2 free cores [s] | "
          "its extra over the warm run [s] |")
    print("|---|---|---|---|---|---|")
    for label, _ in COLD_MODES:
        runs = rows[label]
        print(f"| {label} | {med(runs, 'wall'):.2f} | {med(runs, 'cpu'):.2f} | {med(runs, 'before'):.2f} / "
              f"{med(runs, 'helper_start'):.2f} / {med(runs, 'helper'):.2f} / {med(runs, 'after'):.2f} | "
              f"{med(runs, 'path'):.2f} | "
              f"{med(runs, 'path') - w_path:+.2f} |")
    print(f"| the same run, its loop in the cache (warm) | {w_wall:.2f} | {med(warm_runs, 'cpu'):.2f} | "
          f"{med(warm_runs, 'before'):.2f} / - / - / {med(warm_runs, 'after'):.2f} | {w_path:.2f} | |")
    print(f"load average after: {_load()}\n")


def _first_run(args: list[str], env: dict) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        child = [sys.executable, __file__, "--first-run-child", json.dumps([*args, "--quiet", "--out", f"{tmp}/out"])]
        start, cpu = time.perf_counter(), _children_cpu()
        proc = subprocess.run(child, capture_output=True, text=True, env=env, cwd=tmp)
        wall, cpu = time.perf_counter() - start, _children_cpu() - cpu
    if proc.returncode not in (0, 1):
        raise SystemExit(f"first run exited {proc.returncode}:\n{proc.stderr[-2000:]}")
    r = json.loads(proc.stdout.strip().splitlines()[-1])
    r.update(wall=wall, cpu=cpu, path=max(r["before"], r["helper_start"] + r["helper"]) + r["after"])
    return r


def _first_run_child(args: list[str]) -> dict:
    """console_main(args) with a timer around the wait for the helper (CPU of this process)."""
    c0 = time.process_time()
    from stewart.sim import cold_start

    marks, started = [], []
    wait, start = cold_start.await_helper, cold_start.start_helper

    def timed_wait(*a, **k):
        before = time.process_time()
        wait(*a, **k)
        marks.append((before, time.process_time()))

    def timed_start(*a, **k):
        out = start(*a, **k)
        if out:
            started.append(time.process_time())
        return out

    cold_start.await_helper, cold_start.start_helper = timed_wait, timed_start
    from stewart.cli import console_main

    console_main(args)
    end = time.process_time()
    first = marks[0] if marks else (end, end)
    helper = resource.getrusage(resource.RUSAGE_CHILDREN)
    return {"before": first[0] - c0, "after": end - first[1], "helper": helper.ru_utime + helper.ru_stime,
            "helper_start": (started[0] - c0) if started else 0.0}


# ------------------------------------------------------------------------------ phases (child)
def _phases(command: str, scenario_name: str, duration: float | None, video: bool) -> dict:
    t0 = time.perf_counter()
    import stewart.cli  # noqa: F401  (what the console script imports)
    from stewart.assets import scenarios_dir
    from stewart.scenario import runner
    from stewart.scenario.schema import load_scenario

    t_import = time.perf_counter() - t0
    heavy = sorted(m for m in ("dask", "distributed", "optuna", "pyarrow") if m in sys.modules)
    scenario = load_scenario(scenarios_dir() / f"{scenario_name}.toml")
    scenario = scenario.with_overrides(duration_s=duration, seed=None)
    names = [scenario.controller.name] if command == "run" else list(scenario.compare_controllers)
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        plan = runner.prepare(scenario, names)
        t_prepare = time.perf_counter() - t
        sink = None
        if command == "run" and scenario.kind == "platform":  # the series streamed, as `stewart run` does
            from stewart.output.npz_stream import SeriesStream

            sink = SeriesStream.for_report(Path(tmp) / "plain")
        t = time.perf_counter()
        outcome = runner.run_prepared(plan, names, series_sink=sink)
        t_run = time.perf_counter() - t
        t = time.perf_counter()
        runner.judge(outcome)
        t_metrics = time.perf_counter() - t
        t = time.perf_counter()
        runner.write_outcome(outcome, Path(tmp) / "plain", figures=False, series_stream=sink)
        t_write = time.perf_counter() - t
        t = time.perf_counter()  # the same written from memory: what the figures' write adds to
        runner.write_outcome(outcome, Path(tmp) / "memory", figures=False)
        t_memory = time.perf_counter() - t
        t = time.perf_counter()
        runner.write_outcome(outcome, Path(tmp) / "figs", figures=True)
        t_figs = time.perf_counter() - t - t_memory
        t_video = None
        if video:
            from stewart.output.video import render_run

            t = time.perf_counter()
            render_run(Path(tmp) / "figs")
            t_video = time.perf_counter() - t
    bare, _ = _bare_loop_s(scenario.duration_s, scenario_name)
    out = {"imports": t_import, "prepare": t_prepare, "loop": t_run - t_metrics, "metrics": t_metrics,
           "writing": t_write, "figures": t_figs, "video": t_video, "bare": bare * len(names),
           "sim_s": scenario.duration_s * len(names), "runs": len(names), "heavy_imports": heavy,
           "load": _load()}
    return out


def phase_table(command: str, scenario: str, duration: float, video: bool) -> None:
    child = [sys.executable, __file__, "--child", command, scenario, f"{duration:g}"] + (["--video"] if video else [])
    proc = subprocess.run(child, capture_output=True, text=True)
    if proc.returncode:
        raise SystemExit(proc.stderr[-2000:])
    r = json.loads(proc.stdout.strip().splitlines()[-1])
    print(f"## stewart {command} {scenario} --duration {duration:g} ({r['runs']} run(s), {r['sim_s']:g} s "
          f"simulated; load average {r['load']}; modules dask/optuna/pyarrow imported: "
          f"{', '.join(r['heavy_imports']) or 'none'})")
    print("| phase | wall [s] | per simulated second [s/s] | ratio to bare mj_step |")
    print("|---|---|---|---|")
    total = 0.0
    for key in ("imports", "prepare", "loop", "metrics", "writing", "figures", "video"):
        v = r[key]
        if v is None:
            print(f"| {key} | not measured (--video) | | |")
            continue
        total += v
        print(f"| {key} | {v:.3f} | {v / r['sim_s']:.4f} | {v / r['bare']:.2f}x |")
    print(f"| bare mj_step loop, same steps | {r['bare']:.3f} | {r['bare'] / r['sim_s']:.4f} | 1.00x |")
    print(f"| total | {total:.3f} | {total / r['sim_s']:.4f} | {total / r['bare']:.2f}x |\n")


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--long", type=float, default=40.0, help="long run [s] (default 40)")
    p.add_argument("--short", type=float, default=2.0, help="short run [s] (default 2)")
    p.add_argument("--no-must-show", action="store_true")
    p.add_argument("--figures-of", default="run,compare",
                   help="commands whose figure cost is measured (default run,compare; '' for none)")
    p.add_argument("--no-phases", action="store_true")
    p.add_argument("--phase-duration", type=float, default=10.0, help="simulated seconds of the phase tables")
    p.add_argument("--video", action="store_true", help="time the video in the phase tables (needs the extra)")
    p.add_argument("--cold", action="store_true", help="also time a first run on an empty numba cache")
    p.add_argument("--cold-only", action="store_true", help="only the first-run table (implies --cold)")
    p.add_argument("--first-run-child", metavar="ARGS_JSON", help=argparse.SUPPRESS)
    p.add_argument("--child", nargs=3, metavar=("COMMAND", "SCENARIO", "DURATION"), help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        command, scenario, duration = args.child
        print(json.dumps(_phases(command, scenario, float(duration), args.video)))
        return
    if args.first_run_child:
        print(json.dumps(_first_run_child(json.loads(args.first_run_child))))
        return
    if args.cold_only:
        cold_start(args.repeat)
        return
    if not args.no_must_show:
        must_show(args.repeat, args.long, args.short, [c for c in args.figures_of.split(",") if c])
    if args.cold:
        cold_start(args.repeat)
    if not args.no_phases:
        _warm_loops(["afsmc", "pid", "smc", "pff"])  # run six_dof_sine's and compare heave_sine's loops
        for command, scenario in (("run", "six_dof_sine"), ("compare", "heave_sine")):
            phase_table(command, scenario, args.phase_duration, args.video)


if __name__ == "__main__":
    main()
