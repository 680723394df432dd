"""The `stewart` command line.

    stewart run SCENARIO [--controller NAME] [--out DIR] [--duration S] [--seed N] [--video]
    stewart compare SCENARIO --controllers afsmc,pid,smc [--out DIR] [...]
    stewart render RUN_DIR [--fps N] [--width W] [--height H] [--camera NAME]
    stewart scenarios

Exit codes: 0 every expectation holds; 1 an expectation fails (the report says which); 2 bad input
(one line on stderr, no traceback); 3 the simulation failed (report and partial data still written).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

EXIT_OK, EXIT_EXPECTATION, EXIT_BAD_INPUT, EXIT_FAILED = 0, 1, 2, 3
SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"


class _Progress:
    """A one-line progress bar on stderr, shown only for runs that last more than a moment and
    only on a terminal (quiet otherwise)."""

    def __init__(self, label: str, enabled: bool):
        self.label = label
        self.enabled = enabled and sys.stderr.isatty()
        self.start = time.perf_counter()
        self.shown = False

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        elapsed = time.perf_counter() - self.start
        if elapsed < 2.0 and done < total:
            return
        frac = done / max(total, 1)
        bar = "#" * int(30 * frac)
        eta = elapsed / frac - elapsed if frac > 0 else 0.0
        sys.stderr.write(f"\r{self.label:<24} [{bar:<30}] {100 * frac:5.1f} %  eta {eta:5.0f} s")
        sys.stderr.flush()
        self.shown = True
        if done >= total:
            sys.stderr.write("\n")

    def reset(self, label: str) -> None:
        if self.shown:
            sys.stderr.write("\n")
        self.label, self.start, self.shown = label, time.perf_counter(), False


def _bad_input(message: str) -> int:
    print(f"stewart: error: {message}", file=sys.stderr)
    return EXIT_BAD_INPUT


def _load(args):
    from stewart.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    changes = {}
    if getattr(args, "duration", None) is not None:
        if not args.duration > 0:
            raise _CliInputError(f"--duration must be > 0 [s], got {args.duration}")
        changes["duration_s"] = float(args.duration)
        exp = scenario.expectations
        if exp.metrics_start_s >= args.duration:
            raise _CliInputError(
                f"--duration {args.duration} s ends before the metrics window starts "
                f"({exp.metrics_start_s} s); give a longer duration"
            )
    if getattr(args, "seed", None) is not None:
        if args.seed < 0:
            raise _CliInputError(f"--seed must be >= 0, got {args.seed}")
        changes["seed"] = int(args.seed)
    return dataclasses.replace(scenario, **changes) if changes else scenario


class _CliInputError(Exception):
    pass


def _out_dir(args, scenario_name: str) -> Path:
    from stewart.report import default_run_dir

    if args.out:
        return Path(args.out)
    return default_run_dir(scenario_name, root="runs")


def _summarise(report_dir: Path) -> dict:
    report = json.loads((report_dir / "report.json").read_text())
    return report


def _run_and_report(args, controllers: list[str]) -> int:
    from stewart.runner import prepare, run_prepared, write_outcome

    scenario = _load(args)
    prepared = prepare(scenario)
    progress = _Progress(scenario.name, not args.quiet)
    outcome = run_prepared(prepared, controllers, progress=progress)
    out = write_outcome(outcome, _out_dir(args, scenario.name), overwrite=args.overwrite)
    report = _summarise(out)
    code = EXIT_FAILED if outcome.failed else (EXIT_OK if report.get("passed") else EXIT_EXPECTATION)
    if getattr(args, "video", False):
        _video_after_run(out, args)
    if not args.quiet or code != EXIT_OK:
        _print_summary(report, out)
    return code


def _video_after_run(out: Path, args) -> None:
    from stewart.video import RenderError, render_run

    try:
        info = render_run(out, fps=args.fps, width=args.width, height=args.height, camera=args.camera)
        print(f"video: {info.path} ({info.frames} frames)")
    except RenderError as exc:
        print(f"stewart: video not rendered: {exc} (the report was written)", file=sys.stderr)


def _print_summary(report: dict, out: Path) -> None:
    status = report.get("status")
    print(f"report: {out / 'report.md'}")
    print(f"status: {status}; expectations {'passed' if report.get('passed') else 'FAILED'}")
    if report.get("error"):
        print(f"error: {report['error']}")
    for run in report.get("runs", []):
        chans = run.get("channels") or []
        rms = [c.get("rms_error_m") for c in chans if c.get("rms_error_m") is not None]
        pose = run.get("pose") or {}
        line = f"  {run.get('name'):<24} {run.get('status'):<7}"
        if rms:
            line += f" leg RMS max {1e3 * max(rms):8.3f} mm"
        if pose.get("position_rms_m") is not None:
            line += f"  pose RMS {1e3 * pose['position_rms_m']:7.3f} mm"
            line += f" / {pose['orientation_rms_rad'] * 57.29577951308232:6.3f} deg"
        print(line)
    for e in report.get("expectations", []):
        if not e.get("passed"):
            print(f"  expectation failed: {e['metric']} = {e['value']} > limit {e['limit']}")


def cmd_run(args) -> int:
    from stewart.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    if scenario.kind == "single_channel":
        names = list(scenario.single_channel.get("controllers", ["afsmc", "afsmc_paper", "pid", "smc"]))
        if args.controller:
            names = [args.controller]
    else:
        names = [args.controller or scenario.controller.name]
    return _run_and_report(args, names)


def cmd_compare(args) -> int:
    from stewart.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    names = [n.strip() for n in (args.controllers or ",".join(scenario.compare_controllers)).split(",") if n.strip()]
    if not names:
        raise _CliInputError("--controllers needs at least one name, e.g. afsmc,pid,smc")
    return _run_and_report(args, names)


def cmd_render(args) -> int:
    from stewart.video import RenderError, render_run

    run_dir = Path(args.run_dir)
    if not (run_dir / "timeseries.npz").is_file():
        raise _CliInputError(f"{run_dir} holds no timeseries.npz; give a run folder written by `stewart run`")
    try:
        info = render_run(run_dir, fps=args.fps, width=args.width, height=args.height, camera=args.camera)
    except RenderError as exc:
        print(f"stewart: error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    print(f"video: {info.path} ({info.frames} frames, {info.width}x{info.height} at {info.fps} fps)")
    return EXIT_OK


def cmd_scenarios(args) -> int:
    from stewart.scenario import load_scenario

    for path in sorted(SCENARIO_DIR.glob("*.toml")):
        try:
            s = load_scenario(path)
            print(f"{path.stem:<28} {s.description}")
        except Exception as exc:  # a broken bundled file must not hide the others
            print(f"{path.stem:<28} INVALID: {exc}")
    return EXIT_OK


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="stewart", description="Hydraulic Stewart-platform simulator")
    sub = p.add_subparsers(dest="command", required=True)

    def common(sp):
        sp.add_argument("scenario", help="scenario .toml file")
        sp.add_argument("--out", help="report folder (default: runs/<scenario>-<timestamp>)")
        sp.add_argument("--duration", type=float, help="override duration_s [s]")
        sp.add_argument("--seed", type=int, help="override the seed")
        sp.add_argument("--overwrite", action="store_true", help="replace an existing report folder")
        sp.add_argument("--quiet", action="store_true", help="no progress bar or summary")
        sp.add_argument("--video", action="store_true", help="also render video.mp4 (EGL offscreen)")
        sp.add_argument("--fps", type=int, default=30)
        sp.add_argument("--width", type=int, default=640)
        sp.add_argument("--height", type=int, default=480)
        sp.add_argument("--camera", default=None)

    r = sub.add_parser("run", help="run one scenario and write its report")
    common(r)
    r.add_argument("--controller", help="afsmc, afsmc_paper, pid, smc, pff, or module:Class")
    r.set_defaults(func=cmd_run)
    c = sub.add_parser("compare", help="one scenario under several controllers")
    common(c)
    c.add_argument("--controllers", help="comma-separated names (default: the scenario's [compare])")
    c.set_defaults(func=cmd_compare)
    v = sub.add_parser("render", help="render a video from a recorded run")
    v.add_argument("run_dir")
    v.add_argument("--fps", type=int, default=30)
    v.add_argument("--width", type=int, default=640)
    v.add_argument("--height", type=int, default=480)
    v.add_argument("--camera", default=None)
    v.set_defaults(func=cmd_render)
    s = sub.add_parser("scenarios", help="list the bundled scenarios")
    s.set_defaults(func=cmd_scenarios)
    return p


def main(argv=None) -> int:
    from controllers import ParameterError
    from stewart.errors import ConfigError

    args = _parser().parse_args(argv)
    try:
        return args.func(args)
    except (ConfigError, ParameterError, _CliInputError) as exc:
        return _bad_input(str(exc))
    except KeyboardInterrupt:
        print("stewart: interrupted", file=sys.stderr)
        return 130
