"""Parameter tables of the cueing algorithms: one row per key (default, unit, bounds, source), so
that validation, the defaults and the documentation come from one place.

A key is a scalar or a per-axis triple (x, y, z or roll, pitch, yaw); `parse(spec, table, owner)`
checks a user's table against the rows (unknown keys refused with the valid ones, each value's
type and range, the key in every ConfigError) and returns {key: float | tuple of 3 floats}.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from stewart.core import checks
from stewart.core.checks import show
from stewart.core.errors import ConfigError

__all__ = ["Param", "parse"]


@dataclass(frozen=True)
class Param:
    """One key: default (a float or a 3-tuple), unit, inclusive bounds, one-line meaning, source."""

    default: float | tuple[float, float, float]
    unit: str
    minimum: float
    maximum: float
    meaning: str
    source: str
    positive: bool = False  # > minimum (exclusive) where the bound itself is meaningless

    @property
    def is_triple(self) -> bool:
        return isinstance(self.default, tuple)


def _value(p: Param, value: Any, key: str) -> float:
    x = checks.number(value, key, unit=f"[{p.unit}]" if p.unit else "", minimum=p.minimum, maximum=p.maximum)
    if p.positive and x <= p.minimum:
        raise ConfigError(f"{key.rsplit('.', 1)[-1]} = {x!r} must be > {p.minimum:g}; give a larger value",
                          key=key)
    return x


def parse(spec: Mapping[str, Param], table: Mapping[str, Any], owner: str) -> dict[str, Any]:
    """Every key of `spec` from `table` (or its default), validated; ConfigError naming the key."""
    unknown = [k for k in table if k not in spec]
    if unknown:
        raise ConfigError(f"{owner}: unknown key {show(unknown[0], 40)}; valid keys are {', '.join(spec)}",
                          key=str(unknown[0])[:60])
    out: dict[str, Any] = {}
    for key, p in spec.items():
        raw = table.get(key, p.default)
        if p.is_triple:
            if isinstance(raw, (int, float)) and not isinstance(raw, bool):
                raw = (raw, raw, raw)  # one number for the three axes
            if isinstance(raw, (str, bytes)) or not isinstance(raw, (list, tuple)) or len(raw) != 3:
                raise ConfigError(f"{owner}: {key} = {show(raw)}; give 3 numbers [{p.unit}] (one per axis) "
                                  "or one for all three", key=key)
            out[key] = tuple(_value(p, v, f"{key}[{i}]") for i, v in enumerate(raw))
        else:
            out[key] = _value(p, raw, key)
    return out
