"""Terminal guidance (analysis/terminal.py): who acts at each decision, and an episode that is
the agent's own until the hand-over and the autopilot's after it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv3d.analysis.evaluate import AutopilotPolicy, evaluate, load_controller
from auv3d.analysis.terminal import (
    RULES,
    TERMINAL,
    TerminalConfig,
    TerminalPolicy,
    terminal_rule,
)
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


# --------------------------------------------------------------------------------------------
# The time-to-contact gate: what approaches is the agent's, what stays (the seabed) is not
# --------------------------------------------------------------------------------------------


def _sonar_obs(policy, ranges_m, distance_m=35.0, cells=(27, 28, 35, 36)):
    """One observation per entry of `ranges_m`: the distance to the end and the given range
    [m] (None: nothing) in the sonar `cells`, nothing elsewhere."""
    names = policy.meta["obs_names"]
    sonar = [k for k, n in enumerate(names) if n.startswith("sonar_")]
    obs = np.zeros((len(ranges_m), len(names)), dtype=np.float32)
    obs[:, names.index("distance_to_end")] = distance_m / 50.0
    for i, d in enumerate(ranges_m):
        if d is not None:
            obs[i, [sonar[c] for c in cells]] = 1.0 - d / 25.0
    return obs


def _fly(term, ranges_m, **kw):
    """Who acts at each decision (True: the autopilot) on a stream whose sonar scans at 1 Hz,
    every other decision of 0.5 s: each range is held for two decisions."""
    taken = []
    for k, obs in enumerate(_sonar_obs(term.follower, [d for d in ranges_m for _ in (0, 1)], **kw)):
        term.predict(obs[None], episode_start=np.array([k == 0]))
        taken.append(bool(term.taken[0]))
    return taken[::2]  # one per scan (both decisions of a scan agree)


def test_time_to_contact_is_the_nearest_returns_range_over_its_closing_speed():
    agent = load_controller(AGENT)
    term = TerminalPolicy(agent, TerminalConfig(time_to_contact_s=6.0))
    assert term._lag == 2 and term._decision_s == 0.5  # 1 Hz sonar, 0.5 s decisions
    before, now = np.zeros((4, 64)), np.zeros((4, 64))
    before[0, 10], now[0, 10] = 1 - 20 / 25, 1 - 17 / 25  # 20 m -> 17 m in 1 s: 17 / 3 s
    before[1, 10] = now[1, 10] = 0.6  # still: never
    before[2, 10], now[2, 10] = 0.6, 0.5  # going away: never
    now[3, 11] = 0.9  # a return in a cell empty a scan before (clutter, or it came in): not read
    before[3, 10], now[3, 10] = 1 - 12 / 25, 1 - 11 / 25  # the nearest seen in both: 11 / 1 s
    np.testing.assert_allclose(term.time_to_contact(now, before), [17 / 3, np.inf, np.inf, 11.0])
    # the nearest now and the nearest before, over the cells seen in both
    before[0, 20], now[0, 20] = 1 - 18 / 25, 1 - 18 / 25
    np.testing.assert_allclose(term.time_to_contact(now[:1], before[:1]), [17 / 1])


def test_the_gate_hands_back_what_closes_fast_and_keeps_the_autopilot_over_the_seabed():
    agent = load_controller(AGENT)
    term = TerminalPolicy(agent, TerminalConfig(time_to_contact_s=6.0, confirm_scans=1))
    # a head-on mover closing at 2.5 m/s from 24 m: tau = d / 2.5 < 6 s from d < 15 m, while
    # the static 5 m gate would wait until 5 m
    closing = [24.0 - 2.5 * k for k in range(8)]  # 24, 21.5, ..., 6.5 m
    taken = _fly(term, closing)
    tau = [closing[k] / 2.5 if k else np.inf for k in range(8)]
    assert taken == [t >= 6.0 for t in tau] and not all(taken) and taken[0]
    # the seabed at a constant 10 m, and rising slowly (0.5 m/s from 12 m: tau >= 12 s): the
    # autopilot flies throughout
    assert all(_fly(term, [10.0] * 12))
    assert all(_fly(term, [12.0 - 0.5 * k for k in range(12)]))
    # without the gate (0), the fast approach stays the autopilot's down to 5 m
    assert all(_fly(TerminalPolicy(agent, TerminalConfig(time_to_contact_s=0.0)), closing))


def test_after_an_approach_the_agent_keeps_control_for_the_hold_and_a_new_episode_resets():
    agent = load_controller(AGENT)
    term = TerminalPolicy(agent, TerminalConfig(time_to_contact_s=6.0, hold_s=3.0, confirm_scans=1))
    # an approach (20 -> 12 m in 1 s), then clear: the agent holds 3 s (6 decisions) after the
    # last alarm, then the autopilot
    seq = [20.0, 20.0, 12.0, 12.0, None, None, None, None, None, None]
    taken = []
    for k, obs in enumerate(_sonar_obs(agent, [d for d in seq for _ in (0, 1)])):
        term.predict(obs[None], episode_start=np.array([k == 0]))
        taken.append(bool(term.taken[0]))
    # scan 2 (decisions 4, 5) alarms; the hold covers the 3 s after decision 5 (decisions 6
    # to 10), and the autopilot flies again from decision 11, 3 s after the last alarm
    assert taken == [True] * 4 + [False] * 7 + [True] * 9
    # a held stream that starts a new episode is the autopilot's at once (history reset too)
    term.predict(_sonar_obs(agent, [20.0]), episode_start=np.array([True]))
    term.predict(_sonar_obs(agent, [12.0]), episode_start=np.array([False]))
    assert not term.taken[0]
    term.predict(_sonar_obs(agent, [12.0]), episode_start=np.array([True]))
    assert term.taken[0]
    # streams are kept apart: an alarm in one leaves the other to the autopilot
    term.predict(_sonar_obs(agent, [20.0, 20.0]), episode_start=np.array([True, True]))
    term.predict(_sonar_obs(agent, [12.0, 20.0]), episode_start=np.array([False, False]))
    assert term.taken.tolist() == [False, True]


def test_the_default_gate_wants_two_periods_of_approach_in_a_row():
    """TERMINAL: tau < 10 s over the last 2 sonar periods. A one-scan jump (a transient, or
    clutter in a cell that returns) does not hand back; a steady approach does, one period
    after a single-period gate would."""
    agent = load_controller(AGENT)
    assert (TERMINAL.distance_m, TERMINAL.closeness) == (40.0, 0.8)
    assert (TERMINAL.time_to_contact_s, TERMINAL.confirm_scans, TERMINAL.hold_s) == (10, 2, 0)
    term = TerminalPolicy(agent)
    assert term.cfg is TERMINAL
    assert all(_fly(term, [20.0, 20.0, 12.0, 20.0, 20.0, 20.0]))
    # 2.3 m/s from 24 m (head_on: 0.8 m/s against ~1.5 m/s): tau < 10 s from d < 23 m
    closing = [24.0 - 2.3 * k for k in range(8)]
    one = _fly(TerminalPolicy(agent, TerminalConfig(confirm_scans=1)), closing)
    two = _fly(term, closing)
    assert one == [True, False, False, False, False, False, False, False]
    assert two == [True, True, False, False, False, False, False, False]
    # a seabed 8 m ahead that the vehicle closes at 0.5 m/s (tau 16 s): the autopilot flies
    assert all(_fly(term, [8.0 - 0.5 * k for k in range(6)]))


def test_bad_gate_settings_are_refused_in_one_line():
    for name in ("time_to_contact_s", "hold_s"):
        for bad in (-1.0, math.inf, math.nan, True, "6"):
            with pytest.raises(ValueError, match=f"terminal {name} must be a finite number") as e:
                TerminalConfig(**{name: bad})
            assert "\n" not in str(e.value)
    for bad in (0, 9, 1.5, True):
        with pytest.raises(ValueError, match="confirm_scans must be an integer in") as e:
            TerminalConfig(confirm_scans=bad)
        assert "\n" not in str(e.value)


def test_the_elevation_cap_limits_the_dive_from_above_the_path_and_nothing_near_it():
    agent = load_controller(AGENT)
    names, env = agent.meta["obs_names"], agent.env_config
    term = TerminalPolicy(agent, TerminalConfig(max_elevation_deg=20.0))
    obs = _obs(agent, 30.0, n=3)
    ups, e, h = (names.index(k) for k in ("upsilon_err", "e", "h"))
    scale = env.observation.track_error_scale
    obs[:, e] = 0.0
    h_m = np.array([-4.0, -0.1, 4.0])  # 4 m above the path, 0.1 m above, 4 m below
    obs[:, h] = h_m / scale
    # level flight along a level path: the elevation error is the LOS correction, no pitch rate
    obs[:, ups] = np.arctan(h_m / env.lookahead) / math.pi
    obs[:, names.index("q")] = 0.0
    view = term.autopilot_view(obs)
    # 4 m off: the 3 m lookahead's atan(4 / 3) = 53 deg correction becomes 20 deg
    corr = math.atan(4.0 / env.lookahead)
    lowered = (corr - math.radians(20.0)) / math.pi
    np.testing.assert_allclose(view[[0, 2], ups], obs[[0, 2], ups] + [lowered, -lowered], atol=1e-6)
    np.testing.assert_array_equal(view[1], obs[1].astype(np.float64))  # atan(0.1 / 3) < 20 deg
    others = np.ones(len(names), dtype=bool)
    others[ups] = False
    np.testing.assert_array_equal(view[:, others], obs[:, others].astype(np.float64))
    # where it acts, the autopilot flies the view: less nose-down elevator from above
    ref = AutopilotPolicy().for_env(env)
    ref.autopilot = LOSAutopilot(3, ref.autopilot.gains, env.h * env.action.repeat)
    start = np.ones(3, dtype=bool)
    a, _ = term.predict(obs, episode_start=start)
    assert term.taken.all()
    np.testing.assert_array_equal(a, ref.predict(view, episode_start=start)[0])
    plain, _ = ref.__class__().for_env(env).predict(obs, episode_start=start)
    assert a[0, 1] < plain[0, 1] and a[2, 1] > plain[2, 1]  # positive elevator: nose down
    # off by default: the autopilot reads the observation as it is
    np.testing.assert_array_equal(TerminalPolicy(agent).autopilot_view(obs), obs.astype(np.float64))


def test_the_elevation_cap_refuses_bad_angles_and_policies_without_track_errors():
    for bad in (-1.0, 90.0, math.nan, math.inf, True, "20"):
        with pytest.raises(ValueError, match="max_elevation_deg must be in") as e:
            TerminalConfig(max_elevation_deg=bad)
        assert "\n" not in str(e.value)
    agent = load_controller(AGENT)

    class NoTrackErrors:  # the shipped agent without e, h in its observation
        env_config = agent.env_config
        meta = {"obs_names": [n for n in agent.meta["obs_names"] if n not in ("e", "h")]}

        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros((len(obs), 2), np.float32), state

    with pytest.raises(ValueError, match="observes the track errors"):
        TerminalPolicy(NoTrackErrors(), TerminalConfig(max_elevation_deg=20.0))
    TerminalPolicy(NoTrackErrors())  # without the cap it needs no track errors


# --------------------------------------------------------------------------------------------
# The persistent rule: a close return counts where it shows in consecutive scans (clutter)
# --------------------------------------------------------------------------------------------


def test_the_persistent_rule_lets_one_scan_of_clutter_pass_and_not_what_stays():
    """A return 3 m off in one scan only (clutter lights one ray of one scan) hands the vehicle
    back to the agent under the default rule, not under ``persistent``; one that stays is the
    agent's under both, one sonar period later under ``persistent``. Without a history (a
    lone observation) the closeness gate reads the observation's own image."""
    agent = load_controller(AGENT)
    assert RULES["default"] is TERMINAL and RULES["persistent"].closeness_scans == 2
    assert terminal_rule("persistent") == TerminalConfig(closeness_scans=2)
    default, persistent = TerminalPolicy(agent), TerminalPolicy(agent, RULES["persistent"])
    assert (default.rule, persistent.rule) == ("default", "persistent")
    assert persistent.path == f"{AGENT} + terminal (persistent)"
    assert TerminalPolicy(agent, TerminalConfig(closeness=0.7)).rule == "custom"
    blip = [None, None, 3.0, None, None]  # one cell, one scan
    assert _fly(default, blip, cells=(20,)) == [True, True, False, True, True]
    assert all(_fly(persistent, blip, cells=(20,)))
    stays = [None, None, 3.0, 3.0, 3.0]
    assert _fly(default, stays, cells=(20,)) == [True, True, False, False, False]
    assert _fly(persistent, stays, cells=(20,)) == [True, True, True, False, False]
    # the same cell close in two scans, not another cell in the second: still clutter
    hop = _sonar_obs(agent, [None] * 4 + [3.0] * 2, cells=(20,))
    hop = np.vstack([hop, _sonar_obs(agent, [3.0] * 2, cells=(21,))])
    taken = []
    for k, obs in enumerate(hop):
        persistent.predict(obs[None], episode_start=np.array([k == 0]))
        taken.append(bool(persistent.taken[0]))
    assert all(taken)
    lone = _sonar_obs(agent, [3.0], cells=(20,))
    assert not persistent.handed_over(lone).any()
    with pytest.raises(ValueError, match="unknown terminal rule 'sticky'; choose from default"):
        terminal_rule("sticky")
    with pytest.raises(ValueError, match="closeness_scans must be an integer in"):
        TerminalConfig(closeness_scans=0)
