"""scenarios.py: the fixed test scenarios and start states (spec §8)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from auv3d.common.config import dump_toml
from auv3d.vehicle.current import CurrentParams
from auv3d.world.path import QPMIPath
from auv3d.world.scenarios import (
    LEVELS,
    TESTS,
    Scenario,
    ScenarioSource,
    load_scenario_file,
    random_scenario,
    scenario_to_dict,
    start_state,
)
from auv3d.world.scenarios import test_path as make_test_path

PILLARS = Path(__file__).parents[2] / "scenarios" / "heldout" / "pillars.toml"
STRAIGHT = "waypoints = [[0,0,0],[50,0,0],[100,0,0]]\n"


def test_test_path_waypoints_and_start():
    sc = make_test_path()
    np.testing.assert_array_equal(
        sc.path.waypoints, [(0, 0, 0), (50, 15, 5), (80, 5, -5), (120, 10, 0), (150, 0, 0)]
    )
    assert sc.current == (0.0, 0.0, 0.0) and sc.current_params is None
    assert sc.obstacle_centers.shape == (0, 3) and sc.obstacle_radii.shape == (0,)
    np.testing.assert_array_equal(sc.x0[:3], 0.0)
    np.testing.assert_array_equal(sc.x0[6:], 0.0)  # at rest


def test_start_state_aligned_with_path():
    path = QPMIPath([(0, 0, 0), (30, 30, -10), (60, 40, -20)])
    x0 = start_state(path, position=[-5.0, 2.0, 1.0])
    chi_p, ups_p = path.direction_angles(0.0)
    np.testing.assert_array_equal(x0[:3], [-5.0, 2.0, 1.0])
    assert x0[3] == 0.0 and x0[4] == pytest.approx(ups_p) and x0[5] == pytest.approx(chi_p)
    assert ups_p > 0 and 0 < chi_p < math.pi / 2  # climbing towards north-east
    # The body x axis points along the path tangent
    t = path.derivative(0.0)
    nose = np.array([math.cos(x0[5]) * math.cos(x0[4]), math.sin(x0[5]) * math.cos(x0[4]),
                     -math.sin(x0[4])])  # fmt: skip
    np.testing.assert_allclose(nose, t / np.linalg.norm(t), atol=1e-12)


# --------------------------------------------------------------------------------------------
# Scenario files with cylinders; writing scenario files
# --------------------------------------------------------------------------------------------


def test_cylinders_from_a_file_default_axis_vertical(tmp_path):
    f = tmp_path / "mixed.toml"
    f.write_text(
        STRAIGHT
        + "[[obstacles]]\ncenter = [50, 0, 0]\nradius = 5\n"  # no kind: a sphere
        + "[[obstacles]]\nkind = 'cylinder'\ncenter = [30, 1, 2]\nradius = 2\nlength = 8\n"
        + "[[obstacles]]\nkind = 'cylinder'\ncenter = [70, 0, 0]\nradius = 1\nlength = 4\n"
        + "axis = [3, 4, 0]\n"
    )
    sc = load_scenario_file(f)
    np.testing.assert_array_equal(sc.obstacle_centers, [[50, 0, 0]])
    np.testing.assert_array_equal(sc.obstacle_radii, [5.0])
    cyl = sc.cylinders
    np.testing.assert_array_equal(cyl.center, [[30, 1, 2], [70, 0, 0]])
    np.testing.assert_allclose(cyl.axis, [[0, 0, 1], [0.6, 0.8, 0]], rtol=1e-15)
    np.testing.assert_array_equal(cyl.radius, [2.0, 1.0])
    np.testing.assert_array_equal(cyl.length, [8.0, 4.0])
    assert ScenarioSource(f).max_cylinders == 2 and ScenarioSource(f).max_obstacles == 1


def test_the_pillars_heldout_file_loads():
    sc = load_scenario_file(PILLARS)
    assert sc.name == "pillars" and sc.cylinders.count == 4 and len(sc.obstacle_radii) == 0
    np.testing.assert_allclose(np.linalg.norm(sc.cylinders.axis, axis=1), 1.0, rtol=1e-15)


def test_random_levels_and_named_tests_have_no_cylinders():
    rng = np.random.default_rng(0)
    for level in LEVELS:
        assert random_scenario(level, rng).cylinders.count == 0
        assert ScenarioSource(level).max_cylinders == 0
    for name in TESTS:  # every named test is reachable by its name
        assert ScenarioSource(name).sample(rng).cylinders.count == 0


def _assert_same_scenario(a: Scenario, b: Scenario) -> None:
    assert a.name == b.name
    np.testing.assert_array_equal(a.path.waypoints, b.path.waypoints)
    np.testing.assert_allclose(a.x0, b.x0, rtol=1e-15, atol=1e-15)
    np.testing.assert_array_equal(a.obstacle_centers, b.obstacle_centers)
    np.testing.assert_array_equal(a.obstacle_radii, b.obstacle_radii)
    for x, y in zip(a.cylinders, b.cylinders, strict=True):  # axes: renormalised, 1 ulp
        np.testing.assert_allclose(x, y, rtol=1e-15, atol=1e-16)
    np.testing.assert_allclose(a.current, b.current, rtol=1e-15, atol=1e-15)
    assert a.current_params == b.current_params


@pytest.mark.parametrize("which", ["pillars", "deadend", "test_path_current", "expert", "gm"])
def test_scenario_file_round_trip(tmp_path, which):
    """scenario_to_dict -> dump_toml -> load_scenario_file gives the scenario back."""
    if which == "pillars":
        sc = load_scenario_file(PILLARS)
    elif which == "expert":
        sc = random_scenario("expert", np.random.default_rng(5))
    elif which == "gm":
        base = load_scenario_file(PILLARS)
        x0 = base.x0.copy()
        x0[3:] = [0.1, -0.2, 0.3, 0.5, 0.01, -0.02, 0.001, 0.002, 0.003]
        sc = Scenario("gm", base.path, x0, np.array([[60.0, 5, 5]]), np.array([4.0]),
                      (0.7, 0.3, -0.4), CurrentParams(mu=0.3, V_min=0.5, V_max=0.9, sigma=0.05),
                      cylinders=base.cylinders)  # fmt: skip
    else:
        sc = ScenarioSource(which).sample(np.random.default_rng(0))
    f = tmp_path / "written.toml"
    f.write_text(dump_toml(scenario_to_dict(sc)))
    _assert_same_scenario(sc, load_scenario_file(f))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[[obstacles]]\nkind = 'cone'\ncenter = [1, 2, 3]\nradius = 1\n",
         "obstacles[0].kind must be one of sphere, cylinder, got 'cone'"),
        ("[[obstacles]]\nkind = 'cylinder'\ncenter = [1, 2, 3]\nradius = 1\n",
         "missing key obstacles[0].length"),
        ("[[obstacles]]\nkind = 'cylinder'\ncenter = [1, 2, 3]\nradius = 1\nlength = 0\n",
         "obstacles[0].length must be > 0, got 0.0"),
        ("[[obstacles]]\ncenter = [1, 2, 3]\nradius = 1\n[[obstacles]]\nkind = 'cylinder'\n"
         "center = [1, 2, 3]\nradius = -2\nlength = 1\n",
         "obstacles[1].radius must be > 0, got -2.0"),
        ("[[obstacles]]\nkind = 'cylinder'\ncenter = [1, 2, 3]\nradius = 1\nlength = 2\n"
         "axis = [0, 0, 0]\n", "obstacles[0].axis must be non-zero"),
        ("[[obstacles]]\nkind = 'cylinder'\ncenter = [1, 2, nan]\nradius = 1\nlength = 2\n",
         "obstacles[0].center[2]: expected a finite number"),
        ("[[obstacles]]\nkind = 'cylinder'\ncenter = [1, 2, 3]\nradius = 1\nlength = 2\n"
         "axis = [0, 1]\n", "obstacles[0].axis: expected a list of 3 values"),
        ("[[obstacles]]\nkind = 'cylinder'\ncenter = [1, 2, 3]\nradius = 1\nlength = 2\n"
         "height = 3\n", "unknown key obstacles[0].height"),
        ("[[obstacles]]\ncenter = [1, 2, 3]\nradius = 1\nlength = 2\n",
         "unknown key obstacles[0].length"),  # a sphere has no length
        ("[[obstacles]]\nkind = [1]\ncenter = [1, 2, 3]\nradius = 1\n",
         "obstacles[0].kind must be one of sphere, cylinder, got [1]"),
        ("[current]\nvmax = 1.0\n", "current.vmin is needed"),
        ("obstacles = 3\n", "obstacles: expected a list"),
    ],
)  # fmt: skip
def test_scenario_file_errors_are_one_line_naming_the_key(tmp_path, text, message):
    f = tmp_path / "bad.toml"
    f.write_text(STRAIGHT + text)
    with pytest.raises(ValueError) as err:
        load_scenario_file(f)
    msg = str(err.value)
    assert msg.startswith(f"{f}: ") and message in msg and "\n" not in msg


def test_every_heldout_file_loads():
    """studies/reproduce flies every file of scenarios/heldout; all of them must load."""
    files = sorted(PILLARS.parent.glob("*.toml"))
    assert PILLARS in files and len(files) >= 11
    for f in files:
        assert load_scenario_file(f).path.length > 0


# --------------------------------------------------------------------------------------------
# Bounds (issue 21): every number of a scenario file in a finite, sane range, refused (never
# clamped) with one line naming the file and the key
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "message"),
    [
        # a current faster than the collision check is sound for (case 6) or absurd (case 7)
        ("[current]\nspeed = 100\n", "current.speed = 100 m/s is beyond the largest current"),
        ("[current]\nspeed = 1e300\n", "current.speed = 1e+300 m/s is beyond"),
        ("[current]\nvmin = 0.5\nvmax = 30\n", "current.vmax = 30 m/s is beyond"),
        # an initial speed outside its range is an error, not clamped (case 8)
        ("[current]\nvmin = 0.5\nvmax = 1\nspeed0 = 50\n", "current.speed0 = 50 m/s is beyond"),
        ("[current]\nvmin = 0.5\nvmax = 1\nspeed0 = 2\n",
         "current.speed0 = 2.0 m/s is outside [vmin, vmax] = [0.5, 1.0]"),
        ("[current]\nvmin = 1\nvmax = 0.5\n", "current.vmin (1.0) must be <= vmax (0.5)"),
        ("[current]\nvmin = 0.5\nvmax = 1\nmu = 1e300\n", "current.mu must be <= 10"),
        ("[current]\nvmin = 0.5\nvmax = 1\nsigma = 1e9\n", "current.sigma must be <= 10"),
        ("[current]\nspeed = 1\nalpha_deg = 1e300\n", "current.alpha_deg must lie within +-360"),
        # geometry the float arithmetic of the kernels cannot hold exactly (case 11)
        ("[[obstacles]]\ncenter = [50, 2e300, 0]\nradius = 1e300\n",
         "obstacles[0].center must lie within +-100000 m"),
        ("[[obstacles]]\ncenter = [50, 20, 0]\nradius = 1e5\n",
         "obstacles[0].radius must lie within +-10000 m"),
        ("[[obstacles]]\nkind = 'cylinder'\ncenter = [50, 20, 0]\nradius = 1\nlength = 1e300\n",
         "obstacles[0].length must lie within +-10000 m"),
        ("[start]\nposition = [0, 1e300, 0]\n", "start.position must lie within +-100000 m"),
        ("[start]\nattitude_deg = [0, 0, 1e300]\n", "start.attitude_deg must lie within +-360"),
    ],
)  # fmt: skip
def test_out_of_range_numbers_are_one_line_naming_the_key(tmp_path, text, message):
    f = tmp_path / "bad.toml"
    f.write_text(STRAIGHT + text)
    with pytest.raises(ValueError) as err:
        load_scenario_file(f)
    msg = str(err.value)
    assert msg.startswith(f"{f}: ") and message in msg and "\n" not in msg, msg


def test_huge_waypoints_name_the_file_and_key_without_a_warning(tmp_path):
    """Case 19: waypoints of 1e300 leaked NumPy's overflow warning and named neither."""
    import warnings

    f = tmp_path / "far.toml"
    f.write_text("waypoints = [[0, 0, 0], [1e300, 0, 0], [2e300, 0, 0]]\n")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError) as err:
            load_scenario_file(f)
    assert str(err.value) == (f"{f}: waypoints: waypoint 1 lies beyond +-100000 m: "
                              "[1e+300, 0.0, 0.0]")  # fmt: skip


def test_a_scenario_path_that_is_a_folder_says_so(tmp_path):
    """Case 19: a folder was reported as "not found"."""
    for spec in (tmp_path, tmp_path / "dir.toml"):
        Path(spec).mkdir(exist_ok=True)
        with pytest.raises(ValueError, match=r"is a folder, not a scenario file$"):
            ScenarioSource(spec)


def test_a_huge_cylinder_axis_is_normalised_not_zeroed(tmp_path):
    """Case 9: the norm of [0, 1e300, 1e300] overflowed and the stored axis became zero."""
    f = tmp_path / "axis.toml"
    f.write_text(STRAIGHT + "[[obstacles]]\nkind = 'cylinder'\ncenter = [50, 20, 0]\n"
                 "radius = 1\nlength = 4\naxis = [0, 1e300, 1e300]\n")  # fmt: skip
    axis = load_scenario_file(f).cylinders.axis
    np.testing.assert_allclose(axis, [[0.0, math.sqrt(0.5), math.sqrt(0.5)]], rtol=1e-15)
    from auv3d.world.obstacles import check_cylinders

    tiny = check_cylinders([[0, 0, 0]], [[1e-320, 0, 0]], [1.0], [1.0]).axis  # underflow too
    np.testing.assert_array_equal(tiny, [[1.0, 0.0, 0.0]])


def test_the_current_bound_keeps_the_sampled_collision_check_sound():
    """Case 6: at the fastest accepted speed over ground (a 3 m/s start through the water
    plus a 3 m/s current, both along the path) a step covers 0.6 m, so a thin obstacle on the
    path is still seen: the episode ends in a collision, not beyond the sphere."""
    from auv3d.envs.config import EnvConfig, ground_speed_bound
    from auv3d.envs.core import AUVBatch

    assert ground_speed_bound(EnvConfig()) * EnvConfig().h < 2 * 1.0  # the documented bound
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "fast.toml"
        f.write_text(
            STRAIGHT + "[start]\nvelocity = [3, 0, 0, 0, 0, 0]\n"
            "[current]\nspeed = 3\n[[obstacles]]\ncenter = [30, 0, 0]\nradius = 0.05\n"
        )
        core = AUVBatch(1, f)
        core.seed_env(0, 0)
        core.reset_env(0)
        for _ in range(200):
            _, _, term, trunc = core.step(np.zeros((1, 2)))
            if term[0] or trunc[0]:
                break
    assert core.end_reason(0) == "collision"
    assert core.sim.x[0, 0] < 30.0  # stopped before the sphere's centre, not beyond it


@pytest.mark.parametrize("kind", ["sphere", "cylinder"])
def test_a_goal_inside_an_obstacles_safety_region_is_refused(tmp_path, kind):
    """Case 10: a sphere (or a cylinder) at the goal made every episode a collision."""
    from auv3d.envs.core import AUVBatch

    f = tmp_path / "goal.toml"
    table = ("center = [100, 0, 0]\nradius = 5\n" if kind == "sphere"
             else "kind = 'cylinder'\ncenter = [100, 0, 0]\nradius = 5\nlength = 10\n")  # fmt: skip
    f.write_text(STRAIGHT + "[[obstacles]]\n" + table)
    core = AUVBatch(1, f)
    with pytest.raises(ValueError, match=r"^goal: the last waypoint \(the goal\) is inside an "
                       r"obstacle: reaching it is a collision"):  # fmt: skip
        core.reset_env(0)
    near = tmp_path / "near.toml"  # 0.5 m from the surface: inside the 1 m safety radius
    near.write_text(STRAIGHT + "[[obstacles]]\ncenter = [100, 5.5, 0]\nradius = 5\n")
    with pytest.raises(ValueError, match=r"0\.50 m from an obstacle surface, inside the safety"):
        AUVBatch(1, near).reset_env(0)
