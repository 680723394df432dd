"""The valve's flow saturation against the pressure drop (ValveParams.max_edge_flow_m3_per_s):
the data sheet's curve, the compiled kernel against the numpy equations, the saturated steady
speed of a leg, the default off."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.optimize

from stewart.physics.hydraulic_equations import valve_edge_flows, valve_flows
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.hydraulics import HydraulicLegs
from stewart.physics.pressure_step import linearly_implicit_step
from stewart.physics.valve import ValveParams

P = HydraulicParams()
# Moog D636 page: mean flow velocity <= 30 m/s at the 7.9 mm ports -> Q_max per edge.
D636_QMAX = 30.0 * math.pi * 0.0079**2 / 4.0


def test_d636_limit_and_knee():
    assert D636_QMAX == pytest.approx(1.4705e-3, rel=1e-4)  # 88.2 L/min
    # the 40 L/min (at 35 bar per edge) valve reaches it at 35 bar (88.2/40)^2 = 170 bar per edge
    knee = P.rated_pressure_drop_pa / 2 * (D636_QMAX / P.rated_flow_m3_per_s) ** 2
    assert knee == pytest.approx(170.2e5, rel=1e-3)


def test_edge_flow_follows_the_data_sheet_curve():
    """Full opening, one edge: Q = Q_N sqrt(dp / 35 bar) below the knee, Q_max above it (p_cr
    1e-3 Pa so that the regularisation is negligible: 1e-9)."""
    q = P.replace(transition_pressure_pa=1e-3, valve_null_leakage_m3_per_s_pa=0.0)
    valve = ValveParams(max_edge_flow_m3_per_s=D636_QMAX)
    ps = q.supply_pressure_pa
    for dp in (1e5, 35e5, 100e5, 169e5, 171e5, 210e5):
        q_pa, *_ = valve_edge_flows(1.0, ps - dp, ps / 2, q, valve=valve)
        sqrt_law = q.rated_flow_m3_per_s * math.sqrt(dp / (q.rated_pressure_drop_pa / 2))
        assert float(q_pa) == pytest.approx(min(sqrt_law, D636_QMAX), rel=1e-9)
    # reverse flow saturates too (symmetric)
    q_pa, *_ = valve_edge_flows(1.0, ps + 200e5, ps / 2, q.replace(max_pressure_pa=5e7), valve=valve)
    assert float(q_pa) == pytest.approx(-D636_QMAX, rel=1e-12)


def test_kernel_matches_numpy_with_saturation():
    rng = np.random.default_rng(11)
    valve = ValveParams(max_edge_flow_m3_per_s=6e-4, lap_fraction=0.01)  # binds often
    n, dt = 32, 5e-4
    legs = HydraulicLegs(P, n, dt=dt, valve=valve)
    state = np.column_stack([rng.uniform(0, 22e6, n), rng.uniform(0, 22e6, n), rng.uniform(-1, 1, n),
                             rng.uniform(-300, 300, n)])
    legs.state[:] = state
    aux = legs.aux.copy()
    saturated = 0
    for _ in range(6):
        x, v, u = rng.uniform(0.0, 0.5, n), rng.uniform(-0.8, 0.8, n), rng.uniform(-1.2, 1.2, n)
        q_pa, q_at, q_pb, q_bt = valve_edge_flows(state[:, 2], state[:, 0], state[:, 1], P)
        saturated += int(np.sum(np.abs(np.concatenate([q_pa, q_at, q_pb, q_bt])) > 6e-4))
        out = np.zeros(n)
        legs.advance_into(x, v, u, out)
        state = linearly_implicit_step(state, x, v, u, dt, P, valve=valve, aux=aux)
        # 1e-11: the same equations, operation order differs (rounding only)
        np.testing.assert_allclose(legs.state, state, rtol=1e-11, atol=1e-9)
        state = legs.state.copy()
        aux = legs.aux.copy()
    assert saturated > 20  # the limit was active on many edges


def test_saturated_steady_speed_is_the_fixed_point_and_qmax_over_a1():
    """A 376 kg leg, no load, valve fully open to extend, Q_max = 1e-3 m^3/s (60 L/min; the D636
    limit does not bind here: the unsaturated P->A flow is 85 L/min): the time-stepped leg settles
    at the steady state of the model equations (solved directly, 1e-6) and at ~Q_max / A1 (the
    leakages take 0.3 %)."""
    qmax = 1e-3
    valve = ValveParams(max_edge_flow_m3_per_s=qmax, spool_slew_rate_per_s=math.inf)
    q = P.replace(coulomb_friction_n=0.0, static_friction_n=0.0)
    legs = HydraulicLegs(q, 1, dt=1e-4, valve=valve)
    legs.state[:] = [[q.supply_pressure_pa / 2, q.supply_pressure_pa / 2, 1.0, 0.0]]
    x, v, f = np.array([0.05]), np.zeros(1), np.zeros(1)
    m, b = 376.0, q.viscous_friction_n_s_per_m
    b_implicit = b - legs.explicit_viscous_friction_n_s_per_m  # the rest is in the leg force f
    legs.advance_into(x, v, np.ones(1), f)
    for _ in range(9000):  # 0.9 s: the oil column's transient is gone (at 0.6 s it was 1.8e-6 off)
        v = (m * v + 1e-4 * f) / (m + 1e-4 * b_implicit)
        x = x + 1e-4 * v
        legs.advance_into(x, v, np.ones(1), f)
    a1, a2 = q.cap_area_m2, q.rod_area_m2
    ci, ce = q.internal_leakage_m3_per_s_pa, q.external_leakage_m3_per_s_pa

    def steady(z):
        vv, p1, p2 = z[0], z[1] * 1e6, z[2] * 1e6
        q1, q2 = valve_flows(1.0, p1, p2, q, valve=valve)
        qi = ci * (p1 - p2)
        return [(q1 - a1 * vv - qi - ce * p1) * 1e3, (q2 + a2 * vv + qi - ce * p2) * 1e3,
                (a1 * p1 - a2 * p2 - b * vv) * 1e-3]

    vv, p1, p2 = scipy.optimize.fsolve(steady, [0.5, 1.0, 1.0], xtol=1e-14)
    assert float(v[0]) == pytest.approx(vv, rel=1e-6)
    assert vv == pytest.approx(qmax / a1, rel=5e-3)
    q_pa, *_ = valve_edge_flows(1.0, p1 * 1e6, p2 * 1e6, q, valve=valve)
    assert float(q_pa) == pytest.approx(qmax, rel=1e-12)  # P->A at its limit


def test_off_by_default():
    assert math.isinf(ValveParams().max_edge_flow_m3_per_s)
    legs = HydraulicLegs(P, 1, valve=ValveParams())
    from stewart.physics.hydraulic_kernel import _SATON

    assert legs.constants[_SATON] == 0.0
