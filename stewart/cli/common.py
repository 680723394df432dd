"""The command line's shared parts: exit codes, bad-input errors, the progress bar, scenario and
output-folder helpers, the run summary, and what an interrupted command says it kept.

Every command checks its inputs (`_load`: the scenario, --set, --duration; `_params_option`: a
--params file and the controllers it is for) and its output folder (`_out_dir`, the rule of
stewart.output.folders) before any work, and registers with `keeping(describe)` what an
interruption would leave on the disk, so that Ctrl-C / SIGTERM say it truthfully
(`interrupted_exit`)."""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from stewart.assets import scenarios_dir
from stewart.scenario import guard

EXIT_OK, EXIT_EXPECTATION, EXIT_BAD_INPUT, EXIT_FAILED, EXIT_RENDER, EXIT_INTERNAL = 0, 1, 2, 3, 4, 5
EXIT_OUTPUT = 6
EXIT_INTERRUPTED = guard.EXIT_INTERRUPTED  # 128 + SIGINT
EXIT_TERMINATED = guard.EXIT_TERMINATED  # 128 + SIGTERM

SCENARIO_DIR = scenarios_dir()
PROGRESS_DELAY_S = 2.0  # [s] of wall time before a progress bar appears


class BadInput(Exception):
    """A bad command-line value (exit code 2); the message names the option and the fix."""


_SIGNALS = guard.Signals()  # the command's (main() installs it)
_KEPT = None  # describe() -> what an interrupted command has kept on the disk (None: nothing)
_HELPER_WANTED = [False]  # set by the console script for a simulating command (console_main)


def start_compile_helper(scenario_path=None) -> None:
    """Once a simulating command's input file is found (a missing file starts nothing; a run
    starts it before reading the scenario, whose reading imports most of the simulator, ~0.8 s on
    the helper's critical path): the process that compiles the shared kernels beside it on a cold
    numba cache (stewart.sim.cold_start), when the console script asked for it (console_main). It
    ends with the command, a bad input included. scenario_path: the run's file, whose plant picks
    the legs' kernel the helper compiles (cold_start.plant_kind; a sweep's: the default plant's)."""
    if _HELPER_WANTED[0]:
        from stewart.sim import cold_start

        cold_start.start_helper("plain" if scenario_path is None else cold_start.plant_kind(scenario_path))


def keeping(describe) -> None:
    """Register describe() -> str | None: what the command has kept on the disk so far, said when a
    signal stops it (None or an empty string: nothing was written)."""
    global _KEPT
    _KEPT = describe


def interrupted_exit(signum: int) -> int:
    """Say what an interrupted command kept (keeping) and return 130 (SIGINT) or 143 (SIGTERM)."""
    import signal

    what = None
    if _KEPT is not None:
        try:
            what = _KEPT()
        except Exception:  # describing must not hide the interruption
            what = None
    if what:
        print(f"stewart: interrupted; {printable(' '.join(what.split()))}", file=sys.stderr)
    else:
        print("stewart: interrupted before anything was kept; nothing was written", file=sys.stderr)
    return EXIT_TERMINATED if signum == signal.SIGTERM else EXIT_INTERRUPTED


def printable(text: str) -> str:
    """`text` with control characters (terminal escape sequences) shown as escapes (\\x1b)."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii") for c in text)


class _Progress:
    """A one-line progress bar on stderr for runs that last more than PROGRESS_DELAY_S of wall
    time; nothing when quiet or when stderr is not a terminal. Called as progress(done, total)."""

    def __init__(self, enabled: bool, stream=None):
        self.stream = stream or sys.stderr
        self.enabled = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.label = ""
        self.start = time.perf_counter()
        self.last_done = -1
        self.shown = False

    def begin(self, label: str) -> None:
        self._finish_line()
        self.label, self.start, self.last_done = label, time.perf_counter(), -1

    def _finish_line(self) -> None:
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()
        self.shown = False

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        if done < self.last_done:  # the runner started the next run
            self.begin(self.label)
        self.last_done = done
        elapsed = time.perf_counter() - self.start
        if elapsed < PROGRESS_DELAY_S and not self.shown:
            return
        frac = min(max(done / max(total, 1), 0.0), 1.0)
        eta = elapsed / frac - elapsed if frac > 0 else 0.0
        bar = "#" * int(30 * frac)
        self.stream.write(f"\r{self.label[:24]:<24} [{bar:<30}] {100 * frac:5.1f} %  eta {eta:5.0f} s ")
        self.stream.flush()
        self.shown = True
        if done >= total:
            self._finish_line()

    def close(self) -> None:
        self._finish_line()


# ------------------------------------------------------------------------------------ helpers
def _scenario_path(arg: str) -> Path:
    from stewart.assets import bundled_scenario

    path = Path(arg)
    return path if path.exists() else (bundled_scenario(arg) or path)


def _load(args):
    path = _scenario_path(args.scenario)
    if path.is_file():
        start_compile_helper(path)  # before the simulator's modules load; a bad file ends it with the command
    from stewart.scenario.schema import load_scenario

    data_dirs = []
    for d in getattr(args, "data_dir", None) or []:
        if not Path(d).is_dir():
            raise BadInput(f"--data-dir {d} is not a folder; give the folder that holds the scenario's CSV files")
        data_dirs.append(str(Path(d).resolve()))
    values = {}
    if getattr(args, "set", None):
        from stewart.scenario.overrides import assignments

        values = assignments(args.set)  # every --set checked before the scenario is read
    scenario = load_scenario(path, data_dirs=data_dirs)
    if values:
        from stewart.scenario.overrides import with_values

        scenario = with_values(scenario, values)
    scenario = scenario.with_overrides(duration_s=args.duration, seed=args.seed)
    return scenario


def _check_controller_name(name: str, option: str) -> None:
    """Resolve a controller name (imports a module:Class) before anything runs."""
    from controllers.errors import ParameterError
    from controllers.registry import controller_parameters

    if ":" in name and os.getcwd() not in sys.path:
        sys.path.append(os.getcwd())  # like `python -m`: a user's module in the current folder
    try:
        controller_parameters(name)
    except (ParameterError, TypeError, ValueError) as exc:
        raise BadInput(f"{option} {name}: {exc}") from None


def _out_dir(args, scenario_name: str, kind=None) -> Path:
    """The output folder, checked before anything runs (stewart.output.folders; `kind` a FolderKind,
    default a run's report folder)."""
    from stewart.output.folders import REPORT, check_output_folder
    from stewart.output.report import default_run_dir

    out = Path(args.out) if args.out else default_run_dir(scenario_name, root="runs")
    check_output_folder(out, overwrite=bool(getattr(args, "overwrite", False)), kind=kind or REPORT)
    return out




def _fmt(value, scale=1.0, unit="", digits=3) -> str:
    return "n/a" if value is None else f"{value * scale:.{digits}f}{unit}"


def _print_summary(report: dict, out: Path) -> None:
    print(f"report: {out / 'report.md'}")
    passed = "passed" if report.get("passed") else "FAILED"
    if not report.get("expectations") and report.get("status") == "ok":
        passed = "none judged"
        for line in report.get("findings", []):
            if line.startswith("expectations not judged"):
                passed = f"not judged ({line.split(': ', 1)[1]})"
    print(f"scenario {report.get('scenario')}: status {report.get('status')}, expectations {passed}")
    if report.get("error"):
        print(f"error: {report['error']}")
    for run in report.get("runs", []):
        rms = [c.get("rms_error_m") for c in run.get("channels") or []]
        line = f"  {run.get('name', ''):<24} {run.get('status', ''):<7}"
        if rms and all(r is not None for r in rms):
            line += f" leg RMS max {_fmt(max(rms), 1e3, ' mm')}"
        pose = run.get("pose") or {}
        if pose.get("position_rms_m") is not None:
            line += f"  pose RMS {_fmt(pose['position_rms_m'], 1e3, ' mm')}"
            line += f" / {_fmt(pose.get('orientation_rms_rad'), 57.29577951308232, ' deg')}"
        line += "  ok" if run.get("passed") else "  FAILED"
        print(line)
    runs = report.get("runs") or [{}]
    for i, run in enumerate(runs):  # every run is judged against the same expectations
        who = f" ({run.get('name')})" if len(runs) > 1 else ""
        judged = run.get("expectations", report.get("expectations") if i == 0 else None)
        for e in judged or []:
            if not e.get("passed"):
                value = "not computed" if e.get("value") is None else f"{e['value']:.6g}"
                print(f"  expectation failed{who}: {e['metric']} = {value} > limit {e['limit']:.6g}")




def _params_option(args, names) -> dict:
    """prepare()'s keyword arguments for --params FILE (none without it); every table must be for
    one of the controllers `names` that the command runs."""
    if not getattr(args, "params", None):
        return {}
    from stewart.scenario.params_files import load_params_file

    params = load_params_file(args.params)
    unused = [n for n in params if n not in names]
    if unused:
        raise BadInput(f"--params {args.params}: [{unused[0]}] is for a controller this command does not run "
                       f"(it runs {', '.join(names)}); remove that table, or run that controller")
    return {"params": params, "params_source": f"--params {args.params}"}


def _names_option(value: str, option: str) -> list[str]:
    names = [n.strip() for n in value.split(",")]
    if not all(names):
        raise BadInput(f"{option} {value!r} has an empty name; write e.g. cascade,arc")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise BadInput(f"{option} names {', '.join(dup)} more than once; give each once")
    return names




def _default_out(name: str) -> Path:
    from stewart.output.report import default_run_dir

    return default_run_dir(name, root="runs")




def _sweep_dir(name: str) -> Path:
    from stewart.output.report import default_run_dir

    return default_run_dir(f"sweep-{name}", root="runs")


def written_elsewhere(what: str, out: Path, folder: Path, reason: str) -> int:
    """The one line when `what` went to the fallback `folder` instead of `out`; exit code 6."""
    print(f"stewart: error: {what} could not be written to {out} ({reason}); it was written to {folder} instead",
          file=sys.stderr)
    return EXIT_OUTPUT


def write_study(args, out: Path, mjlog, result, writer, summary) -> tuple[Path, int | None]:
    """A study's folder (freqresp, qualify, omct) through the one fallback rule
    (stewart.output.folders.with_fallback: figures and --overwrite only at `out`), MuJoCo's log into
    it, then its summary (unless --quiet) and the report line; (folder written, the exit code
    when the results went elsewhere, else None)."""
    from stewart.output.folders import with_fallback

    def attempt(folder: Path, fallback: bool) -> Path:
        return writer(result, folder, overwrite=args.overwrite and not fallback,
                      figures=not args.no_figures and not fallback)

    written, reason = with_fallback(out, attempt)
    mjlog.save(written)
    if reason is not None:
        return written, written_elsewhere("the results", out, written, reason)
    if not args.quiet:
        print("\n".join(summary(result)))
    print(f"report: {written / 'report.md'}")
    return written, None
