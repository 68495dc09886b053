"""Moving obstacles: a traffic training level and crossing and head-on tests.

Spheres and cylinders move in straight lines at constant NED velocities
(`Scenario.obstacle_velocities`, `Scenario.cylinder_velocities`; in files, an obstacle's
``velocity``) or along waypoint tracks at a constant speed (`Scenario.tracks`; in files,
``track`` and ``speed``); the env moves them each step
(`auv3d.world.obstacles.advance_obstacles`), so the sonar and the collision rule see them
where they are. The agent is handed no velocity:
it sees only where its sonar frames put the obstacles, 1 Hz apart.

Training level ``traffic`` (seeded): the ``intermediate`` level's path and midpoint obstacle,
plus

* two crossers, r ~ U(3, 6) m at U(0.5, 1.2) m/s across the path (horizontal, either side),
  timed to reach the path at a point u ~ U(0.35, 0.8) L when the vehicle would (at 1.5 m/s,
  give or take 25 %);
* one head-on mover, r ~ U(3, 5) m, starting on the path at 0.8-0.95 L and coming down it at
  U(0.3, 0.8) m/s, 0-3 m to one side;
* a school of fish: 6 spheres of r ~ U(0.8, 1.5) m within 5 m of a centre, crossing the path
  together at U(0.3, 0.8) m/s, timed like the crossers.

Movers start at least 20 m from the vehicle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auv3d.vehicle.current import CurrentParams
from auv3d.world.obstacles import check_cylinders, check_tracks, track_velocity
from auv3d.world.path import QPMIPath
from auv3d.world.scenarios import Scenario, ScenarioConfig, random_scenario, start_state

__all__ = ["LEVELS", "TESTS", "TrafficLevel"]

CRUISE = 1.5  # [m/s] the vehicle's commanded surge speed, for timing the encounters
SCHOOL = 6  # fish in a school


def _tangent(path: QPMIPath, u: float) -> np.ndarray:
    chi, ups = path.direction_angles(u)
    return np.array([math.cos(ups) * math.cos(chi), math.cos(ups) * math.sin(chi), -math.sin(ups)])


def _crossing(rng, path: QPMIPath, speed, u: float):
    """(start centre, velocity) of a horizontal crossing that meets the path at u."""
    t = _tangent(path, u)
    side = np.array([-t[1], t[0], 0.0])
    side /= max(np.linalg.norm(side), 1e-9)
    v = side * speed * (1 if rng.random() < 0.5 else -1)
    t_meet = u / CRUISE * rng.uniform(0.75, 1.25)
    return path.position(u) - v * t_meet, v


@dataclass(frozen=True)
class TrafficLevel:
    """The ``traffic`` training level (module docstring)."""

    terrain: bool = False
    noisy_current: bool = False

    def max_spheres(self, config: ScenarioConfig) -> int:
        return 1 + 3 + SCHOOL

    def max_cylinders(self, config: ScenarioConfig) -> int:
        return 0

    def max_waypoints(self, config: ScenarioConfig) -> int:
        return config.n_waypoints

    def sample(self, rng: np.random.Generator, config: ScenarioConfig,
               current_params: CurrentParams | None = None) -> Scenario:  # fmt: skip
        """One episode (in still water: `current_params` is not used)."""
        base = random_scenario("intermediate", rng, config)
        path, L = base.path, base.path.length
        centers, radii = list(base.obstacle_centers), list(base.obstacle_radii)
        vel = [np.zeros(3) for _ in radii]
        for _ in range(2):
            c, v = _crossing(rng, path, rng.uniform(0.5, 1.2), rng.uniform(0.35, 0.8) * L)
            centers.append(c)
            radii.append(rng.uniform(3.0, 6.0))
            vel.append(v)
        u = rng.uniform(0.8, 0.95) * L
        t = _tangent(path, u)
        lateral = np.cross(t, [0.0, 0.0, 1.0])
        lateral /= max(np.linalg.norm(lateral), 1e-9)
        centers.append(path.position(u) + rng.uniform(-3, 3) * lateral)
        radii.append(rng.uniform(3.0, 5.0))
        vel.append(-t * rng.uniform(0.3, 0.8))
        c0, v = _crossing(rng, path, rng.uniform(0.3, 0.8), rng.uniform(0.35, 0.8) * L)
        for _ in range(SCHOOL):
            d = rng.normal(size=3)
            centers.append(c0 + d / np.linalg.norm(d) * rng.uniform(0, 5))
            radii.append(rng.uniform(0.8, 1.5))
            vel.append(v)
        centers, radii, vel = np.array(centers), np.array(radii), np.array(vel)
        # Movers keep 20 m from the start; the ones that would not are dropped
        start = base.x0[:3]
        keep = (np.linalg.norm(centers - start, axis=1) - radii >= 20.0) | ~vel.any(axis=1)
        return Scenario("traffic", path, base.x0, centers[keep], radii[keep],
                        obstacle_velocities=vel[keep],
                        dropped_obstacles=base.dropped_obstacles + int((~keep).sum()))  # fmt: skip


LEVELS = {"traffic": TrafficLevel()}
"""The traffic training levels."""


# --------------------------------------------------------------------------------------------
# Fixed tests: the straight 100 m path of the sphere-wall tests
# --------------------------------------------------------------------------------------------

_STRAIGHT = ((0.0, 0.0, 0.0), (50.0, 0.0, 0.0), (100.0, 0.0, 0.0))


def crossing_traffic() -> Scenario:
    """Two spheres (r = 4 m) crossing the path at 1 m/s from port and from starboard, timed
    to reach it at x = 40 m and x = 70 m when the vehicle does, and a vessel's keel (a
    horizontal cylinder, r = 2 m, 20 m long, along x) crossing at 0.5 m/s at x = 55 m, 3 m
    above the path."""
    path = QPMIPath(_STRAIGHT)
    t1, t2 = 40.0 / CRUISE, 70.0 / CRUISE
    centers = np.array([(40.0, -1.0 * t1, 0.0), (70.0, 1.0 * t2, 0.0)])
    vel = np.array([(0.0, 1.0, 0.0), (0.0, -1.0, 0.0)])
    t3 = 55.0 / CRUISE
    cyl = check_cylinders([(55.0, -0.5 * t3, -3.0)], [(1.0, 0.0, 0.0)], [2.0], [20.0])
    return Scenario("crossing_traffic", path, start_state(path), centers, np.array([4.0, 4.0]),
                    cylinders=cyl, obstacle_velocities=vel,
                    cylinder_velocities=np.array([(0.0, 0.5, 0.0)]))  # fmt: skip


def head_on() -> Scenario:
    """A sphere (r = 5 m) coming down the path at 0.8 m/s from x = 125 m (past the goal), and
    a school of six 1 m fish from x = 80 m, 2 m to starboard, at 0.5 m/s."""
    path = QPMIPath(_STRAIGHT)
    fish = np.array([(80.0, 2.0, 0.0)]) + np.array(
        [(0, 0, 0), (2, 1, 0), (-2, 1, 1), (1, -2, -1), (-1, 2, -1), (2, -1, 1)], dtype=float
    )
    centers = np.vstack([[(125.0, 0.0, 0.0)], fish])
    radii = np.array([5.0] + [1.0] * 6)
    vel = np.vstack([[(-0.8, 0.0, 0.0)], np.tile((-0.5, 0.0, 0.0), (6, 1))])
    return Scenario("head_on", path, start_state(path), centers, radii,
                    obstacle_velocities=vel)  # fmt: skip


def turning_traffic() -> Scenario:
    """Another vehicle (a sphere, r = 3 m) on a survey track: it runs 25 m down a line
    parallel to the path, 25 m to starboard and towards the vehicle, then turns across the
    path at x = 50 m, at 1.5 m/s, timed to reach the path when the vehicle does (the
    autopilot, which ignores it, collides). Only the turn brings it onto the path: a
    controller that extrapolates its first leg sees it pass by."""
    path = QPMIPath(_STRAIGHT)
    center, track, speed = np.array([75.0, 25.0, 0.0]), np.array([(50, 25, 0), (50, -40, 0)]), 1.5
    v = track_velocity(center, track, speed)[None]
    centers, radii = center[None], np.array([3.0])
    tracks = check_tracks({0: track}, {}, centers, v, np.zeros((0, 3)), None)
    return Scenario("turning_traffic", path, start_state(path), centers, radii,
                    obstacle_velocities=v, tracks=tracks)  # fmt: skip


TESTS = {f.__name__: f for f in (crossing_traffic, head_on, turning_traffic)}
"""The traffic test scenarios."""
