"""Energy and oil-volume audit of a co-simulation run, physics step by physics step (issue 16).

    audit = EnergyAudit()
    simulate(..., audit=audit)          # the reference loop; the audit observes every step
    balance = audit.balance()           # EnergyBalance: stored, put in, dissipated, residual

Counted per physics step [t_n, t_n+1] of length h (docs/hydraulics.md section 9.6):
- stored: the rigid bodies' kinetic and potential energy (MuJoCo's own, mjENBL_ENERGY: platform,
  payload, barrels and rods, gravity), the oil of the twelve chambers U = V u(p)
  (stewart.physics.oil_energy, exact for the chamber model) and the cavities' -p_floor C; with
  hoses the lines' oil nodes and kinetic energy ("hose_line", stewart.sim.energy_audit_hose); the
  mounts' springs ("mount_spring": MuJoCo's, taken out of "potential", and the dead-zone spring of
  play) and the cushions' ("cushion"; stewart.sim.energy_audit_mechanism);
- put in: the energy the flows through the valves' P and T ports carry, h(p_s) Q_P - h(p_T) Q_T
  ("supplied"); the disturbance wrench ("external"); the work of the soft loop-closure and
  joint-limit constraints ("constraints"); the jump of a payload change ("events"); the explicit
  springs' step defect ("explicit_springs") and the lumped line's transport term ("hose_transport");
- dissipated: the metering edges (h(p_up) - h(p_down)) Q ("valve"); the edges' laminar null
  leakage, internal and external leakage ("leakage"); the relief volume's h(p_max) ("relief");
  the seal friction (viscous and Stribeck in the leg force, Coulomb as MuJoCo's frictionloss rows,
  or b as MuJoCo joint damping: "friction"); the universal and spherical joints' friction
  ("joint_friction"), the mounts' damping ("mount_damping"), the cushions' ("cushion_damping"),
  the lines' resistance ("hose_resistance");
- the scheme's own first-order terms, computed exactly: MuJoCo's step ("integrator", dissipated:
  1/2 dv' M0 dv, the change of the inertia over the step against the Coriolis work at its start,
  the exact potential change (gravity, joint springs) against their work, and what the implicit
  velocity update adds to M0 dv = h f: its work, from MuJoCo's own M, bias forces and generalised
  forces), and the
  staggered coupling ("coupling", put in): a step's leg force is the start-of-step chamber force
  while the oil works on the piston at the step's mean pressure, so the oil gives sum 1/2 dF dx
  more than the mechanics receives (negative: taken out). In a lossless oscillation the two cancel
  on average (symplectic Euler).

The flows of a step are those of its linearly implicit pressure step (step_flows: linearised at
p_n, at the step's pressure change; at a floor or ceiling clip the unclipped change, whose volume
went to the cavity or the relief; a chamber holding a cavity at zero change), their energies at
the step's mean pressures (midpoint rule).

    residual = stored - stored(0) - put in + dissipated

With every force and flow counted, the mechanical side closes to rounding, so the residual is the
hydraulic side's: the error of the midpoint rule, which the audit computes exactly per step,
|Vm (du - h(pm) int dp/E)| + |dV (um - u(pm))| (second order), and whatever the pressure step does
that the chamber model does not (e.g. the end-of-step volume before issue 16). The energy
tolerance is the sum of the midpoint errors plus rounding (1e-12 of the energies summed). The oil
volume per leg (compressed + displaced - cavity growth + relief = inflow) closes to rounding,
1e-12 of the volume through the ports, except in a step in which a cavity closes (its rest is
compressed linearly implicitly: up to the cavity's volume) and, with a pressure-dependent
modulus, at second order (V |dp| |1/E(p0) - 2/E(pm) + 1/E(p1)| per step): both are added to the
volume tolerance. A cavity kept while its chamber is above the floor is oil the model created
(cavitation = "lost"): `created_volume_m3`, which must be 0.

The audit follows the legs' state and MjData between physics steps, so it needs the readable
loop (simulate runs it when an audit is given); it costs ~1 ms per physics step. The valve flow
saturation and the oil temperature add no term: they change the flow law and the coefficients
the audit reads from the run's legs (docs/hydraulics.md 9.6.1). balance(drop=...) and
EnergyAudit(params=, valve=, mechanism=) are the negative controls: a term left out, or the
audit told another plant, must break the balance (tests/test_energy_audit_effects.py).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np

from stewart.physics.hydraulics import (
    CONST_RETURN_PRESSURE,
    CONST_SUPPLY_PRESSURE,
    chamber_volumes,
    step_flows,
    step_volume_position,
)
from stewart.physics.oil import effective_bulk_modulus
from stewart.physics.oil_energy import OilEnergy
from stewart.sim.energy_audit_hose import check_hoses, hose_step_terms
from stewart.sim.energy_audit_mechanism import MechanismTerms

__all__ = ["DISSIPATED", "PUT_IN", "STORED", "EnergyAudit", "EnergyBalance"]

STORED = ("kinetic", "potential", "oil", "cavity", "hose_line", "mount_spring", "cushion")
PUT_IN = ("supplied", "external", "constraints", "events", "coupling", "explicit_springs", "hose_transport")
DISSIPATED = ("valve", "leakage", "relief", "friction", "joint_friction", "mount_damping", "cushion_damping",
              "hose_resistance", "integrator")
_TERMS = STORED + PUT_IN + DISSIPATED


@dataclass(frozen=True)
class EnergyBalance:
    """The audit of a run at the start of every physics step after the first, t (N,) [s]:
    stored energies [J] (STORED), the energy put in and dissipated since t = 0 [J] (PUT_IN,
    DISSIPATED; cumulative), the residual [J] and its tolerance, the oil-volume residual per leg
    [m^3] (N, legs) and its tolerance, and the largest oil volume the pressure floor created
    [m^3] (0 unless cavitation = "lost")."""

    t: np.ndarray
    stored: dict
    put_in: dict
    dissipated: dict
    residual_j: np.ndarray
    tolerance_j: float
    volume_residual_m3: np.ndarray
    volume_tolerance_m3: float
    created_volume_m3: float = 0.0
    stored_start: dict | None = None  # the stored energies at t_0 [J]

    def contribution(self, term: str) -> np.ndarray:
        """A term's share of stored - put in + dissipated since t_0 [J] (N,): leaving the term out
        of the balance moves the residual by minus this."""
        if term in self.stored:
            return self.stored[term] - self.stored_start[term]
        return -self.put_in[term] if term in self.put_in else self.dissipated[term]

    @property
    def worst_residual_j(self) -> float:
        return float(np.max(np.abs(self.residual_j)))

    @property
    def worst_volume_residual_m3(self) -> float:
        return float(np.max(np.abs(self.volume_residual_m3)))

    @property
    def closes(self) -> bool:
        """Both balances within their tolerances at every step, and no oil created (a cavity
        volume kept while its chamber's pressure is above the floor: cavitation = "lost")."""
        return (self.worst_residual_j <= self.tolerance_j
                and self.worst_volume_residual_m3 <= self.volume_tolerance_m3
                and self.created_volume_m3 == 0.0)

    def totals(self) -> dict[str, float]:
        """Final values [J]: the change of each stored energy and each cumulative flow."""
        out = {f"stored {k}": float(v[-1] - v[0]) for k, v in self.stored.items()}
        out.update({k: float(v[-1]) for k, v in {**self.put_in, **self.dissipated}.items()})
        return out


class EnergyAudit:
    """Observer of one run: simulate(..., audit=EnergyAudit()); see the module docstring.

    params, valve, mechanism: the model the audit assumes instead of the run's (HydraulicParams,
    ValveParams, the mechanism constants of stewart.physics.mechanism_forces): for negative
    controls only (an audit told the wrong plant must not close)."""

    def __init__(self, params=None, valve=None, mechanism=None):
        self._override = {"params": params, "valve": valve, "mechanism": mechanism}

    def start(self, r) -> None:
        """Called by the loop after its set-up (initial state and hold point), before step 1."""
        self.hoses = hasattr(r.legs, "hose_state")
        if self.hoses:
            check_hoses(r.legs)
        self.model, self.data, self.legs = r.model, r.data, r.legs
        self.h = float(r.physics_dt)
        self.slide_q, self.slide_v, self.body = r.slide_q, r.slide_v, r.body
        o = self._override
        p = self.params = r.legs.params if o["params"] is None else o["params"]
        self.valve = r.legs.valve if o["valve"] is None else o["valve"]
        self.mechanism = MechanismTerms(r.platform, r.model, r.mechanism if o["mechanism"] is None
                                        else o["mechanism"])
        self.mj_spring = []
        self.model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY  # data.energy in mj_step
        self.oil = OilEnergy(p.bulk_modulus_pa, r.legs.oil, r.legs.pressure_floor_pa,
                             1.2 * r.legs.pressure_ceiling_pa)
        self.refill = p.cavitation == "refill"
        self._mass, self._inertia = self.model.body_mass.copy(), self.model.body_inertia.copy()
        self._jv, self._qfrc, self._mdv = np.zeros(0), np.zeros(self.model.nv), np.zeros(self.model.nv)
        self.t, self.rows, self.volume_rows, self.volume_slack, self.step_rows = [], [], [], [], []
        self.port_volume, self.created, self.quadrature = 0.0, 0.0, []
        self.energy_before_event = {}
        self._remember()

    def _remember(self) -> None:
        d, legs = self.data, self.legs
        self._x = d.qpos[self.slide_q].copy()
        self._qpos, self._qvel = d.qpos.copy(), d.qvel.copy()
        self._state, self._aux, self._force = legs.state.copy(), legs.aux.copy(), d.ctrl.copy()
        self._hose = legs.hose_state.copy() if self.hoses else None
        c = legs.constants
        self._ps, self._pt = float(c[CONST_SUPPLY_PRESSURE]), float(c[CONST_RETURN_PRESSURE])

    def after_step(self) -> None:
        """Called after mj_step and the legs' advance of one physics step."""
        m, d, legs, h = self.model, self.data, self.legs, self.h
        term = dict.fromkeys(_TERMS, 0.0)
        if not (np.array_equal(m.body_mass, self._mass) and np.array_equal(m.body_inertia, self._inertia)):
            # a payload change at t_n, before this step: the jump belongs to the flows up to t_n
            before = self._energy_with(self._mass, self._inertia)  # (kinetic, potential) [J]
            if self.rows:
                self.rows[-1][_TERMS.index("events")] += float(np.sum(d.energy)) - sum(before)
                self.energy_before_event[len(self.rows) - 1] = before  # the step up to t_n
            self._mass, self._inertia = m.body_mass.copy(), m.body_inertia.copy()
        term["kinetic"], term["potential"] = float(d.energy[1]), float(d.energy[0])  # at t_n
        if legs.supply is None:  # the port pressures change only at events, before the step
            c = legs.constants
            self._ps, self._pt = float(c[CONST_SUPPLY_PRESSURE]), float(c[CONST_RETURN_PRESSURE])
        x1, v1 = d.qpos[self.slide_q].copy(), d.qvel[self.slide_v].copy()
        dx = x1 - self._x
        if self.hoses:
            volume, slack, quadrature, port_volume, created = hose_step_terms(self, term, x1, v1, dx)
            self.volume_rows.append(volume)
            self.volume_slack.append(slack)
            self.quadrature.append(quadrature)
            self.port_volume += port_volume
            self.created = max(self.created, created)
        else:
            self._chamber_terms(term, x1, v1, dx)
        self._mechanics(term, dx)
        self.rows.append([term[k] for k in _TERMS])
        self.t.append(len(self.t) * h)
        self._remember()

    def _chamber_terms(self, term, x1, v1, dx) -> None:
        """The hoseless legs' hydraulic terms of the step (the chambers are the oil's nodes)."""
        legs, p, h = self.legs, self.params, self.h
        s1, aux0, aux1 = legs.state, self._aux, legs.aux
        p1, p2 = self._state[:, 0], self._state[:, 1]
        floor, ceiling = legs.pressure_floor_pa, legs.pressure_ceiling_pa
        v10, v20 = chamber_volumes(self._x, p)
        term["oil"] = float(np.sum(self.oil.energy(p1, v10) + self.oil.energy(p2, v20)))
        term["cavity"] = -floor * float(np.sum(aux0[:, 1] + aux0[:, 2]))

        # the step's pressure changes (at a clip: unclipped; a held cavity: none)
        vol1, vol2 = chamber_volumes(step_volume_position(x1, v1, h, p), p)
        e1 = self._modulus(0.5 * (p1 + s1[:, 0]))
        e2 = self._modulus(0.5 * (p2 + s1[:, 1]))
        cav1, cav2, rel = (aux1[:, k] - aux0[:, k] for k in (1, 2, 3))
        held1 = self.refill & (aux0[:, 1] > 0.0)
        held2 = self.refill & (aux0[:, 2] > 0.0)
        top1, top2 = (rel > 0) & (s1[:, 0] == ceiling), (rel > 0) & (s1[:, 1] == ceiling)
        share = np.where(top1 & top2, 0.5, 1.0) * rel  # (both chambers at once: split evenly)
        dp1 = s1[:, 0] - p1 - np.where(~held1 & (cav1 > 0), cav1, 0.0) * e1 / vol1 \
            + np.where(top1, share, 0.0) * e1 / vol1
        dp2 = s1[:, 1] - p2 - np.where(~held2 & (cav2 > 0), cav2, 0.0) * e2 / vol2 \
            + np.where(top2, share, 0.0) * e2 / vol2
        q = step_flows(s1[:, 2], p1, p2, dp1, dp2, p, self._ps, valve=self.valve,
                       tank_pressure_pa=self._pt)

        # energies of the flows at the step's mean pressures
        hs, ht = self.oil.enthalpy(self._ps), self.oil.enthalpy(self._pt)
        h1, h2 = self.oil.enthalpy(0.5 * (p1 + s1[:, 0])), self.oil.enthalpy(0.5 * (p2 + s1[:, 1]))
        q_p = q["PA"] + q["PB"] + q["lPA"] + q["lPB"]
        q_t = q["AT"] + q["BT"] + q["lAT"] + q["lBT"]
        term["supplied"] = h * float(np.sum(hs * q_p - ht * q_t))
        term["valve"] = h * float(np.sum(q["PA"] * (hs - h1) + q["AT"] * (h1 - ht)
                                         + q["PB"] * (hs - h2) + q["BT"] * (h2 - ht)))
        term["leakage"] = h * float(np.sum(
            q["lPA"] * (hs - h1) + q["lAT"] * (h1 - ht) + q["lPB"] * (hs - h2) + q["lBT"] * (h2 - ht)
            + q["i"] * (h1 - h2) + q["e1"] * h1 + q["e2"] * h2))
        term["relief"] = float(np.sum(rel)) * float(self.oil.enthalpy(ceiling))
        self._chamber_volumes(term, p1, p2, s1, vol1, vol2, v10, v20, x1, dx, q, cav1, cav2, rel,
                              held1, held2, aux0, aux1, floor, q_p, q_t)

    def _mechanics(self, term, dx) -> None:
        """The rigid bodies' and the mechanism's terms of the step."""
        m, d, p, h = self.model, self.data, self.params, self.h
        s1, p1, p2 = self.legs.state, self._state[:, 0], self._state[:, 1]

        # mechanics: friction in the leg force and MuJoCo's rows, constraints, wrench, the scheme
        a1, a2 = p.cap_area_m2, p.rod_area_m2
        chamber = a1 * p1 - a2 * p2
        power = d.efc_force[: d.nefc] * self._constraint_velocities(d.qvel)
        friction_rows = d.efc_type[: d.nefc] == mujoco.mjtConstraint.mjCNSTR_FRICTION_DOF
        per_dof = -h * d.qvel * d.qfrc_damper  # MuJoCo's joint damping and frictionloss, per dof
        np.add.at(per_dof, d.efc_id[: d.nefc][friction_rows], -h * power[friction_rows])
        seals, hinges, mounts = self.mechanism.split_dissipation(per_dof)
        term["friction"] = float(np.sum((chamber - self._force) * dx)) + seals
        term["joint_friction"] += hinges
        term["mount_damping"] = mounts
        term["constraints"] = h * float(np.sum(power[~friction_rows]))
        term["external"] = self._wrench_work(d.qvel)
        # the explicit mechanism forces (stewart.physics.mechanism_forces), recomputed per effect
        mech = self.mechanism
        mech.terms(term, self._qpos, self._qvel, d.qpos, d.qvel, h)
        mj_spring = mech.mujoco_spring_energy(self._qpos)  # the mount slides' share of MuJoCo's
        self.mj_spring.append(mj_spring)
        term["potential"] -= mj_spring
        term["mount_spring"] = mj_spring + mech.dead_zone_energy(self._qpos)
        term["cushion"] = mech.cushion_energy(self._qpos)
        # the semi-implicit Euler step's own energy defect, from MuJoCo's inertia and bias forces
        # at the step's start (completed with the next step's energies in balance())
        dv = d.qvel - self._qvel
        mujoco.mj_mulM(m, d, self._mdv, dv)
        # 1/2 dv' M0 dv, less the work of what the implicit velocity update adds to M0 dv = h f
        implicit = float(d.qvel @ self._mdv) - h * float(d.qvel @ (d.qfrc_smooth + d.qfrc_constraint))
        term["integrator"] += 0.5 * float(dv @ self._mdv) - implicit  # (+= : the lines' own, energy_audit_hose)
        mujoco.mj_mulM(m, d, self._mdv, d.qvel)
        # h v1' (Coriolis + gravity - joint springs)(q0): the springs' potential is MuJoCo's too
        self.step_rows.append((0.5 * float(d.qvel @ self._mdv),  # 1/2 v1' M0 v1
                               h * float(d.qvel @ (d.qfrc_bias - d.qfrc_spring))))
        term["coupling"] = -0.5 * float(np.sum((a1 * (s1[:, 0] - p1) - a2 * (s1[:, 1] - p2)) * dx))

    def _chamber_volumes(self, term, p1, p2, s1, vol1, vol2, v10, v20, x1, dx, q, cav1, cav2, rel,
                         held1, held2, aux0, aux1, floor, q_p, q_t) -> None:
        p, h = self.params, self.h
        a1, a2 = p.cap_area_m2, p.rod_area_m2
        # oil volume per leg: compressed + displaced - cavity growth + relief - inflow
        n1 = q["PA"] - q["AT"] + q["lPA"] - q["lAT"] - q["i"] - q["e1"]
        n2 = q["PB"] - q["BT"] + q["lPB"] - q["lBT"] + q["i"] - q["e2"]
        c1, s1_ = self._compressed(p1, s1[:, 0], vol1)
        c2, s2_ = self._compressed(p2, s1[:, 1], vol2)
        self.volume_rows.append(c1 + c2 + (a1 - a2) * dx - cav1 - cav2 + rel - h * (n1 + n2))
        # where a held cavity closed in the step: its rest was compressed linearly implicitly
        closed = (held1 & (aux1[:, 1] == 0.0)) | (held2 & (aux1[:, 2] == 0.0))
        closing = np.where(closed, np.abs(aux0[:, 1] + aux0[:, 2]), 0.0)
        self.volume_slack.append(s1_ + s2_ + closing)
        self.port_volume += h * float(np.sum(np.abs(q_p) + np.abs(q_t)))
        # the exact error of taking the flows' energy at the step's mean pressure (midpoint rule):
        # U1 - U0 = Vm du + um dV, against Vm h(pm) int dp/E + (h(pm) - pm) dV
        v11, v21 = chamber_volumes(x1, p)
        self.quadrature.append(
            self._midpoint_error(p1, s1[:, 0], v10, v11, c1 / vol1)
            + self._midpoint_error(p2, s1[:, 1], v20, v21, c2 / vol2))
        # oil the floor created: a cavity kept while its chamber is above the floor
        self.created = max(self.created, float(np.sum(np.where(s1[:, 0] > floor, aux1[:, 1], 0.0)
                                                      + np.where(s1[:, 1] > floor, aux1[:, 2], 0.0))))

    # ---- helpers ----------------------------------------------------------------------------
    def _modulus(self, p):
        return effective_bulk_modulus(p, self.params.bulk_modulus_pa, self.legs.oil)

    def _compressed(self, pa, pb, volume):
        """(V int dp/E from pa to pb [m^3], its second-order slack [m^3]): exact for a constant
        modulus; else 3-point Gauss, against which the step's mid-pressure modulus differs by
        up to V |dp| |1/E(pa) - 2/E(mid) + 1/E(pb)| (the curvature of 1/E over the step)."""
        if self.oil.constant:
            return volume * (pb - pa) / self.params.bulk_modulus_pa, np.zeros_like(pa)
        mid, half = 0.5 * (pa + pb), 0.5 * (pb - pa)
        g = np.sqrt(0.6)
        ia, im, ib = 1 / self._modulus(pa), 1 / self._modulus(mid), 1 / self._modulus(pb)
        exact = half * (5 / self._modulus(mid - g * half) + 8 * im + 5 / self._modulus(mid + g * half)) / 9
        return volume * exact, volume * np.abs(2 * half) * np.abs(ia - 2 * im + ib)

    def _midpoint_error(self, pa, pb, va, vb, compressibility) -> float:
        """|Vm (du - h(pm) I)| + |dV (um - u(pm))| [J] summed over the legs (I = int dp/E)."""
        pm = 0.5 * (pa + pb)
        ua, ub, um = (self.oil.energy_density(q) for q in (pa, pb, pm))
        vm = 0.5 * (va + vb)
        return float(np.sum(np.abs(vm * (ub - ua - self.oil.enthalpy(pm) * compressibility))
                            + np.abs((vb - va) * (0.5 * (ua + ub) - um))))

    def _constraint_velocities(self, qvel) -> np.ndarray:
        d = self.data
        if self._jv.shape[0] != d.nefc:
            self._jv = np.zeros(d.nefc)
        if d.nefc:
            mujoco.mj_mulJacVec(self.model, d, self._jv, qvel)  # the Jacobian at the step's start
        return self._jv

    def _wrench_work(self, qvel) -> float:
        d = self.data
        f = d.xfrc_applied[self.body]
        if not np.any(f):
            return 0.0
        self._qfrc[:] = 0.0
        mujoco.mj_applyFT(self.model, d, f[:3].copy(), f[3:].copy(), d.xipos[self.body].copy(),
                          self.body, self._qfrc)
        return self.h * float(self._qfrc @ qvel)

    def _energy_with(self, mass, inertia) -> tuple[float, float]:
        """(kinetic, potential) energy [J] of the state at the step's start with other masses."""
        m = copy.copy(self.model)
        m.body_mass[:], m.body_inertia[:] = mass, inertia
        d = mujoco.MjData(m)
        d.qpos[:], d.qvel[:] = self._qpos, self._qvel
        mujoco.mj_forward(m, d)
        return float(d.energy[1]), float(d.energy[0])

    # ---- result -----------------------------------------------------------------------------
    def balance(self, drop: tuple[str, ...] = ()) -> EnergyBalance:
        """The balance at the start of every audited step after the first. drop: terms left out
        of the residual (negative controls: each effect's term must matter)."""
        unknown = set(drop) - set(_TERMS)
        if unknown:
            raise ValueError(f"no such energy terms: {sorted(unknown)}; terms: {_TERMS}")
        if len(self.rows) < 2:
            raise ValueError("the energy audit needs at least two physics steps")
        rows = np.array(self.rows)
        col = {k: rows[:, i] for i, k in enumerate(_TERMS)}
        # step n's defect: KE_n+1 + PE_n+1 - KE_n - PE_n = (work of every force but the bias
        # forces) - [1/2 dv'M0 dv - (KE_n+1 - 1/2 v1'M0 v1) + h v1' bias0 - (PE_n+1 - PE_n)]
        half_m0, bias_work = np.array(self.step_rows).T
        ke, pe = col["kinetic"], col["potential"] + np.array(self.mj_spring)  # MuJoCo's potential
        ke_next, pe_next = ke[1:].copy(), pe[1:].copy()
        for n, (k_before, p_before) in self.energy_before_event.items():
            ke_next[n], pe_next[n] = k_before, p_before  # the masses of the step itself
        col["integrator"] = col["integrator"].copy()
        col["integrator"][:-1] += half_m0[:-1] - ke_next + bias_work[:-1] - (pe_next - pe[:-1])
        stored = {k: col[k][1:] for k in STORED}  # at t_1 .. t_n-1
        put_in = {k: np.cumsum(col[k][:-1]) for k in PUT_IN}  # steps 0 .. n-2
        dissipated = {k: np.cumsum(col[k][:-1]) for k in DISSIPATED}
        kept = [k for k in _TERMS if k not in drop]
        start = sum(col[k][0] for k in STORED if k in kept)  # at t_0
        total = sum(v for k, v in stored.items() if k in kept)
        residual = total - start - sum(v for k, v in put_in.items() if k in kept) \
            + sum(v for k, v in dissipated.items() if k in kept)
        # the flows' midpoint rule (exact per step) and rounding: 1e-12 of what was summed
        flows = [col[k] for k in PUT_IN + DISSIPATED]
        summed = float(np.max(np.abs(total))) + float(np.sum(np.abs(flows)))
        tolerance = float(np.sum(self.quadrature[:-1])) + 1e-12 * summed
        volumes = np.cumsum(np.array(self.volume_rows)[:-1], axis=0)
        slack = float(np.max(np.sum(np.array(self.volume_slack), axis=0)))
        return EnergyBalance(
            t=np.array(self.t[1:]), stored=stored, put_in=put_in, dissipated=dissipated,
            residual_j=residual, tolerance_j=tolerance, volume_residual_m3=volumes,
            volume_tolerance_m3=1e-12 * max(self.port_volume, 1e-9) + slack,
            created_volume_m3=self.created, stored_start={k: float(col[k][0]) for k in STORED})
