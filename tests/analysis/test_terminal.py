"""Terminal guidance (analysis/terminal.py): who acts at each decision, and an episode that is
the agent's own until the hand-over and the autopilot's after it."""

from __future__ import annotations

import numpy as np
import pytest

from auv3d.analysis.evaluate import AutopilotPolicy, evaluate, load_controller
from auv3d.analysis.terminal import TerminalConfig, TerminalPolicy
from auv3d.control.autopilot import LOSAutopilot

AGENT = "agents/v1/lambda0.5"


def _obs(policy, distance_m, closeness=0.0, n=1, rng=None):
    """Observations of `policy`'s layout: random states, the given distance to the end and
    every sonar cell at `closeness`."""
    names = policy.meta["obs_names"]
    rng = rng or np.random.default_rng(0)
    obs = rng.uniform(-0.3, 0.3, (n, len(names))).astype(np.float32)
    obs[:, names.index("distance_to_end")] = distance_m / 50.0
    for k, name in enumerate(names):
        if name.startswith("sonar_"):
            obs[:, k] = closeness
    return obs


def test_the_autopilot_acts_near_the_end_with_nothing_close_and_the_agent_elsewhere():
    agent = load_controller(AGENT)
    term = TerminalPolicy(agent, TerminalConfig(distance_m=40.0, closeness=0.6))
    far, near = _obs(agent, 45.0, n=3), _obs(agent, 35.0, n=3)
    blocked = _obs(agent, 35.0, closeness=0.7, n=3)
    assert not term.handed_over(far).any() and term.handed_over(near).all()
    assert not term.handed_over(blocked).any()
    # one cell close is enough to keep the agent in charge
    one = near.copy()
    one[0, agent.meta["obs_names"].index("sonar_3_4")] = 0.65
    assert term.handed_over(one).tolist() == [False, True, True]
    # the actions: the agent's where it is in charge, else an autopilot fed the same stream
    env = agent.env_config
    ref = AutopilotPolicy().for_env(env)
    ref.autopilot = LOSAutopilot(3, ref.autopilot.gains, env.h * env.action.repeat)
    start = np.ones(3, dtype=bool)
    for k, obs in enumerate((far, one, near)):
        a, _ = term.predict(obs, episode_start=start if k == 0 else None)
        own, _ = agent.predict(obs, deterministic=True)
        auto, _ = ref.predict(obs, episode_start=start if k == 0 else None)
        take = term.handed_over(obs)
        np.testing.assert_array_equal(a[~take], own[~take])
        np.testing.assert_array_equal(a[take], auto[take])


def test_a_residual_policy_is_handed_over_by_a_zero_residual():
    agent = load_controller(AGENT)

    class Residual:  # the shipped agent's layout, with residual actions
        env_config = agent.env_config.replace(action={"residual": True})
        meta = agent.meta

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.full((len(obs), 2), 0.5, dtype=np.float32), None

    term = TerminalPolicy(Residual())
    obs = np.vstack([_obs(agent, 35.0), _obs(agent, 45.0)])
    a, _ = term.predict(obs)
    np.testing.assert_array_equal(a, [[0.0, 0.0], [0.5, 0.5]])


def test_the_episode_is_the_agents_until_the_hand_over():
    """beginner, 2 validation episodes, exact sensing: each is the agent's own, state for
    state, while the vehicle is farther than the hand-over distance from the goal (plus the
    0.75 m of one decision), and differs after it."""
    agent = load_controller(AGENT)
    cfg = TerminalConfig(distance_m=40.0, closeness=0.6)
    m_own, own = evaluate(agent, "beginner", 2, 5000)
    m_term, term = evaluate(TerminalPolicy(agent, cfg), "beginner", 2, 5000)
    for a, b in zip(own, term, strict=True):
        goal = a.waypoints[-1]
        far = np.linalg.norm(a.x[:, :3] - goal, axis=1) > cfg.distance_m + 1.0
        k = int(np.argmin(far))  # the first decision within reach of the hand-over
        assert 0 < k < len(a.x) - 1
        np.testing.assert_array_equal(a.x[:k], b.x[:k])
        assert not np.array_equal(a.x[-1], b.x[-1])  # the autopilot flew the end
    assert m_term["collision_rate"] == 0.0
    assert load_controller(AGENT, terminal=True).path == f"{AGENT} + terminal"


def test_a_frame_stacking_policy_is_read_on_its_newest_frame():
    agent = load_controller(AGENT)
    one = agent.meta["obs_names"]

    class Stacked:  # meta names three frames; predict is handed one, as Policy stacks itself
        env_config = agent.env_config
        meta = {**agent.meta, "obs_names": [f"{n}@-{k}" for k in (4, 2) for n in one] + one}
        frame_names = one

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros((len(obs), 2), dtype=np.float32), None

    term = TerminalPolicy(Stacked())
    assert term.handed_over(np.vstack([_obs(agent, 35.0), _obs(agent, 45.0)])).tolist() == [
        True, False]  # fmt: skip


def test_bad_rules_and_policies_are_refused():
    with pytest.raises(ValueError, match="distance_m must be finite and > 0"):
        TerminalConfig(distance_m=0.0)
    with pytest.raises(ValueError, match=r"closeness must be in \(0, 1\]"):
        TerminalConfig(closeness=1.5)
    with pytest.raises(ValueError, match="saturates at 50 m"):
        TerminalPolicy(load_controller(AGENT), TerminalConfig(distance_m=60.0))
    with pytest.raises(ValueError, match="observes the distance to the end"):
        TerminalPolicy(load_controller("agents/v0/lambda0.5"))
    with pytest.raises(ValueError, match="--terminal hands a policy's last metres"):
        load_controller("autopilot", terminal=True)
