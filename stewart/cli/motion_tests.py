"""`stewart qualify` (the motion-base battery) and `stewart omct` (ICAO 9625's objective motion
cueing test): the tests a motion simulator is qualified by.

Each follows the rule of every command (docs/safety.md): every input checked and the memory and
time estimated before any run, the output folder checked (stewart.output.folders: only a folder
of the same kind written by stewart is replaced), results written atomically with a fallback
folder (exit 6); a signal during the runs ends the battery after the runs finished so far, whose
figures are written with status "interrupted" (and the message says so).
"""

from __future__ import annotations

import sys

from stewart.cli import common
from stewart.cli.common import (
    EXIT_FAILED,
    EXIT_OK,
    BadInput,
    _check_controller_name,
    _load,
    _names_option,
    _out_dir,
    _params_option,
    printable,
    write_study,
)


def _estimate_line(what: str, n_runs: int, simulated_s: float, memory_bytes: float, estimate_s: float) -> str:
    return (f"{what}: {n_runs} runs, {simulated_s:.0f} s simulated, about {memory_bytes / 2**20:.0f} MiB at most, "
            f"about {max(1.0, estimate_s):.0f} s on one quiet core (longer on a loaded machine)")


# -------------------------------------------------------------------------------------- qualify
def add_qualify_parser(sub) -> None:
    q = sub.add_parser("qualify", help="the motion-base qualification battery per degree of freedom (datasheet)")
    q.add_argument("scenario", help="platform scenario (its model, hydraulics, plant options, control period)")
    q.add_argument("--controller", metavar="NAME", help="the controller (default: the scenario's)")
    q.add_argument("--dofs", default="x,y,z,roll,pitch,yaw", help="degrees of freedom (default all six)")
    q.add_argument("--quick", action="store_true",
                   help="fewer describing-function lines and noise frequencies, a faster hysteresis sine")
    q.add_argument("--params", metavar="FILE", help="parameter file over the controller's defaults")
    q.add_argument("--set", action="append", metavar="KEY=VALUE", help="set a scenario key (repeatable)")
    q.add_argument("--out", help="folder (default: runs/qualify-<scenario>-<stamp>)")
    q.add_argument("--overwrite", action="store_true",
                   help="replace an existing folder (only a qualification folder written by stewart)")
    q.add_argument("--no-figures", action="store_true", help="skip the figures")
    q.add_argument("--quiet", action="store_true", help="no estimate, progress or table")
    q.set_defaults(func=cmd_qualify, duration=None, seed=None)


def _summary(result: dict) -> list[str]:
    lines = [f"{'DOF':<6} {'excursion':>21} {'v max':>8} {'a peak':>8} {'bw small':>9} {'noise':>6} "
             f"{'thresh ms':>9} {'delay ms':>8}"]
    for dof, d in result["dofs"].items():
        k = 1.0 if dof in ("x", "y", "z") else 57.29577951308232
        ex = d.get("excursion")
        ex_s = f"{ex[0] * k:+.3f} / {ex[1] * k:+.3f}" if ex else "n/a"
        df = (d.get("describing_function") or {}).get("small") or {}
        bw = df.get("bandwidth_hz")
        noise = (d.get("acceleration_noise_ratio") or {}).get("ratio") or [None]

        def f(v, scale=1.0, w=8, p=3):
            return f"{v * scale:>{w}.{p}g}" if isinstance(v, (int, float)) else f"{'n/a':>{w}}"

        lines.append(f"{dof:<6} {ex_s:>21} {f(d.get('velocity_max'), k)} {f(d.get('acceleration_max'), k)} "
                     f"{('> f_max' if df and bw is None else f(bw, 1.0, 9, 3)):>9} {f(noise[0], 1.0, 6, 2)} "
                     f"{f(d.get('dynamic_threshold_s'), 1e3, 9)} {f(d.get('transport_delay_s'), 1e3, 8)}")
    lines.append(f"repeatability {result.get('repeatability_g')!s:.6} g; transport delay "
                 f"{(result.get('transport_delay_s') or float('nan')) * 1e3:.3g} ms (worst DOF)")
    return lines


def cmd_qualify(args) -> int:
    from stewart.output.folders import QUALIFY
    from stewart.scenario import guard
    from stewart.scenario.freqresp import DOFS
    from stewart.scenario.qualify import plan_battery, run_battery, write_qualify

    scenario = _load(args)
    name = args.controller or scenario.controller.name
    _check_controller_name(name, "--controller")
    dofs = _names_option(args.dofs, "--dofs")
    bad = [d for d in dofs if d not in DOFS]
    if bad:
        raise BadInput(f"--dofs {', '.join(bad)}: valid are {', '.join(DOFS)}")
    params = (_params_option(args, [name]).get("params") or {}).get(name)
    out = _out_dir(args, f"qualify-{scenario.name}", kind=QUALIFY)
    common.keeping(lambda: None)  # before the runs nothing is written
    battery = plan_battery(scenario, name, params=params, dofs=dofs, quick=args.quick)  # every check
    if not args.quiet:
        print(_estimate_line("qualify", len(battery.runs), battery.simulated_s, battery.memory_bytes,
                             battery.estimate_s), file=sys.stderr)
    bar = common._Progress(not args.quiet)
    bar.begin("qualify")
    common._SIGNALS.phase = "run"  # a signal ends the battery after the run in progress
    try:
        with guard.MujocoLog() as mjlog:
            result = run_battery(battery, progress=lambda k, n, run: bar(k, n),
                                 should_stop=common._SIGNALS.should_stop)
    finally:
        bar.close()
        common._SIGNALS.phase = "write"  # a signal waits until the results are written

    written, code = write_study(args, out, mjlog, result, write_qualify, _summary)
    if code is not None:
        return code
    if result["status"] == "interrupted" or common._SIGNALS.received is not None:
        runs = result["runs"]
        print(f"stewart: interrupted; the figures of the {runs['done']} of {runs['planned']} runs finished are in "
              f"{written / 'qualify.json'} (status {result['status']})", file=sys.stderr)
        return common._SIGNALS.exit_code()
    if result["errors"]:
        for e in result["errors"]:
            print(f"stewart: error: {e['test']} {e['dof'] or ''}: {printable(e['error'][:300])}", file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK


# ----------------------------------------------------------------------------------------- omct
def add_omct_parser(sub) -> None:
    o = sub.add_parser("omct", help="ICAO 9625's objective motion cueing test on the whole chain (cueing + platform)")
    o.add_argument("scenario", help="platform scenario with a [cueing] section (its algorithm, parameters, reference "
                                    "point)")
    o.add_argument("--controller", metavar="NAME", help="the controller (default: the scenario's)")
    o.add_argument("--tests", metavar="A,B,..", help="tests (default all eight: roll, pitch, yaw, surge, sway, heave, "
                                                     "surge_to_pitch, sway_to_roll)")
    o.add_argument("--quick", action="store_true", help="4 of the 12 frequencies (0.398, 1.585, 6.31, 15.85 rad/s)")
    o.add_argument("--params", metavar="FILE", help="parameter file over the controller's defaults")
    o.add_argument("--set", action="append", metavar="KEY=VALUE", help="set a scenario key (repeatable)")
    o.add_argument("--out", help="folder (default: runs/omct-<scenario>-<stamp>)")
    o.add_argument("--overwrite", action="store_true", help="replace an existing folder (only an OMCT folder written "
                                                            "by stewart)")
    o.add_argument("--no-figures", action="store_true", help="skip the plots")
    o.add_argument("--quiet", action="store_true", help="no estimate, progress or table")
    o.set_defaults(func=cmd_omct, duration=None, seed=None)


def _omct_summary(result: dict) -> list[str]:
    lines = [f"{'test':<15} {'gain at w [rad/s]':<60}"]
    for name, e in result["tests"].items():
        cells = " ".join(f"{g:.3g}@{w:.3g}" for w, g in zip(e["frequency_rad_s"], e["gain"]) if g is not None)
        lines.append(f"{name:<15} {cells}")
    return lines


def cmd_omct(args) -> int:
    from stewart.output.folders import OMCT
    from stewart.scenario import guard
    from stewart.scenario.omct import TESTS, plan_omct, run_omct, write_omct

    scenario = _load(args)
    name = args.controller or scenario.controller.name
    _check_controller_name(name, "--controller")
    tests = _names_option(args.tests, "--tests") if args.tests else list(TESTS)
    bad = [t for t in tests if t not in TESTS]
    if bad:
        raise BadInput(f"--tests {', '.join(bad)}: valid are {', '.join(TESTS)}")
    params = (_params_option(args, [name]).get("params") or {}).get(name)
    out = _out_dir(args, f"omct-{scenario.name}", kind=OMCT)
    common.keeping(lambda: None)  # before the runs nothing is written
    plan = plan_omct(scenario, name, params=params, tests=tests, quick=args.quick)  # every check
    if not args.quiet:
        print(_estimate_line("omct", len(plan.runs), plan.simulated_s, plan.memory_bytes, plan.estimate_s),
              file=sys.stderr)
    bar = common._Progress(not args.quiet)
    bar.begin("omct")
    common._SIGNALS.phase = "run"  # a signal ends the test after the run in progress
    try:
        with guard.MujocoLog() as mjlog:
            result = run_omct(plan, progress=lambda k, n, run: bar(k, n), should_stop=common._SIGNALS.should_stop)
    finally:
        bar.close()
        common._SIGNALS.phase = "write"

    written, code = write_study(args, out, mjlog, result, write_omct, _omct_summary)
    if code is not None:
        return code
    if result["status"] == "interrupted" or common._SIGNALS.received is not None:
        runs = result["runs"]
        print(f"stewart: interrupted; the responses of the {runs['done']} of {runs['planned']} runs finished are in "
              f"{written / 'omct.json'} (status {result['status']})", file=sys.stderr)
        return common._SIGNALS.exit_code()
    if result["errors"]:
        for e in result["errors"]:
            print(f"stewart: error: {e['input']} at {e['omega_rad_s']:.3g} rad/s: {printable(e['error'][:300])}",
                  file=sys.stderr)
        return EXIT_FAILED
    return EXIT_OK
