"""The seabed: height-map checks, files, generator, clearance and the exact ray intersection."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv3d.vehicle.rotations import Rzyx
from auv3d.world.obstacles import cast_rays, clearance, pad_obstacles
from auv3d.world.terrain import (
    Terrain,
    TerrainConfig,
    check_terrain,
    generate_terrain,
    height_at,
    load_terrain,
    save_terrain,
)


def _terrain(seed: int = 0) -> Terrain:
    rng = np.random.default_rng(seed)
    return generate_terrain(rng, (-40.0, 160.0), (-80.0, 80.0), 30.0,
                            TerrainConfig(spacing=5.0))  # fmt: skip


def _march(ter: Terrain, p, d, t_max: float, step: float = 1e-3) -> float:
    """First t (1 mm steps) where the ray is at or below the seabed, else t_max."""
    t = np.arange(0.0, t_max + step, step)
    pts = p[None, :] + t[:, None] * d[None, :]
    h = height_at(ter, pts[:, 0], pts[:, 1])
    below = np.nan_to_num(pts[:, 2] - h, nan=-1.0) >= 0.0
    k = np.argmax(below)
    return float(t[k]) if below[k] else t_max


def _cast(ter: Terrain, p, attitude, dirs_b, range_m: float) -> np.ndarray:
    ob = pad_obstacles([(np.zeros((0, 3)), np.zeros(0), None, ter)])
    out = np.empty(dirs_b.shape[:2])
    cast_rays(ob, 0, np.asarray(p, float), np.asarray(attitude, float), dirs_b, range_m, out)
    return out


def _rot(att):
    return Rzyx(*att)


@pytest.mark.parametrize("seed", range(6))
def test_ray_intersection_matches_a_fine_ray_march(seed):
    ter = _terrain(seed)
    rng = np.random.default_rng(100 + seed)
    hits = 0
    for _ in range(40):
        x, y = rng.uniform(0, 120), rng.uniform(-40, 40)
        z = float(height_at(ter, x, y)) - rng.uniform(1.0, 15.0)  # above the seabed
        att = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.6, 0.6), rng.uniform(-3, 3)])
        d_b = rng.normal(size=3)
        d_b[0] = abs(d_b[0])
        d_b /= np.linalg.norm(d_b)
        t = _cast(ter, (x, y, z), att, d_b.reshape(1, 1, 3), 40.0)[0, 0]
        d_n = _rot(att) @ d_b
        ref = _march(ter, np.array([x, y, z]), d_n, 40.0)
        assert abs(t - ref) <= 2e-3, (t, ref)  # the march's own resolution: 1 mm
        hits += t < 40.0
    assert hits >= 10  # the rays do meet the seabed, the test is not all misses


def test_a_rising_ray_meets_a_hump_it_leaves_above_every_node():
    # One saddle cell: along its diagonal the floor bulges 1 m above the chord between the
    # corners. A rising ray that dips into the bulge and leaves the cell above all four nodes
    # was skipped when the cell test used the ray's depth at the cell's exit (its shallowest
    # point for a rising ray) instead of its deepest point.
    ter = check_terrain(np.array([[10.0, 12.0], [12.0, 10.0]]), (0.0, 0.0), (10.0, 10.0))
    p, q = np.array([0.2, 9.8, 11.9]), np.array([9.8, 0.2, 9.9])
    assert float(height_at(ter, p[0], p[1])) > p[2]  # it starts above the floor
    d = (q - p) / np.linalg.norm(q - p)
    t = _cast(ter, p, (0, 0, 0), d.reshape(1, 1, 3), 25.0)[0, 0]
    ref = _march(ter, p, d, 25.0)
    assert ref < 1.0 and abs(t - ref) <= 2e-3, (t, ref)


def test_ray_along_grid_lines_and_straight_down():
    ter = check_terrain(np.full((5, 5), 10.0), (0.0, 0.0), (10.0, 10.0))
    down = np.array([[[0.0, 0.0, 1.0]]])  # body z, level vehicle: straight down
    assert _cast(ter, (20.0, 20.0, 4.0), (0, 0, 0), down, 25.0)[0, 0] == pytest.approx(6.0)
    # A ray down a grid line at 45 deg meets the plane z = 10 at t = 6 sqrt(2)
    d = np.array([[[math.sqrt(0.5), 0.0, math.sqrt(0.5)]]])
    assert _cast(ter, (10.0, 20.0, 4.0), (0, 0, 0), d, 25.0)[0, 0] == pytest.approx(6 * 2**0.5)
    # Level rays never reach a flat floor; from below it every ray reads 0
    level = np.array([[[1.0, 0.0, 0.0]]])
    assert _cast(ter, (10.0, 20.0, 4.0), (0, 0, 0), level, 25.0)[0, 0] == 25.0
    assert _cast(ter, (10.0, 20.0, 11.0), (0, 0, 0), level, 25.0)[0, 0] == 0.0
    # Outside the grid there is no seabed
    assert _cast(ter, (100.0, 20.0, 4.0), (0, 0, 0), down, 25.0)[0, 0] == 25.0


def test_clearance_is_the_distance_to_a_sloping_plane_and_close_on_curved_terrain():
    x, y = np.meshgrid(np.arange(11) * 5.0, np.arange(11) * 5.0, indexing="ij")
    plane = check_terrain(20.0 + 0.3 * x - 0.2 * y, (0, 0), (5, 5))
    ob = pad_obstacles([(np.zeros((0, 3)), np.zeros(0), None, plane)])
    p = np.array([25.0, 20.0, 15.0])
    exact = (20.0 + 0.3 * 25 - 0.2 * 20 - 15.0) / math.sqrt(1 + 0.09 + 0.04)
    assert clearance(ob, 0, *p) == pytest.approx(exact, rel=1e-12)
    assert clearance(ob, 0, 25.0, 20.0, 30.0) < 0.0  # below the seabed
    assert clearance(ob, 0, 500.0, 20.0, 15.0) == math.inf  # beyond the grid
    # Generated terrain: within 2 m of the floor the estimate is within 5 cm of the true
    # distance (a dense sample of the surface around the point).
    ter = _terrain(3)
    ob = pad_obstacles([(np.zeros((0, 3)), np.zeros(0), None, ter)])
    rng = np.random.default_rng(7)
    for _ in range(30):
        px, py = rng.uniform(10, 110), rng.uniform(-30, 30)
        pz = float(height_at(ter, px, py)) - rng.uniform(0.2, 2.0)
        gx, gy = np.meshgrid(px + np.linspace(-3, 3, 241), py + np.linspace(-3, 3, 241))
        gz = height_at(ter, gx, gy)
        true = np.sqrt((gx - px) ** 2 + (gy - py) ** 2 + (gz - pz) ** 2).min()
        assert abs(clearance(ob, 0, px, py, pz) - true) < 0.05


def test_terrain_file_round_trip(tmp_path):
    ter = _terrain(1)
    for suffix in (".npy", ".csv"):
        f = save_terrain(ter, tmp_path / f"floor{suffix}")
        back = load_terrain(f, spacing=ter.spacing, origin=ter.origin)
        np.testing.assert_array_equal(back.heights, ter.heights)
        np.testing.assert_array_equal(back.origin, ter.origin)
        np.testing.assert_array_equal(back.spacing, ter.spacing)
    # Elevations (positive up) with an offset
    np.save(tmp_path / "elev.npy", -ter.heights)
    back = load_terrain(tmp_path / "elev.npy", spacing=(5, 5), elevation=True, offset=2.0)
    np.testing.assert_allclose(back.heights, ter.heights + 2.0)


def test_geotiff_round_trip(tmp_path):
    rasterio = pytest.importorskip("rasterio")
    from rasterio.transform import Affine

    ter = _terrain(2)
    elev = -ter.heights[::-1]  # row 0 north, positive up
    f = tmp_path / "floor.tif"
    with rasterio.open(f, "w", driver="GTiff", height=elev.shape[0], width=elev.shape[1],
                       count=1, dtype="float64",
                       transform=Affine(5.0, 0.0, 5e5, 0.0, -5.0, 7e6)) as dst:  # fmt: skip
        dst.write(elev, 1)
    back = load_terrain(f, origin=ter.origin, elevation=True)
    np.testing.assert_array_equal(back.heights, ter.heights)
    np.testing.assert_array_equal(back.spacing, [5.0, 5.0])


@pytest.mark.parametrize(
    ("heights", "kw", "message"),
    [
        (np.zeros(5), {}, "2-D grid"),
        (np.zeros((1, 5)), {}, "2-D grid"),
        (np.array([[1.0, np.nan], [1.0, 1.0]]), {}, r"node \(0, 1\)"),
        (np.zeros((3, 3)), {"spacing": (0.0, 1.0)}, "spacing must be > 0"),
        (np.zeros((3, 3)), {"origin": (1.0,)}, "origin must be two"),
        (np.zeros((3, 3)), {"origin": (2e5, 0.0)}, "beyond"),
    ],
)
def test_bad_height_maps_are_named(heights, kw, message):
    with pytest.raises(ValueError, match=message):
        check_terrain(heights, **kw)


def test_bad_terrain_files_are_one_line_errors(tmp_path):
    (tmp_path / "x.csv").write_text("1,2\n3,oops\n")
    with pytest.raises(ValueError, match="x.csv: not a readable height map"):
        load_terrain(tmp_path / "x.csv", spacing=(1, 1))
    np.save(tmp_path / "nan.npy", np.array([[1.0, 2.0], [np.nan, 1.0]]))
    with pytest.raises(ValueError, match=r"nan.npy: height at node \(1, 0\)"):
        load_terrain(tmp_path / "nan.npy", spacing=(1, 1))
    np.save(tmp_path / "ok.npy", np.zeros((3, 3)))
    with pytest.raises(ValueError, match="needs its grid spacing"):
        load_terrain(tmp_path / "ok.npy")
    (tmp_path / "a.txt").write_text("1")
    with pytest.raises(ValueError, match="unknown terrain format"):
        load_terrain(tmp_path / "a.txt", spacing=(1, 1))
    with pytest.raises(FileNotFoundError):
        load_terrain(tmp_path / "missing.npy", spacing=(1, 1))


def test_generator_is_seeded_and_has_its_features():
    a, b, c = _terrain(5), _terrain(5), _terrain(6)
    np.testing.assert_array_equal(a.heights, b.heights)
    assert not np.array_equal(a.heights, c.heights)
    flat = generate_terrain(np.random.default_rng(0), (0, 100), (0, 100), 30.0,
                            TerrainConfig(roughness=0.0, seamounts=1, ridges=0, trenches=0,
                                          seamount_height=(15.0, 15.0)))  # fmt: skip
    assert flat.heights.min() == pytest.approx(15.0, abs=0.05)  # the summit, 15 m up
    assert flat.heights.max() <= 30.0
