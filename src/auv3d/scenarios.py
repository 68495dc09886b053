"""Scenarios: paths, start states, currents (spec §8).

This module holds the fixed test scenarios used by the vehicle core and the demo; the random
training levels and obstacles are built on the same `Scenario` record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from auv3d.current import CurrentParams
from auv3d.path import QPMIPath

__all__ = ["Scenario", "start_state", "test_path", "test_path_current"]

TEST_PATH_WAYPOINTS = ((0, 0, 0), (50, 15, 5), (80, 5, -5), (120, 10, 0), (150, 0, 0))


def start_state(path: QPMIPath, position=None) -> np.ndarray:
    """At rest at `position` (default: the first waypoint), zero roll, pitch and yaw aligned
    with the path at its start (spec §8)."""
    chi_p, ups_p = path.direction_angles(0.0)
    p = path.waypoints[0] if position is None else np.asarray(position, dtype=float)
    x0 = np.zeros(12)
    x0[:3] = p
    x0[4], x0[5] = ups_p, chi_p
    return x0


@dataclass(frozen=True)
class Scenario:
    """One episode's world: path, start state, obstacles and current."""

    name: str
    path: QPMIPath
    x0: np.ndarray
    obstacle_centers: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    obstacle_radii: np.ndarray = field(default_factory=lambda: np.zeros(0))
    current: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Initial speed V0 [m/s], alpha_c [rad], beta_c [rad]."""
    current_params: CurrentParams | None = None
    """None: the current stays constant at V0."""


def test_path() -> Scenario:
    """Pure path following on the paper's fixed path, no current."""
    path = QPMIPath(TEST_PATH_WAYPOINTS)
    return Scenario("test_path", path, start_state(path))


def test_path_current() -> Scenario:
    """The same path in a constant current V = 0.75 m/s, alpha_c = pi/4, beta_c = pi/6."""
    path = QPMIPath(TEST_PATH_WAYPOINTS)
    return Scenario("test_path_current", path, start_state(path),
                    current=(0.75, math.pi / 4, math.pi / 6))  # fmt: skip
