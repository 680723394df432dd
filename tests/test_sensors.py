"""The sensor model (stewart.sim.sensors): what every controller reads.

Checked against independent results: the velocity estimator's response against its closed form
H(z) and the analog prototype, its noise against the white-noise gain from a discrete Lyapunov
equation, the quantisation error against the uniform-noise formula q / sqrt(12); the compiled step
against its numpy twin; in the loop, that the controllers get the estimate (scipy's lfilter of the
measured length), not the simulator's joint velocity, and the transducers' pressures.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import scenario_path
from scipy import linalg, signal

from controllers.base import Controller
from stewart.core.errors import ConfigError, ScenarioError
from stewart.scenario.plan import prepare
from stewart.scenario.schema import load_scenario, parse_scenario
from stewart.sim import sensors
from stewart.sim.loop import simulate
from stewart.sim.sensors import SensorModel

DT = 5e-4


def _run_measure(sensor: SensorModel, x, v=None, p1=None, p2=None, seed=0, dt=DT):
    """measure() row by row over true series (n, 6); returns the measured (x, v, p1, p2) series."""
    n = x.shape[0]
    v = np.zeros_like(x) if v is None else v
    p1 = np.full_like(x, 5e6) if p1 is None else p1
    p2 = np.full_like(x, 4e6) if p2 is None else p2
    cfg = sensor.config(dt)
    noise = sensors.draw_noise(sensor, np.random.default_rng(seed), n)
    state = sensors.new_state(6)
    out = [np.empty_like(x) for _ in range(4)]
    for k in range(n):
        for arr, val in zip(out, sensors.measure(k, cfg, noise, x, v, p1[k], p2[k], state)):
            arr[k] = val
    return out, noise


def _coefficients(cutoff_hz=250.0, dt=DT):
    b0, b1, b2, a1, a2 = sensors.velocity_filter(cutoff_hz, dt)
    return np.array([b0, b1, b2]), np.array([1.0, a1, a2])


def _noise_gain(b, a) -> float:
    """sqrt(sum h^2) of H = b/a for white input: D^2 + C P C^T, P = A P A^T + B B^T (state space)."""
    A, B, C, D = signal.tf2ss(b, a)
    P = linalg.solve_discrete_lyapunov(A, B @ B.T)
    return float(np.sqrt(D[0, 0] ** 2 + (C @ P @ C.T)[0, 0]))


# ---------------------------------------------------------------- the velocity estimator
def test_estimator_frequency_response_matches_its_closed_form():
    """Exact sines through measure(): the steady-state gain and phase are H(e^{j w dt}) (to 1e-9,
    rounding), and H is the analog Butterworth differentiator within the bilinear transform's
    warping, |H_d - H_a| / |H_a| < (w dt)^2 / 4 (tan(w dt/2) = (w dt/2)(1 + (w dt)^2/12 + ...),
    and |d ln H / d ln w| <= 2 for this second-order filter)."""
    sensor = SensorModel(position_noise_m=0.0, quantization_m=0.0)
    coef = sensors.velocity_filter(250.0, DT)
    t = np.arange(8000) * DT
    for f in (0.5, 5.0, 28.0, 120.0, 250.0, 600.0):
        x = 1.3 + 1e-3 * np.sin(2 * np.pi * f * t)
        (_, v, _, _), _ = _run_measure(sensor, np.repeat(x[:, None], 6, axis=1))
        tail = slice(2000, None)  # the poles (radius 0.59) have died out after 2000 samples
        basis = np.c_[np.sin(2 * np.pi * f * t[tail]), np.cos(2 * np.pi * f * t[tail])]
        (c_s, c_c), *_ = np.linalg.lstsq(basis, v[tail, 0] / 1e-3, rcond=None)
        measured = c_s + 1j * c_c
        closed = sensors.frequency_response(coef, f, DT)
        assert abs(measured - closed) <= 1e-9 * abs(closed), (f, measured, closed)
        w = 2 * np.pi * f
        wc = 2 * np.pi * 250.0
        analog = wc**2 * 1j * w / (wc**2 - w**2 + 1j * math.sqrt(2) * wc * w)
        assert abs(closed - analog) < (w * DT) ** 2 / 4 * abs(analog), f
    # Low frequency: a derivative (gain 1 to 1e-6) delayed by the Butterworth's sqrt(2)/w_c = 0.90 ms.
    h1 = sensors.frequency_response(coef, 1.0, DT)
    assert abs(abs(h1) / (2 * np.pi) - 1) < 1e-6
    delay = (np.pi / 2 - np.angle(h1)) / (2 * np.pi)
    assert delay == pytest.approx(math.sqrt(2) / (2 * np.pi * 250.0), rel=1e-3)


def test_estimator_starts_at_rest_and_has_no_dc_gain():
    sensor = SensorModel(position_noise_m=0.0, quantization_m=0.0)
    x = np.full((50, 6), 1.35)
    (xm, v, _, _), _ = _run_measure(sensor, x)
    assert np.array_equal(xm, x) and np.all(v == 0.0)  # a leg at rest reads exactly zero speed


def test_noise_and_quantisation_against_their_closed_forms():
    """Dithered quantisation (noise 0.5 um, step 1 um) of a moving leg: the quantisation error is
    uniform, RMS q/sqrt(12), and the velocity noise is sqrt(sigma^2 + q^2/12) times the filter's
    white-noise gain. Tolerances: 4 standard deviations of the estimators (iid uniform error:
    std(RMS)/RMS = sqrt(4/5)/(2 sqrt(N)); filtered Gaussian-like noise: sqrt(2 sum rho_k^2 / N)/2,
    rho the filter's normalised autocorrelation)."""
    sensor = SensorModel()
    n, q, sig = 40000, sensor.quantization_m, sensor.position_noise_m
    t = np.arange(n) * DT
    x = 1.35 + 0.05 * np.sin(2 * np.pi * 0.37 * t)[:, None] + 0.01 * np.arange(6)[None, :]
    (xm, v, _, _), noise = _run_measure(sensor, x, seed=3)
    e_q = xm - (x + sig * noise[:, :6])
    assert np.all(np.abs(e_q) <= q / 2 * (1 + 1e-9))
    n_all = e_q.size
    tol_q = 4 * math.sqrt(0.8) / (2 * math.sqrt(n_all))
    assert np.sqrt(np.mean(e_q**2)) == pytest.approx(q / math.sqrt(12), rel=tol_q)

    b, a = _coefficients()
    exact = signal.lfilter(b, a, x - x[0], axis=0)  # the estimator on the exact length (from rest)
    resid = (v - exact)[200:]
    gain = _noise_gain(b, a)
    h = signal.lfilter(b, a, np.r_[1.0, np.zeros(400)])
    rho = np.correlate(h, h, "full")[h.size - 1:] / np.sum(h**2)
    tol_v = 4 * math.sqrt(2 * (2 * np.sum(rho**2) - 1) / resid.size) / 2
    expected = math.sqrt(sig**2 + q**2 / 12) * gain
    assert np.sqrt(np.mean(resid**2)) == pytest.approx(expected, rel=tol_v)
    assert expected == pytest.approx(0.366e-3, rel=2e-3)  # the figure docs/sensors.md quotes [m/s]


def test_compiled_sensor_step_equals_the_numpy_twin():
    rng = np.random.default_rng(5)
    n = 300
    x = 1.3 + np.cumsum(rng.normal(0, 1e-5, (n, 6)), axis=0)
    v = rng.normal(0, 0.1, (n, 6))
    p = rng.uniform(1e6, 2e7, (n, 6, 4))  # leg state columns: p1, p2, spool, spool rate
    for sensor in (SensorModel(), SensorModel.exact(), SensorModel(position_delay_s=2 * DT, velocity_noise_m_s=1e-3),
                   SensorModel(quantization_m=0.0, pressure_noise_pa=0.0, velocity_cutoff_hz=400.0)):
        cfg = sensor.config(DT)
        noise = sensors.draw_noise(sensor, np.random.default_rng(1), n)
        s_np, s_nb = sensors.new_state(6), sensors.new_state(6)
        out = [np.empty(6) for _ in range(4)]
        for k in range(n):
            ref = sensors.measure(k, cfg, noise, x, v, p[k, :, 0], p[k, :, 1], s_np)
            sensors.sense_row(k, cfg, noise, x, v, np.ascontiguousarray(p[k]), 0, 1, s_nb, *out)
            for a_, b_ in zip(ref, out):
                np.testing.assert_array_equal(a_, b_)


# ---------------------------------------------------------------- in the loop
class Probe(Controller):
    """Holds still and records what it is given (the reference loop calls compute)."""

    name = "probe"
    uses_pressures = True

    def __init__(self, n_channels, dt):
        super().__init__(n_channels, dt)
        self.seen = []

    def compute(self, t, x_ref, v_ref, a_ref, x, v, p1=None, p2=None):
        self.seen.append((x.copy(), v.copy(), p1.copy(), p2.copy()))
        return 0.5 * (x_ref - x) * 20.0


@pytest.fixture(scope="module")
def heave():
    s = load_scenario(scenario_path("heave_sine")).with_overrides(duration_s=0.4)
    return prepare(s, ["pid"])


def _probe_run(plan, sensor):
    probe = Probe(6, plan.control_dt_s)
    s = plan.scenario
    r = simulate(plan.platform, plan.trajectory, probe, duration_s=s.duration_s, hydraulics=s.hydraulics,
                 control_dt_s=plan.control_dt_s, seed=s.seed, references=plan.references,
                 hold_forces_n=plan.hold_forces_n, disturbances=dataclasses.replace(s.disturbances, sensor=sensor))
    seen = [np.array(a) for a in zip(*probe.seen)]
    return r, seen


def test_controllers_get_the_estimate_not_the_joint_velocity(heave):
    r, (x, v, p1, p2) = _probe_run(heave, SensorModel())
    assert np.array_equal(x, r.pos_measured) and np.array_equal(v, r.vel_measured)
    b, a = _coefficients(dt=heave.control_dt_s)
    for leg in range(6):  # scipy's filter, started at rest at the first measured length
        zi = signal.lfiltic(b, a, [0.0, 0.0], [x[0, leg], x[0, leg]])
        est, _ = signal.lfilter(b, a, x[:, leg], zi=zi)
        np.testing.assert_allclose(v[:, leg], est, rtol=0, atol=1e-9)  # float rounding of ~400 m/s terms
    assert not np.array_equal(v, r.vel)
    moving = r.t > 0.2
    err = v[moving] - r.vel[moving]
    assert np.sqrt(np.mean(err**2)) < 0.05 * np.sqrt(np.mean(r.vel[moving] ** 2))  # an estimate of it
    # pressures: the 1 kHz transducer lag (scipy's lfilter) plus 25 kPa of white noise
    alpha = -math.expm1(-2 * math.pi * 1000.0 * heave.control_dt_s)
    for measured, true in ((p1, r.p1), (p2, r.p2)):
        lagged = np.empty_like(true)
        for leg in range(6):
            lagged[:, leg], _ = signal.lfilter([alpha], [1, alpha - 1], true[:, leg], zi=[(1 - alpha) * true[0, leg]])
        resid = measured - lagged
        tol = 4 / math.sqrt(2 * resid.size)  # std of an RMS estimate of N Gaussian samples, 4 sigma
        assert np.sqrt(np.mean(resid**2)) == pytest.approx(25e3, rel=tol)
        assert abs(np.mean(resid)) < 4 * 25e3 / math.sqrt(resid.size)


def test_ideal_sensors_give_the_exact_signals(heave):
    r, (x, v, p1, p2) = _probe_run(heave, SensorModel.exact())
    assert np.array_equal(x, r.pos) and np.array_equal(v, r.vel)
    assert np.array_equal(p1, r.p1) and np.array_equal(p2, r.p2)
    assert r.pos_measured is None and r.vel_measured is None


def test_length_delay_in_control_periods(heave):
    dt = heave.control_dt_s
    r, (x, _, _, _) = _probe_run(heave, SensorModel(position_noise_m=0.0, quantization_m=0.0,
                                                    position_delay_s=3 * dt))
    assert np.array_equal(x[3:], r.pos[:-3]) and np.array_equal(x[:3], r.pos[[0, 0, 0]])


def test_every_controller_sees_the_same_noise(heave):
    sensor = SensorModel(quantization_m=0.0)
    r1, _ = _probe_run(heave, sensor)
    s = heave.scenario
    r2 = simulate(heave.platform, heave.trajectory, heave.controller("pid"), duration_s=s.duration_s,
                  hydraulics=s.hydraulics, control_dt_s=heave.control_dt_s, seed=s.seed,
                  references=heave.references, hold_forces_n=heave.hold_forces_n,
                  disturbances=dataclasses.replace(s.disturbances, sensor=sensor))
    assert not np.array_equal(r1.pos, r2.pos)
    np.testing.assert_allclose(r1.pos_measured - r1.pos, r2.pos_measured - r2.pos, rtol=0, atol=1e-15)


# ---------------------------------------------------------------- scenario keys
SCENARIO = """\
duration_s = 0.2
control_dt_s = {dt}
[trajectory]
type = "hold"
[disturbances.sensor]
{sensor}
[expectations]
leg_rms_error_max_m = 1e-3
"""


def test_scenario_sensor_keys_and_errors():
    s = parse_scenario(SCENARIO.format(dt=1e-3, sensor="ideal = true"))
    assert s.disturbances.sensor == SensorModel.exact()
    s = parse_scenario(SCENARIO.format(dt=1e-3, sensor="quantization_m = 2e-6\npressure_bandwidth_hz = 500.0"))
    assert s.disturbances.sensor == SensorModel(quantization_m=2e-6, pressure_bandwidth_hz=500.0)
    with pytest.raises(ScenarioError, match=r"\[disturbances\.sensor\.ideal\].*quantization_m"):
        parse_scenario(SCENARIO.format(dt=1e-3, sensor="ideal = true\nquantization_m = 1e-6"))
    with pytest.raises(ScenarioError, match=r"\[disturbances\.sensor\.ideal\].*true or false"):
        parse_scenario(SCENARIO.format(dt=1e-3, sensor="ideal = 1"))
    # checks that need the control period: in prepare, before any simulation
    with pytest.raises(ScenarioError, match=r"\[disturbances\.sensor\.velocity_cutoff_hz\].*quarter"):
        prepare(parse_scenario(SCENARIO.format(dt=1e-3, sensor="velocity_cutoff_hz = 300.0")))
    with pytest.raises(ScenarioError, match=r"\[disturbances\.sensor\.position_delay_s\].*whole multiple"):
        prepare(parse_scenario(SCENARIO.format(dt=1e-3, sensor="position_delay_s = 1.5e-3")))


def test_default_cutoff_follows_the_control_rate():
    s = SensorModel()
    assert s.cutoff_hz(5e-4) == 250.0 and s.cutoff_hz(1e-4) == 250.0
    assert s.cutoff_hz(1e-3) == 125.0 and s.cutoff_hz(2e-3) == 62.5  # an eighth of the rate
    with pytest.raises(ConfigError, match="velocity_cutoff_hz"):
        SensorModel(velocity_cutoff_hz=600.0).cutoff_hz(5e-4)
    with pytest.raises(ConfigError, match="ideal"):
        SensorModel(ideal="yes")


def test_the_noise_drawn_on_the_set_ups_thread_is_draw_noises():
    """run_setup._Background fills the run's noise on another thread: the numbers of
    draw_noise(rng(seed)) bit for bit (one process), the recorder's buffers touched, and what the
    thread raises comes back from wait()."""
    from stewart.sim.recorder import Recorder
    from stewart.sim.run_setup import _Background

    sensor = SensorModel()
    assert sensor.noisy
    rec = Recorder(5000, 6, 25, 24, 6)
    rec.qpos[:] = 7.0  # fresh pages read 0 anyway: mark them to see which entries the touch writes
    bg = _Background(sensor, np.random.default_rng(11), 5000, rec)
    bg.wait()
    np.testing.assert_array_equal(bg.noise, sensors.draw_noise(sensor, np.random.default_rng(11), 5000))
    flat = rec.qpos.reshape(-1)
    touched = np.flatnonzero(flat == 0.0)  # one write per 4 KiB page (512 doubles), nothing else
    np.testing.assert_array_equal(touched, np.arange(0, flat.size, 512))
    exact = _Background(SensorModel.exact(), np.random.default_rng(11), 5000, rec)
    exact.wait()
    assert exact.noise.shape == (1, sensors.N_NOISE) and not exact.noise.any()

    class Broken(Recorder):
        def touch(self):
            raise MemoryError("no pages")

    failing = _Background(sensor, np.random.default_rng(11), 10, Broken(10, 6, 1, 1))
    with pytest.raises(MemoryError, match="no pages"):
        failing.wait()
