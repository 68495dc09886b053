"""reward.py and the env's reward (spec §5): named terms, their sum, r_oa, the collision penalty."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv3d.envs.gym_env import PathColav3dEnv
from auv3d.envs.reward import REWARD_TERMS, RewardConfig, obstacle_reward
from auv3d.sensors.sonar import SonarConfig, scan, sector_weights
from auv3d.sim import guidance as gd

AHEAD_TOML = """\
name = "ahead"
waypoints = [[0, 0, 0], [50, 0, 0], [100, 0, 0]]
[[obstacles]]
center = [20, 0, 0]
radius = 5.0
[[obstacles]]
center = [18, 6, -3]
radius = 2.0
"""


def spec_sector_weights(eps_oa: float = 0.05) -> np.ndarray:
    """beta_ij = (1 - |theta_j| / 70 deg)(1 - |psi_i| / 70 deg) + eps_oa, written out."""
    angles = np.arange(-70.0, 71.0, 10.0)
    w = 1.0 - np.abs(angles) / 70.0
    return np.outer(w, w) + eps_oa


def spec_r_oa(dist: np.ndarray, d_max=25.0, gamma_c=12.5, eps_c=0.05, eps_oa=0.05) -> float:
    c = np.clip(1.0 - dist / d_max, 0.0, 1.0)
    beta = spec_sector_weights(eps_oa)
    return float(-np.sum(beta / (gamma_c * np.maximum((1.0 - c) ** 2, eps_c))) / np.sum(beta))


@pytest.fixture
def ahead_file(tmp_path):
    f = tmp_path / "ahead.toml"
    f.write_text(AHEAD_TOML)
    return f


# --------------------------------------------------------------------------------------------
# The reward is the sum of its named terms
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("scenario", "actions"),
    [
        ("horizontal", "zero"),
        ("deadend", "random"),
        ("expert", "random"),
        ("test_path_current", "random"),
        ("vertical", "random"),
    ],
)
def test_reward_is_the_sum_of_its_terms(scenario, actions):
    env = PathColav3dEnv(scenario, config={"episode": {"max_steps": 350}})
    _, info = env.reset(seed=1)
    assert set(info["reward_terms"]) == set(REWARD_TERMS)
    acts = np.random.default_rng(0).uniform(-1, 1, (350, 2))
    if actions == "zero":
        acts[:] = 0.0
    seen_terminal = False
    for k, a in enumerate(acts):
        _, r, terminated, truncated, info = env.step(a)
        terms = info["reward_terms"]
        assert tuple(terms) == REWARD_TERMS
        assert r == pytest.approx(sum(terms.values()), rel=1e-12, abs=1e-12), k
        assert all(v <= 0.0 for v in terms.values())
        seen_terminal |= terms["terminal"] != 0.0
        if terminated or truncated:
            break
    if scenario == "horizontal":  # zero actions fly into the sphere at (50, 0, 0)
        assert seen_terminal and info["collision"] and r < -1000.0


def test_terms_match_their_formulas_with_custom_weights():
    weights = {"c_chi": -1.5, "c_upsilon": -0.25, "c_phi": -2.0, "c_p": -3.0,
               "c_delta_r": -0.5, "c_delta_s": -0.7, "lambda_r": 0.3}  # fmt: skip
    env = PathColav3dEnv("test_path_current", config={"reward": weights})
    env.reset(seed=0)
    fin_max = math.radians(30.0)
    acts = np.random.default_rng(5).uniform(-1, 1, (60, 2))
    for a in acts:
        _, r, _, _, info = env.step(a)
        t, x = info["reward_terms"], info["state"]
        track = env.core.sim.track[0]
        fins = env.core.sim.fins[0]
        chi_err, ups_err = track[gd.CHI_ERR], track[gd.UPS_ERR]
        r_pf = -1.5 * (chi_err / math.pi) ** 2 - 0.25 * (ups_err / math.pi) ** 2
        assert t["path_following"] == pytest.approx(0.3 * r_pf, rel=1e-12, abs=1e-15)
        assert t["roll"] == pytest.approx(-2.0 * x[3] ** 2, rel=1e-12, abs=1e-15)
        assert t["roll_rate"] == pytest.approx(-3.0 * x[9] ** 2, rel=1e-12, abs=1e-15)
        assert t["rudder"] == pytest.approx(-0.5 * (fins[0] / fin_max) ** 2, rel=1e-12)
        assert t["elevator"] == pytest.approx(-0.7 * (fins[1] / fin_max) ** 2, rel=1e-12)
        # no obstacles: (1 - lambda) (-1 / gamma_c)
        assert t["obstacle_avoidance"] == pytest.approx(0.7 * -0.08, rel=1e-12)
        assert t["terminal"] == 0.0
    assert abs(x[3]) > 1e-4 and abs(fins[0]) > 1e-3  # the terms were not trivially zero


# --------------------------------------------------------------------------------------------
# r_oa
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("lambda_r", [0.1, 0.5, 0.9])
def test_obstacle_term_without_obstacles_is_minus_inverse_gamma(lambda_r):
    env = PathColav3dEnv("beginner", lambda_r=lambda_r)
    env.reset(seed=0)
    for _ in range(12):  # across a sonar update
        _, _, _, _, info = env.step(np.zeros(2))
        oa = info["reward_terms"]["obstacle_avoidance"]
        assert oa == pytest.approx((1.0 - lambda_r) * -0.08, rel=1e-12)


def test_sector_weights_match_the_spec_formula():
    np.testing.assert_allclose(sector_weights(SonarConfig(), 0.05), spec_sector_weights(),
                               atol=1e-15)  # fmt: skip
    assert sector_weights()[7, 7] == pytest.approx(1.05)
    assert sector_weights()[0, 3] == pytest.approx(0.05)


def test_obstacle_reward_against_numpy_formula():
    rng = np.random.default_rng(0)
    beta = sector_weights(SonarConfig(), 0.05)
    for _ in range(50):
        dist = rng.uniform(0.0, 30.0, (15, 15))
        dist[rng.random((15, 15)) < 0.3] = 25.0  # misses read the full range
        dist[0, 0] = 0.0  # inside: closeness 1, floored by eps_c
        got = obstacle_reward(dist, beta, float(beta.sum()), 25.0, 12.5, 0.05)
        assert got == pytest.approx(spec_r_oa(dist), rel=1e-12)
    # extremes: nothing seen, and closeness 1 on every ray (the eps_c floor)
    full = np.full((15, 15), 25.0)
    assert obstacle_reward(full, beta, float(beta.sum()), 25.0, 12.5, 0.05) == pytest.approx(-0.08)
    zero = np.zeros((15, 15))
    assert obstacle_reward(zero, beta, float(beta.sum()), 25.0, 12.5, 0.05) == pytest.approx(
        -1.0 / (12.5 * 0.05)
    )


def test_obstacle_term_in_the_env_against_numpy(ahead_file):
    lam = 0.5
    env = PathColav3dEnv(ahead_file, lambda_r=lam)
    _, info0 = env.reset(seed=0)
    sc = env.core.scenarios[0]
    x0 = info0["state"]
    dist0 = scan(x0[:3], x0[3:6], sc.obstacle_centers, sc.obstacle_radii)
    expected0 = spec_r_oa(dist0)
    assert expected0 < -0.09  # the obstacle 15 m ahead matters (-0.08 with nothing in view)
    states = []
    for k in range(1, 21):
        _, _, _, _, info = env.step(np.zeros(2))
        states.append(info["state"])
        oa = info["reward_terms"]["obstacle_avoidance"]
        if k < 10:  # held from the scan at reset
            assert oa == pytest.approx((1 - lam) * expected0, rel=1e-12)
        elif k == 10 or k == 20:  # a new scan at the state after the step
            x = info["state"]
            d = scan(x[:3], x[3:6], sc.obstacle_centers, sc.obstacle_radii)
            assert oa == pytest.approx((1 - lam) * spec_r_oa(d), rel=1e-12)
            held = oa
        else:
            assert oa == held
    assert held < (1 - lam) * expected0  # closer to the obstacle: a larger penalty


def test_lambda_one_makes_the_obstacle_term_zero(ahead_file):
    env = PathColav3dEnv(ahead_file, lambda_r=1.0)
    env.reset(seed=0)
    for _ in range(15):
        obs, r, _, _, info = env.step(np.array([0.2, -0.1]))
        assert info["reward_terms"]["obstacle_avoidance"] == 0.0
    assert obs[14:].max() > 0.3  # the obstacle is in view all the same
    env0 = PathColav3dEnv(ahead_file, lambda_r=0.0)
    env0.reset(seed=0)
    for _ in range(15):
        _, _, _, _, info = env0.step(np.array([0.2, -0.1]))
        assert info["reward_terms"]["path_following"] == 0.0
        assert info["reward_terms"]["obstacle_avoidance"] < -0.08


def test_reward_config_validation():
    with pytest.raises(ValueError, match="lambda_r"):
        RewardConfig(lambda_r=1.5)
    with pytest.raises(ValueError, match="c_phi"):
        RewardConfig(c_phi=0.5)
    with pytest.raises(ValueError, match="gamma_c"):
        RewardConfig(gamma_c=0.0)
    assert RewardConfig().gamma_c == 12.5 and RewardConfig().eps_c == 0.05


# --------------------------------------------------------------------------------------------
# Collision penalty
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("penalty", [-1000.0, -50.0])
def test_collision_pays_the_terminal_penalty_once(penalty):
    cfg = {"episode": {"collision_penalty": penalty}}
    env = PathColav3dEnv("horizontal", config=cfg)
    env.reset(seed=0)
    terminal = []
    for _ in range(400):
        _, r, terminated, truncated, info = env.step(np.zeros(2))
        terminal.append(info["reward_terms"]["terminal"])
        if terminated or truncated:
            break
    terminal = np.array(terminal)
    assert terminated and info["collision"]
    assert np.count_nonzero(terminal) == 1 and terminal[-1] == penalty
    assert r == pytest.approx(penalty + sum(v for k, v in info["reward_terms"].items()
                                            if k != "terminal"), rel=1e-12)  # fmt: skip


def test_penalty_paid_once_when_flying_on():
    cfg = {"episode": {"collision_terminates": False, "collision_penalty": -50.0}}
    env = PathColav3dEnv("horizontal", config=cfg)
    env.reset(seed=0)
    terminal, inside = [], 0
    for _ in range(500):
        _, _, terminated, truncated, info = env.step(np.zeros(2))
        terminal.append(info["reward_terms"]["terminal"])
        inside += info["min_clearance"] < 1.0
        if terminated or truncated:
            break
    assert inside > 5 and info["collision"]
    assert np.count_nonzero(terminal) == 1 and min(terminal) == -50.0


# --------------------------------------------------------------------------------------------
# reward.path_on_estimate (v1, sensor noise)
# --------------------------------------------------------------------------------------------


def _v1_env(noise: float, on_estimate: bool) -> PathColav3dEnv:
    cfg = {"action": {"repeat": 1}, "sensors": {"noise": noise},
           "reward": {"path_on_estimate": on_estimate}}  # fmt: skip
    return PathColav3dEnv("advanced", lambda_r=0.5, config=cfg, version="v1")


def _path_terms(track: np.ndarray) -> tuple[float, float]:
    """(path_following, cross_track) of the v1 preset at lambda_r 0.5 from a guidance row."""
    r_pf = -((track[gd.CHI_ERR] / math.pi) ** 2) - (track[gd.UPS_ERR] / math.pi) ** 2
    eps = math.hypot(track[gd.E], track[gd.H])
    return 0.5 * r_pf, 0.5 * -1.0 * (1.0 - math.exp(-eps / 3.0))


@pytest.mark.parametrize("on_estimate", [False, True])
def test_path_terms_read_the_estimate_only_when_asked(on_estimate):
    env = _v1_env(1.0, on_estimate)
    env.reset(seed=4)
    acts = np.random.default_rng(2).uniform(-1, 1, (400, 2))
    apart = 0
    for k, a in enumerate(acts):
        _, _, terminated, truncated, info = env.step(a)
        truth, est = env.core.sim.track[0], env.core.nav.track[0]
        want, other = (est, truth) if on_estimate else (truth, est)
        t = info["reward_terms"]
        pf, ct = _path_terms(want)
        assert t["path_following"] == pytest.approx(pf, rel=1e-12, abs=1e-15), k
        assert t["cross_track"] == pytest.approx(ct, rel=1e-12, abs=1e-15), k
        apart += abs(_path_terms(other)[1] - ct) > 1e-3
        assert not (terminated or truncated)
    assert apart > 100  # the estimate is off the truth: the two choices really differ


def test_path_on_estimate_changes_nothing_under_exact_sensing():
    runs = []
    for on in (False, True):
        env = _v1_env(0.0, on)
        env.reset(seed=7)
        acts = np.random.default_rng(3).uniform(-1, 1, (300, 2))
        runs.append([env.step(a)[1] for a in acts])
    assert runs[0] == runs[1]


def test_path_on_estimate_is_a_v1_option_and_a_bool():
    with pytest.raises(ValueError, match="reward.path_on_estimate: v1 options"):
        PathColav3dEnv("beginner", config={"reward": {"path_on_estimate": True}})
    with pytest.raises(ValueError, match="path_on_estimate must be true or false"):
        RewardConfig(path_on_estimate=1)
