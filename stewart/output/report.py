"""Report folder of one run (schema "stewart.report/1"): report.json, report.md, figures/, timeseries.npz.

The folder is written into a hidden temporary sibling and renamed into place at the end, so an
exception never leaves a half-written report at `out_dir`. An existing folder is only replaced
with `overwrite=True`, and only when it is a report folder of this program (stewart.output.folders;
docs/safety.md). Keys and layout: docs/reports.md. Figures: stewart.output.figure_writer; Markdown:
stewart.output.markdown.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import io
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from stewart.core import checks
from stewart.core.errors import ConfigError
from stewart.output.figure_writer import Figures
from stewart.output.folders import SCHEMA, OutputFolderError, is_report_folder, write_atomically
from stewart.output.markdown import markdown as _markdown
from stewart.output.metrics import judge_run, result_metrics
from stewart.output.npz import write_npz
from stewart.sim.result import SimulationResult

REPORT_JSON = "report.json"
REPORT_MD = "report.md"
TIMESERIES = "timeseries.npz"
SCENARIO_FILE = "scenario.toml"

# Run names become npz key prefixes and figure file names: keep them to a safe alphabet.
_NAME_RE = re.compile(r"^[A-Za-z0-9_.\-]+(/[A-Za-z0-9_.\-]+)*$")


@dataclass(frozen=True)
class RunRecord:
    """One run of a report: name (e.g. "afsmc" or "afsmc/perturbed"), controller name, its result,
    optional case label (e.g. "perturbed") and the parameters used (stored for the record)."""

    name: str
    controller: str
    result: SimulationResult
    case: str | None = None
    params: dict = field(default_factory=dict)
    u_max: float | None = None  # the controller's own command limit [-]; saturation is judged on it
    judgement: dict | None = None  # stewart.output.metrics.judge_run, filled in by the runner
    cueing: dict | None = None  # {"arrays", "metrics"} of stewart.output.cueing_metrics.cueing_record


def default_run_dir(scenario_name: str, root: str | Path = "runs") -> Path:
    """A folder name not yet taken: <root>/<scenario>-<YYYYmmdd-HHMMSS>[-k] (not created)."""
    safe = re.sub(r"[^A-Za-z0-9_.\-]+", "_", scenario_name).strip("._") or "run"
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path(root) / f"{safe}-{stamp}"
    path, k = base, 2
    while path.exists():
        path = base.with_name(f"{base.name}-{k}")
        k += 1
    return path


# ---------------------------------------------------------------- JSON helpers


def _jsonable(obj):
    """Plain JSON values; non-finite floats become null (JSON has no NaN)."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, Path):
        return str(obj)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return _jsonable(dataclasses.asdict(obj))
    return str(obj)  # params are for the record: keep something readable rather than fail


# ---------------------------------------------------------------- time series


def _result_arrays(result: SimulationResult) -> dict[str, np.ndarray]:
    """The arrays `SimulationResult.save_npz` writes (same keys), so the formats cannot drift."""
    return result.npz_arrays()


def _result_from_arrays(arrays: dict[str, np.ndarray]) -> SimulationResult:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    buf.seek(0)
    return SimulationResult.load_npz(buf)


def _run_arrays(rec: RunRecord) -> dict[str, np.ndarray]:
    """A run's arrays: its result's and, with [cueing], the cue series (cue_f_vehicle, ...)."""
    arrays = dict(_result_arrays(rec.result))
    if rec.cueing is not None:
        arrays.update(rec.cueing["arrays"])
    return arrays


def _timeseries_arrays(runs: list[RunRecord]) -> dict[str, np.ndarray]:
    arrays = _run_arrays(runs[0])
    if len(runs) > 1:
        for rec in runs:
            for k, v in _run_arrays(rec).items():
                arrays[f"{rec.name}/{k}"] = v
    return arrays


def load_report(run_dir: str | Path) -> dict:
    """report.json of a report folder."""
    path = Path(run_dir) / REPORT_JSON
    if not path.is_file():
        raise ConfigError(f"{path} not found; give a report folder written by `stewart run`")
    report = json.loads(path.read_text())
    if report.get("schema") != SCHEMA:
        raise ConfigError(f"{path} has schema {report.get('schema')!r}, expected {SCHEMA!r}")
    return report


def load_timeseries(run_dir: str | Path) -> dict[str, SimulationResult]:
    """Every run's `SimulationResult` from timeseries.npz, by run name, primary first."""
    report = load_report(run_dir)
    names = [r["name"] for r in report["runs"]]
    with np.load(Path(run_dir) / TIMESERIES, allow_pickle=False) as data:
        files = data.files
        out = {}
        for i, name in enumerate(names):
            prefix = name + "/"
            # keys of this run only: a run "a" must not pick up the arrays of a run "a/b"
            sub = {k[len(prefix):]: data[k] for k in files if k.startswith(prefix) and "/" not in k[len(prefix):]}
            if not sub and i == 0:
                sub = {k: data[k] for k in files if "/" not in k}
            if not sub:
                raise ConfigError(f"{run_dir}/{TIMESERIES} has no arrays of run {name!r}; rewrite the report")
            out[name] = _result_from_arrays(sub)
    return out


def recompute_metrics(run_dir: str | Path) -> dict:
    """Metrics recomputed from timeseries.npz with the window/band/limit stored in report.json.

    {"primary": result_metrics of the first run, "runs": {name: result_metrics}}.
    """
    report = load_report(run_dir)
    kw = dict(t_start=report["metrics_window_start_s"], band_m=report["convergence_band_m"])
    limit = {r["name"]: r.get("command_limit", report["command_limit"]) for r in report["runs"]}
    runs = {name: result_metrics(res, u_max=limit.get(name, report["command_limit"]), **kw)
            for name, res in load_timeseries(run_dir).items()}
    primary = runs[report["runs"][0]["name"]]
    return {"primary": primary, "runs": runs}


# ---------------------------------------------------------------- writing


def _check_runs(runs) -> list[RunRecord]:
    runs = list(runs)
    if not runs:
        raise ConfigError("write_report needs at least one RunRecord (the first is the primary run)")
    seen = set()
    for rec in runs:
        if not isinstance(rec, RunRecord):
            raise ConfigError(f"runs must be RunRecord items, got {type(rec).__name__}")
        if not _NAME_RE.match(rec.name) or any(s.startswith("estimate_") or s == "meta_json"
                                               for s in rec.name.split("/")):
            raise ConfigError(f"run name {rec.name!r} is not usable; use letters, digits, '_', '-', '.' "
                              "and '/' between parts, e.g. 'afsmc/perturbed'")
        if rec.name in seen:
            raise ConfigError(f"run name {rec.name!r} is used twice; give every run its own name")
        seen.add(rec.name)
    return runs


def _cueing_figures(folder: Path, runs: list[RunRecord], figs: dict) -> None:
    """figures/<run>__cueing.png (vehicle vs commanded vs felt) of every run with [cueing]."""
    from stewart.output.cueing_figures import cueing_figure
    from stewart.output.figure_writer import FIGURES_DIR

    (folder / FIGURES_DIR).mkdir(exist_ok=True)
    for rec in runs:
        if rec.cueing is None or not len(rec.result.t):
            continue
        rel = f"{FIGURES_DIR}/{rec.name.replace('/', '_')}__cueing.png"
        cueing_figure(folder / rel, rec.result.t, rec.cueing["arrays"], title=f"{rec.name}: motion cueing")
        figs.setdefault(rec.name, []).append(rel)


def write_report(
    out_dir: str | Path,
    *,
    scenario_name: str,
    description: str = "",
    runs: list[RunRecord],
    seed: int | None = None,
    expectations: dict[str, float] | None = None,
    t_start_s: float = 0.0,
    band_m: float = 1e-3,
    overwrite: bool = False,
    scenario_text: str | None = None,
    model_info: dict | None = None,
    u_max: float = 1.0,
    figures: bool = True,
    findings: list[str] | None = None,
    compress: bool = False,
    detail_figures: bool = False,
    progress=None,
    should_stop=None,
    series_stream=None,
) -> Path:
    """Write the report folder `out_dir` atomically and return its path.

    runs[0] is the primary run: top-level controller/status/channels/pose/expectations are its.
    Every run is judged against the same expectations (runs[i]["passed"], runs[i]["expectations"]);
    the report passes ("passed") when every run's status is "ok" and all its expectations pass;
    "primary_passed" is the first run's verdict and "failed_expectations" names the runs that fail. t_start_s [s] starts the metrics window,
    band_m [m] is the convergence band, u_max [-] the command limit for saturation.
    scenario_text is copied to scenario.toml; model_info (keyword arguments of
    `stewart.physics.platform_model.load_platform`) is stored under "model" so the video can be rendered
    later (`stewart.output.video.render_run`). figures=False skips the PNGs (faster, e.g. in tests).
    compress=True deflates timeseries.npz (zlib: ~0.8 of the size, 20-40x the writing time).
    Figures (stewart.output.figure_writer): an overview page per run and, with several runs, a
    comparison page; detail_figures=True adds the per-leg figures. They are rendered in worker
    processes while the rest is written; progress(done, total) follows them; when should_stop()
    turns true the figures end early, the report lists those written and
    `files.figures_complete` is false.
    series_stream: a stewart.output.npz_stream.SeriesStream that wrote the run's series while it
    ran; its file becomes timeseries.npz when it holds exactly these arrays (else, and with
    compress=True, the file is written from memory).
    """
    out_dir = Path(out_dir)
    runs = _check_runs(runs)
    if out_dir.exists() and not overwrite:
        raise OutputFolderError(f"report folder {out_dir} already exists; choose another folder or pass "
                                "overwrite=True (--overwrite) to replace it")
    if out_dir.exists() and not out_dir.is_dir():
        raise OutputFolderError(f"{out_dir} exists and is not a folder; choose another report folder")
    if out_dir.exists():
        ok, why = is_report_folder(out_dir)
        if not ok:
            raise OutputFolderError(f"{out_dir} {why}, so it is not a report folder of stewart; overwrite=True "
                              "replaces only those; choose another folder")
    t_start_s = checks.number(t_start_s, "t_start_s", unit="[s]")
    band_m = checks.number(band_m, "band_m", positive=True, unit="[m]")

    # Everything that can fail on bad input is computed before anything touches the disk.
    entries = []
    for rec in runs:  # the runner has judged each run; judge here only what it has not
        entry = rec.judgement
        if entry is None:
            entry = judge_run(rec.result, expectations, t_start=t_start_s, band_m=band_m,
                              u_max=u_max if rec.u_max is None else rec.u_max)
        entries.append({"name": rec.name, "controller": rec.controller, "case": rec.case, **entry,
                        "params": rec.params})
        if rec.cueing is not None:
            entries[-1]["cueing"] = rec.cueing["metrics"]
    primary, p = runs[0], entries[0]
    import stewart

    report = {
        "schema": SCHEMA,
        "scenario": scenario_name,
        "description": description,
        "controller": primary.controller,
        "status": p["status"],
        "error": p["error"],
        "duration_s": p["duration_s"],
        "physics_dt_s": primary.result.physics_dt,
        "control_dt_s": primary.result.control_dt,
        "seed": seed,
        "wall_time_s": p["wall_time_s"],
        "real_time_factor": p["real_time_factor"],
        "convergence_band_m": band_m,
        "metrics_window_start_s": t_start_s,
        "command_limit": p["command_limit"],
        "channels": p["channels"],
        "pose": p["pose"],
        "closure_error_max_m": p["closure_error_max_m"],
        "expectations": p["expectations"],
        "passed": all(e["passed"] for e in entries),
        "primary_passed": p["passed"],
        "failed_runs": [e["name"] for e in entries if e["status"] != "ok"],
        "failed_expectations": [e["name"] for e in entries if not e["passed"]],
        "runs": entries,
        "model": model_info,
        "findings": list(findings or []),
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "stewart_version": stewart.__version__,
        "files": {},
    }
    if runs[0].cueing is not None:  # docs/cueing.md "Report"
        report["cueing"] = runs[0].cueing["metrics"]
    report = _jsonable(report)
    json.dumps(report, allow_nan=False)  # fails here, before anything is written, if not JSON

    def write(tmp: Path) -> None:
        pages = Figures(tmp, runs, band_m=band_m, t_start=t_start_s, detail=detail_figures) if figures else None
        try:  # the children render while the time series is written
            arrays = _timeseries_arrays(runs)
            if compress or series_stream is None or not series_stream.take(arrays, tmp / TIMESERIES):
                write_npz(tmp / TIMESERIES, arrays, compress=compress)
            if scenario_text is not None:
                (tmp / SCENARIO_FILE).write_text(scenario_text)
            figs = pages.wait(progress, should_stop) if pages is not None else {}
        finally:
            if pages is not None:
                pages.close()
        if figures:  # vehicle vs commanded vs felt, one PNG per run with [cueing]
            _cueing_figures(tmp, runs, figs)
        report["files"] = {
            "timeseries": TIMESERIES, "markdown": REPORT_MD,
            "scenario": SCENARIO_FILE if scenario_text is not None else None, "figures": figs,
            "figures_complete": pages is None or pages.complete,
        }
        (tmp / REPORT_JSON).write_text(json.dumps(report, indent=2, allow_nan=False) + "\n")
        (tmp / REPORT_MD).write_text(_markdown(report, figs) + "\n")

    return write_atomically(out_dir, write, overwrite=overwrite)
