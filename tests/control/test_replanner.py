"""control/replanner.py: A* on a known grid, the map from points, and the closed loop: the
replanner escapes the dead end that the plain autopilot flies into."""

from __future__ import annotations

import numpy as np
import pytest

from auv3d.control.replanner import BLOCKED, OccupancyGrid, ReplannerConfig, astar, shortcut

CFG = ReplannerConfig(cell_m=1.0, hard_m=1.0, soft_m=1.0)


def _wall_with_hole(hole: bool) -> OccupancyGrid:
    """A 40 x 20 x 10 m box, a wall across it at x = 20 m with (or without) a 3 m hole at
    y = 15 m, every height blocked."""
    g = OccupancyGrid((0, 0, 0), (40, 20, 10), CFG)
    g.state[20, :, :] = BLOCKED
    if hole:
        g.state[20, 14:17, :] = 0
    return g


def test_astar_goes_through_the_hole_of_a_known_wall():
    g = _wall_with_hole(True)
    pts = astar(g, (5.5, 3.5, 5.5), (35.5, 3.5, 5.5))
    assert len(pts)
    np.testing.assert_allclose(pts[0], (5.5, 3.5, 5.5))
    np.testing.assert_allclose(pts[-1], (35.5, 3.5, 5.5))
    assert not any(g.blocked(p) for p in pts)
    crossing = pts[np.argmin(np.abs(pts[:, 0] - 20.5))]
    assert 14.0 <= crossing[1] <= 17.0  # through the hole
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert steps.max() <= np.sqrt(3) + 1e-9  # 26-connected
    # at least the way to the hole and back: longer than the straight line
    assert steps.sum() > 2 * np.hypot(15.0, 11.0) - 2.0


def test_astar_reports_no_path_through_a_closed_wall():
    g = _wall_with_hole(False)
    assert astar(g, (5.5, 3.5, 5.5), (35.5, 3.5, 5.5)).shape == (0, 3)


def test_shortcut_keeps_the_path_clear_and_shorter():
    g = _wall_with_hole(True)
    pts = astar(g, (5.5, 3.5, 5.5), (35.5, 3.5, 5.5))
    short = shortcut(g, pts)
    assert 2 <= len(short) < len(pts)
    for a, b in zip(short[:-1], short[1:], strict=True):
        s = np.linspace(0, 1, 200)[:, None]
        assert not any(g.blocked(p) for p in a + s * (b - a))


def test_points_block_their_neighbourhood():
    g = OccupancyGrid((0, 0, 0), (20, 20, 20), ReplannerConfig(cell_m=1.0, hard_m=2.0,
                                                               soft_m=4.0))  # fmt: skip
    assert g.add_points([[10.2, 10.2, 10.2]]) == 1
    assert g.add_points([[10.4, 10.4, 10.4]]) == 0  # the same cell
    assert g.blocked((12.5, 10.5, 10.5)) and not g.blocked((13.5, 10.5, 10.5))
    assert g.state[g.index((14.5, 10.5, 10.5))] == 1  # soft
    assert g.state[g.index((15.5, 10.5, 10.5))] == 0


def test_bad_config_is_one_clear_error():
    with pytest.raises(ValueError, match="cell_m"):
        ReplannerConfig(cell_m=0.0)
    with pytest.raises(ValueError, match="soft_m"):
        ReplannerConfig(hard_m=5.0, soft_m=2.0)


def test_replanner_escapes_the_dead_end_the_autopilot_does_not():
    """deadend_random, 6 validation episodes: the replanner reaches the goal in every one
    without a collision; the obstacle-blind autopilot collides in every one."""
    from auv3d.analysis.evaluate import evaluate, load_controller

    rp, _ = evaluate(load_controller("replanner"), "deadend_random", 6, 5000, record=False)
    ap, _ = evaluate(load_controller("autopilot"), "deadend_random", 6, 5000, record=False)
    assert rp["success_rate"] == 1.0 and rp["collision_rate"] == 0.0
    assert ap["collision_rate"] == 1.0 and ap["success_rate"] == 0.0


def test_replanner_needs_a_bound_environment():
    from auv3d.analysis.replanning import ReplannerPolicy

    with pytest.raises(ValueError, match="bind it"):
        ReplannerPolicy().predict(np.zeros((1, 78)))
