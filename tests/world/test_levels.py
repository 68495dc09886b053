"""scenarios.py: random training levels, the fixed test geometries and TOML scenario files (§8).

The level rules are checked over 200 seeds per level: obstacle counts, on-path placement,
radii, clearances and the obstacle-free first and last thirds (by dense sampling of the path,
independent of the generator's own closest-point test).
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

import auv3d
from auv3d.envs.gym_env import PathColav3dEnv
from auv3d.world.scenarios import (
    LEVELS,
    ScenarioConfig,
    ScenarioSource,
    deadend,
    horizontal,
    load_scenario_file,
    random_scenario,
    test_path_current,
    vertical,
)

N_SEEDS = 200
EXPECTED_COUNT = {"beginner": 0, "intermediate": 1, "proficient": 3, "advanced": 8, "expert": 8}
ON_PATH_COUNT = {"beginner": 0, "intermediate": 1, "proficient": 3, "advanced": 3, "expert": 3}


def _draw(level: str, n: int = N_SEEDS):
    return [random_scenario(level, np.random.default_rng(seed)) for seed in range(n)]


@pytest.fixture(scope="module")
def drawn():
    return {level: _draw(level) for level in LEVELS}


def _path_distance(path, c, lo: float, hi: float, step: float = 0.05) -> float:
    """Distance from c to the path points u in [lo, hi], sampled every `step` m."""
    us = np.linspace(lo, hi, max(2, int(math.ceil((hi - lo) / step)) + 1))
    return float(np.min(np.linalg.norm(path.position(us) - c, axis=1)))


# --------------------------------------------------------------------------------------------
# Random levels
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("level", LEVELS)
def test_obstacle_counts(level, drawn):
    for sc in drawn[level]:
        n = len(sc.obstacle_radii)
        assert sc.obstacle_centers.shape == (n, 3)
        assert n + sc.dropped_obstacles == EXPECTED_COUNT[level]
        assert sc.name == level
    # with the default numbers, (almost) everything fits
    placed = sum(len(sc.obstacle_radii) for sc in drawn[level])
    assert placed >= 0.95 * EXPECTED_COUNT[level] * N_SEEDS


@pytest.mark.parametrize("level", LEVELS[1:])
def test_radii_and_clearances(level, drawn):
    radii = np.concatenate([sc.obstacle_radii for sc in drawn[level]])
    assert radii.min() >= 4.0 and radii.max() <= 10.0
    assert radii.min() < 4.5 and radii.max() > 9.5  # drawn over the whole range
    for sc in drawn[level]:
        c, r = sc.obstacle_centers, sc.obstacle_radii
        end = sc.path.waypoints[-1]
        assert np.all(np.linalg.norm(c - end, axis=1) - r >= 5.0)
        for i in range(len(r)):
            for j in range(i):
                assert np.linalg.norm(c[i] - c[j]) - r[i] - r[j] >= 5.0


@pytest.mark.parametrize("level", LEVELS[1:])
def test_first_and_last_third_are_obstacle_free(level, drawn):
    for sc in drawn[level]:
        L = sc.path.length
        for c, r in zip(sc.obstacle_centers, sc.obstacle_radii, strict=True):
            assert _path_distance(sc.path, c, 0.0, L / 3) > r
            assert _path_distance(sc.path, c, 2 * L / 3, L) > r


@pytest.mark.parametrize("level", ["intermediate", "proficient", "advanced", "expert"])
def test_on_path_obstacles_are_centred_on_the_middle_third(level, drawn):
    for sc in drawn[level]:
        path, L = sc.path, sc.path.length
        on_path = 0
        for k, c in enumerate(sc.obstacle_centers):
            d = _path_distance(path, c, L / 3, 2 * L / 3, step=0.5)
            u = path.closest(c)
            exact = np.linalg.norm(path.position(u) - c)
            if exact < 1e-6:
                on_path += 1
                assert L / 3 - 1e-6 <= u <= 2 * L / 3 + 1e-6
            else:  # off-path (advanced): centre = path point + U(-(r+10), r+10) per axis
                assert k >= ON_PATH_COUNT[level] - sc.dropped_obstacles
                assert d <= math.sqrt(3) * (sc.obstacle_radii[k] + 10.0) + 0.5
        assert ON_PATH_COUNT[level] - sc.dropped_obstacles <= on_path <= ON_PATH_COUNT[level]
        # the first obstacle of every level with obstacles sits at the path's midpoint
        if sc.dropped_obstacles == 0 and len(sc.obstacle_radii):
            np.testing.assert_allclose(sc.obstacle_centers[0], path.position(L / 2), atol=1e-12)


def test_advanced_has_off_path_obstacles(drawn):
    off = 0
    for sc in drawn["advanced"]:
        for c in sc.obstacle_centers:
            off += np.linalg.norm(sc.path.position(sc.path.closest(c)) - c) > 1.0
    assert off > 3 * N_SEEDS  # most of the five per episode lie off the path


def test_expert_current_and_others_without(drawn):
    V0, alpha, beta = np.array([sc.current for sc in drawn["expert"]]).T
    assert V0.min() >= 0.5 and V0.max() <= 1.0
    assert np.all(np.abs(beta) <= math.pi / 4) and np.all(np.abs(alpha) <= math.pi)
    assert beta.min() < -math.pi / 8 and beta.max() > math.pi / 8  # spread over the range
    assert alpha.min() < -math.pi / 2 and alpha.max() > math.pi / 2
    assert V0.std() > 0.1
    for sc in drawn["expert"]:
        cp = sc.current_params
        assert cp is not None and (cp.mu, cp.V_min, cp.V_max) == (0.2, 0.5, 1.0)
    for level in LEVELS[:4]:
        assert all(sc.current == (0.0, 0.0, 0.0) and sc.current_params is None
                   for sc in drawn[level])  # fmt: skip


def test_random_path_and_start_state(drawn):
    starts = []
    for sc in drawn["beginner"]:
        wp = sc.path.waypoints
        assert wp.shape == (7, 3)
        np.testing.assert_array_equal(wp[0], 0.0)
        steps = np.diff(wp, axis=0)
        np.testing.assert_allclose(np.linalg.norm(steps, axis=1), 50.0)
        az = np.degrees(np.arctan2(steps[:, 1], steps[:, 0]))
        el = np.degrees(np.arctan2(-steps[:, 2], np.hypot(steps[:, 0], steps[:, 1])))
        assert np.all(np.abs(az) <= 45.0 + 1e-9) and np.all(np.abs(el) <= 45.0 + 1e-9)
        x0 = sc.x0
        chi_p, ups_p = sc.path.direction_angles(0.0)
        assert x0[3] == 0.0 and x0[4] == pytest.approx(ups_p) and x0[5] == pytest.approx(chi_p)
        np.testing.assert_array_equal(x0[6:], 0.0)
        starts.append(x0[:3])
    starts = np.array(starts)
    assert starts[:, 0].min() >= -10.0 and starts[:, 0].max() <= 0.0
    assert starts[:, 0].mean() == pytest.approx(-5.0, abs=0.6)  # -5 U(0, 2)
    assert 4.0 < starts[:, 1].std() < 6.0 and 4.0 < starts[:, 2].std() < 6.0  # 5 N(0, 1)


def test_same_seed_same_scenario_different_seed_different():
    a = random_scenario("expert", np.random.default_rng(9))
    b = random_scenario("expert", np.random.default_rng(9))
    c = random_scenario("expert", np.random.default_rng(10))
    np.testing.assert_array_equal(a.path.waypoints, b.path.waypoints)
    np.testing.assert_array_equal(a.obstacle_centers, b.obstacle_centers)
    assert a.current == b.current
    assert not np.array_equal(a.path.waypoints, c.path.waypoints)


@pytest.mark.parametrize("level", LEVELS[1:])
def test_generator_never_hangs_on_an_impossible_config(level):
    cfg = ScenarioConfig(end_clearance=1e6)  # no sphere can keep 1000 km from the end
    t0 = time.perf_counter()
    for seed in range(5):
        sc = random_scenario(level, np.random.default_rng(seed), cfg)
        assert len(sc.obstacle_radii) == 0
        assert sc.dropped_obstacles == EXPECTED_COUNT[level]
    assert time.perf_counter() - t0 < 10.0


@pytest.mark.parametrize("level", ["intermediate", "proficient"])
def test_huge_radii_drop_every_on_path_obstacle(level):
    """A 500-1000 m sphere centred on the path always reaches its first third."""
    cfg = ScenarioConfig(radius_min=500.0, radius_max=1000.0)
    t0 = time.perf_counter()
    for seed in range(5):
        sc = random_scenario(level, np.random.default_rng(seed), cfg)
        assert len(sc.obstacle_radii) == 0 and sc.dropped_obstacles == EXPECTED_COUNT[level]
    assert time.perf_counter() - t0 < 10.0


def test_impossible_config_in_an_env():
    cfg = {"scenario": {"end_clearance": 1e6}}
    env = PathColav3dEnv("advanced", config=cfg)
    obs, info = env.reset(seed=0)
    assert env.core.scenarios[0].dropped_obstacles == 8 and env.core.obstacles.n_spheres[0] == 0
    assert info["min_clearance"] == math.inf
    np.testing.assert_array_equal(obs[14:], 0.0)


def _candidate_draws(level: str, cfg: ScenarioConfig) -> tuple[int, object]:
    rng = np.random.default_rng(0)
    calls = []

    class Counting:  # a generator that counts the draws of obstacle candidates
        def __getattr__(self, name):
            return getattr(rng, name)

        def random(self, *args, **kwargs):  # one call of 5 uniforms per candidate
            calls.append(args)
            return rng.random(*args, **kwargs)

    sc = random_scenario(level, Counting(), cfg)
    return len(calls), sc


def test_max_tries_bounds_the_candidates_drawn():
    for tries in (1, 10):
        cfg = ScenarioConfig(end_clearance=1e6, max_tries=tries)
        n, sc = _candidate_draws("advanced", cfg)
        assert sc.dropped_obstacles == 8
        assert n == 8 * tries  # every obstacle tried exactly max_tries candidates


def test_unknown_level_raises():
    with pytest.raises(ValueError, match="unknown training level 'master'"):
        random_scenario("master", np.random.default_rng(0))


# --------------------------------------------------------------------------------------------
# Test scenarios
# --------------------------------------------------------------------------------------------


def test_horizontal_and_vertical_geometry():
    for sc, axis in ((horizontal(), 1), (vertical(), 2)):
        np.testing.assert_array_equal(sc.path.waypoints, [(0, 0, 0), (50, 0, 0), (100, 0, 0)])
        expected = np.zeros((7, 3))
        expected[:, 0] = 50.0
        expected[:, axis] = -30.0 + 10.0 * np.arange(7)
        np.testing.assert_array_equal(sc.obstacle_centers, expected)
        np.testing.assert_array_equal(sc.obstacle_radii, 5.0)
        np.testing.assert_array_equal(sc.x0, 0.0)  # origin, aligned with +x, at rest
        assert sc.current == (0.0, 0.0, 0.0)


def test_deadend_geometry():
    """Spec §8 (updated): 11 x 11 grid over [-90, 90] deg, poles once: 101 spheres of
    radius R * 18 deg / sqrt(2) on a half-shell of radius 25 m around (30, 0, 0)."""
    sc = deadend()
    R = 25.0
    ang = np.radians(np.linspace(-90.0, 90.0, 11))
    grid = np.array([(30 + R * math.cos(a) * math.cos(b), R * math.cos(a) * math.sin(b),
                      -R * math.sin(a)) for a in ang for b in ang])  # fmt: skip
    expected = np.unique(np.round(grid, 9), axis=0)
    assert sc.obstacle_centers.shape == (101, 3) and len(expected) == 101
    got = np.unique(np.round(sc.obstacle_centers, 9), axis=0)
    np.testing.assert_allclose(got, expected, atol=1e-9)
    np.testing.assert_allclose(sc.obstacle_radii, R * math.radians(18.0) / math.sqrt(2), rtol=1e-15)
    assert sc.obstacle_radii[0] == pytest.approx(5.554, abs=1e-3)
    np.testing.assert_array_equal(sc.path.waypoints, [(0, 0, 0), (50, 0, 0), (100, 0, 0)])
    # every centre is 25 m from (30, 0, 0), on the side away from the start; one on the path
    np.testing.assert_allclose(np.linalg.norm(sc.obstacle_centers - [30, 0, 0], axis=1), R)
    assert sc.obstacle_centers[:, 0].min() >= 30.0 - 1e-9
    assert np.min(np.linalg.norm(sc.obstacle_centers - [55, 0, 0], axis=1)) < 1e-9


def test_deadend_shell_is_closed():
    """No point of the half-shell surface is more than 1 m from an obstacle surface; in fact
    every point lies inside a sphere (a dense sample, 0.5 deg apart)."""
    sc = deadend()
    ang = np.radians(np.arange(-90.0, 90.0 + 1e-9, 0.5))
    A, B = np.meshgrid(ang, ang, indexing="ij")
    pts = np.stack([30 + 25 * np.cos(A) * np.cos(B), 25 * np.cos(A) * np.sin(B),
                    -25 * np.sin(A)], -1).reshape(-1, 3)  # fmt: skip
    d = np.linalg.norm(pts[:, None, :] - sc.obstacle_centers[None], axis=2) - sc.obstacle_radii
    worst = d.min(axis=1).max()
    assert worst < 1.0
    assert worst < 0.0  # inside: the old 10 x 10 grid of R delta / 2 spheres left 1.76 m gaps


def test_autopilot_collides_in_the_closed_deadend():
    """The autopilot ignores the sonar: in the closed dead end it must collide."""
    from auv3d.analysis.evaluate import AutopilotPolicy, evaluate

    m, _ = evaluate(AutopilotPolicy(), "deadend", 1, 0, record=False)
    assert m["collision_rate"] == 1.0 and m["success_rate"] == 0.0
    assert m["end_reasons"] == {"collision": 1}


def test_test_path_current_current():
    sc = test_path_current()
    assert sc.current == pytest.approx((0.75, math.pi / 4, math.pi / 6), abs=1e-15)
    assert sc.current_params is None  # constant
    env = PathColav3dEnv("test_path_current")
    _, info = env.reset(seed=0)
    a, b = math.pi / 4, math.pi / 6
    v = 0.75 * np.array([math.cos(a) * math.cos(b), math.sin(b), math.sin(a) * math.cos(b)])
    np.testing.assert_allclose(info["current_ned"], v, atol=1e-12)
    for _ in range(30):
        *_, info = env.step(np.zeros(2))
    np.testing.assert_allclose(info["current_ned"], v, atol=1e-12)  # stays constant


def test_fixed_scenarios_are_the_same_every_episode():
    env = PathColav3dEnv("deadend")
    o1, _ = env.reset(seed=0)
    o2, _ = env.reset(seed=1)
    np.testing.assert_array_equal(o1, o2)
    assert env.core.obstacles.n_spheres[0] == 101


# --------------------------------------------------------------------------------------------
# TOML scenario files
# --------------------------------------------------------------------------------------------

README_TOML = """\
name = "my_case"
waypoints = [[0,0,0],[50,0,0],[100,10,-5]]       # NED [m], at least 3
[start]
position = [1,2,3]
attitude_deg = [0,10,20]
velocity = [0.5,0,0,0,0,0]
[[obstacles]]
center = [50,0,0]
radius = 5.0
[[obstacles]]
center = [70,5,0]
radius = 3.0
[current]
speed = 0.75
alpha_deg = 45
beta_deg = 30
"""


def test_load_readme_shaped_file(tmp_path):
    f = tmp_path / "case.toml"
    f.write_text(README_TOML)
    sc = load_scenario_file(f)
    assert sc.name == "my_case"
    np.testing.assert_array_equal(sc.path.waypoints, [(0, 0, 0), (50, 0, 0), (100, 10, -5)])
    np.testing.assert_array_equal(sc.x0[:3], [1, 2, 3])
    np.testing.assert_allclose(sc.x0[3:6], np.radians([0, 10, 20]))
    np.testing.assert_array_equal(sc.x0[6:], [0.5, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(sc.obstacle_centers, [(50, 0, 0), (70, 5, 0)])
    np.testing.assert_array_equal(sc.obstacle_radii, [5.0, 3.0])
    assert sc.current == pytest.approx((0.75, math.pi / 4, math.pi / 6))
    assert sc.current_params is None


def test_minimal_file_defaults(tmp_path):
    f = tmp_path / "plain.toml"
    f.write_text("waypoints = [[0,0,0],[30,30,-10],[60,40,-20]]\n")
    sc = load_scenario_file(f)
    assert sc.name == "plain"  # the file's stem
    chi_p, ups_p = sc.path.direction_angles(0.0)
    np.testing.assert_array_equal(sc.x0[:3], 0.0)
    assert sc.x0[4] == pytest.approx(ups_p) and sc.x0[5] == pytest.approx(chi_p)
    assert sc.obstacle_radii.shape == (0,) and sc.obstacle_centers.shape == (0, 3)
    assert sc.current == (0.0, 0.0, 0.0) and sc.current_params is None


def test_gauss_markov_current_from_file(tmp_path):
    f = tmp_path / "gm.toml"
    f.write_text(
        "waypoints = [[0,0,0],[50,0,0],[100,0,0]]\n"
        "[current]\nvmin = 0.2\nvmax = 0.6\nmu = 0.3\nalpha_deg = 0\nbeta_deg = 90\n"
    )
    sc = load_scenario_file(f)
    cp = sc.current_params
    assert (cp.V_min, cp.V_max, cp.mu) == (0.2, 0.6, 0.3) and cp.sigma > 0
    assert sc.current[0] == pytest.approx(0.4)  # speed0 defaults to the middle
    env = PathColav3dEnv(f)
    _, info = env.reset(seed=0)
    speeds = []
    for _ in range(100):
        *_, info = env.step(np.zeros(2))
        v = info["current_ned"]
        speeds.append(np.linalg.norm(v))
        assert abs(v[0]) < 1e-12 and abs(v[2]) < 1e-12  # beta = 90 deg: towards east
    speeds = np.array(speeds)
    assert speeds.min() >= 0.2 - 1e-12 and speeds.max() <= 0.6 + 1e-12
    assert np.ptp(speeds) > 0.01  # it varies


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ("name = 'x'\n", "waypoints"),
        (
            "waypoints = [[0,0,0],[50,0,0],[100,0,0]]\n[[obstacles]]\ncenter = [50,0,0]\n"
            "radius = -1.0\n",
            "obstacles[0].radius",
        ),
        ("waypoints = [[0,0,0],[50,0,0],[100,0,0]]\ncolour = 'red'\n", "colour"),
        ("waypoints = [[0,0,0],[50,0,0],[100,0,0]]\n[start]\nspeed = 1\n", "start.speed"),
        (
            "waypoints = [[0,0,0],[50,0,0],[100,0,0]]\n[[obstacles]]\ncentre = [1,2,3]\n"
            "radius = 1\n",
            "obstacles[0].centre",
        ),
        ("waypoints = [[0,0,0],[50,0,0]]\n", "waypoints"),
        ("waypoints = [[0,0,0],[50,0,0],[100,0,0]]\n[start]\nposition = [1,2]\n", "start.position"),
        (
            "waypoints = [[0,0,0],[50,0,0],[100,0,0]]\n[current]\nspeed = 0.5\nvmax = 1.0\n",
            "current.vmax",
        ),
        ("waypoints = [[0,0,0],[50,0,0],[100,0,0]]\n[current]\nspeed = 'fast'\n", "current.speed"),
    ],
    ids=[
        "missing-waypoints",
        "negative-radius",
        "unknown-key",
        "unknown-start-key",
        "unknown-obstacle-key",
        "too-few-waypoints",
        "short-position",
        "speed-and-vmax",
        "non-numeric-speed",
    ],
)
def test_malformed_files_name_the_file_and_the_key(tmp_path, text, key):
    f = tmp_path / "bad_case.toml"
    f.write_text(text)
    with pytest.raises(ValueError) as err:
        load_scenario_file(f)
    msg = str(err.value)
    assert str(f) in msg and key in msg
    with pytest.raises(ValueError, match="bad_case.toml"):
        PathColav3dEnv(f)


def test_invalid_toml_names_the_file(tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text("waypoints = [[0,0,0],\nname = \n")
    with pytest.raises(ValueError, match=r"broken\.toml.*invalid TOML"):
        load_scenario_file(f)


def test_missing_file():
    with pytest.raises(FileNotFoundError, match="nowhere.toml"):
        load_scenario_file("/nonexistent/nowhere.toml")


def test_file_scenario_via_make_and_make_vec(tmp_path):
    f = tmp_path / "case.toml"
    f.write_text(README_TOML)
    for scenario in (f, str(f)):
        env = auv3d.make(scenario)
        obs, _ = env.reset(seed=0)
        assert env.unwrapped.core.scenario_name == "my_case"
        assert env.unwrapped.core.obstacles.n_spheres[0] == 2
        vec = auv3d.make_vec(2, scenario, seed=0)
        vobs = vec.reset()
        np.testing.assert_array_equal(vobs[0], obs)
        np.testing.assert_array_equal(vobs[1], obs)  # a fixed scenario: seeds do not matter
        assert vec.get_attr("scenario_name") == ["my_case", "my_case"]
    src = ScenarioSource(f)
    assert not src.is_random and src.max_obstacles == 2 and src.max_waypoints == 3
