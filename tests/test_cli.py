"""The command line: exit codes, one-line errors naming the key, reports, user controllers."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path
from types import SimpleNamespace

import pytest

from stewart import cli
from stewart.core.errors import ScenarioError, SimulationError

REPO = Path(__file__).resolve().parent.parent

HOLD = """\
name = "hold"
description = "hold the home pose"
duration_s = 0.05
physics_dt_s = 5e-4
control_dt_s = 1e-3

[trajectory]
type = "sines"
[trajectory.components]
z = [[0.001, 1.0, 0.0]]

[controller]
name = "pid"

[controller.params]
u_max = 1.0

[expectations]
leg_max_error_m = 1e-2
"""


def scenario_file(tmp_path: Path, text: str = HOLD, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def run_cli(capsys, *argv) -> tuple[int, str, str]:
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_bad_input(code: int, err: str, *needles: str) -> None:
    assert code == cli.EXIT_BAD_INPUT, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


# ------------------------------------------------------------------------------- bad scenario
BAD_FILES = [
    ("unknown key", "duration_s = 0.05", "duration_s = 0.05\nspeed = 2", "[speed]"),
    ("wrong type", "duration_s = 0.05", 'duration_s = "short"', "[duration_s]"),
    ("negative duration", "duration_s = 0.05", "duration_s = -0.05", "[duration_s]"),
    ("zero duration", "duration_s = 0.05", "duration_s = 0", "[duration_s]"),
    ("zero rate", "control_dt_s = 1e-3", "control_dt_s = 0.0", "[control_dt_s]"),
    ("negative rate", "physics_dt_s = 5e-4", "physics_dt_s = -5e-4", "[physics_dt_s]"),
    ("infinite number", "duration_s = 0.05", "duration_s = inf", "[duration_s]"),
    ("nan", "u_max = 1.0", "u_max = nan", "[controller.params.u_max]"),
    ("control period not a multiple", "control_dt_s = 1e-3", "control_dt_s = 7e-4", "[control_dt_s]"),
    ("wrong type in trajectory", "z = [[0.001, 1.0, 0.0]]", 'z = [["up", 1.0, 0.0]]', "[trajectory.components.z[0][0]]"),
    ("wrong type in controller params", "u_max = 1.0", "u_max = [1.0]", "[controller.params.u_max]"),
    ("unknown controller parameter", "u_max = 1.0", "gain = 1.0", "[controller.params.gain]"),
    ("unknown controller", 'name = "pid"', 'name = "lqr"', "[controller.name]"),
    ("invalid TOML", "duration_s = 0.05", "duration_s = 0.05.1", "not valid TOML"),
]


@pytest.mark.parametrize("what, old, new, needle", BAD_FILES, ids=[b[0] for b in BAD_FILES])
def test_bad_scenario_exit_2_names_the_key(tmp_path, capsys, what, old, new, needle):
    assert old in HOLD
    path = scenario_file(tmp_path, HOLD.replace(old, new, 1))
    out_dir = tmp_path / "out"
    code, _out, err = run_cli(capsys, "run", path, "--out", out_dir)
    assert_bad_input(code, err, str(path), needle)
    assert not out_dir.exists()


@pytest.mark.parametrize("argv, needle", [
    (["--duration", "-1"], "--duration"),
    (["--duration", "0"], "--duration"),
    (["--duration", "nan"], "--duration"),
    (["--seed", "-3"], "--seed"),
    (["--controller", "lqr"], "--controller lqr"),
    (["--controller", "no_such_module_xyz:Ctrl"], "no_such_module_xyz"),
    (["--controller", "os:NoSuchClass"], "NoSuchClass"),
    (["--fps", "0", "--video"], "--fps"),
    (["--width", "641", "--video"], "--width"),
])
def test_bad_options_exit_2(tmp_path, capsys, monkeypatch, argv, needle):
    _fake_runner(monkeypatch)
    code, _, err = run_cli(capsys, "run", scenario_file(tmp_path), "--out", tmp_path / "o", *argv)
    assert_bad_input(code, err, needle)
    assert not (tmp_path / "o").exists()


def test_usage_errors_exit_2(tmp_path, capsys):
    code, _, err = run_cli(capsys, "run", scenario_file(tmp_path), "--duration", "abc")
    assert code == 2 and "Traceback" not in err and "--duration" in err
    code, _, err = run_cli(capsys, "fly")
    assert code == 2 and "Traceback" not in err


def test_missing_file_and_existing_out(tmp_path, capsys):
    code, _, err = run_cli(capsys, "run", tmp_path / "nope.toml")
    assert_bad_input(code, err, "nope.toml", "does not exist")
    (tmp_path / "taken").mkdir()
    code, _, err = run_cli(capsys, "run", scenario_file(tmp_path), "--out", tmp_path / "taken")
    assert_bad_input(code, err, "--out", "--overwrite")


def test_compare_controller_list_errors(tmp_path, capsys):
    path = scenario_file(tmp_path)
    for arg, needle in (("afsmc,,pid", "empty name"), ("pid,pid", "more than once"), ("pid,lqr", "lqr")):
        code, _, err = run_cli(capsys, "compare", path, "--controllers", arg)
        assert_bad_input(code, err, "--controllers", needle)


def test_subprocess_bad_file_no_traceback(tmp_path):
    bad = scenario_file(tmp_path, HOLD.replace("duration_s = 0.05", "duration_s = -1"), "bad.toml")
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run([sys.executable, "-m", "stewart", "run", str(bad)], capture_output=True, text=True,
                          cwd=tmp_path, env=env, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0 and "[duration_s]" in proc.stderr and "bad.toml" in proc.stderr
    assert not (tmp_path / "runs").exists()
    proc = subprocess.run([sys.executable, "-m", "stewart", "--help"], capture_output=True, text=True,
                          cwd=tmp_path, env=env, timeout=60)
    assert proc.returncode == 0 and "run" in proc.stdout and "exit codes" in proc.stdout


# ------------------------------------------------------------------- exit codes (fake runner)
def _fake_runner(monkeypatch, *, status="ok", passed=True, fail_with=None, calls=None):
    """Replace the runner's model and simulation steps: the CLI logic is tested on its own."""
    from stewart.scenario import runner

    calls = [] if calls is None else calls

    def prepare(scenario, names=None):
        calls.append(("prepare", scenario.duration_s, scenario.seed))
        for name in names or [scenario.controller.name]:  # the plan checks every controller
            params = dict(scenario.controller.params) if name == scenario.controller.name else {}
            calls.append(("controller", name, params))
        return SimpleNamespace(scenario=scenario)

    def run_prepared(prepared, names, progress=None, should_stop=None, series_sink=None):
        if fail_with is not None:
            raise fail_with
        runs = [SimpleNamespace(result=SimpleNamespace(status=status)) for _ in names]
        return SimpleNamespace(prepared=prepared, failed=status != "ok", names=names, runs=runs,
                               passed=passed and status == "ok")

    def write_outcome(outcome, out_dir, overwrite=False, figures=True, **options):
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=overwrite)
        exp = [{"metric": "leg_max_error_m", "limit": 1e-2, "value": 1e-3 if passed else 0.2,
                "passed": passed}]
        report = {"scenario": outcome.prepared.scenario.name, "status": status, "passed": passed and status == "ok",
                  "error": None if status == "ok" else "diverged at t = 0.01 s", "expectations": exp,
                  "runs": [{"name": n, "status": status, "passed": passed, "channels": [], "pose": None}
                           for n in outcome.names]}
        (out_dir / "report.json").write_text(json.dumps(report))
        (out_dir / "timeseries.npz").write_bytes(b"")
        return out_dir

    for name, fn in (("prepare", prepare), ("run_prepared", run_prepared), ("write_outcome", write_outcome)):
        monkeypatch.setattr(runner, name, fn)
    return calls


@pytest.mark.parametrize("status, passed, code", [("ok", True, 0), ("ok", False, 1), ("failed", False, 3)])
def test_exit_code_follows_the_report(tmp_path, capsys, monkeypatch, status, passed, code):
    _fake_runner(monkeypatch, status=status, passed=passed)
    got, out, err = run_cli(capsys, "run", scenario_file(tmp_path), "--out", tmp_path / "o")
    assert got == code, err
    assert (tmp_path / "o" / "report.json").is_file()
    if code == 1:
        assert "expectation failed: leg_max_error_m" in out
    if code == 3:
        assert "diverged" in out


def test_overrides_and_controller_reach_the_runner(tmp_path, capsys, monkeypatch):
    calls = _fake_runner(monkeypatch)
    code, _, err = run_cli(capsys, "run", scenario_file(tmp_path), "--out", tmp_path / "o",
                           "--duration", "0.02", "--seed", "9", "--controller", "smc", "--quiet")
    assert code == 0, err
    assert ("prepare", 0.02, 9) in calls and ("controller", "smc", {}) in calls
    calls.clear()
    code, _, _ = run_cli(capsys, "compare", scenario_file(tmp_path), "--out", tmp_path / "c",
                         "--controllers", "pid,afsmc", "--quiet")
    assert code == 0
    # the scenario's [controller.params] go to its own controller only
    assert ("controller", "pid", {"u_max": 1.0}) in calls and ("controller", "afsmc", {}) in calls


def test_quiet_prints_nothing_on_success(tmp_path, capsys, monkeypatch):
    _fake_runner(monkeypatch)
    code, out, err = run_cli(capsys, "run", scenario_file(tmp_path), "--out", tmp_path / "o", "--quiet")
    assert (code, out, err) == (0, "", "")


def test_simulation_error_without_data_exits_3(tmp_path, capsys, monkeypatch):
    _fake_runner(monkeypatch, fail_with=SimulationError("non-finite state at t = 0 s", partial=None))
    code, _, err = run_cli(capsys, "run", scenario_file(tmp_path), "--out", tmp_path / "o")
    assert code == 3 and "non-finite state" in err and "Traceback" not in err


def test_prewarmed_figure_workers_end_with_the_command(tmp_path, capsys, monkeypatch):
    """`run` forks a figure worker before it simulates; whether the report takes it (figures
    written) or the run fails first (exit 3), no worker outlives the command by more than its
    import (the command does not wait for it)."""
    import multiprocessing

    from stewart.output import figure_writer

    def ended():
        for child in multiprocessing.active_children():
            child.join(timeout=30.0)
        return not multiprocessing.active_children() and figure_writer._PREWARMED == []

    code, _, err = run_cli(capsys, "run", scenario_file(tmp_path), "--out", tmp_path / "o")  # the real run
    assert code == 0, err
    assert json.loads((tmp_path / "o" / "report.json").read_text())["files"]["figures"] == {
        "pid": ["figures/pid__overview.png"]}
    assert ended()
    _fake_runner(monkeypatch, fail_with=SimulationError("non-finite state at t = 0 s", partial=None))
    code, _, err = run_cli(capsys, "run", scenario_file(tmp_path), "--out", tmp_path / "p")
    assert code == 3 and ended()


def test_prepare_errors_exit_2(tmp_path, capsys, monkeypatch):
    _fake_runner(monkeypatch)
    from stewart.scenario import runner

    def unreachable(scenario, names=None):
        raise ScenarioError("leg 3 needs 1.7 m at t = 0.25 s", path=scenario.path, key="trajectory")

    monkeypatch.setattr(runner, "prepare", unreachable)
    code, _, err = run_cli(capsys, "run", scenario_file(tmp_path), "--out", tmp_path / "o")
    assert_bad_input(code, err, "[trajectory]", "leg 3")


def test_internal_error_exit_5_with_traceback(tmp_path, capsys, monkeypatch):
    _fake_runner(monkeypatch, fail_with=RuntimeError("boom"))
    code, _, err = run_cli(capsys, "run", scenario_file(tmp_path), "--out", tmp_path / "o")
    assert code == cli.EXIT_INTERNAL and "Traceback" in err and "boom" in err


def test_truncated_or_tampered_file_never_reports_success(tmp_path, capsys, monkeypatch):
    _fake_runner(monkeypatch, passed=True)  # a runner under which every valid scenario passes
    full = scenario_file(tmp_path, HOLD, "full.toml")
    assert run_cli(capsys, "run", full, "--out", tmp_path / "full")[0] == 0
    variants = {
        "half": HOLD[: len(HOLD) // 2],
        "no expectations": HOLD[: HOLD.index("[expectations]")],
        "limit cut mid-line": HOLD[: HOLD.index("1e-2") + 1],
        "garbage value": HOLD.replace("leg_max_error_m = 1e-2", "leg_max_error_m = garbage"),
        "garbage string": HOLD.replace("duration_s = 0.05", 'duration_s = "0.05; rm -rf /"'),
        "binary": HOLD[:40] + "\x00\x01" + HOLD[40:],
    }
    for what, text in variants.items():
        path = scenario_file(tmp_path, text, "t.toml")
        out_dir = tmp_path / what.replace(" ", "_")
        code, _, err = run_cli(capsys, "run", path, "--out", out_dir)
        if code == 2:
            assert not out_dir.exists(), what
            assert "Traceback" not in err
        else:
            assert not json.loads((out_dir / "report.json").read_text())["passed"], what


# ------------------------------------------------------------------------------------- video
def test_render_error_exit_4_keeps_the_report(tmp_path, capsys, monkeypatch):
    import stewart.output.video as video

    def no_egl(*args, **kwargs):
        raise video.RenderError("cannot create an EGL context\n(install libegl1)")

    _fake_runner(monkeypatch)
    monkeypatch.setattr(video, "render_run", no_egl)
    code, _, err = run_cli(capsys, "run", scenario_file(tmp_path), "--out", tmp_path / "o", "--video")
    assert code == cli.EXIT_RENDER and "Traceback" not in err
    assert len([l for l in err.splitlines() if "video not rendered" in l]) == 1 and "EGL" in err
    assert (tmp_path / "o" / "report.json").is_file()
    code, _, err = run_cli(capsys, "render", tmp_path / "o", "--fps", "10")
    assert code == cli.EXIT_RENDER and err.strip().count("\n") == 0
    # a failed expectation outranks the missing video
    _fake_runner(monkeypatch, passed=False)
    code, _, _ = run_cli(capsys, "run", scenario_file(tmp_path), "--out", tmp_path / "p", "--video")
    assert code == cli.EXIT_EXPECTATION


def test_video_without_its_extra_exits_4_with_the_pip_line(tmp_path, capsys, monkeypatch):
    import importlib.util

    from stewart.cli import runs

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "imageio_ffmpeg"
                        else real(name, *a))
    _fake_runner(monkeypatch)
    code, _, err = run_cli(capsys, "run", scenario_file(tmp_path), "--out", tmp_path / "o", "--video")
    assert code == cli.EXIT_RENDER and "Traceback" not in err and "internal error" not in err
    assert err.count(runs.VIDEO_EXTRA) == 2  # said before the run and again at the end
    assert "pip install 'stewart-hydraulic[video]'" in err.strip().splitlines()[-1]
    assert (tmp_path / "o" / "report.json").is_file()
    code, _, err = run_cli(capsys, "render", tmp_path / "o")
    assert code == cli.EXIT_RENDER and runs.VIDEO_EXTRA in err and err.strip().count("\n") == 0


def test_version_and_shipped_docs(capsys):
    import stewart

    code, out, _ = run_cli(capsys, "--version")
    assert code == cli.EXIT_OK and out.strip() == f"stewart {stewart.__version__}"
    code, out, _ = run_cli(capsys, "docs")
    assert code == cli.EXIT_OK and "safety" in out and "scenarios" in out
    code, out, _ = run_cli(capsys, "docs", "safety")
    assert code == cli.EXIT_OK and out.startswith("# What is safe")
    code, _, err = run_cli(capsys, "docs", "nope")
    assert_bad_input(code, err, "nope", "safety")
    # the help names no file of the repository that an installed package lacks
    for argv in ([], ["run"], ["compare"], ["sweep"]):
        with pytest.raises(SystemExit):
            cli._parser().parse_args([*argv, "--help"])
        out, _ = capsys.readouterr()
        assert "docs/" not in out and "stewart docs" in out, (argv, out)


def test_render_needs_a_run_folder(tmp_path, capsys):
    code, _, err = run_cli(capsys, "render", tmp_path)
    assert_bad_input(code, err, "report.json")


# --------------------------------------------------------------------------------- scenarios
def test_scenarios_lists_descriptions(tmp_path, capsys):
    scenario_file(tmp_path, HOLD, "a_hold.toml")
    scenario_file(tmp_path, HOLD.replace("hold the home pose", "the second one"), "b_other.toml")
    code, out, _ = run_cli(capsys, "scenarios", "--dir", tmp_path)
    assert code == 0
    assert out.splitlines()[0].split() == ["a_hold", "hold", "the", "home", "pose"]
    assert "the second one" in out.splitlines()[1]
    scenario_file(tmp_path, "duration_s = -1\n", "c_broken.toml")
    code, out, _ = run_cli(capsys, "scenarios", "--dir", tmp_path)
    assert code == 2 and "c_broken" in out and "INVALID" in out and "the second one" in out


BUNDLED = sorted((REPO / "scenarios").glob("*.toml"))


def test_the_bundled_scenarios_are_there():
    from stewart.assets import bundled_scenarios

    assert len(BUNDLED) >= 10 and [p.name for p in bundled_scenarios()] == [p.name for p in BUNDLED]


@pytest.mark.parametrize("path", BUNDLED, ids=[p.stem for p in BUNDLED])
def test_bundled_scenarios_are_valid(path):
    from stewart.scenario.schema import load_scenario

    s = load_scenario(path)
    assert s.description and "\n" not in s.description
    assert s.expectations.limits


def test_bundled_scenario_by_name(tmp_path, capsys, monkeypatch):
    calls = _fake_runner(monkeypatch, passed=True)
    code, _, err = run_cli(capsys, "run", BUNDLED[0].stem, "--out", tmp_path / "o", "--quiet")
    assert code == cli.EXIT_OK, err
    assert calls[0][0] == "prepare" and (tmp_path / "o" / "report.json").is_file()


# --------------------------------------------------------------------------------- progress
class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_progress_bar(monkeypatch):
    monkeypatch.setattr(cli.common, "PROGRESS_DELAY_S", 0.0)
    tty = _Tty()
    bar = cli._Progress(enabled=True, stream=tty)
    bar.begin("demo")
    bar(5, 10)
    bar(10, 10)
    assert "demo" in tty.getvalue() and "50.0 %" in tty.getvalue() and tty.getvalue().endswith("\n")
    pipe = io.StringIO()  # not a terminal: quiet
    bar = cli._Progress(enabled=True, stream=pipe)
    bar(5, 10)
    bar(10, 10)
    assert pipe.getvalue() == ""
    quiet = _Tty()
    bar = cli._Progress(enabled=False, stream=quiet)
    bar(10, 10)
    assert quiet.getvalue() == ""


def test_progress_bar_waits_for_long_runs(monkeypatch):
    monkeypatch.setattr(cli.common, "PROGRESS_DELAY_S", 3600.0)
    tty = _Tty()
    bar = cli._Progress(enabled=True, stream=tty)
    bar(5, 10)
    bar(10, 10)
    assert tty.getvalue() == ""


# ------------------------------------------------------------------- user controller, real runs
USER_MODULE = '''
import numpy as np
from controllers.base import Controller


class Proportional(Controller):
    """u = k (x_ref - x), clipped to [-1, 1]."""

    name = "proportional"

    def __init__(self, n_channels, dt, plant=None, k=40.0):
        super().__init__(n_channels, dt)
        self.k = float(k)

    def update(self, t, x_ref, v_ref, a_ref, x, v, p1=None, p2=None):
        return np.clip(self.k * (np.asarray(x_ref) - np.asarray(x)), -1.0, 1.0)


class NotAController:
    pass
'''


@pytest.fixture
def user_module(tmp_path, monkeypatch):
    name = f"user_ctrl_{os.getpid()}_{abs(hash(str(tmp_path))) % 10**6}"
    (tmp_path / f"{name}.py").write_text(textwrap.dedent(USER_MODULE))
    monkeypatch.syspath_prepend(str(tmp_path))
    yield name
    sys.modules.pop(name, None)


def test_user_controller_is_resolved(tmp_path, capsys, monkeypatch, user_module):
    calls = _fake_runner(monkeypatch)
    code, _, err = run_cli(capsys, "run", scenario_file(tmp_path), "--out", tmp_path / "o",
                           "--controller", f"{user_module}:Proportional", "--quiet")
    assert code == 0, err
    assert ("controller", f"{user_module}:Proportional", {}) in calls
    code, _, err = run_cli(capsys, "run", scenario_file(tmp_path), "--out", tmp_path / "p",
                           "--controller", f"{user_module}:NotAController")
    assert_bad_input(code, err, "--controller", "NotAController")
    # and named in the file, with its parameters checked by name and type
    text = HOLD.replace('name = "pid"', f'name = "{user_module}:Proportional"').replace("u_max = 1.0", "k = 30.0")
    from stewart.scenario.schema import parse_scenario

    assert dict(parse_scenario(text).controller.params) == {"k": 30.0}
    code, _, err = run_cli(capsys, "run", scenario_file(tmp_path, text.replace("k = 30.0", 'k = "high"')))
    assert_bad_input(code, err, "[controller.params.k]")


def test_user_controller_real_run(tmp_path, capsys, user_module):
    """0.05 s of the real co-simulation under a user's controller; a zero limit must fail (exit 1)."""
    text = HOLD.replace("leg_max_error_m = 1e-2", "leg_max_error_m = 0.0\nclosure_error_max_m = 1.0")
    out_dir = tmp_path / "run"
    code, out, err = run_cli(capsys, "run", scenario_file(tmp_path, text), "--out", out_dir,
                             "--controller", f"{user_module}:Proportional")
    assert code == cli.EXIT_EXPECTATION, err + out
    report = json.loads((out_dir / "report.json").read_text())
    assert report["controller"] == f"{user_module}:Proportional" and report["status"] == "ok"
    assert report["passed"] is False
    failed = [e["metric"] for e in report["expectations"] if not e["passed"]]
    assert failed == ["leg_max_error_m"] and "expectation failed: leg_max_error_m" in out
    assert report["duration_s"] == pytest.approx(0.05, abs=1.5e-3)


def test_unreachable_pose_exit_2(tmp_path, capsys):
    """The runner's prepare checks the poses against the strokes before simulating."""
    text = HOLD.replace("z = [[0.001, 1.0, 0.0]]", "z = [[0.6, 1.0, 0.0]]").replace("0.05", "0.3")
    out_dir = tmp_path / "o"
    code, _, err = run_cli(capsys, "run", scenario_file(tmp_path, text), "--out", out_dir)
    assert_bad_input(code, err, "[trajectory]", "leg")
    assert not out_dir.exists()


def test_control_period_against_the_model_timestep(tmp_path, capsys):
    text = HOLD.replace("physics_dt_s = 5e-4\n", "").replace("control_dt_s = 1e-3", "control_dt_s = 7e-4")
    code, _, err = run_cli(capsys, "run", scenario_file(tmp_path, text), "--out", tmp_path / "o")
    assert_bad_input(code, err, "[control_dt_s]", "multiple")


def test_real_run_passes_and_writes_the_report(tmp_path, capsys):
    """0.05 s of the co-simulation with generous limits: exit 0 and a report that says so."""
    text = HOLD.replace("leg_max_error_m = 1e-2", "leg_max_error_m = 1e-2\nclosure_error_max_m = 1e-2")
    out_dir = tmp_path / "run"
    code, out, err = run_cli(capsys, "run", scenario_file(tmp_path, text), "--out", out_dir, "--seed", "4")
    assert code == cli.EXIT_OK, err + out
    report = json.loads((out_dir / "report.json").read_text())
    assert report["passed"] is True and report["status"] == "ok" and report["seed"] == 4
    assert report["controller"] == "pid" and len(report["expectations"]) == 2
    assert (out_dir / "scenario.toml").read_text() == text
    assert f"report: {out_dir / 'report.md'}" in out


def test_real_single_channel_run(tmp_path, capsys):
    text = textwrap.dedent("""\
        kind = "single_channel"
        duration_s = 0.2
        control_dt_s = 1e-4
        [single_channel]
        cases = ["nominal", { name = "light", gain_scale = 1.2 }]
        controllers = ["pid"]
        [expectations]
        leg_max_error_m = 0.0
        """)
    out_dir = tmp_path / "sc"
    code, out, err = run_cli(capsys, "run", scenario_file(tmp_path, text), "--out", out_dir)
    assert code == cli.EXIT_EXPECTATION, err + out
    report = json.loads((out_dir / "report.json").read_text())
    assert [r["name"] for r in report["runs"]] == ["pid/nominal", "pid/light"]
    assert report["control_dt_s"] == pytest.approx(1e-4)


def test_run_imports_no_study_package(tmp_path):
    """`stewart run` loads neither Dask, Optuna nor pyarrow (sweeps and tuning only), nor matplotlib
    with --no-figures (the figures are drawn in worker processes, or in-process only when asked)."""
    code = ("import sys; from stewart.cli import main; "
            f"code = main(['run', 'heave_sine', '--duration', '0.01', '--no-figures', '--quiet', '--out', r'{tmp_path / 'o'}']); "
            "print(code, *sorted(m for m in ('dask', 'distributed', 'optuna', 'pyarrow', 'matplotlib') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["0"], out
