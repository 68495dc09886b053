"""Figures of the traps (issue 23), drawn from saved rollouts like every figure.

* `plot_escapes`: for each controller, its episodes of one dead end in 3D and from above,
  escapes (goal reached, no collision) in green, the rest in red;
* `plot_trap_gallery`: one episode of each trap kind, a panel each, from above.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from auv3d.analysis.plotting import _save  # noqa: E402
from auv3d.analysis.rollout import Rollout  # noqa: E402
from auv3d.envs.render import VIEWS, draw_obstacles, obstacle_extent, set_equal_3d  # noqa: E402
from auv3d.world.path import QPMIPath  # noqa: E402

__all__ = ["plot_escapes", "plot_trap_gallery"]


def _top(ax) -> None:
    ax.set_aspect("equal", adjustable="datalim")
    ax.invert_yaxis()  # seen from above (z down, into the page)
    ax.grid(alpha=0.3)
    ax.set_xlabel("north x [m]")
    ax.set_ylabel("east y [m]")


def _colour(ro: Rollout) -> str:
    return "tab:green" if ro.meta.get("success") else "tab:red"


def plot_escapes(groups: Mapping[str, Sequence[Rollout]], out: str | Path,
                 title: str = "dead end") -> Path:  # fmt: skip
    """A row per controller (label -> its rollouts of one scene): 3D view and top view of
    every trajectory, green where it escaped, red where not."""
    groups = {k: list(v) for k, v in groups.items() if v}
    if not groups:
        raise ValueError("no rollouts to plot")
    n = len(groups)
    fig = plt.figure(figsize=(11, 3.6 * n))
    for row, (label, ros) in enumerate(groups.items()):
        first = ros[0]
        ax = fig.add_subplot(n, 2, 2 * row + 1, projection="3d")
        top = fig.add_subplot(n, 2, 2 * row + 2)
        path = QPMIPath(first.waypoints)
        curve = path.position(np.linspace(0, path.length, 300))
        ax.plot(*curve.T, "k--", lw=1.0)
        top.plot(curve[:, 0], curve[:, 1], "k--", lw=1.0)
        draw_obstacles(ax, first, "3d", alpha=0.12, resolution=(10, 6))
        draw_obstacles(top, first, "xy", alpha=0.15)
        pts = [curve, obstacle_extent(first)]
        for ro in ros:
            ax.plot(*ro.x[:, :3].T, color=_colour(ro), lw=1.2)
            top.plot(ro.x[:, 0], ro.x[:, 1], color=_colour(ro), lw=1.2)
            pts.append(ro.x[:, :3])
        set_equal_3d(ax, np.vstack(pts))
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        won = sum(bool(ro.meta.get("success")) for ro in ros)
        ax.set_title(f"{label}: {won}/{len(ros)} escaped", fontsize=10)
        _top(top)
        top.set_title("top view", fontsize=10)
    fig.suptitle(f"{title}: green escaped (goal, no collision), red not")
    fig.tight_layout()
    return _save(fig, out, dpi=80)


def plot_trap_gallery(rollouts: Sequence[Rollout], out: str | Path) -> Path:
    """One panel per rollout (top view and side view stacked): a trap, the path through it
    and the trajectory flown; the panel title is the episode's scene name."""
    if not rollouts:
        raise ValueError("no rollouts to plot")
    n = len(rollouts)
    fig, axes = plt.subplots(2, n, figsize=(3.4 * n, 6.4), squeeze=False)
    for k, ro in enumerate(rollouts):
        path = QPMIPath(ro.waypoints)
        curve = path.position(np.linspace(0, path.length, 300))
        for r, view in enumerate(("xy", "xz")):
            ax = axes[r, k]
            i, j = VIEWS[view]
            ax.plot(curve[:, i], curve[:, j], "k--", lw=0.8)
            draw_obstacles(ax, ro, view, alpha=0.2)
            ax.plot(ro.x[:, i], ro.x[:, j], color=_colour(ro), lw=1.2)
            ax.set_aspect("equal", adjustable="datalim")
            ax.invert_yaxis()
            ax.grid(alpha=0.3)
            ax.set_xlabel("x [m]", fontsize=8)
            ax.set_ylabel("y [m]" if view == "xy" else "z [m]", fontsize=8)
        axes[0, k].set_title(ro.meta.get("scene", ro.scenario), fontsize=9)
    fig.suptitle("trap kinds: top view (above), side view (below); trajectory green = success")
    fig.tight_layout()
    return _save(fig, out, dpi=80)
