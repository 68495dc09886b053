"""Moving obstacles on waypoint tracks: the compiled step turns them exactly at each waypoint,
the env's collision rule and sonar see them there, files keep them, plots draw them."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from auv3d.analysis.rollout import Rollout, run_autopilot  # noqa: E402
from auv3d.common.config import dump_toml  # noqa: E402
from auv3d.envs.core import COLLIDED, AUVBatch  # noqa: E402
from auv3d.envs.render import draw_obstacles  # noqa: E402
from auv3d.world.obstacles import (  # noqa: E402
    Cylinders,
    advance_obstacles,
    check_tracks,
    obstacle_positions,
    pad_obstacles,
    set_obstacles,
    track_velocity,
)
from auv3d.world.scenarios import ConfigError, load_scenario_file, scenario_to_dict  # noqa: E402
from auv3d.world.traffic import turning_traffic  # noqa: E402


def _file(tmp_path, data, name="tracked") -> str:
    f = tmp_path / f"{name}.toml"
    f.write_text(dump_toml(data))
    return str(f)


def test_the_step_turns_exactly_at_each_waypoint_and_keeps_the_last_leg():
    # a sphere on a zig-zag with a 0.15 m leg (shorter than one step's 0.25 m: two corners in
    # one step) and a vertical cylinder on a square, both past their last waypoint by the end
    c_s, c_c = np.array([[0.0, 0.0, 0.0]]), np.array([[10.0, 0.0, 5.0]])
    tr_s = np.array([(3.0, 0.0, 0.0), (3.1, 0.1, 0.05), (3.1, 4.0, 0.05), (-2.0, 4.0, 1.0)])
    tr_c = np.array([(10.0, 6.0, 5.0), (4.0, 6.0, 5.0), (4.0, 0.0, 5.0)])
    v_s = track_velocity(c_s[0], tr_s, 2.5)[None]
    v_c = track_velocity(c_c[0], tr_c, 1.0)[None]
    cyl = Cylinders(c_c, np.array([[0.0, 0.0, 1.0]]), np.array([1.0]), np.array([4.0]))
    tracks = check_tracks({0: tr_s}, {0: tr_c}, c_s, v_s, c_c, v_c)
    ob = set_obstacles(pad_obstacles([(c_s, np.array([1.0]))]), 0, c_s, np.array([1.0]), cyl,
                       None, None, v_s, v_c, tracks)  # fmt: skip
    h = 0.1
    for k in range(1, 301):  # 30 s: 75 m for the sphere (its track is 17 m), 30 m the cylinder
        advance_obstacles(ob, 0, h)
        s, c = obstacle_positions(c_s, v_s, c_c, v_c, tracks, k * h)
        np.testing.assert_allclose(ob.sphere_center[0, 0], s[0], atol=1e-9)
        np.testing.assert_allclose(ob.cyl_center[0, 0], c[0], atol=1e-9)
        # the speed never changes, only the direction
        assert np.linalg.norm(ob.sphere_velocity[0, 0]) == pytest.approx(2.5, rel=1e-12)
    # past the end each goes on along its last leg: the cylinder from (4, 6) to (4, 0), -y
    np.testing.assert_allclose(ob.cyl_velocity[0, 0], [0.0, -1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(c[0], [4.0, 0.0 - (30.0 - 18.0), 5.0], atol=1e-9)
    # and it is at the first corner exactly when the track says
    s6, c6 = obstacle_positions(c_s, v_s, c_c, v_c, tracks, 6.0)
    np.testing.assert_allclose(c6[0], [10.0, 6.0, 5.0], atol=1e-12)


def test_the_env_collides_with_a_tracked_mover_where_it_is(tmp_path):
    sc = turning_traffic()
    b = AUVBatch(1, "turning_traffic")
    b.seed_env(0, 0)
    b.reset_env(0)
    h = b.config.h
    for k in range(1, 2000):
        b.step(np.zeros((1, 2)))
        c = sc.obstacles_at(k * h)[0][0]
        np.testing.assert_allclose(b.obstacles.sphere_center[0, 0], c, atol=1e-9)
        assert b.clearance[0] == pytest.approx(np.linalg.norm(b.sim.x[0, :3] - c) - 3.0,
                                               abs=1e-9)  # fmt: skip
        if b.flags[0, COLLIDED]:
            break
    # the mover turned at (50, 25) at 16.7 s and crosses the path: the vehicle, held on it,
    # meets it after the turn
    assert b.flags[0, COLLIDED] and k * h > 25.0
    assert abs(c[0] - 50.0) < 1e-9
    b.reset_env(0)  # a reset puts it back at its start, heading for its first waypoint
    np.testing.assert_array_equal(b.obstacles.sphere_center[0, 0], sc.obstacle_centers[0])
    assert b.obstacles.track[0, 0, 4] == 0


def test_a_tracked_mover_survives_a_file_and_a_rollout(tmp_path):
    sc = turning_traffic()
    back = load_scenario_file(_file(tmp_path, scenario_to_dict(sc)))
    np.testing.assert_allclose(back.obstacle_velocities, sc.obstacle_velocities, atol=1e-12)
    np.testing.assert_array_equal(back.tracks.rows, sc.tracks.rows)
    np.testing.assert_array_equal(back.tracks.points, sc.tracks.points)
    ro = run_autopilot(sc)
    assert ro.meta["end_reason"] == "collision"  # it ignores the mover
    again = Rollout.load(ro.save(tmp_path / "tt.npz"))
    for t in (0.0, 10.0, 30.0):
        np.testing.assert_array_equal(again.obstacles_at(t)[0], sc.obstacles_at(t)[0])
    # the plot's dotted track turns at the waypoint
    fig, ax = plt.subplots()
    (line, *_) = draw_obstacles(ax, again, "xy", tracks=True)
    x, y = line.get_data()
    assert x.max() == pytest.approx(75.0) and x.min() == pytest.approx(50.0)
    end = sc.obstacles_at(float(ro.t[-1]))[0][0]  # where it was at the collision
    assert y.max() == pytest.approx(25.0) and y.min() == pytest.approx(end[1]) and end[1] < 5
    plt.close(fig)


@pytest.mark.parametrize("table, message", [
    ({"speed": 1.0}, "speed goes with a track"),
    ({"track": [[10, 0, 0]], "speed": 1.0, "velocity": [1, 0, 0]}, "not both"),
    ({"track": [[10, 0, 0]]}, "needs a speed"),
    ({"track": [[10, 0, 0]], "speed": 5.0}, "needs a speed in (0, 3]"),
    ({"track": [[10, 0, 0], [10, 0, 0.01]], "speed": 1.0}, "leg 1 is 0.01 m long"),
    ({"track": [[10, 0, 0], [1e9, 0, 0]], "speed": 1.0}, "track must lie within"),
])  # fmt: skip
def test_a_bad_track_is_refused_in_one_line(tmp_path, table, message):
    sphere = {"center": [30.0, 0.0, 0.0], "radius": 2.0, **table}
    f = _file(tmp_path, {"waypoints": [[0, 0, 0], [50, 0, 0], [100, 0, 0]], "obstacles": [sphere]})
    with pytest.raises(ConfigError) as err:
        load_scenario_file(f)
    assert message in str(err.value) and "\n" not in str(err.value)
