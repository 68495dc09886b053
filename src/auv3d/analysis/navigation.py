"""What navigation allows: the navigation bound, and success judged on the vehicle's estimate.

Success is judged on the truth: the vehicle ends within the success radius of the goal. A
controller steers on its estimate, so when the estimate is off by more than that radius
across the path at the end, even a controller that flies the estimated path exactly to the
estimated goal misses the true goal. The *navigation bound* of a set of episodes is the
share of them whose final estimate is off the truth by less than the success radius normal
to the path's end tangent (the along-track part of the error only moves the point where the
vehicle stops). It bounds the success rate of any controller that steers on the estimate
(not exactly: an offset just under the radius can still end by the end-of-path rule first);
it says nothing about exact sensing, where it is 1.

The *reachable bound* is the same share at a smaller radius, the widest miss across the path
the episode rules let a controller turn into a success (`reachable_radius`): an episode also
ends when the truth's closest point on the path comes within `end_of_path_margin` m of the
path's end, so the truth must enter the success ball short of that plane, through a cap
whose widest section, at the plane, is sqrt(r^2 - m^2) across the path (0.87 m for the 1 m
radius and 0.5 m margin), from whatever direction it comes. A controller that brings its
estimate exactly onto the goal misses wherever the estimate is off by more than that across
the path. Neither bound is exact: a step of 0.15 m can carry the truth past the plane into
the ball, and the error still changes in the last second (experiments/terminal_clutter.md:
18-38 % of the episodes with a final error between 0.87 and 1 m succeed, 0-9 % of those
above 1 m).

*Success on the estimate* asks the question the vehicle asks: did the estimated position
come within the success radius of the goal, without a collision. It is measured on the
episodes as flown, and an episode ends when the *truth* arrives, often before the estimate
does; so it is a lower bound, and can sit below the success on the truth. Where it is low
and the navigation bound high, the controller misses its own goal; where both are high and
the truth's success is low, the navigation misses it.

Both read recorded episodes (`auv3d.analysis.rollout.Rollout`) with sensor noise on, whose
`meas` holds the estimate; under exact sensing the estimate is the truth.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from auv3d.world.path import QPMIPath

__all__ = [
    "end_normal_error",
    "estimate_success",
    "evaluate_setting",
    "navigation_bound",
    "navigation_summary",
    "reachable_radius",
    "setting_config",
]


def _estimate(ro) -> np.ndarray:
    """(T+1, 3) estimated NED position of a rollout (the truth under exact sensing)."""
    return ro.meas[:, :3] if len(ro.meas) else ro.x[:, :3]


def end_normal_error(ro) -> float:
    """|component of the final navigation error normal to the path at its end| [m]."""
    path = QPMIPath(ro.waypoints)
    t = path.derivative(path.length)
    t = t / np.linalg.norm(t)
    err = _estimate(ro)[-1] - ro.x[-1, :3]
    return float(np.linalg.norm(err - (err @ t) * t))


def estimate_success(ro, radius: float) -> bool:
    """Whether the estimated position came within `radius` [m] of the goal at some step of
    an episode that did not collide."""
    if ro.meta.get("end_reason") == "collision":  # a collision ends the episode
        return False
    return bool(_min_distance(_estimate(ro), ro.waypoints[-1]) < radius)


def _min_distance(points: np.ndarray, goal: np.ndarray) -> float:
    """Least distance [m] from `goal` to the polyline through `points` (T, 3): recorded
    samples lie one decision apart (v1: 0.75 m at 1.5 m/s), too far apart to take the
    nearest sample for the nearest approach."""
    if len(points) == 1:
        return float(np.linalg.norm(points[0] - goal))
    a, b = points[:-1], points[1:]
    ab = b - a
    L2 = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", goal - a, ab) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
    return float(np.linalg.norm(a + t[:, None] * ab - goal, axis=1).min())


def navigation_bound(rollouts, radius: float) -> float:
    """Share of `rollouts` whose final estimate is off the truth by less than `radius`
    across the path's end (module docstring)."""
    if not rollouts:
        raise ValueError("navigation_bound needs at least one rollout")
    return float(np.mean([end_normal_error(r) < radius for r in rollouts]))


def reachable_radius(radius: float, end_margin: float) -> float:
    """The widest final navigation error across the path [m] that a controller steering its
    estimate onto the goal can still win, sqrt(radius^2 - end_margin^2) for the success
    `radius` and the `end_of_path_margin` (module docstring); 0 where the margin is not
    smaller than the radius."""
    return math.sqrt(max(radius * radius - end_margin * end_margin, 0.0))


def navigation_summary(rollouts, radius: float, end_margin: float = 0.0) -> dict:
    """{navigation_bound, reachable_bound (the bound at `reachable_radius(radius,
    end_margin)`), estimate_success_rate, final_nav_error_m (median |estimate - truth| at the
    end)} of a set of episodes."""
    final = [float(np.linalg.norm(_estimate(r)[-1] - r.x[-1, :3])) for r in rollouts]
    return {
        "navigation_bound": navigation_bound(rollouts, radius),
        "reachable_bound": navigation_bound(rollouts, reachable_radius(radius, end_margin)),
        "estimate_success_rate": float(np.mean([estimate_success(r, radius) for r in rollouts])),
        "final_nav_error_m": float(np.median(final)),
    }


def evaluate_setting(policy, setting: str, scenario: str | Path = "expert", episodes: int = 100,
                     seed: int = 1000) -> dict:  # fmt: skip
    """`evaluate`'s metrics of `policy` at the named sensor setting
    (`auv3d.sensors.navigation.SETTINGS`: "0", "1", "2", "stress30"), with its
    `navigation_summary` merged in. The policy flies the environment it was trained in but
    for its sensors, which are the setting's, not the numbers it was trained with (the
    autopilot and other policies without one: the v0 defaults)."""
    from auv3d.analysis.evaluate import evaluate

    cfg = setting_config(getattr(policy, "env_config", None), setting)
    m, ros = evaluate(policy, scenario, episodes, seed, config=cfg, record=True)
    return m | navigation_summary(ros, cfg.episode.success_radius, cfg.episode.end_of_path_margin)


def setting_config(config, setting: str):
    """`config` (an `EnvConfig`; None: the v0 defaults) with its sensors at the named setting
    (`auv3d.sensors.navigation.SETTINGS`), but for the vehicle's own processing of its
    readings (`PROCESSING_FIELDS`: despeckling, seabed removal), which a policy keeps."""
    from auv3d.envs.gym_env import as_config
    from auv3d.sensors.navigation import PROCESSING_FIELDS, sensor_setting

    cfg = config or as_config(None)
    keep = {name: getattr(cfg.sensors, name) for name in PROCESSING_FIELDS}
    return cfg.replace(sensors=sensor_setting(setting).__dict__ | keep)
