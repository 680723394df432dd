"""Loop timing (issue 10 part 2): the measurement is sampled at the control instant and the command
applied control_latency_s later (docs/loop_timing.md).

- control_latency_s = 0 reproduces the loop before the latency existed (arrays stored from commit
  e9fe671 by the same runs, tests/data/loop_reference_e9fe671.npz, given that commit's information:
  exact signals and the 120 1/s lag rate), within a cross-CPU rounding tolerance that a one-step
  change exceeds;
- the phase of the spool against the computed command at 10 Hz follows e^(-j w tau): an open-loop
  sine command through the loop's command path, the spool's phase by a DFT over whole periods,
  against the closed form angle(H_v(j w)) - w (tau + T/2) (H_v: the 80 Hz / 0.7 spool; T/2: the
  zero-order hold of the control period T). Measured: error <= 0.054 deg (table in
  docs/loop_timing.md), required < 1 deg;
- a latency that is not a whole multiple of the physics step is refused with the key and a valid value.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest import scenario_path

from controllers.base import Controller
from stewart.core.errors import ConfigError, ScenarioError
from stewart.motion import Hold
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.hydraulics import HydraulicLegs
from stewart.scenario.runner import prepare, run_prepared
from stewart.scenario.schema import load_scenario, parse_scenario
from stewart.sim.disturbances import SupplyPressureChange
from stewart.sim.leg_control import PREVIOUS_LAG_RATE
from stewart.sim.loop import simulate
from stewart.sim.sensors import SensorModel

DATA = Path(__file__).resolve().parent / "data" / "loop_reference_e9fe671.npz"
F_HZ = 10.0


class SineCommand(Controller):
    """Open loop: u = bias + amplitude sin(2 pi f t) on every channel."""

    name = "sine_command"

    def __init__(self, n_channels, dt, bias, amplitude, freq_hz):
        super().__init__(n_channels, dt)
        self.bias = np.asarray(bias, dtype=float)
        self.amplitude = float(amplitude)
        self.w = 2 * math.pi * float(freq_hz)

    def compute(self, t, x_ref, v_ref, a_ref, x, v, p1=None, p2=None):
        return self.bias + self.amplitude * math.sin(self.w * t)


def _dft(signal, t, w):
    return np.sum((signal - signal.mean(axis=0)) * np.exp(-1j * w * t)[:, None], axis=0)


def _spool_phase_deg(nominal_platform, nominal_static_force, control_dt, latency):
    """Phase [deg] of the recorded spool against the computed command at F_HZ, per leg (6,)."""
    platform = nominal_platform
    data = mujoco.MjData(platform.model)
    platform.assemble(data, platform.home_pose)
    bias = HydraulicLegs(HydraulicParams(), 6).set_hold(data.qpos[platform.slide_qpos_adr], nominal_static_force)
    ctrl = SineCommand(6, control_dt, bias, 0.02, F_HZ)
    traj = Hold(home_position=platform.home_position, home_quaternion=platform.home_quaternion)
    r = simulate(platform, traj, ctrl, duration_s=0.5, control_dt_s=control_dt,
                 hold_forces_n=nominal_static_force, control_latency_s=latency)
    w = 2 * math.pi * F_HZ
    keep = (r.t >= 0.2) & (r.t < 0.5 - 1e-9)  # three whole periods after the spool transient
    ratio = _dft(r.spool[keep], r.t[keep], w) / _dft(r.u[keep], r.t[keep], w)
    return np.degrees(np.angle(ratio))


def _expected_phase_deg(control_dt, latency):
    p = HydraulicParams()
    wv, z = p.spool_omega_rad_s, p.spool_damping_ratio
    w = 2 * math.pi * F_HZ
    hv = wv**2 / (wv**2 - w**2 + 2j * z * wv * w)
    return math.degrees(np.angle(hv) - w * (latency + 0.5 * control_dt))


@pytest.mark.parametrize("control_dt, latency", [
    (5e-4, 0.0), (5e-4, 5e-4), (5e-4, 2e-3), (2e-3, 1.5e-3), (1e-3, 3e-3), (5e-4, 1e-2)])
def test_latency_phase_follows_exp_minus_j_w_tau(control_dt, latency, nominal_platform,
                                                 nominal_static_force):
    """Spool/command phase at 10 Hz = angle(H_v) - w (tau + T/2) within 1 deg (2 ms latency: -7.2 deg;
    1.5 ms inside a 2 ms period: a latency that is not a whole number of control periods)."""
    measured = _spool_phase_deg(nominal_platform, nominal_static_force, control_dt, latency)
    expected = _expected_phase_deg(control_dt, latency)
    assert np.all(np.abs(measured - expected) < 1.0), (measured, expected)


def test_default_latency_is_one_control_period(nominal_platform, nominal_static_force):
    a = _spool_phase_deg(nominal_platform, nominal_static_force, 1e-3, None)
    b = _spool_phase_deg(nominal_platform, nominal_static_force, 1e-3, 1e-3)
    np.testing.assert_array_equal(a, b)


# The runs of commit e9fe671 with what the controllers were given then: exact signals and the lag
# rate 120 1/s (which restores the leg defaults of that time, tests/test_nominal_model.py). Its
# sensor_noise run is not repeated: the sensor model of issue 17 draws its noise in another order and
# gives the controllers an estimated velocity, so that old noise stream cannot be reproduced.
RUNS = (("heave_sine", "afsmc", 0.3), ("supply_drop", "pff", 0.3), ("impact", "smc", 1.05))

# Tolerances against the stored arrays (written on one CPU, read on any other): the same arithmetic
# rounds differently across CPUs and libm builds (FMA contraction, SIMD width in numba and MuJoCo,
# libm's exp/sqrt), 1 ulp per operation, and the closed loop carries those differences forward. On
# an AMD EPYC (family 25) against the arrays stored on the machine of commit e9fe671: pos 5.5e-14 m, u 5.2e-12, p1/p2 2.0e-4 Pa at most
# (sensor_noise, 0.2 s). The tolerances are ~1e4 times that and still far below any change of the
# loop's arithmetic: the negative control below (the command one physics step later) moves pos by
# more than 1e-7 m and the pressures by more than 1 kPa.
TOLERANCE = {"pos": 1e-9, "u": 1e-7, "p1": 1.0, "p2": 1.0}  # [m], [-], [Pa], [Pa] absolute


def _zero_latency_run(name, controller, duration, latency_s=0.0):
    s = load_scenario(scenario_path(name)).with_overrides(duration_s=duration)
    # The stored arrays predate issue 16: the true plant with that issue's old integration choices
    # (end-of-step chamber volume, cavitated oil lost, viscous friction as MuJoCo joint damping)
    old = {key: getattr(HydraulicParams.before_issue_16(), key)
           for key in ("pressure_update", "cavitation", "viscous_friction")}
    s = dataclasses.replace(s, hydraulics=s.hydraulics.replace(**old))
    if name == "supply_drop":
        s = dataclasses.replace(s, disturbances=dataclasses.replace(
            s.disturbances, supply_changes=(SupplyPressureChange(time_s=0.1, supply_pressure_pa=15e6,
                                                                 ramp_s=0.05),)))
    s = dataclasses.replace(s, control_latency_s=latency_s, disturbances=dataclasses.replace(
        s.disturbances, sensor=SensorModel.exact()))
    plan = prepare(s, [controller], params={controller: {"lag_rate": PREVIOUS_LAG_RATE}})
    return run_prepared(plan, [controller]).runs[0].result


@pytest.mark.parametrize("name, controller, duration", RUNS)
def test_zero_latency_is_the_loop_before(name, controller, duration):
    """Stored from commit e9fe671 (no latency, no plant options) by the same runs; supply_drop's
    supply change is moved to 0.1 s (ramp 50 ms) so that it acts inside the short run. Run with the
    integration before issue 16 (HydraulicParams.before_issue_16), equal within the cross-CPU
    rounding tolerance above (bit for bit on the CPU that wrote the file). With the corrected
    defaults the same runs differ from the arrays by up to 1.1e-6 m in pos, 1.4e-5 in u and
    4.2 kPa in p1/p2 (impact, the largest; the others 2.5-3.5e-7 m, ~1 kPa), 300-4000 times the
    tolerances: the physics changed, which is why the comparison runs with the old integration."""
    ref = np.load(DATA)
    r = _zero_latency_run(name, controller, duration)
    for key, atol in TOLERANCE.items():
        np.testing.assert_allclose(getattr(r, key), ref[f"{name}/{key}"], rtol=0.0, atol=atol,
                                   err_msg=key)


def test_the_stored_comparison_detects_a_one_step_change():
    """Negative control: the command applied one physics step later (0.5 ms) must fall outside
    every tolerance, so the tolerances cannot hide a change of the loop."""
    ref = np.load(DATA)
    r = _zero_latency_run("heave_sine", "afsmc", 0.3, latency_s=5e-4)
    for key, atol in TOLERANCE.items():
        assert np.max(np.abs(getattr(r, key) - ref[f"heave_sine/{key}"])) > 100 * atol, key


def test_latency_not_a_multiple_of_the_physics_step_is_refused(nominal_platform, nominal_static_force):
    from controllers import ConstantCommand

    traj = Hold(home_position=nominal_platform.home_position, home_quaternion=nominal_platform.home_quaternion)
    with pytest.raises(ConfigError, match=r"control_latency_s = 0.0003 s .* use e.g. 0.0005"):
        simulate(nominal_platform, traj, ConstantCommand(6, 5e-4, np.zeros(6)), duration_s=0.01,
                 control_latency_s=3e-4, hold_forces_n=nominal_static_force)
    with pytest.raises(ConfigError, match="control_latency_s"):
        simulate(nominal_platform, traj, ConstantCommand(6, 5e-4, np.zeros(6)), duration_s=0.01,
                 control_latency_s=-1e-3, hold_forces_n=nominal_static_force)


BASE = """duration_s = 1.0
{extra}
[trajectory]
type = "hold"

[expectations]
leg_rms_error_max_m = 1e-3
"""


def test_scenario_latency_checks(tmp_path):
    s = parse_scenario(BASE.format(extra=""))
    assert s.control_latency_s is None
    assert prepare(s).control_latency_s == pytest.approx(5e-4)  # one control period
    assert parse_scenario(BASE.format(extra="control_latency_s = 0")).control_latency_s == 0.0
    # with physics_dt_s in the file: refused at load
    with pytest.raises(ScenarioError, match=r"\[control_latency_s\].*use e.g. 0.0005") as exc:
        parse_scenario(BASE.format(extra="physics_dt_s = 5e-4\ncontrol_latency_s = 3e-4"))
    assert exc.value.key == "control_latency_s"
    # with the model's step: refused in prepare, before any simulation
    s = parse_scenario(BASE.format(extra="control_latency_s = 3e-4"))
    with pytest.raises(ScenarioError, match=r"\[control_latency_s\]"):
        prepare(s)
    for bad in ("-1e-3", "2.0", '"2 ms"'):
        with pytest.raises(ScenarioError) as exc:
            parse_scenario(BASE.format(extra=f"control_latency_s = {bad}"))
        assert exc.value.key == "control_latency_s", str(exc.value)
    with pytest.raises(ScenarioError, match="kind"):
        parse_scenario('kind = "single_channel"\nduration_s = 1.0\ncontrol_latency_s = 0\n'
                       '[expectations]\nleg_rms_error_max_m = 1e-3\n')


def test_latency_raises_the_feedforward_controllers_error():
    """With the derived nominal lag (issue 17) the controllers' feedforward neither leads nor lags,
    so a control latency can only add error: six_dof_sine, 3 s, the rig's sensors (the same noise in
    both runs: one seed), worst-leg RMS after 1 s at 0 and 5 ms. Measured: AFSMC 0.454 -> 0.544 mm
    (+20 %), PFF 1.10 -> 1.85 mm (+68 %); required +10 % each (half AFSMC's rise; a latency not
    applied gives equal errors). On this short run the former 120 1/s lag still rises (+13 %); on
    the full 10 s run it fell with latency (docs/sensors.md, the full table)."""
    from stewart.scenario.overrides import with_values

    errors = {}
    for latency in (0.0, 5e-3):
        s = with_values(load_scenario(scenario_path("six_dof_sine")),
                        {"control_latency_s": latency, "duration_s": 3.0})
        for rec in run_prepared(prepare(s, ["afsmc", "pff"]), ["afsmc", "pff"]).runs:
            r = rec.result
            w = r.t >= 1.0
            errors[rec.controller, latency] = float(np.sqrt(np.mean((r.ref[w] - r.pos[w]) ** 2, axis=0)).max())
    for name in ("afsmc", "pff"):
        assert errors[name, 5e-3] > 1.10 * errors[name, 0.0], (name, errors)
