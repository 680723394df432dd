"""`HoseLegs`: HydraulicLegs whose valves feed the chambers through hoses (stewart.physics.hose),
advanced by the compiled stewart.physics.hose_kernel, with the hoseless legs' options (valve, oil,
supply). An oil model E(p) needs the line's oil to be the chambers' (HoseParams.bulk_modulus_pa
None): a hose modulus of its own with [oil] is refused with a ConfigError.
"""

from __future__ import annotations

import numpy as np

from stewart.core.errors import ConfigError
from stewart.physics import hydraulic_kernel
from stewart.physics.hose import HoseLumped, HoseParams, line_theta
from stewart.physics.hose_kernel import (
    HC_BEXP,
    HC_CV,
    HC_L,
    HC_R,
    HC_SENSE,
    HC_THETA,
    HC_VHALF,
    N_HOSE_CONSTANTS,
    N_HOSE_STATE,
    _advance_hose_from_joints,
    _advance_hose_kernel,
)
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.hydraulics import HydraulicLegs
from stewart.physics.valve import ValveParams

__all__ = ["HoseLegs", "blocked_line_response", "leg_free_decay"]


class HoseLegs(HydraulicLegs):
    """HydraulicLegs with a hose per chamber. hose_state (n, 6): [p_v1, p_v2 [Pa], q1, q2 [m^3/s],
    cav_v1, cav_v2 [m^3]] (valve-port pressures, line flows towards the cylinder, the valve-port
    nodes' cavities); `pressure_readout` (n, 2): what the controllers read, the chamber pressures
    or the valve-port ones (HoseParams.pressure_sensing). viscosity_pa_s / density_kg_m3: the
    oil's (default VG 46 at 40 degC)."""

    def __init__(self, params: HydraulicParams, n_legs: int = 6, dt: float | None = None, *,
                 hose: HoseParams, valve: ValveParams | None = None, oil=None, supply=None,
                 viscosity_pa_s: float | None = None, density_kg_m3: float | None = None):
        if not isinstance(hose, HoseParams):
            raise ConfigError(f"hose must be a HoseParams, got {type(hose).__name__}")
        if oil is not None and not oil.is_constant_modulus and hose.bulk_modulus_pa is not None:
            raise ConfigError("hose.bulk_modulus_pa with an oil model E(p): the line's oil follows "
                              "the [oil] modulus; remove hose.bulk_modulus_pa or [oil]",
                              key="bulk_modulus_pa")
        super().__init__(params, n_legs, dt, valve=valve, oil=oil, supply=supply)
        self.hose = hose
        self.lumped: HoseLumped = hose.lumped(params, viscosity_pa_s, density_kg_m3)
        self.hose_constants = np.zeros(N_HOSE_CONSTANTS)
        self.hose_constants[HC_CV] = self.lumped.port_capacitance_m3_per_pa
        self.hose_constants[HC_L] = self.lumped.inertance_kg_m4
        self.hose_constants[HC_R] = self.lumped.resistance_pa_s_per_m3
        self.hose_constants[HC_SENSE] = 1.0 if self.lumped.valve_port_sensing else 0.0
        self.hose_constants[HC_THETA] = 1.0 if self.dt is None else line_theta(self.lumped, self.dt)
        # The leg force's viscous term as the hoseless kernel composes it: where its constants
        # carry an explicit viscous coefficient (a kernel that applies the seal's viscous friction
        # in the leg force rather than as MuJoCo joint damping), the same here.
        bexp = getattr(hydraulic_kernel, "_BEXP", None)
        self.hose_constants[HC_BEXP] = 0.0 if bexp is None else float(self._c[bexp])
        self.hose_constants[HC_VHALF] = 0.5 * self.lumped.volume_m3
        self.hose_state = np.zeros((self.n_legs, N_HOSE_STATE))
        self.hose_state[:, 0:2] = self.state[:, 0:2]

    def prepare(self, dt: float) -> None:
        """HydraulicLegs.prepare, and the line terms' theta for this step (hose.line_theta)."""
        super().prepare(dt)
        if hasattr(self, "hose_constants"):
            self.hose_constants[HC_THETA] = line_theta(self.lumped, self.dt)

    @property
    def pressure_readout(self) -> np.ndarray:
        """(n, 2) view [Pa]: chamber (state[:, 0:2]) or valve-port (hose_state[:, 0:2]) pressures."""
        return self.hose_state[:, 0:2] if self.lumped.valve_port_sensing else self.state[:, 0:2]

    def advance_into(self, x, v, u_cmd, force_out) -> None:
        _advance_hose_kernel(self.state, self.hose_state, x, v, u_cmd, force_out, self._c,
                             self.hose_constants)
        if self.supply is not None:
            hydraulic_kernel._advance_supply(self._c)

    def advance_from_joints(self, qpos, qvel, q_index, v_index, u_cmd, force_out) -> None:
        _advance_hose_from_joints(self.state, self.hose_state, qpos, qvel, q_index, v_index, u_cmd,
                                  force_out, self._c, self.hose_constants, self._x_buf, self._v_buf)
        if self.supply is not None:
            hydraulic_kernel._advance_supply(self._c)

    def advance(self, x, v, u_cmd, dt: float) -> np.ndarray:
        if self.dt != dt:
            self.prepare(dt)
        n = self.n_legs
        arrs = [np.ascontiguousarray(np.broadcast_to(np.asarray(a, dtype=float), (n,))) for a in (x, v, u_cmd)]
        out = np.empty(n)
        self.advance_into(arrs[0], arrs[1], arrs[2], out)
        return out

    def set_hold(self, x, force) -> np.ndarray:
        """The hoseless hold point; the lines then carry the chambers' leakage flows, and the
        valve ports sit above the chambers by R q (a few Pa)."""
        u0 = super().set_hold(x, force)
        p = self.params
        p1, p2 = self.state[:, 0], self.state[:, 1]
        qi = p.internal_leakage_m3_per_s_pa * (p1 - p2)
        q1 = qi + p.external_leakage_m3_per_s_pa * p1
        q2 = -qi + p.external_leakage_m3_per_s_pa * p2
        r = self.lumped.resistance_pa_s_per_m3
        self.hose_state[:] = 0.0
        self.hose_state[:, :4] = np.stack([p1 + r * q1, p2 + r * q2, q1, q2], axis=1)
        return u0

    @property
    def cavitation_volume_m3(self) -> np.ndarray:
        """Cavity volume (n,) [m^3] of every node of each leg now: the chambers' and the valve ports'."""
        return super().cavitation_volume_m3 + self.hose_state[:, 4] + self.hose_state[:, 5]


def blocked_line_response(dt: float, duration_s: float, params: HydraulicParams, hose: HoseParams, dp: float = 1e5):
    """(t [s], p_v [Pa], legs) of one leg with its valve closed and the piston blocked at
    mid-stroke, the valve-port pressure starting dp [Pa] above the chamber's 10 MPa: the line
    mode's free oscillation (tests/test_hose.py, benchmarks/hose_study.py)."""
    legs = HoseLegs(params, 1, dt, hose=hose)
    legs.state[:] = [[1e7, 1e7, 0.0, 0.0]]
    legs.hose_state[:, :4] = [[1e7 + dp, 1e7, 0.0, 0.0]]
    n = int(round(duration_s / dt))
    t = np.arange(n + 1) * dt
    pv = np.empty(n + 1)
    pv[0] = legs.hose_state[0, 0]
    x, v, u, f = np.array([0.25]), np.zeros(1), np.zeros(1), np.zeros(1)
    for k in range(n):
        legs.advance_into(x, v, u, f)
        pv[k + 1] = legs.hose_state[0, 0]
    return t, pv, legs


def leg_free_decay(params: HydraulicParams, hose: HoseParams, dt: float, duration_s: float = 0.3,
                   mass_kg: float = 376.0, x0: float = 0.25):
    """(t [s], x - x0 [m], legs): one leg and a mass (the production scheme of
    stewart.physics.single_leg: x from the new v, then the hydraulics; the viscous friction in the
    kernel's leg force, or implicit here with viscous_friction = "joint_damping") at its hold
    point (3010 N), kicked by 0.02 m/s: the oil column's free decay."""
    legs = HoseLegs(params, 1, dt, hose=hose)
    force_hold = 3010.0
    u0 = legs.set_hold(np.array([x0]), force_hold)
    x, v = np.array([x0]), np.array([0.02])
    f = np.array([force_hold])
    b = params.viscous_friction_n_s_per_m - legs.explicit_viscous_friction_n_s_per_m  # not in f
    n = int(round(duration_s / dt))
    xs = np.empty(n)
    for k in range(n):
        v = (mass_kg * v + dt * (f - force_hold)) / (mass_kg + dt * b)
        x = x + dt * v
        legs.advance_into(x, v, u0, f)
        xs[k] = x[0]
    return np.arange(1, n + 1) * dt, xs - x0, legs
