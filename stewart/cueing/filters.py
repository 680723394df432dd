"""The linear blocks of the washout: z = u / D(s) in companion form, outputs as derivatives of z.

A block is D(s) = s^n + d_{n-1} s^{n-1} + ... + d_0 driven by the input u; its states are
(z, z', ..., z^(n-1)) per channel, and every output the washout needs is a derivative of z:

    translational high-pass (3rd order) on the acceleration a_in, D = (s^2 + 2 zeta w s + w^2)(s + w_b):
        position = z', velocity = z'', acceleration = z''' = a_in - sum d_i z^(i)
        (acceleration / a_in = s^3 / D: the high-pass; position / a_in = s / D washes out to 0)
    rotational high-pass (2nd order) on the Euler-angle rate with a first-order input low-pass at
    w_f, D = (s^2 + 2 zeta w s + w^2)(s + w_f), outputs times w_f:
        angle = w_f z', rate = w_f z'' (= s^2/(s^2 + 2 zeta w s + w^2) w_f/(s + w_f) of the input
        rate), angular acceleration = w_f z''' (proper: without the input low-pass the rate
        would feed the input through, and its derivative would need the input's derivative)
    tilt low-pass (2nd order) on the specific force, D as above, output w^2 z, w^2 z', w^2 z''.

So the pose, velocity and acceleration set points are read off the filter states (no
differencing). Discretisation is exact for an input held over each step (zero-order hold: the
matrix exponential of the augmented [[A, B], [0, 0]] h); within a step the input is constant, so
z^(n) = u - sum d_i z^(i) holds there exactly. The same D gives the closed-form frequency response
s^k / D(s) (`response`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm

__all__ = ["Companion", "high_pass_rotational", "high_pass_translational", "low_pass"]


@dataclass(frozen=True)
class Companion:
    """z = u / D(s), D(s) = s^n + sum_i coefficients[i] s^i (coefficients d_0 .. d_{n-1})."""

    coefficients: tuple[float, ...]
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def order(self) -> int:
        return len(self.coefficients)

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """Continuous-time (A (n, n), B (n,)) of the states (z, z', ..., z^(n-1))."""
        n = self.order
        a = np.zeros((n, n))
        a[:-1, 1:] = np.eye(n - 1)
        a[-1, :] = -np.asarray(self.coefficients, dtype=float)
        b = np.zeros(n)
        b[-1] = 1.0
        return a, b

    def discrete(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """(Phi (n, n), Gamma (n,)): x_{k+1} = Phi x_k + Gamma u_k for u held over h [s]."""
        key = float(h)
        if key not in self._cache:
            a, b = self.matrices()
            n = self.order
            aug = np.zeros((n + 1, n + 1))
            aug[:n, :n] = a * key
            aug[:n, n] = b * key
            e = expm(aug)
            self._cache[key] = (e[:n, :n].copy(), e[:n, n].copy())
        return self._cache[key]

    def response(self, s: np.ndarray, k: int) -> np.ndarray:
        """Closed-form frequency response s^k / D(s) at the complex frequencies s."""
        s = np.asarray(s, dtype=complex)
        den = s**self.order + sum(c * s**i for i, c in enumerate(self.coefficients))
        return s**k / den


def high_pass_translational(omega_rad_s: float, zeta: float, break_rad_s: float) -> Companion:
    """D = (s^2 + 2 zeta w s + w^2)(s + w_b): acceleration s^3/D, position s/D of the input."""
    w, z, wb = float(omega_rad_s), float(zeta), float(break_rad_s)
    return Companion((w * w * wb, w * w + 2.0 * z * w * wb, 2.0 * z * w + wb))


def high_pass_rotational(omega_rad_s: float, zeta: float, input_rad_s: float) -> Companion:
    """D = (s^2 + 2 zeta w s + w^2)(s + w_f): angle w_f s/D, rate w_f s^2/D and angular
    acceleration w_f s^3/D of the input rate."""
    return high_pass_translational(omega_rad_s, zeta, input_rad_s)


def low_pass(omega_rad_s: float, zeta: float) -> Companion:
    """D = s^2 + 2 zeta w s + w^2; the low-pass output is w^2 z (unit gain at s = 0)."""
    w, z = float(omega_rad_s), float(zeta)
    return Companion((w * w, 2.0 * z * w))
