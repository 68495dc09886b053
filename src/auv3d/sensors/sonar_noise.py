"""Sonar measurement models: range noise growing with range, missed and spurious returns.

Applied per ray to the true distance image d (R, C) [m] of a scan, before closeness and
pooling. Each ray of each scan gets one uniform u in (0, 1), counter-based
(`auv3d.sensors.counter_rng`: the stream's key and a counter naming the scan and the ray),
and reads

    u < p_drop                      a missed return: the range d_max
    p_drop <= u < p_drop + p_clut   a spurious return at r = (u - p_drop) / p_clut d_max,
                                    uniform on [0, d_max): min(d, r), the first echo
    otherwise                       clip(d + (s0 + frac d) w, 0, d_max) on a hit (d < d_max),
                                    d_max where nothing is hit

with w = Phi^-1(v), v = (u - p) / (1 - p), p = p_drop + p_clut: given that u fell in the last
band, v is uniform on [0, 1) and independent of the band, so w is a standard normal, and one
draw per ray serves all three models. Phi^-1 is `counter_rng.normal_ppf` (Acklam's rational
approximation, relative error below 1.2e-9), v clipped to [1e-12, 1 - 1e-12] (|w| <= 7).

Two kinds of the vehicle's own processing of the measured image follow (v1 options, at any
noise): `persistent_scan` (despeckling) and `floor_filter` (seabed removal).

The obstacle-avoidance reward r_oa keeps the *true* distances (the reward is the designer's,
not the vehicle's); only the observation sees the measured image (`auv3d.envs.core`).
"""

from __future__ import annotations

import math

from numba import njit

from auv3d.sensors.counter_rng import normal_ppf, uniform

__all__ = [
    "FLOOR_LOCK",
    "FLOOR_LOCK_M",
    "corrupt_scan",
    "floor_filter",
    "persistent_scan",
]


@njit(cache=True)
def corrupt_scan(dist, key, counter, range_m, s0, frac, p_drop, p_clutter, out):
    """Measured image into out (R, C) [m] from the true distances dist (R, C) [m] (module
    docstring): ray (a, b) reads the uniform number counter + a C + b of the stream key."""
    p = p_drop + p_clutter
    C = dist.shape[1]
    for a in range(dist.shape[0]):
        for b in range(C):
            d = dist[a, b]
            uu = uniform(key, counter + a * C + b)
            if uu < p_drop:
                d = range_m
            elif uu < p:
                d = min(d, (uu - p_drop) / p_clutter * range_m)
            elif d < range_m and (s0 > 0.0 or frac > 0.0):
                w = normal_ppf((uu - p) / (1.0 - p))
                d = min(max(d + (s0 + frac * d) * w, 0.0), range_m)
            out[a, b] = d


@njit(cache=True)
def persistent_scan(img, hist, first, range_m, tol):
    """The vehicle's sonar despeckling (`SensorConfig.sonar_persistence_m`), ray by ray, in
    place: the measured reading d (img (R, C) [m]) counts when it agrees within `tol` [m]
    with the same ray's reading in one of the two scans before (hist (2, R, C), the latest
    first); else the ray holds the last reading if those two agree; else it reads nothing
    (range_m). Two readings agree when both are within tol of each other (two misses, both
    range_m, agree). Then hist shifts to hold the two latest *measured* images. At a reset
    (first) the image is kept and the history starts as [img, nothing seen].

    Clutter and missed returns are drawn independently per scan, so a false reading rarely
    repeats on its ray; a real return moves by about the vehicle's travel per scan (1.5 m at
    1.5 m/s and one scan a second), within tol, and shows without lag. An obstacle entering
    the image shows from its second scan on."""
    for a in range(img.shape[0]):
        for b in range(img.shape[1]):
            d = img[a, b]
            if first:
                hist[0, a, b] = d
                hist[1, a, b] = range_m
                continue
            p, q = hist[0, a, b], hist[1, a, b]
            hist[1, a, b] = p
            hist[0, a, b] = d
            if abs(d - p) <= tol or abs(d - q) <= tol:
                continue
            img[a, b] = p if abs(p - q) <= tol else range_m


FLOOR_LOCK = 0.6
"""Share [-] of the downward rays a flat floor at the measured altitude would put in range
that must read a return no nearer than `FLOOR_LOCK_M` short of it before `floor_filter`
removes anything: the floor fills the image's lower rows, a sphere under the vehicle (which
the altimeter reads as well) only a few of them. Over the `terrain` level (the autopilot
flying it, 1,254 scans) that share has median 0.88 and 5th percentile 0.57; over the
spheres of expert and advanced that the altimeter read, at most 0.56."""

FLOOR_LOCK_M = 2.0
"""[m] How far short of the flat floor a return counts for `FLOOR_LOCK`, whatever the
removal margin: a wide margin would count a sphere's returns as floor."""


@njit(cache=True, inline="always")
def _floor_ray(rays_b, j, i, st, ct, sp, cp):
    """Ray (j, i) in the yaw-free axes R_y(theta) R_x(phi) (`floor_filter`): (d_x, d_y, d_z),
    d_z down."""
    bx, by, bz = rays_b[j, i, 0], rays_b[j, i, 1], rays_b[j, i, 2]
    return (ct * bx + st * sp * by + st * cp * bz, cp * by - sp * bz,
            -st * bx + ct * sp * by + ct * cp * bz)  # fmt: skip


@njit(cache=True)
def floor_filter(img, attitude, rays_b, altitude, range_m, alt_range, margin, clear=0.0,
                 max_slope=0.0):  # fmt: skip
    """The vehicle's seabed removal (`SensorConfig.sonar_floor_m`), ray by ray, in place.

    A ray pointing down, whose unit direction has NED down component d_z > 0, would meet a
    flat floor `altitude` [m] below the vehicle at t_f = altitude / d_z. A reading d (img
    (R, C) [m]) with d >= t_f - `margin` [m] is taken for the floor and reads nothing
    (range_m). Nearer returns stay: whatever rises from the floor by more than the margin
    along the ray, and returns whose point lies less than `clear` [m] below the vehicle
    (d d_z < clear: what reaches up towards its depth, such as a flank the flat floor rises
    with). Nothing is removed without a floor reading (altitude >= alt_range), nor
    unless the image confirms the floor: at least `FLOOR_LOCK` of the rays with t_f within
    range read a return no nearer than `FLOOR_LOCK_M` short of it (over a sphere, which the
    altimeter also reads, most of them pass it and read nothing).

    `max_slope` > 0 (tan of `SensorConfig.sonar_floor_slope_deg`): the floor is the plane
    through the altimeter's point z = altitude - g . (x, y) (vehicle-relative, yaw-free axes),
    its gradient g the least-squares fit to the downward returns, limited to |g| <=
    max_slope; then t_f = altitude / (d_z + g . (d_x, d_y)). On a floor rising ahead the
    returns read nearer than the flat floor's t_f, so the flat floor's check fails and the
    whole floor stays; the fitted plane passes it. Over a sphere under the vehicle the
    returns from the floor beyond it lie far below the sphere's top, no plane within the
    slope limit fits them, and the check still fails.

    attitude (3,) = `[phi, theta, psi]` [rad] (only roll and pitch matter: the directions
    are taken in axes turned with the vehicle's heading, R_y(theta) R_x(phi), whose third
    row is R_zyx's, Fossen 2021 eq. 2.18); rays_b (R, C, 3) unit body-frame directions.
    Standard practice in forward-looking sonar processing is to mask the seabed band with the
    measured altitude; this is its flat- or planar-floor form."""
    if altitude >= alt_range:
        return
    sp, cp = math.sin(attitude[0]), math.cos(attitude[0])
    st, ct = math.sin(attitude[1]), math.cos(attitude[1])
    gx, gy = 0.0, 0.0
    if max_slope > 0.0:  # least squares: g . (x, y) = altitude - z over the downward returns
        sxx, sxy, syy, sxr, syr = 0.0, 0.0, 0.0, 0.0, 0.0
        for j in range(img.shape[0]):
            for i in range(img.shape[1]):
                d = img[j, i]
                ux, uy, uz = _floor_ray(rays_b, j, i, st, ct, sp, cp)
                if d >= range_m or uz <= 0.0:
                    continue
                x, y, r = d * ux, d * uy, altitude - d * uz
                sxx += x * x
                sxy += x * y
                syy += y * y
                sxr += x * r
                syr += y * r
        det = sxx * syy - sxy * sxy
        if det > 1e-9 * (sxx + syy) ** 2 and det > 0.0:  # else (returns along a line): flat
            gx = (syy * sxr - sxy * syr) / det
            gy = (sxx * syr - sxy * sxr) / det
        g = math.sqrt(gx * gx + gy * gy)
        if g > max_slope:
            gx *= max_slope / g
            gy *= max_slope / g
    expected, floor = 0, 0
    for j in range(img.shape[0]):
        for i in range(img.shape[1]):
            ux, uy, uz = _floor_ray(rays_b, j, i, st, ct, sp, cp)
            den = uz + gx * ux + gy * uy  # the rate at which the ray closes on the floor
            if uz > 0.0 and altitude < range_m * den:  # t_f within range
                expected += 1
                if range_m > img[j, i] >= altitude / den - FLOOR_LOCK_M:
                    floor += 1
    if expected == 0 or floor < FLOOR_LOCK * expected:
        return
    for j in range(img.shape[0]):
        for i in range(img.shape[1]):
            d = img[j, i]
            if d >= range_m:
                continue
            ux, uy, uz = _floor_ray(rays_b, j, i, st, ct, sp, cp)
            den = uz + gx * ux + gy * uy
            if uz > 0.0 and den > 0.0 and d >= altitude / den - margin and d * uz >= clear:
                img[j, i] = range_m
