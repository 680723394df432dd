"""Parameters of one valve-controlled asymmetric hydraulic leg (servovalve + differential cylinder).

All values SI; field names carry their unit (they are the TOML keys of a scenario's hydraulics
table). Defaults are the recommended set of docs/reference hydraulics.md section 3.2; each default
names its source. Pressures are gauge [Pa].
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from stewart.core import checks
from stewart.core.errors import ConfigError

_ATMOSPHERE_PA = 101325.0  # a gauge pressure below -1 atm is an absolute pressure below zero
# Upper limits [SI] beyond every real servo-hydraulic leg, so that the hydraulics' arithmetic stays
# finite (every other field: checks.MAX_MAGNITUDE). A leakage coefficient of 1e-9 m^3/(s Pa) leaks
# 10 L/s at 100 bar, far more than the valve's rated flow.
MAX_PRESSURE_PA = 1e9
MAX_LEAKAGE_M3_PER_S_PA = 1e-9
_MAXIMA = {
    "supply_pressure_pa": MAX_PRESSURE_PA, "tank_pressure_pa": MAX_PRESSURE_PA,
    "max_pressure_pa": MAX_PRESSURE_PA, "min_pressure_pa": MAX_PRESSURE_PA,
    "rated_pressure_drop_pa": MAX_PRESSURE_PA, "transition_pressure_pa": MAX_PRESSURE_PA,
    "bulk_modulus_pa": 1e11, "bore_diameter_m": 10.0, "rod_diameter_m": 10.0, "stroke_m": 100.0,
    "dead_volume_cap_m3": 10.0, "dead_volume_rod_m3": 10.0, "rated_flow_m3_per_s": 10.0,
    "internal_leakage_m3_per_s_pa": MAX_LEAKAGE_M3_PER_S_PA,
    "external_leakage_m3_per_s_pa": MAX_LEAKAGE_M3_PER_S_PA,
    "valve_null_leakage_m3_per_s_pa": MAX_LEAKAGE_M3_PER_S_PA,
    "spool_natural_frequency_hz": 1e5,
}


# The string-valued fields (integration choices) and their values; the first is the default, the
# second the model before issue 16.
CHOICES = {
    "pressure_update": ("midpoint", "end_volume"),
    "cavitation": ("refill", "lost"),
    "viscous_friction": ("explicit", "joint_damping"),
}


@dataclass(frozen=True)
class HydraulicParams:
    """One hydraulic leg. Units in brackets; defaults from hydraulics.md 3.2 (sources inline).

    max_pressure_pa=None means "relief at 1.1 x the current supply pressure" (it follows
    HydraulicLegs.set_supply_pressure); see `pressure_ceiling_pa`.
    """

    # supply [Pa]: 210 bar class (Moog 771/772/773 max 210 bar; MTS/NEES 3000 psi = 20.7 MPa)
    supply_pressure_pa: float = 21e6
    # tank [Pa]: 0 for tests (hydraulics.md 3.2); 0.2-0.5 MPa is realistic
    tank_pressure_pa: float = 0.0
    # effective bulk modulus [Pa]: Hopsan HydraulicCylinderC / HydraulicVolumeMultiPort default
    bulk_modulus_pa: float = 1.0e9
    # bore / rod [m]: 50 mm bore class of the 50-80 mm sources (KTH ex6.m, AAU 63/35, Chrono 80/35);
    # 28 mm rod gives alpha = 0.686 like AAU's 63/35 (hydraulics.md 3.2)
    bore_diameter_m: float = 0.05
    rod_diameter_m: float = 0.028
    # stroke [m]: hydraulics.md 3.2 platform design (retracted 1.099 m, extended 1.599 m)
    stroke_m: float = 0.5
    # dead volumes [m^3]: valve manifold on the cylinder; Chrono hoses 3.1e-5 / 7.9e-5 (hydraulics.md 3.2)
    dead_volume_cap_m3: float = 5e-5
    dead_volume_rod_m3: float = 5e-5
    # cross-piston and external leakage [m^3/(s Pa)]: between Wolfram (1e-20) and Hopsan (1e-11)
    internal_leakage_m3_per_s_pa: float = 1e-13
    external_leakage_m3_per_s_pa: float = 0.0
    # rated flow [m^3/s] at the rated total valve drop [Pa]: Moog 38 L/min (10 gpm) class at 70 bar
    # (Moog 771/772/773 catalogue "rated flow @ 35 bar/valve port")
    rated_flow_m3_per_s: float = 40.0 / 60000.0
    rated_pressure_drop_pa: float = 7e6
    # laminar null leakage per metering edge Kl [m^3/(s Pa)]: hydraulics.md 3.2 (Kc0 = 2 Kl per chamber)
    valve_null_leakage_m3_per_s_pa: float = 2.5e-13
    # spool 2nd order: Wolfram Hydraulic DCVE63 80 Hz; zeta 0.7 (hydraulics.md 1.2 recommendation)
    spool_natural_frequency_hz: float = 80.0
    spool_damping_ratio: float = 0.7
    # orifice laminar-turbulent transition p_cr [Pa]: Chrono linear_limit 2 bar (hydraulics.md 1.6, 3.2)
    transition_pressure_pa: float = 2e5
    # friction: low-friction actuator (hydraulics.md 3.2); Hopsan B_p = 1000 N s/m for scale
    viscous_friction_n_s_per_m: float = 2000.0
    coulomb_friction_n: float = 150.0
    static_friction_n: float = 225.0
    stribeck_velocity_m_per_s: float = 0.005
    # tanh regularisation of sign(v) [m/s]: a tenth of the Stribeck velocity (own choice, so the
    # Stribeck curve is resolved); MuJoCo frictionloss replaces it in the co-simulation
    friction_regularization_velocity_m_per_s: float = 5e-4
    # pressure floor [Pa]: 0 gauge (Hopsan cavitation handling, MTS clip to [0, 2 ps])
    min_pressure_pa: float = 0.0
    # relief [Pa]; None -> 1.1 x supply (hydraulics.md 1.5)
    max_pressure_pa: float | None = None
    # Integration of the true plant (docs/hydraulics.md section 9, issue 16). The first choice of
    # each is the default; the second is the model before issue 16, kept to reproduce old results.
    # pressure step: "midpoint" (chamber volume and oil modulus at the step's midpoint: energy-
    # consistent) or "end_volume" (the volume at the end of the step, which creates
    # ~ beta (dV/V)^2 / 2 of pressure per step, and the modulus at its start)
    pressure_update: str = "midpoint"
    # oil volume the pressure floor replaced: "refill" (a vapour cavity that closes again before
    # the pressure rises) or "lost" (never given back: the chamber ends above its start)
    cavitation: str = "refill"
    # viscous seal friction b v: "explicit" (in the leg force, from the latest velocity) or
    # "joint_damping" (MuJoCo's implicit slide-joint damping: heave damping -58 % at 2 ms)
    viscous_friction: str = "explicit"

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            val = getattr(self, f.name)
            if f.name == "max_pressure_pa" and val is None:
                continue
            if f.name in CHOICES:
                if not isinstance(val, str) or val not in CHOICES[f.name]:
                    raise ConfigError(
                        f"HydraulicParams.{f.name} = {checks.show(val, 40)} is not one of "
                        f"{', '.join(map(repr, CHOICES[f.name]))} (the first is the default)", key=f.name)
                continue
            maximum = _MAXIMA.get(f.name)
            object.__setattr__(self, f.name, checks.number(val, f.name, label=f"HydraulicParams.{f.name}",
                                                           maximum=maximum))

        def need(name: str, ok: bool, rng: str) -> None:
            if not ok:
                raise ConfigError(
                    f"HydraulicParams.{name} = {getattr(self, name)!r} is out of range; valid: {rng}", key=name
                )

        positive = (
            "supply_pressure_pa", "bulk_modulus_pa", "bore_diameter_m", "stroke_m",
            "dead_volume_cap_m3", "dead_volume_rod_m3", "rated_flow_m3_per_s",
            "rated_pressure_drop_pa", "spool_natural_frequency_hz", "spool_damping_ratio",
            "transition_pressure_pa", "stribeck_velocity_m_per_s",
            "friction_regularization_velocity_m_per_s",
        )
        for name in positive:
            need(name, getattr(self, name) > 0.0, "> 0")
        nonneg = (
            "internal_leakage_m3_per_s_pa", "external_leakage_m3_per_s_pa",
            "valve_null_leakage_m3_per_s_pa", "viscous_friction_n_s_per_m",
            "coulomb_friction_n", "static_friction_n",
        )
        for name in nonneg:
            need(name, getattr(self, name) >= 0.0, ">= 0")
        need("rod_diameter_m", 0.0 <= self.rod_diameter_m < self.bore_diameter_m,
             f"0 <= rod_diameter_m < bore_diameter_m = {self.bore_diameter_m}")
        need("min_pressure_pa", -_ATMOSPHERE_PA <= self.min_pressure_pa <= self.tank_pressure_pa,
             f"[-{_ATMOSPHERE_PA} (vacuum), tank_pressure_pa = {self.tank_pressure_pa}]")
        need("tank_pressure_pa", self.tank_pressure_pa < self.supply_pressure_pa,
             f"< supply_pressure_pa = {self.supply_pressure_pa}")
        if self.max_pressure_pa is not None:
            need("max_pressure_pa", self.max_pressure_pa >= self.supply_pressure_pa,
                 f">= supply_pressure_pa = {self.supply_pressure_pa}, or None (1.1 x supply)")
        need("static_friction_n", self.static_friction_n >= self.coulomb_friction_n,
             f">= coulomb_friction_n = {self.coulomb_friction_n}")

    # ---- derived quantities -------------------------------------------------------------------
    @property
    def cap_area_m2(self) -> float:
        """A1 = pi D^2 / 4 [m^2]."""
        return math.pi * self.bore_diameter_m**2 / 4.0

    @property
    def rod_area_m2(self) -> float:
        """A2 = pi (D^2 - d^2) / 4, the rod-side annulus [m^2]."""
        return math.pi * (self.bore_diameter_m**2 - self.rod_diameter_m**2) / 4.0

    @property
    def area_ratio(self) -> float:
        """alpha = A2 / A1 [-]."""
        return self.rod_area_m2 / self.cap_area_m2

    @property
    def valve_coefficient(self) -> float:
        """Kv = Q_N / sqrt(dp_N / 2) per metering edge at u = 1 [m^3/(s sqrt(Pa))] (MTS actuator.c)."""
        return self.rated_flow_m3_per_s / math.sqrt(self.rated_pressure_drop_pa / 2.0)

    @property
    def spool_omega_rad_s(self) -> float:
        """Spool natural frequency [rad/s]."""
        return 2.0 * math.pi * self.spool_natural_frequency_hz

    def pressure_ceiling_pa(self, supply_pressure_pa: float | None = None) -> float:
        """Relief pressure [Pa]: max_pressure_pa, or 1.1 x the (given or default) supply."""
        if self.max_pressure_pa is not None:
            return self.max_pressure_pa
        ps = self.supply_pressure_pa if supply_pressure_pa is None else supply_pressure_pa
        return 1.1 * ps

    # ---- construction helpers -----------------------------------------------------------------
    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    def replace(self, **changes: Any) -> HydraulicParams:
        """A validated copy with `changes` applied; unknown names raise ConfigError."""
        _check_names(changes)
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> HydraulicParams:
        """Build from a mapping (e.g. a TOML table); missing keys take the defaults."""
        if not isinstance(d, Mapping):
            raise ConfigError(f"HydraulicParams.from_dict needs a mapping, got {type(d).__name__}")
        _check_names(d)
        return cls(**dict(d))

    def to_dict(self) -> dict[str, float | str | None]:
        return dataclasses.asdict(self)

    @classmethod
    def before_issue_16(cls, **changes: Any) -> HydraulicParams:
        """The integration choices of the model before issue 16 (end-of-step chamber volume and
        start-of-step modulus, cavitated oil lost, viscous friction as MuJoCo joint damping), with
        `changes` applied."""
        old = {name: values[1] for name, values in CHOICES.items()}
        return cls.from_dict({**old, **changes})


def _check_names(d: Mapping[str, Any]) -> None:
    valid = HydraulicParams.field_names()
    unknown = sorted(str(k) for k in d if k not in valid)
    if unknown:
        raise ConfigError(
            f"unknown hydraulic parameter(s) {', '.join(checks.show(k, 40) for k in unknown)}; "
            f"valid: {', '.join(valid)}", key=unknown[0][:40]
        )
