"""Figures drawn from recorded rollouts (`Rollout` objects loaded from .npz files).

Headless (Agg backend). NED data are shown with depth down: the z axis is inverted so that
"up" on the page is up in the water.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from auv3d import guidance as gd  # noqa: E402
from auv3d.path import QPMIPath  # noqa: E402
from auv3d.rollout import Rollout  # noqa: E402

__all__ = ["plot_timeseries", "plot_trajectory_3d"]


def _set_equal_3d(ax, pts: np.ndarray) -> None:
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, half = (lo + hi) / 2, max((hi - lo).max() / 2, 1.0)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] + half, centre[2] - half)  # depth down
    ax.set_box_aspect((1, 1, 1))


def plot_trajectory_3d(rollouts: Sequence[Rollout], out: str | Path, title: str = "") -> Path:
    """Path, waypoints, obstacles (spheres) and each rollout's trajectory in one 3D view."""
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    first = rollouts[0]
    path = QPMIPath(first.waypoints)
    curve = path.position(np.linspace(0, path.length, 500))
    ax.plot(*curve.T, "k--", lw=1.2, label="path")
    ax.scatter(*first.waypoints.T, c="k", marker="o", s=18, label="waypoints")
    pts = [curve]
    uu, vv = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, np.pi, 12))
    sphere = np.stack([np.cos(uu) * np.sin(vv), np.sin(uu) * np.sin(vv), np.cos(vv)])
    for c, r in zip(first.obstacle_centers, first.obstacle_radii, strict=True):
        s = c[:, None, None] + r * sphere
        ax.plot_surface(*s, color="tab:red", alpha=0.25, linewidth=0)
        pts.append((c + r * np.eye(3)).reshape(-1, 3))
    for ro in rollouts:
        label = ro.meta.get("label", ro.scenario)
        ax.plot(*ro.x[:, :3].T, lw=1.8, label=label)
        pts.append(ro.x[:, :3])
    _set_equal_3d(ax, np.vstack(pts))
    ax.set_xlabel("north x [m]")
    ax.set_ylabel("east y [m]")
    ax.set_zlabel("down z [m]")
    ax.set_title(title or first.scenario)
    ax.legend(loc="upper left")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out


def plot_timeseries(ro: Rollout, out: str | Path) -> Path:
    """Attitude, velocities, fin angles and commands, tracking errors and current over time."""
    t = ro.t
    fig, axes = plt.subplots(5, 1, figsize=(9, 12), sharex=True)
    deg = np.degrees
    ax = axes[0]
    for i, name in zip((3, 4, 5), ("roll φ", "pitch θ", "yaw ψ"), strict=True):
        ax.plot(t, deg(ro.x[:, i]), label=name)
    ax.set_ylabel("attitude [deg]")
    ax = axes[1]
    for i, name in zip(range(6, 9), ("u_r", "v_r", "w_r"), strict=True):
        ax.plot(t, ro.x[:, i], label=name)
    ax.set_ylabel("relative velocity [m/s]")
    ax = axes[2]
    ax.plot(t, deg(ro.fins[:, 0]), label="rudder δ_r")
    ax.plot(t, deg(ro.fins[:, 1]), label="elevator δ_s")
    ax.set_ylabel("fin angle [deg]")
    ax2 = ax.twinx()
    ax2.plot(t, ro.thrust, "k:", lw=1, label="thrust")
    ax2.set_ylabel("thrust [N]")
    ax = axes[3]
    ax.plot(t, ro.track[:, gd.E], label="cross-track e")
    ax.plot(t, ro.track[:, gd.H], label="vertical-track h")
    ax.plot(t, ro.tracking_error, "k", lw=1, label="|ε|")
    ax.set_ylabel("tracking error [m]")
    ax = axes[4]
    for i, name in enumerate(("north", "east", "down")):
        ax.plot(t, ro.v_c_n[:, i], label=f"current {name}")
    ax.set_ylabel("current [m/s]")
    ax.set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"{ro.scenario}: {ro.meta.get('end_reason', '')}")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return out
