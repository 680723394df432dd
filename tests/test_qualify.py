"""The qualification battery on the bundled platform (cascade, heave): each simulated figure
against a known answer, and the command's rules (docs/safety.md). The full battery and the
command end to end are slow tests."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from stewart.assets import scenarios_dir
from stewart.cli import main
from stewart.scenario.overrides import with_values
from stewart.scenario.qualify import execute, plan_battery
from stewart.scenario.schema import load_scenario

SCENARIO = scenarios_dir() / "six_dof_sine.toml"


@pytest.fixture(scope="module")
def battery():
    return plan_battery(load_scenario(SCENARIO), "cascade", dofs=["z"], quick=True)


def _run(b, test: str):
    run = next(r for r in b.runs if r.test == test)
    return run, execute._run_one(b, run, None)


def test_excursion_run_reaches_the_kinematic_limits(battery):
    _, fig = _run(battery, "excursion")
    env = battery.envelope["z"]
    lo, hi = fig["commanded"]
    # commanded: the kinematic limit less 5 mm of leg stroke, i.e. a little inside it
    assert -env.excursion[0].value < lo < -env.excursion[0].value + 0.01
    assert env.excursion[1].value - 0.01 < hi < env.excursion[1].value
    # achieved at the holds: cascade's integral action leaves < 0.1 mm
    assert fig["achieved"] == pytest.approx([lo, hi], abs=1e-4)


def test_heave_plateau_velocity_is_the_valve_limit(battery):
    _, fig = _run(battery, "velocity")
    env = battery.envelope["z"]
    v_lo, v_hi = fig["velocity_range"]
    # the analytic limit is at the home pose; the saturated moves span +-0.12 m of heave, over which
    # the legs' inclination (leg rate per heave rate) changes by a few per cent
    assert v_lo == pytest.approx(-env.velocity[0].value, rel=0.04)
    assert v_hi == pytest.approx(env.velocity[1].value, rel=0.04)
    assert fig["commanded_velocity_peak"] > 1.9 * env.v  # the steps asked for twice the limit
    a_lo, a_hi = fig["acceleration_range"]
    assert a_hi < env.acceleration[1].value and -a_lo < env.acceleration[0].value  # the pressure bound holds


def test_transport_delay_grows_by_an_added_latency(battery):
    # the same plant with 2 ms more between sampling and applying each command: the response to
    # the acceleration step starts 2 ms later (feedforward-led first 10 %), to a physics step
    _, base = _run(battery, "delay")
    slow = dataclasses.replace(battery, scenario=dataclasses.replace(battery.scenario, control_latency_s=2.5e-3))
    _, late = _run(slow, "delay")
    assert 0.0 < base["transport_delay_s"] < 0.01
    assert late["transport_delay_s"] - base["transport_delay_s"] == pytest.approx(2e-3, abs=5e-4)


def test_leg_balance_holds_the_statics(battery):
    _, fig = _run(battery, "leg_balance")
    # at the hold the legs carry MuJoCo's constrained statics (the plan's hold forces); the
    # controller's residual and the leakage flows leave far less than 1e-4 of it
    assert fig["hold_vs_statics_max"] < 1e-4
    # Pinocchio's J^-T gravity share is the platform's part: the rest is the legs' own weight (~3 %)
    assert np.allclose(fig["platform_statics_force_n"], fig["hold_force_n"], rtol=0.05)
    assert fig["hold_spread"] < 1e-3  # the bundled platform is three-fold symmetric to 1e-4
    # in heave the six legs do the same work; their ~20 um error RMS differ by the rig sensors'
    # noise and 1 um quantisation (a few per cent), far less than an unbalanced leg would show
    assert fig["heave_error_spread"] < 0.05
    assert fig["heave_force_spread"] < 1e-3


@pytest.mark.slow
def test_repeatability_is_inside_part_60_and_is_the_sensor_noise(battery):
    _, fig = _run(battery, "repeatability")
    assert fig["repeatability_g"] < 0.05  # Part 60: within +-0.05 g
    assert min(fig["peak_linear_acceleration_g"]) > 0.25  # Part 60's input: 0.3 g (capped at 0.3 V/w)
    # cascade holds no adaptive state: with exact sensors the two repetitions differ only by the
    # transient of the fade-in, decayed after a 5 s period
    ideal = dataclasses.replace(battery, scenario=with_values(battery.scenario, {"disturbances.sensor.ideal": True}))
    _, exact = _run(ideal, "repeatability")
    assert exact["repeatability_g"] < 1e-3 < fig["repeatability_g"]


def test_small_describing_function_is_unity_at_low_frequency(battery):
    _, fig = _run(battery, "df_small")
    assert abs(fig["gain_db"][0]) < 0.1 and abs(fig["phase_deg"][0]) < 2.0
    assert min(fig["coherence"]) > 0.99


# --------------------------------------------------------------------------- the command's rules
def test_qualify_refuses_a_single_channel_scenario(capsys, tmp_path):
    code = main(["qualify", str(scenarios_dir() / "paper_single_channel.toml"), "--out", str(tmp_path / "q")])
    assert code == 2
    assert "platform scenario" in capsys.readouterr().err
    assert not (tmp_path / "q").exists()


def test_qualify_refuses_bad_options(capsys, tmp_path):
    assert main(["qualify", str(SCENARIO), "--dofs", "z,surge", "--out", str(tmp_path / "q")]) == 2
    assert "--dofs surge" in capsys.readouterr().err
    other = tmp_path / "fr"
    other.mkdir()
    (other / "freqresp.json").write_text('{"schema": "stewart.freqresp/1"}')
    assert main(["qualify", str(SCENARIO), "--out", str(other), "--overwrite"]) == 2
    assert "frequency-response folder" in capsys.readouterr().err
    assert sorted(os.listdir(other)) == ["freqresp.json"]


@pytest.mark.slow
def test_qualify_end_to_end_and_overwrite(tmp_path):
    out = tmp_path / "q"
    args = ["qualify", str(SCENARIO), "--controller", "cascade", "--dofs", "z", "--quick", "--out", str(out), "--quiet"]
    assert main(args) == 0
    data = json.loads((out / "qualify.json").read_text())
    assert data["schema"] == "stewart.qualify/1" and data["status"] == "done"
    z = data["dofs"]["z"]
    for key in ("excursion", "velocity_max", "acceleration_max", "describing_function", "acceleration_noise_ratio",
                "turnaround_bump_m_s2", "hysteresis", "dynamic_threshold_s"):
        assert z[key] is not None, key
    assert data["transport_delay_s"] > 0 and data["repeatability_g"] < 0.05
    assert sorted(os.listdir(out)) == ["df_z.png", "noise.png", "qualify.json", "report.md"]
    assert main(args) == 2  # exists
    assert main([*args, "--overwrite", "--no-figures"]) == 0
    assert sorted(os.listdir(out)) == ["qualify.json", "report.md"]


@pytest.mark.slow
def test_qualify_interrupted_keeps_the_runs_finished(tmp_path):
    out = tmp_path / "q"
    cmd = [sys.executable, "-m", "stewart", "qualify", str(SCENARIO), "--controller", "cascade", "--out", str(out),
           "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(25.0)  # the plan (~4 s) and some of the 70 runs
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    data = json.loads((out / "qualify.json").read_text())
    assert data["status"] == "interrupted"
    assert 0 < data["runs"]["done"] < data["runs"]["planned"]
    assert f"{data['runs']['done']} of {data['runs']['planned']} runs" in err
