"""Drawing the world, and RGB frames of an episode: path, obstacles, trail and the sonar.

`draw_obstacles` is the one place where obstacles become matplotlib artists, in 3D and in
the top (x-y) and side (x-z) views; the live `render_frame` of `PathColav3dEnv`, the GIFs of
`render_rollout` and every figure of `auv3d.analysis.plotting` draw them through it (it lives
here, in the lowest layer that draws, because the environment's own render needs it; plotting
re-exports it). A new obstacle kind adds its drawing here.

NED data are shown depth down: the z axis is inverted so that up on the page is up in the water,
and every 3D view has equal axes (a sphere looks round).
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from auv3d.vehicle.rotations import Rzyx  # noqa: E402
from auv3d.world.scenarios import Scenario  # noqa: E402

__all__ = ["VIEWS", "draw_obstacles", "render_frame", "render_rollout", "set_equal_3d"]

VIEWS = {"3d": None, "xy": (0, 1), "xz": (0, 2)}  # the view and the NED axes it shows


def _unit_sphere(n_u: int, n_v: int) -> np.ndarray:
    uu, vv = np.meshgrid(np.linspace(0, 2 * np.pi, n_u), np.linspace(0, np.pi, n_v))
    return np.stack([np.cos(uu) * np.sin(vv), np.sin(uu) * np.sin(vv), np.cos(vv)])


def draw_obstacles(ax, source, view: str = "3d", color: str = "tab:red", alpha: float = 0.25,
                   mask=None, resolution: tuple[int, int] = (24, 12)) -> list:  # fmt: skip
    """Draw the obstacles of `source` (a `Scenario` or a `Rollout`: anything with
    ``obstacle_centers`` (M, 3) and ``obstacle_radii`` (M,)) on `ax`; returns the artists.

    `view`: ``"3d"`` (spheres as surfaces on a 3D axes), ``"xy"`` (top view: x north on the
    horizontal axis, y east on the vertical) or ``"xz"`` (side view: x horizontal, z
    vertical); the caller orients the axes (see `auv3d.analysis.plotting`). In a view a sphere
    is drawn as its silhouette, a circle of its radius.
    `mask` (M,) bool selects obstacles; `resolution` is the 3D mesh (azimuth, polar)."""
    if view not in VIEWS:
        raise ValueError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")
    centers = np.asarray(source.obstacle_centers, dtype=float).reshape(-1, 3)
    radii = np.asarray(source.obstacle_radii, dtype=float).reshape(-1)
    if mask is not None:
        centers, radii = centers[mask], radii[mask]
    artists = []
    if view == "3d":
        sphere = _unit_sphere(*resolution)
        for c, r in zip(centers, radii, strict=True):
            s = c[:, None, None] + r * sphere
            artists.append(ax.plot_surface(*s, color=color, alpha=alpha, linewidth=0))
        return artists
    i, j = VIEWS[view]
    for c, r in zip(centers, radii, strict=True):
        patch = Circle((c[i], c[j]), r, facecolor=color, edgecolor=color, alpha=alpha, lw=0.8)
        artists.append(ax.add_patch(patch))
    return artists


def obstacle_extent(source) -> np.ndarray:
    """(2M, 3) points spanning the obstacles' bounding boxes (for axis limits)."""
    c = np.asarray(source.obstacle_centers, dtype=float).reshape(-1, 3)
    r = np.asarray(source.obstacle_radii, dtype=float).reshape(-1, 1)
    return np.vstack([c - r, c + r])


def set_equal_3d(ax, pts: np.ndarray, min_half: float = 1.0) -> None:
    """Equal scales on all three axes around `pts` (N, 3), depth down."""
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, half = (lo + hi) / 2, max((hi - lo).max() / 2, min_half)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] + half, centre[2] - half)  # depth down
    ax.set_box_aspect((1, 1, 1))  # matplotlib's default (4, 4, 3) squashes z by 25 %


def _draw_scene(ax, scenario: Scenario, trail, x, sonar_range: float, apex_deg: float) -> None:
    path = scenario.path
    curve = path.position(np.linspace(0, path.length, 300))
    ax.plot(*curve.T, "k--", lw=1)
    draw_obstacles(ax, scenario, "3d", alpha=0.3, resolution=(16, 9))
    if len(trail):
        ax.plot(*np.asarray(trail).T, "tab:blue", lw=1.5)
    p = x[:3]
    R = Rzyx(x[3], x[4], x[5])
    half = np.radians(apex_deg / 2)
    for az, el in ((-half, half), (half, half), (half, -half), (-half, -half)):
        d_b = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), -np.sin(el)])
        ax.plot(*np.stack([p, p + sonar_range * R @ d_b]).T, color="tab:green", lw=0.6)
    ax.scatter(*p, color="tab:blue", s=20)
    set_equal_3d(ax, np.vstack([curve, p[None, :]]), min_half=10.0)
    ax.set_xlabel("north x [m]")
    ax.set_ylabel("east y [m]")
    ax.set_zlabel("down z [m]")


def render_frame(scenario: Scenario, trail: np.ndarray, x: np.ndarray, size=(480, 480),
                 sonar_range: float = 25.0, apex_deg: float = 140.0, title: str | None = None,
                 sonar: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """(H, W, 3) uint8 frame, W x H = `size` pixels: a 3D view (equal axes, depth down) of the
    scenario, the vehicle's trail and its sonar cone; with `sonar` (a scan's distances
    (rows, cols) [m]) a closeness panel beside it (1 - d / range, row 0 up, port left)."""
    dpi = 80
    fig = plt.figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    if sonar is None:
        ax = fig.add_subplot(projection="3d")
    else:
        grid = fig.add_gridspec(1, 2, width_ratios=(2.2, 1))
        ax = fig.add_subplot(grid[0], projection="3d")
        ax_s = fig.add_subplot(grid[1])
        half = apex_deg / 2
        im = ax_s.imshow(np.clip(1 - np.asarray(sonar) / sonar_range, 0, 1), cmap="magma",
                         vmin=0, vmax=1, extent=(-half, half, -half, half))  # fmt: skip
        ax_s.set_xlabel("azimuth [deg]")
        ax_s.set_ylabel("elevation [deg]")
        ax_s.set_title("sonar")
        fig.colorbar(im, ax=ax_s, orientation="horizontal", fraction=0.06, pad=0.12,
                     label=f"closeness 1 - d/{sonar_range:g} m")  # fmt: skip
    _draw_scene(ax, scenario, trail, x, sonar_range, apex_deg)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.canvas.draw()
    frame = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return frame


def _controller_title(meta: dict, scenario: str) -> str:
    name = meta.get("label") or meta.get("controller") or "controller unknown"
    if "/" in str(name):
        name = str(name).rstrip("/").rsplit("/", 1)[-1]
    bits = [str(name)]
    if meta.get("version"):
        bits.append(str(meta["version"]))
    if meta.get("lambda_r") is not None:
        bits.append(f"λ_r={meta['lambda_r']:g}")
    return f"{scenario}: {' '.join(bits)}"


def render_rollout(ro, out, fps: int = 10, every: int = 10, size=(1080, 720)):
    """Animate a saved `Rollout` (one frame every `every` steps) to a GIF with Pillow.

    Each frame: the 3D view (equal axes) with the sonar cone at that frame's attitude, the
    latest sonar scan as a closeness image (when the rollout holds scans), and a title with
    the controller, the time and the status (running, then how the episode ended). Obstacles
    and path come from the file; at least 720 px high."""
    from pathlib import Path

    from PIL import Image

    from auv3d.world.path import QPMIPath

    out = Path(out)
    if out.suffix.lower() != ".gif":
        raise ValueError(f"{out}: only .gif output is supported (Pillow writes it)")
    if every < 1 or fps < 1:
        raise ValueError("every and fps must be positive")
    if min(size) < 100:
        raise ValueError(f"size must be at least 100 x 100 px, got {size}")
    scenario = Scenario(ro.scenario, QPMIPath(ro.waypoints), ro.x[0], ro.obstacle_centers,
                        ro.obstacle_radii)  # fmt: skip
    idx = list(range(0, len(ro.x), every))
    if idx[-1] != len(ro.x) - 1:
        idx.append(len(ro.x) - 1)
    head = _controller_title(ro.meta, ro.scenario)
    rng = float(ro.meta.get("sonar_range_m", 25.0))
    apex = float(ro.meta.get("sonar_apex_deg", 140.0))
    end = ro.meta.get("end_reason", "ended")
    frames = []
    for k in idx:
        t = float(ro.t[k])
        scan = None
        if len(ro.sonar):
            seen = np.flatnonzero(ro.sonar_t <= t + 1e-9)
            scan = ro.sonar[seen[-1] if len(seen) else 0]
        status = f"ended: {end}" if k == len(ro.x) - 1 else "running"
        title = f"{head}   t = {t:5.1f} s   {status}"
        frames.append(Image.fromarray(render_frame(scenario, ro.x[: k + 1, :3], ro.x[k], size,
                                                   rng, apex, title, scan)))  # fmt: skip
    out.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(out, save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)
    return out
