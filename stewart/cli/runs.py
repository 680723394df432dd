"""`stewart run`, `stewart compare` and `stewart render`: one scenario, its report and its video."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from stewart.cli import common
from stewart.cli.common import (
    EXIT_EXPECTATION,
    EXIT_FAILED,
    EXIT_OK,
    EXIT_OUTPUT,
    EXIT_RENDER,
    BadInput,
    _check_controller_name,
    _load,
    _out_dir,
    _params_option,
    _print_summary,
    _Progress,
)
from stewart.scenario import guard


def _run_and_report(args, scenario, names: list[str]) -> int:
    stream = []  # the series written while it runs (one run, uncompressed), see _simulate_and_write
    try:
        return _simulate_and_write(args, scenario, names, stream)
    finally:  # prewarmed figure workers the report did not take (a failed run, an error) end
        if not args.no_figures:
            from stewart.output import figure_writer

            figure_writer.release_prewarmed()
        for s in stream:  # its temporary folder, whatever happened
            s.discard()


def _simulate_and_write(args, scenario, names: list[str], stream: list) -> int:
    from stewart.core.errors import SimulationError
    from stewart.scenario import runner
    from stewart.scenario.schema import check_memory

    if args.video:
        if scenario.kind != "platform":
            raise BadInput(f"--video needs the platform model; kind {scenario.kind!r} records no 3-D motion")
        _check_video_options(args)
        if _video_extra_missing():  # said now, so that nobody waits for the run to learn it
            print(f"stewart: note: --video needs the video extra ({VIDEO_EXTRA}); the run and its report "
                  "go ahead, the video will not be rendered", file=sys.stderr)
    check_memory(scenario, len(names), option="--duration" if args.duration is not None else None)
    out = _out_dir(args, scenario.name)  # before anything runs: a bad folder costs no simulation
    if not args.no_figures and len(names) == 1:  # its figure worker imports matplotlib meanwhile
        from stewart.output import figure_writer

        figure_writer.prewarm(workers=1)
    with guard.MujocoLog() as mjlog:
        # Every check (model, control period, reachability, hold point, payload changes, each
        # controller) before any run.
        prepared = runner.prepare(scenario, names, **_params_option(args, names))
        progress = _Progress(enabled=not args.quiet)
        progress.begin(f"{scenario.name} ({', '.join(names)})")
        sink = None
        if len(names) == 1 and scenario.kind == "platform" and not args.compress:
            from stewart.output.npz_stream import SeriesStream

            sink = SeriesStream.for_report(out)  # None: the parent folder does not exist yet
            stream.extend([sink] if sink is not None else [])
        common._SIGNALS.phase = "run"
        try:
            outcome = runner.run_prepared(prepared, names, progress=progress,
                                          should_stop=common._SIGNALS.should_stop, series_sink=sink)
        except SimulationError as exc:  # failed before a single sample was recorded
            progress.close()
            print(f"stewart: simulation failed: {' '.join(str(exc).split())}", file=sys.stderr)
            return EXIT_FAILED
        finally:
            common._SIGNALS.phase = "write"
        progress.close()
    requested = out
    if not args.no_figures:
        progress.begin("figures")
    out, reason = guard.write_with_fallback(
        outcome, out, overwrite=args.overwrite, figures=not args.no_figures, compress=args.compress,
        detail_figures=args.detail_figures, progress=progress, should_stop=common._SIGNALS.should_stop,
        series_stream=stream[0] if stream else None)
    progress.close()
    mjlog.save(out)
    report = json.loads((out / "report.json").read_text())
    if reason is not None:
        print(f"stewart: error: the report could not be written to {requested} ({reason}); the report and the "
              f"run's data are in {out}", file=sys.stderr)
        return EXIT_OUTPUT
    if common._SIGNALS.received is not None:
        what = ("the partial report (status interrupted, the data so far)" if report.get("status") == "interrupted"
                else "the complete report")
        if not report.get("files", {}).get("figures_complete", True):
            what += " with the figures rendered before the interruption"
        print(f"stewart: interrupted; {what} is in {out}", file=sys.stderr)
        return common._SIGNALS.exit_code()
    primary_ok = bool(outcome.runs) and outcome.runs[0].result.status == "ok"
    if outcome.failed or not primary_ok:
        code = EXIT_FAILED
    else:  # the runner's verdict
        code = EXIT_OK if outcome.passed else EXIT_EXPECTATION
    if not args.quiet or code != EXIT_OK:
        _print_summary(report, out)
    if args.video:
        rendered = _render(out, args, after_run=True)
        if rendered != EXIT_OK and code == EXIT_OK:
            code = rendered
    return code


def _check_video_options(args) -> None:
    # imported here: `stewart run` without --video imports no video code
    from stewart.output.video.gl import MAX_VIEW_PX

    if args.fps <= 0:
        raise BadInput(f"--fps must be > 0, got {args.fps}")
    for opt in ("width", "height"):
        value = getattr(args, opt)
        if value <= 0 or value % 2:
            raise BadInput(f"--{opt} must be a positive even number of pixels (H.264, yuv420p), got {value}")
        if value > MAX_VIEW_PX:
            raise BadInput(f"--{opt} must be at most {MAX_VIEW_PX} pixels (one view), got {value}")
    if not args.magnify > 0:
        raise BadInput(f"--magnify must be > 0 (the ghost's error scale, 1 = the commanded pose), got {args.magnify}")
    if args.workers is not None and args.workers < 1:
        raise BadInput(f"--workers must be >= 1 (1 renders in this process), got {args.workers}")


VIDEO_EXTRA = "pip install 'stewart-hydraulic[video]'"


def _video_extra_missing() -> bool:
    """Whether the video extra (imageio-ffmpeg: the H.264 encoder) is not installed."""
    import importlib.util

    return importlib.util.find_spec("imageio_ffmpeg") is None


def _render(run_dir: Path, args, *, after_run: bool) -> int:
    _check_video_options(args)
    if _video_extra_missing():
        kept = " (the report was written)" if after_run else ""
        print(f"stewart: video not rendered: the video extra (imageio-ffmpeg) is not installed; "
              f"install it with: {VIDEO_EXTRA}{kept}", file=sys.stderr)
        return EXIT_RENDER
    from stewart.output.video import RenderError, render_run

    camera = args.camera
    if camera is not None and camera.lstrip("-").isdigit():
        camera = int(camera)
    progress = _Progress(enabled=not getattr(args, "quiet", False))
    progress.begin(f"video {run_dir.name}")
    common._SIGNALS.phase = "video"  # Ctrl-C now finishes the file with the frames so far
    try:
        info = render_run(run_dir, fps=args.fps, width=args.width, height=args.height, camera=camera,
                          run=getattr(args, "run", None), quality=args.quality, magnify=args.magnify,
                          workers=args.workers, progress=progress, should_stop=common._SIGNALS.should_stop)
    except RenderError as exc:
        progress.close()
        kept = " (the report was written)" if after_run else ""
        print(f"stewart: video not rendered: {' '.join(str(exc).split())}{kept}", file=sys.stderr)
        return EXIT_RENDER
    progress.close()
    if not info.complete:
        held = f"{info.path} holds the first {info.frames} of {info.planned} frames" if info.frames else "no video written"
        print(f"stewart: interrupted; {held}", file=sys.stderr)
        return common._SIGNALS.exit_code()
    print(f"video: {info.path} ({info.frames} frames, {info.width}x{info.height} at {info.fps:g} fps, "
          f"{info.timing['wall_s']:.1f} s)")
    return EXIT_OK




# ----------------------------------------------------------------------------------- commands
def cmd_run(args) -> int:
    scenario = _load(args)
    if args.controller:
        names = [args.controller]
    elif scenario.kind == "single_channel":
        names = list(scenario.single_channel.controllers)
    else:
        names = [scenario.controller.name]
    for name in names:
        _check_controller_name(name, "--controller")
    return _run_and_report(args, scenario, names)


def cmd_compare(args) -> int:
    scenario = _load(args)
    if args.controllers is not None:
        names = [n.strip() for n in args.controllers.split(",")]
        if not all(names):
            raise BadInput(f"--controllers {args.controllers!r} has an empty name; write e.g. afsmc,pid,smc")
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise BadInput(f"--controllers names {', '.join(dup)} more than once; give each once")
    else:
        names = list(scenario.compare_controllers)
    for name in names:
        _check_controller_name(name, "--controllers")
    return _run_and_report(args, scenario, names)


def cmd_render(args) -> int:
    run_dir = Path(args.run_dir)
    if not (run_dir / "report.json").is_file() or not (run_dir / "timeseries.npz").is_file():
        raise BadInput(f"{run_dir} holds no report.json and timeseries.npz; give a folder written by `stewart run`")
    return _render(run_dir, args, after_run=False)
