"""Energy of the oil in a chamber, and the energy a volume flow carries (the energy audit's oil terms).

The chamber model of stewart.physics.hydraulic_equations, dp/dt = E(p)/V (Q - dV/dt), is exact
mass continuity of a barotropic fluid whose density follows rho = rho_0 exp(psi(p)),
psi(p) = int_0^p dp'/E(p'), with Q the inflow volume at the chamber pressure. For it the energy

    U(p, V) = V u(p),   u(p) = h(p) - p,   h(p) = exp(psi(p)) int_0^p exp(-psi(p')) dp'

(h: the enthalpy per unit volume, the specific enthalpy int dp/rho times rho) obeys exactly

    dU/dt = h(p) Q - p dV/dt

(check: h' = 1 + h/E, so u' = h/E and V u' dp/dt = h (Q - dV/dt)): a flow Q at pressure p carries
h(p) Q, the piston takes p dV. A throttle from p_a to p_b passing Q dissipates (h(p_a) - h(p_b)) Q
(h increases with p). Constant modulus beta: psi = p/beta, h = beta (exp(p/beta) - 1) = p + p^2/(2
beta) + ..., u = p^2/(2 beta) + ... (the familiar V p^2 / 2 beta). Pressures gauge [Pa]: u(0) = 0.
With a pressure-dependent modulus (stewart.physics.oil) psi and h are integrated once
(solve_ivp DOP853, rtol 1e-12) over the pressure range and interpolated by a cubic Hermite spline
(values and the exact slopes h' = 1 + h/E) in log(absolute pressure) on 20,000 points (E changes
fastest near vacuum).
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline

from stewart.physics.oil import ATMOSPHERE_PA, OilParams, effective_bulk_modulus

__all__ = ["OilEnergy"]


class OilEnergy:
    """h(p) and u(p) for the modulus E(p) = effective_bulk_modulus(p, base_modulus_pa, oil) on
    [p_min_pa, p_max_pa] (gauge; p_min may be negative, down to the cavitation floor)."""

    def __init__(self, base_modulus_pa: float, oil: OilParams | None, p_min_pa: float, p_max_pa: float):
        self.beta = float(base_modulus_pa)
        self.constant = oil is None or oil.is_constant_modulus
        self.oil = oil
        if self.constant:
            return
        lo, hi = min(float(p_min_pa), 0.0), max(float(p_max_pa), 0.0)
        span = hi - lo

        def rhs(p, y):  # y = (psi, h): psi' = 1/E, h' = 1 + h/E
            e = float(effective_bulk_modulus(p, self.beta, oil))
            return [1.0 / e, 1.0 + y[1] / e]

        kw = dict(method="DOP853", rtol=1e-12, atol=[1e-15, 1e-9 * max(span, 1.0)], dense_output=True)
        up = solve_ivp(rhs, (0.0, hi + 1e-3 * span), [0.0, 0.0], **kw).sol
        down = solve_ivp(rhs, (0.0, lo - 1e-3 * span), [0.0, 0.0], **kw).sol if lo < 0 else None
        self._range = (lo, hi)
        pa = ATMOSPHERE_PA
        grid = np.geomspace(lo + pa, hi + pa, 20_000) - pa
        h = np.empty_like(grid)
        h[grid >= 0] = up(grid[grid >= 0])[1]
        if down is not None:
            h[grid < 0] = down(grid[grid < 0])[1]
        slope = (1.0 + h / effective_bulk_modulus(grid, self.beta, oil)) * (grid + pa)  # dh/dlog(p_abs)
        self._h = CubicHermiteSpline(np.log(grid + pa), h, slope)
        self._h0 = float(self._h(np.log(pa)))  # the spline's own value at 0 gauge (~1e-11 Pa)

    def enthalpy(self, p) -> np.ndarray:
        """h(p) [J/m^3 = Pa]: the energy a unit volume of flow at gauge pressure p carries."""
        p = np.asarray(p, dtype=float)
        if self.constant:
            return self.beta * np.expm1(p / self.beta)
        return self._interpolate(p)

    def energy_density(self, p) -> np.ndarray:
        """u(p) = h(p) - p [J/m^3]: stored energy per unit chamber volume (u(0) = 0, >= 0)."""
        p = np.asarray(p, dtype=float)
        if self.constant:
            x = p / self.beta  # beta (e^x - 1 - x), written to keep its digits at small x
            return self.beta * np.where(np.abs(x) < 1e-3, x * x * (0.5 + x / 6.0 + x * x / 24.0),
                                        np.expm1(x) - x)
        return self._interpolate(p) - p

    def energy(self, p, volume_m3) -> np.ndarray:
        """U = V u(p) [J] of chambers with volumes V [m^3] at pressures p [Pa]."""
        return np.asarray(volume_m3, dtype=float) * self.energy_density(p)

    def _interpolate(self, p: np.ndarray) -> np.ndarray:
        lo, hi = self._range
        return self._h(np.log(np.clip(p, lo, hi) + ATMOSPHERE_PA)) - self._h0
