"""RGB frames of an episode in progress: path, obstacles, vehicle trail and the sonar cone;
`draw_cylinder`, the one drawing of a capped cylinder (also used by `auv3d.analysis.plotting`)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from auv3d.vehicle.rotations import Rzyx  # noqa: E402
from auv3d.world.scenarios import Scenario  # noqa: E402

__all__ = ["draw_cylinder", "render_frame", "render_rollout"]


def draw_cylinder(ax, center, axis, radius: float, length: float, n: int = 24,
                  **style) -> np.ndarray:  # fmt: skip
    """Draw a capped cylinder (mid-point `center` [m], direction `axis` (any non-zero length),
    `radius` and full `length` [m]) on the 3D axes `ax` as three surfaces: the side and the two
    caps, `n` facets around; `style` goes to `plot_surface` (color, alpha, ...). Returns the
    mesh points (P, 3), e.g. for axis limits."""
    c = np.asarray(center, dtype=float)
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    # Two unit vectors across the axis: cross with the world axis least aligned with it.
    u = np.cross(a, np.eye(3)[int(np.argmin(np.abs(a)))])
    u /= np.linalg.norm(u)
    v = np.cross(a, u)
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


def render_frame(scenario: Scenario, trail: np.ndarray, x: np.ndarray, size=(480, 480),
                 sonar_range: float = 25.0, apex_deg: float = 140.0) -> np.ndarray:  # fmt: skip
    """(H, W, 3) uint8 frame: 3D view (depth down) of the scenario and the vehicle."""
    dpi = 80
    fig = plt.figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    ax = fig.add_subplot(projection="3d")
    path = scenario.path
    curve = path.position(np.linspace(0, path.length, 300))
    ax.plot(*curve.T, "k--", lw=1)
    uu, vv = np.meshgrid(np.linspace(0, 2 * np.pi, 12), np.linspace(0, np.pi, 7))
    sphere = np.stack([np.cos(uu) * np.sin(vv), np.sin(uu) * np.sin(vv), np.cos(vv)])
    for c, r in zip(scenario.obstacle_centers, scenario.obstacle_radii, strict=True):
        ax.plot_surface(*(c[:, None, None] + r * sphere), color="tab:red", alpha=0.3, lw=0)
    cyl = scenario.cylinders
    for k in range(cyl.count):
        draw_cylinder(ax, cyl.center[k], cyl.axis[k], cyl.radius[k], cyl.length[k], n=12,
                      color="tab:red", alpha=0.3)  # fmt: skip
    if len(trail):
        ax.plot(*np.asarray(trail).T, "tab:blue", lw=1.5)
    p = x[:3]
    R = Rzyx(x[3], x[4], x[5])
    half = np.radians(apex_deg / 2)
    for az, el in ((-half, half), (half, half), (half, -half), (-half, -half)):
        d_b = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), -np.sin(el)])
        ax.plot(*np.stack([p, p + sonar_range * R @ d_b]).T, color="tab:green", lw=0.6)
    ax.scatter(*p, color="tab:blue", s=20)
    pts = np.vstack([curve, p[None, :]])
    lo, hi = pts.min(0), pts.max(0)
    mid, rad = (lo + hi) / 2, max((hi - lo).max() / 2, 10.0)
    ax.set_xlim(mid[0] - rad, mid[0] + rad)
    ax.set_ylim(mid[1] - rad, mid[1] + rad)
    ax.set_zlim(mid[2] + rad, mid[2] - rad)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    fig.canvas.draw()
    frame = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return frame


def render_rollout(ro, out, fps: int = 10, every: int = 10, size=(480, 480)):
    """Animate a saved `Rollout` (one frame every `every` steps) to a GIF with Pillow.

    The sonar cone is drawn at each frame's attitude; obstacles and path come from the file."""
    from pathlib import Path

    from PIL import Image

    from auv3d.world.path import QPMIPath

    out = Path(out)
    if out.suffix.lower() != ".gif":
        raise ValueError(f"{out}: only .gif output is supported (Pillow writes it)")
    if every < 1 or fps < 1:
        raise ValueError("every and fps must be positive")
    scenario = Scenario(ro.scenario, QPMIPath(ro.waypoints), ro.x[0], ro.obstacle_centers,
                        ro.obstacle_radii, cylinders=ro.cylinders)  # fmt: skip
    idx = list(range(0, len(ro.x), every))
    if idx[-1] != len(ro.x) - 1:
        idx.append(len(ro.x) - 1)
    frames = [
        Image.fromarray(render_frame(scenario, ro.x[: k + 1, :3], ro.x[k], size)) for k in idx
    ]
    out.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(out, save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)
    return out
