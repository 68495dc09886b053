"""Cylinders in recorded rollouts, the 3D plots and the rendered frames (draw_cylinder)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from auv3d.analysis.evaluate import AutopilotPolicy, evaluate
from auv3d.analysis.plotting import plot_sonar, plot_trajectory_3d
from auv3d.analysis.rollout import Rollout, run_autopilot
from auv3d.envs.render import draw_cylinder, render_frame
from auv3d.sim.episode import EpisodeConfig
from auv3d.world.scenarios import Scenario, load_scenario_file

PILLARS = Path(__file__).parents[2] / "scenarios" / "heldout" / "pillars.toml"


def test_draw_cylinder_puts_side_and_caps_on_the_surface():
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    c, a, r, length = np.array([1.0, 2.0, 3.0]), np.array([1.0, -2.0, 2.0]), 1.5, 6.0
    pts = draw_cylinder(ax, c, a, r, length, n=16, color="tab:red", alpha=0.5)
    plt.close(fig)
    assert len(ax.collections) == 3  # side and two caps
    u = a / np.linalg.norm(a)
    s = (pts - c) @ u
    q = np.linalg.norm(pts - c - s[:, None] * u, axis=1)
    np.testing.assert_allclose(np.abs(s), length / 2, rtol=1e-12)
    np.testing.assert_allclose(q, r, rtol=1e-12)
    assert pts.shape == (2 * 17, 3)


def test_rollouts_carry_cylinders_through_files(tmp_path):
    sc = load_scenario_file(PILLARS)
    _, (ro,) = evaluate(AutopilotPolicy(), PILLARS, episodes=1, seed=0)
    for r in (ro, run_autopilot(sc, episode=EpisodeConfig(max_steps=50))):
        back = Rollout.load(r.save(tmp_path / "r.npz"))
        for x, y in zip(back.cylinders, sc.cylinders, strict=True):
            np.testing.assert_array_equal(x, y)
    # A file written before cylinders existed loads with none
    with np.load(tmp_path / "r.npz") as f:
        old = {k: f[k] for k in f.files if not k.startswith("cylinder_")}
    np.savez(tmp_path / "old.npz", **old)
    assert Rollout.load(tmp_path / "old.npz").cylinders.count == 0


def test_plots_and_frames_draw_the_cylinders(tmp_path):
    _, (ro,) = evaluate(AutopilotPolicy(), PILLARS, episodes=1, seed=0)
    assert plot_trajectory_3d([ro], tmp_path / "traj.png").stat().st_size > 10_000
    assert plot_sonar(ro, tmp_path / "sonar.png").stat().st_size > 10_000
    sc = load_scenario_file(PILLARS)
    x = sc.x0.copy()
    with_cyl = render_frame(sc, np.zeros((0, 3)), x)
    bare = render_frame(Scenario(sc.name, sc.path, sc.x0), np.zeros((0, 3)), x)
    changed = np.any(with_cyl != bare, axis=2)
    assert changed.sum() > 500  # the four thin cylinders cover ~0.5 % of the 480 x 480 frame
    # and in their colour (tab:red, semi-transparent: red dominates)
    px = with_cyl[changed].astype(int)
    assert np.mean(px[:, 0] > px[:, 2]) > 0.8
