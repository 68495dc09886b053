"""The episode rules (sim/episode.py): one function decides, everyone reads its reason."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv3d.analysis.rollout import run_autopilot
from auv3d.envs.config import ConfigError, EnvConfig, from_dict
from auv3d.envs.core import AUVBatch
from auv3d.sim.episode import (
    END_REASONS,
    EpisodeConfig,
    check_start,
    diverged,
    episode_end,
    is_terminal,
    is_truncation,
)
from auv3d.world import scenarios
from auv3d.world.scenarios import LEVELS

RULES = EpisodeConfig().consts()
CALM = np.zeros(12)


def reason(diverged=False, collided=False, dist_end=50.0, progress=10.0, length=100.0,
           steps=10, shaped=0.0, rules=RULES) -> str:  # fmt: skip
    return END_REASONS[episode_end(diverged, collided, dist_end, progress, length, steps, shaped,
                                   rules)]  # fmt: skip


def test_each_reason_and_its_precedence():
    assert reason() == "running"
    assert reason(steps=4000) == "time_limit"
    assert reason(shaped=-1001.0, steps=4000) == "reward_floor"  # floor before time limit
    assert reason(progress=99.6, shaped=-2000.0) == "end_of_path"
    assert reason(dist_end=0.9, progress=99.9) == "success"  # success before end of path
    assert reason(dist_end=0.9, collided=True) == "collision"  # a collision spoils success
    assert reason(collided=True, diverged=True) == "diverged"
    flying_on = EpisodeConfig(collision_terminates=False).consts()
    assert reason(collided=True, rules=flying_on) == "running"
    assert reason(collided=True, dist_end=0.5, progress=99.9, rules=flying_on) == "end_of_path"


def test_terminated_and_truncated_partition_the_reasons():
    for code, name in enumerate(END_REASONS):
        term, trunc = is_terminal(code), is_truncation(code)
        assert not (term and trunc)
        assert (term or trunc) == (name != "running")
        assert trunc == (name in ("reward_floor", "time_limit"))


@pytest.mark.parametrize(("j", "value", "expected"), [
    (6, 19.0, False), (6, 21.0, True), (8, -25.0, True), (9, 9.0, False), (11, -11.0, True),
    (7, math.nan, True), (10, math.inf, True),
])  # fmt: skip
def test_divergence_on_magnitude(j, value, expected):
    x = CALM.copy()
    x[j] = value
    assert diverged(x, True, RULES) is expected
    assert diverged(CALM, False, RULES)  # the integrator reported NaN / inf


def test_a_runaway_vehicle_ends_diverged_with_a_finite_penalty():
    core = AUVBatch(2, "beginner")
    for i in range(2):
        core.seed_env(i, i)
        core.reset_env(i)
    core.sim.x[0, 6] = 1e6  # finite, but no vehicle of this kind gets there
    obs, reward, terminated, truncated = core.step(np.zeros((2, 2)))
    assert terminated[0] and not truncated[0] and not terminated[1]
    assert core.end_reason(0) == "diverged" and core.end_reason(1) == "running"
    assert reward[0] == EpisodeConfig().collision_penalty and np.isfinite(reward).all()
    assert np.all(obs[0] == 0.0) and np.isfinite(obs).all()
    assert core.info(0, done=True)["diverged"]


def test_the_autopilot_demo_uses_the_env_rules_and_sees_collisions():
    ro = run_autopilot(scenarios.deadend())
    assert ro.meta["end_reason"] == "collision" and ro.meta["collision"]
    ro = run_autopilot(scenarios.test_path())
    assert ro.meta["end_reason"] == "success" and not ro.meta["collision"]


# --------------------------------------------------------------------------------------------
# Degenerate starts
# --------------------------------------------------------------------------------------------

STRAIGHT = """
name = "straight"
waypoints = [[0, 0, 0], [20, 0, 0], [40, 0, 0], [60, 0, 0]]
"""


def _toml(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize(("extra", "match"), [
    ("[start]\nvelocity = [1e6, 0, 0, 0, 0, 1e6]\n", "start velocity u = 1000000.0"),
    ("[start]\nposition = [0, 1000, 0]\n", "from the path"),
    ("[[obstacles]]\ncenter = [1, 0, 0]\nradius = 2.0\n", "collides at once"),
])  # fmt: skip
def test_degenerate_starts_are_refused_at_reset_with_the_reason(tmp_path, extra, match):
    core = AUVBatch(1, _toml(tmp_path, STRAIGHT + extra))
    with pytest.raises(ValueError, match=match):
        core.reset_env(0)


def test_a_path_back_to_its_start_is_refused(tmp_path):
    loop = 'name = "loop"\nwaypoints = [[0, 0, 0], [20, 0, 0], [20, 20, 0], [0.3, 0.2, 0]]\n'
    core = AUVBatch(1, _toml(tmp_path, loop))
    with pytest.raises(ValueError, match="returns to it"):
        core.reset_env(0)


def test_a_sound_fixed_scenario_passes(tmp_path):
    core = AUVBatch(1, _toml(tmp_path, STRAIGHT))
    core.reset_env(0)
    assert core.end_reason(0) == "running"


@pytest.mark.parametrize("level", LEVELS)
def test_random_levels_always_pass_the_start_check(level):
    core = AUVBatch(1, level)
    for seed in range(60):
        core.seed_env(0, 70_000 + seed)
        core.reset_env(0)
        core._check_start(0)  # what a fixed scenario gets at its first reset


def test_check_start_accepts_a_sound_start():
    check_start(CALM, offset=0.0, clearance=math.inf, dist_end=100.0, c=EpisodeConfig())


# --------------------------------------------------------------------------------------------
# Step size
# --------------------------------------------------------------------------------------------


def test_steps_beyond_what_rk4_keeps_stable_are_refused():
    with pytest.raises(ConfigError, match="h must be in"):
        from_dict(EnvConfig, {"h": 0.3})


def test_the_largest_accepted_step_stays_bounded():
    """At h = 0.2 s the autopilot flies test_path_current without leaving the envelope."""
    from auv3d.analysis.evaluate import AutopilotPolicy, evaluate

    cfg = from_dict(EnvConfig, {"h": 0.2})
    metrics, _ = evaluate(AutopilotPolicy(), "test_path_current", episodes=1, config=cfg,
                          record=False)  # fmt: skip
    assert metrics["success_rate"] == 1.0


def test_a_start_faster_than_the_collision_check_allows_is_refused(tmp_path):
    """Issue 21, case 6: the sampled collision check is sound for speeds over ground up to
    the start-speed bound plus the current bound (`EnvConfig`); a faster start is refused."""
    core = AUVBatch(1, _toml(tmp_path, STRAIGHT + "[start]\nvelocity = [2, 2, 2, 0, 0, 0]\n"))
    with pytest.raises(ValueError, match=r"^straight: start speed \|\(u, v, w\)\| = 3\.464 m/s "
                       r"is beyond 3 m/s$"):  # fmt: skip
        core.reset_env(0)
    ok = AUVBatch(1, _toml(tmp_path, STRAIGHT + "[start]\nvelocity = [3, 0, 0, 0, 0, 0]\n"))
    ok.reset_env(0)
    assert ok.end_reason(0) == "running"
