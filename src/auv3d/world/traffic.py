"""Moving obstacles: traffic training levels and crossing, head-on and turning tests.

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

Level ``traffic_encounters`` (`TrafficEncounters`): the fixed tests' encounters, crossers, an
oncoming sphere with a school of fish, a turner on a track, with their numbers drawn, one per
episode; the fixed tests are the same builders at fixed numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auv3d.vehicle.current import CurrentParams
from auv3d.world.obstacles import check_cylinders, check_tracks, track_velocity
from auv3d.world.path import QPMIPath
from auv3d.world.scenarios import Scenario, ScenarioConfig, random_scenario, start_state

__all__ = ["LEVELS", "TESTS", "TrafficEncounters", "TrafficLevel"]

CRUISE = 1.5  # [m/s] the vehicle's commanded surge speed, for timing the encounters
HEAD_ON_MEETING = (65.0, 85.0)
"""Where along the 100 m path [m] `traffic_encounters` has its oncoming sphere meet a vehicle
at `CRUISE`. At least 15 m must remain to pass a sphere of up to 6 m and come back onto the
path by the goal; until 2026-12-24 the level drew the sphere's start instead (x U(110, 140) m),
which put 21 % of the head-on meetings within the last 10 m, at the goal or past it: the
candidate `encmix50-encft2` (seed 2, gate 40:0.6:10:0:2, 500 validation episodes) failed all
19 meetings beyond 95 m and 11 of 15 at 90-95 m, against 1 of 124 before 90 m
(experiments/seabed.md, "A level defect")."""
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


# --------------------------------------------------------------------------------------------
# Encounters on the straight 100 m path of the sphere-wall tests: the fixed tests are these
# builders at fixed numbers, the ``traffic_encounters`` level draws them
# --------------------------------------------------------------------------------------------

_STRAIGHT = ((0.0, 0.0, 0.0), (50.0, 0.0, 0.0), (100.0, 0.0, 0.0))
_FISH = np.array([(0, 0, 0), (2, 1, 0), (-2, 1, 1), (1, -2, -1), (-1, 2, -1), (2, -1, 1)],
                 dtype=float)  # fmt: skip
"""Offsets [m] of a school's six fish from its centre."""


def _crossers(name: str, x1: float, x2: float, r: float, speed: float, keel_x: float,
              keel_r: float, keel_length: float, keel_speed: float, keel_up: float,
              side: float = 1.0, timing: float = 1.0) -> Scenario:  # fmt: skip
    """Two spheres (radius r [m]) crossing the straight path at `speed` [m/s], the first from
    port (side 1; starboard with side -1), the second the other way, timed to reach it at x1
    and x2 [m] `timing` times as late as the vehicle at `CRUISE`; and a vessel's keel (a
    horizontal cylinder along x) crossing from the first sphere's side at `keel_speed`,
    meeting the path at keel_x, `keel_up` [m] above it."""
    path = QPMIPath(_STRAIGHT)
    t1, t2, t3 = (timing * x / CRUISE for x in (x1, x2, keel_x))
    centers = np.array([(x1, -side * speed * t1, 0.0), (x2, side * speed * t2, 0.0)])
    vel = np.array([(0.0, side * speed, 0.0), (0.0, -side * speed, 0.0)])
    cyl = check_cylinders([(keel_x, -side * keel_speed * t3, -keel_up)], [(1.0, 0.0, 0.0)],
                          [keel_r], [keel_length])  # fmt: skip
    return Scenario(name, path, start_state(path), centers, np.array([r, r]), cylinders=cyl,
                    obstacle_velocities=vel,
                    cylinder_velocities=np.array([(0.0, side * keel_speed, 0.0)]))  # fmt: skip


def _oncoming(name: str, x0: float, r: float, speed: float, fish_x: float, fish_y: float,
              fish_r: float, fish_speed: float) -> Scenario:  # fmt: skip
    """A sphere (radius r [m]) coming down the straight path at `speed` [m/s] from x0 [m], and
    a school of six fish (radius fish_r) centred at (fish_x, fish_y) coming the same way at
    `fish_speed`."""
    path = QPMIPath(_STRAIGHT)
    centers = np.vstack([[(x0, 0.0, 0.0)], np.array([(fish_x, fish_y, 0.0)]) + _FISH])
    radii = np.array([r] + [fish_r] * len(_FISH))
    vel = np.vstack([[(-speed, 0.0, 0.0)], np.tile((-fish_speed, 0.0, 0.0), (len(_FISH), 1))])
    return Scenario(name, path, start_state(path), centers, radii,
                    obstacle_velocities=vel)  # fmt: skip


def _turner(name: str, x_turn: float, lateral: float, lead: float, r: float,
            timing: float = 1.0) -> Scenario:  # fmt: skip
    """Another vehicle (a sphere, radius r [m]) on a survey track: `lead` [m] towards the
    vehicle on a line `lateral` [m] to starboard (port if negative), then a turn across the
    path at x_turn [m], at the speed that brings it onto the path `timing` times as late as
    the vehicle at `CRUISE`."""
    path = QPMIPath(_STRAIGHT)
    out = -math.copysign(40.0, lateral)
    center = np.array([x_turn + lead, lateral, 0.0])
    track = np.array([(x_turn, lateral, 0.0), (x_turn, out, 0.0)])
    speed = (lead + abs(lateral)) * CRUISE / (timing * x_turn)
    v = track_velocity(center, track, speed)[None]
    centers, radii = center[None], np.array([r])
    tracks = check_tracks({0: track}, {}, centers, v, np.zeros((0, 3)), None)
    return Scenario(name, path, start_state(path), centers, radii, obstacle_velocities=v,
                    tracks=tracks)  # fmt: skip


def crossing_traffic() -> Scenario:
    """Two spheres (r = 4 m) crossing the path at 1 m/s from port and from starboard, timed
    to reach it at x = 40 m and x = 70 m when the vehicle does, and a vessel's keel (a
    horizontal cylinder, r = 2 m, 20 m long, along x) crossing at 0.5 m/s at x = 55 m, 3 m
    above the path."""
    return _crossers("crossing_traffic", 40.0, 70.0, 4.0, 1.0, 55.0, 2.0, 20.0, 0.5, 3.0)


def head_on() -> Scenario:
    """A sphere (r = 5 m) coming down the path at 0.8 m/s from x = 125 m (past the goal), and
    a school of six 1 m fish from x = 80 m, 2 m to starboard, at 0.5 m/s."""
    return _oncoming("head_on", 125.0, 5.0, 0.8, 80.0, 2.0, 1.0, 0.5)


def turning_traffic() -> Scenario:
    """Another vehicle (a sphere, r = 3 m) on a survey track: it runs 25 m down a line
    parallel to the path, 25 m to starboard and towards the vehicle, then turns across the
    path at x = 50 m, at 1.5 m/s, timed to reach the path when the vehicle does (the
    autopilot, which ignores it, collides). Only the turn brings it onto the path: a
    controller that extrapolates its first leg sees it pass by."""
    return _turner("turning_traffic", 50.0, 25.0, 25.0, 3.0)


@dataclass(frozen=True)
class TrafficEncounters:
    """The ``traffic_encounters`` level (seeded): in each episode, with even odds, one of the
    fixed tests' encounters with its numbers drawn, to choose traffic agents on (validation)
    what the fixed tests ask:

    * crossers: spheres of r U(3, 5) m at U(0.7, 1.3) m/s meeting the path at x U(30, 50) and
      U(60, 80) m, the first from either side, and a keel (r U(1.5, 2.5) m, U(15, 25) m long)
      at U(0.3, 0.7) m/s meeting it at x U(45, 65) m, U(2, 4) m above it;
    * oncoming: a sphere of r U(4, 6) m coming down the path at U(0.5, 1.0) m/s, started so
      that a vehicle at `CRUISE` meets it at x U(65, 85) m (`HEAD_ON_MEETING`; the fixed test
      at 81.5 m), and a school of fish (r U(0.8, 1.2) m) centred U(-3, 3) m to one side at
      x U(70, 90) m, at U(0.3, 0.7) m/s;
    * a turner: a sphere of r U(2.5, 3.5) m running U(15, 35) m towards the vehicle on a line
      U(15, 35) m to either side, then turning across the path at x U(40, 60) m;

    the crossers and the turner timed U(0.85, 1.15) times as late as the vehicle at
    `CRUISE`. `kinds` limits the draw to some of the three (0 crossers, 1 oncoming, 2 the
    turner): ``traffic_turners`` is the turner alone, the encounters' collisions' main source
    (experiments/seabed.md), for practice; with all three the draws are the level's own."""

    terrain: bool = False
    noisy_current: bool = False
    kinds: tuple[int, ...] = (0, 1, 2)

    def __post_init__(self) -> None:
        k = self.kinds
        if not k or any(v not in (0, 1, 2) for v in k) or len(set(k)) != len(k):
            raise ValueError(f"traffic encounter kinds must be distinct values of 0, 1, 2, got "
                             f"{k!r}")  # fmt: skip

    def max_spheres(self, config: ScenarioConfig) -> int:
        return 1 + len(_FISH)

    def max_cylinders(self, config: ScenarioConfig) -> int:
        return 1

    def max_waypoints(self, config: ScenarioConfig) -> int:
        return len(_STRAIGHT)

    def sample(self, rng: np.random.Generator, config: ScenarioConfig,
               current_params: CurrentParams | None = None) -> Scenario:  # fmt: skip
        """One episode (in still water: `current_params` is not used)."""
        kind = self.kinds[int(rng.integers(len(self.kinds)))]
        side = 1.0 if rng.random() < 0.5 else -1.0
        timing = rng.uniform(0.85, 1.15)
        if kind == 0:
            return _crossers("traffic_encounters/crossing", rng.uniform(30, 50),
                             rng.uniform(60, 80), rng.uniform(3, 5), rng.uniform(0.7, 1.3),
                             rng.uniform(45, 65), rng.uniform(1.5, 2.5), rng.uniform(15, 25),
                             rng.uniform(0.3, 0.7), rng.uniform(2, 4), side,
                             timing)  # fmt: skip
        if kind == 1:  # started where a vehicle at CRUISE meets it at x = meet
            meet, r, speed = rng.uniform(*HEAD_ON_MEETING), rng.uniform(4, 6), rng.uniform(0.5, 1)
            return _oncoming("traffic_encounters/head_on", meet * (CRUISE + speed) / CRUISE, r,
                             speed, rng.uniform(70, 90), rng.uniform(-3, 3),
                             rng.uniform(0.8, 1.2), rng.uniform(0.3, 0.7))  # fmt: skip
        return _turner("traffic_encounters/turning", rng.uniform(40, 60),
                       side * rng.uniform(15, 35), rng.uniform(15, 35), rng.uniform(2.5, 3.5),
                       timing)  # fmt: skip


LEVELS = {
    "traffic": TrafficLevel(),
    "traffic_encounters": TrafficEncounters(),
    "traffic_turners": TrafficEncounters(kinds=(2,)),
}
"""The traffic training levels."""


TESTS = {f.__name__: f for f in (crossing_traffic, head_on, turning_traffic)}
"""The traffic test scenarios."""
