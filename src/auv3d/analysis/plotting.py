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

from auv3d.analysis.rollout import Rollout  # noqa: E402
from auv3d.sim import guidance as gd  # noqa: E402
from auv3d.world.path import QPMIPath  # noqa: E402

__all__ = [
    "estimation_errors",
    "plot_estimation_errors",
    "plot_front",
    "plot_lambda_fits",
    "plot_sector_weights",
    "plot_sonar",
    "plot_timeseries",
    "plot_timeseries_compare",
    "plot_trajectory_3d",
]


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


def _save(fig, out: str | Path, dpi: int = 100) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return out


def plot_timeseries_compare(rollouts: Sequence[Rollout], out: str | Path) -> Path:
    """Tracking error, roll and fin angles of several rollouts (same scenario) over time."""
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for ro in rollouts:
        label = ro.meta.get("label", ro.scenario)
        axes[0].plot(ro.t, ro.tracking_error, label=label)
        axes[1].plot(ro.t, np.degrees(ro.fins[:, 0]), label=f"{label} rudder")
        axes[2].plot(ro.t, np.degrees(ro.fins[:, 1]), label=f"{label} elevator")
    axes[0].set_ylabel("tracking error [m]")
    axes[1].set_ylabel("rudder [deg]")
    axes[2].set_ylabel("elevator [deg]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[0].set_title(rollouts[0].scenario)
    return _save(fig, out)


def plot_sonar(ro: Rollout, out: str | Path, scan: int | None = None,
               range_m: float = 25.0) -> Path:  # fmt: skip
    """One sonar scan: the closeness image (as seen from behind) and the rays in 3D."""
    from auv3d.sensors.sonar import ray_directions
    from auv3d.vehicle.rotations import Rzyx

    if len(ro.sonar) == 0:
        raise ValueError("the rollout holds no sonar scans")
    if scan is None:  # the scan that sees most
        scan = int(np.argmin(ro.sonar.reshape(len(ro.sonar), -1).mean(axis=1)))
    dist = ro.sonar[scan]
    k = int(round(ro.sonar_t[scan] / (ro.t[1] - ro.t[0]))) if len(ro.t) > 1 else 0
    x = ro.x[min(k, len(ro.x) - 1)]
    fig = plt.figure(figsize=(12, 5))
    ax = fig.add_subplot(1, 2, 1)
    im = ax.imshow(np.clip(1 - dist / range_m, 0, 1), cmap="magma", vmin=0, vmax=1,
                   extent=(-75, 75, -75, 75))  # fmt: skip
    ax.set_xlabel("azimuth [deg] (port < 0 < starboard)")
    ax.set_ylabel("elevation [deg]")
    ax.set_title(f"closeness at t = {ro.sonar_t[scan]:.0f} s")
    fig.colorbar(im, ax=ax, fraction=0.046)
    ax3 = fig.add_subplot(1, 2, 2, projection="3d")
    d_n = ray_directions() @ Rzyx(x[3], x[4], x[5]).T
    p = x[:3]
    hit = dist < range_m
    for j in range(dist.shape[0]):
        for i in range(dist.shape[1]):
            end = p + dist[j, i] * d_n[j, i]
            ax3.plot(*np.stack([p, end]).T, color="tab:red" if hit[j, i] else "tab:gray",
                     lw=0.6 if hit[j, i] else 0.3, alpha=0.9 if hit[j, i] else 0.3)  # fmt: skip
    uu, vv = np.meshgrid(np.linspace(0, 2 * np.pi, 12), np.linspace(0, np.pi, 7))
    sphere = np.stack([np.cos(uu) * np.sin(vv), np.sin(uu) * np.sin(vv), np.cos(vv)])
    near = np.linalg.norm(ro.obstacle_centers - p, axis=1) < range_m + ro.obstacle_radii + 5
    for c, r in zip(ro.obstacle_centers[near], ro.obstacle_radii[near], strict=True):
        ax3.plot_surface(*(c[:, None, None] + r * sphere), color="tab:blue", alpha=0.15, lw=0)
    _set_equal_3d(ax3, np.vstack([p - range_m, p + range_m]))
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z [m]")
    ax3.set_title("rays (red: hit)")
    return _save(fig, out)


def plot_sector_weights(out: str | Path, apex_deg: float = 140.0, eps_oa: float = 0.05) -> Path:
    """beta_oa(theta, psi) = (1 - |theta|/70)(1 - |psi|/70) + eps_oa on a fine grid (spec §5)."""
    half = apex_deg / 2
    a = np.linspace(-half, half, 141)
    beta = (1 - np.abs(a)[:, None] / half) * (1 - np.abs(a)[None, :] / half) + eps_oa
    fig, ax = plt.subplots(figsize=(6, 5))
    im = ax.imshow(beta, extent=(-half, half, -half, half), cmap="viridis", origin="lower")
    fig.colorbar(im, ax=ax, label="β_oa")
    ax.set_xlabel("azimuth ψ [deg]")
    ax.set_ylabel("elevation θ [deg]")
    ax.set_title("obstacle-reward sector weight")
    return _save(fig, out)


def plot_lambda_fits(lams, success, collision, error, fits: dict, out: str | Path,
                     paper: dict | None = None) -> Path:  # fmt: skip
    """Success, collision rate and tracking error against lambda_r with the fitted curves."""
    xs = np.linspace(0, 1, 200)
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    data = (("success", success, "success rate"), ("collision", collision, "collision rate"),
            ("error", error, "tracking error [m]"))  # fmt: skip
    for ax, (name, ys, ylabel) in zip(axes, data, strict=True):
        ax.plot(lams, ys, "o", color="tab:blue", label="auv3d")
        p = fits[name]["params"]
        if p is not None:
            curve = np.polyval(p, xs) if name == "success" else p[0] * np.exp(p[1] * xs) + p[2]
            ax.plot(xs, curve, "-", color="tab:blue", alpha=0.6, label=fits[name]["model"])
        if paper:
            pl = sorted(paper)
            scale = 1.0 if name == "error" else 0.01
            ax.plot(pl, [np.mean(paper[lam][name]) * scale for lam in pl], "s", color="tab:orange",
                    label="paper")  # fmt: skip
        ax.set_xlabel("λ_r")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    return _save(fig, out)


def plot_front(curves: Sequence[dict], out: str | Path, points: Sequence[dict] = ()) -> Path:
    """The trade-off front: success rate (left) and collision rate (right) against the mean
    tracking error, one line per entry of `curves` (sorted by lambda_r), markers only for
    `points`; every marker labelled with its lambda_r.

    Each entry: ``label``, ``error`` [m], ``success`` and ``collision`` (fractions), lists of
    equal length, ``lambda_r`` (a list, or None for no labels), optionally ``error_std``,
    ``success_std`` and ``collision_std`` (error bars)."""
    fig, axes = plt.subplots(1, 2, figsize=(13, 5))
    styles = [(c, True) for c in curves] + [(p, False) for p in points]
    markers = "osD^v<>ph*"
    panels = (("success", "success rate [%]"), ("collision", "collision rate [%]"))
    for ax, (key, ylabel) in zip(axes, panels, strict=True):
        for i, (s, line) in enumerate(styles):
            lams = s.get("lambda_r")
            order = np.argsort(lams) if lams is not None else np.arange(len(s["error"]))
            x = np.asarray(s["error"], dtype=float)[order]
            y = 100 * np.asarray(s[key], dtype=float)[order]

            def err(name, scale, s=s, order=order):
                v = s.get(name)
                return None if v is None else np.nan_to_num(scale * np.asarray(v, float)[order])

            fmt = markers[i % len(markers)] + ("-" if line else "")
            art = ax.errorbar(x, y, xerr=err("error_std", 1.0), yerr=err(f"{key}_std", 100.0),
                              fmt=fmt, ms=7, capsize=3, lw=1.5, label=s["label"],
                              mfc="none" if not line else None)  # fmt: skip
            colour = art[0].get_color()
            if lams is not None:
                for lam, xi, yi in zip(np.asarray(lams)[order], x, y, strict=True):
                    ax.annotate(f"λ={lam:g}", (xi, yi), textcoords="offset points",
                                xytext=(5, 4), fontsize=7, color=colour)  # fmt: skip
        ax.set_xlabel("mean tracking error [m] (average over the four levels)")
        ax.set_ylabel(ylabel)
        ax.set_ylim(-5, 105)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    axes[0].set_title("success against tracking error")
    axes[1].set_title("collision against tracking error")
    return _save(fig, out)


def estimation_errors(ro: Rollout) -> dict[str, np.ndarray]:
    """Estimate minus truth per sample of a rollout recorded with sensor noise on: horizontal
    position [m], depth [m], heading [deg], current (norm) [m/s], course error chi_err [deg]."""
    if ro.meas.shape[0] != ro.x.shape[0]:
        raise ValueError("this rollout holds no state estimate (recorded with sensor noise 0)")
    m, x = ro.meas, ro.x
    wrap = np.angle(np.exp(1j * (m[:, 5] - x[:, 5])))
    return {
        "position_m": np.hypot(m[:, 0] - x[:, 0], m[:, 1] - x[:, 1]),
        "depth_m": m[:, 2] - x[:, 2],
        "heading_deg": np.degrees(wrap),
        "current_m_s": np.linalg.norm(m[:, 12:15] - ro.v_c_n, axis=1),
        "chi_err_deg": np.degrees(
            np.angle(np.exp(1j * (ro.track_est[:, gd.CHI_ERR] - ro.track[:, gd.CHI_ERR])))
        ),
    }


def plot_estimation_errors(ro: Rollout, out: str | Path) -> Path:
    """Navigation errors (estimate - truth) over time: position, depth, heading, current and
    the course error the observation carries (`estimation_errors`)."""
    err = estimation_errors(ro)
    labels = {"position_m": "horizontal position [m]", "depth_m": "depth [m]",
              "heading_deg": "heading [deg]", "current_m_s": "current |error| [m/s]",
              "chi_err_deg": "course error χ̃ [deg]"}  # fmt: skip
    fig, axes = plt.subplots(len(err), 1, figsize=(9, 2.2 * len(err)), sharex=True)
    for ax, (k, v) in zip(axes, err.items(), strict=True):
        ax.plot(ro.t, v, lw=1)
        ax.set_ylabel(labels[k], fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(f"{ro.scenario}: estimation error, noise {ro.meta.get('noise', '?')}")
    return _save(fig, out)
