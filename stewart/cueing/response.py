"""Closed-form frequency response of the classical washout, linearised about neutral rest.

    r = classical_response(omega_rad_s, params={}, reference_point_m=(0, 0, 1.0))
    r.get("pitch", "f_x")       # complex (n_freq,): pitch [rad] per surge specific force [m/s^2]
    r.get("f_x", "f_x")         # the commanded surge cue at the reference point, per input

For the OMCT (ICAO 9625 Attachment F) this is the washout's part of the whole chain's response;
times the platform's measured response it predicts what the pilot feels. Valid while no limit
acts (the specific-force and rate limits, the tilt angle, rate and acceleration limits: the tilt
tracker is then the identity on its target) and for small angles. The discrete algorithm adds the
zero-order hold of its inputs, a delay of half a cueing period (exp(-j w h / 2); 0.5 ms at the
default period, 0.46 deg at 15.85 rad/s).

Linearised (beta = (roll, pitch, yaw), r the reference point, every block of
stewart.cueing.filters at s = j w):
    f_s = k_f f_in, w_s = k_w omega_in
    tilt:        pitch_t = -LP f_s,x / g,   roll_t = LP f_s,y / g,   LP = w_l^2 / D_l
    rotation:    beta_hp = (w_f s / D_r) w_s             (Euler rates = body rates at small angles)
    translation: a_in = f_s + g (pitch, -roll, 0),  a = (s^3 / D_t) a_in,  position = (s / D_t) a_in
    felt:        f = a + s^2 (beta x r) - g (pitch, -roll, 0),  omega = s beta
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from stewart.cueing.classical import CLASSICAL_PARAMS
from stewart.cueing.filters import high_pass_rotational, high_pass_translational, low_pass
from stewart.cueing.params import parse
from stewart.cueing.vehicle import GRAVITY_M_S2

INPUTS = ("f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z")
OUTPUTS = ("f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z", "roll", "pitch", "yaw", "x", "y", "z")
UNITS = {"f": "m/s^2", "omega": "rad/s", "roll": "rad", "pitch": "rad", "yaw": "rad", "x": "m", "y": "m", "z": "m"}

__all__ = ["INPUTS", "OUTPUTS", "ClassicalResponse", "classical_response"]


@dataclass(frozen=True)
class ClassicalResponse:
    """h (n_freq, 12, 6) complex: OUTPUTS per unit INPUTS at omega_rad_s (n_freq,) [rad/s]."""

    omega_rad_s: np.ndarray
    h: np.ndarray
    inputs: tuple[str, ...] = INPUTS
    outputs: tuple[str, ...] = OUTPUTS

    def get(self, output: str, input_: str) -> np.ndarray:
        """The complex response of `output` to `input_` (names of OUTPUTS and INPUTS)."""
        return self.h[:, self.outputs.index(output), self.inputs.index(input_)]

    def gain_phase(self, output: str, input_: str) -> tuple[np.ndarray, np.ndarray]:
        """(|H|, phase [deg], unwrapped along frequency)."""
        v = self.get(output, input_)
        return np.abs(v), np.degrees(np.unwrap(np.angle(v)))


def classical_response(omega_rad_s, params: Mapping[str, Any] | None = None,
                       reference_point_m: Sequence[float] = (0.0, 0.0, 0.0),
                       gravity_m_s2: float = GRAVITY_M_S2) -> ClassicalResponse:
    """The linearised classical washout's response at the angular frequencies omega_rad_s [rad/s]
    (params as for ClassicalWashout, validated the same way)."""
    p = parse(CLASSICAL_PARAMS, dict(params or {}), "cueing (classical)")
    w = np.atleast_1d(np.asarray(omega_rad_s, dtype=float))
    s = 1j * w
    g = float(gravity_m_s2)
    r = np.asarray(reference_point_m, dtype=float)
    k_f, k_w = np.asarray(p["specific_force_scale"]), np.asarray(p["angular_rate_scale"])
    lp = low_pass(p["tilt_omega_rad_s"], p["tilt_zeta"])
    lp_s = float(p["tilt_omega_rad_s"]) ** 2 * lp.response(s, 0)
    trans = [high_pass_translational(a, b, c) for a, b, c in
             zip(p["translational_omega_rad_s"], p["translational_zeta"], p["translational_break_rad_s"])]
    w_f = float(p["rotational_input_omega_rad_s"])
    rot = [high_pass_rotational(a, b, w_f) for a, b in zip(p["rotational_omega_rad_s"], p["rotational_zeta"])]
    h = np.zeros((w.size, len(OUTPUTS), len(INPUTS)), dtype=complex)
    for j in range(len(INPUTS)):
        e = np.zeros(6)
        e[j] = 1.0
        f_s = k_f * e[:3]
        w_s = k_w * e[3:]
        beta = np.stack([w_f * rot[i].response(s, 1) * w_s[i] for i in range(3)], axis=1)  # (n, 3)
        beta[:, 0] += lp_s * f_s[1] / g
        beta[:, 1] += -lp_s * f_s[0] / g
        grav = np.stack([g * beta[:, 1], -g * beta[:, 0], np.zeros(w.size)], axis=1)
        a_in = f_s[None, :] + grav
        acc = np.stack([trans[i].response(s, 3) * a_in[:, i] for i in range(3)], axis=1)
        pos = np.stack([trans[i].response(s, 1) * a_in[:, i] for i in range(3)], axis=1)
        lever = (s * s)[:, None] * np.cross(beta, r[None, :])
        h[:, 0:3, j] = acc + lever - grav
        h[:, 3:6, j] = s[:, None] * beta
        h[:, 6:9, j] = beta
        h[:, 9:12, j] = pos
    return ClassicalResponse(omega_rad_s=w, h=h)
