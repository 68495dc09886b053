"""world/traps.py: trap geometry is seeded, closed where it should be, runs across the path,
keeps the start and the goal clear, and the held-out kinds never reach training."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv3d.common.config import ConfigError
from auv3d.world.obstacles import ObstacleBatch, clearance, set_obstacles
from auv3d.world.scenarios import ScenarioSource, deadend
from auv3d.world.traps import (
    HELDOUT_KINDS,
    PILLAR_RADIUS,
    TRAINING_KINDS,
    TrapConfig,
    build_trap,
    deadend_random,
    trap_scenario,
)

KINDS = TRAINING_KINDS + HELDOUT_KINDS


def _batch(sc):
    return set_obstacles(ObstacleBatch.empty(1, 1), 0, sc.obstacle_centers, sc.obstacle_radii,
                         sc.cylinders)  # fmt: skip


def _clearance(sc, p) -> float:
    return float(clearance(_batch(sc), 0, *map(float, p)))


@pytest.mark.parametrize("kind", KINDS)
def test_trap_is_seeded(kind):
    a = trap_scenario(kind, np.random.default_rng(7))
    b = trap_scenario(kind, np.random.default_rng(7))
    c = trap_scenario(kind, np.random.default_rng(8))
    assert a.name == f"traps/{kind}"
    np.testing.assert_array_equal(a.path.waypoints, b.path.waypoints)
    np.testing.assert_array_equal(a.obstacle_centers, b.obstacle_centers)
    np.testing.assert_array_equal(a.cylinders.center, b.cylinders.center)
    assert not np.array_equal(a.path.waypoints, c.path.waypoints)


@pytest.mark.parametrize("kind", KINDS)
def test_path_runs_into_the_trap_and_start_and_goal_are_clear(kind):
    """The path crosses the trap (some path point lies inside an obstacle: the way on is
    blocked), while the start and the goal keep >= 10 m of water."""
    for seed in range(20):
        sc = trap_scenario(kind, np.random.default_rng(seed))
        pts = sc.path.position(np.linspace(0, sc.path.length, 800))
        assert min(_clearance(sc, p) for p in pts) < 0.0, (kind, seed)
        assert _clearance(sc, sc.x0[:3]) >= 10.0
        assert _clearance(sc, sc.path.waypoints[-1]) >= 10.0


@pytest.mark.parametrize("kind", ("u_wall", "long_wall", "box_canyon", "v_wedge"))
def test_pillar_walls_have_no_gap(kind):
    """Neighbouring pillars of a wall overlap: no 1 m safety sphere passes between them."""
    _, _, cyl, _, _ = build_trap(kind, np.random.default_rng(3), TrapConfig())
    centers, axes = cyl[0], cyl[1]
    upright = np.abs(axes[:, 2]) > 0.99
    c = centers[upright]
    nearest = [np.sort(np.linalg.norm(c - p, axis=1))[1] for p in c]
    assert max(nearest) < 2 * PILLAR_RADIUS  # surfaces overlap


def test_shell_radius_in_range_and_closed():
    """The shell's spheres sit on a radius in [12, 30] m, and every point of that sphere's
    forward half lies inside one of them (the model §8 construction at any radius)."""
    rng = np.random.default_rng(0)
    for _ in range(10):
        c, r, _, depth, half = build_trap("shell", rng, TrapConfig())
        R = depth
        assert 12.0 <= R <= 30.0 and half == R
        a = rng.uniform(-math.pi / 2, math.pi / 2, 400)
        b = rng.uniform(-math.pi / 2, math.pi / 2, 400)
        pts = R * np.column_stack([np.cos(a) * np.cos(b), np.cos(a) * np.sin(b), -np.sin(a)])
        inside = np.linalg.norm(pts[:, None] - c[None], axis=2) - r[None] < 0.0
        assert inside.any(axis=1).all()


def test_training_levels_never_draw_heldout_kinds():
    kinds = set()
    for name in ("traps", "trapmix"):
        src, rng = ScenarioSource(name), np.random.default_rng(0)
        kinds |= {src.sample(rng).name.split("/")[1] for _ in range(300)}
    assert kinds & set(HELDOUT_KINDS) == set()
    assert set(TRAINING_KINDS) <= kinds
    assert {"intermediate", "proficient", "advanced", "expert"} <= kinds  # trapmix's levels
    src, rng = ScenarioSource("heldout_traps"), np.random.default_rng(0)
    assert {src.sample(rng).name.split("/")[1] for _ in range(50)} == set(HELDOUT_KINDS)


def test_deadend_random_keeps_the_shell_and_perturbs_the_start():
    fixed = deadend()
    starts = []
    for seed in range(50):
        sc = deadend_random(np.random.default_rng(seed))
        np.testing.assert_array_equal(sc.obstacle_centers, fixed.obstacle_centers)
        np.testing.assert_array_equal(sc.path.waypoints, fixed.path.waypoints)
        x0 = sc.x0
        assert -10.0 <= x0[0] <= 0.0 and abs(x0[1]) <= 5.0 and abs(x0[2]) <= 5.0
        assert abs(math.degrees(x0[5])) <= 20.0 and abs(math.degrees(x0[4])) <= 10.0
        starts.append(x0.copy())
    assert np.std(np.array(starts)[:, [0, 1, 2, 4, 5]], axis=0).min() > 0.0


def test_trap_levels_are_v1_only_and_heldout_is_never_trained_on():
    from auv3d.training.train import resolve_config

    with pytest.raises(ConfigError, match="v1 option"):
        resolve_config("default", overrides=['curriculum.stages=["traps"]',
                                             "curriculum.steps=[1000]"])  # fmt: skip
    with pytest.raises(ConfigError, match="held out"):
        resolve_config("v1", overrides=['curriculum.stages=["heldout_traps"]',
                                        "curriculum.steps=[1000]"])  # fmt: skip
    cfg = resolve_config("v1", overrides=['curriculum.stages=["trapmix"]',
                                          "curriculum.steps=[1000]"])  # fmt: skip
    assert cfg.curriculum.stages == ("trapmix",)
    for stage in ("mix:advanced=1,traps=1", "mix:advanced=1,heldout_traps=1"):  # each part
        with pytest.raises(ConfigError, match="v1 option" if "=1,t" in stage else "held out"):
            resolve_config("default" if "=1,t" in stage else "v1",
                           overrides=[f'curriculum.stages=["{stage}"]',
                                      "curriculum.steps=[1000]"])  # fmt: skip


def test_bad_trap_config_is_one_clear_error():
    with pytest.raises(ValueError, match="radius_min"):
        TrapConfig(radius_min=40.0, radius_max=20.0)
    with pytest.raises(ValueError, match="unknown trap kind 'moat'"):
        build_trap("moat", np.random.default_rng(0), TrapConfig())
