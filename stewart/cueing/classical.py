"""Classical washout (Reid & Nahon, UTIAS Report 296, 1985; Parrish, Dieudonne & Martin, NASA TN
D-7350, 1973): vehicle specific force and angular rate -> platform pose, velocity, acceleration.

Per cueing step (period h, inputs held over the step), with the platform's attitude beta (roll,
pitch, yaw offsets, R = Rz Ry Rx) from the states at the step's start:

1. scaling and limiting: f_s = f_rest + clip(k_f (f - f_rest), +-L_f), f_rest = (0, 0, g);
   w_s = clip(k_w omega, +-L_w);
2. translational channel: a_in = R f_s + g_home (the acceleration the cab needs to feel f_s in its
   present attitude), third-order high-pass per home axis, D = (s^2 + 2 zeta w s + w^2)(s + w_b):
   position s/D a_in (washes out to 0 after a sustained input), velocity s^2/D, acceleration s^3/D;
3. tilt coordination: second-order low-pass of (f_s,x, f_s,y), exact tilt targets and the rate- and
   acceleration-limited tracker (stewart.cueing.tilt);
4. rotational channel: Euler-angle rates T(beta) w_s, second-order high-pass with a first-order
   input low-pass at w_f (so that the angular acceleration is a state, not the input's
   derivative), D = (s^2 + 2 zeta w s + w^2)(s + w_f): rate w_f s^2/D, angle w_f s/D; roll and
   pitch add the tilt.

Rotation is about the platform frame's origin (the classical choice), so the cue felt at a
reference point off that origin also holds the lever-arm terms (stewart.cueing.cues). All set
points are filter or tracker states (stewart.cueing.filters). The closed-form response of the
linearised algorithm is `stewart.cueing.response.classical_response`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from stewart.cueing.filters import (
    Companion,
    high_pass_rotational,
    high_pass_translational,
    low_pass,
)
from stewart.cueing.params import Param, parse
from stewart.cueing.tilt import tilt_targets, tracker_step
from stewart.cueing.vehicle import GRAVITY_M_S2

_SRC_JAXA = ("classical washout of JAXA type: translational high-pass w = 2.5 rad/s, tilt low-pass "
             "w = 2 x 2.5 rad/s, zeta = 1 (github.com/shoarai/washout, jaxfilter/jaxfilter_factory.go)")
_SRC_REF = "range of the project's reference notes (shared/reference/motion-cueing.md), not verified further"
CLASSICAL_PARAMS: dict[str, Param] = {
    "specific_force_scale": Param((1.0, 1.0, 1.0), "-", 0.0, 10.0, "gain on f - f_rest per cab axis",
                                  "unit gain (Reid & Nahon scale each channel; lower it to fit a larger manoeuvre)"),
    "specific_force_limit_m_s2": Param((9.81, 9.81, 9.81), "m/s^2", 0.0, 1e3,
                                       "limit of the scaled f - f_rest per axis",
                                       "1 g: no motion base sustains more", positive=True),
    "angular_rate_scale": Param((1.0, 1.0, 1.0), "-", 0.0, 10.0, "gain on the angular rate per axis",
                                "unit gain"),
    "angular_rate_limit_rad_s": Param((1.0, 1.0, 1.0), "rad/s", 0.0, 100.0, "limit of the scaled rate",
                                      "57 deg/s, above the bundled vehicles' rates", positive=True),
    "translational_omega_rad_s": Param((2.5, 2.5, 2.5), "rad/s", 0.0, 1e3, "high-pass natural frequency w",
                                       _SRC_JAXA, positive=True),
    "translational_zeta": Param((1.0, 1.0, 1.0), "-", 0.0, 10.0, "high-pass damping ratio", _SRC_JAXA,
                                positive=True),
    "translational_break_rad_s": Param((0.25, 0.25, 0.25), "rad/s", 0.0, 1e3,
                                       "first-order break w_b (0: second order, position not washed out)",
                                       "0.1-0.25 rad/s: " + _SRC_REF),
    "tilt_omega_rad_s": Param(5.0, "rad/s", 0.0, 1e3, "tilt low-pass natural frequency", _SRC_JAXA,
                              positive=True),
    "tilt_zeta": Param(1.0, "-", 0.0, 10.0, "tilt low-pass damping ratio", _SRC_JAXA, positive=True),
    "tilt_limit_deg": Param(15.0, "deg", 0.0, 60.0, "largest tilt angle",
                            "10-20 deg: " + _SRC_REF, positive=True),
    "tilt_rate_limit_deg_s": Param(3.0, "deg/s", 0.0, 1e3, "largest tilt rate",
                                   "the canals' detection threshold of about 3 deg/s (Groen & Bles, J. "
                                   "Vestibular Research 14, 2004; TNO repository doc 19327)", positive=True),
    "tilt_acceleration_limit_deg_s2": Param(10.0, "deg/s^2", 0.0, 1e4, "largest tilt acceleration",
                                            "~10 deg/s^2: " + _SRC_REF, positive=True),
    "tilt_tracking_omega_rad_s": Param(10.0, "rad/s", 0.0, 1e3,
                                       "bandwidth of the tilt tracker's recovery outside the limits",
                                       "design choice: twice the tilt low-pass, so the tracker is transparent "
                                       "within the limits", positive=True),
    "rotational_omega_rad_s": Param((1.0, 1.0, 1.0), "rad/s", 0.0, 1e3, "rotational high-pass w",
                                    "0.5-1 rad/s: " + _SRC_REF, positive=True),
    "rotational_zeta": Param((1.0, 1.0, 1.0), "-", 0.0, 10.0, "rotational high-pass damping ratio",
                             "critical damping, as the translational channel", positive=True),
    "rotational_input_omega_rad_s": Param(100.0, "rad/s", 0.0, 1e4,
                                          "first-order low-pass on the angular-rate input",
                                          "design choice: makes the angular acceleration a filter state; "
                                          "6x the OMCT's top frequency 15.85 rad/s (-9 deg there)", positive=True),
}

__all__ = ["CLASSICAL_PARAMS", "ClassicalWashout", "euler_rate_map", "rpy_matrix"]


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rz(yaw) Ry(pitch) Rx(roll) (stewart.motion's convention)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def euler_rate_map(roll: float, pitch: float) -> np.ndarray:
    """T with (roll', pitch', yaw') = T @ body rates for Rz Ry Rx (singular at pitch = +-90 deg)."""
    sr, cr, cp, tp = math.sin(roll), math.cos(roll), math.cos(pitch), math.tan(pitch)
    return np.array([[1.0, sr * tp, cr * tp], [0.0, cr, -sr], [0.0, sr / cp, cr / cp]])


class ClassicalWashout:
    """The classical washout as a stepped filter (inputs held over each step of period h [s]).

        w = ClassicalWashout.from_dict({"tilt_rate_limit_deg_s": 2.0}, period_s=1e-3)
        q, qd, qdd = w.step(f, omega)     # offsets (x, y, z, roll, pitch, yaw) at the step's start

    params: {key: value} of CLASSICAL_PARAMS (validated; ConfigError naming the key); gravity
    [m/s^2] along -z of the home frame. `reset()` returns to neutral.
    """

    def __init__(self, params: Mapping[str, Any], period_s: float, gravity_m_s2: float = GRAVITY_M_S2):
        self.params = dict(params)
        self.h = float(period_s)
        self.g = float(gravity_m_s2)
        p = self.params
        self.k_f, self.lim_f = np.array(p["specific_force_scale"]), np.array(p["specific_force_limit_m_s2"])
        self.k_w, self.lim_w = np.array(p["angular_rate_scale"]), np.array(p["angular_rate_limit_rad_s"])
        self.trans = [high_pass_translational(w, z, b) for w, z, b in
                      zip(p["translational_omega_rad_s"], p["translational_zeta"], p["translational_break_rad_s"])]
        self.w_f = float(p["rotational_input_omega_rad_s"])
        self.rot = [high_pass_rotational(w, z, self.w_f)
                    for w, z in zip(p["rotational_omega_rad_s"], p["rotational_zeta"])]
        self.lp: Companion = low_pass(p["tilt_omega_rad_s"], p["tilt_zeta"])
        self.lp_gain = float(p["tilt_omega_rad_s"]) ** 2
        self.tilt_limit = math.radians(p["tilt_limit_deg"])
        self.rate_limit = math.radians(p["tilt_rate_limit_deg_s"])
        self.acc_limit = math.radians(p["tilt_acceleration_limit_deg_s2"])
        self.omega_t = float(p["tilt_tracking_omega_rad_s"])
        self._phi_t = np.array([b.discrete(self.h)[0] for b in self.trans])
        self._gam_t = np.array([b.discrete(self.h)[1] for b in self.trans])
        self._phi_r = np.array([b.discrete(self.h)[0] for b in self.rot])
        self._gam_r = np.array([b.discrete(self.h)[1] for b in self.rot])
        self._phi_l, self._gam_l = self.lp.discrete(self.h)
        self._d_t = np.array([b.coefficients for b in self.trans])
        self._d_r = np.array([b.coefficients for b in self.rot])
        self.reset()

    @classmethod
    def from_dict(cls, table: Mapping[str, Any], period_s: float, gravity_m_s2: float = GRAVITY_M_S2):
        return cls(parse(CLASSICAL_PARAMS, table, "cueing (classical)"), period_s, gravity_m_s2)

    def reset(self) -> None:
        self.x_t = np.zeros((3, 3))  # per home axis: z, z', z'' of the translational high-pass
        self.x_r = np.zeros((3, 3))  # per Euler angle: z, z', z'' of the rotational high-pass
        self.x_l = np.zeros((2, 2))  # per cab axis x, y: z, z' of the tilt low-pass
        self.tilt = np.zeros(2)  # (roll, pitch) of the tracker [rad]
        self.tilt_rate = np.zeros(2)  # [rad/s]

    def step(self, f, omega) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Offsets (6,) [m, rad], rates and accelerations at the step's start for the input f (3,)
        [m/s^2], omega (3,) [rad/s] held over the step; then advances every state by one period."""
        g, h = self.g, self.h
        f = np.asarray(f, dtype=float)
        dev = np.clip(self.k_f * (f - (0.0, 0.0, g)), -self.lim_f, self.lim_f)
        f_s = dev + (0.0, 0.0, g)
        w_s = np.clip(self.k_w * np.asarray(omega, dtype=float), -self.lim_w, self.lim_w)
        ang_hp = self.w_f * self.x_r[:, 1]
        roll, pitch, yaw = ang_hp[0] + self.tilt[0], ang_hp[1] + self.tilt[1], ang_hp[2]
        a_in = rpy_matrix(roll, pitch, yaw) @ f_s - (0.0, 0.0, g)
        rate_in = euler_rate_map(roll, pitch) @ w_s

        x_t, x_r, x_l = self.x_t, self.x_r, self.x_l
        pos, vel = x_t[:, 1], x_t[:, 2]
        acc = a_in - np.einsum("ij,ij->i", x_t, self._d_t)
        rate_hp = self.w_f * x_r[:, 2]
        acc_hp = self.w_f * (rate_in - np.einsum("ij,ij->i", x_r, self._d_r))
        # Low-passed f_x, f_y with two derivatives (inside the step), then the tilt targets.
        w2 = self.lp_gain
        d0, d1 = self.lp.coefficients
        lp_in = f_s[:2]
        y, dy = w2 * x_l[:, 0], w2 * x_l[:, 1]
        ddy = w2 * (lp_in - d0 * x_l[:, 0] - d1 * x_l[:, 1])
        (r_t, dr_t, ddr_t), (p_t, dp_t, ddp_t) = tilt_targets((y[0], dy[0], ddy[0]), (y[1], dy[1], ddy[1]), g,
                                                              self.tilt_limit)
        tilt_acc, tilt_next, rate_next = tracker_step(
            self.tilt, self.tilt_rate, np.array([r_t, p_t]), np.array([dr_t, dp_t]), np.array([ddr_t, ddp_t]),
            h=h, omega=self.omega_t, rate_limit=self.rate_limit, acc_limit=self.acc_limit)

        q = np.array([pos[0], pos[1], pos[2], roll, pitch, yaw])
        qd = np.concatenate([vel, rate_hp + np.append(self.tilt_rate, 0.0)])
        qdd = np.concatenate([acc, acc_hp + np.append(tilt_acc, 0.0)])

        self.x_t = np.einsum("kij,kj->ki", self._phi_t, x_t) + self._gam_t * a_in[:, None]
        self.x_r = np.einsum("kij,kj->ki", self._phi_r, x_r) + self._gam_r * rate_in[:, None]
        self.x_l = x_l @ self._phi_l.T + self._gam_l[None, :] * lp_in[:, None]
        self.tilt, self.tilt_rate = tilt_next, rate_next
        return q, qd, qdd

    def run(self, f, omega) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`step` over N inputs f (N, 3), omega (N, 3) at once: offsets, rates, accelerations (N, 6)
        from the compiled twin (stewart.cueing.classical_kernel), the states advanced as by N steps."""
        from stewart.cueing.classical_kernel import classical_steps

        f = np.ascontiguousarray(f, dtype=float)
        omega = np.ascontiguousarray(omega, dtype=float)
        n = f.shape[0]
        q, qd, qdd = np.empty((n, 6)), np.empty((n, 6)), np.empty((n, 6))
        self.x_t, self.x_r, self.x_l = (np.ascontiguousarray(x, dtype=float) for x in (self.x_t, self.x_r, self.x_l))
        self.tilt, self.tilt_rate = np.array(self.tilt, dtype=float), np.array(self.tilt_rate, dtype=float)
        classical_steps(f, omega, self.h, self.g, self.k_f, self.lim_f, self.k_w, self.lim_w, self._phi_t,
                        self._gam_t, self._d_t, self._phi_r, self._gam_r, self._d_r, self._phi_l, self._gam_l,
                        np.array(self.lp.coefficients), self.lp_gain, self.w_f, self.tilt_limit, self.omega_t,
                        self.rate_limit, self.acc_limit, self.x_t, self.x_r, self.x_l, self.tilt, self.tilt_rate,
                        q, qd, qdd)
        return q, qd, qdd
