"""Scenarios: paths, start states, obstacles and currents (model §8).

Training levels, drawn from a seeded `numpy.random.Generator`:

* ``beginner``: a random path only;
* ``intermediate``: + one obstacle on the path at its midpoint;
* ``proficient``: + two more on the path at random positions in [L/3, 2L/3];
* ``advanced``: + five more around the path (centre = path point + U(-(r+10), r+10) per axis);
* ``expert``: advanced + a Gauss-Markov ocean current.

Obstacle radius ~ U(4, 10) m; every obstacle keeps 5 m of water to every other obstacle and
to the end point, and does not touch the first or last third of the path. Placement draws at
most `ScenarioConfig.max_tries` candidates per obstacle and drops the obstacle if none fits
(the original generator could loop forever); the number dropped is recorded.

Tests: ``test_path``, ``test_path_current``, ``horizontal``, ``vertical``, ``deadend``.
The seabed and traffic levels and tests live in `auv3d.world.terrain_scenarios` and
`auv3d.world.traffic` (`EXTRA_LEVELS`, `EXTRA_TESTS` here only name them).
Traps (`auv3d.world.traps`): ``traps``, ``trapmix`` (v1 training levels), ``heldout_traps``,
``deadend_random``.
Anywhere a scenario name is accepted, a path to a TOML file is accepted too (`load_scenario_file`;
format in the README).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numba import njit

from auv3d.common.config import ConfigError, from_dict, read_toml
from auv3d.vehicle.current import MAX_CURRENT_SPEED, MAX_MU, MAX_SIGMA, CurrentParams
from auv3d.world.obstacles import (
    MAX_OBSTACLE_SIZE,
    SPHERE,
    Cylinders,
    Tracks,
    check_cylinders,
    check_tracks,
    obstacle_positions,
    track_velocity,
)
from auv3d.world.path import (
    MAX_COORDINATE,
    QPMIPath,
    closest_kernel,
    path_eval,
    random_waypoints,
)
from auv3d.world.terrain import Terrain, TerrainConfig, generate_terrain, load_terrain

__all__ = [
    "LEVELS",
    "TESTS",
    "Scenario",
    "ScenarioConfig",
    "LevelMix",
    "MIX_PREFIX",
    "ScenarioSource",
    "load_scenario_file",
    "scenario_to_dict",
    "start_state",
]

LEVELS = ("beginner", "intermediate", "proficient", "advanced", "expert")
TEST_PATH_WAYPOINTS = ((0, 0, 0), (50, 15, 5), (80, 5, -5), (120, 10, 0), (150, 0, 0))
STRAIGHT_WAYPOINTS = ((0, 0, 0), (50, 0, 0), (100, 0, 0))

# Bounds on the numbers of scenario files and `ScenarioConfig` (docs/scenarios.md, "Bounds"):
# beyond them a number is refused, not clamped, with the file and the key.
MAX_START_SPEED = 3.0
"""[m/s] Largest start speed |(u, v, w)| through the water (the vehicle tops out near 2 m/s
at full thrust); checked at reset (`sim.episode.check_start`)."""
MAX_ANGLE_DEG = 360.0
"""[deg] Largest |angle| of a start attitude or a current direction."""
MAX_OBSTACLES = 2000
"""Obstacles of one scenario file (every environment of a batch holds room for them)."""


@dataclass(frozen=True)
class ScenarioConfig:
    """Numbers of the random training levels (model §8; defaults are the original's)."""

    n_waypoints: int = 7
    segment_length: float = 50.0
    """Distance between consecutive waypoints [m]."""
    max_azimuth_deg: float = 45.0
    max_elevation_deg: float = 45.0
    start_x_scale: float = 5.0
    """Start x = -start_x_scale * U(0, 2) [m]."""
    start_yz_std: float = 5.0
    """Start y, z ~ start_yz_std * N(0, 1) [m]."""
    radius_min: float = 4.0
    radius_max: float = 10.0
    obstacle_clearance: float = 5.0
    """Free water between two obstacle surfaces [m]."""
    end_clearance: float = 5.0
    """Free water between an obstacle surface and the last waypoint [m]."""
    free_fraction: float = 1.0 / 3.0
    """The first and the last `free_fraction` of the path stay obstacle-free."""
    offpath_margin: float = 10.0
    """Off-path obstacles: centre offset ~ U(-(r + margin), r + margin) per axis [m]."""
    n_on_path_extra: int = 2
    """Proficient: obstacles on the path besides the midpoint one."""
    n_off_path: int = 5
    """Advanced / expert: obstacles around the path."""
    max_tries: int = 100
    """Candidates drawn per obstacle before it is dropped."""

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        # What a drawn scene may reach stays inside the geometry bounds of scenario files
        if self.n_waypoints > 1000:
            raise ValueError(f"n_waypoints must be <= 1000, got {self.n_waypoints}")
        offsets = 2 * self.start_x_scale + 10 * self.start_yz_std
        reach = (
            self.n_waypoints * self.segment_length
            + offsets
            + 2 * (self.radius_max + self.offpath_margin)
        )
        if reach > MAX_COORDINATE:
            raise ValueError(f"n_waypoints x segment_length and the start and obstacle offsets "
                             f"reach {reach:g} m, beyond {MAX_COORDINATE:g} m")  # fmt: skip
        if self.radius_max > MAX_OBSTACLE_SIZE:
            raise ValueError(f"radius_max must be <= {MAX_OBSTACLE_SIZE:g} m, got "
                             f"{self.radius_max}")  # fmt: skip
        for name in ("max_azimuth_deg", "max_elevation_deg"):
            if getattr(self, name) > 180.0:
                raise ValueError(f"{name} must be <= 180, got {getattr(self, name)}")
        for name in ("n_on_path_extra", "n_off_path"):
            if getattr(self, name) > MAX_OBSTACLES:
                raise ValueError(f"{name} must be <= {MAX_OBSTACLES}, got {getattr(self, name)}")
        if self.max_tries > 10**6:
            raise ValueError(f"max_tries must be <= 10^6, got {self.max_tries}")
        if self.n_waypoints < 3:
            raise ValueError(f"n_waypoints must be >= 3, got {self.n_waypoints}")
        if self.segment_length <= 0:
            raise ValueError(f"segment_length must be > 0, got {self.segment_length}")
        if not 0 < self.radius_min <= self.radius_max:
            raise ValueError("need 0 < radius_min <= radius_max")
        if not 0 <= self.free_fraction < 0.5:
            raise ValueError(f"free_fraction must be in [0, 0.5), got {self.free_fraction}")
        if self.max_tries < 1:
            raise ValueError(f"max_tries must be >= 1, got {self.max_tries}")


@dataclass(frozen=True, eq=False)
class Scenario:
    """One episode's world: path, start state, obstacles (spheres and cylinders) and current."""

    name: str
    path: QPMIPath
    x0: np.ndarray
    """Start state [eta, nu_r] (12,)."""
    obstacle_centers: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    obstacle_radii: np.ndarray = field(default_factory=lambda: np.zeros(0))
    current: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Initial speed V0 [m/s], alpha_c [rad], beta_c [rad]."""
    current_params: CurrentParams | None = None
    """Gauss-Markov parameters; None: the current stays constant at V0."""
    dropped_obstacles: int = 0
    """Obstacles the generator could not place within its tries."""
    cylinders: Cylinders = field(default_factory=Cylinders.empty)
    """Capped cylinders (checked: unit axes); spheres are `obstacle_centers` / `obstacle_radii`.
    Random levels draw spheres only."""
    terrain: Terrain | None = None
    """The seabed (`auv3d.world.terrain`); None: open water (the paper's worlds)."""
    obstacle_velocities: np.ndarray | None = None
    """(M, 3) NED sphere velocities [m/s] (traffic); None: still."""
    cylinder_velocities: np.ndarray | None = None
    """(K, 3) NED cylinder velocities [m/s]; None: still."""
    altitude: float | None = None
    """Commanded altitude above the seabed [m] of a terrain-following path (its metric)."""
    tracks: Tracks | None = None
    """Waypoint tracks of moving obstacles (checked, `auv3d.world.obstacles.check_tracks`);
    None: every mover keeps its velocity."""

    def obstacles_at(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(sphere centres (M, 3), cylinder centres (K, 3)) [m] at time t [s]."""
        return obstacle_positions(self.obstacle_centers, self.obstacle_velocities,
                                  self.cylinders.center, self.cylinder_velocities, self.tracks,
                                  t)  # fmt: skip


def start_state(path: QPMIPath, position=None) -> np.ndarray:
    """At rest at `position` (default: the first waypoint), zero roll, pitch and yaw aligned
    with the path at its start (model §8)."""
    chi_p, ups_p = path.direction_angles(0.0)
    p = path.waypoints[0] if position is None else np.asarray(position, dtype=float)
    x0 = np.zeros(12)
    x0[:3] = p
    x0[4], x0[5] = ups_p, chi_p
    return x0


# --------------------------------------------------------------------------------------------
# Random training levels
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def _obstacle_fits(c, r, centers, radii, m, end, clearance, end_clearance, knots, qc, qb, qa, n,
                   free_lo, free_hi):  # fmt: skip
    """Whether a sphere (c, r) keeps `clearance` to the first m placed spheres, `end_clearance`
    to the end point, and does not touch the path outside [free_lo, free_hi]."""
    if (
        math.sqrt((c[0] - end[0]) ** 2 + (c[1] - end[1]) ** 2 + (c[2] - end[2]) ** 2)
        < r + end_clearance
    ):
        return False
    for k in range(m):
        d = math.sqrt((c[0] - centers[k, 0]) ** 2 + (c[1] - centers[k, 1]) ** 2
                      + (c[2] - centers[k, 2]) ** 2)  # fmt: skip
        if d - radii[k] - r < clearance:
            return False
    for lo, hi in ((knots[0], free_lo), (free_hi, knots[n - 1])):
        u = closest_kernel(knots, qc, qb, qa, n, c[0], c[1], c[2], lo, hi, 2.0)
        (x, y, z), _, _ = path_eval(knots, qc, qb, qa, n, u)
        if math.sqrt((c[0] - x) ** 2 + (c[1] - y) ** 2 + (c[2] - z) ** 2) <= r:
            return False
    return True


class _Placer:
    """Rejection sampling of obstacles under the spec's clearance rules."""

    def __init__(self, path: QPMIPath, cfg: ScenarioConfig, capacity: int) -> None:
        self.cfg = cfg
        self.path = path
        self.free = (cfg.free_fraction * path.length, (1 - cfg.free_fraction) * path.length)
        self.end = np.ascontiguousarray(path.waypoints[-1])
        self.centers = np.zeros((capacity, 3))
        self.radii = np.zeros(capacity)
        self.m = 0
        self.dropped = 0

    def fits(self, c: np.ndarray, r: float) -> bool:
        p, cfg = self.path, self.cfg
        return _obstacle_fits(c, r, self.centers, self.radii, self.m, self.end,
                              cfg.obstacle_clearance, cfg.end_clearance, p.knots, p.qc, p.qb,
                              p.qa, p.n, self.free[0], self.free[1])  # fmt: skip

    def place(self, draw) -> None:
        for _ in range(self.cfg.max_tries):
            c, r = draw()
            if self.fits(c, r):
                self.centers[self.m] = c
                self.radii[self.m] = r
                self.m += 1
                return
        self.dropped += 1


def random_scenario(level: str, rng: np.random.Generator, cfg: ScenarioConfig | None = None,
                    current_params: CurrentParams | None = None) -> Scenario:  # fmt: skip
    """Draw one episode of a training level (see the module docstring)."""
    if level not in LEVELS:
        raise ValueError(f"unknown training level {level!r}; choose from {', '.join(LEVELS)}")
    cfg = cfg or ScenarioConfig()
    path = QPMIPath(random_waypoints(rng, cfg.n_waypoints, cfg.segment_length,
                                     cfg.max_azimuth_deg, cfg.max_elevation_deg))  # fmt: skip
    start = np.array(
        [-cfg.start_x_scale * rng.uniform(0, 2), *(cfg.start_yz_std * rng.normal(0, 1, 2))]
    )
    x0 = start_state(path, start)
    L, k = path.length, LEVELS.index(level)
    placer = _Placer(path, cfg, 1 + cfg.n_on_path_extra + cfg.n_off_path)
    f, r_lo, r_span = cfg.free_fraction, cfg.radius_min, cfg.radius_max - cfg.radius_min

    def candidate(u_fixed: float | None = None, off_path: bool = False):
        # One draw of 5 uniforms per candidate: radius, path position, offset per axis
        d = rng.random(5)
        r = r_lo + r_span * d[0]
        u = (f + (1 - 2 * f) * d[1]) * L if u_fixed is None else u_fixed
        c = path.position(u)
        if off_path:
            c = c + (r + cfg.offpath_margin) * (2 * d[2:] - 1)
        return c, r

    if k >= 1:
        placer.place(lambda: candidate(L / 2))
    if k >= 2:
        for _ in range(cfg.n_on_path_extra):
            placer.place(candidate)
    if k >= 3:
        for _ in range(cfg.n_off_path):
            placer.place(lambda: candidate(off_path=True))
    current, cp = (0.0, 0.0, 0.0), None
    if level == "expert":
        cp = current_params or CurrentParams()
        current = (rng.uniform(cp.V_min, cp.V_max), rng.uniform(-math.pi, math.pi),
                   rng.uniform(-math.pi / 4, math.pi / 4))  # fmt: skip
    return Scenario(
        level, path, x0,
        placer.centers[: placer.m].copy(), placer.radii[: placer.m].copy(),
        current, cp, placer.dropped,
    )  # fmt: skip


# --------------------------------------------------------------------------------------------
# Fixed test scenarios
# --------------------------------------------------------------------------------------------


def test_path() -> Scenario:
    """Pure path following on the paper's fixed path, no current."""
    path = QPMIPath(TEST_PATH_WAYPOINTS)
    return Scenario("test_path", path, start_state(path))


test_path.__test__ = False  # not a pytest test, whatever imports it


def test_path_current() -> Scenario:
    """The same path in a constant current V = 0.75 m/s, alpha_c = pi/4, beta_c = pi/6."""
    path = QPMIPath(TEST_PATH_WAYPOINTS)
    return Scenario("test_path_current", path, start_state(path),
                    current=(0.75, math.pi / 4, math.pi / 6))  # fmt: skip


test_path_current.__test__ = False


def _straight(name: str, centers) -> Scenario:
    path = QPMIPath(STRAIGHT_WAYPOINTS)
    centers = np.asarray(centers, dtype=float)
    return Scenario(name, path, start_state(path), centers, np.full(len(centers), 5.0))


def horizontal() -> Scenario:
    """Seven 5 m spheres side by side across the path at x = 50 m (a horizontal wall)."""
    return _straight("horizontal", [(50.0, -30.0 + 10 * i, 0.0) for i in range(7)])


def vertical() -> Scenario:
    """Seven 5 m spheres stacked vertically across the path at x = 50 m (a vertical wall)."""
    return _straight("vertical", [(50.0, 0.0, -30.0 + 10 * i) for i in range(7)])


DEADEND_RADIUS = 25.0  # [m] radius R of the half-shell (model §8)
DEADEND_GRID = 11  # grid values of a and b, -90 ... 90 deg (18 deg apart)


def deadend_shell(R: float = DEADEND_RADIUS, n: int = DEADEND_GRID):
    """Centres and radii of the closed dead end (model §8): spheres at (30 + R cos a cos b,
    R cos a sin b, -R sin a) for a, b on an n x n grid over [-90, 90] deg, the repeated poles
    dropped (101 spheres for n = 11), each of radius R delta / sqrt(2) (delta the grid step in
    rad) so that every point of the shell surface lies inside a sphere: the diagonal of a grid
    cell, R delta sqrt(2), is covered from its two ends."""
    ang = np.radians(np.linspace(-90.0, 90.0, n))
    centers = []
    for a in ang:
        for b in ang if abs(abs(a) - math.pi / 2) > 1e-12 else ang[:1]:  # a pole: one sphere
            centers.append((30 + R * math.cos(a) * math.cos(b), R * math.cos(a) * math.sin(b),
                            -R * math.sin(a)))  # fmt: skip
    delta = math.radians(180.0 / (n - 1))
    return np.array(centers), np.full(len(centers), R * delta / math.sqrt(2.0))


def deadend() -> Scenario:
    """A closed half-shell of 101 spheres, radius 25 m around (30, 0, 0), open towards the
    start; no 1 m safety sphere fits through it, so the vehicle has to turn back."""
    centers, radii = deadend_shell()
    path = QPMIPath(STRAIGHT_WAYPOINTS)
    return Scenario("deadend", path, start_state(path), centers, radii)


_TESTS = {f.__name__: f for f in (test_path, test_path_current, horizontal, vertical, deadend)}
"""The named test scenarios: add a function above and its entry here, nowhere else."""
TESTS = tuple(_TESTS)


# --------------------------------------------------------------------------------------------
# Scenario files (TOML)
# --------------------------------------------------------------------------------------------


Vec3 = tuple[float, float, float]


def _check_finite(table, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(table, name)
        if value is not None and not np.all(np.isfinite(value)):
            raise ValueError(f"{name} must be finite, got {value!r}")


def _check_positive(table, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(table, name)
        if not value > 0:
            raise ValueError(f"{name} must be > 0, got {value}")


def _check_at_most(table, names: tuple[str, ...], limit: float, unit: str) -> None:
    """Every |value| of the fields `names` (numbers or tuples; None skipped) <= limit."""
    for name in names:
        value = getattr(table, name)
        if value is not None and not np.all(np.abs(np.asarray(value, dtype=float)) <= limit):
            shown = list(value) if isinstance(value, tuple) else value
            raise ValueError(f"{name} must lie within +-{limit:g} {unit}, got {shown}")


@dataclass(frozen=True, kw_only=True)
class StartTable:
    """``[start]``: keys left out keep `start_state`'s values."""

    position: Vec3 | None = None
    """NED start position [m]; default: the first waypoint."""
    attitude_deg: Vec3 | None = None
    """`[phi, theta, psi]` [deg]; default: level, aligned with the path."""
    velocity: tuple[float, float, float, float, float, float] | None = None
    """nu_r [m/s, rad/s]; default: at rest."""

    def __post_init__(self) -> None:
        _check_finite(self, ("position", "attitude_deg", "velocity"))
        _check_at_most(self, ("position",), MAX_COORDINATE, "m")
        _check_at_most(self, ("attitude_deg",), MAX_ANGLE_DEG, "deg")
        # velocity: checked at reset with the episode's rules (`sim.episode.check_start`:
        # each component within max_speed / max_rate, the speed within MAX_START_SPEED)


@dataclass(frozen=True, kw_only=True)
class SphereTable:
    """``[[obstacles]]`` with ``kind = "sphere"`` (the default kind)."""

    kind: str = "sphere"
    center: Vec3
    """NED centre [m]."""
    radius: float
    """[m], > 0."""
    velocity: Vec3 = (0.0, 0.0, 0.0)
    """NED velocity [m/s] (traffic): the centre moves in a straight line."""
    track: tuple[Vec3, ...] = ()
    """NED waypoints [m] (traffic): it moves through them in turn at `speed`, then on along
    its last leg (instead of a `velocity`)."""
    speed: float | None = None
    """[m/s] along `track`, in (0, MAX_OBSTACLE_SPEED]."""

    def __post_init__(self) -> None:
        _check_finite(self, ("center", "radius", "velocity"))
        _check_at_most(self, ("velocity",), MAX_OBSTACLE_SPEED, "m/s")
        _check_positive(self, ("radius",))
        _check_at_most(self, ("center",), MAX_COORDINATE, "m")
        _check_at_most(self, ("radius",), MAX_OBSTACLE_SIZE, "m")
        _check_track(self)


def _check_track(table) -> None:
    """A moving obstacle's ``track`` and ``speed`` go together, without a ``velocity``."""
    if not table.track:
        if table.speed is not None:
            raise ValueError("speed goes with a track (a straight line takes a velocity)")
        return
    if any(table.velocity):
        raise ValueError("give a velocity or a track with a speed, not both")
    if table.speed is None or not 0.0 < table.speed <= MAX_OBSTACLE_SPEED:
        raise ValueError(f"a track needs a speed in (0, {MAX_OBSTACLE_SPEED:g}] m/s, got "
                         f"{table.speed}")  # fmt: skip
    _check_finite(table, ("track",))
    _check_at_most(table, ("track",), MAX_COORDINATE, "m")


@dataclass(frozen=True, kw_only=True)
class CylinderTable:
    """``[[obstacles]]`` with ``kind = "cylinder"``: a capped cylinder (pillar, pipe)."""

    kind: str = "cylinder"
    center: Vec3
    """NED mid-point of the axis [m]."""
    radius: float
    """[m], > 0."""
    length: float
    """Cap to cap [m], > 0."""
    axis: Vec3 = (0.0, 0.0, 1.0)
    """Direction of the axis (any length but zero); default vertical."""
    velocity: Vec3 = (0.0, 0.0, 0.0)
    """NED velocity [m/s] (traffic): the cylinder moves in a straight line."""
    track: tuple[Vec3, ...] = ()
    """NED waypoints [m] (traffic): it moves through them in turn at `speed`, then on along
    its last leg (instead of a `velocity`)."""
    speed: float | None = None
    """[m/s] along `track`, in (0, MAX_OBSTACLE_SPEED]."""

    def __post_init__(self) -> None:
        _check_finite(self, ("center", "radius", "length", "axis", "velocity"))
        _check_at_most(self, ("velocity",), MAX_OBSTACLE_SPEED, "m/s")
        _check_positive(self, ("radius", "length"))
        _check_at_most(self, ("center",), MAX_COORDINATE, "m")
        _check_at_most(self, ("radius", "length"), MAX_OBSTACLE_SIZE, "m")
        if not any(self.axis):
            raise ValueError(f"axis must be non-zero, got {list(self.axis)}")
        _check_track(self)


MAX_OBSTACLE_SPEED = 3.0
"""[m/s] Largest speed of a moving obstacle per axis (fish, AUVs, a slow vessel). The sampled
collision check then sees the vehicle close in at most h (6 + 3 sqrt 3) m/s = 1.1 m a step,
under twice the default 1 m safety radius (docs/scenarios.md, Bounds)."""

OBSTACLE_TABLES = {"sphere": SphereTable, "cylinder": CylinderTable}
"""The ``kind`` of an ``[[obstacles]]`` table -> the table it is read as."""


@dataclass(frozen=True, kw_only=True)
class CurrentTable:
    """``[current]``: constant (``speed``) or Gauss-Markov (``vmin``, ``vmax`` and optional
    ``mu``, ``sigma``, ``speed0``), in the direction (``alpha_deg``, ``beta_deg``). Speeds are at
    most `MAX_CURRENT_SPEED`; ``speed0`` lies in [vmin, vmax]."""

    speed: float | None = None
    """Constant current speed [m/s]."""
    vmin: float | None = None
    vmax: float | None = None
    mu: float | None = None
    sigma: float | None = None
    speed0: float | None = None
    """Initial Gauss-Markov speed [m/s]; default: the middle of [vmin, vmax]."""
    alpha_deg: float = 0.0
    beta_deg: float = 0.0

    def __post_init__(self) -> None:
        names = ("speed", "vmin", "vmax", "mu", "sigma", "speed0", "alpha_deg", "beta_deg")
        _check_finite(self, names)
        for name in names[:6]:
            value = getattr(self, name)
            if value is not None and value < 0:
                raise ValueError(f"{name} must be >= 0, got {value}")
        for name in ("speed", "vmin", "vmax", "speed0"):
            value = getattr(self, name)
            if value is not None and value > MAX_CURRENT_SPEED:
                raise ValueError(f"{name} = {value:g} m/s is beyond the largest current "
                                 f"accepted, {MAX_CURRENT_SPEED:g} m/s")  # fmt: skip
        for name, top in (("mu", MAX_MU), ("sigma", MAX_SIGMA)):
            if getattr(self, name) is not None and getattr(self, name) > top:
                raise ValueError(f"{name} must be <= {top:g}, got {getattr(self, name)}")
        _check_at_most(self, ("alpha_deg", "beta_deg"), MAX_ANGLE_DEG, "deg")
        if self.speed is not None:
            for name in names[1:6]:
                if getattr(self, name) is not None:
                    raise ValueError(f"{name} cannot be combined with speed (a constant current)")
        else:
            for name in ("vmin", "vmax"):
                if getattr(self, name) is None:
                    raise ValueError(f"{name} is needed for a Gauss-Markov current (or give speed)")
            if self.vmin > self.vmax:
                raise ValueError(f"vmin ({self.vmin}) must be <= vmax ({self.vmax})")
            if self.speed0 is not None and not self.vmin <= self.speed0 <= self.vmax:
                raise ValueError(f"speed0 = {self.speed0} m/s is outside [vmin, vmax] = "
                                 f"[{self.vmin}, {self.vmax}]")  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class TerrainTable:
    """``[terrain]``: the seabed, from a height-map file (``file``: .npy / .csv with
    ``spacing``, or a GeoTIFF) or from the seeded generator (``seed``, ``x_range``,
    ``y_range``, ``depth``)."""

    file: str | None = None
    """Height map, relative to the scenario file."""
    spacing: tuple[float, float] | None = None
    """Node spacing (dx, dy) [m]; a GeoTIFF's resolution by default."""
    origin: tuple[float, float] = (0.0, 0.0)
    """NED (x, y) of node (0, 0) [m] (a GeoTIFF's south-west node)."""
    elevation: bool = False
    """The file holds heights positive up (z = -value); default: depths positive down."""
    offset: float = 0.0
    """Added to the depths [m]."""
    seed: int | None = None
    """Generate the seabed with this seed (`auv3d.world.terrain.generate_terrain`)."""
    x_range: tuple[float, float] = (-50.0, 350.0)
    y_range: tuple[float, float] = (-100.0, 100.0)
    depth: float = 30.0
    """Mean depth of a generated seabed [m]."""
    grid_spacing: float = 5.0
    """Node spacing of a generated seabed [m]."""

    def __post_init__(self) -> None:
        if (self.file is None) == (self.seed is None):
            raise ValueError("give either file (a height map) or seed (a generated seabed)")
        _check_finite(self, ("spacing", "origin", "offset", "x_range", "y_range", "depth"))
        _check_at_most(self, ("origin", "x_range", "y_range", "depth", "offset"),
                       MAX_COORDINATE, "m")  # fmt: skip
        if not self.grid_spacing > 0:
            raise ValueError(f"grid_spacing must be > 0, got {self.grid_spacing}")
        for name in ("x_range", "y_range"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ValueError(f"{name} must be [lo, hi] with lo < hi, got {[lo, hi]}")

    def terrain(self, folder: Path) -> Terrain:
        if self.file is not None:
            f = Path(self.file)
            return load_terrain(f if f.is_absolute() else folder / f, self.spacing, self.origin,
                                self.elevation, self.offset)  # fmt: skip
        rng = np.random.default_rng(self.seed)
        return generate_terrain(rng, self.x_range, self.y_range, self.depth + self.offset,
                                TerrainConfig(spacing=self.grid_spacing))  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class ScenarioFile:
    """The tables of a scenario TOML file (format in the README)."""

    name: str | None = None
    """Default: the file's stem."""
    waypoints: tuple[Vec3, ...]
    """NED [m], at least 3."""
    start: StartTable = field(default_factory=StartTable)
    obstacles: tuple[dict, ...] = ()
    """``[[obstacles]]`` tables, read by kind (`OBSTACLE_TABLES`) in `_obstacles`."""
    current: CurrentTable | None = None
    terrain: TerrainTable | None = None
    altitude: float | None = None
    """Commanded altitude above the seabed [m] (terrain following: reported, not enforced)."""

    def __post_init__(self) -> None:
        if self.name is not None and not self.name:
            raise ValueError("name must be a non-empty string")
        if len(self.obstacles) > MAX_OBSTACLES:
            raise ValueError(f"obstacles: at most {MAX_OBSTACLES} per file, got "
                             f"{len(self.obstacles)}")  # fmt: skip


def _obstacles(tables: tuple) -> tuple[np.ndarray, np.ndarray, Cylinders, tuple]:
    """Sphere centres, radii, the cylinders of ``[[obstacles]]`` tables, the (sphere,
    cylinder) velocities (None where all are still) and the waypoint tracks (None: none)."""
    spheres, cylinders = [], []
    for i, table in enumerate(tables):
        where = f"obstacles[{i}]"
        if not isinstance(table, dict):
            raise ConfigError(f"{where} must be a table ([[obstacles]])")
        kind = table.get("kind", "sphere")
        if not isinstance(kind, str) or kind not in OBSTACLE_TABLES:
            raise ConfigError(f"{where}.kind must be one of {', '.join(OBSTACLE_TABLES)}, "
                              f"got {kind!r}")  # fmt: skip
        ob = from_dict(OBSTACLE_TABLES[kind], table, where)
        (spheres if kind == "sphere" else cylinders).append(ob)
    centers = np.array([s.center for s in spheres], dtype=float).reshape(-1, 3)
    radii = np.array([s.radius for s in spheres], dtype=float)
    cyl = check_cylinders([c.center for c in cylinders], [c.axis for c in cylinders],
                          [c.radius for c in cylinders], [c.length for c in cylinders])  # fmt: skip
    vel, tracks = [], []
    for tables in (spheres, cylinders):
        v = [track_velocity(t.center, t.track, t.speed) if t.track else t.velocity
             for t in tables]  # fmt: skip
        vel.append(np.array(v, dtype=float).reshape(-1, 3))
        tracks.append({i: t.track for i, t in enumerate(tables) if t.track})
    try:
        tr = check_tracks(tracks[0], tracks[1], centers, vel[0], cyl.center, vel[1])
    except ValueError as exc:
        raise ConfigError(f"obstacles: {exc}") from None
    return centers, radii, cyl, tuple(v if v.any() else None for v in vel), tr


def _current(c: CurrentTable | None) -> tuple[tuple[float, float, float], CurrentParams | None]:
    if c is None:
        return (0.0, 0.0, 0.0), None
    alpha, beta = math.radians(c.alpha_deg), math.radians(c.beta_deg)
    if c.speed is not None:
        return (c.speed, alpha, beta), None
    defaults = CurrentParams()
    try:
        cp = CurrentParams(mu=defaults.mu if c.mu is None else c.mu, V_min=c.vmin, V_max=c.vmax,
                           sigma=defaults.sigma if c.sigma is None else c.sigma)  # fmt: skip
    except ValueError as exc:
        raise ConfigError(f"current: {exc}") from None
    V0 = 0.5 * (cp.V_min + cp.V_max) if c.speed0 is None else c.speed0  # in range (checked)
    return (V0, alpha, beta), cp


def _scenario_from_dict(data: dict, default_name: str, folder: Path = Path(".")) -> Scenario:
    f = from_dict(ScenarioFile, data)
    try:
        path = QPMIPath(f.waypoints)
    except ValueError as exc:
        raise ConfigError(f"waypoints: {exc}") from None
    x0 = start_state(path)
    if f.start.position is not None:
        x0[:3] = f.start.position
    if f.start.attitude_deg is not None:
        x0[3:6] = np.radians(f.start.attitude_deg)
    if f.start.velocity is not None:
        x0[6:12] = f.start.velocity
    centers, radii, cylinders, (v_s, v_c), tracks = _obstacles(f.obstacles)
    current, cp = _current(f.current)
    terrain = None if f.terrain is None else f.terrain.terrain(folder)
    return Scenario(f.name or default_name, path, x0, centers, radii, current, cp,
                    cylinders=cylinders, terrain=terrain, obstacle_velocities=v_s,
                    cylinder_velocities=v_c, altitude=f.altitude, tracks=tracks)  # fmt: skip


def scenario_to_dict(sc: Scenario) -> dict:
    """The tables of a scenario file for `sc` (write them with `common.config.dump_toml`):
    `load_scenario_file` of that file gives `sc` back, up to the rounding of radians -> degrees
    -> radians in the start attitude and the current's direction. A seabed is left out (it
    needs its height map written beside the file: `auv3d.world.terrain.save_terrain` and a
    ``[terrain]`` table naming it); `altitude` is kept."""
    x0 = sc.x0
    data = {
        "name": sc.name,
        "waypoints": sc.path.waypoints.tolist(),
        "start": {
            "position": x0[:3].tolist(),
            "attitude_deg": np.degrees(x0[3:6]).tolist(),
            "velocity": x0[6:12].tolist(),
        },  # fmt: skip
    }
    obstacles = [{"center": c.tolist(), "radius": float(r)}
                 for c, r in zip(sc.obstacle_centers, sc.obstacle_radii, strict=True)]  # fmt: skip
    cyl = sc.cylinders
    obstacles += [{"kind": "cylinder", "center": cyl.center[k].tolist(),
                   "axis": cyl.axis[k].tolist(), "radius": float(cyl.radius[k]),
                   "length": float(cyl.length[k])} for k in range(cyl.count)]  # fmt: skip
    # Moving obstacles keep their velocities (a seabed needs its height file: not written)
    for vel, first in (
        (sc.obstacle_velocities, 0),
        (sc.cylinder_velocities, len(sc.obstacle_radii)),
    ):
        if vel is not None:
            for k, v in enumerate(np.asarray(vel, dtype=float)):
                obstacles[first + k]["velocity"] = v.tolist()
    tr = sc.tracks or Tracks.empty()
    for q in range(tr.count):  # a tracked obstacle has a track and a speed, no velocity
        kind, i = tr.rows[q, :2]
        table = obstacles[i + (0 if kind == SPHERE else len(sc.obstacle_radii))]
        table["speed"] = float(np.linalg.norm(table.pop("velocity")))
        table["track"] = tr.waypoints(q).tolist()
    if obstacles:
        data["obstacles"] = obstacles
    if sc.altitude is not None:
        data["altitude"] = float(sc.altitude)
    V, alpha, beta = sc.current
    direction = {"alpha_deg": math.degrees(alpha), "beta_deg": math.degrees(beta)}
    cp = sc.current_params
    if cp is not None:
        data["current"] = {"vmin": cp.V_min, "vmax": cp.V_max, "mu": cp.mu, "sigma": cp.sigma,
                           "speed0": float(V), **direction}  # fmt: skip
    elif sc.current != (0.0, 0.0, 0.0):
        data["current"] = {"speed": float(V), **direction}
    return data


def load_scenario_file(path: str | Path) -> Scenario:
    """Read a scenario TOML file (format in the README); errors name the file and the key."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{path}: is a folder, not a scenario file")
    if not path.is_file():
        raise FileNotFoundError(f"scenario file not found: {path}")
    data = read_toml(path)
    try:
        return _scenario_from_dict(data, path.stem, path.parent)
    except ValueError as exc:
        raise ConfigError(f"{path}: {exc}") from None


class ScenarioSource:
    """A scenario by name or file, resolved once; `sample(rng)` gives one episode's world."""

    def __init__(self, spec: str | Path, config: ScenarioConfig | None = None,
                 current_params: CurrentParams | None = None) -> None:  # fmt: skip
        self.config = config or ScenarioConfig()
        self.current_params = current_params
        self._fixed: Scenario | None = None
        self._trap = None
        spec_str = str(spec)
        extra_levels, extra_tests = _extra()
        self._extra = extra_levels.get(spec_str)
        if spec_str.startswith(MIX_PREFIX):
            self._extra = LevelMix(spec_str, self.config, current_params)
        from auv3d.world.traps import TRAP_SCENARIOS  # (imports this module: here, not on top)

        if spec_str in LEVELS or self._extra is not None:
            self.name = spec_str
        elif spec_str in TRAP_SCENARIOS:  # traps, trapmix, heldout_traps, deadend_random
            self.name = spec_str
            self._trap = TRAP_SCENARIOS[spec_str]
        elif spec_str in _TESTS or spec_str in extra_tests:
            self.name = spec_str
            self._fixed = (_TESTS.get(spec_str) or extra_tests[spec_str])()
        elif spec_str.endswith(".toml") or Path(spec_str).exists():
            self._fixed = load_scenario_file(spec_str)
            self.name = self._fixed.name
        else:
            raise ValueError(
                f"unknown scenario {spec_str!r}: use one of "
                f"{', '.join(LEVELS + tuple(extra_levels) + TESTS + tuple(extra_tests))}, "
                f"{', '.join(TRAP_SCENARIOS)}, a mix of levels ({MIX_PREFIX}LEVEL=WEIGHT,...) "
                "or a path to a .toml scenario file"
            )

    @property
    def is_random(self) -> bool:
        return self._fixed is None

    @property
    def parts(self) -> tuple[str, ...]:
        """The levels its episodes come from: a mix's parts, else its own name."""
        return self._extra.names if isinstance(self._extra, LevelMix) else (self.name,)

    @property
    def max_obstacles(self) -> int:
        """Upper bound on the spheres of any episode."""
        if self._fixed is not None:
            return len(self._fixed.obstacle_radii)
        if self._extra is not None:
            return self._extra.max_spheres(self.config)
        if self._trap is not None:
            return self._trap.max_spheres
        k = LEVELS.index(self.name)
        c = self.config
        return int(k >= 1) + c.n_on_path_extra * (k >= 2) + c.n_off_path * (k >= 3)

    @property
    def max_cylinders(self) -> int:
        """Upper bound on the cylinders of any episode (random levels have none)."""
        if self._extra is not None:
            return self._extra.max_cylinders(self.config)
        if self._trap is not None:
            return self._trap.max_cylinders
        return 0 if self._fixed is None else self._fixed.cylinders.count

    def terrain_bank(self, num_envs: int) -> tuple[int, int, int]:
        """(maps, nx, ny) a batch of `num_envs` allocates for the seabed: one shared map for a
        fixed scenario, one per environment for a level; (0, 0, 0) without a seabed."""
        if self._fixed is not None:
            t = self._fixed.terrain
            return (0, 0, 0) if t is None else (1, *t.shape)
        if self._extra is not None and self._extra.terrain:
            return (num_envs, *self._extra.terrain_shape())
        return 0, 0, 0

    @property
    def has_noisy_current(self) -> bool:
        """Whether episodes may carry a Gauss-Markov current with noise."""
        if self._fixed is not None:
            cp = self._fixed.current_params
            return cp is not None and cp.sigma > 0
        cp = self.current_params or CurrentParams()
        if self._extra is not None:
            return self._extra.noisy_current and cp.sigma > 0
        if self._trap is not None and not self._trap.noisy_current:
            return False
        return self.name in ("expert", "trapmix") and cp.sigma > 0

    @property
    def max_waypoints(self) -> int:
        if self._fixed is not None:
            return self._fixed.path.n
        if self._extra is not None:
            return self._extra.max_waypoints(self.config)
        if self._trap is not None:  # (TrapConfig.n_waypoints <= 20)
            return max(self.config.n_waypoints, 20)
        return self.config.n_waypoints

    @property
    def has_terrain(self) -> bool:
        """Whether episodes may have a seabed."""
        if self._fixed is not None:
            return self._fixed.terrain is not None
        return self._extra is not None and self._extra.terrain

    def sample(self, rng: np.random.Generator) -> Scenario:
        if self._fixed is not None:
            return self._fixed
        if self._extra is not None:
            return self._extra.sample(rng, self.config, self.current_params)
        if self._trap is not None:
            return self._trap.sample(rng, self.config, self.current_params)
        return random_scenario(self.name, rng, self.config, self.current_params)


MIX_PREFIX = "mix:"


class LevelMix:
    """A training level drawn from other levels by weight, one draw per episode:
    ``mix:terrain=0.2,traffic_encounters=0.35,advanced=0.45`` (weights > 0, normalised to
    sum 1; a level named twice adds up). Every batch of a rollout then holds every kind of
    episode, where a curriculum's stages take them in turns (trained level after level, an
    agent keeps what came last: experiments/seabed.md). Each part is any random level
    `ScenarioSource` takes (fixed scenarios and files are not levels); an episode's name is
    ``mix/<part's name>``."""

    def __init__(self, spec: str, config: ScenarioConfig,
                 current_params: CurrentParams | None = None) -> None:  # fmt: skip
        weights: dict[str, float] = {}
        for item in spec[len(MIX_PREFIX):].split(","):  # fmt: skip
            name, eq, w = item.strip().partition("=")
            try:
                weight = float(w) if eq else math.nan
            except ValueError:
                weight = math.nan
            if not (math.isfinite(weight) and weight > 0):
                raise ValueError(f"{spec!r}: {item.strip()!r} is not level=weight with a "
                                 "weight > 0")  # fmt: skip
            weights[name.strip()] = weights.get(name.strip(), 0.0) + weight
        self.parts = tuple(ScenarioSource(name, config, current_params) for name in weights)
        for part in self.parts:
            if not part.is_random:
                raise ValueError(f"{spec!r}: {part.name!r} is a fixed scenario; a mix draws "
                                 "from levels")  # fmt: skip
        self.names = tuple(weights)
        w = np.array(list(weights.values()))
        self.cumulative = np.cumsum(w / w.sum())
        self.terrain = any(p.has_terrain for p in self.parts)
        self.noisy_current = any(p.has_noisy_current for p in self.parts)

    def max_spheres(self, config: ScenarioConfig) -> int:
        return max(p.max_obstacles for p in self.parts)

    def max_cylinders(self, config: ScenarioConfig) -> int:
        return max(p.max_cylinders for p in self.parts)

    def max_waypoints(self, config: ScenarioConfig) -> int:
        return max(p.max_waypoints for p in self.parts)

    def terrain_shape(self) -> tuple[int, int]:
        """The largest map of its parts (the batch's bank grows for a larger one)."""
        shapes = [p.terrain_bank(1)[1:] for p in self.parts if p.has_terrain]
        return max(s[0] for s in shapes), max(s[1] for s in shapes)

    def sample(self, rng: np.random.Generator, config: ScenarioConfig,
               current_params: CurrentParams | None = None) -> Scenario:  # fmt: skip
        k = min(int(np.searchsorted(self.cumulative, rng.random(), side="right")),
                len(self.parts) - 1)  # fmt: skip
        sc = self.parts[k].sample(rng)
        return dataclasses.replace(sc, name=f"mix/{sc.name}")


def _extra() -> tuple[dict, dict]:
    """The seabed and traffic levels (name -> an object with ``sample(rng, config,
    current_params)``, ``max_spheres(config)``, ``max_waypoints(config)``, ``terrain``,
    ``noisy_current``) and tests (name -> a
    function giving the `Scenario`); imported here, on use, since those modules build on
    this one."""
    from auv3d.world import terrain_scenarios, traffic

    return ({**terrain_scenarios.LEVELS, **traffic.LEVELS},
            {**terrain_scenarios.TESTS, **traffic.TESTS})  # fmt: skip
