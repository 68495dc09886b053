"""Sonar measurement models: range noise growing with range, missed and spurious returns.

Applied per ray to the true distance image d (R, C) [m] of a scan, before closeness and
pooling; the caller draws the random numbers (one standard normal w and one uniform u per ray
and scan) and passes them in:

    u < p_drop                      missed return: the ray reads the range d_max
    p_drop <= u < p_drop + p_clut   spurious return at r = (u - p_drop) / p_clut d_max, uniform
                                    on [0, d_max): the ray reads min(d', r), the first echo
    otherwise                       d' = clip(d + (s0 + frac d) w, 0, d_max) on a hit (d < d_max),
                                    d_max where nothing is hit

The clutter range reuses u: given that u fell in the clutter band, it is uniform in it. The
obstacle-avoidance reward r_oa keeps the *true* distances (the reward is the designer's, not
the vehicle's); only the observation sees the measured image (`auv3d.envs.core`).
"""

from __future__ import annotations

from numba import njit

__all__ = ["corrupt_scan"]


@njit(cache=True)
def corrupt_scan(dist, w, u, range_m, s0, frac, p_drop, p_clutter, out):
    """Measured image into out (R, C) [m] from the true distances dist (R, C) [m], per-ray
    standard normals w (R, C) and uniforms u (R, C) on [0, 1)."""
    for a in range(dist.shape[0]):
        for b in range(dist.shape[1]):
            d = dist[a, b]
            uu = u[a, b]
            if d < range_m:
                d = min(max(d + (s0 + frac * d) * w[a, b], 0.0), range_m)
            if uu < p_drop:
                d = range_m
            elif uu < p_drop + p_clutter:
                d = min(d, (uu - p_drop) / p_clutter * range_m)
            out[a, b] = d
