"""Forward-looking sonar: a fixed body-frame ray grid cast against spherical obstacles (model §4).

Ray grid (an image seen from behind the vehicle). Row j has elevation theta_j, from
+apex/2 (row 0, looking up, towards -z_b) down to -apex/2 (last row, looking down); column i has
azimuth psi_i, from -apex/2 (column 0, port, -y_b) to +apex/2 (last column, starboard). With the
defaults: 15 x 15 rays, -70 ... +70 deg in 10 deg steps. In {b}

    d_b(theta, psi) = [cos theta cos psi, cos theta sin psi, -sin theta]

and in NED d_n = R_b^n(phi, theta, psi) d_b with the vehicle's full attitude, roll included
(model §10.3: the original ignored roll). The kernel evaluates d_n . (c - p) as d_b . R^T (c - p),
turning each obstacle centre into {b} once instead of rotating every ray: the same number.

Distance along a ray (|d| = 1) from the vehicle position p to the sphere |x - c| = r is the
smaller root of t^2 - 2 b t + (|c - p|^2 - r^2) = 0, b = d . (c - p): closed form, no marching
(model §10.3: the original marched in 1 m steps). The reading is the nearest non-negative hit
over all spheres, `range_m` where nothing is hit within range, and 0 everywhere when p is inside
(or on) a sphere.

Closeness c = clip(1 - d / d_max, 0, 1); the network sees its 2 x 2 max-pool (8 x 8, the 15th
row and column padded with zeros), flattened row by row.

The ray geometry of each obstacle kind lives in `auv3d.world.obstacles` (`cast_rays`); this
module owns the ray grid, closeness, pooling and sector weights. Two layers, as in
`auv3d.vehicle.dynamics`:

* compiled kernels: `scan_kernel` (one vehicle), `scan_batch` (N vehicles, parallel, masked),
  `closeness_kernel`, `max_pool_kernel`, `pool_closeness_kernel`, `pool_closeness_batch`;
  they trust their inputs and allocate nothing;
* checked NumPy-facing functions: `scan`, `closeness`, `pooled_closeness`, `sector_weights`,
  `ray_angles`, `ray_directions`; `scan` calls `scan_kernel` itself.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit, prange

from auv3d.world.obstacles import all_finite, cast_rays, pad_obstacles

__all__ = [
    "SonarConfig",
    "closeness",
    "closeness_kernel",
    "max_pool_kernel",
    "pool_closeness_batch",
    "pool_closeness_kernel",
    "pooled_closeness",
    "ray_angles",
    "ray_directions",
    "scan",
    "scan_batch",
    "scan_kernel",
    "sector_weights",
]


# --------------------------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------------------------


def _check_int(name: str, value, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise ValueError(f"SonarConfig.{name} must be an integer >= {minimum}, got {value!r}")


@dataclass(frozen=True)
class SonarConfig:
    """Forward-looking sonar geometry and timing (model §4; defaults *(orig)*)."""

    n_rows: int = 15
    """Number of elevation rows [-]; row 0 looks up."""
    n_cols: int = 15
    """Number of azimuth columns [-]; column 0 looks to port."""
    apex_deg: float = 140.0
    """Full apex angle of the ray fan [deg], horizontally and vertically; in (0, 180)."""
    range_m: float = 25.0
    """Maximum range d_max [m]; a ray that hits nothing reads this."""
    update_period_steps: int = 10
    """Simulation steps between scans [-] (10 steps of h = 0.1 s: 1 Hz)."""
    pool: int = 2
    """Side of the max-pooling block of the closeness image [-] (15 x 15 -> 8 x 8)."""

    def __post_init__(self) -> None:
        _check_int("n_rows", self.n_rows, 1)
        _check_int("n_cols", self.n_cols, 1)
        _check_int("update_period_steps", self.update_period_steps, 1)
        _check_int("pool", self.pool, 1)
        # Below 180 deg every ray points forward (d_x > 0); the behind-the-vehicle cull needs it.
        if not (isinstance(self.apex_deg, numbers.Real) and 0.0 < self.apex_deg < 180.0):
            raise ValueError(f"SonarConfig.apex_deg must be in (0, 180) deg, got {self.apex_deg!r}")
        if not (
            isinstance(self.range_m, numbers.Real)
            and math.isfinite(self.range_m)
            and self.range_m > 0.0
        ):
            raise ValueError(
                f"SonarConfig.range_m must be a positive finite number [m], got {self.range_m!r}"
            )

    @property
    def pooled_shape(self) -> tuple[int, int]:
        """Shape of the pooled closeness image, (ceil(n_rows / pool), ceil(n_cols / pool))."""
        return -(-self.n_rows // self.pool), -(-self.n_cols // self.pool)


def _fan_deg(n: int, apex_deg: float) -> np.ndarray:
    """n angles [deg] evenly from -apex/2 to +apex/2 (a single ray looks straight ahead)."""
    if n == 1:
        return np.zeros(1)
    return np.linspace(-0.5 * apex_deg, 0.5 * apex_deg, n)


def ray_angles(config: SonarConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Elevations theta_j (n_rows,) [rad], row 0 highest (+apex/2), and azimuths psi_i (n_cols,)
    [rad], column 0 furthest to port (-apex/2)."""
    config = config or SonarConfig()
    elevation = np.radians(_fan_deg(config.n_rows, config.apex_deg)[::-1])
    azimuth = np.radians(_fan_deg(config.n_cols, config.apex_deg))
    return np.ascontiguousarray(elevation), azimuth


def ray_directions(config: SonarConfig | None = None) -> np.ndarray:
    """Unit ray directions in {b}, (n_rows, n_cols, 3): d_b = [c_th c_psi, c_th s_psi, -s_th]."""
    theta, psi = ray_angles(config)
    th, ps = theta[:, None], psi[None, :]
    d = np.empty((theta.size, psi.size, 3))
    d[..., 0] = np.cos(th) * np.cos(ps)
    d[..., 1] = np.cos(th) * np.sin(ps)
    d[..., 2] = -np.sin(th) * np.ones_like(ps)
    return d


_DEFAULT = SonarConfig()


@lru_cache(maxsize=16)
def _cached_ray_directions(config: SonarConfig) -> np.ndarray:
    return ray_directions(config)  # private: only `scan` reads it, nobody writes it


def sector_weights(config: SonarConfig | None = None, eps_oa: float = 0.05) -> np.ndarray:
    """Sector weights beta (n_rows, n_cols) [-] of the collision-avoidance reward (model §5):

        beta_ij = (1 - |theta_j| / (apex/2)) (1 - |psi_i| / (apex/2)) + eps_oa

    laid out like the image, beta[j, i] for row j (theta_j) and column i (psi_i): largest
    (1 + eps_oa) straight ahead, eps_oa all along the edges of the fan."""
    config = config or SonarConfig()
    if not (math.isfinite(eps_oa) and eps_oa >= 0.0):
        raise ValueError(f"eps_oa must be a non-negative finite number, got {eps_oa!r}")
    half = 0.5 * config.apex_deg
    # In degrees, so that the fan edges give exactly 1 - 70/70 = 0.
    w_el = 1.0 - np.abs(_fan_deg(config.n_rows, config.apex_deg)[::-1]) / half
    w_az = 1.0 - np.abs(_fan_deg(config.n_cols, config.apex_deg)) / half
    return w_el[:, None] * w_az[None, :] + eps_oa


# --------------------------------------------------------------------------------------------
# Compiled kernels
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def scan_kernel(ob, n, p_n, attitude, ray_dirs_b, range_m, out):
    """Distances [m] of vehicle n's rays into ``out`` (R, C): `obstacles.cast_rays` against
    environment n of the `ObstacleBatch` ob.

    p_n (3,) NED position [m], attitude (3,) = `[phi, theta, psi]` [rad], ray_dirs_b (R, C, 3)
    unit body-frame directions whose x components are positive (true for any `SonarConfig`).
    """
    cast_rays(ob, n, p_n, attitude, ray_dirs_b, range_m, out)


@njit(cache=True, parallel=True)
def scan_batch(ob, p, att, ray_dirs_b, range_m, mask, out):
    """`scan_kernel` for the vehicles n with mask[n]; the others' out[n] are left untouched.

    ob an `ObstacleBatch` of N environments, p (N, 3) [m], att (N, 3) [rad], ray_dirs_b
    (R, C, 3), range_m [m], mask (N,) bool, out (N, R, C) [m]."""
    for n in prange(p.shape[0]):
        if mask[n]:
            scan_kernel(ob, n, p[n], att[n], ray_dirs_b, range_m, out[n])


@njit(cache=True, inline="always")
def closeness_kernel(d, range_m):
    """Closeness c = clip(1 - d / d_max, 0, 1) [-] of a distance d [m] (model §4)."""
    return min(max(1.0 - d / range_m, 0.0), 1.0)


@njit(cache=True)
def max_pool_kernel(img, pool, out):
    """``pool`` x ``pool`` max-pool of img (R, C) into out (ceil(R/pool), ceil(C/pool)); cells
    past the image edge count as zeros."""
    n_rows, n_cols = img.shape[0], img.shape[1]
    for a in range(out.shape[0]):
        j0, j1 = a * pool, min((a + 1) * pool, n_rows)
        for b in range(out.shape[1]):
            i0, i1 = b * pool, min((b + 1) * pool, n_cols)
            padded = (j1 - j0 < pool) or (i1 - i0 < pool)
            best = 0.0 if padded else -math.inf
            for j in range(j0, j1):
                for i in range(i0, i1):
                    best = max(best, img[j, i])
            out[a, b] = best


@njit(cache=True)
def pool_closeness_kernel(dist, range_m, pool, out):
    """Closeness of the distances dist (R, C) [m], max-pooled into out as `max_pool_kernel`
    (closeness >= 0, so the zero padding never wins)."""
    n_rows, n_cols = dist.shape[0], dist.shape[1]
    for a in range(out.shape[0]):
        j0, j1 = a * pool, min((a + 1) * pool, n_rows)
        for b in range(out.shape[1]):
            i0, i1 = b * pool, min((b + 1) * pool, n_cols)
            best = 0.0
            for j in range(j0, j1):
                for i in range(i0, i1):
                    best = max(best, closeness_kernel(dist[j, i], range_m))
            out[a, b] = best


@njit(cache=True, parallel=True)
def pool_closeness_batch(dist, range_m, pool, out):
    """`pool_closeness_kernel` for N vehicles: dist (N, R, C) [m] -> out (N, R', C') [-]."""
    for n in prange(dist.shape[0]):
        pool_closeness_kernel(dist[n], range_m, pool, out[n])


# --------------------------------------------------------------------------------------------
# Checked public functions
# --------------------------------------------------------------------------------------------


def _vector(name: str, a, n: int) -> np.ndarray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    if not all_finite(arr):
        raise ValueError(f"{name} contains NaN or inf: {arr}")
    return np.ascontiguousarray(arr)


def scan(p_n, attitude, centers, radii, config: SonarConfig | None = None) -> np.ndarray:
    """One sonar image: ray distances (n_rows, n_cols) [m].

    p_n (3,) NED position [m]; attitude (3,) = `[phi, theta, psi]` [rad]; centers (M, 3) [m] and
    radii (M,) [m] of the obstacle spheres (M may be 0). Row 0 looks up, column 0 to port.
    """
    config = _DEFAULT if config is None else config
    p_n = _vector("p_n", p_n, 3)
    attitude = _vector("attitude", attitude, 3)
    ob = pad_obstacles([(centers, radii)])
    out = np.empty((config.n_rows, config.n_cols))
    scan_kernel(ob, 0, p_n, attitude, _cached_ray_directions(config), float(config.range_m),
                out)  # fmt: skip
    return out


def closeness(d, range_m: float):
    """Closeness clip(1 - d / d_max, 0, 1) [-] of distances d [m] (scalar or array); 0 where
    nothing is hit (d = d_max), 1 at contact."""
    if not (math.isfinite(range_m) and range_m > 0.0):
        raise ValueError(f"range_m must be a positive finite number [m], got {range_m!r}")
    d = np.asarray(d, dtype=np.float64)
    if np.any(np.isnan(d)):
        raise ValueError("distances d contain NaN")
    c = np.clip(1.0 - d / range_m, 0.0, 1.0)
    return float(c) if c.ndim == 0 else c


def _check_pool(pool) -> None:
    if isinstance(pool, bool) or not isinstance(pool, numbers.Integral) or pool < 1:
        raise ValueError(f"pool must be an integer >= 1, got {pool!r}")


def pooled_closeness(closeness_image, pool: int = 2) -> np.ndarray:
    """``pool`` x ``pool`` max-pool of a closeness image (R, C), zero-padded at the far edges:
    (15, 15) -> (8, 8) with the defaults (model §4)."""
    img = np.asarray(closeness_image, dtype=np.float64)
    if img.ndim != 2 or img.size == 0:
        raise ValueError(f"closeness_image must be a non-empty 2-D array, got shape {img.shape}")
    if not np.all(np.isfinite(img)):
        raise ValueError("closeness_image contains NaN or inf")
    _check_pool(pool)
    out = np.empty((-(-img.shape[0] // pool), -(-img.shape[1] // pool)))
    max_pool_kernel(np.ascontiguousarray(img), int(pool), out)
    return out
