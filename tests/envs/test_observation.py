"""observation.py and the env's observation (spec §6, sonar timing §4)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv3d.envs.gym_env import PathColav3dEnv
from auv3d.envs.observation import OBS_NAMES, STATE_NAMES, ObservationConfig
from auv3d.sensors.sonar import closeness, scan
from auv3d.sim import guidance as gd
from auv3d.sim.guidance import guidance
from auv3d.vehicle.rotations import Rzyx

SCALES = np.array([2.0, 0.3, 0.3, math.pi, math.pi, math.pi, 1.2, 0.4, 0.4])

AHEAD_TOML = """\
name = "ahead"
waypoints = [[0, 0, 0], [50, 0, 0], [100, 0, 0]]
[[obstacles]]
center = [20, 0, 0]
radius = 5.0
"""
UPPER_STARBOARD_TOML = """\
name = "upper_starboard"
waypoints = [[0, 0, 0], [50, 0, 0], [100, 0, 0]]
[[obstacles]]
center = [15, 8, -8]
radius = 3.0
"""


def write(tmp_path, text: str):
    f = tmp_path / "scenario.toml"
    f.write_text(text)
    return f


def expected_sonar(x: np.ndarray, scenario) -> np.ndarray:
    """The 64 pooled closeness values by NumPy: scan, closeness, zero-pad to 16 x 16, 2 x 2 max."""
    d = scan(x[:3], x[3:6], scenario.obstacle_centers, scenario.obstacle_radii)
    c = np.zeros((16, 16))
    c[:15, :15] = closeness(d, 25.0)
    return c.reshape(8, 2, 8, 2).max(axis=(1, 3)).ravel()


def test_names_and_sizes():
    assert len(STATE_NAMES) == 14 and len(OBS_NAMES) == 78
    assert OBS_NAMES[:3] == ("u_r", "v_r", "w_r") and OBS_NAMES[14] == "sonar_0_0"
    assert OBS_NAMES[-1] == "sonar_7_7"


@pytest.mark.parametrize("scenario", ["expert", "deadend", "test_path_current", "advanced"])
def test_observation_is_78_float32_in_unit_box(scenario):
    env = PathColav3dEnv(scenario, config={"episode": {"max_steps": 150}})
    obs, _ = env.reset(seed=2)
    acts = np.random.default_rng(1).uniform(-1, 1, (300, 2))
    acts[::20] = 5.0  # hard-over now and then
    for a in acts:
        assert obs.shape == (78,) and obs.dtype == np.float32
        assert np.all(obs >= -1.0) and np.all(obs <= 1.0) and np.isfinite(obs).all()
        obs, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            obs, _ = env.reset()
    assert env.observation_space.contains(obs)


def test_values_beyond_their_scale_are_clipped():
    env = PathColav3dEnv("beginner")
    env.reset(seed=0)
    env.core.sim.x[0, 6:12] = [5.0, -1.0, 1.0, 3.0, -1.0, 1.0]  # far beyond every scale
    obs, _, _, _, info = env.step(np.zeros(2))
    x = info["state"]
    beyond = np.abs(x[6:12]) > SCALES[[0, 1, 2, 6, 7, 8]]
    assert beyond.sum() >= 4  # u, v, w and p are still beyond their scales after the step
    idx = np.array([0, 1, 2, 6, 7, 8])[beyond]
    np.testing.assert_array_equal(obs[idx], np.sign(x[6:12][beyond]).astype(np.float32))


def test_state_entries_match_info_state():
    env = PathColav3dEnv("test_path_current")
    env.reset(seed=0)
    acts = np.random.default_rng(3).uniform(-1, 1, (80, 2))
    for a in acts:
        obs, _, _, _, info = env.step(a)
        x = info["state"]
        # u/2, v/0.3, w/0.3, phi/pi, theta/pi, psi/pi, p/1.2, q/0.4, r/0.4
        raw = np.concatenate([x[6:9], x[3:6], x[9:12]])
        np.testing.assert_array_equal(obs[:9], np.clip(raw / SCALES, -1, 1).astype(np.float32))
        # chi_err / pi, upsilon_err / pi against an independent guidance computation
        R = Rzyx(*x[3:6])
        v_n = R @ x[6:9] + info["current_ned"]
        g = guidance(env.core.scenarios[0].path, x[:3], v_n, u_guess=info["progress"])
        assert obs[9] == pytest.approx(g.chi_err / math.pi, abs=1e-6)
        assert obs[10] == pytest.approx(g.upsilon_err / math.pi, abs=1e-6)
        # current in the body frame, / 1 m/s
        np.testing.assert_allclose(obs[11:14], R.T @ info["current_ned"], atol=1e-6)
    assert np.abs(obs[11:14]).max() > 0.1  # the current is there


def test_chi_err_column_is_the_track_value():
    env = PathColav3dEnv("test_path")
    env.reset(seed=0)
    for _ in range(30):
        obs, *_ = env.step(np.array([0.8, -0.5]))
    track = env.core.sim.track[0]
    assert obs[9] == np.float32(track[gd.CHI_ERR] / math.pi)
    assert obs[10] == np.float32(track[gd.UPS_ERR] / math.pi)
    assert abs(obs[9]) > 0.01  # a rudder hard over leaves a course error


def test_observation_scales_come_from_the_config():
    a = PathColav3dEnv("test_path")
    b = PathColav3dEnv("test_path", config={"observation": {"u_max": 4.0, "r_max": 0.8}})
    a.reset(seed=0)
    b.reset(seed=0)
    for _ in range(30):
        oa, *_ = a.step(np.array([0.3, 0.0]))
        ob, *_ = b.step(np.array([0.3, 0.0]))
    assert ob[0] == pytest.approx(oa[0] / 2, rel=1e-6) and oa[0] > 0.3
    assert ob[8] == pytest.approx(oa[8] / 2, rel=1e-6) and abs(oa[8]) > 0.01
    with pytest.raises(ValueError, match="u_max"):
        ObservationConfig(u_max=0.0)


def test_first_observation_already_shows_the_sonar(tmp_path):
    env = PathColav3dEnv(write(tmp_path, AHEAD_TOML))
    obs, info = env.reset(seed=0)
    sonar = obs[14:].reshape(8, 8)
    # straight ahead: the sphere's surface at 15 m, closeness 1 - 15/25 = 0.4, in pooled (3, 3)
    assert sonar[3, 3] == pytest.approx(0.4, abs=1e-6)
    assert sonar.max() == sonar[3, 3]
    np.testing.assert_allclose(obs[14:], expected_sonar(info["state"], env.core.scenarios[0]),
                               atol=1e-7)  # fmt: skip
    assert sonar[0, 0] == 0.0 and sonar[7, 7] == 0.0  # the padded corner and the far edges


def test_sonar_layout_row_zero_up_column_zero_port(tmp_path):
    env = PathColav3dEnv(write(tmp_path, UPPER_STARBOARD_TOML))
    obs, _ = env.reset(seed=0)
    sonar = obs[14:].reshape(8, 8)
    rows, cols = np.nonzero(sonar)
    assert len(rows) > 0
    assert rows.max() < 4 and cols.min() >= 4  # above (row 0 up) and to starboard


@pytest.mark.parametrize("scenario", ["horizontal", "deadend"])
def test_sonar_empty_at_reset_beyond_range_then_seen(scenario):
    """At the start the nearest surface is > 25 m away (horizontal: 45 m; deadend: > 30 m);
    flying on, the first scan within range shows it."""
    env = PathColav3dEnv(scenario)
    obs, info = env.reset(seed=0)
    sc = env.core.scenarios[0]
    gap = np.min(np.linalg.norm(sc.obstacle_centers - info["state"][:3], axis=1)
                 - sc.obstacle_radii)  # fmt: skip
    assert gap > 25.0
    np.testing.assert_array_equal(obs[14:], 0.0)
    for k in range(1, 300):
        obs, _, terminated, _, info = env.step(np.zeros(2))
        if k % 10 == 0:
            np.testing.assert_allclose(obs[14:], expected_sonar(info["state"], sc), atol=1e-7)
            if obs[14:].max() > 0:
                break
    assert obs[14:].max() > 0 and not terminated


def test_sonar_is_held_between_scans(tmp_path):
    env = PathColav3dEnv(write(tmp_path, AHEAD_TOML))
    obs, _ = env.reset(seed=0)
    held = obs[14:].copy()
    changes = []
    for k in range(1, 31):
        obs, *_ = env.step(np.zeros(2))
        if k % 10 == 0:
            assert not np.array_equal(obs[14:], held)  # closer: a new image
            assert obs[14:].max() > held.max()
            changes.append(k)
            held = obs[14:].copy()
        else:
            np.testing.assert_array_equal(obs[14:], held)
        assert not np.array_equal(obs[:14], np.zeros(14))  # the states do move every step
    assert changes == [10, 20, 30]


def test_sonar_period_from_config(tmp_path):
    env = PathColav3dEnv(write(tmp_path, AHEAD_TOML), config={"sonar": {"update_period_steps": 3}})
    obs, _ = env.reset(seed=0)
    images = [obs[14:].copy()]
    for _ in range(9):
        obs, *_ = env.step(np.zeros(2))
        images.append(obs[14:].copy())
    changed = [k for k in range(1, 10) if not np.array_equal(images[k], images[k - 1])]
    assert changed == [3, 6, 9]
