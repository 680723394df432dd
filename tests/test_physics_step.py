"""The co-simulation's physics step (issue 16, defects 2 and 3): a lossless free oscillation keeps
its energy, and the heave damping at a 2 ms step is that of the 0.1 ms model."""

from __future__ import annotations

import numpy as np
import pytest

from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.platform_model import load_platform
from stewart.sim.free_oscillation import energy_trend, free_oscillation_energy
from stewart.sim.modal import heave_free_decay, mode_free_decays

HEAVY = dict(payload_mass_kg=2500.0, payload_com_m=(0.3, 0.0, 0.3575))  # heavy_offset_payload


@pytest.mark.parametrize("dt", [5e-4, 1e-3])
@pytest.mark.parametrize("payload", [{}, HEAVY], ids=["nominal", "heavy off-centre"])
def test_lossless_free_oscillation_does_not_gain_energy(dt, payload):
    """Defect 2: valves closed, no leakage or friction, 2 s after a pulse (heave 1.8 mm peak to
    peak; the energy error of the staggered step oscillates by ~1.6 J, so the trend needs the 2 s).
    The chamber volume at the step's midpoint: trend -0.0022 / -0.042 J/s at 0.5 / 1 ms (heavy:
    -0.0011 / -0.035), required <= +0.02 J/s; the end-of-step volume before issue 16 gave +1.47 /
    +2.91 J/s (heavy +1.05 / +2.09)."""
    platform = load_platform(timestep_s=dt, **payload)
    t, energy = free_oscillation_energy(platform, HydraulicParams(), duration_s=2.0)
    assert energy_trend(t, energy) <= 0.02


def test_the_pressure_step_before_issue_16_gains_energy():
    """The control of the test above: the end-of-step chamber volume, 0.5 ms, 1 s: +1.48 J/s."""
    platform = load_platform(timestep_s=5e-4)
    t, energy = free_oscillation_energy(platform, HydraulicParams.before_issue_16(), duration_s=1.0)
    assert energy_trend(t, energy) > 0.5


def _no_coulomb(params):
    return params.replace(coulomb_friction_n=0.0, static_friction_n=0.0)  # a linear decay


def test_heave_damping_at_2_ms_is_the_converged_one():
    """Defect 3: the viscous seal friction in the leg force (explicit) keeps the heave damping ratio
    at a 2 ms step at 0.01929 against 0.01930 at 0.1 ms (-0.05 %; required within 5 %), frequency
    28.01 / 27.83 Hz. MuJoCo's implicit joint damping (before issue 16) gave 0.0081 (-58 %)."""
    fine = heave_free_decay(load_platform(timestep_s=1e-4, slide_frictionloss_n=0.0),
                            _no_coulomb(HydraulicParams()))[0]
    coarse_platform = load_platform(timestep_s=2e-3, slide_frictionloss_n=0.0)
    coarse = heave_free_decay(coarse_platform, _no_coulomb(HydraulicParams()))[0]
    assert coarse.damping_ratio == pytest.approx(fine.damping_ratio, rel=0.05)
    assert coarse.frequency_hz == pytest.approx(fine.frequency_hz, rel=0.02)
    old = heave_free_decay(coarse_platform, _no_coulomb(HydraulicParams(viscous_friction="joint_damping")))[0]
    assert old.damping_ratio < 0.5 * fine.damping_ratio


@pytest.mark.slow
def test_every_mode_at_2_ms_with_the_heavy_off_centre_payload():
    """The six modes of the 2,800 kg moving mass, centre of mass 0.3 m off the axis: damping at 2 ms
    within 5 % of 0.1 ms on every mode (measured within 0.6 %; joint damping: -78 % on the
    highest, 0.0045 against 0.0206)."""
    params = _no_coulomb(HydraulicParams())
    _, fine = mode_free_decays(load_platform(timestep_s=1e-4, slide_frictionloss_n=0.0, **HEAVY), params)
    _, coarse = mode_free_decays(load_platform(timestep_s=2e-3, slide_frictionloss_n=0.0, **HEAVY), params)
    zeta_fine = np.array([f.damping_ratio for f in fine])
    zeta_coarse = np.array([f.damping_ratio for f in coarse])
    np.testing.assert_allclose(zeta_coarse, zeta_fine, rtol=0.05)


def test_explicit_friction_beyond_its_stability_limit_is_refused():
    """h b lambda_max < 2 (stewart.sim.friction_stability): the smallest mass a leg force moves is
    239 kg on the bundled platform (b <= 2.15e5 N s/m at 2 ms with the 10 % margin; measured: 2e5
    overdamps the heave mode, 2.3e5 lets the closures ring, 2.8e5 diverges) and 14 kg on a 1e8 N/m
    mount (the barrel: b <= 5.1e4 at 0.5 ms). Beyond, simulate refuses the run naming the key, the
    limit and the fix; MuJoCo's implicit joint damping takes any b."""
    from controllers import ConstantCommand
    from stewart.core.errors import ConfigError
    from stewart.motion import Hold
    from stewart.sim.friction_stability import slide_inverse_mass
    from stewart.sim.loop import simulate

    coarse = load_platform(timestep_s=2e-3, slide_frictionloss_n=0.0)
    assert 1 / slide_inverse_mass(coarse) == pytest.approx(238.9, rel=1e-3)
    mounted = load_platform(mount_stiffness_n_per_m=1e8)
    assert 1 / slide_inverse_mass(mounted) == pytest.approx(14.11, rel=1e-3)
    fit = heave_free_decay(coarse, _no_coulomb(HydraulicParams(viscous_friction_n_s_per_m=2e5)),
                           duration_s=0.5)[0]
    assert fit.damping_ratio > 0.5  # stable (overdamped)
    hold = Hold(home_position=coarse.home_position, home_quaternion=coarse.home_quaternion)
    for platform, b in ((coarse, 3e5), (mounted, 1e5)):
        with pytest.raises(ConfigError, match=r"viscous_friction_n_s_per_m = .* physics_dt_s .* "
                                              r"valid <= .*joint_damping"):
            simulate(platform, hold, ConstantCommand(6, platform.model.opt.timestep, np.zeros(6)),
                     duration_s=0.01, hydraulics=HydraulicParams(viscous_friction_n_s_per_m=b))
    simulate(mounted, hold, ConstantCommand(6, mounted.model.opt.timestep, np.zeros(6)), duration_s=0.01,
             hydraulics=HydraulicParams(viscous_friction_n_s_per_m=1e5, viscous_friction="joint_damping"))
