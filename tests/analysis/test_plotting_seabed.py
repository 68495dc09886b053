"""The seabed and moving obstacles are drawn: surface, contours and silhouette; movers where
they are at the time shown."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from auv3d.analysis.plotting import plot_trajectory_3d  # noqa: E402
from auv3d.analysis.rollout import Rollout, run_autopilot  # noqa: E402
from auv3d.envs.render import draw_obstacles, render_rollout  # noqa: E402
from auv3d.world.terrain_scenarios import canyon  # noqa: E402
from auv3d.world.traffic import head_on  # noqa: E402


def test_the_seabed_is_drawn_in_every_view():
    sc = canyon()
    fig = plt.figure()
    ax3 = fig.add_subplot(1, 3, 1, projection="3d")
    assert len(draw_obstacles(ax3, sc, "3d")) == 1  # one surface
    ax = fig.add_subplot(1, 3, 2)
    (contours,) = draw_obstacles(ax, sc, "xy")
    assert len(contours.levels) >= 5
    ax = fig.add_subplot(1, 3, 3)
    (band,) = draw_obstacles(ax, sc, "xz")
    # the silhouette spans the canyon's floor (35 m) to its plateau (0 m)
    ys = band.get_paths()[0].vertices[:, 1]
    assert ys.min() == 0.0 and ys.max() == 35.0
    assert draw_obstacles(ax3, sc, "3d", terrain=False) == []
    plt.close(fig)


def test_movers_are_drawn_where_they_are(tmp_path):
    sc = head_on()
    fig, ax = plt.subplots()
    at0 = draw_obstacles(ax, sc, "xy")
    at10 = draw_obstacles(ax, sc, "xy", t=10.0)
    # the big sphere, 0.8 m/s down the path: 8 m further at t = 10 s
    assert at0[0].center[0] == 125.0 and at10[0].center[0] == 117.0
    plt.close(fig)
    ro = run_autopilot(sc)
    f = ro.save(tmp_path / "head_on.npz")
    back = Rollout.load(f)
    assert back.moving
    np.testing.assert_array_equal(back.obstacles_at(2.0)[0], sc.obstacle_centers
                                  + 2.0 * sc.obstacle_velocities)  # fmt: skip
    assert plot_trajectory_3d([back], tmp_path / "traj.png").stat().st_size > 0
    gif = render_rollout(back, tmp_path / "head_on.gif", every=100, size=(200, 160))
    from PIL import Image

    with Image.open(gif) as im:
        assert im.n_frames >= 3


def test_a_seabed_rollout_keeps_its_map_and_plots(tmp_path):
    ro = run_autopilot(canyon())
    back = Rollout.load(ro.save(tmp_path / "canyon.npz"))
    np.testing.assert_array_equal(back.terrain.heights, canyon().terrain.heights)
    s = back.summary()
    assert s["max_altitude_error_m"] < 0.1  # the autopilot holds the canyon path's 7 m
    assert plot_trajectory_3d([back], tmp_path / "traj.png").stat().st_size > 0
