"""The AFSMC's parameters (controllers.afsmc): the paper's values (mode "paper") and the corrected
law's defaults with their units and the reasons for them (docs/controllers.md, "Tuning"), and the
leg design's adaptation rate of the switching term (`_h_rate`)."""

from __future__ import annotations

import math
from typing import Any

MODES = ("corrected", "paper")

# None in AFSMC's signature means "the mode's default".
PAPER_DEFAULTS: dict[str, Any] = {
    "u_max": 1.0,
    # paper section 4: lambda1 = 5, r1 = 0.5, r2 = 0.1, r3 = 1.
    "lambda1": 5.0,
    "r1": 0.5,
    "r2": 0.1,
    "r3": 1.0,
    # Liu chap8_7ctrl.m initial value of every consequent (afsmc.md 1.2, 3.4); the paper gives none.
    "theta0": 0.1,
}
CORRECTED_DEFAULTS: dict[str, Any] = {
    "u_max": 1.0,
    # Tuned on the paper scenario (docs/controllers.md, "Tuning"): lambda1 = 20 [1/s] gives
    # e-decay time 50 ms on s = 0, and |lambda1| * dt = 2e-3 << 1 at 10 kHz.
    "lambda1": 20.0,
    # Adaptation rates [units of theta per (m/s) per s]; tuned on the paper scenario
    # (docs/controllers.md, "Tuning"). r3 with k_s sets the s-loop inside the Z-set:
    # s'' + k_s s' + r3 s ~ 0, omega = sqrt(r3) = 3.2e3 rad/s, zeta = k_s/(2 sqrt(r3)) = 0.32.
    "r1": 2.0e6,  # theta_f [m/s^2]
    "r2": 1.0e4,  # theta_g [-] (g_hat = b theta_g^T xi)
    "r3": 1.0e7,  # theta_h [m/s^2]
    "x_center": 0.0,  # [m] centre of the position universe
    "x_range": 0.25,  # [m] 0.2 m amplitude + 25 % (afsmc.md 3.3)
    "v_range": 0.8,  # [m/s] 0.2 pi = 0.63 m/s peak + 27 %
    "width": 0.5,  # [-] Gaussian width in universe units (paper pi/12 over pi/6)
    # [m/s] s-scale: h_hat steps from its Z value to +-eta0 around |s| ~ 2.2 s_ref. Too thin a
    # layer makes the sampled relay chatter (s_ref = 0.02: 33 mm RMS perturbed, measured); 0.1 keeps
    # |s| <~ 0.2 m/s during reaching while adaptation does the fine tracking inside the Z-set.
    "s_ref": 0.1,
    "eta0": 3000.0,  # [m/s^2] initial switching amplitude, sized for the perturbed case
    "h_max": 1.0e4,  # [m/s^2] bound on |theta_h|
    "f_max": 1.0e4,  # [m/s^2] bound on the learned residual |theta_f|
    "theta_g_min": 0.3,  # [-] g_hat >= 0.3 b  (afsmc.md 3.1)
    "theta_g_max": 3.0,  # [-] g_hat <= 3 b
    "theta_g0": 1.0,  # [-] start at the nominal gain
    "k_s": 2000.0,  # [1/s] linear reaching term -k_s s: damping inside the flat Z-set
    "sigma": 0.0,  # [1/s] sigma-modification rate
    "dead_zone": 0.0,  # [m/s] no adaptation while |s| < dead_zone
    # The same information as the cascade and ARC (docs/controllers.md, "What a controller sees"):
    "single_rule": False,  # one rule instead of the 5 x 5 fuzzy partition (ablation)
    "leg": None,  # nominal controllers.HydraulicLeg (the plan gives it on the legs)
    "force_feedforward": False,  # load-dependent gains K(f_ref) and the column's compression flow
    "pressure_gain": 0.0,  # [m/s per N] dynamic pressure feedback k_f HP(F - F_ff), as the cascade
    "hp_tau": 0.02,  # [s] its high-pass time constant
}


def _h_rate(lam: float, k_s: float) -> float:
    """r3 [1/s^2] on a leg: inside the Z-set theta_h integrates s = lam e + e', so the loop has the
    mode e'' + (k_s + r3/lam) e' + r3 e = 0; r3 gives it the damping ratio of the leg design at
    lam = 120 1/s, k_s = 4 1/s, r3 = 150 (zeta0 = 0.214): the smaller root of k_s + r/lam =
    2 zeta0 sqrt(r) (150 at lam = 120, 100 at 339, -> (k_s/(2 zeta0))^2 = 87 for lam -> inf). A lam
    below k_s/zeta0^2 (~87 1/s) has no such root (every r is better damped): r3 = k_s lam there."""
    zeta0 = (4.0 + 150.0 / 120.0) / (2.0 * math.sqrt(150.0))
    disc = zeta0**2 - k_s / lam
    if disc < 0:
        return k_s * lam
    root = (zeta0 - math.sqrt(disc)) * lam  # sqrt(r3)
    return root * root

__all__ = ["CORRECTED_DEFAULTS", "MODES", "PAPER_DEFAULTS"]
