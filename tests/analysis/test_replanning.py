"""The hybrid (analysis/replanning.py): a learned agent under the replanner escapes the dead end
it flies into alone, and where the planner declines, the agent flies exactly as it does alone."""

from __future__ import annotations

import numpy as np
import pytest

from auv3d.analysis.evaluate import evaluate, load_controller
from auv3d.analysis.replanning import ReplannerPolicy
from auv3d.control.replanner import HYBRID, ReplannerConfig

AGENT = "agents/v1/lambda0.5"


def test_the_agent_escapes_the_dead_end_under_the_replanner_and_not_alone():
    """deadend_random, 3 validation episodes: the shipped agent alone reaches the goal in
    none; under the replanner in all three, without a collision."""
    alone, _ = evaluate(load_controller(AGENT), "deadend_random", 3, 5000, record=False)
    hybrid = load_controller(AGENT, replan=True)
    both, _ = evaluate(hybrid, "deadend_random", 3, 5000, record=False)
    assert alone["success_rate"] == 0.0
    assert both["success_rate"] == 1.0 and both["collision_rate"] == 0.0
    assert all(n >= 1 for n in hybrid.replans)  # it escaped on a plan


def test_where_the_planner_declines_the_agent_flies_as_alone():
    """advanced, 3 validation episodes: every episode in which the hybrid took no plan is the
    agent's own episode, step for step (the declined searches leave no trace)."""
    agent = load_controller(AGENT)
    hybrid = ReplannerPolicy(follower=agent)
    _, own = evaluate(agent, "advanced", 3, 5000)
    _, mixed = evaluate(hybrid, "advanced", 3, 5000)
    untouched = [i for i, n in enumerate(hybrid.replans) if n == 0]
    assert untouched, "the planner took a plan in every episode"
    for i in untouched:
        np.testing.assert_array_equal(own[i].x, mixed[i].x)
    assert sum(p.declined for p in hybrid.planners) > 0  # it did look, and declined


def test_the_hybrid_is_named_and_flies_in_the_agents_environment():
    hybrid = load_controller(AGENT, replan=True)
    assert hybrid.path.endswith(" + replanner")
    assert hybrid.env_config == hybrid.follower.env_config
    assert hybrid.cfg == HYBRID
    assert load_controller("replanner").cfg.backtrack_m == 0.0  # the baseline re-routes always


def test_bad_hybrid_requests_are_one_clear_error():
    with pytest.raises(ValueError, match="--replan"):
        load_controller("autopilot", replan=True)
    with pytest.raises(ValueError, match="backtrack_m"):
        ReplannerConfig(backtrack_m=-1.0)
