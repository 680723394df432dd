"""Scenario files: schema, validation messages (file, key, fix), truncation and tampering."""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from pathlib import Path

import pytest

from stewart.core.errors import ConfigError, ScenarioError
from stewart.output.metrics import EXPECTATIONS
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.scenario.schema import SCHEMA, Scenario, load_scenario, parse_scenario
from stewart.sim.disturbances import SensorModel

DOCS = Path(__file__).resolve().parent.parent / "docs" / "scenarios.md"

# A scenario that uses every table; [expectations] last, one limit (see test_every_prefix...).
FULL = """\
name = "full"
description = "every table once"
duration_s = 2.0
physics_dt_s = 5e-4
control_dt_s = 1e-3
seed = 7

[platform]
payload_mass_kg = 400.0
payload_com_m = [0.0, 0.01, 0.1]
payload_inertia_kg_m2 = [20.0, 20.0, 30.0]

[hydraulics]
supply_pressure_pa = 2.0e7
bore_diameter_m = 0.063

[nominal_hydraulics]
bulk_modulus_pa = 1.2e9

[trajectory]
type = "sines"
fade_in_s = 0.5
offset = { z = 0.01 }
[trajectory.components]
z = [[0.02, 0.5, 0.0], [0.005, 1.5]]
roll = [[0.01, 0.3, 1.0]]

[[disturbances.wrench]]
start_s = 1.0
duration_s = 0.2
force_n = [0.0, 0.0, -2000.0]

[[disturbances.wrench]]
start_s = 1.5
torque_n_m = [0.0, 100.0, 0.0]

[[disturbances.supply]]
time_s = 1.2
supply_pressure_pa = 1.5e7
ramp_s = 0.1

[[disturbances.payload]]
time_s = 0.8
added_mass_kg = -50.0

[disturbances.sensor]
position_noise_m = 1e-6
quantization_m = 1e-6

[controller]
name = "pid"

[controller.params]
u_max = 0.9
lag_rate = 100.0

[compare]
controllers = ["afsmc", "pid"]

[expectations]
metrics_window_start_s = 0.5
convergence_band_m = 2e-3
leg_rms_error_max_m = 1e-3
"""

MINIMAL = """\
duration_s = 1.0
[trajectory]
type = "hold"
[expectations]
leg_max_error_m = 1e-3
"""


def write(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def error_of(text: str, tmp_path: Path) -> ScenarioError:
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    exc = info.value
    assert str(path) in str(exc)
    assert "\n" not in str(exc)
    return exc


def replace_line(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


# ------------------------------------------------------------------------------------- valid
def test_full_scenario_values(tmp_path):
    s = load_scenario(write(tmp_path, FULL))
    assert (s.name, s.kind, s.duration_s, s.physics_dt_s, s.control_dt_s, s.seed) == (
        "full", "platform", 2.0, 5e-4, 1e-3, 7)
    assert s.platform["payload_com_m"] == (0.0, 0.01, 0.1)
    assert s.hydraulics.bore_diameter_m == 0.063 and s.hydraulics.supply_pressure_pa == 2e7
    # the nominal model is independent of the true one: defaults except what it sets
    assert s.nominal_hydraulics == HydraulicParams(bulk_modulus_pa=1.2e9)
    assert s.trajectory["type"] == "sines"
    d = s.disturbances
    assert len(d.wrenches) == 2 and math.isinf(d.wrenches[1].duration_s)  # omitted: a step
    assert d.supply_changes[0].ramp_s == 0.1 and d.payload_changes[0].added_mass_kg == -50.0
    assert d.sensor == SensorModel(position_noise_m=1e-6, quantization_m=1e-6)
    assert s.controller.name == "pid" and dict(s.controller.params) == {"u_max": 0.9, "lag_rate": 100.0}
    assert s.compare_controllers == ("afsmc", "pid")
    e = s.expectations
    assert (e.metrics_window_start_s, e.convergence_band_m, dict(e.limits)) == (
        0.5, 2e-3, {"leg_rms_error_max_m": 1e-3})
    assert s.text == FULL


def test_defaults(tmp_path):
    s = load_scenario(write(tmp_path, MINIMAL, "my_case.toml"))
    assert s.name == "my_case" and s.description == "" and s.seed == 0
    assert s.physics_dt_s is None and s.control_dt_s is None
    assert s.hydraulics == HydraulicParams() and s.nominal_hydraulics == HydraulicParams()
    assert s.controller.name == "afsmc" and dict(s.controller.params) == {}
    assert s.expectations.metrics_window_start_s == 0.0  # documented default: the whole run
    assert s.expectations.convergence_band_m == 1e-3
    # the signals a rig has by default (stewart.sim.sensors), not the exact ones
    assert s.disturbances.sensor == SensorModel() and not s.disturbances.sensor.ideal
    assert not s.disturbances.wrenches
    assert dict(s.nominal_platform) == {}  # the controllers assume the model's own payload


def test_scenario_is_frozen(tmp_path):
    s = load_scenario(write(tmp_path, FULL))
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.duration_s = 3.0
    with pytest.raises(TypeError):
        s.controller.params["u_max"] = 2.0
    with pytest.raises(TypeError):
        s.expectations.limits["leg_max_error_m"] = 1.0


@pytest.mark.parametrize("table", [
    'type = "chirp"\nf0_hz = 0.1\nf1_hz = 2.0\nduration_s = 1.0\nfade_in_s = 0.1\namplitude = { z = 0.01 }',
    'type = "steps"\nblend_s = 0.2\nsteps = [{ time_s = 0.1, z = 0.02 }, { time_s = 0.5, roll = 0.01 }]',
    'type = "waypoints"\nwaypoints = [{ time_s = 0.0, position = [0.0, 0.0, 0.0], rpy = [0.0, 0.0, 0.0] },'
    ' { time_s = 1.0, position = [0.0, 0.0, 0.01], rpy = [0.0, 0.01, 0.0] }]',
    'type = "csv"\npath = "poses.csv"\nbc_type = "natural"',
    'type = "hold"',
])
def test_each_trajectory_type_loads(tmp_path, table):
    (tmp_path / "poses.csv").write_text("t,x,y,z,roll,pitch,yaw\n0,0,0,0,0,0,0\n1,0,0,0.01,0,0,0\n")
    text = MINIMAL.replace('type = "hold"', table)
    s = load_scenario(write(tmp_path, text))
    assert s.trajectory["type"] == table.split('"')[1]


def test_single_channel_kind(tmp_path):
    text = """\
kind = "single_channel"
duration_s = 2.0
control_dt_s = 1e-4
[single_channel]
cases = ["nominal", { name = "heavy", gain_scale = 0.5, load_m_s2 = 20.0 }]
controllers = ["afsmc", "pid"]
[controller]
name = "pid"
[controller.params]
u_max = 0.5
[expectations]
metrics_window_start_s = 1.5
leg_rms_error_max_m = 1e-3
"""
    s = load_scenario(write(tmp_path, text))
    assert s.kind == "single_channel" and s.control_dt_s == 1e-4
    assert [c.name for c in s.single_channel.cases] == ["nominal", "heavy"]
    assert s.single_channel.cases[1].gain_scale == 0.5
    assert s.single_channel.controllers == ("afsmc", "pid")
    # the paper's plant is the nominal model, so controller values are checked at load time
    bad = text.replace("u_max = 0.5", "u_max = -1.0")
    assert error_of(bad, tmp_path).key == "controller.params.u_max"
    # platform-only keys have no effect on the single channel: refused
    assert error_of(text.replace("[single_channel]", "[trajectory]\ntype = \"hold\"\n[single_channel]"),
                    tmp_path).key == "trajectory"
    assert error_of(text.replace("cases = [", "cases = [\"windy\", "), tmp_path).key == "single_channel.cases[0]"


def test_with_overrides(tmp_path):
    s = load_scenario(write(tmp_path, FULL))
    t = s.with_overrides(duration_s=1.0, seed=3)
    assert (t.duration_s, t.seed, s.duration_s) == (1.0, 3, 2.0)
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ConfigError, match="--duration"):
            s.with_overrides(duration_s=bad)
    short = s.with_overrides(duration_s=0.4)  # before the metrics window: runs, limits not judged
    assert dict(short.expectations.limits) == {} and "not judged" in short.expectations.note
    with pytest.raises(ConfigError, match="--seed"):
        s.with_overrides(seed=-1)


# --------------------------------------------------------------------------------------- bad
BAD = [
    # (what, old, new, key)
    ("unknown top-level key", "seed = 7", "sede = 7", "sede"),
    ("unknown key in a table", "payload_mass_kg = 400.0", "payload_mass = 400.0", "platform.payload_mass"),
    ("unknown hydraulic parameter", "bore_diameter_m = 0.063", "bore_m = 0.063", "hydraulics.bore_m"),
    ("unknown nominal parameter", "bulk_modulus_pa = 1.2e9", "bulk_pa = 1.2e9", "nominal_hydraulics.bulk_pa"),
    ("unknown trajectory key", "fade_in_s = 0.5", "fade_s = 0.5", "trajectory.fade_s"),
    ("unknown wrench key", "force_n = [0.0, 0.0, -2000.0]", "force = [0.0, 0.0, -2000.0]",
     "disturbances.wrench[0].force"),
    ("unknown sensor key", "position_noise_m = 1e-6", "noise_m = 1e-6", "disturbances.sensor.noise_m"),
    ("unknown controller parameter", "u_max = 0.9", "umax = 0.9", "controller.params.umax"),
    ("unknown expectation", "leg_rms_error_max_m = 1e-3", "leg_rms_m = 1e-3", "expectations.leg_rms_m"),
    ("string duration", "duration_s = 2.0", 'duration_s = "2.0"', "duration_s"),
    ("boolean duration", "duration_s = 2.0", "duration_s = true", "duration_s"),
    ("zero duration", "duration_s = 2.0", "duration_s = 0.0", "duration_s"),
    ("negative duration", "duration_s = 2.0", "duration_s = -2.0", "duration_s"),
    ("infinite duration", "duration_s = 2.0", "duration_s = inf", "duration_s"),
    ("nan duration", "duration_s = 2.0", "duration_s = nan", "duration_s"),
    ("zero timestep", "physics_dt_s = 5e-4", "physics_dt_s = 0.0", "physics_dt_s"),
    ("negative control period", "control_dt_s = 1e-3", "control_dt_s = -1e-3", "control_dt_s"),
    ("coarse timestep", "physics_dt_s = 5e-4", "physics_dt_s = 0.01", "physics_dt_s"),
    ("control period not a multiple", "control_dt_s = 1e-3", "control_dt_s = 1.2e-3", "control_dt_s"),
    ("control period shorter than the step", "control_dt_s = 1e-3", "control_dt_s = 2e-4", "control_dt_s"),
    ("float seed", "seed = 7", "seed = 7.5", "seed"),
    ("negative seed", "seed = 7", "seed = -7", "seed"),
    ("string name", 'name = "full"', "name = 3", "name"),
    ("name with a slash", 'name = "full"', 'name = "a/b"', "name"),
    ("unknown kind", "seed = 7", 'seed = 7\nkind = "bicycle"', "kind"),
    ("platform not a table", "[platform]\npayload_mass_kg = 400.0\npayload_com_m = [0.0, 0.01, 0.1]\n"
     "payload_inertia_kg_m2 = [20.0, 20.0, 30.0]\n", "", "platform"),
    ("negative payload", "payload_mass_kg = 400.0", "payload_mass_kg = -4.0", "platform.payload_mass_kg"),
    ("short CoM", "payload_com_m = [0.0, 0.01, 0.1]", "payload_com_m = [0.0, 0.01]", "platform.payload_com_m"),
    ("string in the CoM", "payload_com_m = [0.0, 0.01, 0.1]", 'payload_com_m = [0.0, "x", 0.1]',
     "platform.payload_com_m[1]"),
    ("hydraulic parameter as text", "bore_diameter_m = 0.063", 'bore_diameter_m = "63 mm"', "hydraulics.bore_diameter_m"),
    ("hydraulic parameter out of range", "bore_diameter_m = 0.063", "bore_diameter_m = 0.02",
     "hydraulics.rod_diameter_m"),
    ("negative bulk modulus", "bulk_modulus_pa = 1.2e9", "bulk_modulus_pa = -1.2e9", "nominal_hydraulics.bulk_modulus_pa"),
    ("missing trajectory type", 'type = "sines"', 'kind_ = "sines"', "trajectory.type"),
    ("unknown trajectory type", 'type = "sines"', 'type = "spiral"', "trajectory.type"),
    ("trajectory type not a string", 'type = "sines"', 'type = ["sines"]', "trajectory.type"),
    ("string amplitude", "z = [[0.02, 0.5, 0.0], [0.005, 1.5]]", 'z = [["big", 0.5, 0.0]]',
     "trajectory.components.z[0][0]"),
    ("components not a table", "[trajectory.components]\nz = [[0.02, 0.5, 0.0], [0.005, 1.5]]\nroll = [[0.01, 0.3, 1.0]]",
     "components = 5", "trajectory.components"),
    ("unknown axis", "roll = [[0.01, 0.3, 1.0]]", "twist = [[0.01, 0.3, 1.0]]", "trajectory.components.twist"),
    ("negative fade", "fade_in_s = 0.5", "fade_in_s = -0.5", "trajectory.fade_in_s"),
    ("string fade", "fade_in_s = 0.5", 'fade_in_s = "slow"', "trajectory.fade_in_s"),
    ("infinite amplitude", "roll = [[0.01, 0.3, 1.0]]", "roll = [[inf, 0.3, 1.0]]", "trajectory.components.roll[0][0]"),
    ("wrench force of two numbers", "force_n = [0.0, 0.0, -2000.0]", "force_n = [0.0, -2000.0]",
     "disturbances.wrench[0].force_n"),
    ("wrench force as text", "force_n = [0.0, 0.0, -2000.0]", 'force_n = "down"', "disturbances.wrench[0].force_n"),
    ("wrench with zero duration", "duration_s = 0.2", "duration_s = 0.0", "disturbances.wrench[0].duration_s"),
    ("wrench with infinite duration", "duration_s = 0.2", "duration_s = inf", "disturbances.wrench[0].duration_s"),
    ("wrench after the end", "start_s = 1.5", "start_s = 2.5", "disturbances.wrench[1].start_s"),
    ("wrench without a start", "start_s = 1.5\n", "", "disturbances.wrench[1].start_s"),
    ("negative wrench start", "start_s = 1.0", "start_s = -1.0", "disturbances.wrench[0].start_s"),
    ("supply below the tank", "supply_pressure_pa = 1.5e7", "supply_pressure_pa = -1.0",
     "disturbances.supply[0].supply_pressure_pa"),
    ("negative ramp", "ramp_s = 0.1", "ramp_s = -0.1", "disturbances.supply[0].ramp_s"),
    ("payload change as text", "added_mass_kg = -50.0", 'added_mass_kg = "fifty"', "disturbances.payload[0].added_mass_kg"),
    ("disturbance not an array", "[[disturbances.payload]]\ntime_s = 0.8\nadded_mass_kg = -50.0",
     "[disturbances.payload_]\ntime_s = 0.8", "disturbances.payload_"),
    ("negative sensor noise", "position_noise_m = 1e-6", "position_noise_m = -1e-6", "disturbances.sensor.position_noise_m"),
    ("unknown controller", 'name = "pid"', 'name = "lqr"', "controller.name"),
    ("controller name not a string", 'name = "pid"', "name = 5", "controller.name"),
    ("controller module that does not exist", 'name = "pid"', 'name = "no_such_module_xyz:Ctrl"', "controller.name"),
    ("controller parameter of the wrong type", "u_max = 0.9", 'u_max = "full"', "controller.params.u_max"),
    ("boolean for a number", "u_max = 0.9", "u_max = true", "controller.params.u_max"),
    ("number for a boolean", "u_max = 0.9", "feedforward = 1", "controller.params.feedforward"),
    ("controller params not a table", "[controller.params]\nu_max = 0.9\nlag_rate = 100.0", "", None),
    ("plant given by hand", "u_max = 0.9", "plant = 1.0", "controller.params.plant"),
    ("negative lag rate", "lag_rate = 100.0", "lag_rate = -100.0", "controller.params.lag_rate"),
    ("unknown compare controller", 'controllers = ["afsmc", "pid"]', 'controllers = ["afsmc", "lqr"]',
     "compare.controllers[1]"),
    ("compare controller twice", 'controllers = ["afsmc", "pid"]', 'controllers = ["pid", "pid"]', "compare.controllers"),
    ("empty compare list", 'controllers = ["afsmc", "pid"]', "controllers = []", "compare.controllers"),
    ("negative limit", "leg_rms_error_max_m = 1e-3", "leg_rms_error_max_m = -1e-3", "expectations.leg_rms_error_max_m"),
    ("limit as text", "leg_rms_error_max_m = 1e-3", 'leg_rms_error_max_m = "1 mm"', "expectations.leg_rms_error_max_m"),
    ("infinite limit", "leg_rms_error_max_m = 1e-3", "leg_rms_error_max_m = inf", "expectations.leg_rms_error_max_m"),
    ("no limit", "leg_rms_error_max_m = 1e-3", "", "expectations"),
    ("window after the end", "metrics_window_start_s = 0.5", "metrics_window_start_s = 3.0",
     "expectations.metrics_window_start_s"),
    ("zero band", "convergence_band_m = 2e-3", "convergence_band_m = 0.0", "expectations.convergence_band_m"),
    ("single-channel table on the platform", "[compare]", "[single_channel]\ncases = []\n[compare]", "single_channel"),
]


@pytest.mark.parametrize("what, old, new, key", BAD, ids=[b[0] for b in BAD])
def test_bad_input_names_file_and_key(tmp_path, what, old, new, key):
    text = replace_line(FULL, old, new)
    if what == "controller params not a table":
        text = text.replace('name = "pid"', 'name = "pid"\nparams = 3')
        key = "controller.params"
    if what == "platform not a table":
        text = text.replace("seed = 7", "seed = 7\nplatform = 3")
    exc = error_of(text, tmp_path)
    assert exc.key == key, str(exc)
    assert f"[{key}]" in str(exc)


def test_unknown_key_lists_valid_keys_and_suggests(tmp_path):
    exc = error_of(replace_line(FULL, "seed = 7", "duration = 7"), tmp_path)
    assert "did you mean 'duration_s'" in str(exc)
    for key in SCHEMA[""]:
        assert key in str(exc)
    exc = error_of(replace_line(FULL, "bore_diameter_m = 0.063", "bore = 0.063"), tmp_path)
    assert "bore_diameter_m" in str(exc) and "rated_flow_m3_per_s" in str(exc)


def test_missing_required_keys(tmp_path):
    assert error_of(MINIMAL.replace("duration_s = 1.0\n", ""), tmp_path).key == "duration_s"
    assert error_of(MINIMAL.replace('type = "hold"\n', ""), tmp_path).key == "trajectory.type"
    no_exp = MINIMAL[: MINIMAL.index("[expectations]")]
    assert error_of(no_exp, tmp_path).key == "expectations"


def test_files_that_are_not_scenarios(tmp_path):
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(tmp_path / "nope.toml")
    with pytest.raises(ScenarioError, match="is a folder"):
        load_scenario(tmp_path)
    (tmp_path / "bin.toml").write_bytes(b"duration_s = 1.0\n\xff\xfe\n")
    with pytest.raises(ScenarioError, match="UTF-8"):
        load_scenario(tmp_path / "bin.toml")
    exc = error_of("duration_s = = 1\n", tmp_path)
    assert "not valid TOML" in str(exc) and "line 1" in str(exc)
    exc = error_of("duration_s = 1\nduration_s = 2\n", tmp_path)  # a key given twice
    assert "not valid TOML" in str(exc)


def test_csv_trajectory_errors_name_the_key(tmp_path):
    text = MINIMAL.replace('type = "hold"', 'type = "csv"\npath = "missing.csv"')
    assert error_of(text, tmp_path).key == "trajectory.path"
    (tmp_path / "bad.csv").write_text("t,x,y,z,roll,pitch,yaw\n0,0,0,0,0,0,0\n1,0,0,oops,0,0,0\n")
    exc = error_of(text.replace("missing.csv", "bad.csv"), tmp_path)
    assert exc.key == "trajectory.path" and "row 3" in str(exc)


@pytest.mark.parametrize("table, key", [
    ('type = "chirp"\namplitude = { z = 0.01 }\nf0_hz = "low"', "trajectory.f0_hz"),
    ('type = "chirp"\namplitude = {}', "trajectory.amplitude"),
    ('type = "chirp"\namplitude = { z = 0.01 }\nsweep = "cubic"', "trajectory.sweep"),
    ('type = "chirp"\namplitude = { z = 0.01 }\nduration_s = 1.0\nfade_in_s = 0.8\nfade_out_s = 0.8',
     "trajectory.fade_in_s"),
    ('type = "steps"\nsteps = [{ z = 0.02 }]', "trajectory.steps[0]"),
    ('type = "steps"\nsteps = [{ time_s = "soon", z = 0.02 }]', "trajectory.steps[0].time_s"),
    ('type = "steps"\nsteps = 4', "trajectory.steps"),
    ('type = "steps"\nblend_s = "x"\nsteps = []', "trajectory.blend_s"),
    ('type = "waypoints"\nwaypoints = [{ time_s = 0.0, position = [0.0, 0.0], rpy = [0.0, 0.0, 0.0] }]',
     "trajectory.waypoints[0].position"),
    ('type = "waypoints"\nwaypoints = [{ time_s = 0.0, position = [0.0, 0.0, 0.0] }]', "trajectory.waypoints[0]"),
    ('type = "waypoints"\nwaypoints = []', "trajectory.waypoints"),
    ('type = "csv"\npath = 3', "trajectory.path"),
    ('type = "csv"\npath = "p.csv"\nbc_type = "periodic"', "trajectory.bc_type"),
    ('type = "hold"\namplitude = { z = 0.01 }', "trajectory.amplitude"),
])
def test_trajectory_errors_name_the_key(tmp_path, table, key):
    (tmp_path / "p.csv").write_text("t,x,y,z,roll,pitch,yaw\n0,0,0,0,0,0,0\n1,0,0,0.01,0,0,0\n")
    exc = error_of(MINIMAL.replace('type = "hold"', table), tmp_path)
    assert exc.key == key, str(exc)


# ------------------------------------------------------------------------ tampering, truncation
def _leaves(obj, path=()):
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(obj, list) and obj and all(isinstance(v, (dict, list)) for v in obj):
        for i, v in enumerate(obj):
            yield from _leaves(v, path + (i,))
    else:
        yield path


def _dumps_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ("nan" if math.isnan(v) else ("inf" if v > 0 else "-inf"))
    if isinstance(v, list):
        return "[" + ", ".join(_dumps_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{k} = {_dumps_value(x)}" for k, x in v.items()) + " }"
    return repr(v)


def _dumps(data: dict) -> str:
    """A small TOML writer: every table inline under its top-level key (enough for these tests)."""
    return "".join(f"{k} = {_dumps_value(v)}\n" for k, v in data.items())


GARBAGE = ("garbage", "", True, -1.0, 0, 1e300, [1, "x"], {"a": 1}, math.inf, math.nan, [])


OTHER_TRAJECTORIES = [
    MINIMAL.replace('type = "hold"', 'type = "chirp"\nf0_hz = 0.1\nf1_hz = 2.0\nduration_s = 1.0\n'
                    'sweep = "logarithmic"\nfade_in_s = 0.1\nfade_out_s = 0.1\namplitude = { z = 0.01, yaw = 0.02 }'),
    MINIMAL.replace('type = "hold"', 'type = "steps"\nblend_s = 0.2\ninitial = { x = 0.01 }\n'
                    'steps = [{ time_s = 0.1, z = 0.02 }, { time_s = 0.5, roll = 0.01 }]'),
    MINIMAL.replace('type = "hold"', 'type = "waypoints"\nwaypoints = [{ time_s = 0.0, position = [0.0, 0.0, 0.0], '
                    'quaternion = [1.0, 0.0, 0.0, 0.0] }, { time_s = 1.0, quaternion = [0.0, 1.0, 0.0, 0.0] }]'),
    MINIMAL.replace('type = "hold"', 'type = "sines"\ncomponents = { heave = [{ amplitude = 0.01, frequency_hz = 1.0 }] }'),
    """kind = "single_channel"\nduration_s = 2.0\ncontrol_dt_s = 1e-4\n[single_channel]\n"""
    """cases = ["nominal", { name = "heavy", gain_scale = 0.5, load_m_s2 = 20.0, load_time_s = 1.0 }]\n"""
    """controllers = ["afsmc", "smc"]\n[controller]\nname = "smc"\n[controller.params]\nk = 100.0\n"""
    """[expectations]\nleg_max_error_m = 1e-3\n""",
]


@pytest.mark.parametrize("text", [FULL] + OTHER_TRAJECTORIES, ids=["full", "chirp", "steps", "waypoints",
                                                                   "sines_tables", "single_channel"])
def test_every_value_replaced_by_garbage_is_refused_or_valid(tmp_path, text):
    """Any leaf value replaced by garbage: a ScenarioError naming a key, or a valid Scenario; never
    another exception (a TypeError inside a module would be a traceback in the CLI)."""
    parse_scenario(text, "tampered.toml")  # the original is valid
    base = tomllib.loads(text)
    refused = 0
    for leaf in _leaves(base):
        for garbage in GARBAGE:
            data = tomllib.loads(text)
            node = data
            for k in leaf[:-1]:
                node = node[k]
            node[leaf[-1]] = garbage
            try:
                parse_scenario(_dumps(data), "tampered.toml")
            except ScenarioError as exc:
                assert exc.path == "tampered.toml" and exc.key, (leaf, garbage, str(exc))
                assert "\n" not in str(exc)
                refused += 1
    assert refused > 4 * len(list(_leaves(base)))


def test_cut_in_half_is_refused(tmp_path):
    path = write(tmp_path, FULL[: len(FULL) // 2])
    with pytest.raises(ScenarioError):
        load_scenario(path)


def test_every_prefix_is_refused_or_the_whole_file(tmp_path):
    """A file cut at any byte either fails to load or is the whole scenario (only trailing blank
    space lost): the newline check catches mid-line cuts (1e-3 -> 1) and the required [expectations]
    (last in the file) catches cuts at line ends."""
    full = parse_scenario(FULL, "s.toml")
    path = tmp_path / "s.toml"
    loaded = 0
    for n in range(len(FULL)):
        path.write_text(FULL[:n])
        try:
            s = load_scenario(path)
        except ScenarioError:
            continue
        loaded += 1
        assert dataclasses.replace(s, text="", path="s.toml") == dataclasses.replace(full, text=""), n
    assert loaded <= 1


def test_missing_final_newline_is_refused(tmp_path):
    exc = error_of(MINIMAL.rstrip("\n"), tmp_path)
    assert "newline" in str(exc)
    # parse_scenario (text, not a file) does not insist
    assert isinstance(parse_scenario(MINIMAL.rstrip("\n")), Scenario)


def test_hydraulic_integration_choices_are_scenario_keys(tmp_path):
    """The three integration choices of issue 16 are strings in [hydraulics]; a wrong one is
    refused with the file, the key and the valid values."""
    text = MINIMAL + '[hydraulics]\npressure_update = "end_volume"\ncavitation = "lost"\n'
    s = load_scenario(write(tmp_path, text))
    assert (s.hydraulics.pressure_update, s.hydraulics.cavitation) == ("end_volume", "lost")
    assert s.nominal_hydraulics.pressure_update == "midpoint"
    exc = error_of(MINIMAL + '[hydraulics]\nviscous_friction = "implicit"\n', tmp_path)
    assert "viscous_friction" in str(exc) and "'joint_damping'" in str(exc)
    exc = error_of(MINIMAL + "[hydraulics]\ncavitation = 1\n", tmp_path)
    assert "cavitation" in str(exc) and "string" in str(exc)


# ------------------------------------------------------------------------------------- docs
def test_docs_list_every_key():
    from stewart.motion import TYPE_KEYS

    docs = DOCS.read_text()
    keys = set()
    for _table, entries in SCHEMA.items():
        keys.update(entries)
    keys.update(HydraulicParams.field_names())
    for type_keys in TYPE_KEYS.values():
        keys.update(type_keys)
    keys.update(TYPE_KEYS)
    keys.update(EXPECTATIONS)
    keys.update(f.name for f in dataclasses.fields(SensorModel))
    missing = sorted(k for k in keys if not re.search(rf"`{re.escape(k)}`", docs))
    assert not missing, f"docs/scenarios.md does not document {missing}"


def test_docs_hydraulic_defaults_match_the_code():
    docs = DOCS.read_text()
    for name, value in HydraulicParams().to_dict().items():
        row = re.search(rf"^\| `{name}` \|([^\n]*)$", docs, re.M)
        assert row, name
        if value is not None:
            cells = [c.strip() for c in row.group(1).split("|")]
            assert any(_same_number(c, value) for c in cells), (name, value, cells)


def _same_number(cell: str, value: float | str) -> bool:
    if isinstance(value, str):  # an integration choice: its default, quoted
        return cell == f'`"{value}"`'
    try:
        return math.isclose(float(cell.strip("` ")), value, rel_tol=1e-9)
    except ValueError:
        return False


def test_utf8_bom_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + MINIMAL.encode())
    assert load_scenario(path).duration_s == 1.0


def test_scenario_error_points_at_the_named_key(tmp_path):
    """The key comes from the error's `key` field (no message text is parsed)."""
    from controllers.errors import ParameterError
    from stewart.scenario.schema import scenario_error

    s = load_scenario(write(tmp_path, FULL))
    exc = scenario_error(s, "controller.params", ConfigError("PID.u_max must be > 0, got -1", key="u_max"))
    assert exc.key == "controller.params.u_max" and str(tmp_path / "s.toml") in str(exc)
    exc = scenario_error(s, "controller.params", ParameterError("PID.u_max must be > 0, got -1"))
    assert exc.key == "controller.params"  # no key field: the table
    exc = scenario_error(s, "platform", ConfigError("model does not compile\n(details)"))
    assert exc.key == "platform" and "\n" not in str(exc)
