"""The 3D episode viewer: its figure from known rollouts, the CLI, and the page in a real
headless browser (Debian's chromium driven by Playwright): it loads without console errors
and without the network, its WebGL canvas is not blank, and moving the time slider changes
the picture.

The browser tests skip only where chromium is absent and CI is not set; `.ci/run` installs
chromium and sets CI, so there a missing browser fails."""

from __future__ import annotations

import io
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from auv3d.analysis import viewer
from auv3d.analysis.rollout import Rollout
from auv3d.cli import main
from auv3d.sim import guidance as gd


def _rollout(label: str, lateral: float = 0.0, steps: int = 120, with_sonar: bool = True):
    """A vehicle flying north along x at 1.5 m/s past a sphere and a vertical cylinder,
    `lateral` metres to starboard, with a scan per second whose centre rays hit at 10 m."""
    h = 0.1
    t = np.arange(steps + 1) * h
    x = np.zeros((steps + 1, 12))
    x[:, 0] = 1.5 * t
    x[:, 1] = lateral
    x[:, 5] = 0.2 * np.sin(t)  # heading swings: the pose must change with time
    x[:, 6] = 1.5
    n_scans = int(t[-1]) + 1
    sonar = np.full((n_scans if with_sonar else 0, 15, 15), 25.0)
    if with_sonar:
        sonar[:, 5:10, 5:10] = 10.0
    track = np.zeros((steps + 1, len(gd.TRACK_FIELDS)))
    track[:, gd.E] = lateral
    return Rollout(
        scenario="viewer_test",
        waypoints=np.array([[0.0, 0, 0], [20, 0, 0], [40, 0, 2], [60, 0, 0]]),
        t=t, x=x, fins=np.zeros((steps + 1, 2)), action=np.zeros((steps + 1, 2)),
        thrust=np.full(steps + 1, 14.0), v_c_n=np.zeros((steps + 1, 3)), track=track,
        obstacle_centers=np.array([[30.0, 8.0, 0.0]]), obstacle_radii=np.array([3.0]),
        cylinder_center=np.array([[45.0, -8.0, 0.0]]), cylinder_axis=np.array([[0.0, 0, 1]]),
        cylinder_radius=np.array([2.0]), cylinder_length=np.array([15.0]),
        sonar=sonar, sonar_t=np.arange(sonar.shape[0], dtype=float),
        meta={"label": label, "end_reason": "success", "sonar_range_m": 25.0},
    )  # fmt: skip


def _named(fig) -> dict:
    return {tr.name: tr for tr in fig.data}


def test_figure_draws_every_obstacle_kind_and_controller():
    fig = viewer.view_figure([_rollout("first"), _rollout("second", lateral=2.0)], max_frames=20)
    names = _named(fig)
    assert {"path", "waypoints", "spheres (1)", "cylinders (1)"} <= set(names)
    assert {"first (success)", "second (success)"} <= set(names)
    # the sphere's mesh lies on its surface; the cylinder's within its radius and length
    s = names["spheres (1)"]
    r = np.linalg.norm(np.stack([s.x, s.y, s.z], 1) - [30.0, 8.0, 0.0], axis=1)
    np.testing.assert_allclose(r, 3.0, atol=1e-9)
    c = names["cylinders (1)"]
    pts = np.stack([c.x, c.y, c.z], 1) - [45.0, -8.0, 0.0]
    assert np.hypot(pts[:, 0], pts[:, 1]).max() == pytest.approx(2.0)
    assert np.abs(pts[:, 2]).max() == pytest.approx(7.5)
    assert len(fig.frames) == 20 and len(fig.layout.sliders[0].steps) == 20
    assert fig.layout.scene.zaxis.autorange == "reversed"  # depth down


def test_frames_move_the_pose_and_show_the_latest_scan():
    ro = _rollout("a", steps=120)
    fig = viewer.view_figure([ro], max_frames=13)  # t = 0, 1, ..., 12 s
    first, last = fig.frames[0].data, fig.frames[-1].data
    # pose: the vehicle's nose (end of the body x axis) 4 m ahead at 1.5 m/s * t
    assert first[0].x[0] == pytest.approx(0.0) and last[0].x[0] == pytest.approx(18.0)
    assert np.hypot(last[0].x[1] - last[0].x[0], last[0].y[1] - last[0].y[0]) == pytest.approx(
        4.0, abs=0.02
    )
    # sonar: 25 hit rays of 10 m (3 points each) + 4 corner rays + the rim
    rays = np.stack([last[1].x, last[1].y, last[1].z], 1)[: 3 * 25]
    lengths = np.linalg.norm(rays[1::3] - rays[0::3], axis=1)
    np.testing.assert_allclose(lengths, 10.0, atol=0.02)
    stride = viewer.view_figure([ro], max_frames=13, ray_stride=2).frames[-1].data[1]
    assert len(stride.x) < len(last[1].x)  # 9 of the 25 hit rays


def test_sonar_gone_after_the_episode_ends_and_rollouts_without_scans():
    short, long = _rollout("short", steps=30), _rollout("long", steps=120, with_sonar=False)
    fig = viewer.view_figure([short, long], max_frames=13)
    assert len(fig.frames[1].data[1].x) > 0  # t = 1 s: short's scan is shown
    assert len(fig.frames[-1].data[1].x) == 0  # t = 12 s: short ended at 3 s
    assert all(len(fr.data[3].x) == 0 for fr in fig.frames)  # long has no scans


def test_the_seabed_is_a_surface_at_its_heights():
    pytest.importorskip("plotly.graph_objects")
    ro = _rollout("a")
    assert "seabed" not in _named(viewer.view_figure([ro], max_frames=5))  # open water
    x, y = np.arange(0.0, 70.0, 5.0), np.arange(-20.0, 25.0, 5.0)
    ro.terrain_heights = 12.0 + 0.1 * x[:, None] + 0.2 * y[None, :]  # (x, y) nodes, NED down
    ro.terrain_origin, ro.terrain_spacing = np.array([0.0, -20.0]), np.array([5.0, 5.0])
    bed = _named(viewer.view_figure([ro], max_frames=5))["seabed"]
    assert bed.type == "surface"
    np.testing.assert_allclose(bed.x, x)
    np.testing.assert_allclose(bed.y, y)
    np.testing.assert_allclose(np.asarray(bed.z), ro.terrain_heights.T)  # rows along y


def test_registered_layer_is_drawn_and_errors():
    go = pytest.importorskip("plotly.graph_objects")

    def buoys(ro):
        xx, yy = np.meshgrid(np.linspace(0, 60, 5), np.linspace(-10, 10, 3))
        return [go.Surface(x=xx, y=yy, z=20 + 0 * xx, name="buoys", showscale=False)]

    viewer.register_scene_layer("test_buoys", buoys)
    try:
        fig = viewer.view_figure([_rollout("a")], max_frames=5)
        assert "buoys" in _named(fig) and _named(fig)["buoys"].type == "surface"
    finally:
        del viewer.SCENE_LAYERS["test_buoys"]
    other = _rollout("b")
    other.obstacle_radii = np.array([5.0])
    with pytest.raises(ValueError, match="different scenes"):
        viewer.view_figure([_rollout("a"), other])
    with pytest.raises(ValueError, match="no rollouts"):
        viewer.view_figure([])
    with pytest.raises(ValueError, match="ray_stride"):
        viewer.view_figure([_rollout("a")], ray_stride=0)


def test_cli_view_writes_a_self_contained_page(tmp_path, capsys):
    files = []
    for k, lat in enumerate((0.0, 3.0)):
        files.append(str(_rollout(f"c{k}", lateral=lat).save(tmp_path / f"r{k}.npz")))
    out = tmp_path / "view.html"
    assert main(["view", *files, "--out", str(out), "--frames", "10"]) == 0
    page = out.read_text()
    assert "wrote" in capsys.readouterr().out
    # plotly.js inlined: no script loaded from elsewhere, the library's own code in the page
    assert not re.search(r"<script[^>]*\bsrc=", page)
    assert len(page) > 3_000_000 and "Plotly.newPlot" in page
    assert "c0 (success)" in page and "c1 (success)" in page
    assert main(["view", str(tmp_path / "missing.npz"), "--out", str(out)]) == 2


# --------------------------------------------------------------------------------------------
# In a real browser
# --------------------------------------------------------------------------------------------

CHROMIUM = os.environ.get("AUV3D_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
BROWSER_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--no-first-run"]  # fmt: skip


@pytest.fixture(scope="module")
def browser():
    if not Path(CHROMIUM).is_file():
        if os.environ.get("CI"):
            pytest.fail(f"chromium not found at {CHROMIUM}; .ci/run installs it (apt-get)")
        pytest.skip(f"chromium not found at {CHROMIUM} (apt-get install -y chromium; "
                    "CI installs it and fails here instead)")  # fmt: skip
    from playwright import sync_api  # a dev dependency: missing, the test fails

    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=BROWSER_ARGS)
        yield b
        b.close()


def _open(browser, page_path: Path):
    """The page loaded, with its console errors and any request off the local file."""
    page = browser.new_page(viewport={"width": 1200, "height": 900})
    errors, remote = [], []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))

    def route(r):
        if r.request.url.startswith(("file:", "data:", "blob:")):
            return r.continue_()
        remote.append(r.request.url)
        return r.abort()

    page.route("**/*", route)
    page.goto(page_path.as_uri())
    page.wait_for_selector(".js-plotly-plot .gl-container canvas", timeout=60_000)
    page.wait_for_function("document.querySelector('.js-plotly-plot')._fullLayout !== undefined")
    page.wait_for_timeout(500)
    return page, errors, remote


def _scene_pixels(page) -> np.ndarray:
    from PIL import Image

    box = page.locator(".js-plotly-plot .gl-container canvas").first.bounding_box()
    shot = page.screenshot(clip=box)
    return np.asarray(Image.open(io.BytesIO(shot)).convert("RGB"), dtype=np.int16)


def _check_page(browser, path: Path) -> None:
    page, errors, remote = _open(browser, path)
    try:
        before = _scene_pixels(page)
        # not blank: the scene draws far more than its background colour
        background = np.median(before.reshape(-1, 3), axis=0)
        drawn = np.abs(before - background).sum(axis=2) > 30
        assert drawn.mean() > 0.02, f"the 3D canvas is blank ({drawn.mean():.3%} drawn)"
        # move the slider: a click near the right end of its rail
        rail = page.locator(".slider-rail-rect").first.bounding_box()
        page.mouse.click(rail["x"] + 0.8 * rail["width"], rail["y"] + rail["height"] / 2)
        page.wait_for_function(
            "document.querySelector('.js-plotly-plot')._fullLayout.sliders[0].active > 0"
        )
        page.wait_for_timeout(800)
        after = _scene_pixels(page)
        changed = (np.abs(after - before).sum(axis=2) > 30).mean()
        assert changed > 0.001, f"moving the slider changed {changed:.4%} of the picture"
        assert not errors, f"console errors: {errors}"
        assert not remote, f"the page fetched from the network: {remote}"
    finally:
        page.close()


def test_viewer_page_in_a_browser(browser, tmp_path):
    rollouts = [_rollout("first"), _rollout("second", lateral=3.0, steps=90)]
    _check_page(browser, viewer.write_viewer(rollouts, tmp_path / "view.html", max_frames=30))


@pytest.mark.slow  # two more page loads (~15 s): `make test-slow`
def test_browser_check_fails_on_a_broken_viewer(browser, tmp_path, monkeypatch):
    """The checks above can fail: a slider that moves nothing, and a script error."""
    rollouts = [_rollout("first")]
    pose, sonar = viewer._pose, viewer._sonar
    monkeypatch.setattr(viewer, "_pose", lambda ro, t: pose(ro, 0.0))
    monkeypatch.setattr(viewer, "_sonar", lambda ro, t, stride=1: sonar(ro, 0.0, stride))
    frozen = viewer.write_viewer(rollouts, tmp_path / "frozen.html", max_frames=10)
    with pytest.raises(AssertionError, match="moving the slider changed"):
        _check_page(browser, frozen)
    monkeypatch.undo()
    page = viewer.write_viewer(rollouts, tmp_path / "error.html", max_frames=10)
    page.write_text(page.read_text().replace("</body>", "<script>undefinedCall()</script></body>"))
    with pytest.raises(AssertionError, match="console errors"):
        _check_page(browser, page)


def test_report_page_with_an_embedded_viewer_in_a_browser(browser, tmp_path):
    """report.html's way: plotly.js once in the head, the viewer's div at its marker."""
    from auv3d.studies.reproduce.render import markdown_to_html

    div = viewer.viewer_div([_rollout("first"), _rollout("second", lateral=3.0)], "scene",
                            div_id="viewer-scene", max_frames=20)  # fmt: skip
    md = "# Report\n\nSome text.\n\n<!-- viewer:scene -->\n\n| a | b |\n|---|---|\n| 1 | 2 |\n"
    page = tmp_path / "report.html"
    page.write_text(markdown_to_html(md, "report", viewers={"scene": div}))
    assert page.read_text().count('id="viewer-scene"') == 1
    _check_page(browser, page)
