"""The seabed levels' episode draw: the compiled path placement against its NumPy statement."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv3d.world.path import QPMIPath, random_waypoints
from auv3d.world.scenarios import ScenarioConfig
from auv3d.world.terrain import (
    Terrain,
    TerrainConfig,
    check_terrain,
    generate_terrain,
    heights_along,
    shallowest_near,
)
from auv3d.world.terrain_scenarios import TerrainLevel, follow_path


def follow_path_numpy(terrain: Terrain, xy: np.ndarray, altitude: float, max_climb_deg=20.0):
    """`follow_path` in NumPy, as it was written before it was compiled (the reference: the
    same draws must give the same paths to the bit, so that seeded episodes stay the same)."""
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    reach = 0.25 * float(seg.max())
    below = heights_along(terrain, xy[:, 0], xy[:, 1])
    geom = np.array([*terrain.origin, *terrain.spacing, 0.0])
    size = np.array(terrain.heights.shape, dtype=np.int64)
    z = np.empty(len(xy))
    for k, (px, py) in enumerate(xy):
        near = shallowest_near(terrain.heights, geom, size, px, py, reach)
        z[k] = min(below[k], near) - altitude
    rounds = 0
    for _ in range(8):
        rounds += 1
        rise = np.tan(math.radians(max_climb_deg)) * seg
        for k in range(1, len(z)):
            z[k] = min(z[k], z[k - 1] + rise[k - 1])
        for k in range(len(z) - 2, -1, -1):
            z[k] = min(z[k], z[k + 1] + rise[k])
        wp = np.column_stack([xy, z])
        path = QPMIPath(wp)
        pts = path.position(np.linspace(0.0, path.length, int(path.length / 2) + 2))
        alt = heights_along(terrain, pts[:, 0], pts[:, 1]) - pts[:, 2]
        low = np.nan_to_num(alt, nan=np.inf) < 0.75 * altitude
        if not low.any():
            return wp, rounds
        for i in np.flatnonzero(low):
            k = int(np.argmin(np.linalg.norm(xy - pts[i, :2], axis=1)))
            z[k] -= altitude - alt[i]
    return np.column_stack([xy, z]), rounds


def _bumps_between_waypoints(rng):
    """A flat floor with a narrow hill between each pair of waypoints, out of the reach of
    the waypoints' own depth: the path over it needs the raising rounds."""
    x, y = np.arange(-50.0, 400.0, 2.0), np.arange(-100.0, 100.0, 2.0)
    X, Y = np.meshgrid(x, y, indexing="ij")
    seg, n = rng.uniform(25.0, 45.0), int(rng.integers(4, 9))
    xy = np.column_stack([np.arange(n) * seg, rng.uniform(-10.0, 10.0, n)])
    z = np.full(X.shape, 40.0)
    for m in range(n - 1):
        cx, cy = (m + 0.5 + rng.uniform(-0.2, 0.2)) * seg, 0.5 * (xy[m, 1] + xy[m + 1, 1])
        r2 = (X - cx) ** 2 + (Y - cy) ** 2
        z -= rng.uniform(5.0, 20.0) * np.exp(-r2 / (2 * rng.uniform(2.0, 6.0) ** 2))
    return check_terrain(z, (x[0], y[0]), (2.0, 2.0)), xy


def test_compiled_path_placement_is_the_numpy_one_to_the_bit():
    rng = np.random.default_rng(7)
    rounds = []
    for k in range(80):
        if k % 2:
            ter, xy = _bumps_between_waypoints(rng)
        else:
            ter = generate_terrain(rng, (-60.0, 330.0), (-150.0, 150.0), 40.0,
                                   TerrainConfig(roughness=rng.uniform(1.0, 6.0)))  # fmt: skip
            xy = random_waypoints(rng, int(rng.integers(3, 14)), rng.uniform(10.0, 30.0),
                                  60.0, 0.0)[:, :2]  # fmt: skip
        altitude, climb = rng.uniform(2.0, 10.0), rng.uniform(5.0, 30.0)
        want, n = follow_path_numpy(ter, xy, altitude, climb)
        wp, path = follow_path(ter, xy, altitude, climb)
        np.testing.assert_array_equal(wp, want)
        np.testing.assert_array_equal(path.waypoints, want)
        rounds.append(n)
    # both the paths that clear at once and those that need raising rounds are compared
    assert min(rounds) == 1 and max(rounds) >= 2


def test_terrain_level_draws_are_seeded_and_keep_their_altitude():
    level, cfg = TerrainLevel(), ScenarioConfig()
    for seed in range(20):
        a = level.sample(np.random.default_rng(seed), cfg)
        b = level.sample(np.random.default_rng(seed), cfg)
        np.testing.assert_array_equal(a.path.waypoints, b.path.waypoints)
        np.testing.assert_array_equal(a.terrain.heights, b.terrain.heights)
        want, _ = follow_path_numpy(a.terrain, a.path.waypoints[:, :2], a.altitude)
        np.testing.assert_array_equal(a.path.waypoints, want)


def test_a_point_outside_the_grid_is_named():
    ter = generate_terrain(np.random.default_rng(0), (0.0, 100.0), (0.0, 100.0), 30.0)
    xy = np.array([[10.0, 10.0], [50.0, 50.0], [150.0, 50.0]])
    with pytest.raises(ValueError, match=r"point 2 \[150.0, 50.0\] lies outside the terrain grid"):
        follow_path(ter, xy, 5.0)
