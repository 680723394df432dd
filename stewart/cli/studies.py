"""`stewart sweep`, `stewart tune` and `stewart freqresp`: many runs of one question.

Each follows the rule of every command (docs/safety.md): every input checked before any work, the
output folder checked (stewart.output.folders: only a folder of the same kind written by stewart
is replaced or continued), results written atomically with a fallback folder (exit 6), and an
interruption says what it kept (stewart.cli.common.keeping).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from stewart.cli import common
from stewart.cli.common import (
    EXIT_OK,
    EXIT_OUTPUT,
    BadInput,
    _check_controller_name,
    _load,
    _names_option,
    _out_dir,
    _params_option,
    _sweep_dir,
    printable,
    write_study,
    written_elsewhere,
)
from stewart.cli.plant_tuning import add_plant_tuning_options


# ------------------------------------------------------------------------------------- parsers
def add_sweep_parser(sub) -> None:
    w = sub.add_parser("sweep", help="Monte Carlo sweep of scenarios x drawn plants x controllers on Dask")
    w.add_argument("sweep", help="sweep .toml file, or the name of a bundled sweep (`stewart docs sweeps`)")
    w.add_argument("--out", help="output folder (default: runs/sweep-<name>-<YYYYmmdd-HHMMSS>)")
    w.add_argument("--workers", type=int, metavar="N",
                   help="local worker processes (default and at most: one per core, no more than the tasks)")
    w.add_argument("--scheduler", metavar="ADDRESS", help="use an existing Dask cluster, e.g. tcp://10.0.0.5:8786")
    w.add_argument("--dashboard", metavar="HOST:PORT",
                   help="serve the local cluster's Dask dashboard there, e.g. 127.0.0.1:8787 (default: none)")
    w.add_argument("--resume", action="store_true", help="finish the sweep in --out: run only the missing rows")
    w.add_argument("--duration", type=float, metavar="S", help="override every scenario's duration_s [s]")
    w.add_argument("--draws", type=int, metavar="N",
                   help="run draws 0..N-1 instead of the file's count (the same plants; --resume extends)")
    w.add_argument("--chunk", type=int, metavar="K", help="draws per task (default: about 20 tasks per worker)")
    w.add_argument("--quiet", action="store_true", help="no progress bar")
    w.set_defaults(func=cmd_sweep)


def add_tune_parser(sub) -> None:
    t = sub.add_parser("tune", help="tune a controller's gains with Optuna on training scenarios")
    t.add_argument("scenarios", nargs="+", metavar="SCENARIO", help="training scenarios (files or bundled names)")
    t.add_argument("--controller", required=True, metavar="NAME", help="the controller to tune")
    t.add_argument("--trials", type=int, metavar="N",
                   help="finished trials the study should hold (a resumed study runs the missing ones); "
                        "required without --plants, per seed with it (default: --trials-per-gain x gains)")
    add_plant_tuning_options(t)
    t.add_argument("--study", metavar="FILE",
                   help="SQLite study file of stewart tune (default: OUT/study.sqlite3); shareable, continued "
                        "only for the tuning it was made for")
    t.add_argument("--out", help="folder for params.toml and tune.json (default: runs/tune-<NAME>-<stamp>)")
    t.add_argument("--overwrite", action="store_true",
                   help="use an existing tune folder written by stewart: its study continues, params.toml and "
                        "tune.json are replaced")
    t.add_argument("--duration", type=float, metavar="S", help="override each scenario's duration_s [s]")
    t.add_argument("--seed", type=int, metavar="N", help="sampler seed (default 0)")
    t.add_argument("--no-kick", action="store_true", help="leave out the hold-and-kick stability test")
    t.add_argument("--quiet", action="store_true", help="no per-trial lines")
    t.set_defaults(func=cmd_tune)


def add_freqresp_parser(sub) -> None:
    f = sub.add_parser("freqresp", help="frequency response per degree of freedom (describing function)")
    f.add_argument("scenario", help="platform scenario (its model, hydraulics, control period)")
    f.add_argument("--controllers", metavar="A,B,..", help="controllers (default: the scenario's)")
    f.add_argument("--dofs", default="x,y,z,roll,pitch,yaw", help="degrees of freedom (default all six)")
    f.add_argument("--f-min", type=float, default=0.1, help="lowest line [Hz] (default 0.1)")
    f.add_argument("--f-max", type=float, default=20.0, help="highest line [Hz] (default 20)")
    f.add_argument("--lines", type=int, default=24, help="multisine lines (default 24, at most 1000)")
    f.add_argument("--amplitude-mm", type=float, default=0.25, help="per line, x y z [mm] (default 0.25)")
    f.add_argument("--amplitude-mrad", type=float, default=0.5, help="per line, angles [mrad] (default 0.5)")
    f.add_argument("--params", metavar="FILE", help="parameter file over the controllers' defaults")
    f.add_argument("--out", help="report folder (default: runs/freqresp-<scenario>-<stamp>)")
    f.add_argument("--overwrite", action="store_true",
                   help="replace an existing folder (only a frequency-response folder written by stewart)")
    f.add_argument("--no-figures", action="store_true", help="skip the Bode plots")
    f.add_argument("--quiet", action="store_true", help="no table on stdout")
    f.set_defaults(func=cmd_freqresp, duration=None, seed=None)


# ---------------------------------------------------------------------------------------- sweep
def cmd_sweep(args) -> int:
    from stewart.sweep.execute import SweepState, SweepWriteError, run_sweep
    from stewart.sweep.spec import load_sweep

    if args.workers is not None and args.scheduler is not None:
        raise BadInput("--workers starts a local cluster and --scheduler uses an existing one; give one of them")
    if args.dashboard is not None and args.scheduler is not None:
        raise BadInput("--dashboard serves the local cluster's dashboard; an existing cluster (--scheduler) has "
                       "its own: leave one out")
    spec = load_sweep(args.sweep)
    common.start_compile_helper()
    if args.draws is not None:
        if args.draws < 1:
            raise BadInput(f"--draws must be >= 1, got {args.draws}")
        import dataclasses

        spec = dataclasses.replace(spec, draws=args.draws)  # draws 0..N-1 of the file's sweep
    out = Path(args.out) if args.out else _sweep_dir(spec.name)
    state = SweepState(out)
    again = f"stewart sweep {args.sweep} --out {out} --resume" + (
        f" --duration {args.duration:g}" if args.duration is not None else "")

    def kept() -> str | None:
        if not state.stored:
            return None if not state.resumed else f"the sweep in {out} is as it was; finish it with `{again}`"
        return (f"{state.stored} of {state.total} rows are in {out / 'results.parquet'}; run the rest with "
                f"`{again}`")

    common.keeping(kept)
    try:
        result = run_sweep(spec, out, workers=args.workers, scheduler=args.scheduler, resume=args.resume,
                           duration_s=args.duration, draws_per_chunk=args.chunk, progress=not args.quiet,
                           dashboard=args.dashboard, state=state, signals=common._SIGNALS)
    except SweepWriteError as exc:
        print(f"stewart: error: {printable(str(exc))}; then run `{again}`", file=sys.stderr)
        return EXIT_OUTPUT
    c = result.counts
    capped = f", {result.note}" if result.note else ""
    print(f"sweep {spec.name}: {result.ran} runs now ({result.chunks} tasks on {result.workers} workers{capped}, "
          f"{result.wall_s:.1f} s); table {c.get('ok', 0)} ok, {c.get('failed', 0)} failed, "
          f"{c.get('invalid', 0)} invalid")
    if result.summary_fallback is not None:
        folder, reason = result.summary_fallback
        return written_elsewhere("the summary", out, folder, reason)
    print(f"report: {out / 'report.md'}")
    if common._SIGNALS.received is not None:
        print(f"stewart: interrupted at the end; the sweep and its summary are complete in {out}", file=sys.stderr)
        return common._SIGNALS.exit_code()
    return EXIT_OK


# ----------------------------------------------------------------------------------------- tune
def _tune_summary(args, tuning, result, study: Path, status: str) -> dict:
    return {"schema": "stewart.tune/1", "status": status, "controller": args.controller,
            "scenarios": [s.name for s in tuning.scenarios], "trials": result.n_trials if result else 0,
            "best_params": result.best_params if result else {},
            "best_objective_mm": result.best_value_mm if result else None,
            "default_objective_mm": result.default_value_mm if result else None,
            "study": str(study), "made_for": tuning.record}


def _write_tune(out: Path, args, tuning, result, study: Path, status: str) -> tuple[Path, str | None]:
    from stewart.core.files import write_file_atomically
    from stewart.output.folders import with_fallback
    from stewart.scenario import tuning as tuning_mod

    summary = json.dumps(_tune_summary(args, tuning, result, study, status), indent=1, allow_nan=False) + "\n"
    names = ", ".join(s.name for s in tuning.scenarios)
    default = "n/a" if result.default_value_mm is None else f"{result.default_value_mm:.6g}"
    comment = (f"stewart tune {' '.join(args.scenarios)} --controller {args.controller} --trials {args.trials}\n"
               f"training scenarios: {names}; objective J = {result.best_value_mm or 0:.6g} mm "
               f"(default {default}); {result.n_trials} trials in {study}")

    def attempt(folder: Path, fallback: bool) -> Path:
        if fallback:
            folder.mkdir(parents=True)
        if result.best_params:
            tuning_mod.write_params_file(folder / "params.toml", {args.controller: result.best_params},
                                         comment=comment)
        write_file_atomically(folder / "tune.json", summary)
        return folder

    return with_fallback(out, attempt)


def cmd_tune(args) -> int:
    from stewart.core.files import write_file_atomically
    from stewart.output.folders import TUNE, WorkFolder
    from stewart.scenario import guard, tuning
    from stewart.scenario.tune_study import check_study_file

    _check_controller_name(args.controller, "--controller")
    if getattr(args, "plants", None) is not None:
        from stewart.cli.plant_tuning import cmd_tune_over_plants

        return cmd_tune_over_plants(args)
    if args.trials is None:
        raise BadInput("--trials is required (or tune over plants with --plants FILE --draws N)")
    if args.trials < 1:
        raise BadInput(f"--trials must be >= 1, got {args.trials}")
    if args.seed is not None and not 0 <= args.seed < 2**32:
        raise BadInput(f"--seed must be in [0, 2**32), got {args.seed}")
    scenarios = []
    for arg in args.scenarios:
        args.scenario = arg
        scenarios.append(_load(args))
    out = _out_dir(args, f"tune-{args.controller}", kind=TUNE)
    study = Path(args.study) if args.study else out / "study.sqlite3"
    plan = tuning.prepare_tuning(scenarios, args.controller, kick=not args.no_kick)  # every check
    if args.study or out.is_dir():
        check_study_file(study, plan.study_name, plan.record)  # its own file, made for this tuning
    with WorkFolder(out) as folder:
        try:
            write_file_atomically(out / "tune.json", json.dumps(_tune_summary(args, plan, None, study, "running"),
                                                                indent=1) + "\n")
        except OSError as exc:
            raise BadInput(f"--out {out}: cannot write into it ({exc.strerror}); free space or give another folder") \
                from None

        def progress(number, value):
            folder.keep()  # the study holds a trial from now on
            if not args.quiet:
                print(f"  trial {number:4d}: J = {value:.4f} mm", file=sys.stderr)

        common._SIGNALS.phase = "run"  # a signal ends the running trial (FAILED) and the study
        try:
            with guard.MujocoLog() as mjlog:
                result = tuning.run_tuning(plan, trials=args.trials, study_path=study, seed=args.seed or 0,
                                           progress=progress, should_stop=common._SIGNALS.should_stop)
        except OSError as exc:  # the study could not be created
            raise BadInput(f"--study {study}: {exc}; free space or give another --study") from None
        finally:
            common._SIGNALS.phase = "write"
        status = "interrupted" if result.interrupted else "done" if not result.study_error else "study not written"
        written, reason = _write_tune(out, args, plan, result, study, status)
        mjlog.save(written)
    if reason is not None or result.study_error:
        problem = result.study_error or f"the results could not be written to {out} ({reason})"
        kept = "params.toml (the best of them) and tune.json" if result.best_params else "tune.json"
        print(f"stewart: error: {problem} after {result.n_trials} trials; {kept} are in {written}; free space, "
              "then continue with the same command and --overwrite", file=sys.stderr)
        return EXIT_OUTPUT
    best = "no trial finished" if result.best_value_mm is None else f"J = {result.best_value_mm:.4f} mm"
    default = "n/a" if result.default_value_mm is None else f"{result.default_value_mm:.4f} mm"
    if result.best_params:
        print(f"params: {written / 'params.toml'} ({best}; default {default})")
    if result.interrupted or common._SIGNALS.received is not None:
        more = ("params.toml holds the best of them; " if result.best_params else "")
        print(f"stewart: interrupted; the study {study} holds {result.n_trials} finished trials (a trial cut short is "
              f"marked failed); {more}continue with the same command and --overwrite", file=sys.stderr)
        return common._SIGNALS.exit_code()
    return EXIT_OK


# ------------------------------------------------------------------------------------- freqresp
def cmd_freqresp(args) -> int:
    from stewart.output.folders import FREQRESP
    from stewart.scenario import guard
    from stewart.scenario.freqresp import (
        DOFS,
        check_request,
        frequency_response,
        summary_table,
        write_freqresp,
    )

    scenario = _load(args)
    names = _names_option(args.controllers, "--controllers") if args.controllers else [scenario.controller.name]
    for name in names:
        _check_controller_name(name, "--controllers")
    dofs = _names_option(args.dofs, "--dofs")
    bad = [d for d in dofs if d not in DOFS]
    if bad:
        raise BadInput(f"--dofs {', '.join(bad)}: valid are {', '.join(DOFS)}")
    for option, value, unit in (("--amplitude-mm", args.amplitude_mm, "mm"), ("--amplitude-mrad", args.amplitude_mrad,
                                                                              "mrad")):
        if not (math.isfinite(value) and 0 < value <= 1000):
            raise BadInput(f"{option} {value:g}: the amplitude per line must be > 0 and at most 1000 {unit} (a zero "
                           "amplitude has no response to measure)")
    request = dict(f_min=args.f_min, f_max=args.f_max, n_lines=args.lines, amplitude_m=args.amplitude_mm * 1e-3,
                   amplitude_rad=args.amplitude_mrad * 1e-3)
    check_request(scenario, dofs, **request, options={"f_min": "--f-min", "f_max": "--f-max", "n_lines": "--lines"})
    params = _params_option(args, names).get("params")
    out = _out_dir(args, f"freqresp-{scenario.name}", kind=FREQRESP)

    def progress(name, dof):
        if not args.quiet:
            print(f"  {name} {dof} done", file=sys.stderr)

    with guard.MujocoLog() as mjlog:
        result = frequency_response(scenario, names, dofs, **request, params=params, progress=progress)
    common._SIGNALS.phase = "write"  # a signal waits until the results are written

    written, code = write_study(args, out, mjlog, result, write_freqresp, summary_table)
    if code is not None:
        return code
    if common._SIGNALS.received is not None:
        print(f"stewart: interrupted; the complete results are in {written}", file=sys.stderr)
        return common._SIGNALS.exit_code()
    return EXIT_OK
