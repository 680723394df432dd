"""The hydraulic side of the energy and oil-volume audit for legs with hoses (stewart.physics.hose,
issue 16): four oil nodes per leg (valve port A, cap chamber, rod chamber, valve port B) and two
lines (stewart.sim.energy_audit calls `hose_step_terms` once per physics step).

Per leg and step (states n -> n+1 of the kernel, stewart.physics.hose_kernel):
- stored: the nodes' oil V u(p) (a port node holds half the line's volume V_h/2, a chamber node
  its chamber's volume at the step's midpoint plus V_h/2), the lines' kinetic energy 1/2 L q^2
  ("hose_line"), the four nodes' cavities -p_floor V_cav ("cavity");
- the valve's edges at the port pressures (supplied, valve, edge leakage), the cross-piston and
  external leakage at the chamber pressures, all as stewart.physics.pressure_step.step_flows;
- the line flow q_th = q_n + theta dq (the kernel's line terms), read from the states;
- dissipated in the line's resistance: h R q_th^2 ("hose_resistance"); the line step's own
  numerical damping (theta - 1/2) L dq^2 ("integrator"; 0 for the trapezoidal theta = 1/2);
- put in by the lumped line ("hose_transport"): the line moves a volume flow q_th from a node at
  enthalpy h(p_v) to one at h(p) while its momentum equation works with the pressure difference
  p_v - p: h q_th [(p_v - p)_th - (h(p_v,m) - h(p_m))], the line's model error, of relative size
  p / E against the resistance's dissipation (an incompressible line between compressible nodes).
  Its pressure difference is taken from the line equation itself, L dq = h ((p_v - p)_th - R q_th).
"""

from __future__ import annotations

import numpy as np

from stewart.core.errors import ConfigError
from stewart.physics.hydraulics import chamber_volumes, step_flows, step_volume_position

__all__ = ["check_hoses", "hose_step_terms"]


def check_hoses(legs) -> None:
    """The audit's node energies need one modulus per node: the lines' oil must be the chambers'."""
    if legs.hose.bulk_modulus_pa is not None and legs.hose.bulk_modulus_pa != legs.params.bulk_modulus_pa:
        raise ConfigError("the energy audit needs the lines' oil to be the chambers' (a line modulus of "
                          "its own, wall expansion, has its own energy): remove hose.bulk_modulus_pa",
                          key="bulk_modulus_pa")


def _unclipped(new, old, cav_growth, held, top, share, cap):
    """The node's pressure change before the clip: the cavity grown at the floor or the relief's
    share at the ceiling, over the node's capacitance cap [m^3/Pa]; a held node: its change."""
    return new - old - np.where(~held & (cav_growth > 0), cav_growth, 0.0) / cap + np.where(top, share, 0.0) / cap


def hose_step_terms(audit, term: dict, x1, v1, dx) -> tuple:
    """Fill term (the step's energy terms [J]) for legs with hoses; returns (volume residual per
    leg [m^3], its slack [m^3], the midpoint-rule error [J], the port volume [m^3], the oil created
    [m^3])."""
    legs, p, h, oil = audit.legs, audit.params, audit.h, audit.oil
    lumped = legs.lumped
    vh, lo, res = 0.5 * lumped.volume_m3, lumped.inertance_kg_m4, lumped.resistance_pa_s_per_m3
    th = float(legs.hose_constants[4])
    s0, s1, hs0, hs1 = audit._state, legs.state, audit._hose, legs.hose_state
    aux0, aux1 = audit._aux, legs.aux
    floor, ceiling = legs.pressure_floor_pa, legs.pressure_ceiling_pa
    # nodes in the order port A, chamber 1, chamber 2, port B: pressures, cavities
    old = [hs0[:, 0], s0[:, 0], s0[:, 1], hs0[:, 1]]
    new = [hs1[:, 0], s1[:, 0], s1[:, 1], hs1[:, 1]]
    cav0 = [hs0[:, 4], aux0[:, 1], aux0[:, 2], hs0[:, 5]]
    cav1 = [hs1[:, 4], aux1[:, 1], aux1[:, 2], hs1[:, 5]]
    v10, v20 = chamber_volumes(audit._x, p)
    v11, v21 = chamber_volumes(x1, p)
    vm1, vm2 = chamber_volumes(step_volume_position(x1, v1, h, p), p)
    n = s0.shape[0]
    port = np.full(n, vh)
    vol_start, vol_end, vol_mid = ([port, a + vh, b + vh, port] for a, b in ((v10, v20), (v11, v21), (vm1, vm2)))
    term["oil"] = float(sum(np.sum(oil.energy(pk, vk)) for pk, vk in zip(old, vol_start)))
    term["cavity"] = -floor * float(sum(np.sum(c) for c in cav0))
    qa0, qb0, qa1, qb1 = hs0[:, 2], hs0[:, 3], hs1[:, 2], hs1[:, 3]
    term["hose_line"] = 0.5 * lo * float(np.sum(qa0**2 + qb0**2))

    # the nodes' pressure changes before the clip; the relief volume split among the nodes at it
    rel = aux1[:, 3] - aux0[:, 3]
    growth = [c1 - c0 for c0, c1 in zip(cav0, cav1)]
    held = [audit.refill & (c > 0.0) for c in cav0]
    top = [(rel > 0) & (q == ceiling) for q in new]
    count = np.maximum(sum(t.astype(float) for t in top), 1.0)
    mods = [audit._modulus(0.5 * (a + b)) for a, b in zip(old, new)]
    caps = [vk / e for vk, e in zip(vol_mid, mods)]
    dp = [_unclipped(a, b, g, hk, t, rel / count, c) for a, b, g, hk, t, c in zip(new, old, growth, held, top, caps)]
    valve = step_flows(s1[:, 2], old[0], old[3], dp[0], dp[3], p, audit._ps, valve=audit.valve,
                       tank_pressure_pa=audit._pt)
    leak = step_flows(s1[:, 2], old[1], old[2], dp[1], dp[2], p, audit._ps, valve=audit.valve,
                      tank_pressure_pa=audit._pt)
    qth_a, qth_b = qa0 + th * (qa1 - qa0), qb0 + th * (qb1 - qb0)

    hm = [oil.enthalpy(0.5 * (a + b)) for a, b in zip(old, new)]  # the nodes' mean enthalpies
    hs, ht = oil.enthalpy(audit._ps), oil.enthalpy(audit._pt)
    ha, h1, h2, hb = hm
    q_p = valve["PA"] + valve["PB"] + valve["lPA"] + valve["lPB"]
    q_t = valve["AT"] + valve["BT"] + valve["lAT"] + valve["lBT"]
    term["supplied"] = h * float(np.sum(hs * q_p - ht * q_t))
    term["valve"] = h * float(np.sum(valve["PA"] * (hs - ha) + valve["AT"] * (ha - ht)
                                     + valve["PB"] * (hs - hb) + valve["BT"] * (hb - ht)))
    term["leakage"] = h * float(np.sum(
        valve["lPA"] * (hs - ha) + valve["lAT"] * (ha - ht) + valve["lPB"] * (hs - hb) + valve["lBT"] * (hb - ht)
        + leak["i"] * (h1 - h2) + leak["e1"] * h1 + leak["e2"] * h2))
    term["relief"] = float(np.sum(rel)) * float(oil.enthalpy(ceiling))
    # the lines: L dq = h ((p_v - p)_th - R q_th), so the line's pressure difference is known
    transport = 0.0
    for dq, qth, h_port, h_chamber in ((qa1 - qa0, qth_a, ha, h1), (qb1 - qb0, qth_b, hb, h2)):
        drop = lo * dq / h + res * qth
        term["hose_resistance"] += h * res * float(np.sum(qth**2))
        term["integrator"] += (th - 0.5) * lo * float(np.sum(dq**2))
        transport += h * float(np.sum(qth * (drop - (h_port - h_chamber))))
    term["hose_transport"] = transport

    # oil volume per leg: compressed + displaced - cavity growth + relief - inflow at the ports
    a1, a2 = p.cap_area_m2, p.rod_area_m2
    inflow = (valve["PA"] - valve["AT"] + valve["lPA"] - valve["lAT"]
              + valve["PB"] - valve["BT"] + valve["lPB"] - valve["lBT"] - leak["e1"] - leak["e2"])
    compressed = [audit._compressed(a, b, vk) for a, b, vk in zip(old, new, vol_mid)]
    volume = sum(c for c, _ in compressed) + (a1 - a2) * dx - sum(growth) + rel - h * inflow
    closing = sum(np.where(hk & (c == 0.0), c0, 0.0) for hk, c, c0 in zip(held, cav1, cav0))
    slack = sum(s for _, s in compressed) + closing
    quadrature = sum(audit._midpoint_error(a, b, va, vb, c / vk)
                     for a, b, va, vb, (c, _), vk in zip(old, new, vol_start, vol_end, compressed, vol_mid))
    created = float(sum(np.sum(np.where(q > floor, c, 0.0)) for q, c in zip(new, cav1)))
    return volume, slack, quadrature, h * float(np.sum(np.abs(q_p) + np.abs(q_t))), created
