"""[cueing] in a scenario: validation, the sensors of the motion felt in both loops, the report's
cueing section, and the closed-form tilt check through the whole simulated chain."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from stewart.assets import scenarios_dir
from stewart.core.errors import ScenarioError
from stewart.scenario.runner import prepare, run_prepared, write_outcome
from stewart.scenario.schema import load_scenario, parse_scenario
from stewart.sim.loop import simulate

BASE = """
name = "c"
duration_s = {duration}
control_dt_s = 1e-3
[cueing]
{cueing}
[controller]
name = "cascade"
[expectations]
leg_rms_error_max_m = 1e-2
"""
LANE = 'input = {{ manoeuvre = "lane_change" }}\nreference_point_m = [0.0, 0.0, 1.0]'


def scenario(tmp_path, cueing: str, duration: float = 2.0, extra: str = ""):
    path = tmp_path / "c.toml"
    path.write_text(extra + BASE.format(duration=duration, cueing=cueing))
    return load_scenario(path)


@pytest.mark.parametrize("cueing, extra, key", [
    ('input = { manoeuvre = "lane_change" }', "", "cueing.reference_point_m"),
    ('reference_point_m = [0, 0, 1]', "", "cueing.input"),
    (LANE.replace("{{", "{").replace("}}", "}") + '\ntilt_rate = 3.0', "", "cueing.tilt_rate"),
    (LANE.replace("{{", "{").replace("}}", "}") + '\nalgorithm = "lqr"', "", "cueing.algorithm"),
    ('input = { manoeuvre = "drift" }\nreference_point_m = [0, 0, 1]', "", "cueing.input.manoeuvre"),
    ('input = { manoeuvre = "braking", speed_m_s = -1.0 }\nreference_point_m = [0, 0, 1]', "", "cueing.input.speed_m_s"),
    ('input = { path = "/etc/hostname" }\nreference_point_m = [0, 0, 1]', "", "cueing.input.path"),
    (LANE.replace("{{", "{").replace("}}", "}") + '\ntilt_rate_limit_deg_s = -3.0', "", "cueing.tilt_rate_limit_deg_s"),
    (LANE.replace("{{", "{").replace("}}", "}"), '[trajectory]\ntype = "hold"\n', "trajectory"),
])
def test_bad_cueing_tables_name_the_key(tmp_path, cueing, extra, key):
    with pytest.raises(ScenarioError) as exc:
        path = tmp_path / "c.toml"
        text = BASE.format(duration=2.0, cueing=cueing)
        if extra:  # a [trajectory] next to [cueing]
            text = text.replace("[controller]", extra + "[controller]")
        path.write_text(text)
        load_scenario(path)
    assert exc.value.key == key, str(exc.value)
    assert str(tmp_path / "c.toml") in str(exc.value)


def test_bundled_cueing_scenarios_load():
    names = sorted(p.stem for p in scenarios_dir().glob("cueing_*.toml"))
    assert len(names) == 6
    for name in names:
        sc = load_scenario(scenarios_dir() / f"{name}.toml")
        assert sc.cueing is not None and dict(sc.trajectory) == {}


def test_sensors_record_in_both_loops_and_read_gravity_at_rest(tmp_path):
    """The accelerometer at rest reads +g up (the cab frame's z), the gyro nothing; the compiled
    loop records MuJoCo's sensordata exactly as the Python loop."""
    sc = scenario(tmp_path, 'input = { manoeuvre = "step", f_x = 0.0, lead_s = 1.0, hold_s = 0.0, tail_s = 0.0 }\n'
                            "reference_point_m = [0.1, -0.2, 1.1]", duration=0.6)
    plan = prepare(sc, ["cascade"])
    kw = dict(duration_s=0.6, hydraulics=sc.hydraulics, control_dt_s=plan.control_dt_s, references=plan.references,
              hold_forces_n=plan.hold_forces_n)
    fast = simulate(plan.platform, plan.trajectory, plan.controller("cascade"), loop="fast", **kw)
    ref = simulate(plan.platform, plan.trajectory, plan.controller("cascade"), loop="reference", **kw)
    assert np.array_equal(fast.sensordata, ref.sensordata)
    assert fast.sensors == {"cue_accelerometer": [0, 3], "cue_gyro": [3, 3]}
    acc, gyro = fast.sensordata[1:, :3], fast.sensordata[1:, 3:]
    # Holding still: on average 1 g up (the legs' settling: 2e-4 m/s^2, measured); row by row the
    # rig's sensor noise and quantisation (docs/sensors.md) move the valves, 0.02 m/s^2 RMS and
    # 0.065 m/s^2 at most (measured), so 0.15 m/s^2.
    assert np.allclose(acc.mean(axis=0), [0.0, 0.0, 9.81], atol=2e-3)
    assert np.abs(acc - [0.0, 0.0, 9.81]).max() < 0.15 and np.abs(gyro).max() < 1e-2
    site = plan.platform.model.site("cue_reference")
    assert np.allclose(plan.platform.model.site_pos[site.id], [0.1, -0.2, 1.1])  # placed through MjSpec


@pytest.fixture(scope="module")
def sustained(tmp_path_factory):
    """The closed-form check through the whole chain: 2 m/s^2 surge held 30 s, classical washout,
    cascade legs, hydraulics, MuJoCo, the sensors at the head."""
    folder = tmp_path_factory.mktemp("sustained")
    sc = scenario(folder, 'input = { manoeuvre = "step", f_x = 2.0, ramp_s = 0.5, hold_s = 32.0, tail_s = 0.0 }\n'
                          "reference_point_m = [0.0, 0.0, 1.0]", duration=33.0)
    plan = prepare(sc, ["cascade"])
    out = run_prepared(plan, ["cascade"])
    return plan, out


def test_sustained_surge_through_the_whole_chain(sustained):
    plan, out = sustained
    rec = out.runs[0]
    assert rec.result.status == "ok"
    arr = rec.cueing["arrays"]
    t = rec.result.t
    end = t > t[-1] - 2.0
    # Felt along the cab's x axis: g sin(11.76 deg) = 2 m/s^2, within 5 % (the bound);
    # measured 2.00009 m/s^2.
    assert np.mean(arr["cue_f_platform"][end, 0]) == pytest.approx(2.0, rel=0.05)
    # The platform's attitude: pitched nose up by asin(2 / g) within 0.05 deg (the legs' error;
    # measured 2e-5 deg).
    pose = rec.result.pose
    w, y = pose[-1, 3], pose[-1, 5]
    pitch = math.degrees(2.0 * math.asin(y / math.hypot(w, y)))  # a pure pitch: q = (cos, 0, sin, 0)
    assert pitch == pytest.approx(-math.degrees(math.asin(2.0 / 9.81)), abs=0.05)
    # Never faster than the tilt rate limit: the command exactly (<= 3 deg/s); the gyro, through the
    # legs and the valves, within 5 % of it (the tracking's overshoot; measured 3.07 deg/s).
    assert np.degrees(np.abs(arr["cue_omega_command"][:, 1]).max()) <= 3.0 * (1 + 1e-6)
    assert np.degrees(np.nanmax(np.abs(arr["cue_omega_platform"][:, 1]))) <= 3.0 * 1.05
    # The position washes back to neutral (w_b = 0.25 rad/s: 30 s are 7.5 time constants).
    home = plan.platform.home_position
    assert np.max(np.abs(pose[-1, :3] - home)) < 2e-3
    assert np.max(np.abs(pose[:, 0] - home[0])) > 0.05  # it moved: the onset cue


def test_report_holds_the_cueing_section_and_series(sustained, tmp_path):
    _plan, out = sustained
    folder = write_outcome(out, tmp_path / "run", figures=False)  # the figure: test_cueing_figure
    report = json.loads((folder / "report.json").read_text())
    cue = report["cueing"]
    assert cue["algorithm"] == "classical" and cue["input"] == "manoeuvre step"
    for side in ("felt", "command"):
        for kind in ("specific_force", "angular_rate"):
            for axis in "xyz":
                assert set(cue[side][kind][axis]) == {"rmse", "correlation", "delay_s", "false_cue_share"}
    assert cue["workspace"]["binding"] in ("stroke", "valve_opening") and not cue["workspace"]["limit_hit"]
    with np.load(folder / "timeseries.npz") as data:
        n = data["t"].shape[0]
        for key in ("cue_f_vehicle", "cue_omega_vehicle", "cue_f_platform", "cue_omega_platform",
                    "cue_f_command", "cue_omega_command"):
            assert data[key].shape == (n, 3)
    # The felt x cue: the report's RMSE is the series' (an independent recomputation).
    with np.load(folder / "timeseries.npz") as data:
        e = data["cue_f_platform"][1:, 0] - data["cue_f_vehicle"][1:, 0]
    assert cue["felt"]["specific_force"]["x"]["rmse"] == pytest.approx(float(np.sqrt(np.mean(e * e))), rel=1e-12)


def test_parse_scenario_text_with_a_bundled_csv():
    text = BASE.format(duration=1.0, cueing='input = { path = "bundled:data/takeoff_737.csv" }\n'
                                            "reference_point_m = [0.0, 0.0, 1.0]")
    sc = parse_scenario(text)
    assert sc.cueing["input"]["path"].startswith("bundled:")


def test_cueing_figure(sustained, tmp_path):
    from stewart.output.cueing_figures import cueing_figure

    _plan, out = sustained
    rec = out.runs[0]
    path = cueing_figure(tmp_path / "cue.png", rec.result.t, rec.cueing["arrays"])
    assert path.stat().st_size > 20_000  # a 3 x 2 panel figure, not an empty canvas


def test_report_folder_holds_the_cueing_figure(tmp_path):
    sc = scenario(tmp_path, LANE.replace("{{", "{").replace("}}", "}"), duration=0.5)
    plan = prepare(sc, ["cascade"])
    folder = write_outcome(run_prepared(plan, ["cascade"]), tmp_path / "run", figures=True)
    figs = json.loads((folder / "report.json").read_text())["files"]["figures"]
    assert "figures/cascade__cueing.png" in figs["cascade"]
    assert (folder / "figures" / "cascade__cueing.png").is_file()
