"""The `stewart` command line (also `python -m stewart`).

    stewart run SCENARIO [--controller NAME] [--out DIR] [--duration S] [--seed N] [--set KEY=VALUE]
                 [--data-dir D] [--video]
    stewart compare SCENARIO [--controllers afsmc,pid,smc] [--out DIR] [...]
    stewart sweep SWEEP [--out DIR] [--workers N] [--scheduler ADDRESS] [--dashboard HOST:PORT] [--resume]
                  [--duration S] [--draws N]
    stewart sweeps
    stewart render RUN_DIR [--run NAME] [--fps N] [--width W] [--height H] [--camera NAME]
                   [--quality fast|high] [--magnify N] [--workers N]
    stewart scenarios
    stewart docs [NAME]
    stewart warmup
    stewart --version
    stewart tune SCENARIO... --controller NAME --trials N [--study FILE] [--out DIR] [--overwrite]
    stewart freqresp SCENARIO [--controllers A,B] [--dofs x,y,z,roll,pitch,yaw] [--f-min 0.1]
                     [--f-max 20] [--out DIR]
    stewart qualify SCENARIO [--controller NAME] [--dofs x,y,z,roll,pitch,yaw] [--quick] [--out DIR]
    stewart omct SCENARIO [--controller NAME] [--tests roll,pitch,...] [--quick] [--out DIR]

`run` and `compare` take `--params FILE`: a parameter file ([NAME] tables, written by `tune`)
whose values override the controllers' defaults and the scenario's [controller.params].

SCENARIO is a path to a .toml file or the name of a bundled scenario (`stewart scenarios`); SWEEP
likewise (`stewart sweeps`, `stewart docs sweeps`). --set KEY=VALUE sets any scenario key (repeatable).
NAME is a built-in controller (afsmc, afsmc_paper, pid, smc, pff, cascade, arc) or `module:Class`, a user class
implementing controllers.Controller, imported from the current folder or the Python path.

Exit codes (EXIT_*):
  0  the run(s) finished and every run (each controller of a comparison) meets every expectation
  1  an expectation failed in some run (the summary and report.json say which)
  2  bad input: scenario file, option or run folder (one line on stderr, no traceback, no report)
  3  the simulation failed: the report and the data recorded so far are written, status "failed"
  4  the video could not be rendered (no working EGL, or the video extra missing; `render`, or
     `run --video` that otherwise exited 0): the report is kept; the message names the fix
     (libegl1 libegl-mesa0 libgl1-mesa-dri, or pip install 'stewart-hydraulic[video]')
  5  internal error (a bug): the traceback is printed
  6  the report could not be written to --out (e.g. the disk filled or the folder became
     unwritable during the run): it was written to the fallback folder the message names
  130 interrupted by SIGINT (Ctrl-C), 143 by SIGTERM: during a run the partial report (status
     "interrupted", the data so far) is written first; before it, nothing is written; sweep and
     tune keep the rows / trials finished and say so

What may be replaced, where files go and the limits on inputs: `stewart docs safety` (the docs
ship with the package; `stewart docs` lists them).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import traceback
import warnings

import numpy as np

from stewart.cli import common
from stewart.cli.catalog import cmd_docs, cmd_scenarios, cmd_sweeps, cmd_warmup
from stewart.cli.common import (  # noqa: F401
    EXIT_BAD_INPUT,
    EXIT_EXPECTATION,
    EXIT_FAILED,
    EXIT_INTERNAL,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_OUTPUT,
    EXIT_RENDER,
    EXIT_TERMINATED,
    PROGRESS_DELAY_S,
    SCENARIO_DIR,
    BadInput,
    _check_controller_name,
    _default_out,
    _fmt,
    _load,
    _names_option,
    _out_dir,
    _params_option,
    _print_summary,
    _Progress,
    _scenario_path,
    _sweep_dir,
)
from stewart.cli.motion_tests import add_omct_parser, add_qualify_parser, cmd_omct, cmd_qualify  # noqa: F401
from stewart.cli.runs import cmd_compare, cmd_render, cmd_run
from stewart.cli.studies import (  # noqa: F401
    add_freqresp_parser,
    add_sweep_parser,
    add_tune_parser,
    cmd_freqresp,
    cmd_sweep,
    cmd_tune,
)
from stewart.scenario import guard


# ------------------------------------------------------------------------------------- parser
def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="stewart",
        description="Hydraulic Stewart-platform simulator (MuJoCo, Pinocchio). "
                    "Scenario format: `stewart docs scenarios` (the docs ship with the package).",
        epilog="exit codes: 0 expectations hold, 1 an expectation failed, 2 bad input, "
               "3 simulation failed (report written), 4 video not rendered (no EGL), 5 internal error, "
               "6 report written to a fallback folder, 130/143 interrupted by SIGINT/SIGTERM "
               "(partial report written). What is safe: `stewart docs safety`",
    )
    import stewart

    p.add_argument("--version", action="version", version=f"stewart {stewart.__version__}")
    sub = p.add_subparsers(dest="command", required=True,
                           metavar="{run,compare,render,scenarios,docs,warmup,sweep,sweeps,tune,freqresp,qualify,omct}")

    def video_options(sp):
        sp.add_argument("--fps", type=int, default=30, help="video frames per second (default 30)")
        sp.add_argument("--width", type=int, default=640, help="video width [px] of one view, even (default 640; a comparison is a grid of views)")
        sp.add_argument("--height", type=int, default=480, help="video height [px] of one view (scene and chart), even (default 480)")
        sp.add_argument("--camera", default=None, help="model camera name or id (default: the model's first)")
        sp.add_argument("--quality", choices=("fast", "high"), default="fast",
                        help="fast (default): no shadows, reflections or multisampling, ~10x cheaper on a CPU; "
                             "high: the scene's full look (`stewart docs video`)")
        sp.add_argument("--magnify", type=float, default=1.0, metavar="N",
                        help="draw the ghost (commanded pose) with the tracking error x N (default 1)")
        sp.add_argument("--workers", type=int, default=None, metavar="N",
                        help="video render processes (default: one per CPU; 1 renders in this process)")

    def common(sp):
        sp.add_argument("scenario", help="scenario .toml file, or the name of a bundled scenario")
        sp.add_argument("--out", help="report folder (default: runs/<scenario>-<YYYYmmdd-HHMMSS>)")
        sp.add_argument("--duration", type=float, metavar="S", help="override duration_s [s]")
        sp.add_argument("--seed", type=int, metavar="N", help="override the seed")
        sp.add_argument("--overwrite", action="store_true",
                        help="replace an existing report folder (only one written by stewart; `stewart docs safety`)")
        sp.add_argument("--data-dir", action="append", metavar="D",
                        help="a folder the scenario's CSV trajectory may be read from, besides the scenario's "
                             "own (repeatable)")
        sp.add_argument("--set", action="append", metavar="KEY=VALUE",
                        help="set a scenario key, e.g. hydraulics.bulk_modulus_pa=8e8 (repeatable; "
                             "reruns a sweep's row)")
        sp.add_argument("--quiet", action="store_true", help="no progress bar, no summary unless it fails")
        sp.add_argument("--no-figures", action="store_true",
                        help="skip the PNG plots (report.json, report.md and timeseries.npz only; for sweeps)")
        sp.add_argument("--detail-figures", action="store_true",
                        help="also the per-leg figures (one leg per panel) besides each run's overview page")
        sp.add_argument("--compress", action="store_true",
                        help="write timeseries.npz zlib-compressed (~0.8 of the size, much slower to write)")
        sp.add_argument("--video", action="store_true",
                        help="also render video.mp4 (offscreen EGL; a compare shows its controllers side by side)")
        sp.add_argument("--params", metavar="FILE",
                        help="parameter file ([NAME] tables, e.g. from `stewart tune`) over the defaults")
        video_options(sp)

    r = sub.add_parser("run", help="run one scenario and write its report")
    common(r)
    r.add_argument("--controller", metavar="NAME",
                   help="afsmc, afsmc_paper, pid, smc, pff, cascade, arc, or module:Class (default: the scenario's)")
    r.set_defaults(func=cmd_run)
    c = sub.add_parser("compare", help="one scenario under several controllers, one report")
    common(c)
    c.add_argument("--controllers", metavar="A,B,..",
                   help="comma-separated names (default: the scenario's [compare] controllers)")
    c.set_defaults(func=cmd_compare)
    v = sub.add_parser("render", help="render video.mp4 from a report folder (a comparison side by side)")
    v.add_argument("run_dir", help="a folder written by `stewart run` or `stewart compare`")
    v.add_argument("--run", metavar="NAME", help="only this run (default: every run of the folder, side by side)")
    v.add_argument("--quiet", action="store_true", help="no progress bar")
    video_options(v)
    v.set_defaults(func=cmd_render)
    s = sub.add_parser("scenarios", help="list the bundled scenarios with their descriptions")
    s.add_argument("--dir", help=f"list another folder (default {SCENARIO_DIR})")
    s.set_defaults(func=cmd_scenarios)
    d = sub.add_parser("docs", help="the documentation shipped with the package: list it, or print one file")
    d.add_argument("name", nargs="?", help="a document, e.g. scenarios, safety, reports (default: list them)")
    d.set_defaults(func=cmd_docs)
    wu = sub.add_parser("warmup", help="compile the simulation loops into numba's cache now (once after "
                                       "installing; otherwise done in the background after a first command)")
    wu.set_defaults(func=cmd_warmup)
    add_sweep_parser(sub)
    ws = sub.add_parser("sweeps", help="list the bundled sweeps")
    ws.set_defaults(func=cmd_sweeps)
    add_tune_parser(sub)
    add_freqresp_parser(sub)
    add_qualify_parser(sub)
    add_omct_parser(sub)
    return p


def main(argv=None) -> int:
    """Entry point; returns the exit code (argparse's own errors included)."""
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # --help (0) or a usage error (2), already printed by argparse
        return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
    from controllers.errors import ParameterError
    from stewart.core.errors import ConfigError

    common._SIGNALS = guard.Signals()
    common.keeping(None)
    try:
        # No numpy warning text reaches the user: overflow and invalid values are checked by the
        # code (non-finite states fail the run with a message).
        with common._SIGNALS, np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return args.func(args)
    except (ConfigError, ParameterError, BadInput) as exc:
        print(f"stewart: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except guard.Stop as stop:  # the command says what it kept (common.keeping), else nothing was written
        return common.interrupted_exit(stop.signum)
    except KeyboardInterrupt:
        return common.interrupted_exit(signal.SIGINT)
    except BrokenPipeError:  # the reader went away (e.g. `stewart scenarios | head`): not an error
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # no second BrokenPipeError when Python flushes stdout
        return EXIT_OK
    except Exception:  # a bug: keep the traceback for the bug report
        traceback.print_exc()
        print("stewart: internal error (a bug); please report it with the traceback above", file=sys.stderr)
        return EXIT_INTERNAL



# Commands that simulate: only they start the helper and the warm-up of numba's cache.
SIMULATING = ("run", "compare", "sweep", "tune", "freqresp")


def console_main(argv=None) -> int:
    """The `stewart` console script (and `python -m stewart`): main(). A simulating command on a
    cold numba cache starts the helper that compiles the shared kernels beside it once its
    scenario file is found (a sweep's once it is read and checked; common.start_compile_helper;
    stewart.sim.cold_start; it ends with the command), and afterwards, when both stdout and
    stderr are a terminal (or STEWART_WARMUP=1 asks for it), the warm-up of every controller's
    compiled loop in the background (stewart.scenario.warmup). STEWART_NO_WARMUP=1 turns both
    off; `stewart docs safety` says what they write."""
    argv = sys.argv[1:] if argv is None else list(argv)
    simulating = bool(argv) and argv[0] in SIMULATING
    from stewart.sim import cold_start

    common._HELPER_WANTED[0] = simulating
    try:
        code = main(argv)
    finally:
        common._HELPER_WANTED[0] = False
        cold_start.stop_helper()
    if simulating and code not in (EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_TERMINATED) \
            and _warmup_wanted():
        from stewart.scenario import warmup

        if warmup.start_in_background():
            print("stewart: compiling the simulation loops into numba's cache in the background, once "
                  "after installing (`stewart warmup` does it in the foreground; STEWART_NO_WARMUP=1 "
                  "turns this off)", file=sys.stderr)
    return code


def _warmup_wanted() -> bool:
    """A person at a terminal (stdout and stderr both a tty), or STEWART_WARMUP=1; not in CI logs,
    pipes or scripts, where a process outliving the command would surprise."""
    if os.environ.get("STEWART_WARMUP", "") not in ("", "0"):
        return True
    try:
        return sys.stdout.isatty() and sys.stderr.isatty()
    except (AttributeError, ValueError):  # closed or replaced streams
        return False
