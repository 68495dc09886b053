"""AUVBatch.reroute: a new path mid-episode (the replanner's plan for a learned follower). The
observation is recomputed on the new path at once, and the episode's rules read it from the
next step on; paths with more waypoints than the batch was padded for widen the arrays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv3d.envs.config import default_env_config
from auv3d.envs.core import AUVBatch
from auv3d.sim.guidance import guidance
from auv3d.world.path import PathBatch, QPMIPath


def _running(version="v1", noise=None, n=1):
    cfg = default_env_config(version)
    if noise is not None:
        cfg = cfg.replace(sensors={"noise": noise})
    b = AUVBatch(n, "advanced", config=cfg)
    for i in range(n):
        b.seed_env(i, 5000 + i)
        b.reset_env(i)
    for _ in range(20):
        b.step(np.zeros((n, 2)))
    assert (b.arrays.reason == 0).all()
    return b


def _shifted(path: QPMIPath, d) -> QPMIPath:
    return QPMIPath(path.waypoints + np.asarray(d, float))


@pytest.mark.parametrize("version", ["v0", "v1"])
def test_the_observation_is_the_new_paths_at_once(version):
    b = _running(version)
    new = _shifted(b.sim.paths.paths[0], (0.0, 6.0, -2.0))
    b.reroute(0, new)
    g = guidance(new, b.sim.x[0, :3], b.sim.v_n[0], lookahead=b.config.lookahead)
    names = list(b.obs_names)
    # the observation scales the guidance errors by pi (envs/observation.py)
    assert b.obs[0, names.index("chi_err")] == pytest.approx(g.chi_err / math.pi, abs=1e-9)
    assert b.obs[0, names.index("upsilon_err")] == pytest.approx(g.upsilon_err / math.pi, abs=1e-9)
    assert b.sim.track[0, 0] == pytest.approx(g.u, abs=1e-6)
    assert np.array_equal(b.sim.paths.end[0], new.waypoints[-1])


def test_rerouting_onto_the_same_path_changes_nothing():
    b = _running()
    obs = b.obs.copy()
    b.reroute(0, b.sim.paths.paths[0])
    np.testing.assert_allclose(b.obs, obs, atol=1e-9)


def test_the_episode_ends_on_the_new_paths_goal():
    """A plan whose last point lies 0.3 m ahead of the vehicle: the next step is a success
    (the success radius reads the plan's last point), far from the old path's goal."""
    b = _running("v0")
    p = b.sim.x[0, :3].copy()
    ahead = b.sim.v_n[0] / np.linalg.norm(b.sim.v_n[0])
    b.reroute(0, QPMIPath(np.array([p - 20 * ahead, p - 10 * ahead, p + 0.3 * ahead])))
    b.step(np.zeros((1, 2)))
    assert b.end_reason(0) == "success"


def test_reroute_with_the_navigation_estimate_on():
    b = _running("v1", noise=1.0)
    new = _shifted(b.sim.paths.paths[0], (0.0, -4.0, 0.0))
    b.reroute(0, new)
    assert np.isfinite(b.obs).all()
    # the estimate's closest point is on the new path (a global search), near the truth's
    assert b.nav.track[0, 0] == pytest.approx(new.closest(b.nav.p_est[0]), abs=1e-6)
    for _ in range(30):
        b.step(np.zeros((1, 2)))
    assert np.isfinite(b.obs).all()


def test_reroute_refuses_what_is_not_a_path():
    b = _running()
    with pytest.raises(ValueError, match="QPMIPath"):
        b.reroute(0, np.zeros((3, 3)))


def test_a_longer_path_widens_the_batch_and_keeps_the_others():
    short = QPMIPath(np.array([[0.0, 0, 0], [10, 0, 0], [20, 5, 0]]))
    other = QPMIPath(np.array([[0.0, 0, 0], [10, 3, 1], [20, 0, 2], [30, 1, 0]]))
    pb = PathBatch([short, other])
    before = pb.arrays
    long = QPMIPath(np.column_stack([np.arange(12) * 8.0, np.sin(np.arange(12)),
                                     np.zeros(12)]))  # fmt: skip
    pb.set(0, long)
    assert pb.knots.shape[1] == 12 and pb.arrays is not before
    for u in np.linspace(0, other.length, 7):  # path 1, from the widened arrays, is path 1
        p = other.position(np.array([u]))[0] + (0.0, 0.5, 0.0)
        got = pb.closest(np.array([long.position(np.array([0.0]))[0], p]), np.array([0.0, u]))
        assert got[1] == pytest.approx(other.closest(p, u), abs=1e-6)
    assert pb.length[0] == pytest.approx(long.length) and pb.n.tolist() == [12, 4]
