"""The OMCT (stewart.scenario.omct): the standard's frequencies, amplitudes that keep the chain
linear, the fit on known signals, the closed-form prediction against i18a's washout response, and
one run of the whole chain against the washout's closed form times the platform's measured
response. The full test (8 tests x 12 frequencies) is the slow tier's and the README's."""

from __future__ import annotations

import dataclasses
import json
import math
import os

import numpy as np
import pytest

from stewart.assets import scenarios_dir
from stewart.cli import main
from stewart.cueing import classical_response
from stewart.cueing.classical import CLASSICAL_PARAMS
from stewart.cueing.params import parse
from stewart.scenario.omct import design, execute
from stewart.scenario.omct.execute import plan_omct
from stewart.scenario.schema import load_scenario

SCENARIO = scenarios_dir() / "cueing_lane_change.toml"


def test_the_twelve_frequencies():
    w = design.frequencies()
    assert len(w) == 12 and w[0] == pytest.approx(0.1) and w[-1] == pytest.approx(15.8489, abs=1e-4)
    assert np.allclose(np.diff(np.log10(w)), 0.2)  # 0.1 x 10^(k/5)
    assert set(design.TESTS) == {"roll", "pitch", "yaw", "surge", "sway", "heave", "surge_to_pitch", "sway_to_roll"}


@pytest.fixture(scope="module")
def plan():
    return plan_omct(load_scenario(SCENARIO), "cascade", quick=True)


def test_amplitudes_keep_the_washout_inside_its_limits(plan):
    # re-derive every commanded quantity from the closed form at the chosen amplitudes
    p = parse(CLASSICAL_PARAMS, dict(plan.spec.params), "test")
    for run in plan.runs:
        r = classical_response([run.omega_rad_s], plan.spec.params, plan.spec.reference_point_m)
        s = 1j * run.omega_rad_s
        for angle in ("roll", "pitch"):
            if run.input.startswith("f"):
                h = abs(r.get(angle, run.input)[0]) * run.amplitude
                assert h <= 0.5 * math.radians(p["tilt_limit_deg"]) + 1e-12
                assert h * abs(s) <= 0.5 * math.radians(p["tilt_rate_limit_deg_s"]) + 1e-12
                assert h * abs(s) ** 2 <= 0.5 * math.radians(p["tilt_acceleration_limit_deg_s2"]) + 1e-12
        assert 0 < run.amplitude <= design.AMPLITUDE_CAP["f" if run.input.startswith("f") else "omega"]


def test_fit_and_coherence_of_known_signals():
    t = np.arange(0, 10.0, 5e-4)
    w = 2 * math.pi * 0.5
    y = 0.2 + 1.5 * np.sin(w * t + 0.3)
    c = execute._fit(t, y, w)
    # x = Re(c e^{jwt}) = |c| cos(wt + arg c) = |c| sin(wt + arg c + pi/2)
    assert abs(c) == pytest.approx(1.5, rel=1e-9) and math.atan2(c.imag, c.real) == pytest.approx(0.3 - math.pi / 2)
    assert execute._coherence(t, y, w) == pytest.approx(1.0, rel=1e-9)
    noise = np.random.default_rng(0).normal(scale=1.5 / math.sqrt(2), size=t.size)  # as much power as the sine
    assert execute._coherence(t, y - 0.2 + noise, w) == pytest.approx(0.5, abs=0.01)


def test_prediction_with_a_perfect_platform_is_the_washout(plan):
    # execute._predict rebuilds the felt cue from the closed form's pose; with the platform's
    # response 1 it must be stewart.cueing's closed form of the cue itself (two implementations)
    full = dataclasses.replace(plan, tests=tuple(design.TESTS))
    for axis in design.INPUTS:
        run = execute.OmctRun(axis, 1.585, 0.1, 8.0, 16.0, 24.0)
        pred = execute._predict(full, run, {})
        r = classical_response([1.585], plan.spec.params, plan.spec.reference_point_m)
        for name, test in design.TESTS.items():
            if test.input != axis:
                continue
            kind, which = test.output
            key = which if kind == "angle" else ("f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z")[
                which + (3 if kind == "omega" else 0)]
            assert pred[name] == pytest.approx(r.get(key, axis)[0], rel=1e-12, abs=1e-15)


def _runs(plan):
    return {(r.input, round(r.omega_rad_s, 3)): r for r in plan.runs}


def test_one_run_of_the_chain_matches_the_washout_times_the_platform(plan):
    # pitch rate at 1.585 rad/s through cascade legs: the felt response (the gyro at the head)
    # against the closed form times the platform's pose response in the same run; left: the
    # cueing's sampling (half a 0.5 ms period) and the sensors' one physics step, 0.1 deg here
    p = dataclasses.replace(plan, tests=("pitch",))
    out = execute._one(p, _runs(plan)[("omega_y", 1.585)], None)
    gain, phase, coh, pred = out["pitch"]
    assert gain == pytest.approx(abs(pred), rel=1e-3)
    assert phase == pytest.approx(math.degrees(math.atan2(pred.imag, pred.real)), abs=0.3)
    assert coh > 0.999


@pytest.mark.slow
def test_tilt_coordination_through_the_chain(plan):
    # the surge specific force at 0.398 rad/s: the cross-coupling to pitch and the felt surge
    p = dataclasses.replace(plan, tests=("surge", "surge_to_pitch"))
    out = execute._one(p, _runs(plan)[("f_x", 0.398)], None)
    gain, phase, _coh, pred = out["surge_to_pitch"]
    # tilt coordination: pitch = -asin(f_x / g) through the tilt low-pass (0.994 at 0.4 rad/s)
    assert gain == pytest.approx(abs(pred), rel=1e-3) and gain == pytest.approx(0.994 / 9.81, rel=0.01)
    assert abs(phase) > 160  # the sign: a forward specific force tilts the nose up (negative pitch)
    gain, _, _, pred = out["surge"]
    assert gain == pytest.approx(abs(pred), rel=5e-3)


def test_omct_refuses_a_scenario_without_cueing(capsys, tmp_path):
    code = main(["omct", str(scenarios_dir() / "heave_sine.toml"), "--out", str(tmp_path / "o")])
    assert code == 2 and "[cueing]" in capsys.readouterr().err
    assert main(["omct", str(SCENARIO), "--tests", "pitch,loop", "--out", str(tmp_path / "o")]) == 2
    assert "--tests loop" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_omct_end_to_end(tmp_path):
    out = tmp_path / "o"
    args = ["omct", str(SCENARIO), "--controller", "cascade", "--tests", "pitch,surge_to_pitch", "--quick",
            "--out", str(out), "--quiet"]
    assert main(args) == 0
    data = json.loads((out / "omct.json").read_text())
    assert data["schema"] == "stewart.omct/1" and data["status"] == "done"
    assert set(data["tests"]) == {"pitch", "surge_to_pitch"}
    for e in data["tests"].values():
        assert len(e["frequency_rad_s"]) == len(e["gain"]) == len(e["phase_deg"]) == len(e["coherence"]) == 4
        assert np.allclose(e["gain"], e["predicted_gain"], rtol=0.02)
    assert sorted(os.listdir(out)) == ["omct.json", "omct_pitch.png", "omct_surge_to_pitch.png", "report.md"]
    assert main(args) == 2  # exists; --overwrite replaces
    assert main([*args, "--overwrite", "--no-figures"]) == 0
    assert sorted(os.listdir(out)) == ["omct.json", "report.md"]
