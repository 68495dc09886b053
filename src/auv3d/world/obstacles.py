"""Obstacles: typed arrays by kind, and everything a shape must answer, in one module.

Each obstacle kind is a group of arrays in `ObstacleBatch` (per environment n, the first
``n_<kind>[n]`` rows are used; the rest is padding that is never read). This module owns, for
every kind:

* validation of user input (`check_spheres`),
* packing per-environment obstacle sets into a batch (`pad_obstacles`, `ObstacleBatch.empty`,
  `set_obstacles`),
* the distance from a point to the nearest surface (`clearance`: collisions and the
  clearance statistics),
* exact ray intersection for the sonar (`cast_rays`).

Adding a shape means adding its arrays here, its branch in `clearance` and `cast_rays`, its
TOML table (`auv3d.world.scenarios`) and its drawing (`auv3d.analysis.plotting`).

Kinds today: spheres (centre [m], radius [m]).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numba import njit

from auv3d.vehicle.rotations import rzyx_entries

__all__ = [
    "ObstacleBatch",
    "cast_rays",
    "check_spheres",
    "clearance",
    "pad_obstacles",
    "set_obstacles",
]


class ObstacleBatch(NamedTuple):
    """The obstacles of N environments, one group of padded arrays per kind."""

    sphere_center: np.ndarray
    """(N, S, 3) NED centres [m]."""
    sphere_radius: np.ndarray
    """(N, S) radii [m]."""
    n_spheres: np.ndarray
    """(N,) int64: spheres used by environment n."""

    @staticmethod
    def empty(num_envs: int, spheres: int = 1) -> ObstacleBatch:
        """Room for `spheres` spheres per environment (at least 1, so arrays are never empty)."""
        s = max(int(spheres), 1)
        return ObstacleBatch(np.zeros((num_envs, s, 3)), np.zeros((num_envs, s)),
                             np.zeros(num_envs, dtype=np.int64))  # fmt: skip

    @property
    def capacity(self) -> int:
        """Spheres each environment can hold."""
        return self.sphere_radius.shape[1]


def set_obstacles(batch: ObstacleBatch, i: int, centers, radii) -> ObstacleBatch:
    """Environment i gets spheres (centers (M, 3), radii (M,)); returns the batch, grown if M
    exceeds its capacity (a new `ObstacleBatch`: the tuple is immutable, its arrays are not)."""
    m = len(radii)
    if m > batch.capacity:
        grow = m - batch.capacity
        N = batch.n_spheres.shape[0]
        batch = batch._replace(
            sphere_center=np.concatenate([batch.sphere_center, np.zeros((N, grow, 3))], 1),
            sphere_radius=np.concatenate([batch.sphere_radius, np.zeros((N, grow))], 1),
        )
    batch.sphere_center[i, :m] = centers
    batch.sphere_radius[i, :m] = radii
    batch.n_spheres[i] = m
    return batch


# --------------------------------------------------------------------------------------------
# Compiled queries
# --------------------------------------------------------------------------------------------


@njit(cache=True)
def clearance(ob, n, px, py, pz):
    """Distance [m] from the point (px, py, pz) to the nearest obstacle surface of environment
    n; negative inside an obstacle, inf without obstacles."""
    best = math.inf
    c, r = ob.sphere_center[n], ob.sphere_radius[n]
    for m in range(ob.n_spheres[n]):
        d = math.sqrt((px - c[m, 0]) ** 2 + (py - c[m, 1]) ** 2 + (pz - c[m, 2]) ** 2) - r[m]
        best = min(best, d)
    return best


@njit(cache=True)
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
        for j in range(n_rows):
            for i in range(n_cols):
                b = ray_dirs_b[j, i, 0] * xb + ray_dirs_b[j, i, 1] * yb + ray_dirs_b[j, i, 2] * zb
                if b > 0.0:  # outside the sphere both roots have the sign of b
                    disc = b * b - c2
                    if disc >= 0.0:
                        # Near root b - sqrt(disc), written without cancellation for far spheres
                        t = c2 / (b + math.sqrt(disc))
                        if t < out[j, i]:
                            out[j, i] = t


# --------------------------------------------------------------------------------------------
# Checked input
# --------------------------------------------------------------------------------------------


def _all_finite(a: np.ndarray) -> bool:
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
    if not _all_finite(centers):
        row = int(np.argwhere(~np.isfinite(centers))[0, 0])
        raise ValueError(f"centers contain NaN or inf (row {row}: {centers[row].tolist()})")
    if not _all_finite(radii):
        raise ValueError(f"radii contain NaN or inf (index {int(np.argmax(~np.isfinite(radii)))})")
    if radii.min() < 0.0:
        k = int(np.argmin(radii))
        raise ValueError(f"radii must be non-negative, radii[{k}] = {radii[k]}")
    return np.ascontiguousarray(centers), np.ascontiguousarray(radii)


def pad_obstacles(
    obstacles: Sequence[tuple[np.ndarray, np.ndarray]], m_max: int | None = None
) -> ObstacleBatch:
    """Pack per-environment sphere sets [(centers (M_n, 3), radii (M_n,)), ...] into an
    `ObstacleBatch` with room for max M_n (or ``m_max``, at least 1) spheres each."""
    checked = [check_spheres(c, r) for c, r in obstacles]
    m_need = max((c.shape[0] for c, _ in checked), default=0)
    m = max(m_need, 1) if m_max is None else m_max
    if m < m_need:
        raise ValueError(f"m_max = {m_max} is smaller than the largest obstacle set ({m_need})")
    batch = ObstacleBatch.empty(len(checked), m)
    for n, (c, r) in enumerate(checked):
        set_obstacles(batch, n, c, r)
    return batch
