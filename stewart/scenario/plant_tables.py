"""The scenario's plant options: `control_latency_s` (top level) and the tables `[valve]`, `[oil]`,
`[supply]` and `[mechanical_limits]` (docs/scenarios.md, section "Loop timing and plant options").

    fields = parse_plant_tables(reader, raw, kind, duration_s, physics_dt_s, hydraulics)
    # -> {"control_latency_s": ..., "valve": ..., "oil": ..., "supply": ..., "mechanical_limits": ...}

Keys are the dataclass fields of stewart.physics.valve.ValveParams, .oil.OilParams,
.supply.SupplyParams and .mechanical_limits.MechanicalLimits, validated here by their from_dict
(the message names the file, the key and the valid range: exit 2). An absent table keeps the ideal
model (None; mechanical limits: the defaults). The tables are refused for kind = "single_channel"
(the paper's plant has none of them). `reader` is stewart.scenario.schema's _Reader (duck-typed here
so that this module does not import the schema).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

from stewart.core.errors import ConfigError
from stewart.physics.cushion import CushionParams
from stewart.physics.hose import HoseParams
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.hydraulics import HydraulicLegs
from stewart.physics.mechanical_limits import MechanicalLimits
from stewart.physics.oil import OilParams
from stewart.physics.oil_temperature import OilTemperature
from stewart.physics.supply import SupplyParams
from stewart.physics.valve import ValveParams
from stewart.sim.timing import latency_steps

__all__ = ["PLANT_SCHEMA", "PLANT_TABLES", "PLANT_TOP_LEVEL", "parse_plant_tables"]

PLANT_TABLES = {"valve": ValveParams, "oil": OilParams, "supply": SupplyParams,
                "mechanical_limits": MechanicalLimits, "cushion": CushionParams,
                "oil_temperature": OilTemperature, "hose": HoseParams}

PLANT_TOP_LEVEL = {
    "control_latency_s": "time from sampling the measurement to applying the command [s] >= 0, a whole "
                         "multiple of the physics step (default: one control period; 0 = no delay; platform only)",
    "valve": "table: servo-valve refinements, the fields of ValveParams (default: the ideal valve; platform only)",
    "oil": "table: entrained air, pressure-dependent modulus, cavitation floor, the fields of OilParams "
           "(default: constant bulk modulus; platform only)",
    "supply": "table: pump, accumulator, lines, relief and return shared by the legs, the fields of "
              "SupplyParams (default: the ideal constant supply; platform only)",
    "mechanical_limits": "table: universal/spherical joint angle limits and leg clearance checked on the "
                         "reference (default: MechanicalLimits(); platform only)",
    "cushion": "table: end-stop cushions, a stiffness and damping ramp in the last millimetres of stroke, "
               "the fields of CushionParams (default: none, the plain stop; platform only)",
    "oil_temperature": "table: the oil's temperature, which sets its viscosity (ASTM D341) and through it the "
                       "true plant's laminar leakages and viscous friction, the fields of OilTemperature "
                       "(default: none, the [hydraulics] values as given; platform only)",
    "hose": "table: a line per chamber between valve and cylinder (volume, inertance, laminar resistance) "
            "and where the controllers' pressures are read, the fields of HoseParams (default: none, the "
            "valve on the chambers; platform only)",
}

# One line per key (unit, default); docs/scenarios.md has the sources.
PLANT_SCHEMA: dict[str, dict[str, str]] = {
    "valve": {
        "spool_slew_rate_per_s": "max spool speed [1/s] (full stroke per s) > 0 (default 97.56: 0-100 % in 12 ms)",
        "lap_fraction": "overlap > 0 / underlap < 0 of the spool stroke [-] in (-0.5, 0.5) (default 0)",
        "hysteresis_fraction": "play width on the command [-] in [0, 0.5) (default 0)",
        "leakage_decay_fraction": "c0 of the edge leakage Kl c0/(c0 + cover) [-] > 0 (default: constant leakage)",
        "flow_curve_opening": "edge-opening breakpoints [-], 2..16 increasing from 0 (default [0, 1])",
        "flow_curve_extend": "flow fraction of the P->A / B->T edges at the breakpoints [-] (default [0, 1])",
        "flow_curve_retract": "flow fraction of the P->B / A->T edges at the breakpoints [-] (default [0, 1])",
        "max_edge_flow_m3_per_s": "most flow one metering edge passes [m^3/s] > 0 (default: no limit; "
                                  "Moog D636 data: 1.47e-3)",
    },
    "oil": {
        "air_fraction": "free air per liquid volume at atmospheric pressure [-] in [0, 0.5) (default 0)",
        "polytropic_index": "polytropic index of the air [-] in [1, 5/3] (default 1.4)",
        "pressure_slope": "dE/dp of the liquid [-] in [0, 20] (default 0)",
        "cavitation_pressure_pa": "floor of the chamber pressures [Pa gauge] > -101325, <= tank (default -9e4)",
    },
    "supply": {
        "pump_max_flow_m3_per_s": "pump flow limit [m^3/s] >= 0 (default 2.5e-3 = 150 L/min)",
        "pump_pressure_setting_pa": "pressure compensator setting [Pa] > 0 (default: hydraulics.supply_pressure_pa)",
        "pump_compensator_band_pa": "band over which the pump flow falls from max to 0 [Pa] > 0 (default 1e6)",
        "pump_response_time_s": "compensator lag [s] >= 0 (default 0.05)",
        "accumulator_volume_m3": "accumulator gas volume at precharge [m^3] >= 0, 0 = none (default 0.01)",
        "accumulator_precharge_pa": "accumulator precharge [Pa] > 0 (default 14e6)",
        "accumulator_polytropic_index": "gas polytropic index [-] in [1, 5/3] (default 1.4)",
        "supply_line_volume_m3": "oil volume between pump and valves [m^3] > 0 (default 2e-3)",
        "supply_line_resistance_pa_s_per_m3": "linear supply-line drop [Pa s/m^3] >= 0 (default 0)",
        "supply_line_turbulent_pa_s2_per_m6": "turbulent supply-line drop k of k Q|Q| [Pa s^2/m^6] >= 0 (default 0)",
        "return_line_resistance_pa_s_per_m3": "linear return-line drop [Pa s/m^3] >= 0 (default 0)",
        "return_line_turbulent_pa_s2_per_m6": "turbulent return-line drop [Pa s^2/m^6] >= 0 (default 0)",
        "return_line_volume_m3": "return-node oil volume [m^3] >= 0, 0 = algebraic (default 0)",
        "tank_pressure_pa": "reservoir pressure [Pa] >= 0 (default: hydraulics.tank_pressure_pa)",
        "relief_pressure_pa": "relief valve setting [Pa] > 0 (default: 1.1 x the pump setting, fixed)",
        "relief_override_pa": "rise above the relief setting that passes the pump's max flow [Pa] > 0 (default 1e6)",
    },
    "mechanical_limits": {
        "universal_joint_max_rad": "|angle| of each base universal-joint hinge [rad] in (0, pi/2) (default 0.698 = 40 deg)",
        "spherical_joint_max_rad": "cone angle of the top spherical joints [rad] in (0, pi/2) (default 0.524 = 30 deg)",
        "leg_clearance_min_m": "minimum distance between leg axes [m] >= 0, 0 = unchecked (default 0.10)",
    },
    "cushion": {
        "length_m": "cushion zone at each end of the stroke [m] > 0, < half the stroke (default 0.008)",
        "stiffness_n_per_m": "stiffness at the stop, ramping from 0 at the zone entry [N/m] >= 0 (default 1e7)",
        "damping_n_s_per_m": "damping at the stop, ramping from 0 at the zone entry [N s/m] >= 0 (default 5e3)",
    },
    "oil_temperature": {
        "temperature_c": "oil temperature [degC] in [-20, 120] (default 40)",
        "reference_temperature_c": "temperature at which the [hydraulics] leakages and viscous friction hold "
                                   "[degC] in [-20, 120] (default 40)",
        "viscosity_40c_mm2_s": "kinematic viscosity at 40 degC [mm^2/s] (default 46: ISO VG 46)",
        "viscosity_100c_mm2_s": "kinematic viscosity at 100 degC [mm^2/s] >= 2, < the 40 degC value "
                                "(default 6.80: VG 46 at viscosity index 100)",
        "density_kg_m3": "oil density [kg/m^3] in [500, 2000] (default 870)",
    },
    "hose": {
        "length_m": "length of each chamber's line [m] > 0 (default 1.0)",
        "inner_diameter_m": "inner diameter of the lines [m] > 0 (default 0.010)",
        "bulk_modulus_pa": "effective bulk modulus of the oil in the lines, wall expansion included [Pa] > 0 "
                           "(default: hydraulics.bulk_modulus_pa, a rigid line; with an [oil] modulus E(p) "
                           "the lines' oil is the [oil] model's, and this key is refused)",
        "pressure_sensing": "where the controllers' p1, p2 are measured: 'chamber' or 'valve_port' "
                            "(default 'chamber')",
    },
}

for _table, _cls in PLANT_TABLES.items():  # the documentation covers exactly the dataclass fields
    assert tuple(PLANT_SCHEMA[_table]) == _cls.field_names(), _table


def _subkey(message: str, candidates) -> str | None:
    """The candidate named first (as a whole word) in `message`: the key an error points at."""
    best = None
    for cand in candidates:
        m = re.search(rf"(?<![A-Za-z0-9_]){re.escape(cand)}(?![A-Za-z0-9_])", message)
        if m and (best is None or (m.start(), -len(cand)) < best[0]):
            best = ((m.start(), -len(cand)), cand)
    return None if best is None else best[1]


def _table_values(reader, raw: Mapping, table: str) -> dict[str, Any]:
    """The table's values, type-checked (numbers; arrays of numbers for the flow curves)."""
    values = reader.table(raw, table, table)
    reader.check_keys(values, PLANT_SCHEMA[table], table)
    out: dict[str, Any] = {}
    for key, value in values.items():
        where = f"{table}.{key}"
        if key == "pressure_sensing":
            out[key] = reader.string(value, where, max_chars=40)
        elif key.startswith("flow_curve_"):
            if not isinstance(value, list) or not value:
                raise reader.fail(where, f"must be an array of numbers [-], got {value!r}; "
                                         f"write e.g. {key} = [0.0, 1.0]")
            out[key] = tuple(reader.number(v, f"{where}[{i}]") for i, v in enumerate(value))
        else:
            out[key] = reader.number(value, where)
    return out


def _build(reader, table: str, values: dict[str, Any]):
    cls = PLANT_TABLES[table]
    try:
        return cls.from_dict(values)
    except (ConfigError, TypeError, ValueError) as exc:
        sub = _subkey(str(exc), cls.field_names())
        raise reader.fail(f"{table}.{sub}" if sub else table, f"{exc}") from None


def parse_plant_tables(reader, raw: Mapping, kind: str, duration_s: float, physics_dt_s: float | None,
                       hydraulics: HydraulicParams) -> dict[str, Any]:
    """The Scenario fields control_latency_s (None = one control period), valve, oil, supply (None =
    ideal) and mechanical_limits (MechanicalLimits, defaults unless given); ScenarioError naming the key."""
    keys = ("control_latency_s",) + tuple(PLANT_TABLES)
    if kind != "platform":
        for key in keys:
            if key in raw:
                raise reader.fail(key, f"has no effect for kind = {kind!r} (the paper's plant and "
                                       "reference are fixed); remove it")
        return {"control_latency_s": None, "valve": None, "oil": None, "supply": None,
                "mechanical_limits": MechanicalLimits(), "cushion": None, "oil_temperature": None,
                "hose": None}
    latency = raw.get("control_latency_s")
    if latency is not None:
        latency = reader.number(latency, "control_latency_s", nonnegative=True, unit="[s]")
        if latency >= duration_s:
            raise reader.fail("control_latency_s", f"= {latency:g} s is not shorter than duration_s = "
                                                   f"{duration_s:g} s, so no command would act; give a shorter latency")
        if physics_dt_s is not None:
            try:
                latency_steps(physics_dt_s, latency)
            except ConfigError as exc:
                raise reader.fail("control_latency_s", str(exc)) from None
    out: dict[str, Any] = {"control_latency_s": latency}
    for table in PLANT_TABLES:
        out[table] = _build(reader, table, _table_values(reader, raw, table)) if table in raw else None
    if out["mechanical_limits"] is None:
        out["mechanical_limits"] = MechanicalLimits()
    if out["cushion"] is not None:
        try:
            out["cushion"].check_stroke(hydraulics.stroke_m)
        except ConfigError as exc:
            raise reader.fail(f"cushion.{exc.key}", str(exc)) from None
    oil = out["oil"]
    if out["hose"] is not None and out["hose"].bulk_modulus_pa is not None and oil is not None \
            and not oil.is_constant_modulus:  # the line's oil is the [oil] model's (HoseLegs)
        raise reader.fail("hose.bulk_modulus_pa", "hose.bulk_modulus_pa with an [oil] modulus E(p): the lines' "
                                                  "oil follows [oil]; remove hose.bulk_modulus_pa or [oil]")
    if out["valve"] is None and out["oil"] is None and out["supply"] is None:
        return out
    try:  # cross-checks against the true plant's [hydraulics] (pressure floor, tank, supply setting)
        HydraulicLegs(hydraulics, 6, valve=out["valve"], oil=out["oil"], supply=out["supply"])
    except (ConfigError, ArithmeticError, ValueError) as exc:
        message = str(exc)
        for table, cls in PLANT_TABLES.items():
            if f"{cls.__name__}." in message:
                sub = _subkey(message, cls.field_names())
                raise reader.fail(f"{table}.{sub}" if sub else table, message) from None
        raise reader.fail("hydraulics", message) from None
    return out

