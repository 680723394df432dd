"""Oil: air-in-oil bulk modulus, omega_h(p) of a leg, the cavitation floor, its cavity and the
refill on recompression (issue 16, defect 1), the pressure step's oil balance with E(p)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.hydraulics import HydraulicLegs, chamber_volumes
from stewart.physics.oil import (
    ATMOSPHERE_PA,
    OilParams,
    effective_bulk_modulus,
    hydraulic_natural_frequency,
)

P = HydraulicParams()
E0 = P.bulk_modulus_pa


def test_no_air_no_slope_is_the_constant_modulus_exactly():
    p = np.linspace(-9e4, 25e6, 101)
    oil = OilParams(air_fraction=0.0, pressure_slope=0.0)
    assert np.array_equal(effective_bulk_modulus(p, E0, oil), np.full_like(p, E0))
    assert np.array_equal(effective_bulk_modulus(p, E0, None), np.full_like(p, E0))


@pytest.mark.parametrize("alpha,n,slope", [(0.005, 1.4, 0.0), (0.02, 1.0, 0.0), (0.01, 1.4, 6.0)])
def test_modulus_is_minus_v_dp_dv_of_the_mixture(alpha, n, slope):
    # independent form: volume of the mixture per unit liquid volume at p_a, V(p) = V_l(p) + V_g(p)
    # with dV_l/dp = -V_l/E_l(p), E_l = E0 + K' p (V_l = (E_l/E0)^(-1/K'), or exp(-p/E0) for K' = 0),
    # V_g = alpha (p_a/(p_a + p))^(1/n); E = -V dp/dV by central differences. The documented
    # formula takes the air fraction relative to the liquid at p_a, so it differs from this by the
    # liquid's own compression, O(p/E_l) of the air term: tolerance 1e-3
    oil = OilParams(air_fraction=alpha, polytropic_index=n, pressure_slope=slope)
    def vol(p):
        el = E0 + slope * p
        vl = np.exp(-p / E0) if slope == 0 else (el / E0) ** (-1.0 / slope)
        return vl + alpha * (ATMOSPHERE_PA / (ATMOSPHERE_PA + p)) ** (1.0 / n)
    for p in (-5e4, 0.0, 2e5, 1e6, 5e6, 1e7, 2.1e7):
        h = 1e-3 * (ATMOSPHERE_PA + abs(p))
        e_fd = -vol(p) * 2 * h / (vol(p + h) - vol(p - h))
        assert float(effective_bulk_modulus(p, E0, oil)) == pytest.approx(e_fd, rel=1e-3)
    # air softens the oil most at low pressure
    e = effective_bulk_modulus(np.array([0.0, 1e6, 1e7]), E0, oil)
    assert e[0] < e[1] < e[2]


def _free_oscillation_omega(params, oil, p_level, mass=376.0, x0=0.25, dt=2e-5, periods=12):
    """omega [rad/s] of the closed-valve leg oscillating about p1 = p2 = p_level (production
    kernel + semi-implicit mechanics, small kick), from the zero crossings of v."""
    a1, a2 = params.cap_area_m2, params.rod_area_m2
    load = (a1 - a2) * p_level  # holds p1 = p2 = p_level with the valve closed
    legs = HydraulicLegs(params, 1, dt=dt, oil=oil)
    legs.state[0] = (p_level, p_level, 0.0, 0.0)
    x, v = x0, 1e-3
    xa, va, ua, fa = np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1)
    n = int(periods * 2 * math.pi / 150.0 / dt)
    vs = np.empty(n)
    for k in range(n):
        st = legs.state[0]
        v += dt * (a1 * st[0] - a2 * st[1] - load) / mass
        x += dt * v
        xa[0], va[0] = x, v
        legs.advance_into(xa, va, ua, fa)
        vs[k] = v
    s = np.signbit(vs)
    idx = np.flatnonzero(s[1:] != s[:-1])
    tz = (idx + vs[idx] / (vs[idx] - vs[idx + 1])) * dt  # linear interpolation of the crossings
    period = 2 * np.mean(np.diff(tz))
    return 2 * math.pi / period


@pytest.mark.parametrize("p_level", [0.5e6, 2e6, 8e6, 15e6])
def test_omega_h_follows_the_pressure_dependent_modulus(p_level):
    # lossless leg (no leakage, friction), valve closed: omega = sqrt(k_h(p)/m) with
    # k_h = E(p)(A1^2/V1 + A2^2/V2) of the aerated oil; the constant-modulus omega for contrast
    q = P.replace(valve_null_leakage_m3_per_s_pa=0.0, internal_leakage_m3_per_s_pa=0.0,
                  viscous_friction_n_s_per_m=0.0, coulomb_friction_n=0.0, static_friction_n=0.0)
    oil = OilParams(air_fraction=0.005, polytropic_index=1.4, pressure_slope=6.0)
    w_meas = _free_oscillation_omega(q, oil, p_level)
    w_formula = float(hydraulic_natural_frequency(0.25, p_level, p_level, 376.0, q, oil))
    v1, v2 = chamber_volumes(0.25, q)
    beta = float(effective_bulk_modulus(p_level, E0, oil))
    assert w_formula == pytest.approx(math.sqrt(beta * (q.cap_area_m2**2 / v1 + q.rod_area_m2**2 / v2) / 376.0),
                                      rel=1e-14)
    assert w_meas == pytest.approx(w_formula, rel=2e-3)
    w_const = float(hydraulic_natural_frequency(0.25, p_level, p_level, 376.0, q, None))
    if p_level <= 2e6:  # air makes a measurable shift at low pressure
        assert w_meas < 0.97 * w_const


def _compressed_volume(v1, p_series, oil):
    """sum over steps of V1 * integral of dp/E(p) from p_n to p_n+1 (8-point Gauss per step: the
    exact oil compressibility volume of the model, independent of how the step evaluates E)."""
    xg, wg = np.polynomial.legendre.leggauss(8)
    a, b = p_series[:-1], p_series[1:]
    mid, half = 0.5 * (a + b), 0.5 * (b - a)
    integral = sum(w * half / effective_bulk_modulus(mid + half * xx, E0, oil) for xx, w in zip(xg, wg))
    return float(np.sum(v1 * integral))


@pytest.mark.parametrize("alpha", [0.0, 0.005])
def test_cavitation_floor_and_cavity_volume(alpha):
    # valve closed, no leakage, the cap chamber expanded at constant A1 v (x held, v imposed):
    # without air the pressure falls linearly to the floor, then the cavity grows by exactly
    # A1 v dt per step; with air the modulus softens towards zero absolute pressure and the
    # pressure approaches the floor without reaching it in 0.2 s (no cavity). Either way the oil
    # balance A1 v t = compressed volume + cavity holds
    q = P.replace(valve_null_leakage_m3_per_s_pa=0.0, internal_leakage_m3_per_s_pa=0.0)
    oil = OilParams(air_fraction=alpha, cavitation_pressure_pa=-9e4)
    dt, vel, n = 5e-4, 0.02, 400  # extending: the cap chamber expands
    legs = HydraulicLegs(q, 1, dt=dt, oil=oil)
    legs.state[0] = (1e6, 1e6, 0.0, 0.0)
    x, v, u, f = np.array([0.25]), np.array([vel]), np.zeros(1), np.zeros(1)
    cavity = np.empty(n)
    p1 = np.empty(n)
    for k in range(n):
        legs.advance_into(x, v, u, f)
        cavity[k], p1[k] = legs.aux[0, 1], legs.state[0, 0]
    assert legs.pressure_floor_pa == -9e4 and p1.min() >= -9e4
    if alpha == 0.0:
        k_hit = int(np.argmax(p1 == -9e4))
        assert 0 < k_hit < n - 100
        steps = np.diff(cavity[k_hit:])
        np.testing.assert_allclose(steps, q.cap_area_m2 * vel * dt, rtol=1e-9)
    else:
        assert p1[-1] < -5e4 and cavity[-1] == 0.0
    # the rod chamber is compressed: no cavity there; the per-leg diagnostic is the sum
    assert legs.aux[0, 2] == 0.0
    assert legs.cavitation_volume_m3[0] == pytest.approx(cavity[-1], rel=1e-15)
    v1, _ = chamber_volumes(0.25 - 0.5 * dt * vel, q)  # the step's midpoint (x is x_{n+1})
    compress = -_compressed_volume(v1, np.concatenate([[1e6], p1]), oil)
    # Constant modulus: the step is exact in the volume (rounding, 1e-9). With air the mid-pressure
    # modulus leaves a second-order error: measured -4.2e-5 at 0.5 ms (-1.7e-4 at 1 ms, -1.05e-5 at
    # 0.25 ms); the start-of-step modulus before issue 16 gave +0.71 % (first order)
    rel = 1e-9 if alpha == 0.0 else 1e-4
    assert compress + cavity[-1] == pytest.approx(q.cap_area_m2 * vel * dt * n, rel=rel)


def blocked_chamber_cycles(params, oil=None, cycles=5, dt=5e-4, stroke_out_m=4e-3, period_s=0.2,
                           x0=0.25, p0=2e6):
    """Valve closed, no leakage: the piston driven out by stroke_out_m and back, `cycles` times
    (x = x0 + s/2 (1 - cos 2 pi t/T), x_{n+1} = x_n + dt v_{n+1} as in MuJoCo). Returns p1, p2 [Pa]
    after each cycle and the largest cap-side cavity [m^3]."""
    q = params.replace(valve_null_leakage_m3_per_s_pa=0.0, internal_leakage_m3_per_s_pa=0.0)
    legs = HydraulicLegs(q, 1, dt=dt, oil=oil)
    legs.state[0] = (p0, p0, 0.0, 0.0)
    n = int(round(period_s / dt))
    xs = x0 + 0.5 * stroke_out_m * (1 - np.cos(2 * np.pi * np.arange(1, n + 1) / n))
    x_prev, f, u = x0, np.zeros(1), np.zeros(1)
    ends, cavity_max = [], 0.0
    for _ in range(cycles):
        for xn in xs:
            legs.advance_into(np.array([xn]), np.array([(xn - x_prev) / dt]), u, f)
            x_prev = xn
            cavity_max = max(cavity_max, float(legs.aux[0, 1]))
        ends.append((float(legs.state[0, 0]), float(legs.state[0, 1])))
    return np.array(ends), cavity_max


@pytest.mark.parametrize("oil", [None, OilParams()], ids=["floor 0 Pa", "floor -0.09 MPa"])
def test_blocked_chamber_cycle_returns_to_its_start_pressure(oil):
    """Issue 16, defect 1: driven 4 mm out (the cap chamber falls ~14.5 MPa below its 2 MPa start,
    far below the floor: a ~6.7 mL cavity) and back, five times. The cavity refills before the
    pressure rises again, so every cycle ends at 2 MPa: measured |error| <= 4.4e-16 relative
    (required 0.1 %). Before (the volume lost for good): 14.33 MPa after every cycle with the
    -0.09 MPa floor, 14.42 MPa with 0 Pa (the end-of-step volume added +1.3 kPa per cycle)."""
    ends, cavity_max = blocked_chamber_cycles(P, oil)
    assert cavity_max > 6e-6  # the floor was reached: a 6.72 / 6.77 mL cavity
    np.testing.assert_allclose(ends, 2e6, rtol=1e-3)
    np.testing.assert_allclose(ends, 2e6, rtol=1e-12)  # measured 8e-16: the refill is exact
    # the old model stays reachable and shows the defect
    old, _ = blocked_chamber_cycles(P.replace(cavitation="lost"), oil)
    assert np.all(old[:, 0] > 14e6)


def test_aerated_blocked_chamber_cycle_is_third_order():
    """The same cycle with 0.5 % air (no cavity: the soft modulus keeps the pressure above the
    floor). Taking E at the step's mid-pressure makes the cycle's pressure error third order in dt:
    measured +1.32e-3 / +1.65e-4 / +2.06e-5 per cycle at 1 / 0.5 / 0.25 ms (ratios 8.0); with the
    start-of-step modulus before issue 16: -40 % / -21 % / -11 % (first order, the pressure lost)."""
    oil = OilParams(air_fraction=0.005)
    errs = []
    for dt in (1e-3, 5e-4, 2.5e-4):
        ends, cavity_max = blocked_chamber_cycles(P, oil, cycles=1, dt=dt)
        assert cavity_max == 0.0
        errs.append(ends[0, 0] / 2e6 - 1.0)
    assert abs(errs[1]) < 1e-3  # within 0.1 % per cycle at the default step
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all((ratios > 6.0) & (ratios < 10.0)), ratios  # third order: 8
    old, _ = blocked_chamber_cycles(P.replace(pressure_update="end_volume"), oil, cycles=1)
    assert old[0, 0] < 0.9 * 2e6
