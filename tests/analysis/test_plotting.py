"""plotting.py and envs/render.py: one home for obstacles, views that show where a vehicle
passed, controllers named in every legend and title, figures refused for mixed scenes."""

from __future__ import annotations

import copy

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.patches import Circle

from auv3d.analysis import plotting
from auv3d.analysis.evaluate import AutopilotPolicy, evaluate
from auv3d.analysis.rollout import Rollout
from auv3d.cli import main
from auv3d.envs.render import draw_obstacles, render_frame, render_rollout, set_equal_3d


@pytest.fixture(scope="module")
def horizontal() -> list[Rollout]:
    """Two autopilot episodes of `horizontal` (7 spheres on the path; both collide)."""
    return evaluate(AutopilotPolicy(), "horizontal", episodes=2, seed=5)[1]


@pytest.fixture(scope="module")
def advanced() -> list[Rollout]:
    """Two autopilot episodes of `advanced`: random paths, so two different scenes."""
    return evaluate(AutopilotPolicy(), "advanced", episodes=2, seed=5, record=2)[1]


@pytest.fixture
def figures(monkeypatch):
    """The figures the plotting functions would save, kept open for inspection."""
    kept = []

    def keep(fig, out, dpi=100):
        kept.append(fig)
        return out

    monkeypatch.setattr(plotting, "_save", keep)
    yield kept
    for fig in kept:
        plt.close(fig)


# --------------------------------------------------------------------------------------------
# draw_obstacles: the one place obstacles are drawn
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("view, axes", [("xy", (0, 1)), ("xz", (0, 2))])
def test_draw_obstacles_views_are_the_silhouettes(horizontal, view, axes):
    ro = horizontal[0]
    fig, ax = plt.subplots()
    artists = draw_obstacles(ax, ro, view)
    assert len(artists) == len(ro.obstacle_radii) == 7
    for patch, c, r in zip(artists, ro.obstacle_centers, ro.obstacle_radii, strict=True):
        assert isinstance(patch, Circle)
        assert patch.center == pytest.approx((c[axes[0]], c[axes[1]]))
        assert patch.radius == pytest.approx(r)
    plt.close(fig)


def test_draw_obstacles_3d_spheres_have_their_radius(horizontal):
    ro = horizontal[0]
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    mask = np.zeros(7, dtype=bool)
    mask[[1, 4]] = True
    artists = draw_obstacles(ax, ro, "3d", mask=mask)
    assert len(artists) == 2
    for art, c, r in zip(artists, ro.obstacle_centers[mask], ro.obstacle_radii[mask],
                         strict=True):  # fmt: skip
        verts = np.asarray(art._faces).reshape(-1, 3)  # the surface quads' vertices
        np.testing.assert_allclose(np.linalg.norm(verts - c, axis=1), r, rtol=1e-9)
    with pytest.raises(ValueError, match="view must be one of 3d, xy, xz"):
        draw_obstacles(ax, ro, "yz")
    plt.close(fig)


def test_3d_views_have_equal_axes():
    """matplotlib's default box (4, 4, 3) squashed spheres by 25 %: the box is a cube and
    the three spans are equal."""
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    set_equal_3d(ax, np.array([[0.0, 0.0, 0.0], [100.0, 20.0, 5.0]]))
    spans = [abs(np.diff(lim)[0]) for lim in (ax.get_xlim(), ax.get_ylim(), ax.get_zlim())]
    assert spans == pytest.approx([100.0] * 3)
    assert ax.get_zlim()[0] > ax.get_zlim()[1]  # depth down
    assert tuple(ax.get_box_aspect() / ax.get_box_aspect()[0]) == pytest.approx((1, 1, 1))
    plt.close(fig)


# --------------------------------------------------------------------------------------------
# Trajectory figures: views, zoomed error, controllers, one scene per figure
# --------------------------------------------------------------------------------------------


def test_trajectory_figure_has_views_error_panel_and_controller_legend(horizontal, figures):
    a = horizontal[0]
    b = copy.copy(horizontal[1])
    b.meta = {**b.meta, "controller": "agents/v0/lambda0.5", "lambda_r": 0.5}
    plotting.plot_trajectory_3d([a, b], "unused.png")
    (fig,) = figures
    ax3d, top, side, err = fig.axes
    legend = [t.get_text() for t in ax3d.get_legend().get_texts()]
    assert legend == ["path", "waypoints", "autopilot v0", "lambda0.5 v0 λ_r=0.5"]
    assert "horizontal: 2 controllers" == ax3d.get_title()
    assert top.get_title().startswith("top view") and side.get_title().startswith("side view")
    assert sum(isinstance(p, Circle) for p in top.patches) == 7
    assert sum(isinstance(p, Circle) for p in side.patches) == 7
    assert top.yaxis_inverted() and side.yaxis_inverted()  # seen from above; depth down
    # the zoomed error panel holds each rollout's |eps| against the path parameter
    lines = err.get_lines()
    assert len(lines) == 2
    np.testing.assert_allclose(lines[0].get_ydata(), a.tracking_error)
    assert err.get_ylim()[1] < 0.2 * np.ptp(ax3d.get_xlim())  # metres, not the scene's scale


def test_one_controller_is_named_in_the_title_and_repeats_get_their_seed(horizontal, figures):
    plotting.plot_trajectory_3d(horizontal, "unused.png", title="horizontal test")
    ax3d = figures[0].axes[0]
    assert ax3d.get_title() == "horizontal test: autopilot v0"
    legend = [t.get_text() for t in ax3d.get_legend().get_texts()][2:]
    assert legend == ["autopilot v0, seed 5", "autopilot v0, seed 6"]


def test_rollouts_of_different_scenes_are_refused(advanced, horizontal):
    with pytest.raises(ValueError, match="different scenes .*plot them separately"):
        plotting.plot_trajectory_3d([advanced[0], advanced[1]], "unused.png")
    with pytest.raises(ValueError, match="different scenes"):
        plotting.plot_trajectory_3d([horizontal[0], advanced[0]], "unused.png")
    assert plotting.group_by_scene([advanced[0], horizontal[0], advanced[1], horizontal[1]]) == [
        [0],
        [1, 3],
        [2],
    ]


def test_controller_label_from_what_the_rollout_records(horizontal):
    ro = copy.copy(horizontal[0])
    assert plotting.controller_label(ro) == "autopilot v0"
    ro.meta = {"controller": "agents/v1/conditioned", "version": "v1", "lambda_r": 0.3}
    assert plotting.controller_label(ro) == "conditioned v1 λ_r=0.3"
    ro.meta = {**ro.meta, "label": "my agent"}
    assert plotting.controller_label(ro) == "my agent"
    ro.meta = {}
    assert plotting.controller_label(ro) == "controller not recorded"


def test_timeseries_titles_name_the_controller(horizontal, figures):
    plotting.plot_timeseries(horizontal[0], "unused.png")
    plotting.plot_timeseries_compare(horizontal, "unused.png")
    assert figures[0].axes[0].get_title() == "horizontal: autopilot v0, collision"
    assert figures[1].axes[0].get_title() == "horizontal: autopilot v0"


# --------------------------------------------------------------------------------------------
# The sonar view
# --------------------------------------------------------------------------------------------


def test_sonar_view_has_a_labelled_colour_bar_and_the_rays(horizontal, figures):
    ro = horizontal[0]
    plotting.plot_sonar(ro, "unused.png", scan=-1)
    (fig,) = figures
    image, colorbar = fig.axes[0], fig.axes[1]
    assert "closeness 1 - d / 25 m" in colorbar.get_ylabel()
    np.testing.assert_allclose(image.get_images()[0].get_array(),
                               np.clip(1 - ro.sonar[-1] / 25.0, 0, 1))  # fmt: skip
    ax3d, top, side = fig.axes[2:5]
    hits = int((ro.sonar[-1] < 25.0).sum())
    assert ax3d.get_title() == f"rays (red: hit, {hits} of 225)"
    rays = [c for c in top.collections if c.get_label().startswith("rays")]
    assert [len(c.get_segments()) for c in rays] == [225 - hits, hits]  # every ray
    assert len(ax3d.collections) >= 2
    assert "autopilot v0" in fig._suptitle.get_text()
    with pytest.raises(ValueError, match="scan 99 out of range"):
        plotting.plot_sonar(ro, "unused.png", scan=99)


def test_sonar_view_of_a_scan_that_sees_nothing(horizontal, figures):
    ro = copy.copy(horizontal[0])
    ro.sonar = np.full_like(ro.sonar, 25.0)  # every ray a miss
    plotting.plot_sonar(ro, "unused.png", scan=0)
    top = figures[0].axes[3]
    rays = [c for c in top.collections if c.get_label().startswith("rays")]
    assert [len(c.get_segments()) for c in rays] == [225]
    figures[0].canvas.draw()  # draws without a hit collection


def test_cli_plot_draws_the_sonar_view_and_splits_scenes(tmp_path, advanced, capsys):
    files = []
    for name, ro in (("a0", advanced[0]), ("a1", advanced[1])):
        files.append(str(ro.save(tmp_path / f"{name}.npz")))
    out = tmp_path / "figs"
    assert main(["plot", *files, "--out", str(out)]) == 0
    assert "2 different scenes" in capsys.readouterr().out
    names = sorted(p.name for p in out.glob("*.png"))
    assert names == sorted(
        [f"{n}_{kind}.png" for n in ("a0", "a1") for kind in ("3d", "timeseries", "sonar")]
    )
    for png in out.glob("*.png"):
        assert png.stat().st_size > 10_000


# --------------------------------------------------------------------------------------------
# Frames and GIFs
# --------------------------------------------------------------------------------------------


def test_gif_frames_are_large_titled_and_hold_the_sonar(horizontal, tmp_path, monkeypatch):
    from PIL import Image

    from auv3d.envs.render import FrameRenderer

    calls = []
    original = FrameRenderer.render

    def spy(self, *args):
        calls.append(args)
        return original(self, *args)

    monkeypatch.setattr(FrameRenderer, "render", spy)
    ro = horizontal[0]
    out = render_rollout(ro, tmp_path / "ep.gif", every=150)
    with Image.open(out) as im:
        assert im.size[1] >= 720 and im.n_frames == 4  # steps 0, 150, 300 and the last (306)
    titles = [c[2] for c in calls]
    assert titles[0] == "horizontal: autopilot v0   t =   0.0 s   running"
    assert titles[-1] == "horizontal: autopilot v0   t =  30.6 s   ended: collision"
    scans = [c[3] for c in calls]
    np.testing.assert_array_equal(scans[1], ro.sonar[ro.sonar_t <= 15.0 + 1e-9][-1])


def test_frame_with_sonar_panel_differs_from_one_without(horizontal):
    ro = horizontal[0]
    from auv3d.world.path import QPMIPath
    from auv3d.world.scenarios import Scenario

    sc = Scenario(ro.scenario, QPMIPath(ro.waypoints), ro.x[0], ro.obstacle_centers,
                  ro.obstacle_radii)  # fmt: skip
    plain = render_frame(sc, ro.x[:50, :3], ro.x[49], (720, 720))
    with_sonar = render_frame(sc, ro.x[:50, :3], ro.x[49], (1080, 720), sonar=ro.sonar[4])
    assert plain.shape == (720, 720, 3) and with_sonar.shape == (720, 1080, 3)
    # the right-hand third holds the closeness image: many colours there, none in the plain one
    right = with_sonar[200:500, 760:1000].reshape(-1, 3)
    assert len(np.unique(right, axis=0)) > 20


def test_lambda_fits_are_drawn_in_percent_and_say_when_they_interpolate(figures):
    from auv3d.studies.reproduce import PAPER, fit_trends

    lams, succ, coll, err = [0.1, 0.5, 0.9], [0.6, 0.9, 0.7], [0.0, 0.05, 0.3], [4.0, 2.0, 1.5]
    fits = fit_trends(lams, succ, coll, err)
    plotting.plot_lambda_fits(lams, succ, coll, err, fits, "unused.png",
                              paper=PAPER["quantitative"])  # fmt: skip
    success, collision, error = figures[0].axes
    assert success.get_ylabel() == "success rate [%]"
    assert collision.get_ylabel() == "collision rate [%]"
    ours, curve, paper = success.get_lines()
    np.testing.assert_allclose(ours.get_ydata(), [60, 90, 70])
    np.testing.assert_allclose(
        np.interp(lams, curve.get_xdata(), curve.get_ydata()), [60, 90, 70], atol=0.5
    )  # three points: it passes through them
    np.testing.assert_allclose(paper.get_ydata(), [np.mean(PAPER["quantitative"][lam]["success"])
                                                   for lam in (0.1, 0.5, 0.9)])  # fmt: skip
    np.testing.assert_allclose(error.get_lines()[0].get_ydata(), err)  # metres, unscaled
    assert "3 points, 3 parameters: the curve interpolates" in success.get_title()


def test_legends_name_a_run_policy_ppo_and_tell_two_apart(horizontal):
    from auv3d.common.files import controller_name

    assert controller_name("runs/v1_lambda0.5_seed0/policy") == "PPO"
    assert controller_name("runs/x/policy/policy.json") == "PPO"
    assert controller_name("agents/v1/lambda0.5/seeds/seed2") == "lambda0.5 seed2"
    assert controller_name("agents/v1/conditioned/") == "conditioned"
    assert controller_name("autopilot") == "autopilot"
    a, b = copy.copy(horizontal[0]), copy.copy(horizontal[0])
    a.meta = {"controller": "runs/first/policy", "version": "v1", "lambda_r": 0.5}
    b.meta = {"controller": "runs/second/policy", "version": "v1", "lambda_r": 0.5}
    assert plotting.controller_label(a) == "PPO v1 λ_r=0.5"
    assert plotting._legend_labels([a, b]) == ["PPO v1 λ_r=0.5 (first)", "PPO v1 λ_r=0.5 (second)"]


def test_gif_frames_are_spaced_in_simulation_steps_for_held_actions_too(horizontal, tmp_path):
    """--every counts steps of h: a v1 rollout (a row per action held 5 steps) of the same
    length gets the v0 rollout's frames."""
    import dataclasses

    from PIL import Image

    ro = horizontal[0]
    held = dataclasses.replace(ro, x=ro.x[::5], t=ro.t[::5])  # rows 0.5 s apart, h = 0.1 s
    assert held.meta["h"] == pytest.approx(0.1) and held.t[1] == pytest.approx(0.5)
    frames = []
    for r in (ro, held):
        with Image.open(render_rollout(r, tmp_path / "ep.gif", every=150)) as im:
            frames.append(im.n_frames)
    assert frames == [4, 4]  # 0, 15, 30 s and the end


def test_robustness_has_a_panel_per_controller_with_both_bounds(tmp_path, monkeypatch):
    """One panel per controller (the sixth starts a second row of five; the rest of it is
    hidden), each with success, success on the estimate, both bounds (not at the exact
    setting) and collisions; no controller at all is refused in one line."""
    settings = ["0", "1", "2"]

    def m(s, b):  # metrics of one setting
        return {"success_rate": s, "success_ci95": [s - 0.05, s + 0.05], "collision_rate": 0.02,
                "collision_ci95": [0.0, 0.06], "estimate_success_rate": s - 0.1,
                "navigation_bound": b, "reachable_bound": b - 0.1}  # fmt: skip

    rows = {f"c{k}": [m(0.9, 1.0), m(0.8, 0.95), m(0.4, 0.55)] for k in range(6)}
    figs = []
    monkeypatch.setattr(plotting, "_save", lambda fig, out: figs.append(fig) or out)
    plotting.plot_robustness(settings, rows, tmp_path / "r.png")
    axes = [ax for ax in figs[0].axes if ax.get_visible()]
    assert [ax.get_title() for ax in axes] == list(rows)
    assert len(figs[0].axes) == 10
    lines = {ln.get_label(): ln for ln in axes[0].get_lines()}
    np.testing.assert_allclose(lines["navigation bound"].get_ydata(), [95, 55])
    np.testing.assert_allclose(lines["reachable bound"].get_ydata(), [85, 45])
    np.testing.assert_allclose(lines["success on the estimate"].get_ydata(), [80, 70, 30])
    plt.close(figs[0])
    with pytest.raises(ValueError, match="at least one controller"):
        plotting.plot_robustness(settings, {}, tmp_path / "e.png")
