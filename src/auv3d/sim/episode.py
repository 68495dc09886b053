"""The episode rules (model §7), in one place: when an episode ends, and why.

One compiled function, `episode_end`, decides for one vehicle after a step and returns the
end reason (an index into `END_REASONS`); the env kernel, `AUVBatch.end_reason`, the autopilot
demo (`auv3d.analysis.rollout`) and evaluation all read that code. In order of precedence:

* ``diverged``: the integration left the vehicle's physical envelope (NaN / inf, or a speed or
  rate no thrust-limited 1.6 m vehicle reaches: `EpisodeConfig.max_speed`, `max_rate`);
* ``collision``: closer than `safety_radius` to an obstacle surface, when collisions end the
  episode (`collision_terminates`, the default); otherwise the episode flies on, marked;
* ``success``: within `success_radius` of the last waypoint without any collision;
* ``end_of_path``: the closest point reached the end of the path (within `end_of_path_margin`);
* ``reward_floor``: the return without terminal penalties fell below `reward_floor`;
* ``time_limit``: `max_steps` steps.

The first four terminate the episode, the last two truncate it (Gymnasium's distinction: a
truncated episode could have gone on). `check_start` rejects starts that would end (or be
meaningless) at the first step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from numba import njit

from auv3d.world.scenarios import MAX_START_SPEED

__all__ = [
    "END_REASONS",
    "EpisodeConfig",
    "EpisodeConsts",
    "check_start",
    "diverged",
    "episode_end",
    "is_terminal",
    "is_truncation",
]

END_REASONS = ("running", "diverged", "collision", "success", "end_of_path", "reward_floor",
               "time_limit")  # fmt: skip
RUNNING, DIVERGED, COLLISION, SUCCESS, END_OF_PATH, REWARD_FLOOR, TIME_LIMIT = range(7)


@dataclass(frozen=True)
class EpisodeConfig:
    """When an episode ends and what a collision does (model §7)."""

    success_radius: float = 1.0
    """Success: distance to the last waypoint below this [m] without any collision."""
    end_of_path_margin: float = 0.5
    """The episode ends when the progress is within this of the path's end parameter [m]."""
    safety_radius: float = 1.0
    """Collision: distance to an obstacle surface below this [m]."""
    reward_floor: float = -1000.0
    """The episode is truncated when the cumulative reward, terminal penalties excluded,
    drops below this."""
    max_steps: int = 4000
    """Time limit [steps] (truncation, not termination)."""
    collision_terminates: bool = True
    """End the episode at the first collision (default) or fly on, as the original did."""
    collision_penalty: float = -1000.0
    """Reward added at the first collision; as large as the reward floor, so ending an
    episode by a collision never pays better than any way of flying on."""
    max_speed: float = 20.0
    """Divergence: any linear velocity component relative to the water above this [m/s]. The
    vehicle cruises at 1.5 m/s and its thrust limit allows about 2 m/s, so only a numerical
    blow-up gets here."""
    max_rate: float = 10.0
    """Divergence: any angular rate above this [rad/s] (the fins turn it at well under 1)."""
    max_start_offset: float = 50.0
    """A start farther than this from the path [m] is refused at reset (the closest point
    would be meaningless; the task starts on the path)."""

    def __post_init__(self) -> None:
        if isinstance(self.max_steps, bool) or not isinstance(self.max_steps, int):
            raise ValueError(f"max_steps must be an integer, got {self.max_steps!r}")
        if not 1 <= self.max_steps <= 10**7:
            raise ValueError(f"max_steps must be in [1, 10^7], got {self.max_steps}")
        if not isinstance(self.collision_terminates, bool):
            raise ValueError(
                f"collision_terminates must be true or false, got {self.collision_terminates!r}"
            )
        for name in ("success_radius", "end_of_path_margin", "safety_radius"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {getattr(self, name)}")
        for name in ("max_speed", "max_rate", "max_start_offset"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ValueError(f"{name} must be finite and > 0, got {getattr(self, name)}")
        if not (math.isfinite(self.reward_floor) and self.reward_floor < 0):
            raise ValueError(f"reward_floor must be finite and < 0, got {self.reward_floor}")
        if not (math.isfinite(self.collision_penalty) and self.collision_penalty <= 0):
            raise ValueError(
                f"collision_penalty must be finite and <= 0, got {self.collision_penalty}"
            )

    def consts(self) -> EpisodeConsts:
        """The rules' numbers for the compiled code."""
        return EpisodeConsts(
            success_radius=float(self.success_radius), end_margin=float(self.end_of_path_margin),
            safety_radius=float(self.safety_radius), reward_floor=float(self.reward_floor),
            max_steps=int(self.max_steps), collision_terminates=bool(self.collision_terminates),
            penalty=float(self.collision_penalty), max_speed=float(self.max_speed),
            max_rate=float(self.max_rate),
        )  # fmt: skip


class EpisodeConsts(NamedTuple):
    """`EpisodeConfig` as the compiled rules read it."""

    success_radius: float
    end_margin: float
    safety_radius: float
    reward_floor: float
    max_steps: int
    collision_terminates: bool
    penalty: float
    max_speed: float
    max_rate: float


@njit(cache=True)
def diverged(x, finite, c):
    """True when state x (12,) = [eta, nu_r] is not finite (`finite` False) or outside the
    physical envelope: |u|, |v|, |w| > max_speed or |p|, |q|, |r| > max_rate."""
    if not finite:
        return True
    for j in range(6, 9):
        if not abs(x[j]) <= c.max_speed:  # also catches NaN
            return True
    for j in range(9, 12):
        if not abs(x[j]) <= c.max_rate:
            return True
    return False


@njit(cache=True)
def episode_end(is_diverged, collided, dist_end, progress, length, steps, shaped_return, c):
    """The end reason (an index into `END_REASONS`, 0 = running) of one vehicle after a step.

    collided: it has touched an obstacle in this episode; dist_end [m]: distance to the last
    waypoint; progress [m]: path parameter of the closest point, length [m] the path's;
    shaped_return: the return so far without terminal penalties; c an `EpisodeConsts`."""
    if is_diverged:
        return DIVERGED
    if collided and c.collision_terminates:
        return COLLISION
    if dist_end < c.success_radius and not collided:
        return SUCCESS
    if progress >= length - c.end_margin:
        return END_OF_PATH
    if shaped_return < c.reward_floor:
        return REWARD_FLOOR
    if steps >= c.max_steps:
        return TIME_LIMIT
    return RUNNING


@njit(cache=True, inline="always")
def is_terminal(reason):
    """Terminated (Gymnasium): diverged, collision, success or end of path."""
    return DIVERGED <= reason <= END_OF_PATH


@njit(cache=True, inline="always")
def is_truncation(reason):
    """Truncated (Gymnasium): the reward floor or the time limit."""
    return reason >= REWARD_FLOOR


def check_start(x0, offset: float, clearance: float, dist_end: float, c: EpisodeConfig,
                name: str = "scenario", goal_clearance: float = math.inf) -> None:  # fmt: skip
    """Refuse a start that would end, or mean nothing, at the first step, and a goal that
    cannot be reached without a collision: a ValueError naming the scenario and the reason.
    x0 (12,) the start state, offset [m] its distance to the path, clearance [m] to the
    nearest obstacle surface, dist_end [m] to the last waypoint, goal_clearance [m] from the
    last waypoint to the nearest obstacle surface."""
    for j, label in ((6, "u"), (7, "v"), (8, "w")):
        if not abs(x0[j]) <= c.max_speed:
            raise ValueError(f"{name}: start velocity {label} = {x0[j]} m/s is beyond max_speed "
                             f"= {c.max_speed} m/s")  # fmt: skip
    for j, label in ((9, "p"), (10, "q"), (11, "r")):
        if not abs(x0[j]) <= c.max_rate:
            raise ValueError(f"{name}: start rate {label} = {x0[j]} rad/s is beyond max_rate = "
                             f"{c.max_rate} rad/s")  # fmt: skip
    speed = math.sqrt(x0[6] ** 2 + x0[7] ** 2 + x0[8] ** 2)
    if speed > MAX_START_SPEED:  # the bound the sampled collision check relies on (EnvConfig)
        raise ValueError(f"{name}: start speed |(u, v, w)| = {speed:.4g} m/s is beyond "
                         f"{MAX_START_SPEED:g} m/s")  # fmt: skip
    if offset > c.max_start_offset:
        raise ValueError(f"{name}: the start is {offset:.1f} m from the path (more than "
                         f"max_start_offset = {c.max_start_offset} m)")  # fmt: skip
    if clearance < c.safety_radius:
        raise ValueError(
            f"{name}: the start is {clearance:.2f} m from an obstacle surface "
            f"(inside the safety radius {c.safety_radius} m): it collides at once"
        )
    if dist_end < c.success_radius:
        raise ValueError(
            f"{name}: the start is {dist_end:.2f} m from the last waypoint (inside "
            f"the success radius {c.success_radius} m): the path returns to it"
        )
    if goal_clearance < c.safety_radius:
        where = "inside an obstacle" if goal_clearance <= 0 else (
            f"{goal_clearance:.2f} m from an obstacle surface, inside the safety radius "
            f"{c.safety_radius} m")  # fmt: skip
        raise ValueError(f"{name}: the last waypoint (the goal) is {where}: reaching it is a "
                         "collision, so the episode cannot succeed")  # fmt: skip
