"""The qualification battery's signal processing (stewart.scenario.qualify.analysis and signals),
each on a signal with a known answer. No simulation: these run in well under a second."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.signal import lsim

from stewart.motion.base import _rpy_rates, _smoothstep
from stewart.motion.periodic import SumOfSines
from stewart.scenario.freqresp import analyse, design_multisine, schroeder_phases
from stewart.scenario.qualify import analysis
from stewart.scenario.qualify.signals import AccelerationDoublet, Delayed, minimum_jerk_peaks

DT = 5e-4  # [s] the bundled scenarios' control period


def _t(duration: float) -> np.ndarray:
    return np.arange(round(duration / DT) + 1) * DT


def test_noise_ratio_of_a_known_harmonic():
    # a third harmonic of 10 % amplitude and an offset: the ratio is the harmonic's RMS over the
    # fundamental's, 0.1 exactly (whole periods: the basis is orthogonal to 1e-12)
    t = _t(4.0)
    w = 2 * math.pi * 1.0
    a = 0.3 + 2.0 * np.sin(w * t + 0.4) + 0.2 * np.sin(3 * w * t)
    sl = analysis.whole_periods(t, 0.0, 1.0)
    amp, phase, _ = analysis.fundamental(t[sl], a[sl], 1.0)
    assert amp == pytest.approx(2.0, rel=1e-9)
    assert phase == pytest.approx(0.4, abs=1e-9)
    assert analysis.noise_ratio(t[sl], a[sl], 1.0) == pytest.approx(0.1, rel=1e-6)


def test_turnaround_bump_is_found_at_the_reversals_only():
    # position A sin(wt): velocity reverses at wt = pi/2 + k pi; a Gaussian bump of 0.05 there
    t = _t(4.0)
    f, w = 0.5, math.pi
    v_cmd = np.cos(w * t)
    a = -(w**2) * np.sin(w * t)
    reversals = (0.5 + np.arange(4)) / (2 * f)
    bump = sum(0.05 * np.exp(-(((t - tr) / 0.01) ** 2)) for tr in reversals)
    inside, outside = analysis.turnaround_bump(t, a + bump, v_cmd, f)
    # the fitted fundamental absorbs a little of the bumps (their share at f): 2 % of 0.05
    assert inside == pytest.approx(0.05, rel=0.02)
    assert outside < 1e-3 * 0.05 + 2e-3  # what the fit leaks outside the windows
    clean_in, clean_out = analysis.turnaround_bump(t, a, v_cmd, f)
    assert clean_in < 1e-9 and clean_out < 1e-9


@pytest.mark.parametrize("phi", [0.01, 0.2])
def test_hysteresis_of_a_pure_phase_lag_is_its_sine(phi):
    t = _t(10.0)
    w = 2 * math.pi * 0.1
    x, v = np.sin(w * t), np.cos(w * t)
    y = 0.8 * np.sin(w * t - phi)
    assert analysis.hysteresis(x, y, v) == pytest.approx(math.sin(phi), rel=1e-6)


def test_hysteresis_of_backlash():
    # a play (backlash) of total width b: the output lags the input by b/2 each way; at the input's
    # mid level the loop is b wide, and the output spans 2A - b
    t = _t(20.0)
    w = 2 * math.pi * 0.1
    A, b = 1.0, 0.1
    x, v = A * np.sin(w * t), np.cos(w * t)
    y = np.empty_like(x)
    y[0] = x[0] - b / 2
    for k in range(1, len(x)):
        y[k] = min(max(y[k - 1], x[k] - b / 2), x[k] + b / 2)
    sl = slice(round(2.5 / DT), None)  # after the first reversal the loop is periodic
    assert analysis.hysteresis(x[sl], y[sl], v[sl]) == pytest.approx(b / (2 * A - b), rel=1e-3)


def test_crossing_times_of_a_first_order_lag_and_a_pure_delay():
    t = _t(2.0)
    tau, t0, delay = 0.05, 0.5, 0.012
    lag = np.where(t >= t0, 1.0 - np.exp(-(t - t0) / tau), 0.0)
    assert analysis.crossing_time(t, lag, t0, 1.0 - math.exp(-1.0)) == pytest.approx(tau, abs=DT / 10)
    late = np.where(t >= t0 + delay, 1.0, 0.0)
    assert analysis.crossing_time(t, -2.0 * late, t0, -0.2) == pytest.approx(delay, abs=DT)
    # noise spikes shorter than the hold are not a crossing
    spiky = lag.copy()
    spiky[round(0.51 / DT)] = 5.0
    assert analysis.crossing_time(t, spiky, t0, 0.632, hold_s=0.01) == pytest.approx(tau, abs=DT / 10)
    assert math.isnan(analysis.crossing_time(t, 0.1 * lag, t0, 0.5))


def test_plateau_of_a_saturated_move():
    t = _t(2.0)
    v = np.clip(40.0 * (t - 0.5), 0.0, 0.8) * (t < 1.5) + 0.01 * np.sin(50 * t) * (t > 0.6) * (t < 1.4)
    v[(t > 0.52) & (t < 0.53)] = 0.9  # an overshoot at the start
    a = np.gradient(v, DT)
    assert analysis.plateau(v, a, 1.0) == pytest.approx(0.8, abs=0.011)
    assert math.isnan(analysis.plateau(v, a, -1.0))


def test_minimum_jerk_peaks_match_sampling():
    # the blend of stewart.motion's steps, sampled finely: its peaks are the closed forms
    t = _t(3.0)
    _x, xd, xdd = _smoothstep(t, 1.0, 1.5)
    v, a = minimum_jerk_peaks(0.3, 1.5)
    assert np.abs(0.3 * xd).max() == pytest.approx(v, rel=1e-6)
    assert np.abs(0.3 * xdd).max() == pytest.approx(a, rel=1e-5)


def test_acceleration_doublet_returns_to_rest_and_integrates():
    traj = AccelerationDoublet(direction=(0, 0, 1, 0, 0, 0), acceleration=0.2, start_s=0.5, pulse_s=0.7)
    t = _t(4.0)
    x, v, s = traj.profile(t)
    assert x.max() == pytest.approx(0.2 * 0.7**2, rel=1e-6)
    end = t >= 0.5 + 4 * 0.7
    assert np.abs(x[end]).max() < 1e-12 and np.abs(v[end]).max() < 1e-12
    assert np.allclose(np.gradient(x, DT)[5:-5], v[5:-5], atol=0.2 * DT)  # steps of s: O(a dt) at edges
    assert np.allclose(np.cumsum(s) * DT, v, atol=0.2 * DT * 2)
    q, _qd, _qdd = traj.offsets(t)
    assert np.array_equal(q[:, 2], x) and np.all(q[:, [0, 1, 3, 4, 5]] == 0.0)


def test_delayed_holds_then_follows():
    inner = SumOfSines(components={"z": [(0.01, 1.0, 0.0)]}, fade_in_s=0.5)
    traj = Delayed(inner=inner, delay_s=1.0)
    t = _t(3.0)
    q, _, _ = traj.offsets(t)
    q_in, _, _ = inner.offsets(t - 1.0)
    assert np.all(q[t < 1.0] == 0.0)
    assert np.array_equal(q[t >= 1.0], q_in[t >= 1.0])


def test_euler_rates_invert_the_trajectories_map():
    rng = np.random.default_rng(3)
    ang = rng.uniform(-0.5, 0.5, (50, 3))
    rate = rng.normal(size=(50, 3))
    omega, _ = _rpy_rates(ang, rate, np.zeros_like(rate))
    assert np.allclose(analysis.euler_rates(ang, omega), rate, atol=1e-12)


def test_platform_motion_recovers_a_combined_trajectory():
    # a fake result whose pose and free-joint velocity are a trajectory's own samples: the offsets
    # and rates come back exactly, the accelerations to the differencing error O(w^2 dt^2)
    home = (0.0, 0.0, 1.3)
    traj = SumOfSines(components={ax: [(a, f, 0.3)] for ax, a, f in
                                  (("x", 0.05, 0.7), ("z", 0.02, 1.1), ("roll", 0.1, 0.5), ("pitch", 0.08, 0.9),
                                   ("yaw", 0.12, 0.6))}, fade_in_s=0.0, home_position=home)
    t = _t(2.0)
    s = traj.sample(t)
    rot = s.rotation_matrices()
    qvel = np.zeros((len(t), 6))
    qvel[:, :3] = s.linear_velocity
    qvel[:, 3:] = np.einsum("nji,nj->ni", rot, s.angular_velocity)  # body-frame angular velocity
    result = SimpleNamespace(t=t, pose=s.pose7, qvel=qvel)
    motion = analysis.platform_motion(result, SimpleNamespace(free_dof_adr=0), [*home, 1, 0, 0, 0], band_hz=None)
    q, qd, qdd = traj.offsets(t)
    assert np.allclose(motion["position"], q, atol=1e-12)
    assert np.allclose(motion["velocity"], qd, atol=1e-10)
    inner = slice(2, -2)  # one-sided differences at the ends
    assert np.allclose(motion["acceleration"][inner], qdd[inner], atol=1e-5)


def test_multisine_describing_function_of_a_known_linear_plant():
    # freqresp's multisine and analysis on a second-order plant w^2/(s^2 + 2 z w s + w^2) simulated
    # by scipy: gain and phase equal the closed form at every line (leakage-free window)
    wn, zeta = 2 * math.pi * 6.0, 0.4
    df, lines = design_multisine(0.5, 20.0, 12)
    f = lines * df
    phases = schroeder_phases(len(lines))
    t = _t(1.0 + 1.0 / df)
    x = sum(1e-3 * np.sin(2 * math.pi * fk * t + p) for fk, p in zip(f, phases))
    _, y, _ = lsim(([wn**2], [1.0, 2 * zeta * wn, wn**2]), x, t)
    res = analyse(t, x, y, df, lines, 1.0)
    w = 2 * math.pi * f
    h = wn**2 / ((1j * w) ** 2 + 2j * zeta * wn * w + wn**2)
    # lsim holds the input linearly between samples: the sampled sine's first-order hold scales
    # each line by sinc^2(w dt / 2) (3e-3 dB at 20 Hz), with no phase
    h = h * np.sinc(w * DT / (2 * math.pi)) ** 2
    # left: the start transient, decayed by exp(-zeta wn 1 s) = 3e-7 over the 1 s settling
    assert np.allclose(res["gain_db"], 20 * np.log10(np.abs(h)), atol=1e-5)
    assert np.allclose(res["phase_deg"], np.degrees(np.unwrap(np.angle(h))), atol=1e-5)
    assert min(res["coherence"]) > 0.999999
