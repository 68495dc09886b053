"""The observation layout comes from the config; readers find values by name."""

from __future__ import annotations

import numpy as np
import pytest

import auv3d.envs.core as core_mod
from auv3d.analysis.evaluate import AutopilotPolicy, evaluate
from auv3d.envs.config import EnvConfig, default_env_config, from_dict
from auv3d.envs.core import AUVBatch
from auv3d.envs.gym_env import PathColav3dEnv
from auv3d.envs.observation import OBS_NAMES, STATE_NAMES, observation_layout
from auv3d.sensors.navigation import MEASURED_DIM


def test_default_layout_is_the_papers():
    lay = observation_layout()
    assert lay.names == OBS_NAMES and lay.size == 78
    assert lay.state == slice(0, 14) and lay.sonar == slice(14, 78) and lay.sonar_shape == (8, 8)
    assert lay.extras == slice(78, 78)
    assert lay.index("chi_err") == 9 and lay.index("q") == 7
    with pytest.raises(ValueError, match="no 'lambda_r'"):
        lay.index("lambda_r")


def test_layout_follows_the_sonar_pooling_and_v1_extras():
    cfg = from_dict(EnvConfig, {"sonar": {"pool": 1}})
    lay = observation_layout(cfg)
    assert lay.size == 14 + 225 and lay.sonar_shape == (15, 15)
    assert lay.names[lay.sonar][0] == "sonar_0_0" and lay.names[lay.sonar][-1] == "sonar_14_14"
    v1 = default_env_config("v1")
    lay1 = observation_layout(v1)
    extras = lay1.names[lay1.extras]
    assert extras == v1.observation.extra_names() and len(extras) > 0
    assert lay1.size == len(STATE_NAMES) + 64 + len(extras)
    env = PathColav3dEnv(config=cfg)
    assert env.observation_space.shape == (lay.size,)
    assert env.observation_structure == {"state": (14,), "sonar": (15, 15), "extras": (0,)}


def test_the_autopilot_reads_the_observation_by_name():
    """With another sonar pooling the observation's sonar part changes size; the autopilot
    still finds its four inputs and flies exactly as in the default layout."""
    base, _ = evaluate(AutopilotPolicy(), "test_path", episodes=1, record=False)
    cfg = from_dict(EnvConfig, {"sonar": {"pool": 1}})
    other, _ = evaluate(AutopilotPolicy(), "test_path", episodes=1, config=cfg, record=False)
    assert other["success_rate"] == 1.0
    assert other["mean_tracking_error_m"] == pytest.approx(base["mean_tracking_error_m"], 1e-12)


def test_the_observation_is_built_from_the_measured_state():
    core = AUVBatch(1, "expert")
    core.seed_env(0, 3)
    core.reset_env(0)
    meas = core.arrays.meas[0]
    assert meas.shape == (MEASURED_DIM,)
    np.testing.assert_array_equal(meas[:12], core.sim.x[0])  # exact sensing: the truth
    np.testing.assert_array_equal(meas[12:], core.sim.v_c_n[0])


@pytest.mark.parametrize("bad", [[["0.1", "0.2"]], [[0.1 + 1j, 0.0]], [[None, 0.0]],
                                 [[True, False]]])  # fmt: skip
def test_actions_must_be_real_numbers(bad):
    core = AUVBatch(1, "beginner")
    core.reset_env(0)
    with pytest.raises(ValueError, match="real numbers"):
        core.step(np.array(bad))


def test_long_time_limits_draw_current_noise_in_chunks(monkeypatch):
    """The noise buffer stays XI_CHUNK columns whatever max_steps is, and an episode longer
    than a chunk gets fresh draws (not the first chunk again), reproducibly."""
    cfg = from_dict(EnvConfig, {"episode": {"max_steps": 10**6}})
    core = AUVBatch(2, "expert", config=cfg)
    assert core.xi.shape == (2, core_mod.XI_CHUNK)

    monkeypatch.setattr(core_mod, "XI_CHUNK", 16)

    def speeds(seed):
        c = AUVBatch(1, "expert", config=cfg)
        c.seed_env(0, seed)
        c.reset_env(0)
        first = c.xi[0].copy()
        out = []
        for _ in range(40):
            c.step(np.zeros((1, 2)))
            out.append(c.sim.V_c[0])
        return np.array(out), first, c.xi[0].copy()

    v1, first, later = speeds(5)
    v2, _, _ = speeds(5)
    np.testing.assert_array_equal(v1, v2)
    assert not np.array_equal(first, later)
