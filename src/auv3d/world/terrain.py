"""Seabed terrain: a height map on a regular grid, its files, its generator and its geometry.

The seabed is the surface z = H(x, y) (NED: z down, so H is the depth of the seabed [m]); the
solid lies below it, z >= H. H is given at the nodes of a regular grid,

    heights[i, j] = H(x0 + i dx, y0 + j dy),   i < nx, j < ny,

and is bilinear in each cell. Outside the grid there is no seabed (open water): scenarios
make the grid cover everything the vehicle and its sonar can reach.

This module owns:

* `Terrain`, the checked height map, and `check_terrain` (NaN, shapes, spacings, bounds);
* files: `load_terrain` (``.npy``, ``.csv`` with spacing and origin given, or a GeoTIFF
  through rasterio, imported only then) and `save_terrain` (``.npy`` / ``.csv``);
* `generate_terrain`: seeded fractal noise with seamounts, ridges and trenches;
* the compiled geometry the obstacle interface (`auv3d.world.obstacles`) calls:
  `terrain_clearance` (distance to the surface) and `cast_terrain_ray` (exact ray-surface
  intersection: a grid traversal with a closed-form root per cell, since along a ray
  x(t), y(t), z(t) are linear in t and a bilinear H of them is a quadratic in t).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import NamedTuple

import numpy as np
from numba import njit

from auv3d.world.path import MAX_COORDINATE

__all__ = [
    "MAX_TERRAIN_NODES",
    "Terrain",
    "TerrainConfig",
    "cast_terrain_ray",
    "check_terrain",
    "generate_terrain",
    "height_at",
    "heights_along",
    "load_terrain",
    "save_terrain",
    "terrain_clearance",
    "shallowest_near",
    "terrain_height",
]

MAX_TERRAIN_NODES = 4_000_000
"""Nodes of one height map (2000 x 2000: 32 MB); every environment of a batch that draws its
own terrain holds one map."""


class Terrain(NamedTuple):
    """A checked height map (`check_terrain` builds it)."""

    heights: np.ndarray
    """(nx, ny) seabed depth z [m] (NED, positive down) at node (i, j)."""
    origin: np.ndarray
    """(2,) NED (x, y) of node (0, 0) [m]."""
    spacing: np.ndarray
    """(2,) node spacing (dx, dy) [m], > 0."""

    @property
    def shape(self) -> tuple[int, int]:
        return self.heights.shape

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) [m] covered by the grid."""
        (nx, ny), (x0, y0), (dx, dy) = self.heights.shape, self.origin, self.spacing
        return float(x0), float(x0 + (nx - 1) * dx), float(y0), float(y0 + (ny - 1) * dy)

    def node_xy(self) -> tuple[np.ndarray, np.ndarray]:
        """Node coordinates x (nx,), y (ny,) [m]."""
        (nx, ny), (x0, y0), (dx, dy) = self.heights.shape, self.origin, self.spacing
        return x0 + dx * np.arange(nx), y0 + dy * np.arange(ny)


def check_terrain(heights, origin=(0.0, 0.0), spacing=(1.0, 1.0), where: str = "terrain"
                  ) -> Terrain:  # fmt: skip
    """A `Terrain` of contiguous float arrays; a wrong shape, NaN / inf heights, a spacing
    <= 0 or a grid beyond `MAX_COORDINATE` is a ValueError naming `where` and the problem."""
    h = np.asarray(heights, dtype=np.float64)
    if h.ndim != 2 or h.shape[0] < 2 or h.shape[1] < 2:
        raise ValueError(f"{where}: heights must be a 2-D grid of at least 2 x 2 nodes, got "
                         f"shape {h.shape}")  # fmt: skip
    if h.size > MAX_TERRAIN_NODES:
        raise ValueError(f"{where}: {h.shape[0]} x {h.shape[1]} nodes, more than "
                         f"{MAX_TERRAIN_NODES:,}")  # fmt: skip
    if not np.isfinite(h).all():
        i, j = (int(v) for v in np.argwhere(~np.isfinite(h))[0])
        raise ValueError(f"{where}: height at node ({i}, {j}) is {h[i, j]} (NaN or inf; fill "
                         "holes in the data first)")  # fmt: skip
    o = np.asarray(origin, dtype=np.float64)
    s = np.asarray(spacing, dtype=np.float64)
    for name, a in (("origin", o), ("spacing", s)):
        if a.shape != (2,) or not np.isfinite(a).all():
            raise ValueError(f"{where}: {name} must be two finite numbers [m], got {a.tolist()}")
    if s.min() <= 0.0:
        raise ValueError(f"{where}: spacing must be > 0 m, got {s.tolist()}")
    far = np.abs(o) + s * (np.array(h.shape) - 1)
    if far.max() > MAX_COORDINATE or np.abs(h).max() > MAX_COORDINATE:
        raise ValueError(f"{where}: the grid reaches beyond +-{MAX_COORDINATE:g} m")
    return Terrain(np.ascontiguousarray(h), o, s)


@njit(cache=True)
def _heights_at(h, geom, size, xs, ys, out):
    for k in range(xs.shape[0]):
        inside, z, _, _ = terrain_height(h, geom, size, xs[k], ys[k])
        out[k] = z if inside else math.nan


def heights_along(terrain: Terrain, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """`height_at` for 1-D float arrays x, y (compiled: the generators call it per episode)."""
    geom = np.array([*terrain.origin, *terrain.spacing, 0.0])
    size = np.array(terrain.heights.shape, dtype=np.int64)
    out = np.empty(len(x))
    _heights_at(terrain.heights, geom, size, np.ascontiguousarray(x, dtype=np.float64),
                np.ascontiguousarray(y, dtype=np.float64), out)  # fmt: skip
    return out


def height_at(terrain: Terrain, x, y) -> np.ndarray:
    """Bilinear seabed depth H(x, y) [m] (NumPy, any shapes that broadcast); NaN outside."""
    x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    (nx, ny), (x0, y0), (dx, dy) = terrain.heights.shape, terrain.origin, terrain.spacing
    gx, gy = (x - x0) / dx, (y - y0) / dy
    inside = (gx >= 0) & (gx <= nx - 1) & (gy >= 0) & (gy <= ny - 1)
    i = np.clip(np.floor(np.where(inside, gx, 0)), 0, nx - 2).astype(int)
    j = np.clip(np.floor(np.where(inside, gy, 0)), 0, ny - 2).astype(int)
    u, v = np.where(inside, gx, 0) - i, np.where(inside, gy, 0) - j
    h = terrain.heights
    z = (h[i, j] * (1 - u) * (1 - v) + h[i + 1, j] * u * (1 - v) + h[i, j + 1] * (1 - u) * v
         + h[i + 1, j + 1] * u * v)  # fmt: skip
    return np.where(inside, z, np.nan)


# --------------------------------------------------------------------------------------------
# Files
# --------------------------------------------------------------------------------------------


def load_terrain(path: str | Path, spacing=None, origin=(0.0, 0.0), elevation: bool = False,
                 offset: float = 0.0) -> Terrain:  # fmt: skip
    """Read a height map: ``.npy`` or ``.csv`` (rows along x, columns along y; `spacing`
    (dx, dy) [m] needed) or a GeoTIFF ``.tif`` / ``.tiff`` (band 1 through rasterio; its
    resolution is the spacing unless `spacing` is given, its first row is the northern edge,
    so rows are flipped to put i along north = x). `origin` is the NED (x, y) of node (0, 0)
    [m]; `elevation` says the values are heights positive up (as in bathymetry files: z =
    -value), else depths positive down; `offset` [m] is added to z after that. Problems are a
    ValueError naming the file."""
    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise FileNotFoundError(f"terrain file not found: {path}")
    suffix = path.suffix.lower()
    try:
        if suffix == ".npy":
            h = np.load(path, allow_pickle=False)
        elif suffix == ".csv":
            h = np.loadtxt(path, delimiter=",", ndmin=2)
        elif suffix in (".tif", ".tiff"):
            h, res = _read_geotiff(path)
            spacing = res if spacing is None else spacing
        else:
            raise ValueError(f"{where}: unknown terrain format {suffix!r} (use .npy, .csv, .tif)")
    except (OSError, ValueError) as exc:
        if str(exc).startswith(where):
            raise
        raise ValueError(f"{where}: not a readable height map ({exc})") from None
    if spacing is None:
        raise ValueError(f"{where}: a {suffix} height map needs its grid spacing (spacing = "
                         "[dx, dy] in metres)")  # fmt: skip
    if np.asarray(h).dtype.kind not in "fiu":
        raise ValueError(f"{where}: heights must be numbers, got dtype {np.asarray(h).dtype}")
    h = np.asarray(h, dtype=np.float64)
    if elevation:
        h = -h
    return check_terrain(h + float(offset), origin, spacing, where)


def _read_geotiff(path: Path) -> tuple[np.ndarray, tuple[float, float]]:
    """Band 1 of a GeoTIFF as (nx, ny) with i along north, and its (north, east) resolution;
    nodata cells become NaN (and `check_terrain` then names the first)."""
    try:
        import rasterio  # optional: only GeoTIFFs need it
    except ImportError:
        raise ValueError("reading a GeoTIFF needs rasterio (pip install rasterio)") from None
    with rasterio.open(path) as src:
        band = src.read(1, masked=True)
        res_e, res_n = src.res
    h = np.ma.filled(band.astype(np.float64), np.nan)
    # Row 0 is the northern edge: flip so that i grows northwards (x), columns east (y).
    return h[::-1].copy(), (float(res_n), float(res_e))


def save_terrain(terrain: Terrain, path: str | Path) -> Path:
    """Write the heights (depths, positive down) as ``.npy`` or ``.csv`` (spacing and origin
    go into the scenario file: `terrain_table`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".npy":
        np.save(path, terrain.heights)
    elif path.suffix.lower() == ".csv":
        np.savetxt(path, terrain.heights, delimiter=",", fmt="%.17g")
    else:
        raise ValueError(f"{path}: terrain files are written as .npy or .csv")
    return path


# --------------------------------------------------------------------------------------------
# Generator
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TerrainConfig:
    """Numbers of the seeded seabed generator (`generate_terrain`)."""

    spacing: float = 5.0
    """Grid spacing [m]."""
    roughness: float = 3.0
    """Amplitude of the first octave of the fractal noise [m] (1 sigma)."""
    feature_size: float = 80.0
    """Wavelength of the first octave [m]; each further octave halves it and the amplitude."""
    octaves: int = 4
    seamounts: int = 2
    """Gaussian seamounts per map."""
    seamount_height: tuple[float, float] = (8.0, 20.0)
    """Range of seamount heights above the plain [m]."""
    seamount_radius: tuple[float, float] = (20.0, 45.0)
    """Range of seamount radii (1 sigma of the Gaussian) [m]."""
    ridges: int = 1
    ridge_height: tuple[float, float] = (5.0, 12.0)
    ridge_width: tuple[float, float] = (8.0, 20.0)
    trenches: int = 1
    trench_depth: tuple[float, float] = (5.0, 12.0)
    trench_width: tuple[float, float] = (8.0, 20.0)

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            vals = value if isinstance(value, tuple) else (value,)
            if not all(isinstance(v, (int, float)) and math.isfinite(v) and v >= 0 for v in vals):
                raise ValueError(f"terrain.{name} must be finite and >= 0, got {value!r}")
            if isinstance(value, tuple) and (len(value) != 2 or value[0] > value[1]):
                raise ValueError(f"terrain.{name} must be a range [lo, hi], got {list(value)}")
        if self.spacing <= 0 or self.feature_size <= 0:
            raise ValueError("terrain.spacing and terrain.feature_size must be > 0")
        if not isinstance(self.octaves, int) or not 1 <= self.octaves <= 12:
            raise ValueError(f"terrain.octaves must be an integer in [1, 12], got {self.octaves!r}")


@lru_cache(maxsize=64)
def _octave_matrix(n: int, spacing: float, cell: float) -> np.ndarray:
    """(n, m) weights of linear interpolation onto n nodes `spacing` apart from m nodes `cell`
    apart covering them (the same for every map of a level's fixed shape: cached, read-only)."""
    fine = spacing * np.arange(n)
    coarse = cell * np.arange(int(math.ceil(fine[-1] / cell)) + 2)
    k = np.clip(np.searchsorted(coarse, fine, side="right") - 1, 0, len(coarse) - 2)
    w = (fine - coarse[k]) / (coarse[k + 1] - coarse[k])
    m = np.zeros((len(fine), len(coarse)))
    m[np.arange(len(fine)), k] = 1 - w
    m[np.arange(len(fine)), k + 1] = w
    m.setflags(write=False)
    return m


def _line_distance(X, Y, rng, x_range, y_range) -> np.ndarray:
    """Distance [m] of the grid points to a random line through the area."""
    px, py = rng.uniform(*x_range), rng.uniform(*y_range)
    a = rng.uniform(0, math.pi)
    return np.abs(-(X - px) * math.sin(a) + (Y - py) * math.cos(a))


def generate_terrain(rng: np.random.Generator, x_range, y_range, base_depth: float,
                     config: TerrainConfig | None = None) -> Terrain:  # fmt: skip
    """A seabed over x_range x y_range [m] at mean depth `base_depth` [m]: fractal value noise
    (`octaves` octaves, wavelength and amplitude halving), then seamounts and ridges (raising
    the floor) and trenches (lowering it) at uniform positions. Every draw comes from `rng`,
    in a fixed order."""
    cfg = config or TerrainConfig()
    s = cfg.spacing
    nx = max(int(math.ceil((x_range[1] - x_range[0]) / s)) + 1, 2)
    ny = max(int(math.ceil((y_range[1] - y_range[0]) / s)) + 1, 2)
    x = x_range[0] + s * np.arange(nx)
    y = y_range[0] + s * np.arange(ny)
    z = np.full((nx, ny), float(base_depth))
    for k in range(cfg.octaves):
        cell = cfg.feature_size / 2**k
        mx, my = _octave_matrix(nx, s, cell), _octave_matrix(ny, s, cell)
        nodes = rng.standard_normal((mx.shape[1], my.shape[1])) * cfg.roughness / 2**k
        z += mx @ nodes @ my.T
    X, Y = np.meshgrid(x, y, indexing="ij")
    for _ in range(cfg.seamounts):
        cx, cy = rng.uniform(x[0], x[-1]), rng.uniform(y[0], y[-1])
        hgt, rad = rng.uniform(*cfg.seamount_height), rng.uniform(*cfg.seamount_radius)
        z -= hgt * np.exp(-((X - cx) ** 2 + (Y - cy) ** 2) / (2 * rad * rad))
    for _ in range(cfg.ridges):
        d = _line_distance(X, Y, rng, (x[0], x[-1]), (y[0], y[-1]))
        hgt, w = rng.uniform(*cfg.ridge_height), rng.uniform(*cfg.ridge_width)
        z -= hgt * np.exp(-(d * d) / (2 * w * w))
    for _ in range(cfg.trenches):
        d = _line_distance(X, Y, rng, (x[0], x[-1]), (y[0], y[-1]))
        dep, w = rng.uniform(*cfg.trench_depth), rng.uniform(*cfg.trench_width)
        z += dep * np.exp(-(d * d) / (2 * w * w))
    return check_terrain(z, (x[0], y[0]), (s, s), "generated terrain")


# --------------------------------------------------------------------------------------------
# Compiled geometry (called by auv3d.world.obstacles for the obstacle interface)
# --------------------------------------------------------------------------------------------
# A map in a batch is (h (GX, GY) heights, padded; geom (5,) = [x0, y0, dx, dy, h_min];
# size (2,) = [nx, ny] nodes used). h_min, the shallowest node, lets a ray that never gets that
# deep skip the map.


@njit(cache=True, inline="always")
def terrain_height(h, geom, size, x, y):
    """(inside, H, dH/dx, dH/dy) of the bilinear surface at (x, y); inside False (and zeros)
    outside the grid."""
    nx, ny = size[0], size[1]
    gx, gy = (x - geom[0]) / geom[2], (y - geom[1]) / geom[3]
    if not (0.0 <= gx <= nx - 1 and 0.0 <= gy <= ny - 1):
        return False, 0.0, 0.0, 0.0
    i, j = min(int(gx), nx - 2), min(int(gy), ny - 2)
    u, v = gx - i, gy - j
    h00, h10, h01, h11 = h[i, j], h[i + 1, j], h[i, j + 1], h[i + 1, j + 1]
    a, b, c = h10 - h00, h01 - h00, h00 - h10 - h01 + h11
    z = h00 + a * u + b * v + c * u * v
    return True, z, (a + c * v) / geom[2], (b + c * u) / geom[3]


@njit(cache=True)
def terrain_clearance(h, geom, size, px, py, pz):
    """Distance [m] from (px, py, pz) to the seabed: the vertical gap H - z to the surface
    point straight below, over the slope's secant, (H - z) / sqrt(1 + |grad H|^2), which is
    the distance to the tangent plane there (exact on planar patches; on curved ones it errs
    by the curvature times the squared distance, tests/world/test_terrain.py). Negative
    below the seabed, inf outside the grid."""
    inside, z, hx, hy = terrain_height(h, geom, size, px, py)
    if not inside:
        return math.inf
    return (z - pz) / math.sqrt(1.0 + hx * hx + hy * hy)


@njit(cache=True, inline="always")
def _first_root(a, b, c, s_end):
    """Smallest s in [0, s_end] with a + b s + c s^2 = 0 (a > 0: the ray starts above the
    surface), or inf. Roots written without cancellation."""
    if abs(c) <= 1e-12 * (abs(b) + abs(a) + 1e-300):
        if b < 0.0:
            s = -a / b
            return s if s <= s_end else math.inf
        return math.inf
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return math.inf
    q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
    r1, r2 = q / c, (a / q if q != 0.0 else math.inf)
    lo, hi = min(r1, r2), max(r1, r2)
    if 0.0 <= lo <= s_end:
        return lo
    if 0.0 <= hi <= s_end:
        return hi
    return math.inf


@njit(cache=True)
def shallowest_near(h, geom, size, px, py, reach):
    """The shallowest node depth [m] of the cells that hold points within `reach` [m] of
    (px, py) horizontally (inf if none): a bound on the seabed every ray of that length
    from there can meet, so that a scan skips the rays that never get that deep."""
    nx, ny = size[0], size[1]
    i0 = max(int(math.floor((px - reach - geom[0]) / geom[2])), 0)
    i1 = min(int(math.ceil((px + reach - geom[0]) / geom[2])), nx - 1)
    j0 = max(int(math.floor((py - reach - geom[1]) / geom[3])), 0)
    j1 = min(int(math.ceil((py + reach - geom[1]) / geom[3])), ny - 1)
    best = math.inf
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            best = min(best, h[i, j])
    return best


@njit(cache=True, inline="always")
def _slab(g, u, r, top, t0, t1):
    """[t0, t1] cut to the t where the grid coordinate g + u t lies in [0, top] (r = 1 / u);
    empty (t0 > t1) where it never does."""
    if u == 0.0:
        return (t0, t1) if 0.0 <= g <= top else (1.0, 0.0)
    ta, tb = -g * r, (top - g) * r
    return max(t0, min(ta, tb)), min(t1, max(ta, tb))


@njit(cache=True, inline="always")
def cast_terrain_ray(h, geom, size, px, py, pz, dx, dy, dz, t_max, h_min):
    """Distance t [m] along the unit NED ray (dx, dy, dz) from (px, py, pz) to the seabed, or
    t_max if it is not met within t_max; 0 from below the seabed. h_min: a depth [m] no
    seabed within t_max of the start is shallower than (`shallowest_near`, or the map's
    shallowest node).

    The ray's footprint crosses grid cells in order (Amanatides & Woo 1987); in a cell,
    with (u, v) the cell coordinates, H - z along the ray is the quadratic
    f(s) = H(u0 + du s, v0 + dv s) - (z0 + dz s) (bilinear H of linear u, v), whose first
    root is closed-form. A cell whose four nodes all lie deeper than the ray gets there is
    skipped without the root."""
    if pz + max(dz, 0.0) * t_max < h_min:  # never as deep as the shallowest seabed it can reach
        return t_max
    nx, ny = size[0], size[1]
    x0, y0, sx, sy = geom[0], geom[1], geom[2], geom[3]
    gx, gy = (px - x0) / sx, (py - y0) / sy  # grid coordinates of the start
    ux, uy = dx / sx, dy / sy  # their rates per metre of ray
    # Clip [0, t_max] to the grid rectangle [0, nx-1] x [0, ny-1] (slabs)
    rx = 1.0 / ux if ux != 0.0 else math.inf
    ry = 1.0 / uy if uy != 0.0 else math.inf
    t0, t1 = _slab(gx, ux, rx, nx - 1.0, 0.0, t_max)
    t0, t1 = _slab(gy, uy, ry, ny - 1.0, t0, t1)
    if dz > 0.0 and pz < h_min:  # no seabed above h_min: skip to where the ray gets there
        t0 = max(t0, (h_min - pz) / dz)
    if t0 > t1:
        return t_max
    # Start cell: at the midpoint of the first step into the grid, robust at cell edges
    ex, ey = gx + ux * t0, gy + uy * t0
    i = min(max(int(math.floor(ex)), 0), nx - 2)
    j = min(max(int(math.floor(ey)), 0), ny - 2)
    step_i = 1 if ux > 0.0 else -1
    step_j = 1 if uy > 0.0 else -1
    # t at which the ray crosses the next cell boundary in x and in y
    if ux != 0.0:
        bx = i + 1.0 if ux > 0.0 else float(i)
        tx = (bx - gx) * rx
        dtx = abs(rx)
    else:
        tx, dtx = math.inf, math.inf
    if uy != 0.0:
        by = j + 1.0 if uy > 0.0 else float(j)
        ty = (by - gy) * ry
        dty = abs(ry)
    else:
        ty, dty = math.inf, math.inf
    ta = t0
    while True:
        tb = min(tx, ty, t1)
        h00, h10, h01, h11 = h[i, j], h[i + 1, j], h[i, j + 1], h[i + 1, j + 1]
        shallow = min(min(h00, h10), min(h01, h11))
        if pz + max(dz * ta, dz * tb) >= shallow:  # its deepest point here may reach the floor
            # Cell coordinates at ta and their rates; f(s) = a + b s + c s^2, s = t - ta
            u0, v0 = gx + ux * ta - i, gy + uy * ta - j
            ca, cb, cc = h10 - h00, h01 - h00, h00 - h10 - h01 + h11
            a = h00 + ca * u0 + cb * v0 + cc * u0 * v0 - (pz + dz * ta)
            if a <= 0.0:  # at or below the surface where the ray enters the cell
                return ta
            b = ca * ux + cb * uy + cc * (u0 * uy + v0 * ux) - dz
            c = cc * ux * uy
            s = _first_root(a, b, c, tb - ta)
            if s < math.inf:
                return ta + s
        if tb >= t1:
            return t_max
        ta = tb
        if tx <= ty:
            i += step_i
            tx += dtx
            if i < 0 or i > nx - 2:
                return t_max
        else:
            j += step_j
            ty += dty
            if j < 0 or j > ny - 2:
                return t_max
