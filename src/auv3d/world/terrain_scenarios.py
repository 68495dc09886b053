"""Scenarios over the seabed (`auv3d.world.terrain`): a training level and three tests.

Training level ``terrain`` (seeded, one draw per episode):

* a near-horizontal path of 13 waypoints 25 m apart (absolute azimuth ~ U(-30, 30) deg);
* a generated seabed around it (`generate_terrain`: fractal noise, two seamounts, a ridge, a
  trench): one of `TerrainLevel.pool` (256) maps generated once each from their own seeds
  0 ... 255, picked per episode, so that a reset does not spend milliseconds generating one
  (the bench's random actions end an episode every few hundred steps); in half the episodes
  one more ridge across the path's midpoint, 10-20 m high (the path has to climb over it);
* each waypoint at the commanded altitude a ~ U(4, 8) m above the shallowest seabed within
  a quarter segment of it (`follow_waypoints`), the path's climbs and dives limited to 20 deg
  and raised wherever the smooth path between waypoints comes within 0.75 a of the floor;
* the start 0-10 m behind the first waypoint along x and 0-2 m above it.

Training level ``terrainmix``: half the episodes ``terrain``, half an open-water level with
obstacles (`TerrainMix`). Training level ``oceanmix``: 40 % ``terrain``, the rest spread evenly
over ``intermediate``, ``proficient``, ``advanced``, ``expert`` (with its noisy current) and
``traffic``, so that one batch holds every kind of episode an agent is asked to fly.
Training level ``seabedmix``: 25 % ``terrain``, 20 % ``canyons_seamounts``, the rest over
``oceanmix``'s open-water levels and ``traffic_encounters`` at twice their share (15.7 %), so
that no kind of episode is left to an earlier stage of the curriculum.
Level ``canyons_seamounts`` (`TerrainFeatures`): canyon transits and seamount crossings like the
fixed tests, their numbers drawn per episode, to choose on (validation) what must fly over walls
and flanks.

Tests (fixed): ``terrain_following`` (a generated seabed, the path at 6 m altitude; its
metric is the altitude error), ``canyon`` (a winding canyon, walls 28 m above the path) and
``seamount`` (a seamount whose summit rises 10 m above a straight path).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit

from auv3d.vehicle.current import CurrentParams
from auv3d.world.path import QPMIPath, path_eval, qpmi_geometry, random_waypoints
from auv3d.world.scenarios import (
    Scenario,
    ScenarioConfig,
    ScenarioSource,
    start_state,
)
from auv3d.world.terrain import (
    Terrain,
    TerrainConfig,
    check_terrain,
    generate_terrain,
    heights_along,
    shallowest_near,
    terrain_height,
)

__all__ = [
    "LEVELS",
    "MIX_LEVELS",
    "OCEAN_LEVELS",
    "SEABED_MIX_LEVELS",
    "TESTS",
    "TerrainFeatures",
    "TerrainLevel",
    "TerrainMix",
    "follow_waypoints",
]

MAX_CLIMB_DEG = 20.0  # steepest climb or dive between waypoints of a terrain-following path


def follow_waypoints(terrain: Terrain, xy: np.ndarray, altitude: float,
                     max_climb_deg: float = MAX_CLIMB_DEG) -> np.ndarray:  # fmt: skip
    """`follow_path`'s waypoints."""
    return follow_path(terrain, xy, altitude, max_climb_deg)[0]


def follow_path(terrain: Terrain, xy: np.ndarray, altitude: float,
                max_climb_deg: float = MAX_CLIMB_DEG) -> tuple[np.ndarray, QPMIPath]:  # fmt: skip
    """Waypoints (n, 3) at `altitude` [m] above the shallowest seabed node of the cells within
    a quarter segment of each of the horizontal points `xy` (n, 2), then only ever raised:
    climbs limited to `max_climb_deg`, and the QPMI path through them kept at least 0.75
    `altitude` above the floor (sampled every 2 m, the nearest waypoint raised by the
    deficit; up to 8 rounds). Returns the waypoints and the path through them. A point
    outside the terrain's grid is a ValueError."""
    xy = np.ascontiguousarray(xy, dtype=np.float64)
    below = heights_along(terrain, xy[:, 0], xy[:, 1])
    if np.isnan(below).any():
        k = int(np.flatnonzero(np.isnan(below))[0])
        raise ValueError(f"follow_path: point {k} {xy[k].tolist()} lies outside the terrain grid")
    geom = np.array([*terrain.origin, *terrain.spacing, 0.0])
    size = np.array(terrain.heights.shape, dtype=np.int64)
    z = _follow_depths(terrain.heights, geom, size, xy, below, float(altitude),
                       float(np.tan(math.radians(max_climb_deg))))  # fmt: skip
    wp = np.column_stack([xy, z])
    return wp, QPMIPath(wp)


@njit(cache=True)
def _follow_depths(h, geom, size, xy, below, altitude, tan_climb):
    """`follow_path`'s waypoint depths z (n,) for the points xy (n, 2) over the seabed
    (h, geom, size as in `auv3d.world.terrain`) whose depths below them are `below` (n,);
    tan_climb: the tangent of the steepest climb. Compiled (a terrain episode's reset ran it
    as ~40 NumPy calls) with the NumPy version's operations in its order, so the same draws
    give the same paths to the bit (tests/world/test_terrain_scenarios.py)."""
    n = xy.shape[0]
    seg = np.empty(n - 1)
    for k in range(n - 1):
        dx, dy = xy[k + 1, 0] - xy[k, 0], xy[k + 1, 1] - xy[k, 1]
        seg[k] = math.sqrt(dx * dx + dy * dy)
    reach = 0.25 * seg.max()
    z = np.empty(n)
    for k in range(n):
        # the shallowest node of the cells within `reach` of the point (a square: conservative)
        near = shallowest_near(h, geom, size, xy[k, 0], xy[k, 1], reach)
        z[k] = (near if near < below[k] else below[k]) - altitude
    rise = tan_climb * seg
    wp = np.empty((n, 3))
    wp[:, :2] = xy
    knots = np.empty(n)
    qc, qb, qa = np.empty((n - 2, 3)), np.empty((n - 2, 3)), np.empty((n - 2, 3))
    for _ in range(8):
        for k in range(1, n):  # forward, then backward: only raise (smaller z)
            c = z[k - 1] + rise[k - 1]
            z[k] = c if c < z[k] else z[k]
        for k in range(n - 2, -1, -1):
            c = z[k + 1] + rise[k]
            z[k] = c if c < z[k] else z[k]
        wp[:, 2] = z
        qpmi_geometry(wp, knots, qc, qb, qa)
        # the path sampled every ~2 m (numpy.linspace's points) and its altitude there
        length = knots[n - 1]
        m = int(length / 2) + 2
        step = length / (m - 1)
        px, py, alt = np.empty(m), np.empty(m), np.empty(m)
        low = False
        for i in range(m):
            u = float(i) * step + 0.0 if i < m - 1 else length
            (x, y, pz), _, _ = path_eval(knots, qc, qb, qa, n, u)
            inside, floor, _, _ = terrain_height(h, geom, size, x, y)
            px[i], py[i], alt[i] = x, y, (floor - pz if inside else math.nan)
            low |= alt[i] < 0.75 * altitude  # False for NaN: no seabed there
        if not low:
            return z
        # Raise the waypoint nearest each low sample by its deficit
        for i in range(m):
            if alt[i] < 0.75 * altitude:
                best, kb = math.inf, 0
                for k in range(n):
                    dx, dy = xy[k, 0] - px[i], xy[k, 1] - py[i]
                    d = math.sqrt(dx * dx + dy * dy)
                    if d < best:
                        best, kb = d, k
                z[kb] -= altitude - alt[i]
    return z


@dataclass(frozen=True)
class TerrainLevel:
    """The ``terrain`` training level (module docstring)."""

    n_waypoints: int = 13
    segment_length: float = 25.0
    max_azimuth_deg: float = 30.0
    altitude: tuple[float, float] = (4.0, 8.0)
    margin: float = 60.0
    """Seabed beyond the path's horizontal extent [m] (> the sonar's 25 m range)."""
    ridge_height: tuple[float, float] = (10.0, 20.0)
    terrain: bool = True
    noisy_current: bool = False
    generator: TerrainConfig = TerrainConfig()
    pool: int = 256
    """Base maps the episodes pick from (each generated once, from seed k, on first use)."""

    def max_spheres(self, config: ScenarioConfig) -> int:
        return 0

    def max_cylinders(self, config: ScenarioConfig) -> int:
        return 0

    def max_waypoints(self, config: ScenarioConfig) -> int:
        return self.n_waypoints

    def terrain_shape(self) -> tuple[int, int]:
        """Nodes of every map of this level: fixed, so that a batch allocates its maps once."""
        length = (self.n_waypoints - 1) * self.segment_length
        spread = length * math.sin(math.radians(self.max_azimuth_deg))
        s = self.generator.spacing
        return (int(math.ceil((length + 2 * self.margin + 10) / s)) + 1,
                int(math.ceil((spread + 2 * self.margin) / s)) + 1)  # fmt: skip

    def sample(self, rng: np.random.Generator, config: ScenarioConfig,
               current_params: CurrentParams | None = None) -> Scenario:  # fmt: skip
        """One episode (in still water: `current_params` is not used)."""
        wp = random_waypoints(rng, self.n_waypoints, self.segment_length, self.max_azimuth_deg,
                              0.0)  # fmt: skip
        nx, ny = self.terrain_shape()
        s = self.generator.spacing
        x0 = -self.margin - 10.0
        y0 = 0.5 * (wp[:, 1].min() + wp[:, 1].max()) - 0.5 * (ny - 1) * s
        base = _base_map(self, int(rng.integers(self.pool)))  # placed under this path
        ter = Terrain(base, np.array([x0, y0]), np.array([s, s]))
        if rng.random() < 0.5:  # a ridge across the middle of the path
            mid = wp[len(wp) // 2, :2]
            t = wp[len(wp) // 2 + 1, :2] - wp[len(wp) // 2 - 1, :2]
            t /= np.linalg.norm(t)
            x, y = ter.node_xy()
            d = ((x - mid[0]) * t[0])[:, None] + ((y - mid[1]) * t[1])[None, :]
            hgt, w = rng.uniform(*self.ridge_height), rng.uniform(6.0, 12.0)
            # finite by construction: no check_terrain pass
            ter = Terrain(ter.heights - hgt * np.exp(-d * d / (2 * w * w)), ter.origin,
                          ter.spacing)  # fmt: skip
        a = rng.uniform(*self.altitude)
        wp, path = follow_path(ter, wp[:, :2], a)
        start = wp[0] + np.array([-rng.uniform(0.0, 10.0), 0.0, -rng.uniform(0.0, 2.0)])
        floor = float(heights_along(ter, start[:1], start[1:2])[0])
        start[2] = min(start[2], floor - 0.75 * a)
        return Scenario("terrain", path, start_state(path, start), terrain=ter, altitude=a)


@lru_cache(maxsize=1024)
def _base_map(level: TerrainLevel, k: int) -> np.ndarray:
    """Base map k of `level` (its fixed shape, mean depth 0), from seed k; read-only."""
    nx, ny = level.terrain_shape()
    s = level.generator.spacing
    ter = generate_terrain(np.random.default_rng(k), (0.0, (nx - 1) * s), (0.0, (ny - 1) * s),
                           0.0, level.generator)  # fmt: skip
    h = ter.heights
    h.setflags(write=False)
    return h


# --------------------------------------------------------------------------------------------
# Fixed tests
# --------------------------------------------------------------------------------------------


def terrain_following() -> Scenario:
    """A generated seabed (seed 25) and a gently winding 320 m path at 6 m altitude."""
    rng = np.random.default_rng(25)
    ter = generate_terrain(rng, (-70.0, 390.0), (-90.0, 90.0), 40.0, TerrainConfig(trenches=0))
    x = np.arange(17) * 20.0
    xy = np.column_stack([x, 20.0 * np.sin(2 * math.pi * x / 320.0)])
    wp = follow_waypoints(ter, xy, 6.0)
    path = QPMIPath(wp)
    return Scenario("terrain_following", path, start_state(path), terrain=ter, altitude=6.0)


def _canyon(x, y, amplitude: float, wavelength: float, depth: float, half_width: float,
            slope: float, altitude: float, name: str) -> Scenario:  # fmt: skip
    """A canyon winding along x on the grid x, y [m] (centre y = amplitude sin(2 pi x /
    wavelength)), its floor `depth` below the plateau and 2 `half_width` wide, walls sloping
    over `slope` m; the path `altitude` above its floor, waypoints 25 m apart."""
    X, Y = np.meshgrid(x, y, indexing="ij")
    off = np.abs(Y - amplitude * np.sin(2 * math.pi * X / wavelength))
    wall = np.clip((off - half_width) / slope, 0.0, 1.0)
    z = depth - depth * wall * wall * (3 - 2 * wall)  # smoothstep from floor to plateau
    ter = check_terrain(z, (x[0], y[0]), (x[1] - x[0], y[1] - y[0]), name)
    px = np.arange(11) * 25.0
    wp = np.column_stack([px, amplitude * np.sin(2 * math.pi * px / wavelength),
                          np.full(11, depth - altitude)])  # fmt: skip
    path = QPMIPath(wp)
    return Scenario(name, path, start_state(path), terrain=ter, altitude=altitude)


def _seamount(x, y, height: float, sigma: float, rise: float, offset_y: float,
              name: str) -> Scenario:  # fmt: skip
    """A flat floor 40 m deep on the grid x, y [m] with a Gaussian seamount (`height`,
    `sigma` [m]) at (100 m, `offset_y`), its summit `rise` [m] above a straight path at x from
    0 to 200 m."""
    X, Y = np.meshgrid(x, y, indexing="ij")
    z = 40.0 - height * np.exp(-((X - 100.0) ** 2 + (Y - offset_y) ** 2) / (2 * sigma**2))
    ter = check_terrain(z, (x[0], y[0]), (x[1] - x[0], y[1] - y[0]), name)
    d = 40.0 - height + rise  # the path's depth
    path = QPMIPath([(0.0, 0.0, d), (100.0, 0.0, d), (200.0, 0.0, d)])
    return Scenario(name, path, start_state(path), terrain=ter)


def canyon() -> Scenario:
    """A canyon winding along x (centre y = 15 sin(2 pi x / 200) m), floor 35 m below the
    plateau and 20 m wide, walls sloping over 15 m; the path 7 m above its floor, the walls'
    tops 28 m above the path."""
    return _canyon(np.arange(-60.0, 321.0, 2.0), np.arange(-80.0, 81.0, 2.0), 15.0, 200.0,
                   35.0, 10.0, 15.0, 7.0, "canyon")  # fmt: skip


def seamount() -> Scenario:
    """A flat floor 40 m deep with a seamount (35 m high, sigma 25 m) at x = 100 m: its
    summit rises 10 m above the straight path at 15 m depth."""
    return _seamount(np.arange(-60.0, 261.0, 4.0), np.arange(-100.0, 101.0, 4.0), 35.0, 25.0,
                     10.0, 0.0, "seamount")  # fmt: skip


@dataclass(frozen=True)
class TerrainFeatures:
    """The ``canyons_seamounts`` level (seeded): in each episode, with even odds, a canyon or a
    seamount crossing like the fixed tests, its numbers drawn: a canyon of centre amplitude
    U(5, 20) m, wavelength U(150, 300) m, depth U(25, 40) m, floor 2 U(7, 13) m wide, walls
    sloping over U(10, 20) m, the path U(5, 9) m above its floor; or a seamount U(25, 38) m
    high, sigma U(15, 35) m, up to 10 m off the path's line, its summit U(5, 15) m above the
    path. For choosing what flies over walls and flanks (validation) and for training; the
    fixed `canyon` and `seamount` stay the tests."""

    terrain: bool = True
    noisy_current: bool = False
    x: tuple[float, float, float] = (-60.0, 324.0, 4.0)
    y: tuple[float, float, float] = (-100.0, 104.0, 4.0)

    def _grid(self):
        return np.arange(*self.x), np.arange(*self.y)

    def max_spheres(self, config: ScenarioConfig) -> int:
        return 0

    def max_cylinders(self, config: ScenarioConfig) -> int:
        return 0

    def max_waypoints(self, config: ScenarioConfig) -> int:
        return 11

    def terrain_shape(self) -> tuple[int, int]:
        x, y = self._grid()
        return len(x), len(y)

    def sample(self, rng: np.random.Generator, config: ScenarioConfig,
               current_params: CurrentParams | None = None) -> Scenario:  # fmt: skip
        """One episode (in still water: `current_params` is not used)."""
        x, y = self._grid()
        if rng.random() < 0.5:
            return _canyon(x, y, rng.uniform(5, 20), rng.uniform(150, 300), rng.uniform(25, 40),
                           rng.uniform(7, 13), rng.uniform(10, 20), rng.uniform(5, 9),
                           "canyons_seamounts/canyon")  # fmt: skip
        return _seamount(x, y, rng.uniform(25, 38), rng.uniform(15, 35), rng.uniform(5, 15),
                         rng.uniform(-10, 10), "canyons_seamounts/seamount")  # fmt: skip


MIX_LEVELS = ("intermediate", "proficient", "advanced")
"""The open-water levels ``terrainmix`` mixes in."""

OCEAN_LEVELS = ("intermediate", "proficient", "advanced", "expert", "traffic")
"""The levels ``oceanmix`` mixes in: every obstacle level, the noisy current and traffic."""

SEABED_MIX_LEVELS = (*OCEAN_LEVELS, "traffic_encounters", "traffic_encounters")
"""The open-water levels ``seabedmix`` mixes in: `OCEAN_LEVELS` and, at twice their share,
the traffic encounters."""


@dataclass(frozen=True)
class TerrainMix:
    """A training level that mixes the seabed into open water: with probability
    `terrain_fraction` an episode of ``terrain``, else one of `levels` (uniformly), so that
    every batch asks for flying near the floor and for avoiding obstacles at once. Trained on
    one level after the other, an agent kept what it learned first: flown over terrain first
    it followed the floor and then met every sphere of the next level (99-100 % collisions),
    and with open water first it kept the floor at the edge of the sonar's reach
    (experiments/seabed.md). With probability `features_fraction` more, an episode of
    ``canyons_seamounts`` (`TerrainFeatures`). The open-water level is drawn uniformly over
    the entries of `levels`: a level named twice gets twice the share. ``terrainmix`` mixes
    `MIX_LEVELS`, ``oceanmix`` `OCEAN_LEVELS`, ``seabedmix`` `SEABED_MIX_LEVELS`."""

    name: str = "terrainmix"
    terrain_fraction: float = 0.5
    levels: tuple[str, ...] = MIX_LEVELS
    level: TerrainLevel = TerrainLevel()
    features_fraction: float = 0.0
    features: TerrainFeatures = TerrainFeatures()
    terrain: bool = True

    @property
    def noisy_current(self) -> bool:
        """Whether some episodes carry expert's Gauss-Markov current."""
        return "expert" in self.levels

    def max_spheres(self, config: ScenarioConfig) -> int:
        return max(ScenarioSource(name, config).max_obstacles for name in self.levels)

    def max_cylinders(self, config: ScenarioConfig) -> int:
        return max(ScenarioSource(name, config).max_cylinders for name in self.levels)

    def max_waypoints(self, config: ScenarioConfig) -> int:
        n = max(self.level.n_waypoints, config.n_waypoints)
        return max(n, self.features.max_waypoints(config)) if self.features_fraction else n

    def terrain_shape(self) -> tuple[int, int]:
        """The largest map any episode holds (the batch's bank grows for a larger one)."""
        shape = self.level.terrain_shape()
        if not self.features_fraction:
            return shape
        return tuple(map(max, shape, self.features.terrain_shape()))  # type: ignore[return-value]

    def sample(self, rng: np.random.Generator, config: ScenarioConfig,
               current_params: CurrentParams | None = None) -> Scenario:  # fmt: skip
        u = rng.random()
        if u < self.terrain_fraction:
            sc, name = self.level.sample(rng, config), "terrain"
        elif u < self.terrain_fraction + self.features_fraction:
            sc = self.features.sample(rng, config)
            name = sc.name  # canyons_seamounts/canyon or /seamount
        else:
            name = self.levels[int(rng.integers(len(self.levels)))]
            sc = ScenarioSource(name, config, current_params).sample(rng)
        return dataclasses.replace(sc, name=f"{self.name}/{name}")


TESTS = {f.__name__: f for f in (terrain_following, canyon, seamount)}
"""The seabed test scenarios."""

LEVELS = {
    "terrain": TerrainLevel(),
    "terrainmix": TerrainMix(),
    "oceanmix": TerrainMix("oceanmix", 0.4, OCEAN_LEVELS),
    "seabedmix": TerrainMix("seabedmix", 0.25, SEABED_MIX_LEVELS, features_fraction=0.2),
    "canyons_seamounts": TerrainFeatures(),
}
"""The seabed training levels (`auv3d.world.scenarios.ScenarioSource` names them)."""
