"""The nominal channel model every model-based controller is built on."""

from __future__ import annotations

import math
from dataclasses import dataclass

from controllers.errors import ParameterError


@dataclass(frozen=True)
class NominalPlant:
    """Second-order affine channel model  x'' = -a0 x - a1 x' + b u  (+ unknown d).

    - The paper's single channel (eq. 23/24): a0 = 18667.7569 [1/s^2], a1 = 81.978 [1/s],
      b = 891572.069544 [m/s^2 per unit u].
    - A valve-controlled leg is close to a velocity source v ~ Kv u with a lag; modelled as
      a0 = 0, a1 = lam [1/s], b = lam * Kv, i.e. x'' = lam (Kv u - x'). See `leg_velocity_source`.
    """

    a0: float  # [1/s^2] stiffness term
    a1: float  # [1/s] damping term
    b: float  # [(m/s^2) per unit command] input gain, > 0

    def __post_init__(self):
        for name in ("a0", "a1", "b"):
            value = getattr(self, name)
            if not math.isfinite(value):
                raise ParameterError(f"NominalPlant.{name} must be finite, got {value!r}")
        if self.b <= 0:
            raise ParameterError(f"NominalPlant.b must be > 0 (input gain), got {self.b!r}")

    @classmethod
    def paper(cls) -> "NominalPlant":
        """The paper's eq. 23: G(s) = 891572.069544 / (s^2 + 81.978 s + 18667.7569)."""
        return cls(a0=18667.7569, a1=81.978, b=891572.069544)

    @classmethod
    def leg_velocity_source(cls, velocity_gain: float, lag_rate: float = 120.0) -> "NominalPlant":
        """Leg as a lagged velocity source: velocity_gain [m/s per unit u], lag_rate [1/s]."""
        if not (velocity_gain > 0 and lag_rate > 0):
            raise ParameterError(
                f"velocity_gain and lag_rate must be > 0, got {velocity_gain!r}, {lag_rate!r}"
            )
        return cls(a0=0.0, a1=lag_rate, b=lag_rate * velocity_gain)

    def feedforward(self, x_ref, v_ref, a_ref):
        """Inverse-model command that makes the nominal model follow the reference exactly."""
        return (a_ref + self.a1 * v_ref + self.a0 * x_ref) / self.b
