"""v1's seabed-aware obstacle term (`RewardConfig.seabed_range_m`): the seabed's returns read
over a shorter range in r_oa, obstacles over the full one; off, the paper's r_oa."""

from __future__ import annotations

import numpy as np
import pytest

from auv3d.envs.config import EnvConfig, default_env_config
from auv3d.envs.core import AUVBatch
from auv3d.envs.reward import RewardConfig, obstacle_reward
from auv3d.sensors.sonar import SonarConfig, ray_directions
from auv3d.world.obstacles import cast_rays, cast_rays_apart, pad_obstacles
from auv3d.world.terrain import check_terrain


def _v1(seabed_range_m: float) -> EnvConfig:
    return default_env_config("v1").replace(reward={"seabed_range_m": seabed_range_m})


def _scanned(core: AUVBatch):
    """Reset every env of `core`: r_oa and the full scan of the reset's scan."""
    for i in range(core.num_envs):
        core.reset_env(i)
    return core.sonar.r_oa.copy(), core.sonar.dist.copy()


def test_the_seabed_reads_over_the_shorter_range_and_obstacles_over_the_full_one():
    core = AUVBatch(8, "terrain", config=_v1(5.0))
    r_oa, dist = _scanned(core)
    beta, c = core.sonar.beta, core.consts
    seen_floor = 0
    for n in range(core.num_envs):
        # the terrain level has no spheres or cylinders: every return is the seabed
        stretched = np.minimum(25.0, 5.0 * dist[n])  # range / seabed_range_m = 5
        want = obstacle_reward(stretched, beta, c.beta_sum, 25.0, c.gamma_c, c.eps_c)
        assert r_oa[n] == pytest.approx(want, rel=1e-12)
        paper = obstacle_reward(dist[n], beta, c.beta_sum, 25.0, c.gamma_c, c.eps_c)
        if (dist[n] < 25.0).any():  # the floor in view: the paper's term counts it in full
            seen_floor += 1
            assert r_oa[n] > paper
    assert seen_floor >= 4  # the starts are a few metres above the floor


def test_off_it_is_the_papers_term_on_the_full_scan():
    core = AUVBatch(4, "terrain", config=_v1(0.0))
    r_oa, dist = _scanned(core)
    beta, c = core.sonar.beta, core.consts
    for n in range(core.num_envs):
        want = obstacle_reward(dist[n], beta, c.beta_sum, 25.0, c.gamma_c, c.eps_c)
        assert r_oa[n] == want


def test_cast_rays_apart_splits_the_seabed_from_the_obstacles():
    x = np.arange(0.0, 101.0, 5.0)
    X, Y = np.meshgrid(x, x - 50.0, indexing="ij")
    ter = check_terrain(20.0 - 0.2 * X + 0.0 * Y, (0.0, -50.0), (5.0, 5.0))  # rising ahead
    sphere = (np.array([[15.0, 0.0, 8.0]]), np.array([2.0]))
    both = pad_obstacles([(*sphere, None, ter)])
    alone = pad_obstacles([(*sphere, None, None)])
    rays = ray_directions(SonarConfig())
    p, att = np.array([0.0, 0.0, 8.0]), np.zeros(3)
    full, objects = np.empty(rays.shape[:2]), np.empty(rays.shape[:2])
    cast_rays_apart(both, 0, p, att, rays, 25.0, objects, full)
    want_full, want_objects = np.empty_like(full), np.empty_like(full)
    cast_rays(both, 0, p, att, rays, 25.0, want_full)
    cast_rays(alone, 0, p, att, rays, 25.0, want_objects)
    np.testing.assert_array_equal(full, want_full)
    np.testing.assert_array_equal(objects, want_objects)
    assert (objects < 25.0).any() and (full < objects).any()  # both kinds are in view


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: EnvConfig(reward=RewardConfig(seabed_range_m=5.0)), "v1 options"),
        (lambda: RewardConfig(seabed_range_m=-1.0), "seabed_range_m must be >= 0"),
        (lambda: _v1(30.0), "beyond the sonar's range_m"),
    ],
)
def test_bad_settings_are_one_line_errors(make, message):
    with pytest.raises(ValueError, match=message) as err:
        make()
    assert "\n" not in str(err.value)
