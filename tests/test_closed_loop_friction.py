"""simulate() puts the seal friction of the TRUE plant into the run's own model (Coulomb ->
frictionloss of the slide joints; viscous -> the leg force, or the joints' damping with the old
viscous_friction = "joint_damping") and never touches the caller's model."""

import numpy as np
import pytest

from controllers import ConstantCommand
from stewart.motion import Hold
from stewart.physics.hydraulic_params import HydraulicParams
from stewart.physics.platform_model import load_platform
from stewart.sim import loop
from stewart.sim.loop import simulate


@pytest.mark.parametrize("scheme, damping", [("explicit", 0.0), ("joint_damping", 3500.0)])
def test_true_plant_friction_reaches_the_run_model_and_not_the_callers(monkeypatch, scheme, damping):
    platform = load_platform()
    model = platform.model
    dofs = np.asarray(platform.slide_dof_adr)
    before = (model.dof_damping[dofs].copy(), model.dof_frictionloss[dofs].copy())
    seen = {}
    real_run = loop._run

    def spy(run_platform, *args, **kwargs):
        seen["same_model"] = run_platform.model is model
        seen["damping"] = run_platform.model.dof_damping[dofs].copy()
        seen["frictionloss"] = run_platform.model.dof_frictionloss[dofs].copy()
        return real_run(run_platform, *args, **kwargs)

    monkeypatch.setattr(loop, "_run", spy)
    true = HydraulicParams().replace(viscous_friction_n_s_per_m=3500.0, coulomb_friction_n=90.0,
                                     static_friction_n=120.0, viscous_friction=scheme)
    hold = Hold(home_position=platform.home_position, home_quaternion=platform.home_quaternion)
    simulate(platform, hold, ConstantCommand(6, model.opt.timestep, np.zeros(6)), duration_s=0.01,
             hydraulics=true)
    assert seen["same_model"] is False
    assert np.all(seen["damping"] == damping) and np.all(seen["frictionloss"] == 90.0)
    assert not np.any(before[0] == damping)  # the check above is not vacuous (the model has 2000)
    assert np.array_equal(model.dof_damping[dofs], before[0])
    assert np.array_equal(model.dof_frictionloss[dofs], before[1])
