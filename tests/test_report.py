import dataclasses
import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import stewart.output.report as report_mod
from stewart.core.errors import ConfigError
from stewart.output.report import (
    RunRecord,
    default_run_dir,
    load_report,
    load_timeseries,
    recompute_metrics,
    write_report,
)
from stewart.sim.result import SimulationResult


def _platform_result(seed, n=300, *, status="ok", error=None, gain=1.0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    ref = 0.2 + 0.01 * np.sin(2 * np.pi * 0.5 * t)[:, None] * np.ones(6)
    pos = ref + gain * 1e-3 * np.exp(-t / 0.5)[:, None] * rng.normal(size=6) + 1e-5 * rng.normal(size=(n, 6))
    u = np.clip(rng.normal(scale=0.6, size=(n, 6)), -1, 1)
    rv = np.c_[0.01 * np.sin(t), 0.02 * np.cos(t), np.zeros(n)]
    q_ref = np.roll(Rotation.from_rotvec(rv).as_quat(), 1, axis=1)
    q = np.roll((Rotation.from_rotvec(rv) * Rotation.from_rotvec([1e-3 * gain, 0, 0])).as_quat(), 1, axis=1)
    p_ref = np.c_[np.zeros(n), np.zeros(n), 1.0 + 0.01 * t]
    return SimulationResult(
        t=t, ref=ref, ref_vel=np.gradient(ref, t, axis=0), pos=pos, vel=np.gradient(pos, t, axis=0), u=u,
        physics_dt=1e-4, control_dt=1e-2, controller="afsmc", status=status, error=error,
        p1=8e6 + 1e5 * rng.normal(size=(n, 6)), p2=6e6 * np.ones((n, 6)), force=2e3 * np.ones((n, 6)),
        pose_ref=np.c_[p_ref, q_ref], pose=np.c_[p_ref + 2e-4 * gain, q],
        qpos=rng.normal(size=(n, 9)), closure_error=1e-7 * rng.normal(size=n),
        estimates={"f_hat": rng.normal(size=(n, 6)), "g_hat": np.ones((n, 6))}, wall_time_s=1.5,
    )


def _channel_result(n=200, *, kind="afsmc", gain=1.0):
    t = np.arange(n) * 0.005
    ref = (0.01 * np.sin(2 * np.pi * t))[:, None]
    pos = ref + gain * 2e-3 * np.exp(-t / 0.1)[:, None]
    z = np.zeros((n, 1))
    est = {}
    if kind == "afsmc":
        est = {"f_true": -np.sin(t)[:, None], "f_hat": -0.9 * np.sin(t)[:, None],
               "g_true": 5 * np.ones((n, 1)), "g_hat": 4.8 * np.ones((n, 1)), "h_hat": z + 0.1}
    return SimulationResult(t=t, ref=ref, ref_vel=z, pos=pos, vel=z, u=np.sin(40 * t)[:, None],
                            physics_dt=1e-3, control_dt=5e-3, controller=kind, estimates=est, wall_time_s=0.01)


def _check_same(a, b):
    """Every number of metrics dict a equals b (None where b is None)."""
    if isinstance(b, dict):
        assert set(a) == set(b)
        for k in b:
            _check_same(a[k], b[k])
    elif isinstance(b, list):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _check_same(x, y)
    elif isinstance(b, float):
        assert a == pytest.approx(b, rel=1e-12, abs=0)
    else:
        assert a == b


def test_multi_run_report_matches_recomputed_metrics(tmp_path):
    runs = [RunRecord("afsmc/nominal", "afsmc", _platform_result(1), case="nominal", params={"lam": np.float64(3)}),
            RunRecord("pid/nominal", "pid", _platform_result(2, gain=4.0), case="nominal")]
    out = write_report(tmp_path / "r1", scenario_name="demo", description="two controllers", runs=runs, seed=7,
                       expectations={"leg_rms_error_max_m": 1.0, "position_max_m": 1e-9},
                       t_start_s=0.5, band_m=1e-3, scenario_text="name = 'demo'\n",
                       model_info={"scene": "models/scene.xml"}, figures=False)
    rep = load_report(out)
    assert rep["schema"] == "stewart.report/1" and rep["controller"] == "afsmc" and rep["seed"] == 7
    assert rep["real_time_factor"] == pytest.approx(2.99 / 1.5)
    assert [c["name"] for c in rep["channels"]] == [f"leg{k}" for k in range(1, 7)]
    assert [r["name"] for r in rep["runs"]] == ["afsmc/nominal", "pid/nominal"]
    assert rep["model"] == {"scene": "models/scene.xml"}
    assert rep["runs"][0]["params"] == {"lam": 3.0}
    assert (out / "scenario.toml").read_text() == "name = 'demo'\n"
    # expectations: RMS passes, the impossible pose limit fails -> report not passed
    assert [e["passed"] for e in rep["expectations"]] == [True, False] and rep["passed"] is False
    re = recompute_metrics(out)
    _check_same(rep["channels"], re["primary"]["channels"])
    _check_same(rep["pose"], re["primary"]["pose"])
    for r in rep["runs"]:
        got = re["runs"][r["name"]]
        _check_same(r["channels"], got["channels"])
        _check_same(r["pose"], got["pose"])
        assert r["closure_error_max_m"] == pytest.approx(got["closure_error_max_m"])
    # the pid run has larger errors: the comparison is meaningful
    assert rep["runs"][1]["pose"]["position_max_m"] > rep["runs"][0]["pose"]["position_max_m"]
    # arrays round-trip, prefixed per run and unprefixed for the primary
    ts = load_timeseries(out)
    np.testing.assert_array_equal(ts["pid/nominal"].pos, runs[1].result.pos)
    np.testing.assert_array_equal(ts["afsmc/nominal"].estimates["f_hat"], runs[0].result.estimates["f_hat"])
    with np.load(out / "timeseries.npz") as d:
        np.testing.assert_array_equal(d["pos"], runs[0].result.pos)
        np.testing.assert_array_equal(d["pid/nominal/qpos"], runs[1].result.qpos)
    assert SimulationResult.load_npz(out / "timeseries.npz").controller == "afsmc"  # plain loader reads the primary
    # metrics in the file agree with an independent computation of one number
    e = runs[0].result.error_m[runs[0].result.t >= 0.5, 2]
    assert rep["channels"][2]["rms_error_m"] == pytest.approx(math.sqrt(np.mean(e**2)))


def test_no_overwrite_without_flag(tmp_path):
    runs = [RunRecord("afsmc", "afsmc", _channel_result())]
    out = write_report(tmp_path / "r", scenario_name="s", description="", runs=runs, t_start_s=0, band_m=1e-3,
                       figures=False)
    before = (out / "report.json").read_text()
    with pytest.raises(ConfigError, match="overwrite"):
        write_report(out, scenario_name="s2", description="", runs=runs, t_start_s=0, band_m=1e-3, figures=False)
    assert (out / "report.json").read_text() == before
    write_report(out, scenario_name="s2", description="", runs=runs, t_start_s=0, band_m=1e-3,
                 overwrite=True, figures=False)
    assert load_report(out)["scenario"] == "s2"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r"]  # no leftovers of the swap


def test_exception_mid_write_leaves_nothing(tmp_path, monkeypatch):
    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(report_mod, "_markdown", boom)  # after npz and report.json are in the temp folder
    runs = [RunRecord("afsmc", "afsmc", _channel_result())]
    with pytest.raises(RuntimeError, match="disk full"):
        write_report(tmp_path / "r", scenario_name="s", description="", runs=runs, t_start_s=0, band_m=1e-3,
                     figures=False)
    assert list(tmp_path.iterdir()) == []
    # with overwrite, a failure keeps the old report intact
    monkeypatch.undo()
    write_report(tmp_path / "r", scenario_name="old", description="", runs=runs, t_start_s=0, band_m=1e-3,
                 figures=False)
    monkeypatch.setattr(report_mod, "_markdown", boom)
    with pytest.raises(RuntimeError):
        write_report(tmp_path / "r", scenario_name="new", description="", runs=runs, t_start_s=0, band_m=1e-3,
                     overwrite=True, figures=False)
    assert load_report(tmp_path / "r")["scenario"] == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["r"]


def test_failed_run_is_written_and_never_passes(tmp_path):
    res = _platform_result(3, status="failed", error="non-finite state at t = 1.2 s").truncated(120)
    out = write_report(tmp_path / "f", scenario_name="s", description="", runs=[RunRecord("afsmc", "afsmc", res)],
                       expectations={"leg_rms_error_max_m": 10.0}, t_start_s=0.0, band_m=1e-3, figures=False)
    rep = load_report(out)
    assert rep["status"] == "failed" and rep["error"] == "non-finite state at t = 1.2 s"
    assert rep["expectations"][0]["passed"] is True  # the metric itself is fine
    assert rep["passed"] is False and rep["runs"][0]["passed"] is False and rep["failed_runs"] == ["afsmc"]
    md = (out / "report.md").read_text()
    assert "failed" in md and "NOT PASSED" in md
    assert len(load_timeseries(out)["afsmc"].t) == 120
    # a failure with a window beyond the recorded data: metrics are null, still valid JSON
    out2 = write_report(tmp_path / "f2", scenario_name="s", description="", runs=[RunRecord("afsmc", "afsmc", res)],
                        expectations={"leg_rms_error_max_m": 10.0}, t_start_s=50.0, band_m=1e-3, figures=False)
    rep2 = json.loads((out2 / "report.json").read_text())
    assert rep2["channels"][0]["rms_error_m"] is None and rep2["expectations"][0]["passed"] is False


def test_bad_inputs(tmp_path):
    r = _channel_result()
    kw = dict(scenario_name="s", description="", t_start_s=0, band_m=1e-3, figures=False)
    with pytest.raises(ConfigError, match="twice"):
        write_report(tmp_path / "a", runs=[RunRecord("x", "pid", r), RunRecord("x", "pid", r)], **kw)
    with pytest.raises(ConfigError, match="run name"):
        write_report(tmp_path / "a", runs=[RunRecord("a b", "pid", r)], **kw)
    with pytest.raises(ConfigError, match="unknown expectation"):
        write_report(tmp_path / "a", runs=[RunRecord("x", "pid", r)], expectations={"nope": 1.0}, **kw)
    assert list(tmp_path.iterdir()) == []


def test_default_run_dir_is_unique(tmp_path):
    a = default_run_dir("paper fig 4", root=tmp_path)
    assert a.parent == tmp_path and a.name.startswith("paper_fig_4-") and not a.exists()
    a.mkdir()
    b = default_run_dir("paper fig 4", root=tmp_path)
    assert b != a and not b.exists()


def test_single_channel_figures_and_markdown(tmp_path):
    runs = [RunRecord("afsmc/nominal", "afsmc", _channel_result(), case="nominal"),
            RunRecord("pid/nominal", "pid", _channel_result(kind="pid", gain=3.0), case="nominal")]
    out = write_report(tmp_path / "p", scenario_name="paper", description="single channel", runs=runs,
                       expectations={"leg_rms_error_max_m": 1e-2}, t_start_s=0.1, band_m=1e-4, detail_figures=True)
    rep = load_report(out)
    assert rep["channels"][0]["name"] == "channel1" and rep["pose"] is None
    figs = rep["files"]["figures"]
    assert rep["files"]["figures_complete"] is True
    stems = {p.split("/")[-1] for v in figs.values() for p in v}
    for need in ["afsmc_nominal__overview.png", "pid_nominal__overview.png", "comparison_overview.png",
                 "afsmc_nominal__tracking.png", "afsmc_nominal__error.png", "pid_nominal__tracking.png",
                 "pid_nominal__error.png", "afsmc_nominal__estimate_f.png", "afsmc_nominal__estimate_g.png",
                 "afsmc_nominal__estimate_h.png", "comparison_error.png"]:
        assert need in stems
    assert figs["comparison"][0] == "figures/comparison_overview.png"  # the page read first
    assert figs["afsmc/nominal"][0] == "figures/afsmc_nominal__overview.png"
    md = (out / "report.md").read_text()
    for v in figs.values():
        for rel in v:
            png = (out / rel).read_bytes()
            assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000
            assert f"]({rel})" in md
    assert "| channel1 |" in md and "| leg_rms_error_max_m |" in md
    assert not list((out / "figures").glob(".*"))  # no temporary file left


def test_platform_figures(tmp_path):
    # the second run without hydraulic arrays keeps the test short (PNG writing dominates)
    pid = dataclasses.replace(_platform_result(2, n=150), p1=None, p2=None, force=None, estimates={})
    runs = [RunRecord("afsmc", "afsmc", _platform_result(1, n=150)), RunRecord("pid", "pid", pid)]
    out = write_report(tmp_path / "d", scenario_name="platform", description="", runs=runs, t_start_s=0.5,
                       band_m=1e-3, detail_figures=True)
    figs = load_report(out)["files"]["figures"]
    names = {p.split("/")[-1] for p in figs["afsmc"]}
    assert {"afsmc__overview.png", "afsmc__pose.png", "afsmc__pressures.png", "afsmc__forces.png",
            "afsmc__commands.png", "afsmc__estimate_f.png"} <= names
    assert figs["comparison"] == ["figures/comparison_overview.png", "figures/comparison_error.png",
                                  "figures/comparison_pose.png"]
    md = (out / "report.md").read_text()
    assert {p.split("/")[-1] for p in figs["pid"]} == {"pid__overview.png", "pid__tracking.png", "pid__error.png",
                                                     "pid__commands.png", "pid__pose.png"}
    assert "| leg6 |" in md and "orientation error [deg]" in md


def test_figures_in_workers_equal_in_process_and_report_progress(tmp_path):
    from stewart.output.figure_writer import write_figures

    runs = [RunRecord("afsmc", "afsmc", _platform_result(1, n=150)),
            RunRecord("pid", "pid", dataclasses.replace(_platform_result(2, n=150), estimates={}))]
    seen = []
    kw = dict(band_m=1e-3, t_start=0.5)
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    forked = write_figures(tmp_path / "a", runs, progress=lambda d, n: seen.append((d, n)), workers=2, **kw)
    local = write_figures(tmp_path / "b", runs, workers=0, **kw)
    # by default one overview page per run and the comparison page
    assert local == {"comparison": ["figures/comparison_overview.png"], "afsmc": ["figures/afsmc__overview.png"],
                     "pid": ["figures/pid__overview.png"]}
    assert forked == local and seen == [(1, 3), (2, 3), (3, 3)]
    for rels in local.values():
        for rel in rels:
            assert (tmp_path / "a" / rel).stat().st_size > 5000


def test_prewarmed_workers_render_the_same_pages_and_end(tmp_path, monkeypatch):
    """`stewart run` forks its figure workers before it simulates (matplotlib imported meanwhile):
    they are taken by the next Figures and render byte for byte the pages a worker forked at write
    time renders; workers not taken end when released; runs above the payload limit are rendered by
    workers forked as before (the prewarmed ones released)."""
    from stewart.output import figure_writer as fw

    runs = [RunRecord("afsmc", "afsmc", _platform_result(1, n=150)),
            RunRecord("pid", "pid", dataclasses.replace(_platform_result(2, n=150), estimates={}))]
    kw = dict(band_m=1e-3, t_start=0.5)
    for sub in "abc":
        (tmp_path / sub).mkdir()
    forked = fw.write_figures(tmp_path / "a", runs, workers=2, **kw)

    fw.prewarm(workers=2)
    warm = list(fw._PREWARMED)
    assert len(warm) == 2 and all(proc.is_alive() for proc, _ in warm)
    pages = fw.Figures(tmp_path / "b", runs, workers=2, **kw)
    assert fw._PREWARMED == [] and {id(p) for p, _ in pages._children} == {id(p) for p, _ in warm}
    assert pages.wait() == forked
    for rels in forked.values():
        for rel in rels:
            assert (tmp_path / "b" / rel).read_bytes() == (tmp_path / "a" / rel).read_bytes()

    fw.prewarm(workers=1)
    (proc, _), = fw._PREWARMED
    fw.release_prewarmed()
    proc.join(timeout=30.0)  # it ends by itself once its import is done
    assert fw._PREWARMED == [] and not proc.is_alive() and proc.exitcode == 0

    fw.prewarm(workers=1)
    (proc, _), = fw._PREWARMED
    monkeypatch.setattr(fw, "PREWARMED_PAYLOAD_LIMIT_BYTES", 1000)
    pages = fw.Figures(tmp_path / "c", runs, workers=1, **kw)
    assert all(p is not proc for p, _ in pages._children) and fw._PREWARMED == []
    assert pages.wait() == forked
    proc.join(timeout=30.0)
    assert not proc.is_alive()


@pytest.mark.parametrize("workers", [0, 2])
def test_figures_stop_promptly_and_keep_what_is_written(tmp_path, monkeypatch, workers):
    monkeypatch.setattr("stewart.output.figure_writer.default_workers", lambda: workers)
    runs = [RunRecord(f"r{k}", "pid", _platform_result(k, n=150)) for k in range(4)]
    done = []
    out = write_report(tmp_path / "s", scenario_name="platform", description="", runs=runs, t_start_s=0.5,
                       band_m=1e-3, detail_figures=True, progress=lambda d, n: done.append(d),
                       should_stop=lambda: len(done) >= 1)
    rep = load_report(out)
    listed = [rel for rels in rep["files"]["figures"].values() for rel in rels]
    on_disk = sorted(p.name for p in (out / "figures").iterdir())
    assert rep["files"]["figures_complete"] is False
    assert 1 <= len(listed) < 9 + 4 * 6  # fewer than all (5 pages, 4 x 6 + 2 detail figures)
    assert sorted(rel.split("/")[-1] for rel in listed) == on_disk  # no partial or unlisted file


def test_every_run_is_judged_and_the_report_passes_only_if_all_do(tmp_path, capsys):
    """compare's verdict (issue 17): the scenario's expectations are judged on every run, the
    report's `passed` is every run's, each run's failures are in the summary; a limit between the
    two runs' errors passes the first and fails the second."""
    from types import SimpleNamespace

    from stewart.cli.common import _print_summary
    from stewart.output.metrics import result_metrics
    from stewart.scenario.runner import Outcome, judge

    good, bad = _platform_result(1), _platform_result(2, gain=30.0)
    worst = [max(c["rms_error_m"] for c in result_metrics(r, t_start=0.5)["channels"]) for r in (good, bad)]
    assert worst[0] < worst[1]
    limit = math.sqrt(worst[0] * worst[1])  # between the two
    exp = SimpleNamespace(limits={"leg_rms_error_max_m": limit}, metrics_start_s=0.5, band_m=1e-3, note="")
    plan = SimpleNamespace(scenario=SimpleNamespace(expectations=exp))
    outcome = judge(Outcome(prepared=plan, runs=[RunRecord("afsmc", "afsmc", good), RunRecord("pid", "pid", bad)]))
    assert [r.judgement["passed"] for r in outcome.runs] == [True, False]
    assert outcome.passed is False  # the CLI exits 1 on this
    assert any("pid" in f for f in outcome.findings)
    # one good run alone passes
    assert judge(Outcome(prepared=plan, runs=[RunRecord("afsmc", "afsmc", good)])).passed is True
    out = write_report(tmp_path / "r", scenario_name="demo", runs=outcome.runs, t_start_s=0.5,
                       expectations={"leg_rms_error_max_m": limit}, figures=False, findings=outcome.findings)
    rep = load_report(out)
    assert rep["passed"] is False and rep["primary_passed"] is True
    assert [r["passed"] for r in rep["runs"]] == [True, False] and rep["failed_expectations"] == ["pid"]
    _print_summary(rep, out)
    text = capsys.readouterr().out
    assert "expectation failed (pid): leg_rms_error_max_m" in text and "(afsmc)" not in text
    md = (out / "report.md").read_text()
    assert "NOT PASSED (every run judged; failing: pid)" in md
