"""Drawing the world, and RGB frames of an episode: path, obstacles, trail and the sonar.

`draw_obstacles` is the one place where obstacles become matplotlib artists, in 3D and in
the top (x-y) and side (x-z) views; the live `render_frame` of `PathColav3dEnv`, the GIFs of
`render_rollout` and every figure of `auv3d.analysis.plotting` draw them through it (it lives
here, in the lowest layer that draws, because the environment's own render needs it; plotting
re-exports it). A new obstacle kind adds its drawing here: the seabed is a surface in 3D,
depth contours in the top view and its silhouette (shallowest and deepest depth per x) in the
side view (`draw_terrain`); moving obstacles are drawn where they are at time `t` and, in
figures of a whole episode, with their tracks (dotted).

NED data are shown depth down: the z axis is inverted so that up on the page is up in the water,
and every 3D view has equal axes (a sphere looks round).
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle, Polygon  # noqa: E402
from scipy.spatial import ConvexHull  # noqa: E402

from auv3d.vehicle.rotations import Rzyx  # noqa: E402
from auv3d.world.obstacles import Cylinders  # noqa: E402
from auv3d.world.scenarios import Scenario  # noqa: E402

__all__ = [
    "VIEWS",
    "FrameRenderer",
    "draw_cylinder",
    "draw_obstacles",
    "draw_terrain",
    "render_frame",
    "render_rollout",
    "set_equal_3d",
]

VIEWS = {"3d": None, "xy": (0, 1), "xz": (0, 2)}  # the view and the NED axes it shows


def _unit_sphere(n_u: int, n_v: int) -> np.ndarray:
    uu, vv = np.meshgrid(np.linspace(0, 2 * np.pi, n_u), np.linspace(0, np.pi, n_v))
    return np.stack([np.cos(uu) * np.sin(vv), np.sin(uu) * np.sin(vv), np.cos(vv)])


def _velocities(source) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(sphere, cylinder) velocities of a `Scenario` or `Rollout`, None where still."""
    v_s = getattr(source, "obstacle_velocities", None)
    v_c = getattr(source, "cylinder_velocities", None)
    v_s = None if v_s is None or not np.size(v_s) else np.asarray(v_s, dtype=float)
    v_c = None if v_c is None or not np.size(v_c) else np.asarray(v_c, dtype=float)
    return v_s, v_c


def draw_terrain(ax, terrain, view: str = "3d", near=None, max_nodes: int = 60,
                 alpha: float = 0.35, box=None) -> list:  # fmt: skip
    """Draw a `Terrain` (auv3d.world.terrain): a surface (3D, at most `max_nodes` per side),
    depth contours (top view, ``"xy"``) or its silhouette, the band between the shallowest
    and the deepest seabed at each x (side view, ``"xz"``). `near` = (point (3,), distance
    [m]) crops it to that square around the point; `box` = (x limits, y limits, z limits)
    crops a 3D surface to the axes' cube (matplotlib's 3D axes do not clip)."""
    x, y = terrain.node_xy()
    h = terrain.heights
    if box is not None:
        (x0, x1), (y0, y1) = sorted(box[0]), sorted(box[1])
        kx, ky = (x >= x0) & (x <= x1), (y >= y0) & (y <= y1)
        if kx.sum() < 2 or ky.sum() < 2:
            return []
        x, y = x[kx], y[ky]
        h = np.clip(h[np.ix_(kx, ky)], *sorted(box[2]))
    if near is not None:
        p, d = np.asarray(near[0], dtype=float), float(near[1])
        kx, ky = np.abs(x - p[0]) <= d, np.abs(y - p[1]) <= d
        if kx.sum() < 2 or ky.sum() < 2:
            return []
        x, y, h = x[kx], y[ky], h[np.ix_(kx, ky)]
    if view == "xz":
        return [ax.fill_between(x, h.min(axis=1), h.max(axis=1), color="sienna", alpha=alpha,
                                lw=0)]  # fmt: skip
    if view == "xy":
        X, Y = np.meshgrid(x, y, indexing="ij")
        cs = ax.contour(X, Y, h, levels=8, cmap="copper_r", linewidths=0.7)
        ax.clabel(cs, fontsize=6, fmt="%.0f m")
        return [cs]
    sx = max(1, -(-len(x) // max_nodes))
    sy = max(1, -(-len(y) // max_nodes))
    X, Y = np.meshgrid(x[::sx], y[::sy], indexing="ij")
    return [ax.plot_surface(X, Y, h[::sx, ::sy], cmap="copper_r", alpha=alpha, linewidth=0,
                            antialiased=False)]  # fmt: skip


def draw_obstacles(ax, source, view: str = "3d", color: str = "tab:red", alpha: float = 0.25,
                   mask=None, resolution: tuple[int, int] = (24, 12),
                   near=None, t: float = 0.0, terrain: bool = True,
                   tracks: bool = False) -> list:  # fmt: skip
    """Draw the obstacles of `source` (a `Scenario` or a `Rollout`: spheres in
    ``obstacle_centers`` (M, 3) / ``obstacle_radii`` (M,), capped cylinders in ``cylinders``)
    on `ax`; returns the artists.

    `view`: ``"3d"`` (surfaces on a 3D axes), ``"xy"`` (top view: x north on the horizontal
    axis, y east on the vertical) or ``"xz"`` (side view: x horizontal, z vertical); the caller
    orients the axes (see `auv3d.analysis.plotting`). In a view a sphere is drawn as its
    silhouette, a circle of its radius, and a cylinder as the outline of its projection.
    `mask` (M,) bool selects spheres; `near` = (point (3,), distance [m]) keeps only obstacles
    whose bounding sphere comes that close to the point; `resolution` is the 3D mesh
    (azimuth, polar). Moving obstacles are drawn where they are at time `t` [s], with
    `tracks` also their tracks over the rollout (dotted); with `terrain`, the seabed too."""
    if view not in VIEWS:
        raise ValueError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")
    centers = np.asarray(source.obstacle_centers, dtype=float).reshape(-1, 3)
    radii = np.asarray(source.obstacle_radii, dtype=float).reshape(-1)
    cyl = getattr(source, "cylinders", None) or Cylinders.empty()
    v_s, v_c = _velocities(source)
    artists = []
    if tracks and (v_s is not None or v_c is not None) and hasattr(source, "t"):
        moves = np.concatenate([
            np.zeros(len(radii), bool) if v_s is None else v_s.any(axis=1),
            np.zeros(cyl.count, bool) if v_c is None else v_c.any(axis=1),
        ])  # fmt: skip
        times = np.linspace(0.0, float(source.t[-1]), 200)
        runs = np.stack([np.vstack(source.obstacles_at(s)) for s in times], 1)  # (M+K, T, 3)
        for run in runs[moves]:
            cols = list(run.T) if view == "3d" else [run[:, VIEWS[view][0]],
                                                     run[:, VIEWS[view][1]]]  # fmt: skip
            artists += ax.plot(*cols, ":", color=color, lw=0.8)
    if t and (v_s is not None or v_c is not None):
        centers, moved = source.obstacles_at(t)
        cyl = cyl._replace(center=moved)
    ter = getattr(source, "terrain", None) if terrain else None
    if ter is not None:
        artists += draw_terrain(ax, ter, view, near)
    keep_cyl = np.ones(cyl.count, dtype=bool)
    if mask is not None:
        centers, radii = centers[mask], radii[mask]
    if near is not None:
        p, d = np.asarray(near[0], dtype=float), float(near[1])
        close = np.linalg.norm(centers - p, axis=1) < d + radii
        centers, radii = centers[close], radii[close]
        reach = np.hypot(cyl.radius, 0.5 * cyl.length)  # bounding-sphere radius
        keep_cyl = np.linalg.norm(cyl.center - p, axis=1) < d + reach
    if view == "3d":
        sphere = _unit_sphere(*resolution)
        for c, r in zip(centers, radii, strict=True):
            s = c[:, None, None] + r * sphere
            artists.append(ax.plot_surface(*s, color=color, alpha=alpha, linewidth=0))
        for k in np.flatnonzero(keep_cyl):
            before = len(ax.collections)  # its three surfaces, for a caller that redraws
            draw_cylinder(ax, cyl.center[k], cyl.axis[k], cyl.radius[k], cyl.length[k],
                          n=resolution[0], color=color, alpha=alpha)  # fmt: skip
            artists += ax.collections[before:]
        return artists
    i, j = VIEWS[view]
    for c, r in zip(centers, radii, strict=True):
        patch = Circle((c[i], c[j]), r, facecolor=color, edgecolor=color, alpha=alpha, lw=0.8)
        artists.append(ax.add_patch(patch))
    for k in np.flatnonzero(keep_cyl):
        pts = _cylinder_rims(cyl.center[k], cyl.axis[k], cyl.radius[k], cyl.length[k])[:, [i, j]]
        hull = ConvexHull(pts)  # the projection of a cylinder is the hull of its two rims
        patch = Polygon(pts[hull.vertices], facecolor=color, edgecolor=color, alpha=alpha,
                        lw=0.8)  # fmt: skip
        artists.append(ax.add_patch(patch))
    return artists


def draw_terrain_of(ax, source, box=None) -> list:
    """The seabed of `source` (a `Scenario` or `Rollout`) in 3D within `box`, if it has one."""
    ter = getattr(source, "terrain", None)
    return [] if ter is None else draw_terrain(ax, ter, "3d", box=box)


def _cylinder_frame(axis) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit axis a and two unit vectors u, v across it."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    # Two unit vectors across the axis: cross with the world axis least aligned with it.
    u = np.cross(a, np.eye(3)[int(np.argmin(np.abs(a)))])
    u /= np.linalg.norm(u)
    return a, u, np.cross(a, u)


def _cylinder_rims(center, axis, radius: float, length: float, n: int = 48) -> np.ndarray:
    """(2n, 3) points on the two cap rims of a capped cylinder."""
    a, u, v = _cylinder_frame(axis)
    ang = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    ring = np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v
    c, h = np.asarray(center, dtype=float), 0.5 * length
    return np.vstack([c - h * a + radius * ring, c + h * a + radius * ring])


def draw_cylinder(ax, center, axis, radius: float, length: float, n: int = 24,
                  **style) -> np.ndarray:  # fmt: skip
    """Draw a capped cylinder (mid-point `center` [m], direction `axis` (any non-zero length),
    `radius` and full `length` [m]) on the 3D axes `ax` as three surfaces: the side and the two
    caps, `n` facets around; `style` goes to `plot_surface` (color, alpha, ...). Returns the
    mesh points (P, 3), e.g. for axis limits."""
    c = np.asarray(center, dtype=float)
    a, u, v = _cylinder_frame(axis)
    ang = np.linspace(0.0, 2.0 * np.pi, n + 1)
    ring = np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * v  # (n + 1, 3) unit
    h = 0.5 * length
    side = c + radius * ring[None, :, :] + np.array([-h, h])[:, None, None] * a  # (2, n + 1, 3)
    style = {"linewidth": 0, **style}
    ax.plot_surface(*np.moveaxis(side, -1, 0), **style)
    for end in (-h, h):
        cap = c + end * a + np.array([0.0, radius])[:, None, None] * ring[None]  # (2, n + 1, 3)
        ax.plot_surface(*np.moveaxis(cap, -1, 0), **style)
    return side.reshape(-1, 3)


def obstacle_extent(source) -> np.ndarray:
    """Points spanning the obstacles (sphere bounding boxes, cylinder rims; for axis limits)."""
    c = np.asarray(source.obstacle_centers, dtype=float).reshape(-1, 3)
    r = np.asarray(source.obstacle_radii, dtype=float).reshape(-1, 1)
    cyl = getattr(source, "cylinders", None) or Cylinders.empty()
    rims = [_cylinder_rims(cyl.center[k], cyl.axis[k], cyl.radius[k], cyl.length[k], n=8)
            for k in range(cyl.count)]  # fmt: skip
    return np.vstack([c - r, c + r, *rims])


def set_equal_3d(ax, pts: np.ndarray, min_half: float = 1.0) -> None:
    """Equal scales on all three axes around `pts` (N, 3), depth down."""
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, half = (lo + hi) / 2, max((hi - lo).max() / 2, min_half)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] + half, centre[2] - half)  # depth down
    ax.set_box_aspect((1, 1, 1))  # matplotlib's default (4, 4, 3) squashes z by 25 %


class FrameRenderer:
    """Frames of one scenario, drawn on one figure: the path and obstacles once, then per
    frame only the trail, the vehicle, its sonar cone, the sonar image and the title (a GIF
    of hundreds of frames does not rebuild 100 spheres each time).

    The 3D view has equal axes and depth down; with `sonar`, a closeness panel (1 - d /
    range, row 0 up, port left, labelled colour bar) stands beside it. `size` in pixels."""

    def __init__(self, scenario: Scenario, size=(480, 480), sonar_range: float = 25.0,
                 apex_deg: float = 140.0, sonar: bool = False) -> None:  # fmt: skip
        dpi = 80
        self.sonar_range, self.apex_deg = sonar_range, apex_deg
        self.fig = fig = plt.figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
        self.image = None
        if not sonar:
            ax = fig.add_subplot(projection="3d")
        else:
            grid = fig.add_gridspec(1, 2, width_ratios=(2.2, 1))
            ax = fig.add_subplot(grid[0], projection="3d")
            ax_s = fig.add_subplot(grid[1])
            half = apex_deg / 2
            self.image = ax_s.imshow(np.zeros((2, 2)), cmap="magma", vmin=0, vmax=1,
                                     extent=(-half, half, -half, half))  # fmt: skip
            ax_s.set_xlabel("azimuth [deg]")
            ax_s.set_ylabel("elevation [deg]")
            ax_s.set_title("sonar")
            fig.colorbar(self.image, ax=ax_s, orientation="horizontal", fraction=0.06,
                         pad=0.12, label=f"closeness 1 - d/{sonar_range:g} m")  # fmt: skip
        self.ax = ax
        path = scenario.path
        self.curve = path.position(np.linspace(0, path.length, 300))
        ax.plot(*self.curve.T, "k--", lw=1)
        v_s, v_c = _velocities(scenario)
        self.scenario = scenario
        self.moving = any(v is not None and np.any(v != 0) for v in (v_s, v_c))
        self._movers: list = []
        # Still scenes are drawn once; moving obstacles are redrawn each frame (`render`); the
        # seabed within the cube the frames show
        if not self.moving:
            draw_obstacles(ax, scenario, "3d", alpha=0.3, resolution=(12, 7), terrain=False)
        set_equal_3d(ax, self.curve, min_half=10.0)
        draw_terrain_of(ax, scenario, (ax.get_xlim(), ax.get_ylim(), ax.get_zlim()))
        (self.trail,) = ax.plot([], [], [], color="tab:blue", lw=1.5)
        self.cone = [ax.plot([], [], [], color="tab:green", lw=0.6)[0] for _ in range(4)]
        (self.vehicle,) = ax.plot([], [], [], "o", color="tab:blue", ms=5)
        ax.set_xlabel("north x [m]")
        ax.set_ylabel("east y [m]")
        ax.set_zlabel("down z [m]")
        self.title = fig.suptitle("", fontsize=11)

    def render(self, trail: np.ndarray, x: np.ndarray, title: str | None = None,
               sonar: np.ndarray | None = None, t: float = 0.0) -> np.ndarray:  # fmt: skip
        """(H, W, 3) uint8: the vehicle at state `x` (12,) after `trail` (K, 3); `sonar` a
        scan's distances (rows, cols) [m] for the panel (kept from the last call if None);
        moving obstacles where they are at time `t` [s]."""
        if self.moving:
            for a in self._movers:
                a.remove()
            self._movers = draw_obstacles(self.ax, self.scenario, "3d", alpha=0.3,
                                          resolution=(12, 7), t=t, terrain=False)  # fmt: skip
        trail = np.asarray(trail, dtype=float).reshape(-1, 3)
        self.trail.set_data_3d(trail[:, 0], trail[:, 1], trail[:, 2])
        p = np.asarray(x[:3], dtype=float)
        R = Rzyx(x[3], x[4], x[5])
        half = np.radians(self.apex_deg / 2)
        corners = ((-half, half), (half, half), (half, -half), (-half, -half))
        for line, (az, el) in zip(self.cone, corners, strict=True):
            d_b = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), -np.sin(el)])
            seg = np.stack([p, p + self.sonar_range * R @ d_b])
            line.set_data_3d(seg[:, 0], seg[:, 1], seg[:, 2])
        self.vehicle.set_data_3d([p[0]], [p[1]], [p[2]])
        set_equal_3d(self.ax, np.vstack([self.curve, p[None, :]]), min_half=10.0)
        if sonar is not None and self.image is not None:
            self.image.set_data(np.clip(1 - np.asarray(sonar) / self.sonar_range, 0, 1))
        self.title.set_text(title or "")
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()

    def close(self) -> None:
        plt.close(self.fig)


def render_frame(scenario: Scenario, trail: np.ndarray, x: np.ndarray, size=(480, 480),
                 sonar_range: float = 25.0, apex_deg: float = 140.0, title: str | None = None,
                 sonar: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """(H, W, 3) uint8 frame, W x H = `size` pixels: a 3D view (equal axes, depth down) of the
    scenario, the vehicle's trail and its sonar cone; with `sonar` (a scan's distances
    (rows, cols) [m]) a closeness panel beside it (1 - d / range, row 0 up, port left)."""
    renderer = FrameRenderer(scenario, size, sonar_range, apex_deg, sonar=sonar is not None)
    try:
        return renderer.render(trail, x, title, sonar)
    finally:
        renderer.close()


def _controller_title(meta: dict, scenario: str) -> str:
    from auv3d.common.files import controller_name

    name = str(meta.get("label") or "")
    if not name:  # as the figures' legends name it (analysis.plotting.controller_label)
        who = meta.get("controller")
        name = controller_name(who) if who else "controller unknown"
    bits = [name]
    if meta.get("version"):
        bits.append(str(meta["version"]))
    if meta.get("lambda_r") is not None:
        bits.append(f"λ_r={meta['lambda_r']:g}")
    return f"{scenario}: {' '.join(bits)}"


def render_rollout(ro, out, fps: int = 10, every: int = 10, size=(1080, 720)):
    """Animate a saved `Rollout` (one frame every `every` simulation steps of h, 10: one a
    second) to a GIF with Pillow. A v1 rollout records one row per held action (5 steps of
    h); the frames are spaced in simulated time all the same, so that v0 and v1 episodes of
    the same length get the same number of frames.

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
    v_s, v_c = _velocities(ro)
    scenario = Scenario(ro.scenario, QPMIPath(ro.waypoints), ro.x[0], ro.obstacle_centers,
                        ro.obstacle_radii, cylinders=ro.cylinders, terrain=ro.terrain,
                        obstacle_velocities=v_s, cylinder_velocities=v_c,
                        tracks=ro.tracks)  # fmt: skip
    dt = float(np.median(np.diff(ro.t))) if len(ro.t) > 1 else 0.0  # time between rows [s]
    h = float(ro.meta.get("h", dt) or dt)  # the simulation step [s]
    stride = max(1, round(every * h / dt)) if dt > 0 else 1  # rows per frame
    idx = list(range(0, len(ro.x), stride))
    if idx[-1] != len(ro.x) - 1:
        idx.append(len(ro.x) - 1)
    head = _controller_title(ro.meta, ro.scenario)
    rng = float(ro.meta.get("sonar_range_m", 25.0))
    apex = float(ro.meta.get("sonar_apex_deg", 140.0))
    end = ro.meta.get("end_reason", "ended")
    frames = []
    renderer = FrameRenderer(scenario, size, rng, apex, sonar=len(ro.sonar) > 0)
    try:
        for k in idx:
            t = float(ro.t[k])
            scan = None
            if len(ro.sonar):
                seen = np.flatnonzero(ro.sonar_t <= t + 1e-9)
                scan = ro.sonar[seen[-1] if len(seen) else 0]
            status = f"ended: {end}" if k == len(ro.x) - 1 else "running"
            title = f"{head}   t = {t:5.1f} s   {status}"
            frames.append(Image.fromarray(renderer.render(ro.x[: k + 1, :3], ro.x[k], title,
                                                          scan, t)))  # fmt: skip
    finally:
        renderer.close()
    out.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(out, save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)
    return out
