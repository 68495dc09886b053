"""config.py: the EnvConfig tree, dict / TOML loading and errors that name the key and file."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

import auv3d
from auv3d.envs.config import ConfigError, EnvConfig, EpisodeConfig, from_dict, load_toml
from auv3d.envs.gym_env import PathColav3dEnv

CONFIG_TOML = """\
lookahead = 4.0
[reward]
lambda_r = 0.9
[episode]
collision_terminates = false
max_steps = 123
[sonar]
range_m = 30.0
"""
AHEAD_TOML = """\
name = "ahead"
waypoints = [[0, 0, 0], [50, 0, 0], [100, 0, 0]]
[[obstacles]]
center = [20, 0, 0]
radius = 5.0
"""


def test_defaults_are_the_spec_numbers():
    c = EnvConfig()
    assert (c.h, c.lookahead) == (0.1, 3.0)
    s = c.sonar
    assert (s.n_rows, s.n_cols, s.apex_deg, s.range_m, s.update_period_steps, s.pool) == (
        15, 15, 140.0, 25.0, 10, 2)  # fmt: skip
    r = c.reward
    assert (r.lambda_r, r.c_chi, r.c_upsilon, r.c_phi, r.c_p, r.c_delta_r, r.c_delta_s) == (
        0.5, -1.0, -1.0, -1.0, -1.0, -0.1, -0.1)  # fmt: skip
    assert (r.gamma_c, r.eps_c, r.eps_oa) == (12.5, 0.05, 0.05)
    e = c.episode
    assert (e.success_radius, e.end_of_path_margin, e.safety_radius) == (1.0, 0.5, 1.0)
    assert (e.reward_floor, e.max_steps, e.collision_terminates) == (-1000.0, 4000, True)
    sc = c.scenario
    assert (sc.n_waypoints, sc.segment_length, sc.radius_min, sc.radius_max) == (7, 50.0, 4.0, 10.0)
    assert (sc.obstacle_clearance, sc.end_clearance, sc.free_fraction) == (5.0, 5.0, 1 / 3)
    assert (c.current.mu, c.current.V_min, c.current.V_max) == (0.2, 0.5, 1.0)
    assert c.vehicle.m == 18.0 and c.vehicle.fin_max_deg == 30.0
    assert (c.speed.u_d, c.speed.K_p, c.speed.K_i) == (1.5, 2.0, 1.5)
    o = c.observation
    assert (o.u_max, o.v_max, o.w_max, o.p_max, o.q_max, o.r_max, o.V_c_max) == (
        2.0, 0.3, 0.3, 1.2, 0.4, 0.4, 1.0)  # fmt: skip


def test_config_is_frozen_and_replace_copies():
    c = EnvConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.h = 0.2
    d = c.replace(reward={"lambda_r": 0.1}, episode={"max_steps": 10})
    assert d.reward.lambda_r == 0.1 and d.episode.max_steps == 10
    assert d.reward.c_chi == -1.0 and d.episode.reward_floor == -1000.0  # the rest kept
    assert c.reward.lambda_r == 0.5 and c.episode.max_steps == 4000  # original untouched


def test_from_dict_fills_nested_sections():
    c = from_dict(EnvConfig, {"h": 0.05, "reward": {"lambda_r": 0.2},
                              "episode": {"collision_terminates": False}})  # fmt: skip
    assert c.h == 0.05 and c.reward.lambda_r == 0.2 and c.episode.collision_terminates is False
    assert isinstance(c.reward.lambda_r, float)
    assert from_dict(EnvConfig, {}) == EnvConfig()


@pytest.mark.parametrize(
    ("data", "key"),
    [
        ({"lamda": 0.5}, "lamda"),
        ({"reward": {"lambda": 0.5}}, "reward.lambda"),
        ({"episode": {"max_step": 10}}, "episode.max_step"),
        ({"vehicle": {"mass": 20.0}}, "vehicle.mass"),
    ],
)
def test_unknown_key_is_an_error_naming_it(data, key):
    with pytest.raises(ConfigError, match=r"unknown key " + re.escape(key) + r"\b"):
        from_dict(EnvConfig, data)


@pytest.mark.parametrize(
    ("data", "names"),
    [
        ({"reward": {"lambda_r": 1.5}}, ("reward", "lambda_r")),
        ({"scenario": {"radius_min": -1.0}}, ("scenario", "radius_min")),
        ({"episode": {"max_steps": 0}}, ("episode", "max_steps")),
        ({"h": 0.0}, ("h",)),
        ({"sonar": {"range_m": -5.0}}, ("sonar", "range_m")),
        ({"observation": {"u_max": 0.0}}, ("observation", "u_max")),
        ({"current": {"V_min": 2.0, "V_max": 1.0}}, ("current", "V_min")),
        ({"episode": {"reward_floor": 10.0}}, ("episode", "reward_floor")),
    ],
)
def test_out_of_range_value_is_an_error_naming_it(data, names):
    with pytest.raises(ConfigError) as err:
        from_dict(EnvConfig, data)
    for name in names:
        assert name in str(err.value)


@pytest.mark.parametrize(
    ("data", "key"),
    [
        ({"episode": {"max_steps": 1.5}}, "episode.max_steps"),
        ({"episode": {"max_steps": True}}, "episode.max_steps"),
        ({"episode": {"collision_terminates": 1}}, "episode.collision_terminates"),
        ({"reward": 5}, "reward"),
        ({"reward": {"lambda_r": "high"}}, "reward.lambda_r"),
    ],
)
def test_wrong_type_is_an_error_naming_it(data, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        from_dict(EnvConfig, data)


def test_config_error_is_a_value_error():
    assert issubclass(ConfigError, ValueError)
    with pytest.raises(ValueError):
        EpisodeConfig(max_steps=0)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [({"max_steps": 50.5}, "max_steps"), ({"collision_terminates": "no"}, "collision_terminates")],
)
def test_episode_config_built_directly_checks_types(kwargs, name):
    """Like `SonarConfig`, a wrong type given in code (not through a file) names the field.

    Fails today: `EpisodeConfig.__post_init__` checks ranges only, so the mistake surfaces later
    as a NumPy TypeError or a numba TypingError deep inside `AUVBatch` (see the report)."""
    with pytest.raises(ValueError, match=name):
        EpisodeConfig(**kwargs)


def test_from_toml(tmp_path):
    f = tmp_path / "cfg.toml"
    f.write_text(CONFIG_TOML)
    c = EnvConfig.from_toml(f)
    assert c.lookahead == 4.0 and c.reward.lambda_r == 0.9
    assert c.episode.collision_terminates is False and c.episode.max_steps == 123
    assert c.sonar.range_m == 30.0
    assert c == load_toml(EnvConfig, str(f))


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("[reward]\nlambda = 0.5\n", "reward.lambda"),
        ("[reward]\nlambda_r = 1.5\n", "lambda_r"),
        ("[scenario]\nradius_min = -1.0\n", "radius_min"),
        ("[episode]\nmax_steps = 0\n", "max_steps"),
        ("colour = 'red'\n", "colour"),
    ],
)
def test_toml_errors_name_the_file_and_the_key(tmp_path, text, key):
    f = tmp_path / "my_config.toml"
    f.write_text(text)
    with pytest.raises(ConfigError) as err:
        EnvConfig.from_toml(f)
    assert str(f) in str(err.value) and key in str(err.value)


def test_bad_toml_names_the_file(tmp_path):
    f = tmp_path / "broken_config.toml"
    f.write_text("[reward\nlambda_r = 0.5\n")
    with pytest.raises(ConfigError, match=r"broken_config\.toml.*invalid TOML"):
        EnvConfig.from_toml(f)
    with pytest.raises(ConfigError, match=r"missing\.toml"):
        EnvConfig.from_toml(tmp_path / "missing.toml")


def test_make_with_a_config_file(tmp_path):
    f = tmp_path / "cfg.toml"
    f.write_text(CONFIG_TOML)
    scen = tmp_path / "ahead.toml"
    scen.write_text(AHEAD_TOML)
    for config in (f, str(f)):
        env = auv3d.make(scen, config=config)
        cfg = env.unwrapped.config
        assert cfg.reward.lambda_r == 0.9 and cfg.episode.max_steps == 123
        obs, _ = env.reset(seed=0)
        # sonar range 30 m: the surface 15 m ahead reads 1 - 15/30
        assert obs[14:].reshape(8, 8)[3, 3] == pytest.approx(0.5, abs=1e-6)
        env = auv3d.make("beginner", config=config)
        env.reset(seed=0)
        for k in range(1, 124):
            _, _, terminated, truncated, _ = env.step(np.zeros(2))
            assert truncated == (k == 123)  # max_steps = 123 from the file
        assert not terminated
    vec = auv3d.make_vec(2, "beginner", seed=0, config=f)
    assert vec.config.reward.lambda_r == 0.9
    vec.reset()
    _, rew, _, _ = vec.step(np.zeros((2, 2)))
    assert vec.core.terms[0, 1] == pytest.approx(0.1 * -0.08)  # (1 - 0.9) r_oa


def test_config_object_dict_and_lambda_override():
    cfg = EnvConfig().replace(reward={"lambda_r": 0.9})
    assert PathColav3dEnv("beginner", config=cfg).config.reward.lambda_r == 0.9
    from_dict_env = PathColav3dEnv("beginner", config={"reward": {"lambda_r": 0.1}})
    assert from_dict_env.config.reward.lambda_r == 0.1
    env = PathColav3dEnv("beginner", lambda_r=0.3, config=cfg)
    assert env.config.reward.lambda_r == 0.3  # the argument wins
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(2))
    assert info["reward_terms"]["obstacle_avoidance"] == pytest.approx(0.7 * -0.08)
    with pytest.raises(ConfigError, match=r"reward\.lambda"):
        PathColav3dEnv("beginner", config={"reward": {"lambda": 0.1}})
    with pytest.raises(ConfigError, match="lambda_r"):
        PathColav3dEnv("beginner", lambda_r=2.0)


def test_config_reaches_the_simulation():
    """A few fields change what the env does, not only what it stores."""
    base = PathColav3dEnv("test_path")
    slow = PathColav3dEnv("test_path", config={"speed": {"u_d": 0.75}})
    for env in (base, slow):
        env.reset(seed=0)
        for _ in range(300):
            _, _, _, _, info = env.step(np.zeros(2))
        env.u_end = info["state"][6]
    assert base.u_end == pytest.approx(1.5, abs=0.1)
    assert slow.u_end == pytest.approx(0.75, abs=0.1)
    assert math.isfinite(slow.u_end)
