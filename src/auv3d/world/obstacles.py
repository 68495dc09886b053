"""Obstacles: typed arrays by kind, and everything a shape must answer, in one module.

Each obstacle kind is a group of arrays in `ObstacleBatch` (per environment n, the first
``n_<kind>[n]`` rows are used; the rest is padding that is never read). This module owns, for
every kind:

* validation of user input (`check_spheres`),
* packing per-environment obstacle sets into a batch (`pad_obstacles`, `ObstacleBatch.empty`,
  `set_obstacles`),
* the distance from a point to the nearest surface (`clearance`: collisions and the
  clearance statistics),
* exact ray intersection for the sonar (`cast_rays`), after a broad phase that skips whole
  image rows outside each obstacle's angular disc (exact: no reading changes; the dead
  end's 101 spheres scan 2x faster).

Adding a shape means adding its arrays here (and to `set_obstacles`), its branch in `clearance`
and `cast_rays`, its field on `Scenario` and its TOML table (`auv3d.world.scenarios`:
`OBSTACLE_TABLES`), its arrays in `auv3d.analysis.rollout.Rollout` and its drawing
(`auv3d.envs.render.draw_cylinder` for cylinders, used by `auv3d.analysis.plotting` too).

Kinds today:

* spheres: centre [m], radius [m];
* capped cylinders (pillars, pipes): mid-point of the axis [m], unit axis direction, radius [m]
  and half-length [m] (the caps are the discs at centre +- half_length * axis). Users give
  the full length (`Cylinders`, TOML ``length``); the batch keeps the half, which the geometry
  uses;
* the seabed: a height map (`auv3d.world.terrain`, which holds its geometry). Maps sit in a
  bank, ``ter_*`` (T maps), and environment n uses map ``ter_id[n]`` (-1: no seabed), so
  that the N environments of a fixed scenario share one map.

Spheres and cylinders may move (traffic, `auv3d.world.traffic`): with ``moving[n]``,
`advance_obstacles` moves environment n's centres by velocity x h each step, so that the
sonar and the collision rule see them where they are. A mover on a waypoint track (`Tracks`)
turns at each waypoint onto the next leg at the same speed, exactly (the distance it ran past
the corner in the step goes along the new leg), and goes on along its last leg after the last
waypoint; `obstacle_positions` gives the same positions at any time, for plots and tests.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numba import njit

from auv3d.vehicle.rotations import rzyx_entries
from auv3d.world.path import MAX_COORDINATE
from auv3d.world.terrain import (
    Terrain,
    cast_terrain_ray,
    shallowest_near,
    terrain_clearance,
    terrain_height,
)

__all__ = [
    "MAX_OBSTACLE_SIZE",
    "all_finite",
    "Cylinders",
    "ObstacleBatch",
    "Tracks",
    "advance_obstacles",
    "cast_rays",
    "check_cylinders",
    "check_spheres",
    "check_tracks",
    "clearance",
    "clearance_arrays",
    "obstacle_positions",
    "pad_obstacles",
    "set_obstacles",
    "track_velocity",
]


MAX_OBSTACLE_SIZE = 1e4
"""[m] Largest sphere radius and cylinder length (10 km); centres lie within the path's
`MAX_COORDINATE`, so every distance the kernels square stays far from overflow."""


def _check_extent(what: str, centers: np.ndarray, sizes: dict[str, np.ndarray]) -> None:
    """Centres within +-MAX_COORDINATE and sizes within MAX_OBSTACLE_SIZE, else a ValueError
    naming the row."""
    if centers.size and np.abs(centers).max() > MAX_COORDINATE:
        row = int(np.argwhere(np.abs(centers) > MAX_COORDINATE)[0, 0])
        raise ValueError(f"{what} {row}: center lies beyond +-{MAX_COORDINATE:g} m "
                         f"({centers[row].tolist()})")  # fmt: skip
    for name, a in sizes.items():
        if a.size and a.max() > MAX_OBSTACLE_SIZE:
            row = int(np.argmax(a))
            raise ValueError(f"{what} {row}: {name} must be <= {MAX_OBSTACLE_SIZE:g} m, got "
                             f"{a[row]}")  # fmt: skip


class Cylinders(NamedTuple):
    """Capped cylinders of one scene, K rows each (K may be 0); `check_cylinders` builds them."""

    center: np.ndarray
    """(K, 3) NED mid-points of the axes [m]."""
    axis: np.ndarray
    """(K, 3) unit axis directions [-]."""
    radius: np.ndarray
    """(K,) radii [m]."""
    length: np.ndarray
    """(K,) full lengths, cap to cap [m]."""

    @staticmethod
    def empty() -> Cylinders:
        """No cylinders."""
        return Cylinders(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0))

    @property
    def count(self) -> int:
        """Number of cylinders K."""
        return self.radius.shape[0]


SPHERE, CYLINDER = 0, 1
"""Kinds of obstacle a track moves (column 0 of `Tracks.rows`)."""

MAX_TRACK_POINTS = 64
"""Most waypoints in one track."""

MIN_LEG = 0.1
"""[m] Shortest leg of a track (from the centre to the first waypoint, or between two)."""


class Tracks(NamedTuple):
    """Waypoint tracks of the moving obstacles of one scene (`check_tracks` builds them).

    Track q moves obstacle ``rows[q, 1]`` of kind ``rows[q, 0]`` (`SPHERE` or `CYLINDER`)
    from its centre through ``points[rows[q, 2] : rows[q, 2] + rows[q, 3]]`` in turn at the
    speed of its velocity, which points from the centre to the first waypoint; after the last
    waypoint it goes on along its last leg."""

    rows: np.ndarray
    """(Q, 4) int64: kind, obstacle index, first point, number of points."""
    points: np.ndarray
    """(P, 3) NED waypoints [m] of all tracks, track after track."""

    @staticmethod
    def empty() -> Tracks:
        """No tracks."""
        return Tracks(np.zeros((0, 4), dtype=np.int64), np.zeros((0, 3)))

    @property
    def count(self) -> int:
        """Number of tracks Q."""
        return self.rows.shape[0]

    def waypoints(self, q: int) -> np.ndarray:
        """(W, 3) waypoints of track q."""
        first, n = self.rows[q, 2], self.rows[q, 3]
        return self.points[first : first + n]


def track_velocity(center, track, speed: float) -> np.ndarray:
    """(3,) NED velocity [m/s] that starts a mover at `center` on `track` (W, 3) at `speed`:
    towards the first waypoint."""
    d = np.asarray(track, dtype=float).reshape(-1, 3)[0] - np.asarray(center, dtype=float)
    return float(speed) * d / np.linalg.norm(d)


def check_tracks(spheres: dict, cylinders: dict, sphere_centers, sphere_velocities,
                 cyl_centers, cyl_velocities) -> Tracks | None:  # fmt: skip
    """`Tracks` from {obstacle index: (W, 3) waypoints} per kind, checked against the
    obstacles' centres and velocities (a tracked obstacle moves towards its first waypoint,
    as `track_velocity` starts it); None without tracks. A ValueError names the first bad
    track."""
    rows, points = [], []
    kinds = ((SPHERE, spheres, sphere_centers, sphere_velocities),
             (CYLINDER, cylinders, cyl_centers, cyl_velocities))  # fmt: skip
    for kind, tracks, centers, vel in kinds:
        what = "sphere" if kind == SPHERE else "cylinder"
        centers = np.asarray(centers, dtype=float).reshape(-1, 3)
        vel = np.zeros_like(centers) if vel is None else np.asarray(vel, dtype=float)
        for i, pts in sorted(tracks.items()):
            pts = np.asarray(pts, dtype=float)
            if not 0 <= i < len(centers):
                raise ValueError(f"track of {what} {i}: there are {len(centers)} {what}s")
            if pts.ndim != 2 or pts.shape[1] != 3 or not 1 <= len(pts) <= MAX_TRACK_POINTS:
                raise ValueError(f"track of {what} {i}: 1 to {MAX_TRACK_POINTS} waypoints "
                                 f"(x, y, z) [m], got shape {list(pts.shape)}")  # fmt: skip
            if not np.isfinite(pts).all() or np.abs(pts).max() > MAX_COORDINATE:
                raise ValueError(f"track of {what} {i}: waypoints must be finite and within "
                                 f"+-{MAX_COORDINATE:g} m")  # fmt: skip
            legs = np.linalg.norm(np.diff(np.vstack([centers[i], pts]), axis=0), axis=1)
            if legs.min() < MIN_LEG:
                k = int(np.argmin(legs))
                raise ValueError(f"track of {what} {i}: leg {k} is {legs[k]:.3g} m long; "
                                 f"legs must be at least {MIN_LEG:g} m")  # fmt: skip
            speed = float(np.linalg.norm(vel[i]))
            if speed == 0.0 or not np.allclose(vel[i], track_velocity(centers[i], pts, speed),
                                               rtol=1e-9, atol=1e-12):  # fmt: skip
                raise ValueError(f"track of {what} {i}: its velocity must point from its "
                                 f"centre to its first waypoint (track_velocity)")  # fmt: skip
            rows.append((kind, i, sum(len(p) for p in points), len(pts)))
            points.append(pts)
    if not rows:
        return None
    return Tracks(np.array(rows, dtype=np.int64), np.vstack(points))


def obstacle_positions(centers, velocities, cyl_centers, cyl_velocities, tracks: Tracks | None,
                       t: float) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(sphere centres (M, 3), cylinder centres (K, 3)) [m] at time t [s] of obstacles that
    start at `centers` / `cyl_centers` with their velocities (None: still) and, where
    `tracks` says, follow waypoint tracks: the positions `advance_obstacles` steps through."""
    out = []
    for c, v in ((centers, velocities), (cyl_centers, cyl_velocities)):
        c = np.array(c, dtype=float).reshape(-1, 3)
        if v is not None and np.size(v):
            c = c + t * np.asarray(v, dtype=float).reshape(-1, 3)
        out.append(c)
    for q in range(0 if tracks is None else tracks.count):
        kind, i = tracks.rows[q, :2]
        c0 = np.asarray(centers if kind == SPHERE else cyl_centers, dtype=float).reshape(-1, 3)[i]
        v = np.asarray(velocities if kind == SPHERE else cyl_velocities, dtype=float)[i]
        out[kind][i] = _along_track(c0, tracks.waypoints(q), float(np.linalg.norm(v)) * t)
    return out[0], out[1]


def _along_track(start: np.ndarray, track: np.ndarray, s: float) -> np.ndarray:
    """The point s [m] along the polyline start -> track[0] -> ... (past its end, along the
    last leg)."""
    p = start
    for w in track:
        leg = float(np.linalg.norm(w - p))
        if s <= leg:
            return p + (w - p) * (s / leg)
        s -= leg
        u, p = (w - p) / leg, w
    return p + u * s


class ObstacleBatch(NamedTuple):
    """The obstacles of N environments, one group of padded arrays per kind."""

    sphere_center: np.ndarray
    """(N, S, 3) NED centres [m]."""
    sphere_radius: np.ndarray
    """(N, S) radii [m]."""
    n_spheres: np.ndarray
    """(N,) int64: spheres used by environment n."""
    cyl_center: np.ndarray
    """(N, C, 3) NED mid-points of the cylinder axes [m]."""
    cyl_axis: np.ndarray
    """(N, C, 3) unit axis directions [-]."""
    cyl_radius: np.ndarray
    """(N, C) radii [m]."""
    cyl_half_length: np.ndarray
    """(N, C) half-lengths [m]: the caps sit at centre +- half_length * axis."""
    n_cylinders: np.ndarray
    """(N,) int64: cylinders used by environment n."""
    ter_h: np.ndarray
    """(T, GX, GY) seabed depths [m] of T height maps, each padded to the largest."""
    ter_geom: np.ndarray
    """(T, 5) per map: x0, y0, dx, dy, h_min in m (h_min: its shallowest node)."""
    ter_size: np.ndarray
    """(T, 2) int64 nodes (nx, ny) each map uses."""
    ter_id: np.ndarray
    """(N,) int64: the map environment n uses, -1 for none (open water)."""
    sphere_velocity: np.ndarray
    """(N, S, 3) NED velocities of the spheres [m/s] (used where moving[n])."""
    cyl_velocity: np.ndarray
    """(N, C, 3) NED velocities of the cylinders [m/s] (used where moving[n])."""
    moving: np.ndarray
    """(N,) bool: environment n has moving obstacles."""
    track: np.ndarray
    """(N, Q, 5) int64 per track of environment n: kind, obstacle index, first point,
    number of points (`Tracks.rows`) and the waypoint it heads for (it stays at the last one:
    past it the mover keeps its last leg)."""
    n_tracks: np.ndarray
    """(N,) int64: tracks used by environment n."""
    track_point: np.ndarray
    """(N, P, 3) NED waypoints [m] of environment n's tracks (`Tracks.points`)."""

    @staticmethod
    def empty(num_envs: int, spheres: int = 1, cylinders: int = 1,
              terrain_bank: tuple[int, int, int] = (0, 0, 0)) -> ObstacleBatch:  # fmt: skip
        """Room for `spheres` spheres and `cylinders` cylinders per environment (at least 1 of
        each, so arrays are never empty) and `terrain_bank` = (maps, nx, ny) height maps (at
        least one of 2 x 2 nodes); no seabed yet."""
        s, k = max(int(spheres), 1), max(int(cylinders), 1)
        t, gx, gy = max(terrain_bank[0], 1), max(terrain_bank[1], 2), max(terrain_bank[2], 2)
        n = num_envs
        return ObstacleBatch(np.zeros((n, s, 3)), np.zeros((n, s)), np.zeros(n, dtype=np.int64),
                             np.zeros((n, k, 3)), np.zeros((n, k, 3)), np.zeros((n, k)),
                             np.zeros((n, k)), np.zeros(n, dtype=np.int64),
                             np.zeros((t, gx, gy)), np.ones((t, 5)), np.full((t, 2), 2, np.int64),
                             np.full(n, -1, dtype=np.int64), np.zeros((n, s, 3)),
                             np.zeros((n, k, 3)), np.zeros(n, dtype=np.bool_),
                             np.zeros((n, 1, 5), np.int64), np.zeros(n, np.int64),
                             np.zeros((n, 1, 3)))  # fmt: skip

    @property
    def capacity(self) -> int:
        """Spheres each environment can hold."""
        return self.sphere_radius.shape[1]

    @property
    def cylinder_capacity(self) -> int:
        """Cylinders each environment can hold."""
        return self.cyl_radius.shape[1]


def _grow(a: np.ndarray, rows: int) -> np.ndarray:
    """a (N, C, ...) with `rows` zero rows appended along axis 1."""
    return np.concatenate([a, np.zeros((a.shape[0], rows, *a.shape[2:]))], 1)


def set_obstacles(batch: ObstacleBatch, i: int, centers, radii,
                  cylinders: Cylinders | None = None, terrain: Terrain | None = None,
                  terrain_slot: int | None = None, velocities=None,
                  cylinder_velocities=None,
                  tracks: Tracks | None = None) -> ObstacleBatch:  # fmt: skip
    """Environment i gets spheres (centers (M, 3), radii (M,)), `cylinders` (a checked
    `Cylinders`; None: none), the seabed `terrain` (a checked `Terrain`, written into map
    slot `terrain_slot`, default i; None: open water), the obstacles' NED velocities
    (M, 3) / (K, 3) [m/s] (None: still) and their waypoint `tracks` (checked, `check_tracks`;
    None: straight lines); returns the batch, grown if it lacks room (a new `ObstacleBatch`:
    the tuple is immutable, its arrays are not)."""
    m = len(radii)
    if m > batch.capacity:
        grow = m - batch.capacity
        batch = batch._replace(sphere_center=_grow(batch.sphere_center, grow),
                               sphere_radius=_grow(batch.sphere_radius, grow),
                               sphere_velocity=_grow(batch.sphere_velocity, grow))  # fmt: skip
    batch.sphere_center[i, :m] = centers
    batch.sphere_radius[i, :m] = radii
    batch.n_spheres[i] = m
    k = 0 if cylinders is None else cylinders.count
    if k > batch.cylinder_capacity:
        grow = k - batch.cylinder_capacity
        batch = batch._replace(
            cyl_center=_grow(batch.cyl_center, grow),
            cyl_axis=_grow(batch.cyl_axis, grow),
            cyl_radius=_grow(batch.cyl_radius, grow),
            cyl_half_length=_grow(batch.cyl_half_length, grow),
            cyl_velocity=_grow(batch.cyl_velocity, grow),
        )
    if k:
        batch.cyl_center[i, :k] = cylinders.center
        batch.cyl_axis[i, :k] = cylinders.axis
        batch.cyl_radius[i, :k] = cylinders.radius
        batch.cyl_half_length[i, :k] = 0.5 * cylinders.length
    batch.n_cylinders[i] = k
    moving = False
    for vel, rows, out in ((velocities, m, batch.sphere_velocity),
                           (cylinder_velocities, k, batch.cyl_velocity)):  # fmt: skip
        out[i] = 0.0
        if vel is not None and rows:
            out[i, :rows] = vel
            moving |= bool(np.any(out[i, :rows] != 0.0))
    batch.moving[i] = moving
    batch = _set_tracks(batch, i, tracks or Tracks.empty())
    if terrain is None:
        batch.ter_id[i] = -1
        return batch
    return _set_terrain(batch, i, terrain, i if terrain_slot is None else int(terrain_slot))


def _set_tracks(batch: ObstacleBatch, i: int, tracks: Tracks) -> ObstacleBatch:
    """Environment i gets `tracks` (the batch grown as needed), each heading for its first
    waypoint."""
    q, p = tracks.count, len(tracks.points)
    if q > batch.track.shape[1]:
        batch = batch._replace(track=_grow(batch.track, q - batch.track.shape[1]).astype(np.int64))
    if p > batch.track_point.shape[1]:
        batch = batch._replace(track_point=_grow(batch.track_point, p - batch.track_point.shape[1]))
    batch.track[i, :q, :4] = tracks.rows
    batch.track[i, :q, 4] = 0
    batch.track_point[i, :p] = tracks.points
    batch.n_tracks[i] = q
    return batch


def _set_terrain(batch: ObstacleBatch, i: int, terrain: Terrain, slot: int) -> ObstacleBatch:
    """Map `terrain` into bank slot `slot` (grown as needed) for environment i."""
    nx, ny = terrain.heights.shape
    t, gx, gy = batch.ter_h.shape
    if slot >= t or nx > gx or ny > gy:
        T, GX, GY = max(t, slot + 1), max(gx, nx), max(gy, ny)
        h = np.zeros((T, GX, GY))
        h[:t, :gx, :gy] = batch.ter_h
        geom, size = np.ones((T, 5)), np.full((T, 2), 2, np.int64)
        geom[:t], size[:t] = batch.ter_geom, batch.ter_size
        batch = batch._replace(ter_h=h, ter_geom=geom, ter_size=size)
    batch.ter_h[slot, :nx, :ny] = terrain.heights
    batch.ter_geom[slot, :2] = terrain.origin
    batch.ter_geom[slot, 2:4] = terrain.spacing
    batch.ter_geom[slot, 4] = terrain.heights.min()
    batch.ter_size[slot] = nx, ny
    batch.ter_id[i] = slot
    return batch


# --------------------------------------------------------------------------------------------
# Compiled queries
# --------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _cylinder_distance(px, py, pz, cx, cy, cz, ax, ay, az, r, h):
    """Signed distance [m] from (px, py, pz) to the surface of the capped cylinder (centre c,
    unit axis a, radius r, half-length h); negative inside.

    In the (radial q, axial s) half-plane the solid is the rectangle q <= r, |s| <= h; the
    distance to a rectangle is the length of the outward excess (max(q - r, 0),
    max(|s| - h, 0)), or, inside, the larger (least negative) of the two excesses."""
    vx, vy, vz = px - cx, py - cy, pz - cz
    s = vx * ax + vy * ay + vz * az
    # Perpendicular part formed explicitly: |v|^2 - s^2 cancels badly far along the axis.
    wx, wy, wz = vx - s * ax, vy - s * ay, vz - s * az
    dq = math.sqrt(wx * wx + wy * wy + wz * wz) - r
    ds = abs(s) - h
    if dq <= 0.0 and ds <= 0.0:
        return max(dq, ds)
    return math.sqrt(max(dq, 0.0) ** 2 + max(ds, 0.0) ** 2)


@njit(cache=True)
def clearance(ob, n, px, py, pz):
    """Distance [m] from the point (px, py, pz) to the nearest obstacle surface of environment
    n; negative inside an obstacle, inf without obstacles. The env step calls
    `clearance_arrays` with the fields bound before its loop."""
    return clearance_arrays(ob.sphere_center, ob.sphere_radius, ob.n_spheres, ob.cyl_center,
                            ob.cyl_axis, ob.cyl_radius, ob.cyl_half_length, ob.n_cylinders,
                            ob.ter_id, ob.ter_h, ob.ter_geom, ob.ter_size, n, px, py,
                            pz)  # fmt: skip


@njit(cache=True)
def clearance_arrays(sphere_center, sphere_radius, n_spheres, cyl_center, cyl_axis, cyl_radius,
                     cyl_half_length, n_cylinders, ter_id, ter_h, ter_geom, ter_size, n, px,
                     py, pz):  # fmt: skip
    """`clearance` on the arrays of `ObstacleBatch` (same names). Reading a struct's array
    fields inside the env step's loop costs an atomic reference count up and down per field
    and call: on the advanced level (8 spheres) 170 ns a call through the struct, 46 ns like
    this; on the dead end (101) 486 and 207 ns (measured 2026-12-24). Skipping the square root
    of spheres that cannot be the nearest measured slower on the dead end (393 ns): the
    branch-free loop pipelines."""
    best = math.inf
    for m in range(n_spheres[n]):
        d = math.sqrt((px - sphere_center[n, m, 0]) ** 2 + (py - sphere_center[n, m, 1]) ** 2
                      + (pz - sphere_center[n, m, 2]) ** 2) - sphere_radius[n, m]  # fmt: skip
        best = min(best, d)
    for m in range(n_cylinders[n]):
        d = _cylinder_distance(px, py, pz, cyl_center[n, m, 0], cyl_center[n, m, 1],
                               cyl_center[n, m, 2], cyl_axis[n, m, 0], cyl_axis[n, m, 1],
                               cyl_axis[n, m, 2], cyl_radius[n, m],
                               cyl_half_length[n, m])  # fmt: skip
        best = min(best, d)
    slot = ter_id[n]
    if slot >= 0:
        d = terrain_clearance(ter_h[slot], ter_geom[slot], ter_size[slot], px, py, pz)
        best = min(best, d)
    return best


@njit(cache=True)
def advance_obstacles(ob, n, h):
    """Move environment n's spheres and cylinders by their velocities over a step of h [s]
    (nothing without moving obstacles)."""
    if not ob.moving[n]:
        return
    c, v = ob.sphere_center[n], ob.sphere_velocity[n]
    for m in range(ob.n_spheres[n]):
        for k in range(3):
            c[m, k] += v[m, k] * h
    c, v = ob.cyl_center[n], ob.cyl_velocity[n]
    for m in range(ob.n_cylinders[n]):
        for k in range(3):
            c[m, k] += v[m, k] * h
    for q in range(ob.n_tracks[n]):
        _turn_corners(ob, n, q)


@njit(cache=True, inline="always")
def _turn_corners(ob, n, q):
    """Track q of environment n after a straight step: for each waypoint the mover has
    passed, put it onto the next leg as far past the waypoint as it ran past it, at the same
    speed (after the last waypoint it keeps its last leg)."""
    row = ob.track[n, q]
    i, first, count = row[1], row[2], row[3]
    c = ob.sphere_center[n, i] if row[0] == SPHERE else ob.cyl_center[n, i]
    v = ob.sphere_velocity[n, i] if row[0] == SPHERE else ob.cyl_velocity[n, i]
    while row[4] < count - 1:
        w, nxt = ob.track_point[n, first + row[4]], ob.track_point[n, first + row[4] + 1]
        dx, dy, dz = c[0] - w[0], c[1] - w[1], c[2] - w[2]
        if dx * v[0] + dy * v[1] + dz * v[2] < 0.0:  # not there yet
            return
        past = math.sqrt(dx * dx + dy * dy + dz * dz)
        ux, uy, uz = nxt[0] - w[0], nxt[1] - w[1], nxt[2] - w[2]
        leg = math.sqrt(ux * ux + uy * uy + uz * uz)
        speed = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        ux, uy, uz = ux / leg, uy / leg, uz / leg
        c[0], c[1], c[2] = w[0] + past * ux, w[1] + past * uy, w[2] + past * uz
        v[0], v[1], v[2] = speed * ux, speed * uy, speed * uz
        row[4] += 1


# Rows whose elevation band lies this far (in sine of elevation) outside an obstacle's
# angular disc are skipped; ~1e9 times the rounding error of the terms, so no hit is lost.
ROW_CULL_MARGIN = 1e-7


@njit(cache=True, inline="always")
def _disc_edges(xb, yb, zb, L2, R):
    """The angular disc of a sphere of radius R [m] seen in the direction (xb, yb, zb) [m]
    ({b}, |.|^2 = L2): sines of its upper and lower edge elevations, each times L2 [m^2], or
    +-inf where the disc reaches over that pole (or the sonar is inside the sphere).

    With el the centre's elevation (sin el = -zb / L, cos el = q / L, q = |(xb, yb)|) and
    half the disc's angular radius (sin half = R / L, cos half = sqrt(L2 - R^2) / L):
    sin(el +- half) L2 = -zb sqrt(L2 - R^2) +- q R, and the edge is below its pole where
    cos(el +- half) L2 = q sqrt(L2 - R^2) -+ (-zb) R > 0."""
    c2 = L2 - R * R
    if c2 <= 0.0:
        return math.inf, -math.inf
    sc, q, up = math.sqrt(c2), math.sqrt(xb * xb + yb * yb), -zb
    upper = up * sc + q * R if q * sc - up * R > 0.0 else math.inf
    lower = up * sc - q * R if q * sc + up * R > 0.0 else -math.inf
    return upper, lower


@njit(cache=True, inline="always")
def _row_misses(s_lo, s_hi, upper, lower, L2):
    """No ray whose elevation's sine lies in [s_lo, s_hi] meets the disc with edges
    `_disc_edges`: the angle between two directions is at least their elevations' difference,
    so a row wholly above the upper edge or below the lower one misses."""
    m = ROW_CULL_MARGIN * L2
    return s_lo * L2 > upper + m or s_hi * L2 < lower - m


@njit(cache=True, inline="always")
def _column_planes(ray_dirs_b, range_m, col_n, col_slack):
    """Broad phase over columns: for each image column i, the unit normal col_n[i] (3,) of a
    plane through the sonar that its rays lie in or near, and col_slack[i] [m] = `range_m`
    times the largest |col_n[i] . d| over its rays. `ray_directions`' columns lie in
    vertical planes (slack 0, up to rounding); any other layout gets the slack it needs, or
    an infinite one (no culling) where a column's end rays are parallel."""
    n_rows, n_cols = ray_dirs_b.shape[0], ray_dirs_b.shape[1]
    for i in range(n_cols):
        a, b = ray_dirs_b[0, i], ray_dirs_b[n_rows - 1, i]
        nx = a[1] * b[2] - a[2] * b[1]
        ny = a[2] * b[0] - a[0] * b[2]
        nz = a[0] * b[1] - a[1] * b[0]
        norm = math.sqrt(nx * nx + ny * ny + nz * nz)
        if norm < 1e-9:  # one row, or (nearly) parallel end rays: every ray stays in
            col_n[i, 0], col_n[i, 1], col_n[i, 2], col_slack[i] = 0.0, 0.0, 0.0, math.inf
            continue
        nx, ny, nz = nx / norm, ny / norm, nz / norm
        worst = 0.0
        for j in range(n_rows):
            d = ray_dirs_b[j, i]
            worst = max(worst, abs(nx * d[0] + ny * d[1] + nz * d[2]))
        col_n[i, 0], col_n[i, 1], col_n[i, 2], col_slack[i] = nx, ny, nz, range_m * worst


@njit(cache=True, inline="always")
def _column_span(col_n, col_slack, xb, yb, zb, R, tol):
    """The first and last image column whose rays can meet a sphere of radius R [m] centred
    at (xb, yb, zb) ({b}); first > last where none can. A ray's points t d (t <= range) lie
    within col_slack of its column's plane and a hit point within R of the centre, so a
    column is in only where the centre lies within R + col_slack (+ `tol` for rounding) of
    its plane. The columns between first and last are all kept: exact tests decide."""
    first, last = col_n.shape[0], -1
    for i in range(col_n.shape[0]):
        dist = abs(col_n[i, 0] * xb + col_n[i, 1] * yb + col_n[i, 2] * zb)
        if not dist > R + col_slack[i] + tol:
            first, last = min(first, i), i
    return first, last


@njit(cache=True, error_model="numpy")
def cast_rays(ob, n, p_n, attitude, ray_dirs_b, range_m, out):
    """Distances [m] along body-frame rays ray_dirs_b (R, C, 3) (unit, x component > 0) from
    p_n (3,) [m] at `attitude` (3,) = `[phi, theta, psi]` [rad] to the nearest obstacle surface of
    environment n, into out (R, C): `range_m` where nothing is hit within range, all zeros when
    p_n is inside an obstacle.

    Obstacle vectors are turned into {b} once (d_n . v = d_b . R^T v) instead of rotating every
    ray: the same number.
    """
    n_rows, n_cols = out.shape[0], out.shape[1]
    for j in range(n_rows):
        for i in range(n_cols):
            out[j, i] = range_m
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = rzyx_entries(attitude[0], attitude[1],
                                                               attitude[2])  # fmt: skip
    # Broad phase over rows: the band [lo, hi] of the sines of the elevations (-d_z) of each
    # image row's rays (one elevation for `ray_directions`' rays, a band for any others).
    row_lo, row_hi = np.empty(n_rows), np.empty(n_rows)
    for j in range(n_rows):
        lo, hi = math.inf, -math.inf
        for i in range(n_cols):
            lo, hi = min(lo, -ray_dirs_b[j, i, 2]), max(hi, -ray_dirs_b[j, i, 2])
        row_lo[j], row_hi[j] = lo, hi
    # ...and over columns (`_column_planes`): filled at the first obstacle that gets past the
    # cheap culls, since over the seabed, in open water and for the altimeter's beam most
    # scans have none, and the planes cost as much as the rest of an empty scan
    col_n, col_slack = np.empty((n_cols, 3)), np.empty(n_cols)
    planes = False
    centers, radii = ob.sphere_center[n], ob.sphere_radius[n]
    for m in range(ob.n_spheres[n]):
        # Sphere |x - c| = r: the smaller root of t^2 - 2 b t + (|c - p|^2 - r^2) = 0 with
        # b = d . (c - p), closed form.
        r = radii[m]
        ox = centers[m, 0] - p_n[0]
        oy = centers[m, 1] - p_n[1]
        oz = centers[m, 2] - p_n[2]
        L2 = ox * ox + oy * oy + oz * oz
        c2 = L2 - r * r  # > 0 iff the sonar is outside the sphere
        if c2 <= 0.0:
            for j in range(n_rows):
                for i in range(n_cols):
                    out[j, i] = 0.0
            return
        # Cull: the nearest surface point (at L - r) lies beyond range.
        reach = range_m + r
        if L2 > reach * reach:
            continue
        # Cull: the sphere lies entirely in x_b < 0, where no ray (d_x > 0) goes. Only the
        # half-space test is safe: an angular window would have to widen by the sphere's size.
        xb = R00 * ox + R10 * oy + R20 * oz
        if xb < -r:
            continue
        yb = R01 * ox + R11 * oy + R21 * oz
        zb = R02 * ox + R12 * oy + R22 * oz
        if not planes:
            _column_planes(ray_dirs_b, range_m, col_n, col_slack)
            planes = True
        first, last = _column_span(col_n, col_slack, xb, yb, zb, r, ROW_CULL_MARGIN * reach)
        if first > last:
            continue
        upper, lower = _disc_edges(xb, yb, zb, L2, r)
        for j in range(n_rows):
            if _row_misses(row_lo[j], row_hi[j], upper, lower, L2):
                continue
            for i in range(first, last + 1):
                b = ray_dirs_b[j, i, 0] * xb + ray_dirs_b[j, i, 1] * yb + ray_dirs_b[j, i, 2] * zb
                # Outside the sphere both roots have the sign of b: a hit needs b > 0 and a
                # real root. Near root b - sqrt(disc), written without cancellation for far
                # spheres; computed for every ray and then selected, without branches, which
                # measured faster than branching on the rays' hits (error_model numpy: no
                # division check; a 0 / 0 here is never selected).
                disc = b * b - c2
                t = c2 / (b + math.sqrt(max(disc, 0.0)))
                cur = out[j, i]
                out[j, i] = t if (b > 0.0) & (disc >= 0.0) & (t < cur) else cur
    cc, ca = ob.cyl_center[n], ob.cyl_axis[n]
    cr, ch = ob.cyl_radius[n], ob.cyl_half_length[n]
    for m in range(ob.n_cylinders[n]):
        # Capped cylinder: in {b}, the ray x = t d from the sonar, P = p - c the sonar relative
        # to the centre, A the axis. Along the axis s(t) = s0 + t k (s0 = P . A, k = d . A);
        # across it P_perp + t d_perp, so the side |x_perp| = r is the quadratic
        # (1 - k^2) t^2 + 2 (P . d - s0 k) t + (|P_perp|^2 - r^2) = 0, a hit where |s(t)| <= h;
        # a cap s = +-h is a plane hit where the perpendicular distance is <= r. From outside
        # a convex solid the first surface point met is the smallest of these t.
        r, h = cr[m], ch[m]
        ox = p_n[0] - cc[m, 0]
        oy = p_n[1] - cc[m, 1]
        oz = p_n[2] - cc[m, 2]
        s0n = ox * ca[m, 0] + oy * ca[m, 1] + oz * ca[m, 2]
        wx = ox - s0n * ca[m, 0]
        wy = oy - s0n * ca[m, 1]
        wz = oz - s0n * ca[m, 2]
        c2 = wx * wx + wy * wy + wz * wz - r * r  # > 0 iff outside the infinite cylinder
        above = abs(s0n) - h  # > 0 iff outside the slab between the caps
        if c2 <= 0.0 and above <= 0.0:
            for j in range(n_rows):
                for i in range(n_cols):
                    out[j, i] = 0.0
            return
        # Cull: the bounding sphere (radius sqrt(r^2 + h^2)) lies beyond range.
        L2 = ox * ox + oy * oy + oz * oz
        reach = range_m + math.sqrt(r * r + h * h)
        if L2 > reach * reach:
            continue
        # P and A in {b} (v_b = R^T v_n)
        Px = R00 * ox + R10 * oy + R20 * oz
        Py = R01 * ox + R11 * oy + R21 * oz
        Pz = R02 * ox + R12 * oy + R22 * oz
        Ax = R00 * ca[m, 0] + R10 * ca[m, 1] + R20 * ca[m, 2]
        Ay = R01 * ca[m, 0] + R11 * ca[m, 1] + R21 * ca[m, 2]
        Az = R02 * ca[m, 0] + R12 * ca[m, 1] + R22 * ca[m, 2]
        # Cull: the whole solid lies in x_b < 0, where no ray goes. Its extent along x_b
        # about the centre is h |A_x| + r sqrt(1 - A_x^2) (the support function), exact.
        if -Px + h * abs(Ax) + r * math.sqrt(max(1.0 - Ax * Ax, 0.0)) < 0.0:
            continue
        # Columns and rows: the bounding sphere's (about P's opposite, the centre as seen)
        bound = math.sqrt(r * r + h * h)
        if not planes:
            _column_planes(ray_dirs_b, range_m, col_n, col_slack)
            planes = True
        first, last = _column_span(col_n, col_slack, -Px, -Py, -Pz, bound,
                                   ROW_CULL_MARGIN * reach)  # fmt: skip
        if first > last:
            continue
        upper, lower = _disc_edges(-Px, -Py, -Pz, L2, bound)
        for j in range(n_rows):
            if _row_misses(row_lo[j], row_hi[j], upper, lower, L2):
                continue
            for i in range(first, last + 1):
                dx, dy, dz = ray_dirs_b[j, i, 0], ray_dirs_b[j, i, 1], ray_dirs_b[j, i, 2]
                k = dx * Ax + dy * Ay + dz * Az
                qb = dx * Px + dy * Py + dz * Pz - s0n * k  # P_perp . d_perp
                qa = 1.0 - k * k  # |d_perp|^2
                best = out[j, i]
                # Side: from outside the infinite cylinder (c2 > 0) both roots have the sign
                # of -qb, so an entry ahead needs qb < 0; near root without cancellation.
                if c2 > 0.0 and qb < 0.0 and qa > 0.0:
                    disc = qb * qb - qa * c2
                    if disc >= 0.0:
                        t = c2 / (math.sqrt(disc) - qb)
                        if t < best and abs(s0n + t * k) <= h:
                            best = t
                # Cap: only the cap facing the sonar, reached moving towards it.
                if above > 0.0 and s0n * k < 0.0:
                    t = above / abs(k)
                    if t < best and qa * t * t + 2.0 * qb * t + c2 <= 0.0:
                        best = t
                out[j, i] = best
    slot = ob.ter_id[n]
    if slot >= 0:
        # Seabed: each ray in NED (d_n = R d_b) through the height map, up to the nearest hit
        # so far (auv3d.world.terrain.cast_terrain_ray); from below the seabed all zeros.
        th, tg, ts = ob.ter_h[slot], ob.ter_geom[slot], ob.ter_size[slot]
        inside, z, _, _ = terrain_height(th, tg, ts, p_n[0], p_n[1])
        if inside and p_n[2] >= z:
            for j in range(n_rows):
                for i in range(n_cols):
                    out[j, i] = 0.0
            return
        # The shallowest seabed any ray can reach: rays that never get that deep (most that
        # look up or level) skip the grid walk.
        h_min = max(tg[4], shallowest_near(th, tg, ts, p_n[0], p_n[1], range_m))
        for j in range(n_rows):
            for i in range(n_cols):
                bx, by, bz = ray_dirs_b[j, i, 0], ray_dirs_b[j, i, 1], ray_dirs_b[j, i, 2]
                dz = R20 * bx + R21 * by + R22 * bz
                if p_n[2] + max(dz, 0.0) * out[j, i] < h_min:
                    continue
                out[j, i] = cast_terrain_ray(th, tg, ts, p_n[0], p_n[1], p_n[2],
                                             R00 * bx + R01 * by + R02 * bz,
                                             R10 * bx + R11 * by + R12 * bz, dz, out[j, i],
                                             h_min)  # fmt: skip


# --------------------------------------------------------------------------------------------
# Checked input
# --------------------------------------------------------------------------------------------


def all_finite(a: np.ndarray) -> bool:
    """Whether every element of `a` is finite (the sonar's input checks use it too)."""
    # A sum is NaN/inf when any element is; only then is the elementwise test needed.
    return math.isfinite(float(a.sum())) or bool(np.isfinite(a).all())


def check_spheres(centers, radii) -> tuple[np.ndarray, np.ndarray]:
    """Spheres as contiguous float arrays (M, 3), (M,); bad shapes, NaN / inf and negative
    radii are a ValueError naming the entry."""
    centers = np.asarray(centers, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    if centers.size == 0 and radii.size == 0:
        return np.zeros((0, 3)), np.zeros(0)
    if centers.ndim != 2 or centers.shape[1] != 3:
        raise ValueError(f"centers must have shape (M, 3), got {centers.shape}")
    if radii.shape != (centers.shape[0],):
        raise ValueError(f"radii must have shape ({centers.shape[0]},), got {radii.shape}")
    if not all_finite(centers):
        row = int(np.argwhere(~np.isfinite(centers))[0, 0])
        raise ValueError(f"centers contain NaN or inf (row {row}: {centers[row].tolist()})")
    if not all_finite(radii):
        raise ValueError(f"radii contain NaN or inf (index {int(np.argmax(~np.isfinite(radii)))})")
    if radii.min() < 0.0:
        k = int(np.argmin(radii))
        raise ValueError(f"radii must be non-negative, radii[{k}] = {radii[k]}")
    _check_extent("sphere", centers, {"radius": radii})
    return np.ascontiguousarray(centers), np.ascontiguousarray(radii)


def check_cylinders(center, axis, radius, length) -> Cylinders:
    """Capped cylinders as a `Cylinders` of contiguous float arrays (K, 3), (K, 3), (K,), (K,),
    axes normalised; bad shapes, NaN / inf, a zero axis and radii or lengths <= 0 are a
    ValueError naming the cylinder and the field."""
    center = np.asarray(center, dtype=np.float64)
    axis = np.asarray(axis, dtype=np.float64)
    radius = np.asarray(radius, dtype=np.float64)
    length = np.asarray(length, dtype=np.float64)
    if center.size == axis.size == radius.size == length.size == 0:
        return Cylinders.empty()
    if center.ndim != 2 or center.shape[1] != 3:
        raise ValueError(f"cylinder center must have shape (K, 3), got {center.shape}")
    k = center.shape[0]
    for name, a, shape in (("axis", axis, (k, 3)), ("radius", radius, (k,)),
                           ("length", length, (k,))):  # fmt: skip
        if a.shape != shape:
            raise ValueError(f"cylinder {name} must have shape {shape}, got {a.shape}")
    for name, a in (("center", center), ("axis", axis), ("radius", radius), ("length", length)):
        if not all_finite(a):
            row = int(np.argwhere(~np.isfinite(a))[0, 0])
            raise ValueError(f"cylinder {row}: {name} contains NaN or inf ({a[row].tolist()})")
    for name, a in (("radius", radius), ("length", length)):
        if a.min() <= 0.0:
            row = int(np.argmin(a))
            raise ValueError(f"cylinder {row}: {name} must be > 0, got {a[row]}")
    _check_extent("cylinder", center, {"radius": radius, "length": length})
    # Normalised after scaling by the largest component: the norm of [0, 1e300, 1e300] itself
    # overflows (and that of [1e-200, 0, 0] underflows) and would give a zero axis.
    scale = np.abs(axis).max(axis=1)
    if scale.min() <= 0.0:
        row = int(np.argmin(scale))
        raise ValueError(f"cylinder {row}: axis must be non-zero, got {axis[row].tolist()}")
    axis = axis / scale[:, None]
    unit = axis / np.linalg.norm(axis, axis=1)[:, None]
    return Cylinders(np.ascontiguousarray(center), np.ascontiguousarray(unit),
                     np.ascontiguousarray(radius), np.ascontiguousarray(length))  # fmt: skip


def pad_obstacles(obstacles: Sequence[tuple], m_max: int | None = None) -> ObstacleBatch:
    """Pack per-environment obstacle sets into an `ObstacleBatch`: each entry is
    ``(centers (M_n, 3), radii (M_n,))`` for spheres only, or ``(centers, radii, cylinders)``
    with a `Cylinders` (checked again here), or ``(centers, radii, cylinders, terrain)`` with
    a `Terrain` or None (each environment its own map slot); room for max M_n (or ``m_max``,
    at least 1) spheres and the most cylinders of any entry."""
    spheres, cylinders, terrains = [], [], []
    for entry in obstacles:
        if len(entry) not in (2, 3, 4):
            raise ValueError(
                f"an obstacle set is (centers, radii), (centers, radii, cylinders) or "
                f"(centers, radii, cylinders, terrain), got a tuple of {len(entry)}"
            )
        spheres.append(check_spheres(entry[0], entry[1]))
        cyl = entry[2] if len(entry) >= 3 else None
        cylinders.append(None if cyl is None else check_cylinders(*cyl))
        terrains.append(entry[3] if len(entry) == 4 else None)
    m_need = max((c.shape[0] for c, _ in spheres), default=0)
    m = max(m_need, 1) if m_max is None else m_max
    if m < m_need:
        raise ValueError(f"m_max = {m_max} is smaller than the largest obstacle set ({m_need})")
    k = max((0 if c is None else c.count for c in cylinders), default=0)
    batch = ObstacleBatch.empty(len(spheres), m, k)
    for n, ((c, r), cyl, ter) in enumerate(zip(spheres, cylinders, terrains, strict=True)):
        batch = set_obstacles(batch, n, c, r, cyl, ter)
    return batch
