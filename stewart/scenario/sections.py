"""One parser per table of a scenario file; each raises ScenarioError naming the file and the key.

The keys of errors raised by the modules that own a table's values (HydraulicParams, the
trajectories, the disturbances) come from their `ConfigError.key` field, joined to the table's
name; nothing is recovered from message text.
"""

from __future__ import annotations

import dataclasses
import types
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from stewart.core.checks import MAX_TIME_S, show
from stewart.core.errors import ConfigError
from stewart.physics.hydraulic_params import CHOICES as HYDRAULIC_CHOICES
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.joint_effects import JointEffects
from stewart.scenario.schema import (
    DEFAULT_CONVERGENCE_BAND_M,
    DEFAULT_METRICS_WINDOW_START_S,
    DEFAULT_SINGLE_CHANNEL_DT_S,
    NAME_RE,
    SCHEMA,
    ControllerSpec,
    Expectations,
    SingleChannelSpec,
)
from stewart.sim.disturbances import (
    Disturbances,
    PayloadChange,
    SensorModel,
    SupplyPressureChange,
    WrenchPulse,
)

if TYPE_CHECKING:
    from stewart.scenario.reader import Reader

_DISTURBANCE_KINDS = {
    "wrench": (WrenchPulse, "wrenches"),
    "supply": (SupplyPressureChange, "supply_changes"),
    "payload": (PayloadChange, "payload_changes"),
}
_VECTOR_FIELDS = ("force_n", "torque_n_m")
_UNITS = {"start_s": "[s]", "duration_s": "[s]", "time_s": "[s]", "ramp_s": "[s]",
          "supply_pressure_pa": "[Pa]", "added_mass_kg": "[kg]"}
_POSITIVE_FIELDS = ("duration_s", "supply_pressure_pa")
_NONNEGATIVE_FIELDS = ("start_s", "time_s", "ramp_s")
_REQUIRED_FIELDS = {"wrench": ("start_s",), "supply": ("time_s", "supply_pressure_pa"),
                    "payload": ("time_s", "added_mass_kg")}
# Run names become report keys: a case may not be named like the report's own entries.
RESERVED_RUN_PREFIXES = ("estimate_",)
RESERVED_RUN_NAMES = ("meta_json",)
MAX_PAYLOAD_KG = 1e5  # [kg] far beyond the platform's capacity (~1e3 kg at 210 bar)


def _frozen(mapping: Mapping) -> Mapping:
    return types.MappingProxyType(dict(mapping))


def _join(where: str, key) -> str:
    return f"{where}.{key}" if where else str(key)


def platform(reader: Reader, raw: dict, where: str = "platform") -> Mapping:
    """[platform] (the true payload) or, with where="nominal_platform", the payload the controllers
    assume; the same keys."""
    table = reader.table(raw, where, where)
    reader.check_keys(table, SCHEMA[where], where)
    out: dict[str, Any] = {}
    if "payload_mass_kg" in table:
        out["payload_mass_kg"] = reader.number(table["payload_mass_kg"], f"{where}.payload_mass_kg",
                                               positive=True, unit="[kg]", maximum=MAX_PAYLOAD_KG)
    if "payload_com_m" in table:
        out["payload_com_m"] = vector(reader, table["payload_com_m"], f"{where}.payload_com_m", "[m]", limit=10.0)
    if "payload_inertia_kg_m2" in table:
        key = f"{where}.payload_inertia_kg_m2"
        value = table["payload_inertia_kg_m2"]
        if isinstance(value, list) and value and all(isinstance(r, list) for r in value):
            if len(value) != 3:
                raise reader.fail(key, f"has {len(value)} rows; give 3 principal moments or a 3x3 matrix [kg m^2]")
            rows = tuple(vector(reader, r, f"{key}[{i}]", "[kg m^2]", limit=1e6) for i, r in enumerate(value))
            out["payload_inertia_kg_m2"] = rows
        else:
            moments = vector(reader, value, key, "[kg m^2]", limit=1e6)
            if min(moments) <= 0:
                raise reader.fail(key, f"principal moments must be > 0 [kg m^2], got {list(moments)}")
            out["payload_inertia_kg_m2"] = moments
    for name in JointEffects.field_names():  # joint effects: numbers, ranges checked by JointEffects
        if name in table:
            out[name] = reader.number(table[name], f"platform.{name}", nonnegative=True)
    try:
        JointEffects.from_dict({k: v for k, v in out.items() if k in JointEffects.field_names()})
    except ConfigError as exc:
        raise reader.fail(f"platform.{exc.key}" if exc.key else "platform", str(exc)) from None
    return _frozen(out)


def vector(reader: Reader, value, key: str, unit: str, n: int = 3, limit: float | None = None) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != n:
        raise reader.fail(key, f"must be an array of {n} numbers {unit}, got {show(value)}; "
                               f"write e.g. {key.split('.')[-1].split('[')[0]} = [0.0, 0.0, 0.0]")
    low = None if limit is None else -limit
    return tuple(reader.number(v, f"{key}[{i}]", unit=unit, minimum=low, maximum=limit) for i, v in enumerate(value))


def hydraulics(reader: Reader, raw: dict, where: str) -> HydraulicParams:
    table = reader.table(raw, where, where)
    reader.check_keys(table, HydraulicParams.field_names(), where)
    for key, value in table.items():
        if key in HYDRAULIC_CHOICES:  # the integration choices are strings (docs/hydraulics.md 9)
            reader.string(value, f"{where}.{key}", max_chars=40)
        else:
            reader.number(value, f"{where}.{key}")
    try:
        return HydraulicParams.from_dict(table)
    except ConfigError as exc:
        raise reader.located(exc, where) from None


def cueing(reader: Reader, raw: dict, kind: str) -> Mapping | None:
    """The [cueing] table, validated by building its vehicle motion and parameters (stewart.cueing;
    a CSV is read here, confined like the pose CSV); None when absent."""
    if "cueing" not in raw or kind != "platform":
        return None
    table = reader.table(raw, "cueing", "cueing")
    if "trajectory" in raw:
        raise reader.fail("trajectory", "and [cueing] both drive the platform; give one of them (docs/cueing.md)")
    from stewart.cueing.spec import parse_cueing

    try:
        parse_cueing(table, base_dir=reader.folder, data_dirs=reader.data_dirs)
    except ConfigError as exc:
        if ";" not in exc.message:
            exc = ConfigError(exc.message + "; see docs/cueing.md", key=exc.key)
        raise reader.located(exc, "cueing") from None
    return _frozen(table)


def trajectory(reader: Reader, raw: dict, kind: str, *, cueing: bool = False) -> Mapping:
    if cueing:  # [cueing] drives the platform (checked by `cueing`)
        return _frozen({})
    table = reader.table(raw, "trajectory", "trajectory")
    if kind != "platform":
        return _frozen(table)
    from stewart.motion import TYPE_KEYS, from_dict

    types_ = tuple(TYPE_KEYS)
    if "type" not in table:
        raise reader.fail("trajectory.type", f"is required; give one of {', '.join(types_)}, e.g. type = \"hold\" "
                                             "(or drive the platform from vehicle motion with [cueing])")
    kind_ = table["type"]
    if not isinstance(kind_, str) or kind_ not in types_:
        raise reader.fail("trajectory.type", f"= {show(kind_)}; use one of {', '.join(types_)}")
    reader.check_keys(table, ("type",) + tuple(TYPE_KEYS[kind_]), "trajectory",
                      label=f"in [trajectory] of type = {kind_!r}")
    try:
        # Built once around an identity home pose: this checks every parameter and reads a CSV
        # (confined to the scenario's folder, the data folders and the bundled data).
        from_dict(table, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), base_dir=reader.folder,
                  data_dirs=reader.data_dirs)
    except ConfigError as exc:
        if ";" not in exc.message:
            exc = ConfigError(exc.message + "; see the [trajectory] section of docs/scenarios.md", key=exc.key)
        raise reader.located(exc, "trajectory") from None
    return _frozen(table)


def disturbances(reader: Reader, raw: dict, duration: float, hyd: HydraulicParams) -> Disturbances:
    table = reader.table(raw, "disturbances", "disturbances")
    reader.check_keys(table, SCHEMA["disturbances"], "disturbances")
    built: dict[str, list] = {name: [] for name in _DISTURBANCE_KINDS}
    for key, (cls, _) in _DISTURBANCE_KINDS.items():
        items = table.get(key, [])
        if isinstance(items, dict):
            items = [items]
        if not isinstance(items, list):
            raise reader.fail(f"disturbances.{key}", f"must be an array of tables ([[disturbances.{key}]]), "
                                                     f"got {show(items)}")
        valid = SCHEMA[f"disturbances.{key}"]
        for i, item in enumerate(items):
            where = f"disturbances.{key}[{i}]"
            if not isinstance(item, dict):
                raise reader.fail(where, f"must be a table with keys {', '.join(valid)}, got {show(item)}")
            reader.check_keys(item, valid, where)
            for req in _REQUIRED_FIELDS[key]:
                if req not in item:
                    raise reader.fail(f"{where}.{req}", f"is required: {valid[req]}")
            values = {}
            for name, value in item.items():
                k = f"{where}.{name}"
                if name in _VECTOR_FIELDS:
                    values[name] = vector(reader, value, k, "[N]" if name == "force_n" else "[N m]", limit=1e9)
                else:
                    values[name] = reader.number(
                        value, k, unit=_UNITS[name], positive=name in _POSITIVE_FIELDS,
                        nonnegative=name in _NONNEGATIVE_FIELDS,
                        maximum=MAX_TIME_S if _UNITS[name] == "[s]" else None)
            try:
                obj = cls(**values)
            except ConfigError as exc:
                raise reader.located(exc, where) from None
            t0, tkey = (obj.start_s, "start_s") if key == "wrench" else (obj.time_s, "time_s")
            if t0 >= duration:
                raise reader.fail(f"{where}.{tkey}", f"= {t0:g} s is not before the end of the run "
                                                     f"(duration_s = {duration:g} s), so it would never act; "
                                                     "move it earlier or remove it")
            if key == "supply" and obj.supply_pressure_pa <= hyd.tank_pressure_pa:
                raise reader.fail(f"{where}.supply_pressure_pa",
                                  f"= {obj.supply_pressure_pa:g} Pa is not above the tank pressure "
                                  f"({hyd.tank_pressure_pa:g} Pa); give a higher pressure")
            built[key].append(obj)
    sensor = sensor_model(reader, table)
    return Disturbances(
        **{attr: tuple(built[key]) for key, (_, attr) in _DISTURBANCE_KINDS.items()},
        sensor=sensor,
    )


def sensor_model(reader: Reader, disturbances_table: dict) -> SensorModel:
    """[disturbances.sensor]: the rig's signals by default; ideal = true alone gives exact ones."""
    where = "disturbances.sensor"
    raw = reader.table(disturbances_table, "sensor", where)
    reader.check_keys(raw, SCHEMA[where], where)
    ideal = raw.get("ideal", False)
    if not isinstance(ideal, bool):
        raise reader.fail(f"{where}.ideal", f"must be true or false, got {show(ideal)}")
    if ideal and len(raw) > 1:
        others = ", ".join(sorted(k for k in raw if k != "ideal"))
        raise reader.fail(f"{where}.ideal", f"= true gives the exact signals, so {others} would have no "
                                            "effect; remove them or set ideal = false")
    values = {k: reader.number(v, f"{where}.{k}", nonnegative=True) for k, v in raw.items() if k != "ideal"}
    try:
        return SensorModel(ideal=ideal, **values)
    except ConfigError as exc:
        raise reader.located(exc, where) from None


def _param_type_ok(default, value) -> bool:
    if isinstance(default, bool):
        return isinstance(value, bool)
    if isinstance(default, (int, float)):
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if isinstance(default, str):
        return isinstance(value, str)
    if isinstance(default, (list, tuple)):
        return isinstance(value, list)
    return not isinstance(value, dict)  # None or unknown default: a scalar or an array


def _describe_type(default) -> str:
    if isinstance(default, bool):
        return "true or false"
    if isinstance(default, (int, float)):
        return "a number"
    if isinstance(default, str):
        return "a string"
    if isinstance(default, (list, tuple)):
        return "an array"
    return "a number, string, boolean or array"


def resolve_controller(reader: Reader, name: str, key: str) -> dict[str, Any]:
    """The parameter defaults of controller `name` (imports a module:Class), else ScenarioError."""
    from controllers.errors import ParameterError
    from controllers.registry import controller_parameters

    try:
        return dict(controller_parameters(name))
    except (ParameterError, ConfigError, TypeError, ValueError, ImportError) as exc:
        raise reader.fail(key, f"{show(str(exc), 200)}") from None


def param_key(build, params: Mapping[str, Any], errors: tuple) -> str | None:
    """The parameter that makes `build(**params)` fail on its own (tried one at a time with the
    others at their defaults), or None when only a combination fails. Needs no message text."""
    for pname, value in params.items():
        try:
            build(**{pname: value})
        except errors:
            return pname
    return None


def controller(reader: Reader, raw: dict, kind: str, control_dt: float | None) -> ControllerSpec:
    table = reader.table(raw, "controller", "controller")
    reader.check_keys(table, SCHEMA["controller"], "controller")
    name = reader.string(table.get("name", "afsmc"), "controller.name", 200)
    defaults = resolve_controller(reader, name, "controller.name")
    params = table.get("params", {})
    if not isinstance(params, dict):
        raise reader.fail("controller.params", f"must be a table of {name}'s parameters "
                                               f"([controller.params]), got {show(params)}")
    defaults.pop("plant", None)
    if kind == "platform":
        # [1/s] of the nominal leg model (stewart.sim.leg_control; default None: derived from the
        # nominal valve and oil column, a number given here replaces it)
        defaults["lag_rate"] = None
    if "plant" in params:
        raise reader.fail("controller.params.plant", "is set by the simulator from the nominal model; remove it")
    reader.check_keys(params, defaults, "controller.params")
    for pname, value in params.items():
        key = f"controller.params.{pname}"
        if not _param_type_ok(defaults[pname], value):
            raise reader.fail(key, f"must be {_describe_type(defaults[pname])} (default "
                                   f"{show(defaults[pname])}), got {show(value)}")
        if pname == "lag_rate" and kind == "platform":
            reader.number(value, key, positive=True, unit="[1/s]", maximum=1e6)
    if kind == "single_channel":
        # The single channel's nominal model is the paper's plant: build once to check the values.
        from controllers.errors import ParameterError
        from controllers.registry import make_controller

        dt = control_dt or DEFAULT_SINGLE_CHANNEL_DT_S
        errors = (ParameterError, ConfigError, TypeError, ValueError, ArithmeticError)

        def build(**kw):
            return make_controller(name, 1, dt, **kw)

        try:
            build(**params)
        except errors as exc:
            sub = param_key(build, params, errors)
            raise reader.fail(f"controller.params.{sub}" if sub else "controller.params", show(str(exc), 300)) \
                from None
    return ControllerSpec(name, _frozen(params))


def single_channel(reader: Reader, raw: dict, kind: str) -> SingleChannelSpec:
    table = reader.table(raw, "single_channel", "single_channel")
    if kind != "single_channel":
        return SingleChannelSpec()
    from stewart.sim.single_channel import CASES, DEFAULT_CONTROLLERS, SingleChannelCase

    reader.check_keys(table, SCHEMA["single_channel"], "single_channel")
    raw_cases = table.get("cases", list(CASES))
    if not isinstance(raw_cases, list) or not raw_cases:
        raise reader.fail("single_channel.cases", f"must be a non-empty array, got {show(raw_cases)}; "
                                                  "write e.g. cases = [\"nominal\", \"perturbed\"]")
    fields = [f.name for f in dataclasses.fields(SingleChannelCase)]
    cases = []
    for i, item in enumerate(raw_cases):
        key = f"single_channel.cases[{i}]"
        if isinstance(item, str):
            if item not in CASES:
                raise reader.fail(key, f"unknown case {show(item)}; use one of {', '.join(CASES)} "
                                       f"or a table with keys {', '.join(fields)}")
            cases.append(CASES[item])
        elif isinstance(item, dict):
            reader.check_keys(item, fields, key)
            if "name" not in item:
                raise reader.fail(f"{key}.name", "is required: the case's name in the report")
            for k, v in item.items():
                if k == "name":
                    reader.string(v, f"{key}.name", 100)
                else:
                    reader.number(v, f"{key}.{k}", maximum=1e6 if k.endswith("_s") else None)
            try:
                cases.append(SingleChannelCase(**item))
            except ConfigError as exc:
                raise reader.located(exc, key) from None
            except (TypeError, ValueError, ArithmeticError) as exc:
                raise reader.fail(key, show(str(exc), 200)) from None
        else:
            raise reader.fail(key, f"must be a case name or a table, got {show(item)}")
        cname = cases[-1].name
        if not NAME_RE.match(cname):
            raise reader.fail(key, f"case name {show(cname)} may use letters, digits and _ - . only")
        if cname.startswith(RESERVED_RUN_PREFIXES) or cname in RESERVED_RUN_NAMES:
            raise reader.fail(f"{key}.name" if isinstance(item, dict) else key,
                              f"case name {cname!r} is reserved in the report (names starting with "
                              f"{', '.join(RESERVED_RUN_PREFIXES)} or {', '.join(RESERVED_RUN_NAMES)}); rename it")
    names = [c.name for c in cases]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise reader.fail("single_channel.cases", f"case {', '.join(map(repr, dup))} more than once; give each once")
    controllers = reader.names(table.get("controllers", list(DEFAULT_CONTROLLERS)), "single_channel.controllers")
    for i, name in enumerate(controllers):
        resolve_controller(reader, name, f"single_channel.controllers[{i}]")
    return SingleChannelSpec(tuple(cases), controllers)


def expectations(reader: Reader, raw: dict, duration: float) -> Expectations:
    from stewart.output.metrics import EXPECTATIONS

    if "expectations" not in raw:
        raise reader.fail("expectations", "is required: a scenario without limits can neither pass nor fail "
                                          "(and a truncated file would pass); add e.g. [expectations] "
                                          "leg_rms_error_max_m = 1e-3")
    table = reader.table(raw, "expectations", "expectations")
    settings = SCHEMA["expectations"]
    reader.check_keys(table, tuple(settings) + tuple(EXPECTATIONS), "expectations")
    limits = {k: reader.number(v, f"expectations.{k}", nonnegative=True)
              for k, v in table.items() if k not in settings}
    if not limits:
        raise reader.fail("expectations", "has no limit; add at least one of "
                                          f"{', '.join(EXPECTATIONS)} (an upper limit each)")
    start = reader.time(table.get("metrics_window_start_s", DEFAULT_METRICS_WINDOW_START_S),
                        "expectations.metrics_window_start_s", nonnegative=True)
    band = reader.number(table.get("convergence_band_m", DEFAULT_CONVERGENCE_BAND_M),
                         "expectations.convergence_band_m", positive=True, unit="[m]")
    if start >= duration:
        raise reader.fail("expectations.metrics_window_start_s",
                          f"= {start:g} s is not before the end of the run (duration_s = {duration:g} s); "
                          "lower it or lengthen the run")
    return Expectations(start, band, _frozen(limits))
