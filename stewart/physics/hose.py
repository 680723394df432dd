"""Hoses between the servo valve and the cylinder: a lumped line per chamber (issue 16), off unless
a `[hose]` table is given.

Each chamber j (1 cap, 2 rod) is fed through one pi segment of a line of length l and inner
diameter d: half the line's volume at the valve port (pressure p_vj), the other half added to the
chamber (pressure p_j), and between them the oil column's inertance and laminar resistance:

    C_v dp_vj/dt = Q_vj(p_vj) - q_j                       C_v = (V_h / 2) / beta_h
    L   dq_j/dt  = p_vj - p_j - R q_j                     L = rho l / A_h
    C_j dp_j/dt  = q_j -/+ A_j v - leakage_j(p1, p2)      C_j = V_j(x) / beta + (V_h / 2) / beta_h

with A_h = pi d^2 / 4, V_h = A_h l, R = 128 mu l / (pi d^4) (Hagen-Poiseuille; mu from
[oil_temperature], else VG 46 at 40 degC), rho the oil density, beta_h the effective modulus of the
oil in the hose (the hose wall's expansion in series; default the oil's). The valve's flows Q_vj
are the HydraulicParams/ValveParams valve at the valve-port pressures; the piston force stays
A1 p1 - A2 p2 of the chamber pressures. What a controller reads as p1, p2 is `pressure_sensing`:
"chamber" (p1, p2) or "valve_port" (p_v1, p_v2).

Closed forms (tests/test_hose.py, docs/hydraulics.md "Hoses"):
- the transmission-line mode, valve closed and piston blocked: the two volumes through L and R,
  omega_0^2 = 1 / (L C_e), zeta = (R / 2) sqrt(C_e / L), C_e = C_v C_j / (C_v + C_j); the
  distributed line it approximates has tan(kl) = -(C_j' / C_line) kl (C_j' the chamber's own,
  C_line = A_h l / beta_h), which a single pi segment underestimates by 10 % (large chamber) to
  36 % (no chamber) in frequency;
- with the piston moving, the hose volume softens the oil column and its resistance damps it: the
  eigenvalues of the linearised leg (`leg_linear_model`).

Numerics (per physics step h, per leg: both chambers, coupled through the cross-piston leakage Ci):
one linearly implicit step (I - h A) dy = h f(y_n) with A the Jacobian's line terms at theta = 1/2
(the trapezoidal rule: no numerical damping of the ~250 Hz line mode, frequency warped to
(2/h) atan(omega h / 2)) and the valve's conductance and the leakages at theta = 1 (L-stable in
the stiff orifice poles). A line whose mode the step cannot resolve (omega_0 h > 2, a short hose)
gets theta = 1 for its terms too (`line_theta`): the trapezoidal rule is not L-stable and would
keep such a mode ringing near the Nyquist frequency; backward Euler damps it. Chamber volumes at
the step's midpoint x - h v / 2, cavities kept and refilled, the oil modulus E(p) of an [oil]
model at the step's mid-pressure (all as the hoseless kernel and its HydraulicParams choices).
stewart.physics.hose_step.hose_step is the numpy twin of the compiled stewart.physics.hose_kernel.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from stewart.core import checks
from stewart.core.errors import ConfigError
from stewart.physics.hydraulic_params import HydraulicParams

__all__ = ["SENSING", "HoseLumped", "HoseParams", "leg_linear_model", "line_mode", "line_theta"]

SENSING = ("chamber", "valve_port")
# VG 46 at 40 degC, where the [hydraulics] defaults hold (stewart.physics.oil_temperature).
_REFERENCE_VISCOSITY_PA_S = 46e-6 * 870.0
_REFERENCE_DENSITY_KG_M3 = 870.0
THETA_LINE = 0.5  # trapezoidal weight of the line terms (module docstring)
MAX_RESOLVED_OMEGA_DT = 2.0  # beyond: the line mode is not resolved, backward Euler (theta 1)


@dataclass(frozen=True)
class HoseParams:
    """length_m [m] and inner_diameter_m [m] of the line to each chamber; bulk_modulus_pa [Pa] of
    the oil in it (None: the [hydraulics] bulk modulus, a rigid line); pressure_sensing: where
    the controllers' p1, p2 are read, "chamber" or "valve_port"."""

    length_m: float = 1.0
    inner_diameter_m: float = 0.010
    bulk_modulus_pa: float | None = None
    pressure_sensing: str = "chamber"

    def __post_init__(self) -> None:
        object.__setattr__(self, "length_m", checks.number(self.length_m, "length_m", positive=True,
                                                          maximum=100.0, label="HoseParams.length_m"))
        object.__setattr__(self, "inner_diameter_m", checks.number(
            self.inner_diameter_m, "inner_diameter_m", positive=True, maximum=0.2,
            label="HoseParams.inner_diameter_m"))
        if self.bulk_modulus_pa is not None:
            object.__setattr__(self, "bulk_modulus_pa", checks.number(
                self.bulk_modulus_pa, "bulk_modulus_pa", positive=True, maximum=1e11,
                label="HoseParams.bulk_modulus_pa"))
        if self.pressure_sensing not in SENSING:
            raise ConfigError(f"HoseParams.pressure_sensing = {self.pressure_sensing!r} is out of range; "
                              f"valid: {', '.join(map(repr, SENSING))}", key="pressure_sensing")

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> HoseParams:
        unknown = sorted(str(k) for k in d if k not in cls.field_names())
        if unknown:
            raise ConfigError(f"unknown hose key(s) {', '.join(unknown)}; valid: "
                              f"{', '.join(cls.field_names())}", key=unknown[0])
        return cls(**dict(d))

    def lumped(self, params: HydraulicParams, viscosity_pa_s: float | None = None,
               density_kg_m3: float | None = None) -> HoseLumped:
        """The lumped values for these hoses on `params`' oil (viscosity and density default to
        VG 46 at 40 degC)."""
        mu = _REFERENCE_VISCOSITY_PA_S if viscosity_pa_s is None else float(viscosity_pa_s)
        rho = _REFERENCE_DENSITY_KG_M3 if density_kg_m3 is None else float(density_kg_m3)
        area = math.pi * self.inner_diameter_m**2 / 4.0
        beta = params.bulk_modulus_pa if self.bulk_modulus_pa is None else self.bulk_modulus_pa
        return HoseLumped(
            volume_m3=area * self.length_m,
            inertance_kg_m4=rho * self.length_m / area,
            resistance_pa_s_per_m3=128.0 * mu * self.length_m / (math.pi * self.inner_diameter_m**4),
            bulk_modulus_pa=float(beta),
            valve_port_sensing=self.pressure_sensing == "valve_port",
        )


@dataclass(frozen=True)
class HoseLumped:
    """The pi segment of one hose: volume_m3 (half at the valve port, half at the chamber),
    inertance_kg_m4 [kg/m^4 = Pa s^2/m^3], resistance_pa_s_per_m3, bulk_modulus_pa of its oil."""

    volume_m3: float
    inertance_kg_m4: float
    resistance_pa_s_per_m3: float
    bulk_modulus_pa: float
    valve_port_sensing: bool = False

    @property
    def port_capacitance_m3_per_pa(self) -> float:
        """C_v = (V_h / 2) / beta_h [m^3/Pa]."""
        return 0.5 * self.volume_m3 / self.bulk_modulus_pa

    def chamber_capacitance_m3_per_pa(self, chamber_volume_m3, chamber_modulus_pa):
        """C_j = V_j / beta + (V_h / 2) / beta_h [m^3/Pa]."""
        return np.asarray(chamber_volume_m3) / chamber_modulus_pa + self.port_capacitance_m3_per_pa


def line_mode(hose: HoseLumped, chamber_capacitance_m3_per_pa: float) -> tuple[float, float]:
    """(omega_0 [rad/s], zeta [-]) of the line mode between the valve-port and chamber volumes."""
    c_v = hose.port_capacitance_m3_per_pa
    c_e = c_v * chamber_capacitance_m3_per_pa / (c_v + chamber_capacitance_m3_per_pa)
    lo = hose.inertance_kg_m4
    return 1.0 / math.sqrt(lo * c_e), 0.5 * hose.resistance_pa_s_per_m3 * math.sqrt(c_e / lo)


def line_theta(hose: HoseLumped, dt: float) -> float:
    """theta of the line terms at step dt [s]: 1/2 while the fastest line mode (the valve-port
    volume alone against the inertance, omega = 1/sqrt(L C_v)) satisfies omega dt <= 2, else 1."""
    omega_max = 1.0 / math.sqrt(hose.inertance_kg_m4 * hose.port_capacitance_m3_per_pa)
    return THETA_LINE if omega_max * dt <= MAX_RESOLVED_OMEGA_DT else 1.0


# ---------------------------------------------------------------------------------------------
# linear model of one leg with hoses (the closed-form reference)
# ---------------------------------------------------------------------------------------------
def leg_linear_model(params: HydraulicParams, hose: HoseLumped, x0: float, mass_kg: float, *,
                     kc1: float = 0.0, kc2: float = 0.0, viscous_n_s_per_m: float | None = None) -> np.ndarray:
    """A (8, 8) of the leg linearised at x0 [m], spool fixed: states (x, v, p_v1, q1, p1, p_v2, q2,
    p2); kc1, kc2 [m^3/(s Pa)] the valve's flow-pressure coefficients at the ports (-dQ_vj/dp_vj,
    2 Kl at a closed critically lapped valve); viscous friction b (default params')."""
    b = params.viscous_friction_n_s_per_m if viscous_n_s_per_m is None else viscous_n_s_per_m
    v1, v2 = (params.dead_volume_cap_m3 + params.cap_area_m2 * x0,
              params.dead_volume_rod_m3 + params.rod_area_m2 * (params.stroke_m - x0))
    beta = params.bulk_modulus_pa
    c1, c2 = v1 / beta + hose.port_capacitance_m3_per_pa, v2 / beta + hose.port_capacitance_m3_per_pa
    cv, lo, res = hose.port_capacitance_m3_per_pa, hose.inertance_kg_m4, hose.resistance_pa_s_per_m3
    ci, ce = params.internal_leakage_m3_per_s_pa, params.external_leakage_m3_per_s_pa
    a1, a2 = params.cap_area_m2, params.rod_area_m2
    a = np.zeros((8, 8))
    a[0, 1] = 1.0
    a[1, 1], a[1, 4], a[1, 7] = -b / mass_kg, a1 / mass_kg, -a2 / mass_kg
    for (iv, iq, ip), cc, kc, sign_a in (((2, 3, 4), c1, kc1, -a1), ((5, 6, 7), c2, kc2, a2)):
        a[iv, iv], a[iv, iq] = -kc / cv, -1.0 / cv
        a[iq, iv], a[iq, iq], a[iq, ip] = 1.0 / lo, -res / lo, -1.0 / lo
        a[ip, iq], a[ip, 1], a[ip, ip] = 1.0 / cc, sign_a / cc, -(ci + ce) / cc
    a[4, 7] += ci / c1
    a[7, 4] += ci / c2
    return a
