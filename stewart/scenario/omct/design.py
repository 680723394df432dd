"""The OMCT's tests, frequencies and input amplitudes (ICAO 9625 Attachment F, docs/cueing.md "OMCT").

Eight tests on six input axes: the direct responses (roll, pitch, yaw rate; surge, sway, heave
specific force, each input and output at the reference point in the cab frame) and two
cross-couplings read from the surge and sway runs (the platform's pitch and roll angle, the tilt
coordination). Frequencies w_k = 0.1 x 10^(k/5) rad/s, k = 0..11 (0.1 ... 15.85 rad/s).

Input amplitudes: the ICAO table of amplitudes could not be consulted here (docs/cueing.md says
so), so each frequency's amplitude is the largest that keeps the chain linear and well inside the
base: the classical washout's closed form (stewart.cueing.response) gives every commanded quantity
per unit input, and the amplitude keeps each within a share of its limit (the washout's own
specific-force, rate and tilt limits: LIMIT_SHARE; the platform's excursion, velocity and
acceleration per degree of freedom, from the qualification envelope: WORKSPACE_SHARE), capped at
AMPLITUDE_CAP. In the linear range the gain does not depend on the amplitude; the amplitudes are
in omct.json.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from stewart.cueing import classical_response
from stewart.cueing.classical import CLASSICAL_PARAMS
from stewart.cueing.params import parse

__all__ = ["AMPLITUDE_CAP", "FREQUENCIES_RAD_S", "INPUTS", "TESTS", "OmctTest", "amplitudes", "frequencies"]

FREQUENCIES_RAD_S = tuple(0.1 * 10 ** (k / 5) for k in range(12))
QUICK_FREQUENCIES = (3, 6, 9, 11)  # indices: 0.398, 1.585, 6.31, 15.85 rad/s
LIMIT_SHARE = 0.5  # of the washout's limits (linear: no limit acts)
WORKSPACE_SHARE = 0.25  # of each DOF's excursion, velocity and acceleration limits
# [m/s^2] specific force, [rad/s] angular rate: a moderate excitation, well above the rig sensors'
# noise and below the manoeuvres the bundled washout is tuned for
AMPLITUDE_CAP = {"f": 1.0, "omega": math.radians(10.0)}
INPUTS = ("f_x", "f_y", "f_z", "omega_x", "omega_y", "omega_z")
_POSE = ("x", "y", "z", "roll", "pitch", "yaw")


@dataclass(frozen=True)
class OmctTest:
    """One test: its input axis (INPUTS) and output: ("f", axis) the felt specific force deviation
    from rest [m/s^2], ("omega", axis) the felt angular rate [rad/s], ("angle", name) the
    platform's roll or pitch angle [rad]; the gain's unit."""

    name: str
    input: str
    output: tuple[str, object]
    unit: str
    label: str


TESTS = {t.name: t for t in (
    OmctTest("roll", "omega_x", ("omega", 0), "-", "roll rate -> felt roll rate"),
    OmctTest("pitch", "omega_y", ("omega", 1), "-", "pitch rate -> felt pitch rate"),
    OmctTest("yaw", "omega_z", ("omega", 2), "-", "yaw rate -> felt yaw rate"),
    OmctTest("surge", "f_x", ("f", 0), "-", "surge specific force -> felt surge specific force"),
    OmctTest("sway", "f_y", ("f", 1), "-", "sway specific force -> felt sway specific force"),
    OmctTest("heave", "f_z", ("f", 2), "-", "heave specific force -> felt heave specific force"),
    OmctTest("surge_to_pitch", "f_x", ("angle", "pitch"), "rad/(m/s^2)", "surge specific force -> pitch angle"),
    OmctTest("sway_to_roll", "f_y", ("angle", "roll"), "rad/(m/s^2)", "sway specific force -> roll angle"),
)}


def frequencies(quick: bool = False) -> np.ndarray:
    """The 12 OMCT frequencies [rad/s] (quick: 4 of them)."""
    w = np.array(FREQUENCIES_RAD_S)
    return w[list(QUICK_FREQUENCIES)] if quick else w


def amplitudes(input_axis: str, omega_rad_s, params: dict, reference_point_m, envelope: dict) -> np.ndarray:
    """The input amplitude per frequency [m/s^2 or rad/s] (module docstring); params: the classical
    washout's (the MPC's runs are sized with the classical defaults: it has no closed form);
    envelope: DOF name -> qualify.battery.DofEnvelope."""
    w = np.atleast_1d(np.asarray(omega_rad_s, dtype=float))
    p = parse(CLASSICAL_PARAMS, dict(params or {}), "cueing (classical)")
    r = classical_response(w, params, reference_point_m)
    kind = "f" if input_axis.startswith("f") else "omega"
    axis = "xyz".index(input_axis[-1])
    limit = p["specific_force_limit_m_s2"][axis] if kind == "f" else p["angular_rate_limit_rad_s"][axis]
    scale = p["specific_force_scale"][axis] if kind == "f" else p["angular_rate_scale"][axis]
    bound = np.full(w.size, AMPLITUDE_CAP[kind])
    bound = np.minimum(bound, LIMIT_SHARE * limit / max(abs(scale), 1e-12))
    s = 1j * w
    tilt = {"roll": r.get("roll", input_axis), "pitch": r.get("pitch", input_axis)} if kind == "f" else {}
    for h in tilt.values():  # the tilt coordination's part of the angles (the rotational channel has no input here)
        for k, lim in ((0, math.radians(p["tilt_limit_deg"])), (1, math.radians(p["tilt_rate_limit_deg_s"])),
                       (2, math.radians(p["tilt_acceleration_limit_deg_s2"]))):
            g = np.abs(h * s**k)
            bound = np.where(g > 0, np.minimum(bound, LIMIT_SHARE * lim / np.maximum(g, 1e-300)), bound)
    for dof in _POSE:
        h = r.get(dof, input_axis)
        env = envelope[dof]
        for k, lim in ((0, env.x), (1, env.v), (2, env.a)):
            g = np.abs(h * s**k)
            bound = np.where(g > 1e-15, np.minimum(bound, WORKSPACE_SHARE * lim / np.maximum(g, 1e-300)), bound)
    return bound
