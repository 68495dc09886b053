"""The env kernel drives the vehicle exactly as the simulator does for the same commands."""

from __future__ import annotations

import numpy as np
import pytest

from auv3d.envs.core import AUVBatch
from auv3d.sim.simulator import Simulator


@pytest.mark.parametrize("num_envs", [1, 32])  # the serial and the parallel kernel
def test_env_steps_match_the_simulator_for_the_same_fin_commands(num_envs):
    core = AUVBatch(num_envs, "advanced")
    for i in range(num_envs):
        core.seed_env(i, 300 + i)
        core.reset_env(i)
    sim = Simulator([sc.path for sc in core.scenarios])
    for i, sc in enumerate(core.scenarios):
        sim.reset(i, sc.x0, current=sc.current, current_params=sc.current_params)
    fin_max = sim.model.params.fin_max
    rng = np.random.default_rng(1)
    for _ in range(20):
        a = rng.uniform(-1, 1, (num_envs, 2))
        core.step(a)
        sim.step(a * fin_max)
        np.testing.assert_array_equal(core.sim.fins, sim.fins)
        np.testing.assert_array_equal(core.sim.x, sim.x)
    assert np.abs(sim.fins).min() > 0  # the commands did reach the fins
