"""The classical washout alone (stewart.cueing): the closed-form tilt check, the compiled twin, the
closed-form frequency response, and set points that are the filter states' own derivatives."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stewart.core.errors import ConfigError
from stewart.cueing import (
    ClassicalWashout,
    VehicleMotion,
    classical_response,
    cueing_trajectory,
    manoeuvre,
    pose_cues,
)
from stewart.cueing.vehicle import GRAVITY_M_S2

G = GRAVITY_M_S2
RATE_LIMIT = math.radians(3.0)
ACC_LIMIT = math.radians(10.0)


@pytest.fixture(scope="module")
def sustained():
    """2 m/s^2 surge specific force held 40 s (the bundled `step` manoeuvre) through the defaults."""
    vehicle = manoeuvre("step", {"f_x": 2.0, "hold_s": 40.0, "tail_s": 0.0})
    traj = cueing_trajectory(vehicle, "classical", period_s=1e-3)
    return vehicle, traj


def test_sustained_surge_settles_at_the_closed_form_tilt(sustained):
    _vehicle, traj = sustained
    t = traj.t_s
    q, qd, qdd = traj.offsets(t)
    tilt = math.degrees(math.asin(2.0 / G))  # 11.76 deg at the model's g = 9.81 (11.77 at 9.80665)
    assert tilt == pytest.approx(11.77, abs=0.01)
    # Settled: pitch (nose up is negative about y-left) equals the closed form; tolerance: the
    # tracker's exponential tail after 40 s, far below 1e-6 deg.
    assert math.degrees(-q[-1, 4]) == pytest.approx(tilt, abs=1e-6)
    # Felt along the cab's x axis: g sin(tilt) = 2 m/s^2 (the issue asks within 5 %).
    f, _w = pose_cues(traj.sample(t[-1:]), (0.0, 0.0, 1.0))
    assert f[0, 0] == pytest.approx(2.0, rel=1e-6)
    # Never faster than the tilt rate limit, never more than the acceleration limit, at every
    # cueing state (rounding only); in between, the quintic through the states (sampled 4x finer)
    # bulges by O(a_lim h / 8) where the acceleration switches: 2e-6 of the limit, measured.
    fine = np.arange(0.0, t[-1], 2.5e-4)
    _qf, qdf, _ = traj.offsets(fine)
    assert np.max(np.abs(qd[:, 4])) <= RATE_LIMIT * (1 + 1e-12)
    assert np.max(np.abs(qdf[:, 4])) <= RATE_LIMIT * (1 + 1e-5)
    assert np.max(np.abs(qdd[:, 4])) <= ACC_LIMIT * (1 + 1e-12)
    # ...so it takes at least tilt / rate limit (3.92 s) after the ramp starts to get there.
    reached = t[np.argmax(-q[:, 4] >= math.radians(tilt) * (1 - 1e-3))]
    assert reached - 1.0 >= tilt / 3.0
    # The platform's position washes back to neutral (w_b = 0.25 rad/s: e^-10 after 40 s, plus
    # the tilt's own input to the surge channel): under 1 mm.
    assert np.max(np.abs(q[-1, :3])) < 1e-3
    assert np.max(np.abs(q[:, 0])) > 0.05  # it did move: the onset cue


def test_compiled_steps_equal_the_numpy_step():
    rng = np.random.default_rng(3)
    n = 1500
    t = np.arange(n) * 1e-3
    f = np.c_[2 * np.sin(3 * t), 1.5 * np.sin(2 * t + 1), G + np.sin(5 * t)] + 0.3 * rng.standard_normal((n, 3))
    w = np.c_[0.3 * np.sin(4 * t), 0.2 * np.cos(3 * t), 0.4 * np.sin(t)]
    params = {"tilt_limit_deg": 8.0, "specific_force_limit_m_s2": [2.5, 2.5, 2.5]}  # the limits act too
    a = ClassicalWashout.from_dict(params, 1e-3)
    b = ClassicalWashout.from_dict(params, 1e-3)
    steps = [a.step(f[k], w[k]) for k in range(n)]
    q, qd, qdd = b.run(f, w)
    for i, arr in enumerate((q, qd, qdd)):
        want = np.array([s[i] for s in steps])
        # Same operations in another order of summation: rounding (1e-12 of the largest value).
        assert np.allclose(arr, want, rtol=0, atol=1e-12 * max(1.0, np.abs(want).max()))
    assert np.allclose(a.x_t, b.x_t, atol=1e-12) and np.allclose(a.tilt, b.tilt, atol=1e-15)


def _sine_response(inp: str, out: str, w: float, h: float, amp: float, r=(0.0, 0.0, 1.0)):
    j = ("f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z").index(inp)
    periods = 6
    dur = periods * 2 * math.pi / w + 45.0  # the slowest pole (w_b = 0.25 rad/s) settles to e^-11
    t = np.arange(0.0, dur, h)
    f = np.zeros((t.size, 3))
    f[:, 2] = G
    om = np.zeros((t.size, 3))
    (f if j < 3 else om)[:, j % 3] += amp * np.sin(w * t)
    traj = cueing_trajectory(VehicleMotion(t, f, om), "classical", period_s=h, duration_s=dur)
    # The last whole periods, at the cueing instants (the states themselves), every 4th.
    n_last = int(round(periods * 2 * math.pi / w / h))
    ts = traj.t_s[-n_last - 1:-1:4] if n_last % 4 == 0 else traj.t_s[-n_last - 1:-1]
    fc, wc = pose_cues(traj.sample(ts), r)
    q, _, _ = traj.offsets(ts)
    y = {"f_x": fc[:, 0], "f_z": fc[:, 2] - G, "omega_y": wc[:, 1], "pitch": q[:, 4], "x": q[:, 0]}[out]
    return 2 * np.mean(y * np.exp(-1j * w * ts)) / (-1j) / amp


@pytest.mark.parametrize("inp, out, amp", [
    ("f_x", "f_x", 0.05), ("omega_y", "omega_y", 0.01),
    pytest.param("f_x", "pitch", 0.05, marks=pytest.mark.slow), pytest.param("f_z", "f_z", 0.2, marks=pytest.mark.slow),
    pytest.param("f_x", "x", 0.05, marks=pytest.mark.slow)])
def test_closed_form_response_matches_the_sampled_washout(inp, out, amp):
    """At 1 ms the sampled algorithm is within 0.5 % of the closed form at 0.5 and 2 rad/s (the
    zero-order hold's error, first order in the period; small amplitudes: no limit acts)."""
    for w in (0.5, 2.0):
        closed = classical_response([w], {}, (0.0, 0.0, 1.0)).get(out, inp)[0] * np.exp(-0.5j * w * 1e-3)
        sim = _sine_response(inp, out, w, 1e-3, amp)
        # 0.5 % of the response, or 5e-4 per unit input where the response itself is small (f_z at
        # 0.5 rad/s is 0.034: the hold's absolute error, 2.5e-4, measured, dominates there).
        assert abs(sim - closed) < max(5e-3 * abs(closed), 5e-4), (w, sim, closed)


def test_closed_form_is_the_limit_of_shorter_periods():
    """The lever-arm term (pitch acceleration x head height) at 15.85 rad/s converges to the closed
    form linearly in the cueing period: halving it halves the error (ratio 0.5 +- 0.05)."""
    w = 15.85
    closed = classical_response([w], {}, (0.0, 0.0, 1.0)).get("f_x", "omega_y")[0]
    err = [abs(_sine_response("omega_y", "f_x", w, h, 0.01) - closed * np.exp(-0.5j * w * h)) / abs(closed)
           for h in (1e-3, 5e-4)]
    assert err[1] / err[0] == pytest.approx(0.5, abs=0.05)
    assert err[0] < 0.06


def test_set_points_are_consistent_derivatives():
    """Velocities and accelerations are the states' (no differencing); check them against central
    differences of the sampled pose (an independent method): agreement to O(dt^2) plus the
    accelerations' steps at the cueing instants."""
    vehicle = manoeuvre("lane_change")
    traj = cueing_trajectory(vehicle, "classical", period_s=1e-3)
    t = np.arange(1.0, 6.0, 1e-4)
    q, qd, qdd = traj.offsets(t)
    dt = t[1] - t[0]
    fd_v = (q[2:] - q[:-2]) / (2 * dt)
    fd_a = (qd[2:] - qd[:-2]) / (2 * dt)
    # Velocities: 1e-4 of each axis's largest (the central difference's O(dt^2) error near the tilt
    # tracker's acceleration steps is the largest term, 2.5e-5 of it, measured).
    assert np.all(np.max(np.abs(fd_v - qd[1:-1]), axis=0) < 1e-4 * np.abs(qd).max(axis=0))
    # Accelerations step at the cueing instants (the held input feeds through), so check them
    # integrated instead: the trapezoid integral of the acceleration over 5 s equals the change of
    # the velocity (the quadrature's error at 0.1 ms: 1e-6 of the velocity scale).
    change = np.trapezoid(qdd, t, axis=0)
    assert np.allclose(change, qd[-1] - qd[0], rtol=0, atol=1e-6 * max(1.0, np.abs(qd).max()))
    del fd_a
    # At its own instants the trajectory returns the algorithm's states themselves.
    k = np.arange(1000, 1010)
    qk, _qdk, qddk = traj.offsets(traj.t_s[k])
    assert np.array_equal(qk, traj.offsets_grid[k]) and np.array_equal(qddk, traj.accelerations_grid[k])


def test_parameters_are_validated_with_their_key():
    with pytest.raises(ConfigError) as exc:
        ClassicalWashout.from_dict({"tilt_rate_limit_deg_s": -1.0}, 1e-3)
    assert exc.value.key == "tilt_rate_limit_deg_s"
    with pytest.raises(ConfigError) as exc:
        ClassicalWashout.from_dict({"translational_omega_rad_s": [2.5, "x", 2.5]}, 1e-3)
    assert exc.value.key == "translational_omega_rad_s[1]"
    with pytest.raises(ConfigError, match="unknown key"):
        ClassicalWashout.from_dict({"tilt_rate": 3.0}, 1e-3)


def test_docs_list_every_key_with_its_default():
    """docs/cueing.md's tables name every parameter of both algorithms (the defaults cannot drift)."""
    from pathlib import Path

    from stewart.cueing import CLASSICAL_PARAMS, MPC_PARAMS

    text = (Path(__file__).resolve().parents[1] / "docs" / "cueing.md").read_text()
    rows = {line.split("|")[1].strip(): line for line in text.splitlines() if line.startswith("| `")}
    for spec in (CLASSICAL_PARAMS, MPC_PARAMS):
        for key, p in spec.items():
            row = next((r for k, r in rows.items() if f"`{key}`" in k), None)
            assert row is not None, key
            if "," in row.split("|")[1]:  # a row shared by several keys (the tilt limits)
                continue
            want = p.default if isinstance(p.default, tuple) else (p.default,)
            cell = row.split("|")[3]
            got = [float(v) for v in cell.replace("[", "").replace("]", "").split(",")]
            assert np.allclose(got, want[: len(got)] if len(got) < len(want) else want, rtol=2e-3), key
