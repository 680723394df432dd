"""Reading a scenario: the file, the TOML text and its limits, typed access, and the top level.

Limits (docs/safety.md), each refused with a one-line ScenarioError naming the file and a key:
  - the file: a regular file (not a FIFO or device) of at most MAX_SCENARIO_BYTES, UTF-8, ending
    with a newline;
  - the TOML: arrays and inline tables nested at most MAX_TOML_DEPTH deep (checked on the text
    before tomllib, whose parser recurses), tables and keys nested at most MAX_TOML_DEPTH deep,
    integers of at most 64 bits (tomllib itself refuses over 4300 digits), floats finite and
    within +-stewart.core.checks.MAX_MAGNITUDE;
  - for a syntax error the key is the one on the failing line, or "line N".
"""

from __future__ import annotations

import difflib
import math
import re
import tomllib
from collections.abc import Mapping
from pathlib import Path

from stewart.core import checks
from stewart.core.checks import MAX_INTEGER, MAX_MAGNITUDE, MAX_TIME_S, show
from stewart.core.errors import ConfigError, ScenarioError
from stewart.core.files import read_text_file
from stewart.scenario import sections
from stewart.scenario.plant_tables import parse_plant_tables
from stewart.scenario.schema import (
    DEFAULT_COMPARE,
    KINDS,
    MAX_DESCRIPTION_CHARS,
    MAX_NAME_CHARS,
    NAME_RE,
    PLATFORM_ONLY,
    SCHEMA,
    Scenario,
    check_memory,
)
from stewart.sim.timing import check_control_period

MAX_SCENARIO_BYTES = 1 * 2**20  # [bytes] 1 MiB; the bundled scenarios are ~1-3 kB
MAX_TOML_DEPTH = 32  # nesting of arrays, inline tables, tables and dotted keys
MIN_DT_S = 1e-7  # [s] the shortest physics step or control period

__all__ = ["MAX_SCENARIO_BYTES", "MAX_TOML_DEPTH", "Reader", "load_scenario", "parse_scenario", "read_toml",
           "read_toml_file", "read_toml_text"]


def join(where: str, key) -> str:
    return f"{where}.{key}" if where else str(key)


def one_line(message: str) -> str:
    return " ".join(str(message).split())


class Reader:
    """Typed access to TOML values that names the file and the key in every error."""

    def __init__(self, path: str, data_dirs=()):
        self.path = path
        self.data_dirs = tuple(data_dirs or ())

    @property
    def folder(self) -> Path:
        """The scenario's folder (relative CSV paths start here); the current one for text."""
        return Path(self.path).parent if self.path and not self.path.startswith("<") else Path.cwd()

    def fail(self, key: str | None, message: str) -> ScenarioError:
        return ScenarioError(one_line(message), path=self.path, key=key or None)

    def located(self, exc: ConfigError, where: str | None) -> ScenarioError:
        """`exc` (whose key is relative to the table `where`) with this file and the full key."""
        return exc.within(where, path=self.path)

    def check_keys(self, table: Mapping, valid, where: str, label: str | None = None) -> None:
        valid = list(valid)
        for key in table:
            if key in valid:
                continue
            near = difflib.get_close_matches(str(key), valid, n=1)
            hint = f"did you mean {near[0]!r}? " if near else ""
            inside = label or (f"in [{where}]" if where else "at the top level")
            raise self.fail(
                join(where, str(key)[:60]),
                f"unknown key {show(key, 60)} {inside}; {hint}valid keys: {', '.join(valid)}",
            )

    def table(self, raw: Mapping, key: str, where: str) -> dict:
        value = raw.get(key, {})
        if not isinstance(value, dict):
            raise self.fail(where, f"must be a table ([{where}] section or {{...}}), got {show(value)}")
        return value

    def number(self, value, key: str, *, positive=False, nonnegative=False, unit="", maximum=None,
               minimum=None) -> float:
        try:
            return checks.number(value, key, positive=positive, nonnegative=nonnegative, unit=unit,
                                 maximum=maximum, minimum=minimum)
        except ConfigError as exc:
            raise self.located(exc, None) from None

    def time(self, value, key: str, *, positive=False, nonnegative=False) -> float:
        return self.number(value, key, positive=positive, nonnegative=nonnegative, unit="[s]", maximum=MAX_TIME_S)

    def string(self, value, key: str, max_chars: int = 1000) -> str:
        if not isinstance(value, str):
            raise self.fail(key, f"must be a string, got {show(value)}; quote it: \"...\"")
        if len(value) > max_chars:
            raise self.fail(key, f"is {len(value)} characters long; give at most {max_chars}")
        return value

    def names(self, value, key: str) -> tuple[str, ...]:
        if not isinstance(value, list) or not value or not all(isinstance(v, str) and v for v in value):
            raise self.fail(key, f"must be a non-empty array of names, got {show(value)}; "
                                 "write e.g. [\"afsmc\", \"pid\"]")
        if any(len(v) > 200 for v in value):
            raise self.fail(key, "has a name longer than 200 characters; give shorter names")
        dup = sorted({v for v in value if value.count(v) > 1})
        if dup:
            raise self.fail(key, f"names {', '.join(map(repr, dup))} more than once; give each once")
        return tuple(value)

    def values_in_range(self, raw: dict) -> None:
        """Every value of the document: nesting depth, integer size, finite floats within range.

        Iterative (no recursion on hostile nesting); the first bad value is reported with its key."""
        stack = [(raw, "", 0)]
        while stack:
            value, key, depth = stack.pop()
            if depth > MAX_TOML_DEPTH:
                raise self.fail(_cut_key(key), f"nests tables or arrays more than {MAX_TOML_DEPTH} deep; "
                                               "flatten it (no scenario key needs more than 4 levels)")
            if isinstance(value, dict):
                stack.extend((v, join(key, k), depth + 1) for k, v in reversed(list(value.items())))
            elif isinstance(value, list):
                stack.extend((v, f"{key}[{i}]", depth + 1) for i, v in reversed(list(enumerate(value))))
            elif isinstance(value, bool):
                continue
            elif isinstance(value, int) and abs(value) > MAX_INTEGER:
                raise self.fail(_cut_key(key), f"= {show(value)} does not fit in 64 bits; give a smaller number")
            elif isinstance(value, float) and not math.isfinite(value):
                raise self.fail(_cut_key(key), f"must be finite, got {value!r}; TOML's inf and nan are not "
                                               "accepted (leave an optional end time out instead of inf)")
            elif isinstance(value, float) and abs(value) > MAX_MAGNITUDE:
                raise self.fail(_cut_key(key), f"= {value:g} is out of range; give a value within "
                                               f"+-{MAX_MAGNITUDE:g}")


def _cut_key(key: str, limit: int = 80) -> str:
    return key if len(key) <= limit else key[: limit - 3] + "..."


# ---------------------------------------------------------------------------------- TOML text
_HEADER_RE = re.compile(r"^\s*\[\[?\s*([^\]\[#]{1,80}?)\s*\]\]?\s*(#.*)?$")
_KEY_RE = re.compile(r"^\s*([A-Za-z0-9_\-.\"' ]{1,80}?)\s*=")


def _line_key(lines: list[str], lineno: int) -> str:
    """The key path at 1-based line `lineno` (its table header and the key the line assigns), else
    "line N": names the key of a syntax error."""
    header = ""
    for line in lines[: max(0, lineno - 1)]:
        m = _HEADER_RE.match(line)
        if m:
            header = m.group(1).replace(" ", "")
    line = lines[lineno - 1] if 0 < lineno <= len(lines) else ""
    m = _HEADER_RE.match(line)
    if m:
        return m.group(1).replace(" ", "")
    m = _KEY_RE.match(line)
    if m:
        key = m.group(1).strip().replace('"', "").replace("'", "").replace(" ", "")
        if key:
            return join(header, key)
    return f"line {lineno}"


def _nesting(text: str) -> tuple[int, int]:
    """(deepest nesting of [ and { inside values, the line where it first exceeds MAX_TOML_DEPTH;
    0 if never), skipping strings and comments. A cheap guard for tomllib's recursive parser."""
    depth = deepest = 0
    line = 1
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if c == "\n":
            line += 1
        elif c == "#":
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        elif c in "\"'":
            triple = text.startswith(c * 3, i)
            end = c * 3 if triple else c
            j = i + len(end)
            while j < n:
                if c == '"' and text[j] == "\\":
                    j += 2
                    continue
                if text.startswith(end, j):
                    break
                if text[j] == "\n":
                    if not triple:
                        break
                    line += 1
                j += 1
            i = j + len(end)
            continue
        elif c in "[{":
            depth += 1
            if depth > deepest:
                deepest = depth
                if deepest > MAX_TOML_DEPTH:
                    return deepest, line
        elif c in "]}":
            depth = max(0, depth - 1)
        i += 1
    return deepest, 0


def _error_line(exc: Exception) -> int:
    line = getattr(exc, "lineno", None)  # Python >= 3.14
    if isinstance(line, int):
        return line
    m = re.search(r"\(at line (\d+)", str(exc))  # tomllib's documented "(at line N, column M)"
    return int(m.group(1)) if m else 0


def read_toml(text: str, reader: Reader) -> dict:
    """tomllib.loads with the limits of the module docstring; ScenarioError otherwise."""
    if len(text) > MAX_SCENARIO_BYTES:
        raise reader.fail("line 1", f"is {len(text)} characters long, above the limit of {MAX_SCENARIO_BYTES}; "
                                    "a scenario is a few kB of TOML")
    lines = text.splitlines()
    _deepest, line = _nesting(text)
    if line:
        raise reader.fail(_line_key(lines, line), f"nests arrays or inline tables more than {MAX_TOML_DEPTH} "
                                                  f"deep (line {line}); flatten it")
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        at = _error_line(exc)
        detail = str(exc).split(" (at ")[0][:80]
        raise reader.fail(_line_key(lines, at) if at else "line 1",
                          f"not valid TOML ({detail}{f' at line {at}' if at else ''}); fix the syntax there") from None
    except ValueError:  # an integer beyond Python's 4300-digit conversion limit
        m = re.search(r"\d{4000,}", text)
        at = text.count("\n", 0, m.start()) + 1 if m else 1
        raise reader.fail(_line_key(lines, at), f"holds an integer too long to read (line {at}); give numbers of "
                                                "at most 19 digits") from None
    except RecursionError:
        raise reader.fail("line 1", f"nests values too deep to read; keep nesting under {MAX_TOML_DEPTH} levels") \
            from None
    reader.values_in_range(raw)
    return raw


# ------------------------------------------------------------------------------------ top level
def parse_scenario(text: str, path: str = "<string>", *, data_dirs=None) -> Scenario:
    """Validate a scenario given as TOML text (static checks only; see stewart.scenario.schema).

    data_dirs: folders besides the scenario's own from which a CSV trajectory may be read."""
    reader = Reader(path, data_dirs)
    raw = read_toml(text, reader)
    reader.check_keys(raw, SCHEMA[""], "")

    kind = reader.string(raw.get("kind", "platform"), "kind")
    if kind not in KINDS:
        raise reader.fail("kind", f"= {show(kind)}; use one of {', '.join(KINDS)}")
    if kind != "platform":
        for key in PLATFORM_ONLY:
            if key in raw:
                raise reader.fail(key, f"has no effect for kind = {kind!r} (the paper's plant and "
                                       "reference are fixed); remove it")
    elif "single_channel" in raw:
        raise reader.fail("single_channel", "is only used with kind = \"single_channel\"; remove it or set kind")

    stem = Path(path).stem if not path.startswith("<") else "scenario"
    name = reader.string(raw.get("name", stem), "name")
    if not NAME_RE.match(name) or len(name) > MAX_NAME_CHARS:
        raise reader.fail("name", f"= {show(name)}; use at most {MAX_NAME_CHARS} letters, digits and _ - . "
                                  "(it names the run folder)")
    description = reader.string(raw.get("description", ""), "description", MAX_DESCRIPTION_CHARS)
    if "\n" in description or "\r" in description:
        raise reader.fail("description", "must be one line; move details into a TOML comment")
    if "duration_s" not in raw:
        raise reader.fail("duration_s", "is required: the simulated time [s], e.g. duration_s = 10.0")
    duration = reader.time(raw["duration_s"], "duration_s", positive=True)
    physics_dt = raw.get("physics_dt_s")
    if physics_dt is not None:
        physics_dt = reader.number(physics_dt, "physics_dt_s", minimum=MIN_DT_S, unit="[s]")
        if physics_dt > 2e-3:
            raise reader.fail("physics_dt_s", f"= {physics_dt:g} s is too coarse for the hydraulic "
                                              "coupling; use <= 2e-3 (5e-4 recommended)")
    control_dt = raw.get("control_dt_s")
    if control_dt is not None:
        control_dt = reader.number(control_dt, "control_dt_s", minimum=MIN_DT_S, maximum=MAX_TIME_S, unit="[s]")
        if physics_dt is not None:
            try:
                check_control_period(physics_dt, control_dt)
            except ConfigError as exc:
                raise reader.fail("control_dt_s", str(exc)) from None
    for key, dt in (("physics_dt_s", physics_dt), ("control_dt_s", control_dt)):
        if dt is not None and dt >= duration:
            raise reader.fail(key, f"= {dt:g} s is not shorter than duration_s = {duration:g} s; "
                                   "give a smaller period or a longer run")
    seed = raw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_INTEGER:
        raise reader.fail("seed", f"must be an integer >= 0, got {show(seed)}; write e.g. seed = 1")

    platform = sections.platform(reader, raw)
    nominal_platform = sections.platform(reader, raw, "nominal_platform")
    hydraulics = sections.hydraulics(reader, raw, "hydraulics")
    nominal = sections.hydraulics(reader, raw, "nominal_hydraulics")
    cueing = sections.cueing(reader, raw, kind)
    trajectory = sections.trajectory(reader, raw, kind, cueing=cueing is not None)
    disturbances = sections.disturbances(reader, raw, duration, hydraulics)
    plant = parse_plant_tables(reader, raw, kind, duration, physics_dt, hydraulics)
    if plant["oil_temperature"] is not None:  # the true plant at its oil temperature
        hydraulics = plant["oil_temperature"].apply(hydraulics)
    controller = sections.controller(reader, raw, kind, control_dt)

    compare = reader.table(raw, "compare", "compare")
    reader.check_keys(compare, SCHEMA["compare"], "compare")
    compare_names = reader.names(compare.get("controllers", list(DEFAULT_COMPARE)), "compare.controllers")
    for i, cname in enumerate(compare_names):
        sections.resolve_controller(reader, cname, f"compare.controllers[{i}]")
    single = sections.single_channel(reader, raw, kind)
    expectations = sections.expectations(reader, raw, duration)
    scenario = Scenario(
        path=path,
        name=name,
        description=description,
        kind=kind,
        duration_s=duration,
        physics_dt_s=physics_dt,
        control_dt_s=control_dt,
        seed=seed,
        platform=platform,
        nominal_platform=nominal_platform,
        hydraulics=hydraulics,
        nominal_hydraulics=nominal,
        trajectory=trajectory,
        disturbances=disturbances,
        controller=controller,
        compare_controllers=compare_names,
        single_channel=single,
        expectations=expectations,
        text=text,
        data_dirs=tuple(str(d) for d in reader.data_dirs),
        cueing=cueing,
        **plant,
    )
    check_memory(scenario)
    return scenario


def read_toml_text(path: str | Path, *, what: str = "scenario file") -> str:
    """The text of a TOML input file under the limits of the module docstring (a regular file of at
    most MAX_SCENARIO_BYTES, UTF-8, ending with a newline); ScenarioError naming the file. Every
    TOML input of the commands is read here: scenarios, parameter files, sweep files."""
    path = Path(path)
    if not path.exists() and not path.is_symlink():
        hint = ".toml scenario file (bundled ones: `stewart scenarios`)" if what == "scenario file" else what
        raise ScenarioError(f"does not exist; give the path of a {hint}", path=str(path))
    try:
        text = read_text_file(path, MAX_SCENARIO_BYTES, what=what, fix=f"a {what} is a few kB of TOML")
    except ConfigError as exc:
        raise ScenarioError(exc.message, path=str(path), key=exc.key) from None
    if text.strip() and not text.endswith("\n"):
        # A file cut short mid-line can still be valid TOML with a different value (1e-3 -> 1).
        raise ScenarioError("does not end with a newline, so it may be truncated; check the end of the "
                            "file and end it with a newline", path=str(path), key=f"line {text.count(chr(10)) + 1}")
    return text


def read_toml_file(path: str | Path, *, what: str) -> dict:
    """The TOML mapping of an input file (read_toml_text, then read_toml's limits: nesting, integer
    size, finite numbers within +-MAX_MAGNITUDE); ScenarioError naming the file and the key."""
    return read_toml(read_toml_text(path, what=what), Reader(str(path)))


def load_scenario(path: str | Path, *, data_dirs=None) -> Scenario:
    """Read and validate a scenario file (read_toml_text: UTF-8 TOML that ends with a newline, a
    regular file of at most MAX_SCENARIO_BYTES). data_dirs: see parse_scenario."""
    return parse_scenario(read_toml_text(path), str(path), data_dirs=data_dirs)
