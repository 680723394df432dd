"""Perception thresholds used to count false cues and to scale the MPC's cue errors.

Specific force (surge, sway, heave) 0.17, 0.17, 0.28 m/s^2 and angular rate (roll, pitch, yaw)
3.0, 3.6, 2.6 deg/s: the vestibular thresholds of Reid & Nahon's motion-drive algorithm study
(UTIAS Report 296, 1985), as commonly quoted; the report itself was not reachable here, so they
are marked unverified in docs/cueing.md. The 3 deg/s rate threshold agrees with the tilt-rate
detection threshold of about 3 deg/s measured by Groen & Bles (J. Vestibular Research 14, 2004;
found: TNO repository doc 19327). Both are keys of [cueing] (`threshold_specific_force_m_s2`,
`threshold_angular_rate_deg_s`).
"""

from __future__ import annotations

SPECIFIC_FORCE_THRESHOLD_M_S2 = (0.17, 0.17, 0.28)
ANGULAR_RATE_THRESHOLD_DEG_S = (3.0, 3.6, 2.6)

__all__ = ["ANGULAR_RATE_THRESHOLD_DEG_S", "SPECIFIC_FORCE_THRESHOLD_M_S2"]
