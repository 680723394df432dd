"""Servo valve beyond the ideal critically centred one: play, slew limit, lap, opening-dependent
null leakage and a flow-gain curve per direction.

Signal path of one leg per physics step (the compiled kernel in stewart/hydraulics.py runs the
same arithmetic as the numpy reference functions here):

    u_cmd --play (hysteresis h)--> u_e --2nd-order spool (80 Hz, zeta 0.7), |rate| <= slew--> x_v
    x_v --lap--> edge openings o_PA = o_BT = x_v - lap, o_PB = o_AT = -x_v - lap
    open part a = max(o, 0) --flow curve of the edge's direction--> g(a)   (turbulent edge flow)
    covered part c = max(-o, 0) --> laminar leakage conductance Kl c0 / (c0 + c)

- Play (backlash) of width h on the command: u_e = clip(u_e_prev, u_cmd - h/2, u_cmd + h/2). In a
  slow sweep the spool follows u_e, so the loop x_v(u_cmd) is exactly h wide.
- Slew limit: the spool speed |x_v'| <= slew [1/s]. Per step the exact ZOH step of the linear
  spool is taken; where it would move faster than slew (mean rate over the step or end rate), the
  displacement is limited to slew dt and the rate to slew. Inside the limit the response is the
  exact linear one; on the limit the spool ramps at exactly slew.
- Lap (fraction of the spool stroke): > 0 overlap (dead band |x_v| < lap, then the linear shift
  Kv (|x_v| - lap)); < 0 underlap (all four edges open by |lap| at null: the null flow gain doubles
  within |x_v| < |lap|, the critical-centre underlap flow). 0 = critically centred (today).
- Null leakage: each edge keeps the laminar conductance Kl of HydraulicParams while it is open or
  at zero cover and loses it as it is covered: Kl c0 / (c0 + c) (laminar flow across a land
  falls inversely with the sealing length, Merritt 1967 ch. 5 on the radial-clearance leakage of
  a practical critical-centre valve). Leakage therefore peaks at null and falls with opening on
  the two closing edges. c0 = inf keeps today's constant leakage.
- Flow-gain curve: a piecewise-linear table g(a) per direction (extend: P->A and B->T edges,
  retract: P->B and A->T), linear extrapolation beyond the last point. Identity = today.
- Flow saturation against the pressure drop (issue 16): each metering edge passes at most
  Q_max, |Q_edge| = min(Kv a sq(dp), Q_max): the data sheet's flow diagram, the sqrt law
  Q = Q_N sqrt(dp / dp_N) up to its maximum flow. Moog's D636 (the D633 family's ISO 4401 size 03
  direct-drive valve; moogvalves.com D636 page, "Flow Information"): "the actual flow Q must not
  exceed a mean flow velocity of 30 m/s at ports P, A, and T", ports 7.9 mm: Q_max =
  30 pi 0.0079^2 / 4 = 1.47e-3 m^3/s (88.2 L/min), reached by the 40 L/min valve at
  dp_N (88.2/40)^2 = 170 bar per edge. The data sheet states it as an operating limit; as a
  saturation it is where the valve's flow stops growing. inf (default) = no limit (today).

Defaults (`ValveParams()`): a Moog D633 class direct-drive proportional servo valve (40 L/min at
70 bar, 80 Hz): the rated flow, spool frequency and null leakage stay in HydraulicParams (their
values there are this class already). Only the step-response time is taken from the data: the
D633 catalogue's "step response time 0 to 100 % stroke <= 12 ms" (Moog D633/D634 series catalogue,
not retrievable in this project's library; the same figure, "response time of less than 12 ms at
a signal change of 0 - 100" with "hysteresis less than 0,2 %", is on the FluidSIM component page
of the regulating 4/3 valve with spool position control, art-systems.de
.../fluidsim/comp-lib/html/p2_1_1_9_1.html). The default slew rate is the one at which the 80 Hz /
0.7 spool goes from 0 to 100 % in exactly 12 ms (`full_stroke_time_s`, the closed form of the
three phases: linear acceleration to the limit, the ramp, the linear approach): 97.56 1/s, the
slowest valve the data sheet allows. (Before issue 16 the default was 1/12 ms = 83.3 1/s, the
ramp alone over the full stroke: that valve reaches 100 % at 13.7 ms, 90 % at 11.2 ms.) Where the data sheet is silent or gives only an
upper bound (lap: zero lap standard; hysteresis < 0.2 %; no leakage-versus-opening curve; linear
flow characteristic) the default keeps today's behaviour: zero lap, no play, constant leakage,
linear curve. Note that `HydraulicLegs` uses no valve model at all unless given a ValveParams.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from stewart.core.errors import ConfigError

__all__ = [
    "D633_SLEW_RATE_PER_S",
    "MAX_CURVE_POINTS",
    "ValveParams",
    "apply_play",
    "edge_leakage_conductance",
    "edge_openings",
    "flow_curve",
    "full_stroke_time_s",
    "saturate_edge_flow",
    "slew_limited_spool_step",
    "slew_rate_for_full_stroke",
]

MAX_CURVE_POINTS = 16  # table size the compiled kernel reserves per direction

_SLEW_SOURCE = ("Moog D633 catalogue: step response time 0-100 % stroke <= 12 ms -> 97.56 1/s, "
                "at which the 80 Hz / 0.7 spool reaches 100 % in 12.0 ms (full_stroke_time_s)")
# the slew rate [1/s] of the D633-class default (full_stroke_time_s(97.56, 2 pi 80, 0.7) = 11.999 ms)
D633_SLEW_RATE_PER_S = 97.56


@dataclass(frozen=True)
class ValveParams:
    """Servo-valve refinements (units in the names; fractions are of the full spool stroke).

    spool_slew_rate_per_s   max spool speed [1/s] (full stroke per second); inf = no limit.
                            Default 97.56: D633 step response 0-100 % <= 12 ms with the 80 Hz
                            spool (83.3 = 1/12 ms before issue 16: 100 % at 13.7 ms).
    lap_fraction            [-] > 0 overlap (dead band), < 0 underlap, 0 critically centred
                            (D633 standard spool: zero lap). Range (-0.5, 0.5).
    hysteresis_fraction     [-] play width h on the command, >= 0 (data sheet: < 0.2 %; 0 = off).
    leakage_decay_fraction  [-] c0 of the edge leakage Kl c0/(c0 + cover), > 0; inf = constant
                            leakage (data sheet gives only the null value: today's model).
    flow_curve_opening      [-] breakpoints of the edge opening a, strictly increasing from 0
                            (2..16 points); the table of both directions.
    flow_curve_extend       [-] flow fraction g(a) of the P->A / B->T edges at the breakpoints
                            (g(0) = 0, non-decreasing); (0, 1) = linear (D633: linear).
    flow_curve_retract      [-] the same for the P->B / A->T edges.
    max_edge_flow_m3_per_s  [m^3/s] most flow a metering edge passes, > 0; inf = no limit
                            (D636 data: 30 m/s at its 7.9 mm ports = 1.47e-3).
    """

    spool_slew_rate_per_s: float = D633_SLEW_RATE_PER_S
    lap_fraction: float = 0.0
    hysteresis_fraction: float = 0.0
    leakage_decay_fraction: float = math.inf
    flow_curve_opening: tuple = (0.0, 1.0)
    flow_curve_extend: tuple = (0.0, 1.0)
    flow_curve_retract: tuple = (0.0, 1.0)
    max_edge_flow_m3_per_s: float = math.inf

    def __post_init__(self) -> None:
        def need(name: str, ok: bool, rng: str) -> None:
            if not ok:
                raise ConfigError(
                    f"ValveParams.{name} = {getattr(self, name)!r} is out of range; valid: {rng}")

        for name in ("spool_slew_rate_per_s", "lap_fraction", "hysteresis_fraction",
                     "leakage_decay_fraction", "max_edge_flow_m3_per_s"):
            val = getattr(self, name)
            if isinstance(val, bool) or not isinstance(val, (int, float)) or math.isnan(val):
                raise ConfigError(f"ValveParams.{name} must be a real number, got {val!r}")
            object.__setattr__(self, name, float(val))
        need("spool_slew_rate_per_s", self.spool_slew_rate_per_s > 0, "> 0 [1/s] (inf = no limit)")
        need("lap_fraction", -0.5 < self.lap_fraction < 0.5, "(-0.5, 0.5) of the spool stroke")
        need("hysteresis_fraction", 0.0 <= self.hysteresis_fraction < 0.5 and
             math.isfinite(self.hysteresis_fraction), "[0, 0.5) of the spool stroke")
        need("leakage_decay_fraction", self.leakage_decay_fraction > 0, "> 0 (inf = constant leakage)")
        need("max_edge_flow_m3_per_s", self.max_edge_flow_m3_per_s > 0, "> 0 [m^3/s] (inf = no limit)")
        for name in ("flow_curve_opening", "flow_curve_extend", "flow_curve_retract"):
            val = getattr(self, name)
            if isinstance(val, (str, bytes)) or not hasattr(val, "__len__"):
                raise ConfigError(f"ValveParams.{name} must be a sequence of numbers, got {val!r}")
            try:
                arr = tuple(float(a) for a in val)
            except (TypeError, ValueError):
                raise ConfigError(f"ValveParams.{name} must be a sequence of numbers, got {val!r}") from None
            if any(isinstance(a, bool) for a in val):
                raise ConfigError(f"ValveParams.{name} must be a sequence of numbers, got {val!r}")
            object.__setattr__(self, name, arr)
            need(name, all(math.isfinite(a) for a in arr), "finite numbers")
        a = self.flow_curve_opening
        need("flow_curve_opening", 2 <= len(a) <= MAX_CURVE_POINTS and a[0] == 0.0
             and all(b > c for b, c in zip(a[1:], a[:-1])),
             f"2..{MAX_CURVE_POINTS} strictly increasing openings starting at 0")
        for name in ("flow_curve_extend", "flow_curve_retract"):
            g = getattr(self, name)
            need(name, len(g) == len(a) and g[0] == 0.0 and all(b >= c for b, c in zip(g[1:], g[:-1]))
                 and g[-1] > 0.0,
                 f"{len(a)} non-decreasing flow fractions starting at 0 (one per flow_curve_opening)")

    # ---- construction helpers -----------------------------------------------------------------
    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    def replace(self, **changes: Any) -> ValveParams:
        _check_names(changes)
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ValveParams:
        if not isinstance(d, Mapping):
            raise ConfigError(f"ValveParams.from_dict needs a mapping, got {type(d).__name__}")
        _check_names(d)
        return cls(**dict(d))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @property
    def is_linear_curve(self) -> bool:
        """True when both flow curves are the identity g(a) = a (the kernel then skips them)."""
        return self.flow_curve_extend == self.flow_curve_opening == self.flow_curve_retract

    def kernel_table(self) -> np.ndarray:
        """(3, MAX_CURVE_POINTS) [opening; extend; retract], padded by repeating the last
        segment's extension (so the kernel can always search all slots)."""
        n = len(self.flow_curve_opening)
        t = np.empty((3, MAX_CURVE_POINTS))
        for row, vals in enumerate((self.flow_curve_opening, self.flow_curve_extend,
                                    self.flow_curve_retract)):
            t[row, :n] = vals
        a, ge, gr = t[0], t[1], t[2]
        for k in range(n, MAX_CURVE_POINTS):  # collinear padding: extrapolation unchanged
            a[k] = a[k - 1] + 1.0
            ge[k] = ge[k - 1] + (ge[n - 1] - ge[n - 2]) / (a[n - 1] - a[n - 2])
            gr[k] = gr[k - 1] + (gr[n - 1] - gr[n - 2]) / (a[n - 1] - a[n - 2])
        return t


SOURCES = {
    "spool_slew_rate_per_s": _SLEW_SOURCE,
    "lap_fraction": "Moog D633 standard spool: zero lap (overlap spools are an option)",
    "hysteresis_fraction": "D633 data: hysteresis < 0.2 % (an upper bound): default off (today)",
    "leakage_decay_fraction": "no leakage-vs-opening curve in the data sheet: inf (today's constant Kl)",
    "flow_curve_*": "D633 flow characteristic linear: identity table (today)",
    "max_edge_flow_m3_per_s": "Moog D636 page: mean flow velocity <= 30 m/s at the 7.9 mm ports P, A, T "
                              "-> 1.47e-3 m^3/s; default inf (no limit, today)",
}


def _check_names(d: Mapping[str, Any]) -> None:
    valid = ValveParams.field_names()
    unknown = sorted(k for k in d if k not in valid)
    if unknown:
        raise ConfigError(
            f"unknown valve parameter(s) {', '.join(map(repr, unknown))}; valid: {', '.join(valid)}")


# ---------------------------------------------------------------------------------------------
# numpy reference functions (the kernel repeats this arithmetic)
# ---------------------------------------------------------------------------------------------
def apply_play(u_prev, u_cmd, hysteresis_fraction: float):
    """Backlash output u_e = clip(u_prev, u_cmd - h/2, u_cmd + h/2) [-]."""
    hh = 0.5 * hysteresis_fraction
    u_cmd = np.asarray(u_cmd, dtype=float)
    return np.minimum(np.maximum(np.asarray(u_prev, dtype=float), u_cmd - hh), u_cmd + hh)


def slew_limited_spool_step(xs0, xr0, u, ad, bd, slew: float, dt: float):
    """One spool step: exact ZOH of the linear 2nd order, displacement limited to slew dt and the
    rate to slew, then the stop at |x_v| = 1 (rate zeroed there). Returns (x_v, x_v')."""
    xs0, xr0, u = (np.asarray(a, dtype=float) for a in (xs0, xr0, u))
    xs = ad[0, 0] * xs0 + ad[0, 1] * xr0 + bd[0] * u
    xr = ad[1, 0] * xs0 + ad[1, 1] * xr0 + bd[1] * u
    if math.isfinite(slew):
        lim = slew * dt
        dx = xs - xs0
        hit = (dx > lim) | (dx < -lim) | (xr > slew) | (xr < -slew)
        xs = np.where(hit, xs0 + np.clip(dx, -lim, lim), xs)
        xr = np.where(hit, np.clip(xr, -slew, slew), xr)
    stop = np.abs(xs) > 1.0
    return np.clip(xs, -1.0, 1.0), np.where(stop, 0.0, xr)


def edge_openings(spool, lap_fraction: float):
    """Signed openings (o_PA, o_AT, o_PB, o_BT) [-] of the four edges: > 0 open, < 0 covered."""
    s = np.clip(np.asarray(spool, dtype=float), -1.0, 1.0)
    return s - lap_fraction, -s - lap_fraction, -s - lap_fraction, s - lap_fraction


def flow_curve(a, opening, gain):
    """Piecewise-linear g(a) through (opening, gain), linear extrapolation beyond the last point,
    g = 0 for a <= 0."""
    a = np.asarray(a, dtype=float)
    op, g = np.asarray(opening, dtype=float), np.asarray(gain, dtype=float)
    k = np.clip(np.searchsorted(op, a, side="right") - 1, 0, len(op) - 2)
    val = g[k] + (a - op[k]) * ((g[k + 1] - g[k]) / (op[k + 1] - op[k]))
    return np.where(a > 0.0, val, 0.0)


def saturate_edge_flow(q, max_flow: float):
    """(flow limited to |q| <= max_flow [m^3/s], slope factor 1 below the limit and 0 on it)."""
    q = np.asarray(q, dtype=float)
    if not math.isfinite(max_flow):
        return q, np.ones_like(q)
    on = np.abs(q) > max_flow
    return np.where(on, np.sign(q) * max_flow, q), np.where(on, 0.0, 1.0)


def edge_leakage_conductance(opening, kl: float, decay_fraction: float):
    """Laminar leakage conductance of an edge [m^3/(s Pa)]: Kl c0/(c0 + cover), cover = max(-o, 0)."""
    o = np.asarray(opening, dtype=float)
    if not math.isfinite(decay_fraction):
        return np.full_like(o, kl)
    return kl * decay_fraction / (decay_fraction + np.maximum(-o, 0.0))


def full_stroke_time_s(slew_rate_per_s: float, omega_rad_s: float, zeta: float) -> float:
    """Time [s] for a step 0 -> 1 of the command to bring the slew-limited 2nd-order spool
    (x'' = w^2 (u - x) - 2 z w x', |x'| <= slew, z < 1) to full opening: the linear step response
    until its rate reaches the limit (t1), the ramp at the limit until w^2 e = 2 z w slew
    (e = 1 - x), then the linear approach from (1 - e*, slew) until x = 1 (t3), closed form."""
    from scipy.optimize import brentq

    w, z = float(omega_rad_s), float(zeta)
    wd = w * math.sqrt(1 - z * z)
    slew = float(slew_rate_per_s)
    peak = w * math.exp(-z / math.sqrt(1 - z * z) * math.atan2(math.sqrt(1 - z * z), z))
    if not slew < peak:  # never on the limit: the linear step response's first crossing of 1
        return (math.pi - math.atan2(math.sqrt(1 - z * z), z)) / wd

    def rate(t):  # of the linear unit step response
        return w / math.sqrt(1 - z * z) * math.exp(-z * w * t) * math.sin(wd * t) - slew

    t1 = brentq(rate, 0.0, math.atan2(math.sqrt(1 - z * z), z) / wd)
    x1 = 1 - math.exp(-z * w * t1) * (math.cos(wd * t1) + z / math.sqrt(1 - z * z) * math.sin(wd * t1))
    e_star = 2 * z * slew / w

    def gap(t):  # e = 1 - x of the linear approach from (1 - e*, slew)
        return math.exp(-z * w * t) * (e_star * math.cos(wd * t) + (z * w * e_star - slew) / wd * math.sin(wd * t))

    t3 = brentq(gap, 1e-9, math.pi / wd)
    return t1 + (1 - e_star - x1) / slew + t3


def slew_rate_for_full_stroke(time_s: float, omega_rad_s: float, zeta: float) -> float:
    """The slew rate [1/s] at which full_stroke_time_s equals time_s [s]."""
    from scipy.optimize import brentq

    return brentq(lambda s: full_stroke_time_s(s, omega_rad_s, zeta) - time_s, 1.0 / time_s,
                  0.999 * omega_rad_s * math.exp(-zeta / math.sqrt(1 - zeta**2)
                                                 * math.atan2(math.sqrt(1 - zeta**2), zeta)),
                  xtol=1e-12)
