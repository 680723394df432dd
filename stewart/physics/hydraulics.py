"""Valve-controlled asymmetric cylinders, vectorised over legs (hydraulics.md sections 1 and 5).

- the equations as plain numpy functions: stewart.physics.hydraulic_equations, the numpy
  production step stewart.physics.pressure_step, the hold point stewart.physics.hold_point (all
  re-exported here);
- the compiled step: stewart.physics.hydraulic_kernel;
- here: `HydraulicLegs`, the production state of N legs advanced by one compiled call per
  physics step.

Conventions (docs/ARCHITECTURE.md): x [m] piston position from full retraction, v [m/s] > 0
extending; p1 cap side, p2 rod side [Pa gauge]; spool in [-1, 1], u > 0 connects P->A and B->T.
"""

from __future__ import annotations

import math

import numpy as np

from stewart.core.errors import ConfigError
from stewart.physics import supply as supply_model
from stewart.physics.hold_point import hold_point, hold_points
from stewart.physics.hydraulic_equations import *  # noqa: F403 (the equations, re-exported)
from stewart.physics.hydraulic_equations import (
    _ATM_PA,
    friction_force,
    port_flows,
    spool_zoh_matrices,
    stribeck_excess,
)
from stewart.physics.hydraulic_equations import __all__ as _equations
from stewart.physics.hydraulic_kernel import (  # the constants layout of the kernel
    _A1,
    _A2,
    _A11,
    _A12,
    _A21,
    _A22,
    _ALPHA,
    _B1,
    _B2,
    _BETA,
    _BEXP,
    _C0,
    _CE,
    _CI,
    _CURVEON,
    _DT,
    _FSC,
    _HH,
    _KL,
    _KSLOPE,
    _KV,
    _LAP,
    _LEAKON,
    _MAXP,
    _MIDP,
    _NCONST,
    _NPOLY,
    _NPTS,
    _OIL,
    _PATM,
    _PCR2,
    _PLAYON,
    _PMAX,
    _PMIN,
    _PS,
    _PT,
    _QMAX,
    _REFILL,
    _S,
    _SATON,
    _SLEW,
    _SLEWON,
    _SUPBASE,
    _SUPPLY,
    _TAB,
    _V01,
    _V02,
    _VALVE,
    _VE,
    _VS,
    _XBACK,
    AUX_CAV_CAP,
    AUX_CAV_ROD,
    AUX_PLAY,
    CONST_RETURN_PRESSURE,
    CONST_SUPPLY_PRESSURE,
    _advance_from_joints,
    _advance_kernel,
    _advance_kernel_plain,
    _advance_plain_from_joints,
    _advance_supply,
)
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.oil import OilParams
from stewart.physics.pressure_step import *  # noqa: F403 (the numpy step, re-exported)
from stewart.physics.pressure_step import __all__ as _step
from stewart.physics.supply import Supply, SupplyParams
from stewart.physics.valve import ValveParams

__all__ = ["CONST_RETURN_PRESSURE", "CONST_SUPPLY_PRESSURE", "HydraulicLegs", "hold_point", "hold_points",
           *_equations, *_step]


class HydraulicLegs:
    """State of `n_legs` identical hydraulic legs and their production integrator.

    state (n, 4): columns [p1 [Pa], p2 [Pa], spool [-], spool rate [1/s]].
    aux (n, 4): [valve play output u_e [-], cavity volume cap, rod [m^3] (now; with
    params.cavitation = "lost": accumulated over the run), volume clipped at the pressure ceiling
    (both chambers, accumulated) [m^3]].
    Per physics step of fixed dt (set by `prepare(dt)` or the constructor):
        legs.advance_into(x, v, u_cmd, force_out)   # one compiled call, no allocation
    x [m] piston positions x_{n+1}, v [m/s] the already-updated velocities v_{n+1} (staggered
    co-simulation; the chamber volumes are taken at x - v dt/2, the step's midpoint when
    x_{n+1} = x_n + dt v_{n+1} as in MuJoCo's semi-implicit Euler), u_cmd [-] valve commands held
    over the step; force_out [N] receives the force to apply during the next step:
    A1 p1 - A2 p2 - stribeck_excess(v) (- b v with params.viscous_friction = "explicit").
    All arrays must be float64, C-contiguous, shape (n,).

    Options (all None = the ideal valve, constant bulk modulus, ideal supply, bit for bit):
    valve  ValveParams: play, slew limit, lap, opening-dependent leakage, flow curves;
    oil    OilParams: E(p) with entrained air, cavitation floor (replaces min_pressure_pa);
    supply SupplyParams: pump, accumulator, lines, relief and return shared by the n legs,
           advanced inside the same compiled call; the chamber ceiling is then fixed at
           params.pressure_ceiling_pa() (nominal supply) instead of following the supply.
    """

    def __init__(self, params: HydraulicParams, n_legs: int = 6, dt: float | None = None, *,
                 valve: ValveParams | None = None, oil: OilParams | None = None,
                 supply: SupplyParams | None = None):
        if not isinstance(params, HydraulicParams):
            raise ConfigError(f"params must be a HydraulicParams, got {type(params).__name__}")
        if isinstance(n_legs, bool) or not isinstance(n_legs, (int, np.integer)) or n_legs < 1:
            raise ConfigError(f"n_legs = {n_legs!r} is out of range; valid: integer >= 1")
        for name, val, cls in (("valve", valve, ValveParams), ("oil", oil, OilParams),
                               ("supply", supply, SupplyParams)):
            if val is not None and not isinstance(val, cls):
                raise ConfigError(f"{name} must be a {cls.__name__} or None, got {type(val).__name__}")
        if oil is not None and oil.cavitation_pressure_pa > params.tank_pressure_pa:
            raise ConfigError(
                f"OilParams.cavitation_pressure_pa = {oil.cavitation_pressure_pa!r} is out of range; "
                f"valid: (-{_ATM_PA}, tank_pressure_pa = {params.tank_pressure_pa}]")
        self.params = params
        self.valve = valve
        self.oil = oil
        self.n_legs = int(n_legs)
        self.state = np.zeros((self.n_legs, 4))
        p0 = 0.5 * (params.supply_pressure_pa + params.tank_pressure_pa)
        self.state[:, 0] = p0
        self.state[:, 1] = p0
        self._force = np.zeros(self.n_legs)
        self._x_buf = np.zeros(self.n_legs)
        self._v_buf = np.zeros(self.n_legs)
        c = np.zeros(_NCONST + 4 * self.n_legs)
        self.aux = c[_NCONST:].reshape(self.n_legs, 4)  # the kernel's per-leg option state
        c[_PT], c[_BETA] = params.tank_pressure_pa, params.bulk_modulus_pa
        c[_A1], c[_A2], c[_S] = params.cap_area_m2, params.rod_area_m2, params.stroke_m
        c[_V01], c[_V02] = params.dead_volume_cap_m3, params.dead_volume_rod_m3
        c[_CI], c[_CE] = params.internal_leakage_m3_per_s_pa, params.external_leakage_m3_per_s_pa
        c[_KV], c[_KL] = params.valve_coefficient, params.valve_null_leakage_m3_per_s_pa
        c[_PCR2] = params.transition_pressure_pa**2
        c[_PMIN] = params.min_pressure_pa
        c[_FSC] = params.static_friction_n - params.coulomb_friction_n
        c[_VS] = params.stribeck_velocity_m_per_s
        c[_VE] = params.friction_regularization_velocity_m_per_s
        c[_MIDP] = 1.0 if params.pressure_update == "midpoint" else 0.0
        c[_REFILL] = 1.0 if params.cavitation == "refill" else 0.0
        c[_BEXP] = params.viscous_friction_n_s_per_m if params.viscous_friction == "explicit" else 0.0
        if valve is not None:
            c[_VALVE] = 1.0
            c[_SLEWON] = 1.0 if math.isfinite(valve.spool_slew_rate_per_s) else 0.0
            c[_SLEW] = valve.spool_slew_rate_per_s if c[_SLEWON] else 0.0
            c[_PLAYON] = 1.0 if valve.hysteresis_fraction > 0.0 else 0.0
            c[_HH] = 0.5 * valve.hysteresis_fraction
            c[_LAP] = valve.lap_fraction
            c[_LEAKON] = 1.0 if math.isfinite(valve.leakage_decay_fraction) else 0.0
            c[_C0] = valve.leakage_decay_fraction if c[_LEAKON] else 0.0
            c[_CURVEON] = 0.0 if valve.is_linear_curve else 1.0
            c[_SATON] = 1.0 if math.isfinite(valve.max_edge_flow_m3_per_s) else 0.0
            c[_QMAX] = valve.max_edge_flow_m3_per_s if c[_SATON] else 0.0
            n = len(valve.flow_curve_opening)
            c[_NPTS] = n
            for row, vals in enumerate((valve.flow_curve_opening, valve.flow_curve_extend,
                                        valve.flow_curve_retract)):
                c[_TAB + row * _MAXP:_TAB + row * _MAXP + n] = vals
        if oil is not None:
            c[_OIL] = 0.0 if oil.is_constant_modulus else 1.0
            c[_KSLOPE], c[_ALPHA], c[_NPOLY] = oil.pressure_slope, oil.air_fraction, oil.polytropic_index
            c[_PATM] = _ATM_PA
            c[_PMIN] = oil.cavitation_pressure_pa
        self._c = c
        # Without valve and oil options the kernel compiled without their code (the same numbers;
        # a first run compiles less): hydraulic_kernel._make_advance_kernel.
        self._plain = bool(c[_VALVE] == 0.0 and c[_OIL] == 0.0)
        self.supply: Supply | None = None
        self.dt: float | None = None
        if supply is not None:
            block = supply_model.build_block(supply, params)
            if block[supply_model.PTANK] < c[_PMIN]:
                raise ConfigError(
                    f"SupplyParams.tank_pressure_pa = {block[supply_model.PTANK]!r} is out of range; "
                    f"valid: >= the chamber pressure floor {c[_PMIN]}")
            c[_SUPPLY] = 1.0
            c[_SUPBASE:_NCONST] = block
            self.supply = Supply(supply, params, block=c[_SUPBASE:_NCONST])
            c[_PS] = block[supply_model.P_SUPPLY]
            c[_PT] = block[supply_model.P_RET]
            c[_PMAX] = params.pressure_ceiling_pa()
        else:
            self.set_supply_pressure(params.supply_pressure_pa)
        if dt is not None:
            self.prepare(dt)

    # ---- configuration ------------------------------------------------------------------------
    def prepare(self, dt: float) -> None:
        """Fix the physics step dt [s]: computes the exact spool matrices once."""
        if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not (math.isfinite(dt) and dt > 0):
            raise ConfigError(f"dt = {dt!r} is out of range; valid: finite > 0 [s]")
        ad, bd = spool_zoh_matrices(self.params.spool_omega_rad_s, self.params.spool_damping_ratio, dt)
        c = self._c
        c[_DT] = dt
        c[_XBACK] = 0.5 * dt if self.params.pressure_update == "midpoint" else 0.0
        c[_A11], c[_A12], c[_A21], c[_A22] = ad[0, 0], ad[0, 1], ad[1, 0], ad[1, 1]
        c[_B1], c[_B2] = bd
        self.dt = float(dt)

    def set_supply_pressure(self, supply_pressure_pa: float) -> None:
        """Change ps [Pa] (may happen during a run); a None relief follows at 1.1 ps.

        With a supply model this changes the pump compensator setting instead: the pressure at
        the valves then follows through the pump, accumulator and line dynamics."""
        ps = float(supply_pressure_pa)
        p = self.params
        if not (math.isfinite(ps) and ps > p.tank_pressure_pa):
            raise ConfigError(
                f"supply_pressure_pa = {supply_pressure_pa!r} is out of range; valid: > tank {p.tank_pressure_pa}")
        if self.supply is not None:
            self.supply.set_pump_setting(ps)
            return
        pmax = p.pressure_ceiling_pa(ps)
        if pmax < ps:
            raise ConfigError(
                f"supply_pressure_pa = {ps!r} is out of range; valid: <= max_pressure_pa {pmax}")
        self._c[_PS] = ps
        self._c[_PMAX] = pmax

    @property
    def supply_pressure_pa(self) -> float:
        """Supply pressure at the valves' P ports now [Pa]."""
        return float(self._c[_PS])

    @property
    def return_pressure_pa(self) -> float:
        """Return pressure at the valves' T ports now [Pa] (tank_pressure_pa without a supply)."""
        return float(self._c[_PT])

    @property
    def constants(self) -> np.ndarray:
        """The kernel's constants vector (read it, never write it): the supply and return
        pressures now at CONST_SUPPLY_PRESSURE / CONST_RETURN_PRESSURE (for compiled recorders)."""
        return self._c

    @property
    def pressure_ceiling_pa(self) -> float:
        return float(self._c[_PMAX])

    @property
    def pressure_floor_pa(self) -> float:
        """Floor of the chamber pressure states [Pa]: min_pressure_pa or the oil's cavitation pressure."""
        return float(self._c[_PMIN])

    @property
    def cavitation_volume_m3(self) -> np.ndarray:
        """Cavity volume (n,) [m^3] of the chambers at the pressure floor now (cap + rod): the
        clipped compressibility volume V/E (p_floor - p_unclipped), given back as the chamber
        refills. With params.cavitation = "lost" (before issue 16): accumulated, never given back."""
        return self.aux[:, AUX_CAV_CAP] + self.aux[:, AUX_CAV_ROD]

    # ---- stepping -----------------------------------------------------------------------------
    def advance_into(self, x, v, u_cmd, force_out) -> None:
        """Advance [t_n, t_n + dt] in place (dt from prepare); write the next applied force [N]."""
        (_advance_kernel_plain if self._plain else _advance_kernel)(self.state, x, v, u_cmd, force_out, self._c)
        if self.supply is not None:
            _advance_supply(self._c)

    def advance_from_joints(self, qpos, qvel, q_index, v_index, u_cmd, force_out) -> None:
        """`advance_into` with x = qpos[q_index], v = qvel[v_index] (slide joints of the legs):
        the co-simulation's per-step call. Index arrays int64, the rest float64 contiguous."""
        advance = _advance_plain_from_joints if self._plain else _advance_from_joints
        advance(self.state, qpos, qvel, q_index, v_index, u_cmd, force_out, self._c, self._x_buf, self._v_buf)
        if self.supply is not None:
            _advance_supply(self._c)

    def advance(self, x, v, u_cmd, dt: float) -> np.ndarray:
        """Convenience form of advance_into (validates, allocates); returns the applied force (n,) [N]."""
        if self.dt != dt:
            self.prepare(dt)
        n = self.n_legs
        arrs = []
        for name, a in (("x", x), ("v", v), ("u_cmd", u_cmd)):
            a = np.ascontiguousarray(np.broadcast_to(np.asarray(a, dtype=float), (n,)))
            if not np.all(np.isfinite(a)):
                raise ConfigError(f"HydraulicLegs.advance: {name} contains non-finite values")
            arrs.append(a)
        out = np.empty(n)
        self.advance_into(arrs[0], arrs[1], arrs[2], out)
        return out

    # ---- outputs ------------------------------------------------------------------------------
    def chamber_force(self) -> np.ndarray:
        """A1 p1 - A2 p2 (n,) [N]."""
        return self._c[_A1] * self.state[:, 0] - self._c[_A2] * self.state[:, 1]

    def friction_force(self, v) -> np.ndarray:
        """Full seal friction at velocity v (n,) [N]."""
        return friction_force(v, self.params)

    def stribeck_excess(self, v) -> np.ndarray:
        """Friction minus viscous minus regularised Coulomb (n,) [N]."""
        return stribeck_excess(v, self.params)

    @property
    def explicit_viscous_friction_n_s_per_m(self) -> float:
        """The viscous friction coefficient b [N s/m] the leg force carries (params.viscous_friction
        = "explicit"); 0 when MuJoCo's slide-joint damping carries it ("joint_damping")."""
        return float(self._c[_BEXP])

    def applied_force(self, v) -> np.ndarray:
        """The leg force (n,) [N] the kernel writes for velocity v [m/s]: A1 p1 - A2 p2 minus the
        Stribeck excess, minus b v when the viscous friction is explicit."""
        v = np.asarray(v, dtype=float)
        return self.chamber_force() - self.stribeck_excess(v) - self.explicit_viscous_friction_n_s_per_m * v

    def valve_params(self) -> HydraulicParams:
        """Parameters with the current supply (and return) pressure (for the numpy functions)."""
        ps, pt = self.supply_pressure_pa, self.return_pressure_pa
        if ps == self.params.supply_pressure_pa and pt == self.params.tank_pressure_pa:
            return self.params
        changes = {"supply_pressure_pa": ps}
        if pt != self.params.tank_pressure_pa:
            changes["tank_pressure_pa"] = pt
            changes["min_pressure_pa"] = min(self.params.min_pressure_pa, pt)
        if self.params.max_pressure_pa is None and self.supply is not None:
            changes["max_pressure_pa"] = max(self.pressure_ceiling_pa, ps)
        return self.params.replace(**changes)

    # ---- initial state ------------------------------------------------------------------------
    def set_hold(self, x, force) -> np.ndarray:
        """Hold point: pressures and spool bias u0 (n,) with v = 0 an equilibrium incl. leakage
        and A1 p1 - A2 p2 = force [N]; sets the state (spool = u0, rate 0, valve play centred on
        u0) and returns u0. With a supply model the supply is first settled at the legs' hold
        draw (leakage), then the legs are held at the resulting supply and return pressures."""
        u0 = self._set_hold_once(x, force)
        if self.supply is not None:
            for _ in range(2):
                prm = self.valve_params()
                q_p, q_t = port_flows(self.state[:, 2], self.state[:, 0], self.state[:, 1], prm,
                                      valve=self.valve)
                self.supply.settle(float(np.sum(q_p)), float(np.sum(q_t)))
                self._c[_PS] = self.supply.supply_pressure_pa
                self._c[_PT] = self.supply.return_pressure_pa
                u0 = self._set_hold_once(x, force)
        return u0

    def _set_hold_once(self, x, force) -> np.ndarray:
        n = self.n_legs
        xs = np.broadcast_to(np.asarray(x, dtype=float), (n,))
        fs = np.broadcast_to(np.asarray(force, dtype=float), (n,))
        prm = self.valve_params()
        fast = hold_points(xs, fs, prm, valve=self.valve)
        if fast is not None:
            p1, p2, u0 = fast
            self.state[:] = np.stack([p1, p2, u0, np.zeros(n)], axis=1)
        else:
            u0 = np.zeros(n)  # Newton failed (e.g. no leakage at null, dead band): per-leg root finding
            for i in range(n):
                p1, p2, u0[i] = hold_point(float(xs[i]), float(fs[i]), prm, valve=self.valve)
                self.state[i] = (p1, p2, u0[i], 0.0)
        self.aux[:, AUX_PLAY] = u0
        return u0.copy()


def measure_step_cost_us(n_legs: int = 6, n_calls: int = 200_000, repeats: int = 5) -> float:
    """Best-of-`repeats` wall time of one `advance_into` call [us], numba dispatch included."""
    import time

    legs = HydraulicLegs(HydraulicParams(), n_legs, dt=5e-4)
    x = np.full(n_legs, 0.25)
    v = np.zeros(n_legs)
    u = legs.set_hold(x, 3010.0)
    f = np.zeros(n_legs)
    legs.advance_into(x, v, u, f)  # compile / load the cache outside the timing
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n_calls):
            legs.advance_into(x, v, u, f)
        best = min(best, (time.perf_counter() - t0) / n_calls * 1e6)
    return best


if __name__ == "__main__":  # python -m stewart.physics.hydraulics : kernel cost per call
    for n in (1, 6, 60):
        print(f"advance_into, {n} legs: {measure_step_cost_us(n):.3f} us per call")
