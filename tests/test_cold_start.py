"""A run on a cold numba cache (stewart.sim.cold_start): the loop it takes, the same results either
way, the budget after which it compiles, the check of numba's cache, the helper that compiles the
shared pieces, and when the console script starts the helper and the background warm-up."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
import textwrap
import types

import numpy as np
import pytest
from conftest import scenario_path
from test_fast_loop import ARRAYS, NanAfter, _run

from stewart.core.errors import SimulationError
from stewart.scenario.plan import prepare
from stewart.scenario.runner import run_prepared
from stewart.scenario.schema import load_scenario
from stewart.sim import cold_start, fast_loop
from stewart.sim import loop as loop_module
from stewart.sim.loop import simulate


@pytest.fixture(scope="module")
def plan():
    return prepare(load_scenario(scenario_path("heave_sine")).with_overrides(duration_s=0.3), ["afsmc", "pid"])


@pytest.fixture()
def cold(monkeypatch):
    """Every segment looks uncompiled and absent from numba's cache; records which loop ran."""
    monkeypatch.setattr(cold_start, "is_ready", lambda dispatcher, args: False)
    monkeypatch.setattr(cold_start, "_SPENT", {})
    monkeypatch.delenv("STEWART_COLD_BUDGET_STEPS", raising=False)
    ran = []
    reference, fast = loop_module._reference_rows, fast_loop.run_rows
    monkeypatch.setattr(loop_module, "_reference_rows", lambda *a: ran.append("reference") or reference(*a))
    monkeypatch.setattr(fast_loop, "run_rows", lambda *a: ran.append("fast") or fast(*a))
    return ran


@pytest.mark.parametrize("controller", ["afsmc", "pid"])
def test_a_cold_segment_runs_the_reference_loop_with_the_same_results(plan, cold, controller):
    warm_result = _run(plan, controller, "fast")
    cold_result = _run(plan, controller, "auto")
    assert cold == ["fast", "reference"]
    # the series of the two loops, bit for bit: one process, and the reference loop calls the same
    # compiled hydraulics, recorder and controller kernels and MuJoCo as the compiled loop ...
    assert_bit_equal(cold_result, warm_result)
    # ... and what the report says of them: the runner's metrics and verdict
    cold_outcome = run_prepared(plan, [controller])
    warm_outcome = run_prepared(plan, [controller], loop="fast")
    assert cold[2:] == ["reference", "fast"]
    a, b = (dict(o.runs[0].judgement) for o in (cold_outcome, warm_outcome))
    for timing in ("wall_time_s", "real_time_factor"):  # how long it took is all that differs
        a.pop(timing), b.pop(timing)
    assert a["passed"] == b["passed"] and _close(a, b)


def assert_bit_equal(a, b):
    assert a.status == b.status and a.error == b.error and len(a.t) == len(b.t)
    for key in ARRAYS:
        x, y = getattr(a, key), getattr(b, key)
        assert (x is None) == (y is None), key
        if x is not None:
            np.testing.assert_array_equal(x, y, err_msg=key)
    assert a.estimates.keys() == b.estimates.keys()
    for key in a.estimates:
        np.testing.assert_array_equal(a.estimates[key], b.estimates[key], err_msg=key)


def _close(a, b) -> bool:
    """Metrics of bit-equal series: equal (NaN where both are NaN)."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (a != a and b != b)
    return a == b


@pytest.mark.slow
def test_a_really_cold_cache_runs_the_reference_loop_bit_for_bit(tmp_path):
    # No stand-in: an empty numba cache (NUMBA_CACHE_DIR) in a fresh process.
    env = {**__import__("os").environ, "NUMBA_CACHE_DIR": str(tmp_path), "STEWART_CACHE_DIR": str(tmp_path),
           "STEWART_NO_WARMUP": "1"}
    env.pop("STEWART_COLD_BUDGET_STEPS", None)
    code = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(__import__("pathlib").Path(__file__).parent)!r})
        from test_cold_start import assert_bit_equal
        from test_fast_loop import _run
        from stewart.scenario.plan import prepare
        from stewart.scenario.schema import load_scenario
        from stewart.sim import cold_start
        plan = prepare(load_scenario({str(scenario_path("heave_sine"))!r}).with_overrides(duration_s=0.2), ["pid"])
        cold = _run(plan, "pid", "auto")
        steps = cold_start.reference_steps()
        assert_bit_equal(_run(plan, "pid", "fast"), cold)
        print(steps, len(cold.t))
    """)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-3000:]
    steps, rows = map(int, out.stdout.split())
    assert rows > 0 and steps >= rows  # the cold run took the reference loop, every row of it


def test_the_budget_then_compiles(plan, cold, monkeypatch):
    substeps = round(plan.control_dt_s / plan.platform.model.opt.timestep)
    steps = len(plan.references.t) * substeps  # the physics steps of one run
    monkeypatch.setenv("STEWART_COLD_BUDGET_STEPS", str(2 * steps))
    for _ in range(3):
        _run(plan, "pid", "auto")
    assert cold == ["reference", "reference", "fast"]  # 2 runs fit the budget, the third compiles
    monkeypatch.setenv("STEWART_COLD_BUDGET_STEPS", "0")  # the behaviour before the rule
    _run(plan, "smc", "auto")
    assert cold[-1] == "fast"


def test_choose_compiled_counts_per_segment(monkeypatch):
    monkeypatch.setattr(cold_start, "is_ready", lambda dispatcher, args: False)
    monkeypatch.setattr(cold_start, "_SPENT", {})
    monkeypatch.setenv("STEWART_COLD_BUDGET_STEPS", "5000")
    r = types.SimpleNamespace(n_rows=600, substeps=2, controller=None)  # 1200 physics steps a run
    seg_a, seg_b = object(), object()
    assert [cold_start.choose_compiled(seg_a, (), r) for _ in range(4)] == [False] * 4  # 4800 steps
    assert cold_start.choose_compiled(seg_a, (), r) is True  # 6000 > 5000: compile
    assert cold_start.choose_compiled(seg_b, (), r) is False  # another segment, its own budget
    assert cold_start.choose_compiled(seg_b, (), r, forced=True) is True  # loop="fast"
    assert cold_start.reference_steps() == 1200 * 5
    monkeypatch.setenv("STEWART_COLD_BUDGET_STEPS", "not a number")
    assert cold_start.budget_steps() == cold_start.DEFAULT_BUDGET_STEPS


def test_is_ready_reads_numbas_own_cache(tmp_path):
    # a cached function in a module of its own: numba keeps its cache in __pycache__ beside it
    (tmp_path / "cold_probe.py").write_text(textwrap.dedent("""
        from numba import njit

        @njit(cache=True)
        def plus_one(x):
            return x + 1.0
    """))
    code = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(tmp_path)!r})
        from cold_probe import plus_one
        from stewart.sim.cold_start import is_ready
        before = is_ready(plus_one, (1.0,))
        plus_one(1.0)
        print(before, is_ready(plus_one, (1.0,)), is_ready(plus_one, (1,)))
    """)
    first = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert first.stdout.split() == ["False", "True", "False"]  # compiled now; not for an int
    second = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert second.stdout.split()[0] == "True"  # another process finds it in the cache


def test_a_failed_run_keeps_exactly_its_recorded_rows(plan, cold):
    # The recorder's buffers are not NaN-filled: what leaves a failed run is the rows it recorded.
    import mujoco

    from stewart.physics.hydraulics import HydraulicLegs

    data = mujoco.MjData(plan.platform.model)
    plan.platform.assemble(data, plan.references.pose[0])
    legs = HydraulicLegs(plan.scenario.hydraulics, 6)
    bias = legs.set_hold(data.qpos[plan.platform.slide_qpos_adr], plan.hold_forces_n)
    partial = {}
    for loop in ("auto", "fast"):  # cold: the reference loop; then the compiled one
        with pytest.raises(SimulationError) as exc:
            simulate(plan.platform, plan.trajectory, NanAfter(6, plan.control_dt_s, bias),
                     duration_s=plan.scenario.duration_s, control_dt_s=plan.control_dt_s,
                     references=plan.references, hold_forces_n=plan.hold_forces_n, loop=loop)
        partial[loop] = exc.value.partial
    assert cold == ["reference", "fast"]
    for result in partial.values():
        assert len(result.t) == 49  # the NaN command of row 49 is not kept, rows 0-48 are
        for key in ("pos", "vel", "u", "spool", "p1", "p2", "force", "pose", "qpos", "qvel",
                    "closure_error", "supply_pressure", "return_pressure", "cavitation_volume"):
            assert getattr(result, key).shape[0] == 49 and np.isfinite(getattr(result, key)).all(), key
    assert_bit_equal(partial["fast"], partial["auto"])


def test_precompile_compute_leaves_the_controller_untouched(plan, monkeypatch):
    monkeypatch.setattr(cold_start, "_HELPER", [types.SimpleNamespace(poll=lambda: 0)])  # a helper, done
    ctrl = plan.controller("afsmc", plan.controller_params("afsmc"))
    ctrl.reset()
    before = copy.deepcopy(vars(ctrl))
    called = []
    compute = type(ctrl).compute
    monkeypatch.setattr(type(ctrl), "compute", lambda self, *a, **k: called.append(self) or compute(self, *a, **k))
    r = types.SimpleNamespace(controller=ctrl, refs=plan.references, t=plan.references.t,
                              legs=types.SimpleNamespace(state=np.zeros((6, 4))))
    cold_start.precompile_compute(r)
    assert len(called) == 1 and called[0] is not ctrl  # one update, of a copy
    after = vars(ctrl)
    assert before.keys() == after.keys()
    for key, value in before.items():
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(after[key], value, err_msg=key)
    monkeypatch.setattr(cold_start, "_HELPER", [])
    cold_start.precompile_compute(r)  # no helper: nothing to overlap, nothing done
    assert len(called) == 1


def test_the_recorder_row_is_compiled_by_whichever_side_claims_it_first(plan, monkeypatch, tmp_path):
    """Helper and run both compiling the recorder row cost the first run ~1.3 s: one claim each,
    the first wins; the helper's claim is released when it ends."""
    from stewart.sim import compile_cache

    monkeypatch.setattr(compile_cache, "cache_dir", lambda: tmp_path)
    compiled = []
    monkeypatch.setattr(cold_start, "compile_recorder", lambda legs: compiled.append(legs))
    ctrl = plan.controller("pid", plan.controller_params("pid"))
    r = types.SimpleNamespace(controller=ctrl, refs=plan.references, t=plan.references.t, legs="legs of the run")
    helper = types.SimpleNamespace(pid=4242, poll=lambda: None)  # a helper, still compiling
    monkeypatch.setattr(cold_start, "_HELPER", [helper])
    assert cold_start.claim_recorder(4242)  # the helper got to it first
    cold_start.precompile_compute(r)
    assert compiled == []  # the run leaves it to the helper
    assert cold_start.claim_recorder(4243)  # another helper's claim is its own
    cold_start._release_claim(4242)
    cold_start.precompile_compute(r)
    assert compiled == ["legs of the run"]  # first to claim now: the run compiles it
    monkeypatch.setattr(cold_start.os, "getpid", lambda: 4242)
    compiled.clear()
    cold_start.compile_pieces(helper=True)  # the helper after the hydraulics: claimed by the run
    assert compiled == []
    cold_start.compile_pieces()  # `stewart warmup`: no claim asked
    assert len(compiled) == 1
    helper.poll = lambda: 0  # the helper ends: its claim goes
    cold_start.await_helper()
    assert not (tmp_path / "recorder-claim-4242").exists() and cold_start._HELPER == []


@pytest.mark.slow
@pytest.mark.parametrize("scenario, kernel", [("heave_sine", "_advance_plain_from_joints"),
                                              ("valve_overlap", "_advance_from_joints")])
def test_the_helper_compiles_what_the_reference_loop_calls(tmp_path, scenario, kernel):
    # The helper's argument types must be the loop's, and its legs' kernel the plant's: otherwise
    # the run compiles them again.
    env = {**__import__("os").environ, "NUMBA_CACHE_DIR": str(tmp_path), "STEWART_CACHE_DIR": str(tmp_path)}
    plant = cold_start.plant_kind(scenario_path(scenario))
    subprocess.run([sys.executable, "-m", "stewart.sim.cold_start", plant], env=env, check=True)
    marker = json.loads((tmp_path / "fast_loop" / "pieces.json").read_text())
    assert marker["plants"] == [plant]
    code = textwrap.dedent(f"""
        from stewart.scenario.plan import prepare
        from stewart.scenario.runner import run_prepared
        from stewart.scenario.schema import load_scenario
        from stewart.physics import hydraulic_kernel
        from stewart.sim import recorder
        plan = prepare(load_scenario({str(scenario_path(scenario))!r}).with_overrides(duration_s=0.05), ["pid"])
        run_prepared(plan, ["pid"], loop="reference")
        for f in (recorder._record_row, recorder._record_sensors, hydraulic_kernel.{kernel}):
            print(sum(f.stats.cache_misses.values()), sum(f.stats.cache_hits.values()))
    """)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["0", "1"] * 3  # no miss: loaded from the helper's cache


def test_the_helper_is_told_the_plant_by_a_peek_at_the_scenario_file(tmp_path):
    assert cold_start.plant_kind(scenario_path("heave_sine")) == "plain"
    assert cold_start.plant_kind(scenario_path("valve_overlap")) == "options"  # [valve]
    assert cold_start.plant_kind(scenario_path("aerated_oil")) == "options"  # [oil]
    hose = tmp_path / "hose.toml"
    hose.write_text('name = "h"\n[hose]\nlength_m = 2.0\n[valve]\nlap_fraction = 0.01\n')
    assert cold_start.plant_kind(hose) == "hose"
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")  # the run reports it; the helper guesses the default plant
    assert cold_start.plant_kind(bad) == "plain" and cold_start.plant_kind(tmp_path / "none.toml") == "plain"
    for plant in cold_start.PLANTS:
        legs = cold_start._legs_of(plant)
        assert (type(legs).__name__ == "HoseLegs") == (plant == "hose")
        assert legs._plain == (plant != "options")


def test_the_pieces_marker_collects_the_plants_of_these_sources(monkeypatch, tmp_path):
    from stewart.sim import compile_cache

    monkeypatch.setattr(compile_cache, "cache_dir", lambda: tmp_path)
    assert not cold_start.pieces_ready("plain")
    cold_start.mark_pieces(["plain"])
    cold_start.mark_pieces(["options"])
    assert cold_start.pieces_ready("plain") and cold_start.pieces_ready("options")
    assert not cold_start.pieces_ready("hose")
    compile_cache.write_marker("pieces.json", {"key": "other sources", "plants": ["hose"]})
    assert not cold_start.pieces_ready("hose")
    cold_start.mark_pieces(["plain"])  # another version's plants are not kept
    assert compile_cache.read_marker("pieces.json")["plants"] == ["plain"]


# ------------------------------------------------------------------ the console script's choices
@pytest.fixture()
def console(monkeypatch):
    """The console script with a stand-in main() that reads its input as a command does (and so
    asks for the helper, common.start_compile_helper); records what starts."""
    import stewart.cli as cli
    from stewart.cli import common

    calls = []

    def main(argv):
        calls.append(("main", argv[0] if argv else None))
        common.start_compile_helper()  # what _load / cmd_sweep do once the input is checked
        return 0

    monkeypatch.setattr(cli, "main", main)
    _record_starts(monkeypatch, calls)
    return cli, calls


def _record_starts(monkeypatch, calls):
    from stewart.scenario import warmup

    monkeypatch.setattr(cold_start, "start_helper", lambda plant="plain": calls.append(("helper",)) or True)
    monkeypatch.setattr(cold_start, "stop_helper", lambda: calls.append(("stop",)))
    monkeypatch.setattr(warmup, "start_in_background", lambda: calls.append(("warmup",)) or False)
    monkeypatch.delenv("STEWART_WARMUP", raising=False)


def _tty(monkeypatch, stdout: bool, stderr: bool):
    monkeypatch.setattr(sys, "stdout", types.SimpleNamespace(isatty=lambda: stdout, write=sys.stdout.write,
                                                            flush=sys.stdout.flush))
    monkeypatch.setattr(sys, "stderr", types.SimpleNamespace(isatty=lambda: stderr, write=sys.stderr.write,
                                                            flush=sys.stderr.flush))


@pytest.mark.parametrize("argv", [["docs"], ["docs", "safety"], ["scenarios"], ["sweeps"], ["--version"],
                                  ["--help"], ["render", "runs/x"], ["warmup"], []])
def test_commands_that_simulate_nothing_start_nothing(console, monkeypatch, argv):
    cli, calls = console
    _tty(monkeypatch, True, True)
    assert cli.console_main(argv) == 0
    assert ("helper",) not in calls and ("warmup",) not in calls


@pytest.mark.parametrize("argv", [["--version"], ["docs", "safety"], ["scenarios"]])
def test_the_real_commands_that_simulate_nothing_start_nothing(monkeypatch, capsys, argv):
    import stewart.cli as cli

    calls = []
    _record_starts(monkeypatch, calls)
    _tty(monkeypatch, True, True)
    assert cli.console_main(argv) == 0
    assert capsys.readouterr().out.strip()  # it did its work ...
    assert ("helper",) not in calls and ("warmup",) not in calls  # ... and started nothing


def test_bad_input_starts_no_warmup_and_a_missing_scenario_no_helper(monkeypatch, capsys, tmp_path):
    import stewart.cli as cli

    calls = []
    _record_starts(monkeypatch, calls)
    _tty(monkeypatch, True, True)
    assert cli.console_main(["run", str(tmp_path / "no_such.toml")]) == cli.EXIT_BAD_INPUT
    assert ("helper",) not in calls and ("warmup",) not in calls  # no file, no helper
    # a file that is found starts the helper before it is read (the reading imports the
    # simulator): a bad one ends it with the command, and no warm-up follows the error
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nduration_s = "long"\n')
    assert cli.console_main(["run", str(bad)]) == cli.EXIT_BAD_INPUT
    assert calls == [("stop",), ("helper",), ("stop",)]
    # a valid scenario with a bad option found after it is read: the same
    (tmp_path / "file").write_text("")
    code = cli.console_main(["run", "heave_sine", "--out", str(tmp_path / "file"), "--no-figures"])
    assert code == cli.EXIT_BAD_INPUT
    assert calls == [("stop",), ("helper",), ("stop",), ("helper",), ("stop",)]
    assert "stewart: error:" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["run", "compare", "sweep", "tune", "freqresp"])
def test_a_simulating_command_at_a_terminal_starts_the_warmup(console, monkeypatch, command):
    cli, calls = console
    _tty(monkeypatch, True, True)
    cli.console_main([command, "heave_sine"])
    assert calls == [("main", command), ("helper",), ("stop",), ("warmup",)]


@pytest.mark.parametrize("stdout, stderr", [(False, True), (True, False), (False, False)])
def test_no_background_warmup_in_pipes_and_ci_unless_asked(console, monkeypatch, stdout, stderr):
    cli, calls = console
    _tty(monkeypatch, stdout, stderr)
    cli.console_main(["run", "heave_sine"])
    assert ("warmup",) not in calls
    assert calls[:3] == [("main", "run"), ("helper",), ("stop",)]  # the helper ends with the command
    monkeypatch.setenv("STEWART_WARMUP", "1")
    cli.console_main(["run", "heave_sine"])
    assert calls[-1] == ("warmup",)


def test_no_warmup_after_bad_input_or_an_interrupt(console, monkeypatch):
    cli, calls = console
    _tty(monkeypatch, True, True)
    for code in (cli.EXIT_BAD_INPUT, cli.EXIT_INTERNAL, cli.EXIT_INTERRUPTED, cli.EXIT_TERMINATED):
        monkeypatch.setattr(cli, "main", lambda argv, code=code: code)
        assert cli.console_main(["run", "heave_sine"]) == code
    assert ("warmup",) not in calls


def test_the_library_entry_point_starts_no_helper(monkeypatch):
    from stewart.cli import common

    calls = []
    _record_starts(monkeypatch, calls)
    common.start_compile_helper()  # main() called from Python (tests, notebooks): not asked for
    assert calls == []


def test_the_helper_is_not_started_when_turned_off_or_current(monkeypatch, tmp_path):
    from stewart.sim import compile_cache

    started = []
    monkeypatch.setattr(cold_start.subprocess, "Popen", lambda *a, **k: started.append(a[0]) or types.SimpleNamespace(
        pid=4242, poll=lambda: 0))
    monkeypatch.setattr(compile_cache, "cache_dir", lambda: tmp_path)
    monkeypatch.setattr(cold_start, "_HELPER", [])
    monkeypatch.setattr(cold_start, "_cores", lambda: 2)
    monkeypatch.setenv("STEWART_NO_WARMUP", "1")
    assert not cold_start.start_helper()
    monkeypatch.delenv("STEWART_NO_WARMUP")
    monkeypatch.setattr(cold_start, "_cores", lambda: 1)
    assert not cold_start.start_helper()  # no second core
    monkeypatch.setattr(cold_start, "_cores", lambda: 2)
    assert cold_start.start_helper() and started[0][1:] == ["-m", "stewart.sim.cold_start", "plain"]
    cold_start.await_helper()
    assert cold_start._HELPER == []
    compile_cache.write_marker("pieces.json", {"key": compile_cache.cache_key(), "plants": ["plain"]})
    assert not cold_start.start_helper() and len(started) == 1  # the pieces are cached
    assert cold_start.start_helper("options") and started[1][1:] == ["-m", "stewart.sim.cold_start", "options"]
    cold_start.await_helper()
