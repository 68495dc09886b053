"""envs/: the Gymnasium env (N = 1), the SB3 VecEnv and the batched core they share (spec §4-§7).

Rollouts are kept short (tens to a few hundred steps, well under a second each once numba's
cache is warm). Episode ends are forced with a small `episode.max_steps`, short TOML paths,
or scenarios whose geometry makes zero actions collide (`horizontal`: the sphere at (50, 0, 0)
is hit after about 310 steps).
"""

from __future__ import annotations

import math
import os
import pickle
import subprocess
import sys
import textwrap
import warnings

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.vec_env import VecEnv

import auv3d
from auv3d.control.autopilot import LOSAutopilot
from auv3d.envs.core import PARALLEL_MIN_ENVS, AUVBatch
from auv3d.envs.gym_env import PathColav3dEnv
from auv3d.envs.reward import REWARD_TERMS
from auv3d.envs.vec_env import AUVVecEnv
from auv3d.world.path import QPMIPath
from auv3d.world.scenarios import LEVELS, TESTS

ALL_SCENARIOS = LEVELS + TESTS
INFO_KEYS = {"success", "collision", "cross_track_error", "vertical_track_error", "progress",
             "min_clearance", "state", "reward_terms"}  # fmt: skip

STRAIGHT_TOML = """\
name = "straight40"
waypoints = [[0, 0, 0], [20, 0, 0], [40, 0, 0]]
"""
# A sphere whose surface passes 0.5 m below the straight path at x = 20: a vehicle that holds
# the path comes within the 1 m safety radius.
GRAZE_TOML = (
    STRAIGHT_TOML.replace("straight40", "graze")
    + """\
[[obstacles]]
center = [20, 0, 5.5]
radius = 5.0
"""
)
FULL_TOML = """\
name = "my_case"
waypoints = [[0, 0, 0], [50, 0, 0], [100, 10, -5]]
[start]
position = [0, 0, 0]
attitude_deg = [0, 0, 0]
[[obstacles]]
center = [50, 0, 0]
radius = 5.0
[current]
speed = 0.75
alpha_deg = 45
beta_deg = 30
"""


@pytest.fixture
def toml_file(tmp_path):
    def write(text: str, name: str = "scenario.toml"):
        path = tmp_path / name
        path.write_text(text)
        return path

    return write


def random_actions(n_steps: int, shape=(2,), seed: int = 1234) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (n_steps, *shape))


def fly_autopilot(env: PathColav3dEnv, max_steps: int = 2000, seed: int = 0):
    """Fly the LOS autopilot until the episode ends; returns (steps, last info, rewards)."""
    ap = LOSAutopilot(1)
    obs, info = env.reset(seed=seed)
    rewards = []
    for k in range(max_steps):
        s = info["state"]
        a = ap(np.array([obs[9] * math.pi]), np.array([obs[10] * math.pi]), np.array([s[11]]),
               np.array([s[10]]))[0]  # fmt: skip
        obs, r, terminated, truncated, info = env.step(a)
        rewards.append(r)
        if terminated or truncated:
            return k + 1, info, np.array(rewards), terminated, truncated
    raise AssertionError(f"episode did not end within {max_steps} steps")


# --------------------------------------------------------------------------------------------
# Checkers, registration
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("scenario", [*ALL_SCENARIOS, "toml"])
def test_gymnasium_and_sb3_checkers_pass_without_warnings(scenario, toml_file):
    if scenario == "toml":
        scenario = toml_file(FULL_TOML)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = auv3d.make(scenario)
        gym_check_env(env.unwrapped)
        sb3_check_env(auv3d.make(scenario), warn=True)
    assert env.unwrapped.observation_space.shape == (78,)
    assert env.unwrapped.action_space.shape == (2,)


def test_registered_id_makes_the_env():
    env = gym.make("auv3d/PathColav3d-v0", scenario="test_path", lambda_r=0.9)
    assert isinstance(env.unwrapped, PathColav3dEnv)
    assert env.unwrapped.config.reward.lambda_r == 0.9
    assert env.spec.id == auv3d.ENV_ID == "auv3d/PathColav3d-v0"
    obs, info = env.reset(seed=0)
    assert obs.shape == (78,) and obs.dtype == np.float32


def test_unknown_scenario_and_bad_arguments_raise():
    with pytest.raises(ValueError, match="unknown scenario 'nope'"):
        PathColav3dEnv("nope")
    with pytest.raises(ValueError, match="render_mode"):
        PathColav3dEnv("beginner", render_mode="human")
    with pytest.raises(ValueError, match="num_envs"):
        AUVVecEnv(0, "beginner")


# --------------------------------------------------------------------------------------------
# The batch equals N single envs; determinism
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("num_envs", "scenario", "max_steps"),
    [(3, "expert", 40), (PARALLEL_MIN_ENVS, "advanced", 30), (2, "horizontal", 4000)],
)
def test_vec_env_equals_single_envs_step_for_step(num_envs, scenario, max_steps):
    seed = 11
    n_steps = 330 if scenario == "horizontal" else 95
    config = {"episode": {"max_steps": max_steps}}
    vec = auv3d.make_vec(num_envs, scenario, seed=seed, config=config)
    singles = [PathColav3dEnv(scenario, config=config) for _ in range(num_envs)]
    assert vec.core._parallel == (num_envs >= PARALLEL_MIN_ENVS)
    obs_v = vec.reset()
    obs_s = np.stack([e.reset(seed=seed + i)[0] for i, e in enumerate(singles)])
    np.testing.assert_array_equal(obs_v, obs_s)
    # Random actions for the levels; zero actions on `horizontal` fly into the sphere ahead.
    acts = random_actions(n_steps, (num_envs, 2))
    if scenario == "horizontal":
        acts[:] = 0.0
    n_done = 0
    for t in range(n_steps):
        obs_v, rew_v, done_v, infos = vec.step(acts[t])
        for i, env in enumerate(singles):
            o, r, terminated, truncated, info = env.step(acts[t, i])
            assert rew_v[i] == np.float32(r), (t, i)
            assert done_v[i] == (terminated or truncated), (t, i)
            if done_v[i]:
                n_done += 1
                np.testing.assert_array_equal(infos[i]["terminal_observation"], o)
                assert infos[i]["TimeLimit.truncated"] == (truncated and not terminated)
                assert infos[i]["success"] == info["success"]
                assert infos[i]["collision"] == info["collision"]
                assert infos[i]["episode"]["l"] == info["episode"]["l"]
                assert infos[i]["episode"]["r"] == info["episode"]["r"]
                o, _ = env.reset()  # same generator, next episode
            else:
                assert infos[i] == {}
            np.testing.assert_array_equal(obs_v[i], o, err_msg=f"step {t}, env {i}")
    assert n_done >= num_envs  # every env went through at least one end and auto-reset


def test_vec_env_collision_end_matches_single_env():
    """The horizontal wall ends both by a collision; the batch reports it like the single env."""
    vec = auv3d.make_vec(1, "horizontal", seed=0)
    vec.reset()
    for _ in range(400):
        _, _, done, infos = vec.step(np.zeros((1, 2)))
        if done[0]:
            break
    info = infos[0]
    assert info["collision"] and not info["success"] and info["end_reason"] == "collision"
    assert info["TimeLimit.truncated"] is False
    assert info["reward_terms"]["terminal"] == -1000.0
    assert 300 < info["episode"]["l"] < 330


def _rollout(env: PathColav3dEnv, seed: int, n_steps: int = 120):
    obs, _ = env.reset(seed=seed)
    out = [obs.copy()]
    rewards = []
    for a in random_actions(n_steps):
        obs, r, terminated, truncated, _ = env.step(a)
        out.append(obs.copy())
        rewards.append(r)
        if terminated or truncated:
            obs, _ = env.reset()
            out.append(obs.copy())
    return np.stack(out), np.array(rewards)


def test_same_seed_same_rollout_bit_for_bit_different_seed_differs():
    cfg = {"episode": {"max_steps": 50}}
    o1, r1 = _rollout(PathColav3dEnv("expert", config=cfg), seed=5)
    o2, r2 = _rollout(PathColav3dEnv("expert", config=cfg), seed=5)
    assert o1.tobytes() == o2.tobytes() and r1.tobytes() == r2.tobytes()
    o3, r3 = _rollout(PathColav3dEnv("expert", config=cfg), seed=6)
    assert not np.array_equal(o1[0], o3[0])  # another start, path and current
    assert not np.array_equal(r1, r3)


def test_reset_without_seed_continues_the_stream():
    env = PathColav3dEnv("beginner")
    first, _ = env.reset(seed=3)
    second, _ = env.reset()
    again, _ = env.reset(seed=3)
    np.testing.assert_array_equal(first, again)
    assert not np.array_equal(first, second)


_THREADS_SCRIPT = textwrap.dedent(
    """
    import sys
    import numba
    import numpy as np
    from auv3d.envs.core import PARALLEL_MIN_ENVS, AUVBatch
    n = PARALLEL_MIN_ENVS
    core = AUVBatch(n, "expert", config=None)
    assert core._parallel
    for i in range(n):
        core.seed_env(i, 100 + i)
        core.reset_env(i)
    acts = np.random.default_rng(0).uniform(-1, 1, (60, n, 2))
    chunks = [core.obs.copy()]
    for a in acts:
        obs, rew, term, trunc = core.step(a)
        chunks += [obs.copy(), rew.copy()]
    sys.stdout.write(str(numba.get_num_threads()) + " ")
    sys.stdout.write(np.concatenate([c.ravel().astype(np.float64) for c in chunks]).tobytes().hex())
    """
)


def test_bit_identical_with_1_and_2_numba_threads():
    results = {}
    for threads in (1, 2):
        env = {**os.environ, "NUMBA_NUM_THREADS": str(threads)}
        proc = subprocess.run([sys.executable, "-c", _THREADS_SCRIPT], capture_output=True,
                              text=True, env=env, timeout=120, check=False)  # fmt: skip
        assert proc.returncode == 0, proc.stderr[-2000:]
        n, data = proc.stdout.split(" ")
        assert int(n) == threads
        results[threads] = data
    assert len(results[1]) > 1000
    assert results[1] == results[2]


# --------------------------------------------------------------------------------------------
# Episode rules (spec §7)
# --------------------------------------------------------------------------------------------


def test_success_at_the_end_of_a_short_path(toml_file):
    env = PathColav3dEnv(toml_file(STRAIGHT_TOML))
    n, info, rewards, terminated, truncated = fly_autopilot(env)
    assert terminated and not truncated
    assert info["success"] and info["is_success"] and not info["collision"]
    assert info["end_reason"] == "success"
    assert info["distance_to_end"] < 1.0
    assert info["episode"]["l"] == n
    assert info["episode"]["r"] == pytest.approx(rewards.sum(), rel=1e-12)
    # 40 m at about 1.5 m/s, from rest: roughly 27 s
    assert 220 < n < 320


def test_collision_terminates_by_default(toml_file):
    env = PathColav3dEnv(toml_file(GRAZE_TOML))
    n, info, rewards, terminated, truncated = fly_autopilot(env)
    assert terminated and not truncated
    assert info["collision"] and not info["success"] and info["end_reason"] == "collision"
    assert info["min_clearance"] < 1.0  # < safety radius from the surface
    # first step with clearance < 1 m
    assert info["episode_summary"]["min_clearance_m"] < 1.0
    assert rewards[-1] <= -1000.0 and (rewards[:-1] > -100).all()
    # the vehicle is near x = 20 m where the sphere comes closest to the path
    assert 15.0 < info["state"][0] < 20.0


def test_collision_detected_at_one_metre_from_the_surface():
    """Clearance is the distance to the nearest surface; < 1 m counts as a collision."""
    env = PathColav3dEnv("horizontal")
    env.reset(seed=0)
    for _ in range(400):
        _, _, terminated, _, info = env.step(np.zeros(2))
        p = info["state"][:3]
        centers = env.core.scenarios[0].obstacle_centers
        clearance = np.min(np.linalg.norm(centers - p, axis=1) - 5.0)
        assert info["min_clearance"] == pytest.approx(clearance, abs=1e-9)
        assert info["collision"] == (clearance < 1.0)
        if terminated:
            break
    assert info["collision"] and terminated


def test_collision_does_not_end_the_episode_when_configured(toml_file):
    """collision_terminates=False with the default penalty and floor: the episode goes on.

    Fails today: the -1000 penalty alone takes the return below the default -1000 floor, so
    the episode is truncated at the very step of the collision (see the report)."""
    cfg = {"episode": {"collision_terminates": False}}
    env = PathColav3dEnv(toml_file(GRAZE_TOML), config=cfg)
    n, info, rewards, terminated, truncated = fly_autopilot(env)
    first = int(np.argmax(rewards <= -1000.0))
    assert info["collision"] and not info["success"]
    assert n > first + 1, f"episode ended at the collision step ({info['end_reason']})"


def test_collision_without_termination_pays_once_and_forbids_success(toml_file):
    cfg = {"episode": {"collision_terminates": False, "reward_floor": -1e6}}
    env = PathColav3dEnv(toml_file(GRAZE_TOML), config=cfg)
    ap = LOSAutopilot(1)
    obs, info = env.reset(seed=0)
    terminal, collided_steps = [], 0
    for _ in range(1000):
        s = info["state"]
        a = ap(np.array([obs[9] * math.pi]), np.array([obs[10] * math.pi]), np.array([s[11]]),
               np.array([s[10]]))[0]  # fmt: skip
        obs, r, terminated, truncated, info = env.step(a)
        terminal.append(info["reward_terms"]["terminal"])
        collided_steps += info["min_clearance"] < 1.0
        if terminated or truncated:
            break
    terminal = np.array(terminal)
    assert collided_steps > 1  # inside the safety radius for several steps ...
    assert (terminal == -1000.0).sum() == 1  # ... but the penalty is paid once
    assert info["collision"] and terminated and not truncated
    # it reached the end of the path, within the success radius, and still no success
    assert info["end_reason"] == "end_of_path" and not info["success"]
    assert info["distance_to_end"] < 1.0


def test_time_limit_truncates():
    env = PathColav3dEnv("beginner", config={"episode": {"max_steps": 25}})
    env.reset(seed=0)
    for k in range(25):
        _, _, terminated, truncated, info = env.step(np.zeros(2))
        assert terminated is False
        assert truncated == (k == 24)
    assert info["end_reason"] == "time_limit" and info["episode"]["l"] == 25


def test_vec_env_time_limit_info():
    vec = auv3d.make_vec(2, "intermediate", seed=0, config={"episode": {"max_steps": 20}})
    first = vec.reset()
    for k in range(20):
        obs, rew, done, infos = vec.step(np.zeros((2, 2)))
        assert done.tolist() == [k == 19] * 2
    for i in range(2):
        info = infos[i]
        assert info["TimeLimit.truncated"] is True
        term_obs = info["terminal_observation"]
        assert term_obs.shape == (78,) and term_obs.dtype == np.float32
        assert not np.array_equal(term_obs, obs[i])  # obs[i] is the next episode's first
        assert info["end_reason"] == "time_limit"
        assert not np.array_equal(obs[i], first[i])  # a new random episode


def test_reward_floor_truncates_not_terminates():
    cfg = {"episode": {"reward_floor": -2.0}}
    env = PathColav3dEnv("beginner", config=cfg)
    env.reset(seed=0)
    total = 0.0
    for _ in range(200):
        _, r, terminated, truncated, info = env.step(np.ones(2))
        total += r
        if terminated or truncated:
            break
    assert truncated and not terminated
    assert info["end_reason"] == "reward_floor"
    assert total < -2.0 and total - r >= -2.0  # ended at the first step below the floor


def test_end_of_path_terminates(toml_file):
    """Off the path (5 m to starboard) the vehicle cannot succeed but the path still ends."""
    text = STRAIGHT_TOML + "[start]\nposition = [0, 5, 0]\n"
    env = PathColav3dEnv(toml_file(text))
    _, info = env.reset(seed=0)
    for _ in range(600):
        _, _, terminated, truncated, info = env.step(np.zeros(2))
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["end_reason"] == "end_of_path" and not info["success"]
    assert info["progress"] >= 40.0 - 0.5
    assert info["distance_to_end"] > 1.0


def _absurd_vehicle():
    return {"vehicle": {"X_u": 1e100}}  # "damping" that amplifies: RK4 overflows at once


@pytest.mark.parametrize("how", ["state", "parameters"])
def test_divergence_ends_the_episode_without_nan(how):
    config = _absurd_vehicle() if how == "parameters" else None
    env = PathColav3dEnv("intermediate", config=config)
    env.reset(seed=0)
    if how == "state":
        env.core.sim.x[0, 6] = 1e200  # surge speed far beyond anything physical
    obs, r, terminated, truncated, info = env.step(np.zeros(2))
    assert terminated and not truncated
    assert info["diverged"] and info["end_reason"] == "diverged" and not info["success"]
    assert np.isfinite(obs).all() and np.isfinite(r)
    assert r == -1000.0 and info["reward_terms"]["terminal"] == -1000.0
    assert np.isfinite(info["state"]).all() and info["state"].shape == (12,)
    assert sum(info["reward_terms"].values()) == r
    # the next episode starts cleanly
    obs, info = env.reset(seed=1)
    assert not info["diverged"] and np.isfinite(obs).all()


def test_vec_env_divergence_auto_resets():
    vec = auv3d.make_vec(2, "beginner", seed=0)
    vec.reset()
    vec.core.sim.x[1, 6] = 1e200
    obs, rew, done, infos = vec.step(np.zeros((2, 2)))
    assert done.tolist() == [False, True]
    assert infos[1]["diverged"] and infos[1]["TimeLimit.truncated"] is False
    assert np.isfinite(obs).all() and np.isfinite(rew).all()
    assert np.isfinite(vec.core.sim.x[1]).all() and vec.core.steps[1] == 0


# --------------------------------------------------------------------------------------------
# Bad input
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [[np.nan, 0.0], [0.0, np.inf], [-np.inf, 0.0]])
def test_non_finite_action_raises(bad):
    env = PathColav3dEnv("beginner")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(np.array(bad))
    vec = auv3d.make_vec(2, "beginner", seed=0)
    vec.reset()
    with pytest.raises(ValueError, match="NaN or inf"):
        vec.step(np.array([bad, [0.0, 0.0]]))


@pytest.mark.parametrize("shape", [(3,), (1, 2), (), (2, 1)])
def test_wrong_action_shape_raises(shape):
    env = PathColav3dEnv("beginner")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(shape))


def test_vec_wrong_action_shape_raises():
    vec = auv3d.make_vec(3, "beginner", seed=0)
    vec.reset()
    for shape in [(2, 2), (3,), (3, 3), (6,)]:
        with pytest.raises(ValueError, match="shape"):
            vec.step(np.zeros(shape))


def test_out_of_range_actions_are_clipped():
    a, b = PathColav3dEnv("horizontal"), PathColav3dEnv("horizontal")
    a.reset(seed=0)
    b.reset(seed=0)
    for k in range(40):
        sign = 1.0 if k % 20 < 10 else -1.0
        oa, ra, *_ = a.step(np.array([5.0, -7.0]) * sign)
        ob, rb, *_ = b.step(np.array([1.0, -1.0]) * sign)
        assert oa.tobytes() == ob.tobytes() and ra == rb
    # and the fins did move: it is not a no-op
    assert abs(a.core.sim.fins[0, 0]) > 0.1


# --------------------------------------------------------------------------------------------
# Pickling, rendering
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("dumps", [pickle.dumps, cloudpickle.dumps])
def test_gym_env_pickles_and_continues_identically(dumps):
    env = PathColav3dEnv("expert", config={"episode": {"max_steps": 30}})
    env.reset(seed=3)
    acts = random_actions(60)
    for a in acts[:15]:
        env.step(a)
    clone = pickle.loads(dumps(env))
    for a in acts[15:]:
        out1, out2 = env.step(a), clone.step(a)
        assert out1[0].tobytes() == out2[0].tobytes()
        assert out1[1:4] == out2[1:4]
        if out1[2] or out1[3]:
            np.testing.assert_array_equal(env.reset()[0], clone.reset()[0])


@pytest.mark.parametrize("dumps", [pickle.dumps, cloudpickle.dumps])
def test_vec_env_pickles_and_continues_identically(dumps):
    vec = auv3d.make_vec(3, "advanced", seed=8, config={"episode": {"max_steps": 25}})
    vec.reset()
    acts = random_actions(50, (3, 2))
    for a in acts[:10]:
        vec.step(a)
    clone = pickle.loads(dumps(vec))
    assert isinstance(clone, AUVVecEnv)
    for a in acts[10:]:
        o1, r1, d1, _ = vec.step(a)
        o2, r2, d2, _ = clone.step(a)
        assert o1.tobytes() == o2.tobytes()
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)


def test_qpmi_path_pickles():
    path = QPMIPath([(0, 0, 0), (50, 15, 5), (80, 5, -5), (120, 10, 0), (150, 0, 0)])
    clone = pickle.loads(pickle.dumps(path))
    us = np.linspace(0, path.length, 101)
    np.testing.assert_array_equal(clone.position(us), path.position(us))
    np.testing.assert_array_equal(clone.derivative(us), path.derivative(us))
    assert clone.length == path.length and clone.n == 5


def test_render_rgb_array():
    env = PathColav3dEnv("horizontal", render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.array([0.5, 0.0]))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.shape[0] > 100 and frame.shape[1] > 100
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 10  # not one flat colour
    assert PathColav3dEnv("beginner").render() is None  # no render mode, no frame


# --------------------------------------------------------------------------------------------
# VecEnv API
# --------------------------------------------------------------------------------------------


def test_vec_env_is_an_sb3_vec_env_with_spaces():
    vec = auv3d.make_vec(4, "beginner", seed=0)
    assert isinstance(vec, VecEnv) and vec.num_envs == 4
    assert vec.observation_space == gym.spaces.Box(-1.0, 1.0, (78,), np.float32)
    assert vec.action_space == gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    obs = vec.reset()
    assert obs.shape == (4, 78) and obs.dtype == np.float32
    obs, rew, done, infos = vec.step(np.zeros((4, 2)))
    assert obs.shape == (4, 78) and rew.shape == (4,) and done.shape == (4,)
    assert rew.dtype == np.float32 and done.dtype == bool and len(infos) == 4
    assert len(vec.reset_infos) == 4 and INFO_KEYS <= set(vec.reset_infos[0])


def test_vec_env_get_attr_env_method_env_is_wrapped():
    vec = auv3d.make_vec(3, "intermediate", seed=4)
    vec.reset()
    for _ in range(5):
        vec.step(np.zeros((3, 2)))
    assert vec.get_attr("scenario_name") == ["intermediate"] * 3
    assert vec.get_attr("scenario_name", indices=[1]) == ["intermediate"]
    cfgs = vec.get_attr("config")
    assert len(cfgs) == 3 and all(c is vec.config for c in cfgs)
    assert vec.get_attr("steps") == [5, 5, 5]
    assert vec.get_attr("render_mode") == [None, None, None]
    infos = vec.env_method("info", indices=[0, 2])
    assert len(infos) == 2 and all(i["step"] == 5 for i in infos)
    np.testing.assert_array_equal(infos[1]["state"], vec.core.sim.x[2])
    vec.env_method("reset_env", indices=[1])
    assert vec.get_attr("steps") == [5, 0, 5]
    assert vec.env_is_wrapped(gym.Wrapper) == [False, False, False]
    assert vec.env_is_wrapped(gym.Wrapper, indices=[2]) == [False]
    with pytest.raises(AttributeError):
        vec.set_attr("config", None)


def test_vec_env_seed_then_reset_seeds_env_i_with_s_plus_i():
    vec = auv3d.make_vec(3, "advanced")
    seeds = vec.seed(21)
    assert list(seeds) == [21, 22, 23]
    obs = vec.reset()
    for i in range(3):
        single, _ = PathColav3dEnv("advanced").reset(seed=21 + i)
        np.testing.assert_array_equal(obs[i], single)
    # the constructor's seed does the same
    np.testing.assert_array_equal(auv3d.make_vec(3, "advanced", seed=21).reset(), obs)
    # a later reset without seed() draws new episodes
    assert not np.array_equal(vec.reset(), obs)


def test_vec_env_episode_info_of_finished_envs():
    vec = auv3d.make_vec(2, "proficient", seed=2, config={"episode": {"max_steps": 30}})
    vec.reset()
    returns = np.zeros(2)
    acts = random_actions(30, (2, 2))
    for k, a in enumerate(acts):
        obs, rew, done, infos = vec.step(a)
        returns += rew.astype(np.float64)
        if k < 29:
            assert not done.any() and infos == [{}, {}]
    assert done.all()
    for i, info in enumerate(infos):
        assert INFO_KEYS <= set(info)
        ep = info["episode"]
        assert set(ep) == {"r", "l", "t"}
        assert ep["l"] == 30 and ep["t"] >= 0.0
        assert ep["r"] == pytest.approx(returns[i], rel=1e-5)
        assert info["is_success"] is False and info["success"] is False
        summary = info["episode_summary"]
        assert summary["scenario"] == "proficient" and summary["steps"] == 30
        assert summary["return"] == ep["r"]
        assert summary["time_s"] == pytest.approx(3.0)
        assert 0.0 < summary["progress_fraction"] < 0.1
        assert info["state"].shape == (12,)
        assert set(info["reward_terms"]) == set(REWARD_TERMS)
        assert isinstance(info["cross_track_error"], float)


def test_vec_env_info_every_step():
    vec = auv3d.make_vec(2, "beginner", seed=0, info_every_step=True)
    vec.reset()
    _, rew, _, infos = vec.step(np.zeros((2, 2)))
    for i in range(2):
        assert INFO_KEYS <= set(infos[i]) and infos[i]["step"] == 1
        assert sum(infos[i]["reward_terms"].values()) == pytest.approx(float(rew[i]), rel=1e-6)


def test_info_keys_and_values_of_the_single_env():
    env = PathColav3dEnv("test_path")
    obs, info = env.reset(seed=0)
    assert INFO_KEYS <= set(info)
    assert info["progress"] == 0.0 and info["cross_track_error"] == pytest.approx(0.0, abs=1e-9)
    assert info["min_clearance"] == math.inf  # no obstacles
    for _ in range(50):
        obs, r, terminated, truncated, info = env.step(np.array([0.3, 0.0]))
    state = info["state"]
    assert state.shape == (12,)
    np.testing.assert_array_equal(state, env.core.sim.x[0])
    assert info["progress"] > 3.0  # moving along the path
    assert info["step"] == 50
    assert "episode" not in info  # summaries only at the end
    # a positive rudder yaws to port: negative yaw rate and the vehicle left of the path
    assert state[11] < 0 and info["cross_track_error"] < 0


def test_core_without_gymnasium_interface():
    core = AUVBatch(2, "beginner")
    core.seed_env(0, 1)
    core.seed_env(1, 1)
    core.reset_env(0)
    core.reset_env(1)
    np.testing.assert_array_equal(core.obs[0], core.obs[1])
    obs, rew, term, trunc = core.step(np.zeros((2, 2)))
    assert obs.shape == (2, 78) and rew.shape == (2,) and not term.any() and not trunc.any()
    np.testing.assert_array_equal(obs[0], obs[1])


def test_ppo_learns_a_few_steps_on_the_vec_env():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    vec = VecMonitor(auv3d.make_vec(2, "intermediate", seed=0,
                                    config={"episode": {"max_steps": 32}}))  # fmt: skip
    model = PPO("MlpPolicy", vec, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)
    assert model.num_timesteps == 256
    assert len(model.ep_info_buffer) >= 8  # episodes of 32 steps were reported
    assert all(ep["l"] == 32 for ep in model.ep_info_buffer)


# --------------------------------------------------------------------------------------------
# Call order and reset options, enforced by the raw class (not only gym.make's wrapper)
# --------------------------------------------------------------------------------------------


def test_step_before_reset_is_refused_by_the_raw_class():
    env = PathColav3dEnv("beginner")
    with pytest.raises(gym.error.ResetNeeded, match=r"before reset\(\)"):
        env.step(np.zeros(2))
    env.reset(seed=0)
    assert env.step(np.zeros(2))[0].shape == (env.core.obs_dim,)


def test_step_after_the_episode_ended_is_refused_until_reset():
    env = PathColav3dEnv("beginner", config={"episode": {"max_steps": 5}})
    env.reset(seed=0)
    ends = [env.step(np.zeros(2))[3] for _ in range(5)]
    assert ends == [False] * 4 + [True]  # truncated at the time limit
    with pytest.raises(gym.error.ResetNeeded, match="episode has ended"):
        env.step(np.zeros(2))
    env.reset(seed=1)
    assert not env.step(np.zeros(2))[3]


def test_unknown_reset_options_are_refused_with_the_valid_keys():
    env = PathColav3dEnv("beginner")
    with pytest.raises(ValueError, match="unknown reset option.* bogus; valid keys: none"):
        env.reset(seed=0, options={"bogus": 1})
    for ok in (None, {}):  # no options is fine
        assert env.reset(seed=0, options=ok)[0].shape == (env.core.obs_dim,)


# --------------------------------------------------------------------------------------------
# Capped cylinders through the env (geometry itself: tests/world/test_obstacles.py)
# --------------------------------------------------------------------------------------------

# A vertical pillar r 3 m, 20 m tall, centred 15 m dead ahead of the start on a straight path
PILLAR_TOML = (
    STRAIGHT_TOML.replace("straight40", "pillar")
    + """\
[[obstacles]]
kind = "cylinder"
center = [15, 0, 0]
radius = 3
length = 20
"""
)


def test_cylinder_dead_ahead_reads_closeness_at_reset(toml_file):
    """The centre ray meets the pillar's side 15 - 3 = 12 m ahead: closeness 1 - 12/25 = 0.52,
    the largest of the pooled cell it falls in (the neighbouring rays meet it further away)."""
    env = auv3d.make(scenario=toml_file(PILLAR_TOML))
    obs, info = env.reset(seed=0)
    sonar = obs[14:78].reshape(8, 8)
    assert sonar[3, 3] == pytest.approx(1 - 12 / 25, abs=1e-6)  # float32 observation
    assert sonar[3, 3] == sonar.max()
    core = env.unwrapped.core
    assert core.dist[0, 7, 7] == pytest.approx(12.0, abs=1e-12)
    assert info["min_clearance"] == pytest.approx(12.0, abs=1e-12)
    # The batched core, several environments at once, reads the same
    batch = AUVBatch(3, toml_file(PILLAR_TOML))
    for i in range(3):
        batch.seed_env(i, i)
        batch.reset_env(i)
    np.testing.assert_allclose(batch.dist[:, 7, 7], 12.0, atol=1e-12)
    assert list(batch.obstacles.n_cylinders) == [1, 1, 1]


def test_collision_with_a_cylinder(toml_file):
    """Flying the path into the pillar: clearance is the distance to its side, and the episode
    ends in a collision 1 m before it (the side is at x = 12 m on the path)."""
    env = PathColav3dEnv(toml_file(PILLAR_TOML))
    obs, info = env.reset(seed=0)
    for _ in range(400):
        obs, _, terminated, truncated, info = env.step(np.zeros(2))
        x, y, z = info["state"][:3]
        assert abs(z) < 10.0  # within the pillar's height: the side is the nearest surface
        assert info["min_clearance"] == pytest.approx(math.hypot(x - 15.0, y) - 3.0, abs=1e-9)
        if terminated or truncated:
            break
    assert terminated and info["collision"] and info["end_reason"] == "collision"
    assert 10.0 < info["state"][0] < 11.5 and info["min_clearance"] < 1.0


# --------------------------------------------------------------------------------------------
# Misuse (issue 21): one clear ValueError, never a bare TypeError or a silent coercion
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("n", [True, False, 0, -3, 2.0, "4", None, 2**40])
def test_bad_env_counts_are_one_clear_error(n):
    """Case 5: make_vec(True) raised a bare "TypeError: an integer is required"."""
    with pytest.raises(ValueError, match=r"num_envs must be an integer in \[1, 131,072\]"):
        auv3d.make_vec(n)


@pytest.mark.parametrize(
    "action",
    [np.array([1 + 1j, 0]), np.array(["1", "0"]), np.array([True, False]), np.array([0.1, None])],
)
def test_single_env_refuses_non_real_actions_like_the_vec_env(action):
    """Case 12: the imaginary part was dropped silently (the VecEnv refused it)."""
    env = PathColav3dEnv("beginner")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be real numbers, got dtype"):
        env.step(action)
    vec = auv3d.make_vec(1, "beginner", seed=0)
    vec.reset()
    with pytest.raises(ValueError, match="actions must be real numbers"):
        vec.step(action[None, :])


@pytest.mark.parametrize("config", [3, [1], 2.5])
def test_a_config_of_the_wrong_type_is_one_clear_error(config):
    with pytest.raises(ValueError, match="config must be an EnvConfig, a dict of changes or a "
                       "TOML file, got"):  # fmt: skip
        PathColav3dEnv("beginner", config=config)


@pytest.mark.parametrize("h", [1e-300, 1e-4])
def test_a_step_too_small_to_mean_anything_is_refused(h):
    """h = 1e-300 raised OverflowError (the sonar period in steps)."""
    with pytest.raises(ValueError, match=r"h must be in \[0.001, 0.2\] s"):
        auv3d.EnvConfig(h=h)
