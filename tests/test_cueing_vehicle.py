"""Vehicle motion in: the CSV reader (limits, errors), the bundled vehicle models against closed
forms, and the bundled JSBSim take-off."""

from __future__ import annotations

import importlib.util
import math

import numpy as np
import pytest

from stewart.assets import scenarios_dir
from stewart.core.errors import ConfigError
from stewart.cueing import VehicleMotion, manoeuvre, read_vehicle_csv, write_vehicle_csv
from stewart.cueing.manoeuvres import MANOEUVRES, _bicycle
from stewart.cueing.params import parse
from stewart.cueing.vehicle import GRAVITY_M_S2


def test_csv_round_trip_and_interpolation(tmp_path):
    t = np.linspace(0.0, 2.0, 21)
    f = np.c_[np.sin(t), np.cos(t), GRAVITY_M_S2 + 0.1 * t]
    w = np.c_[0.1 * t, -0.2 * t, 0.3 * np.sin(t)]
    v = VehicleMotion(t, f, w)
    path = tmp_path / "v.csv"
    write_vehicle_csv(path, v)
    back = read_vehicle_csv(path)
    assert np.array_equal(back.t_s, t) and np.array_equal(back.specific_force_m_s2, f)
    fm, wm = back.at([0.05, -1.0, 5.0])  # linear between samples, held outside
    assert fm[0, 0] == pytest.approx(0.5 * (f[0, 0] + f[1, 0]), rel=1e-12)
    assert np.array_equal(fm[1], f[0]) and np.array_equal(wm[2], w[-1])


@pytest.mark.parametrize("text, match", [
    ("t_s,f_x,f_y,f_z,omega_x,omega_y\n0,0,0,9.81,0,0\n", "missing column"),
    ("t_s,f_x,f_y,f_z,omega_x,omega_y,omega_z,speed\n", "unknown column"),
    ("t_s,f_x,f_y,f_z,omega_x,omega_y,omega_z\n0,0,0,9.81,0,0,0\n1,nan,0,9.81,0,0,0\n", "row 3, column f_x"),
    ("t_s,f_x,f_y,f_z,omega_x,omega_y,omega_z\n0,0,0,9.81,0,0,0\n0,0,0,9.81,0,0,0\n", "strictly increasing"),
    ("t_s,f_x,f_y,f_z,omega_x,omega_y,omega_z\n0,0,0,9.81,0,0,1e5\n1,0,0,9.81,0,0,0\n", "column omega_z"),
    ("t_s,f_x,f_y,f_z,omega_x,omega_y,omega_z\n0,0,0,9.81,0,0,0\n", "at least 2"),
])
def test_csv_errors_name_the_row_and_column(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match) as exc:
        read_vehicle_csv(path)
    assert exc.value.key == "path" and str(path) in str(exc.value)


def test_csv_refuses_a_folder_and_a_fifo(tmp_path):
    with pytest.raises(ConfigError, match="folder"):
        read_vehicle_csv(tmp_path)
    fifo = tmp_path / "pipe"
    import os

    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="not a regular file"):
        read_vehicle_csv(fifo)


def test_bicycle_model_steady_state_yaw_rate_gain():
    """Constant steering: the linear single-track model settles at the closed-form yaw-rate gain
    r / delta = U / (L + K U^2), K = m (l_r C_r - l_f C_f) / (L C_f C_r) (understeer gradient)."""
    p = parse(MANOEUVRES["lane_change"], {}, "test")
    steer = np.full(20000, 0.01)  # 20 s at 1 ms
    states, _rates, _ = _bicycle(p, steer, 1e-3)
    m, lf, lr, cf, cr, u = (p["mass_kg"], p["front_axle_m"], p["rear_axle_m"], p["front_stiffness_n_rad"],
                            p["rear_stiffness_n_rad"], p["speed_m_s"])
    big_l = lf + lr
    k = m * (lr * cr - lf * cf) / (big_l * cf * cr)
    assert states[-1, 1] == pytest.approx(0.01 * u / (big_l + k * u * u), rel=1e-9)  # settled: e^-100


def test_lane_change_and_braking_closed_forms():
    lc = manoeuvre("lane_change", {"peak_lateral_m_s2": 2.5})
    fy = lc.specific_force_m_s2[:, 1]
    # Peak set by the linear part; the r^2 d_y term of the head offset adds < 1 % (docstring).
    assert np.max(np.abs(fy)) == pytest.approx(2.5, rel=0.01)
    assert np.allclose(lc.specific_force_m_s2[:, 2], GRAVITY_M_S2) and np.abs(fy[-1]) < 1e-3  # back to rest
    br = manoeuvre("braking", {"deceleration_m_s2": 5.0, "speed_m_s": 15.0, "onset_s": 0.5})
    a = -br.specific_force_m_s2[:, 0]
    dv = np.trapezoid(a, br.t_s)  # the speed it loses is the speed it had
    assert dv == pytest.approx(15.0, rel=1e-3)
    assert a.max() == pytest.approx(5.0) and a[-1] == 0.0
    st = manoeuvre("step", {"f_x": 2.0, "ramp_s": 0.5, "hold_s": 3.0, "tail_s": 0.0})
    assert st.specific_force_m_s2[-1, 0] == pytest.approx(2.0) and st.specific_force_m_s2[0, 0] == 0.0


def test_manoeuvre_errors_name_the_key():
    with pytest.raises(ConfigError) as exc:
        manoeuvre("lane_change", {"speed_m_s": -3.0})
    assert exc.value.key == "speed_m_s"
    with pytest.raises(ConfigError, match="use one of"):
        manoeuvre("drift")


def test_bundled_takeoff_starts_at_rest_and_accelerates():
    v = read_vehicle_csv(scenarios_dir() / "data" / "takeoff_737.csv")
    f, w = v.specific_force_m_s2, v.angular_rate_rad_s
    # At rest on its gear (1 s of idle): 1 g up, and g sin(attitude) forward (the 737 sits ~0.45 deg
    # nose up on the ground: 0.077 m/s^2).
    assert np.linalg.norm(f[0]) == pytest.approx(GRAVITY_M_S2, rel=2e-3)
    assert f[0, 0] == pytest.approx(GRAVITY_M_S2 * math.sin(math.radians(0.45)), abs=0.01)
    # Ground roll at full thrust: 2.5-4 m/s^2 (a 737's take-off acceleration, ~0.3 g), then a
    # nose-up rotation (negative pitch rate about y-left) before the end.
    roll = (v.t_s > 12.0) & (v.t_s < 25.0)  # after the engines' spool-up, before rotation
    assert 2.5 < f[roll, 0].min() and f[roll, 0].max() < 4.0
    assert w[:, 1].min() < -0.03 and np.abs(w[:, 0]).max() < 1e-3


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("jsbsim") is None, reason="jsbsim not installed ([flight] extra)")
def test_takeoff_csv_is_what_the_script_writes(tmp_path):
    """JSBSim is deterministic: the script reproduces the bundled file (same JSBSim version)."""
    import subprocess
    import sys

    from stewart.assets import scenarios_dir as sd

    script = sd().parents[1] / "scripts" / "make_takeoff_csv.py"
    if not script.is_file():
        pytest.skip("scripts/ is not part of an installed package")
    out = tmp_path / "t.csv"
    subprocess.run([sys.executable, str(script), "--out", str(out)], check=True, capture_output=True)
    assert out.read_text() == (sd() / "data" / "takeoff_737.csv").read_text()


def test_random_manoeuvre_is_seeded_band_limited_and_at_rest_outside():
    a = manoeuvre("random", {"seed": 3, "duration_s": 30.0})
    b = manoeuvre("random", {"seed": 3, "duration_s": 30.0})
    c = manoeuvre("random", {"seed": 4, "duration_s": 30.0})
    t = np.arange(0.0, a.duration_s, 1e-3)
    fa, wa = a.at(t)
    assert np.array_equal(fa, b.at(t)[0]) and not np.allclose(fa, c.at(t)[0])
    rest = (t < 1.0) | (t > 31.0)  # lead_s 1 s, the motion 30 s, then the tail
    assert np.allclose(fa[rest], [0.0, 0.0, 9.81], atol=1e-12) and np.allclose(wa[rest], 0.0, atol=1e-12)
    inner = (t > 2.0) & (t < 30.0)  # past the 1 s fades: the RMS asked for, within 10 % (the scale
    # is set over the whole 30 s, the inner 28 s differ by the noise's own variance estimate)
    got = np.concatenate([(fa - [0.0, 0.0, 9.81])[inner].std(axis=0), np.degrees(wa[inner].std(axis=0))])
    assert np.allclose(got, [1.0, 1.0, 0.3, 2.0, 2.0, 5.0], rtol=0.10), got
    # Band-limited: the 0.5 Hz second-order low-pass leaves < 1 % of the power above 5 Hz.
    spec = np.abs(np.fft.rfft(fa[inner, 0])) ** 2
    freq = np.fft.rfftfreq(int(inner.sum()), 1e-3)
    assert spec[freq > 5.0].sum() < 0.01 * spec.sum()
