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
from auv3d.common.files import POLICY_FILES, controller_name  # noqa: E402
from auv3d.envs.render import (  # noqa: E402
    VIEWS,
    draw_obstacles,
    draw_terrain,
    obstacle_extent,
    set_equal_3d,
)
from auv3d.sim import guidance as gd  # noqa: E402
from auv3d.world.path import QPMIPath  # noqa: E402

__all__ = [
    "controller_label",
    "draw_obstacles",
    "error_zoom",
    "estimation_errors",
    "group_by_scene",
    "plot_estimation_errors",
    "plot_front",
    "plot_lambda_fits",
    "plot_robustness",
    "plot_sector_weights",
    "plot_sonar",
    "plot_timeseries",
    "plot_timeseries_compare",
    "plot_trajectory_3d",
    "same_scene",
]


def controller_label(ro: Rollout) -> str:
    """Who flew `ro`, for legends and titles: its ``label`` (set by `auv3d reproduce`), else the
    controller recorded by `evaluate` (`auv3d.common.files.controller_name`: the agent, or
    ``PPO`` for a training run's ``policy/``), task version and lambda_r."""
    meta = ro.meta
    if meta.get("label"):
        return str(meta["label"])
    name = meta.get("controller")
    if not name:
        return "controller not recorded"
    bits = [controller_name(name)]
    if meta.get("version"):
        bits.append(str(meta["version"]))
    if meta.get("lambda_r") is not None:
        bits.append(f"λ_r={float(meta['lambda_r']):g}")
    return " ".join(bits)


def _legend_labels(rollouts: Sequence[Rollout]) -> list[str]:
    """Controller labels, with the scenario where the figure mixes scenarios (same path) and
    the episode seed where one controller appears more than once."""
    names = [controller_label(ro) for ro in rollouts]
    mixed = len({ro.scenario for ro in rollouts}) > 1
    out = []
    for ro, name in zip(rollouts, names, strict=True):
        label = f"{name}, {ro.scenario}" if mixed else name
        if names.count(name) > 1 and not mixed and "seed" in ro.meta:
            label += f", seed {ro.meta['seed']}"
        out.append(label)
    # Two controllers under one label (two runs' PPO policies): the folder tells them apart
    base = list(out)
    for i, ro in enumerate(rollouts):
        who = {str(r.meta.get("controller")) for r, lb in zip(rollouts, base, strict=True)
               if lb == base[i]}  # fmt: skip
        if len(who) > 1 and not ro.meta.get("label") and ro.meta.get("controller"):
            out[i] += f" ({_folder(ro.meta['controller'])})"
    return out


def _folder(controller: str) -> str:
    """The folder that names a policy: the run folder of a ``<run>/policy``."""
    p = Path(str(controller))
    if p.name in POLICY_FILES:
        p = p.parent
    return p.parent.name if p.name == "policy" else p.name


def same_scene(a: Rollout, b: Rollout) -> bool:
    """Whether two rollouts flew the same path among the same obstacles."""
    return (a.waypoints.shape == b.waypoints.shape and np.allclose(a.waypoints, b.waypoints)
            and a.obstacle_radii.shape == b.obstacle_radii.shape
            and np.allclose(a.obstacle_radii, b.obstacle_radii)
            and np.allclose(a.obstacle_centers, b.obstacle_centers))  # fmt: skip


def group_by_scene(rollouts: Sequence[Rollout]) -> list[list[int]]:
    """Indices of `rollouts` grouped by scene (`same_scene`), in order of first appearance."""
    groups: list[list[int]] = []
    for i, ro in enumerate(rollouts):
        for g in groups:
            if same_scene(rollouts[g[0]], ro):
                g.append(i)
                break
        else:
            groups.append([i])
    return groups


def _view_axes(ax, view: str, adjustable: str = "datalim") -> None:
    ax.set_aspect("equal", adjustable=adjustable)
    ax.grid(alpha=0.3)
    ax.set_xlabel("north x [m]")
    if view == "xy":
        ax.set_ylabel("east y [m]")
        ax.invert_yaxis()  # seen from above (z down, into the page)
        ax.set_title("top view (from above)", fontsize=10)
    else:
        ax.set_ylabel("down z [m]")
        ax.invert_yaxis()  # depth down
        ax.set_title("side view (from port, -y)", fontsize=10)


def plot_trajectory_3d(rollouts: Sequence[Rollout], out: str | Path, title: str = "") -> Path:
    """Path, waypoints, obstacles and each rollout's trajectory: a 3D view (equal axes), the
    top (x-y) and side (x-z) views, which show whether a vehicle passed over, under or beside
    an obstacle, and the tracking error against the path parameter (zoomed: metres, where
    the 3D view shows tens of metres). Every trajectory is labelled with its controller.

    All rollouts must share one scene (path and obstacles; `same_scene`): drawing them on the
    first one's scene would mislead, so anything else is a `ValueError` (`group_by_scene`
    splits a list)."""
    if not rollouts:
        raise ValueError("no rollouts to plot")
    first = rollouts[0]
    other = [ro.scenario for ro in rollouts if not same_scene(first, ro)]
    if other:
        raise ValueError(f"rollouts of different scenes ({first.scenario} and "
                         f"{', '.join(sorted(set(other)))}: other path or obstacles) cannot "
                         "share one trajectory figure; plot them separately")  # fmt: skip
    labels = _legend_labels(rollouts)
    fig = plt.figure(figsize=(16, 9))
    grid = fig.add_gridspec(3, 2, width_ratios=(1.25, 1), hspace=0.45, wspace=0.15)
    ax = fig.add_subplot(grid[:, 0], projection="3d")
    views = {"xy": fig.add_subplot(grid[0, 1]), "xz": fig.add_subplot(grid[1, 1])}
    ax_err = fig.add_subplot(grid[2, 1])
    path = QPMIPath(first.waypoints)
    curve = path.position(np.linspace(0, path.length, 500))
    ax.plot(*curve.T, "k--", lw=1.2, label="path")
    ax.scatter(*first.waypoints.T, c="k", marker="o", s=18, label="waypoints")
    draw_obstacles(ax, first, "3d", tracks=True, terrain=False)  # the seabed: below
    pts = [curve, obstacle_extent(first)]
    for view, vax in views.items():
        i, j = VIEWS[view]
        vax.plot(curve[:, i], curve[:, j], "k--", lw=1.0)
        vax.plot(first.waypoints[:, i], first.waypoints[:, j], "ko", ms=3)
        draw_obstacles(vax, first, view, tracks=True)
    for ro, label in zip(rollouts, labels, strict=True):
        (line,) = ax.plot(*ro.x[:, :3].T, lw=1.8, label=label)
        colour = line.get_color()
        for view, vax in views.items():
            i, j = VIEWS[view]
            vax.plot(ro.x[:, i], ro.x[:, j], color=colour, lw=1.4)
        ax_err.plot(ro.track[:, gd.U], ro.tracking_error, color=colour, lw=1.2)
        pts.append(ro.x[:, :3])
    set_equal_3d(ax, np.vstack(pts))
    if first.terrain is not None:  # cropped to the cube (3D axes do not clip)
        draw_terrain(ax, first.terrain, "3d", box=(ax.get_xlim(), ax.get_ylim(), ax.get_zlim()))
    for view, vax in views.items():
        _view_axes(vax, view)
    ax_err.set_xlabel("path parameter u [m]")
    ax_err.set_ylabel("tracking error |ε| [m]")
    top = error_zoom([ro.tracking_error for ro in rollouts])
    peak = max((float(np.max(ro.tracking_error)) for ro in rollouts if len(ro.t)), default=0.0)
    clipped = f"; axis cut at {top:.1f} m, peak {peak:.0f} m" if peak > top else ""
    ax_err.set_title(f"tracking error along the path (zoomed{clipped})", fontsize=10)
    ax_err.set_ylim(0, top)
    ax_err.grid(alpha=0.3)
    ax.set_xlabel("north x [m]")
    ax.set_ylabel("east y [m]")
    ax.set_zlabel("down z [m]")
    names = sorted({controller_label(ro) for ro in rollouts})
    who = names[0] if len(names) == 1 else f"{len(names)} controllers"
    ax.set_title(f"{title or first.scenario}: {who}")
    ax.legend(loc="upper left", fontsize=8)
    return _save(fig, out, dpi=100)


def error_zoom(errors: Sequence[np.ndarray]) -> float:
    """The top of a tracking-error axis that zooms to the runs that hold the path: 1.2 times
    the median over runs of each run's 95th percentile, at least 1 m and never above the
    largest error (a run that leaves the path, to avoid an obstacle or after a failure,
    then runs off the top instead of flattening every other curve)."""
    errors = [np.asarray(e, dtype=float) for e in errors if len(e)]
    if not errors:
        return 1.0
    p95 = [float(np.percentile(e, 95)) for e in errors]
    peak = max(float(np.max(e)) for e in errors)
    return float(min(max(1.2 * np.median(p95), 1.0), max(peak * 1.05, 1.0)))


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
    (thrust,) = ax2.plot(t, ro.thrust, "k:", lw=1, label="thrust (right axis)")
    ax2.set_ylabel("thrust [N]")
    fin_lines = [*ax.get_lines(), thrust]  # the twin axis's line in the fins' legend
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
    axes[2].legend(fin_lines, [ln.get_label() for ln in fin_lines], loc="upper right", fontsize=8)
    axes[0].set_title(f"{ro.scenario}: {controller_label(ro)}, {ro.meta.get('end_reason', '')}")
    return _save(fig, out)


def _save(fig, out: str | Path, dpi: int = 100) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return out


def plot_timeseries_compare(rollouts: Sequence[Rollout], out: str | Path) -> Path:
    """Tracking error, roll and fin angles of several rollouts (same scenario) over time."""
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    labels = _legend_labels(rollouts)
    for ro, label in zip(rollouts, labels, strict=True):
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
    names = dict.fromkeys(controller_label(ro) for ro in rollouts)
    axes[0].set_title(f"{rollouts[0].scenario}: " + ", ".join(names))
    return _save(fig, out)


def plot_sonar(ro: Rollout, out: str | Path, scan: int | None = None,
               range_m: float | None = None) -> Path:  # fmt: skip
    """One sonar scan of a rollout: the closeness image (seen from behind the vehicle, row 0
    up, port left) with a labelled colour bar, and its rays (red: hit) in 3D and in the top
    and side views, among the obstacles. `scan` defaults to the scan that sees most; the
    range and apex angle come from the rollout (`evaluate` records them), else 25 m / 140 deg."""
    from auv3d.sensors.sonar import SonarConfig, ray_directions
    from auv3d.vehicle.rotations import Rzyx

    if len(ro.sonar) == 0:
        raise ValueError("the rollout holds no sonar scans")
    if scan is None:  # the scan that sees most
        scan = int(np.argmin(ro.sonar.reshape(len(ro.sonar), -1).mean(axis=1)))
    if not -len(ro.sonar) <= scan < len(ro.sonar):
        raise ValueError(f"scan {scan} out of range: the rollout holds {len(ro.sonar)} scans")
    range_m = float(range_m if range_m is not None else ro.meta.get("sonar_range_m", 25.0))
    apex = float(ro.meta.get("sonar_apex_deg", 140.0))
    dist = ro.sonar[scan]
    k = int(np.searchsorted(ro.t, ro.sonar_t[scan] - 1e-9))
    x = ro.x[min(k, len(ro.x) - 1)]
    fig = plt.figure(figsize=(14, 10))
    grid = fig.add_gridspec(2, 2, hspace=0.3, wspace=0.2)
    ax = fig.add_subplot(grid[0, 0])
    half = apex / 2
    im = ax.imshow(np.clip(1 - dist / range_m, 0, 1), cmap="magma", vmin=0, vmax=1,
                   extent=(-half, half, -half, half))  # fmt: skip
    ax.set_xlabel("azimuth [deg] (port < 0 < starboard)")
    ax.set_ylabel("elevation [deg] (up > 0)")
    ax.set_title(f"closeness at t = {ro.sonar_t[scan]:.1f} s")
    fig.colorbar(im, ax=ax, fraction=0.046,
                 label=f"closeness 1 - d / {range_m:g} m (0: nothing in range)")  # fmt: skip
    config = SonarConfig(n_rows=dist.shape[0], n_cols=dist.shape[1], apex_deg=apex,
                         range_m=range_m)  # fmt: skip
    d_n = ray_directions(config) @ Rzyx(x[3], x[4], x[5]).T
    p = x[:3]
    ends = p + dist[..., None] * d_n  # (rows, cols, 3)
    hit = dist < range_m
    near = (p, range_m + 5)  # obstacles the sonar can reach (and a margin)
    ax3 = fig.add_subplot(grid[0, 1], projection="3d")
    views = {"xy": fig.add_subplot(grid[1, 0]), "xz": fig.add_subplot(grid[1, 1])}
    t_scan = float(ro.sonar_t[scan])  # moving obstacles where the scan saw them
    draw_obstacles(ax3, ro, "3d", color="tab:blue", alpha=0.15, near=near, resolution=(12, 7),
                   t=t_scan)  # fmt: skip
    for view, vax in views.items():
        draw_obstacles(vax, ro, view, color="tab:blue", alpha=0.15, near=near, t=t_scan)
    from matplotlib.collections import LineCollection
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    for hit_or_miss, style in ((False, ("tab:gray", 0.3, 0.3)), (True, ("tab:red", 0.7, 0.9))):
        colour, lw, alpha = style
        e = ends[hit == hit_or_miss]
        if len(e) == 0:  # (matplotlib cannot draw an empty 3D collection)
            continue
        segs = np.stack([np.broadcast_to(p, e.shape), e], axis=1)  # (rays, 2, 3)
        ax3.add_collection3d(Line3DCollection(segs, colors=colour, linewidths=lw, alpha=alpha))
        name = "rays hit" if hit_or_miss else "rays miss"
        for view, vax in views.items():
            i, j = VIEWS[view]
            vax.add_collection(LineCollection(segs[:, :, [i, j]], colors=colour, linewidths=lw,
                                              alpha=alpha, label=name))  # fmt: skip
    ax3.plot(*ro.x[: k + 1, :3].T, color="tab:green", lw=1.2, label="trajectory so far")
    for view, vax in views.items():
        i, j = VIEWS[view]
        vax.plot(ro.x[: k + 1, i], ro.x[: k + 1, j], color="tab:green", lw=1.2)
        vax.plot(p[i], p[j], "o", color="tab:green", ms=5)
        vax.set_xlim(p[i] - range_m - 2, p[i] + range_m + 2)
        vax.set_ylim(p[j] - range_m - 2, p[j] + range_m + 2)
        _view_axes(vax, view, adjustable="box")
    set_equal_3d(ax3, np.vstack([p - range_m, p + range_m]))
    ax3.set_xlabel("north x [m]")
    ax3.set_ylabel("east y [m]")
    ax3.set_zlabel("down z [m]")
    ax3.set_title(f"rays (red: hit, {int(hit.sum())} of {hit.size})")
    fig.suptitle(f"{ro.scenario}: sonar view, {controller_label(ro)}", fontsize=13)
    return _save(fig, out)


def plot_sector_weights(out: str | Path, apex_deg: float = 140.0, eps_oa: float = 0.05) -> Path:
    """beta_oa(theta, psi) = (1 - |theta|/70)(1 - |psi|/70) + eps_oa on a fine grid (model §5)."""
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
    """Success and collision rate [%] and tracking error [m] against lambda_r, with the fitted
    curves (`fits` from `auv3d.studies.reproduce.fit_trends`, rates fitted as fractions) and
    the paper's points (`paper`: lambda_r -> rates in % and errors per level). Where a fit has
    as many parameters as points, the panel says that it interpolates."""
    xs = np.linspace(0, 1, 200)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    data = (("success", success, "success rate [%]", 100.0),
            ("collision", collision, "collision rate [%]", 100.0),
            ("error", error, "mean tracking error [m]", 1.0))  # fmt: skip
    for ax, (name, ys, ylabel, scale) in zip(axes, data, strict=True):
        ax.plot(lams, scale * np.asarray(ys, dtype=float), "o", color="tab:blue", label="auv3d")
        fit = fits[name]
        p = fit["params"]
        if p is not None:
            curve = np.polyval(p, xs) if name == "success" else p[0] * np.exp(p[1] * xs) + p[2]
            label = fit["model"] + (" (interpolates)" if fit.get("interpolates") else " (fit)")
            ax.plot(xs, scale * curve, "-", color="tab:blue", alpha=0.6, label=label)
        if paper:
            pl = sorted(paper)
            ax.plot(pl, [np.mean(paper[lam][name]) for lam in pl], "s", color="tab:orange",
                    label="paper (Table 3)")  # fmt: skip
        ax.set_xlabel("λ_r")
        ax.set_ylabel(ylabel)
        title = ylabel.split(" [")[0]
        if fit.get("interpolates"):
            title += f"\n({fit.get('points')} points, 3 parameters: the curve interpolates)"
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("v0 agents against λ_r (averages over the four levels)", fontsize=12, y=1.04)
    return _save(fig, out)


def plot_robustness(
    settings: Sequence[str], rows: dict, out: str | Path, scenario: str = "expert"
) -> Path:
    """Success and collision rate [%] against the sensor setting (0 exact, 1 realistic, 2
    twice as bad, stress30 one 1 m fix every 30 s), one panel per controller, so that each
    controller's success stands beside the bounds of its own episodes.

    `rows`: label -> one metrics dict per setting (as `auv3d.analysis.navigation.
    evaluate_setting` returns). In each panel: success on the truth (solid, 95 % Wilson
    intervals), on the vehicle's estimate (dotted), the navigation bound of the same episodes
    (dashed) and the reachable bound (dash-dot: the same within the widest miss the
    end-of-path rule leaves winnable), both drawn where sensing is not exact, and the
    collision rate (red)."""
    n = len(rows)
    if n == 0:
        raise ValueError("plot_robustness needs at least one controller")
    ncols = min(n, 5)
    nrows = -(-n // ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(3.1 * ncols, 2.9 * nrows + 0.6),
                             sharex=True, sharey=True, squeeze=False)  # fmt: skip
    xs = np.arange(len(settings), dtype=float)
    noisy = np.array([s != "0" for s in settings])
    names = [{"stress30": "s30"}.get(s, s) for s in settings]

    def pct(ms, key):
        return np.array([100 * m[key] for m in ms])

    for ax, (label, ms) in zip(axes.flat[:n], rows.items(), strict=True):
        for key, colour, name in (("success", "C0", "success"), ("collision", "C3", "collision")):
            ys = pct(ms, f"{key}_rate")
            ci = np.array([[100 * v for v in m[f"{key}_ci95"]] for m in ms])
            ax.errorbar(xs, ys, yerr=np.abs(np.stack([ys - ci[:, 0], ci[:, 1] - ys])),
                        marker="o", markersize=4, capsize=2, color=colour, label=name)  # fmt: skip
        ax.plot(xs, pct(ms, "estimate_success_rate"), ":", marker=".", color="C0",
                label="success on the estimate")  # fmt: skip
        ax.plot(xs[noisy], pct(ms, "navigation_bound")[noisy], "--", color="k",
                label="navigation bound")  # fmt: skip
        ax.plot(xs[noisy], pct(ms, "reachable_bound")[noisy], "-.", color="0.45",
                label="reachable bound")  # fmt: skip
        ax.set_title(label, fontsize=8)
        ax.set_xticks(xs, names)
        ax.set_ylim(-3, 103)
        ax.grid(alpha=0.3)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("sensor setting")
    for ax in axes[:, 0]:
        ax.set_ylabel("rate [%]")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.tight_layout(rect=(0, 0, 1, 0.9))
    fig.legend(handles, labels, loc="upper center", ncol=len(labels), fontsize=8,
               bbox_to_anchor=(0.5, 0.95))  # fmt: skip
    fig.suptitle(f"Robustness to sensing and navigation errors ({scenario})", fontsize=12)
    return _save(fig, out)


LABEL_OFFSETS = ((5, 4), (5, -10), (-34, 4), (-34, -10), (5, 14), (5, -20), (-34, 14),
                 (-34, -20), (5, 24), (5, -30), (-34, 24), (-34, -30))  # fmt: skip


def _place_labels(ax, labels, size: float = 7.0) -> list:
    """Annotate points with short text labels without piling them up: each label takes the
    first offset of `LABEL_OFFSETS` (right, below, left, further out) where its box, in
    display points, overlaps no label placed before; one that finds none takes the last.
    Returns the annotations."""
    ax.figure.canvas.draw()  # settle the limits: boxes are measured in display points
    scale = 72.0 / ax.figure.dpi
    placed: list[tuple[float, float, float, float]] = []
    out = []
    for text, x, y, colour in labels:
        px, py = (v * scale for v in ax.transData.transform((x, y)))
        w, h = 0.6 * size * len(text), size + 1
        for dx, dy in LABEL_OFFSETS:
            box = (px + dx, py + dy, px + dx + w, py + dy + h)
            if not any(box[0] < b[2] and b[0] < box[2] and box[1] < b[3] and b[1] < box[3]
                       for b in placed):  # fmt: skip
                break
        placed.append(box)
        out.append(ax.annotate(text, (x, y), textcoords="offset points", xytext=(dx, dy),
                               fontsize=size, color=colour))  # fmt: skip
    return out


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
    labels: list = []  # (text, x, y, colour) of one panel, placed once its limits are known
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
                    labels.append((f"λ={lam:g}", xi, yi, colour))
        ax.set_xlabel("mean tracking error [m] (average over the four levels)")
        ax.set_ylabel(ylabel)
        ax.set_ylim(-5, 105)
        _place_labels(ax, labels)
        labels.clear()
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
