"""QPMI path: quadratic polynomial interpolation with linear membership blending (model §3).

Chu et al. (2015), "Path planning based on quadratic polynomial interpolation with
membership functions". Through waypoints p_0 ... p_{n-1} with knots u_k = cumulative chord
length, one quadratic Q_k per interior waypoint k = 1 ... n-2 passes through p_{k-1}, p_k,
p_{k+1}. On [u_0, u_1] the path is Q_1, on [u_{n-2}, u_{n-1}] it is Q_{n-2}, and on an interior
span [u_k, u_{k+1}] it is the blend

    P(u) = (1 - w) Q_k(u) + w Q_{k+1}(u),     w = (u - u_k) / (u_{k+1} - u_k)

whose derivative includes dw/du (model §10.5): P' = (1-w) Q_k' + w Q_{k+1}' + (Q_{k+1} - Q_k) / du.
Both quadratics meet in p_k and p_{k+1}, so the blend is C^1 at the knots.

The path parameter u in [0, u_{n-1}] is a chord-length parameter; as in the original,
`QPMIPath.length` is u_{n-1}, and the true arc length is `QPMIPath.arc_length` (a little longer).

Geometry is stored as flat arrays; the compiled functions take one path's arrays, and
`PathBatch` pads several paths into (N, ...) arrays for the batched simulator.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from auv3d.common.threads import launch_lock

__all__ = ["PathBatch", "QPMIPath", "random_waypoints"]

# Closest-point search around the previous parameter [m of u]: window and coarse spacing.
# The vehicle moves < 0.3 m of path per 0.1 s step; the window lets the projection run ahead
# of that while never jumping to a far part of a path that approaches itself.
SEARCH_BACK = 2.0
SEARCH_AHEAD = 5.0
SEARCH_SPACING = 1.0


MAX_COORDINATE = 1e5
"""[m] Largest |x|, |y|, |z| of any waypoint, start or obstacle centre (100 km). Within it the
kernels' float64 geometry (squared distances up to ~1e11 m^2) keeps a resolution far below a
millimetre and nothing overflows; a scene of 1e300 m would give inf clearances."""
MAX_WAYPOINTS = 10_000
"""Waypoints of one path (each environment of a batch holds its path's coefficients)."""


def _validate_waypoints(waypoints) -> np.ndarray:
    try:
        wp = np.array(waypoints, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"waypoints must be an (n, 3) array of numbers: {exc}") from None
    if wp.ndim != 2 or wp.shape[1] != 3:
        raise ValueError(f"waypoints must have shape (n, 3), got {wp.shape}")
    if wp.shape[0] < 3:
        raise ValueError(f"a QPMI path needs at least 3 waypoints, got {wp.shape[0]}")
    bad, far = _scan_waypoints(wp, MAX_COORDINATE)
    if bad >= 0:
        raise ValueError(f"waypoint {bad} contains NaN or inf: {wp[bad].tolist()}")
    if wp.shape[0] > MAX_WAYPOINTS:
        raise ValueError(f"at most {MAX_WAYPOINTS:,} waypoints, got {wp.shape[0]:,}")
    if far >= 0:
        raise ValueError(f"waypoint {far} lies beyond +-{MAX_COORDINATE:g} m: {wp[far].tolist()}")
    return wp


@njit(cache=True)
def _scan_waypoints(wp, max_coordinate):
    """(first row of wp holding NaN or inf, first row beyond +-max_coordinate), -1 where none."""
    bad, far = -1, -1
    for k in range(wp.shape[0]):
        for i in range(3):
            v = wp[k, i]
            if not math.isfinite(v):
                bad = k if bad < 0 else bad
            elif abs(v) > max_coordinate:
                far = k if far < 0 else far
    return bad, far


@njit(cache=True, error_model="numpy")
def qpmi_geometry(wp, knots, qc, qb, qa):
    """The QPMI geometry of waypoints wp (n, 3) into knots (n,) and qc, qb, qa (n - 2, 3);
    returns the first k whose waypoints k and k + 1 lie closer than 1 um (then the
    coefficients are not finite), else -1.

    knots[k] is the cumulative chord length to waypoint k; Q_j(u) = qc_j + qb_j s + qa_j s^2,
    s = u - knots[j + 1], passes through waypoints j, j + 1, j + 2: with the chords'
    slopes s0 = (p_{j+1} - p_j) / d0 and s1 = (p_{j+2} - p_{j+1}) / d1, qa = (s1 - s0) /
    (d0 + d1) and qb = s1 - qa d1. Compiled: a terrain episode builds several paths per
    reset (`auv3d.world.terrain_scenarios.follow_path`)."""
    n = wp.shape[0]
    knots[0] = 0.0
    close = -1
    for k in range(n - 1):
        dx, dy, dz = wp[k + 1, 0] - wp[k, 0], wp[k + 1, 1] - wp[k, 1], wp[k + 1, 2] - wp[k, 2]
        chord = math.sqrt(dx * dx + dy * dy + dz * dz)
        if chord < 1e-6 and close < 0:
            close = k
        knots[k + 1] = knots[k] + chord
    for j in range(n - 2):
        d0, d1 = knots[j + 1] - knots[j], knots[j + 2] - knots[j + 1]
        for i in range(3):
            s0 = (wp[j + 1, i] - wp[j, i]) / d0
            s1 = (wp[j + 2, i] - wp[j + 1, i]) / d1
            a = (s1 - s0) / (d0 + d1)
            qc[j, i] = wp[j + 1, i]
            qb[j, i] = s1 - a * d1
            qa[j, i] = a
    return close


# --------------------------------------------------------------------------------------------
# Compiled geometry on one path's arrays: knots (n,), qc, qb, qa (n-2, 3)
# --------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _locate(knots, n, u):
    """Clamp u to [0, u_{n-1}] and return (u, j_a, j_b, w, dw/du) of its span."""
    u = min(max(u, knots[0]), knots[n - 1])
    lo, hi = 0, n - 1  # binary search: knots[lo] <= u < knots[hi]
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if knots[mid] <= u:
            lo = mid
        else:
            hi = mid
    k = min(lo, n - 2)
    if k == 0:
        return u, 0, 0, 0.0, 0.0
    if k == n - 2:
        return u, n - 3, n - 3, 0.0, 0.0
    inv = 1.0 / (knots[k + 1] - knots[k])
    return u, k - 1, k, (u - knots[k]) * inv, inv


@njit(cache=True, inline="always")
def _eval_axis(knots, qc, qb, qa, ja, jb, w, dw, u, i):
    """P, P', P'' along axis i for a located parameter."""
    sa = u - knots[ja + 1]
    sb = u - knots[jb + 1]
    Pa = qc[ja, i] + (qb[ja, i] + qa[ja, i] * sa) * sa
    Pb = qc[jb, i] + (qb[jb, i] + qa[jb, i] * sb) * sb
    Da = qb[ja, i] + 2.0 * qa[ja, i] * sa
    Db = qb[jb, i] + 2.0 * qa[jb, i] * sb
    P = (1.0 - w) * Pa + w * Pb
    D = (1.0 - w) * Da + w * Db + dw * (Pb - Pa)
    DD = 2.0 * ((1.0 - w) * qa[ja, i] + w * qa[jb, i]) + 2.0 * dw * (Db - Da)
    return P, D, DD


@njit(cache=True)
def path_eval(knots, qc, qb, qa, n, u):
    """(P, P', P'') at u as three 3-tuples."""
    u, ja, jb, w, dw = _locate(knots, n, u)
    x, dx, ddx = _eval_axis(knots, qc, qb, qa, ja, jb, w, dw, u, 0)
    y, dy, ddy = _eval_axis(knots, qc, qb, qa, ja, jb, w, dw, u, 1)
    z, dz, ddz = _eval_axis(knots, qc, qb, qa, ja, jb, w, dw, u, 2)
    return (x, y, z), (dx, dy, dz), (ddx, ddy, ddz)


@njit(cache=True, inline="always")
def _dist2(knots, qc, qb, qa, n, u, px, py, pz):
    """|P(u) - p|^2, evaluating positions only (the coarse search's inner loop)."""
    u, ja, jb, w, _ = _locate(knots, n, u)
    sa = u - knots[ja + 1]
    sb = u - knots[jb + 1]
    d2 = 0.0
    for i, pi in enumerate((px, py, pz)):
        Pa = qc[ja, i] + (qb[ja, i] + qa[ja, i] * sa) * sa
        Pb = qc[jb, i] + (qb[jb, i] + qa[jb, i] * sb) * sb
        d2 += ((1.0 - w) * Pa + w * Pb - pi) ** 2
    return d2


@njit(cache=True)
def closest_kernel(knots, qc, qb, qa, n, px, py, pz, u_lo, u_hi, spacing):
    """Parameter in [u_lo, u_hi] (clamped to the path) minimising |P(u) - p|.

    Coarse samples every `spacing` pick a basin, then a bracketed Newton iteration on
    g(u) = P'(u) . (P(u) - p) = 0 converges to machine precision (bisection where Newton
    would leave the bracket; a minimum on the bracket's end is reached by bisection).
    No optimiser library call, no allocation."""
    # Clamp both ends into the path, so that a guess beyond either end still answers on it
    u_lo = min(max(u_lo, knots[0]), knots[n - 1])
    u_hi = min(max(u_hi, knots[0]), knots[n - 1])
    m = max(2, int(math.ceil((u_hi - u_lo) / spacing)) + 1)
    step = (u_hi - u_lo) / (m - 1)
    best_u, best_d = u_lo, math.inf
    for i in range(m):
        u = u_lo + i * step
        d = _dist2(knots, qc, qb, qa, n, u, px, py, pz)
        if d < best_d:
            best_u, best_d = u, d
    a = max(u_lo, best_u - step)
    b = min(u_hi, best_u + step)
    u = best_u
    for _ in range(60):
        (x, y, z), (dx, dy, dz), (ddx, ddy, ddz) = path_eval(knots, qc, qb, qa, n, u)
        rx, ry, rz = x - px, y - py, z - pz
        g = dx * rx + dy * ry + dz * rz
        gg = ddx * rx + ddy * ry + ddz * rz + dx * dx + dy * dy + dz * dz
        if g > 0.0:
            b = u
        else:
            a = u
        u_new = u - g / gg if gg > 0.0 else 0.5 * (a + b)
        if not (a < u_new < b):
            u_new = 0.5 * (a + b)
        done = abs(u_new - u) < 1e-10 or b - a < 1e-10
        u = u_new
        if done:
            break
    # Never worse than the best coarse sample (guards a non-convex bracket)
    if _dist2(knots, qc, qb, qa, n, u, px, py, pz) > best_d:
        u = best_u
    return u


@njit(cache=True, parallel=True)
def closest_batch(knots, qc, qb, qa, n, p, u_guess, back, ahead, spacing, out):
    """Warm-started closest point for N vehicles on N (padded) paths; writes out (N,)."""
    for i in prange(p.shape[0]):
        g = u_guess[i]
        out[i] = closest_kernel(knots[i], qc[i], qb[i], qa[i], n[i], p[i, 0], p[i, 1], p[i, 2],
                                g - back, g + ahead, spacing)  # fmt: skip


@njit(cache=True)
def _eval_many(knots, qc, qb, qa, n, us, order, out):
    for k in range(us.shape[0]):
        r = path_eval(knots, qc, qb, qa, n, us[k])[order]
        out[k, 0], out[k, 1], out[k, 2] = r[0], r[1], r[2]


# --------------------------------------------------------------------------------------------
# Public classes
# --------------------------------------------------------------------------------------------


class QPMIPath:
    """A smooth 3D path through `waypoints` (n >= 3, NED [m]).

    >>> path = QPMIPath([[0, 0, 0], [50, 15, 5], [80, 5, -5], [120, 10, 0]])
    >>> path.position(0.0)
    array([0., 0., 0.])
    """

    def __init__(self, waypoints) -> None:
        wp = _validate_waypoints(waypoints)
        n = wp.shape[0]
        self.knots = np.empty(n)
        self.qc, self.qb, self.qa = np.empty((n - 2, 3)), np.empty((n - 2, 3)), np.empty((n - 2, 3))
        k = qpmi_geometry(wp, self.knots, self.qc, self.qb, self.qa)
        if k >= 0:
            raise ValueError(f"waypoints {k} and {k + 1} coincide: {wp[k].tolist()}")
        wp.setflags(write=False)
        self.waypoints = wp
        self.n = n

    def __repr__(self) -> str:
        return f"QPMIPath(n_waypoints={self.n}, length={self.length:.1f} m)"

    def __reduce__(self):
        return (QPMIPath, (self.waypoints.copy(),))

    @property
    def length(self) -> float:
        """End parameter u_{n-1} [m] (the cumulative chord length, as in the original)."""
        return float(self.knots[-1])

    @property
    def arc_length(self) -> float:
        """True arc length [m] by 16-point Gauss-Legendre quadrature on each knot span (8 points
        left relative errors above 1e-6 on some drawn paths: |p'(u)| is not a polynomial)."""
        x, wts = np.polynomial.legendre.leggauss(16)
        total = 0.0
        for u0, u1 in zip(self.knots[:-1], self.knots[1:], strict=True):
            us = 0.5 * (u1 - u0) * x + 0.5 * (u1 + u0)
            total += 0.5 * (u1 - u0) * float(wts @ np.linalg.norm(self.derivative(us), axis=1))
        return total

    def _many(self, u, order: int) -> np.ndarray:
        if isinstance(u, (float, int)) and math.isfinite(u):  # fast path for a scalar
            return np.array(path_eval(self.knots, self.qc, self.qb, self.qa, self.n, u)[order])
        us = np.asarray(u, dtype=np.float64)
        flat = np.atleast_1d(us).ravel()
        if not np.all(np.isfinite(flat)):
            raise ValueError("path parameter u contains NaN or inf")
        out = np.empty((flat.size, 3))
        _eval_many(self.knots, self.qc, self.qb, self.qa, self.n, flat, order, out)
        return out[0] if us.ndim == 0 else out.reshape(*us.shape, 3)

    def position(self, u) -> np.ndarray:
        """P(u) [m], (3,) for scalar u or (..., 3); u is clamped to [0, length]."""
        return self._many(u, 0)

    def derivative(self, u) -> np.ndarray:
        """dP/du [-] (includes the blending-weight derivative)."""
        return self._many(u, 1)

    def second_derivative(self, u) -> np.ndarray:
        """d^2P/du^2 [1/m]."""
        return self._many(u, 2)

    def direction_angles(self, u) -> tuple[float, float]:
        """Path azimuth chi_p = atan2(y', x') and elevation upsilon_p = atan2(-z', |xy'|) [rad]."""
        dx, dy, dz = self.derivative(float(u))
        return math.atan2(dy, dx), math.atan2(-dz, math.hypot(dx, dy))

    def closest(self, p, u_guess: float | None = None) -> float:
        """Parameter of the closest path point to p (3,).

        With `u_guess` the search stays in [u_guess - SEARCH_BACK, u_guess + SEARCH_AHEAD]
        (the simulator's warm start); without it the whole path is searched."""
        p = np.asarray(p, dtype=np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ValueError(f"p must be a finite (3,) position, got {p!r}")
        if u_guess is None:
            lo, hi = 0.0, self.length
        else:
            lo, hi = float(u_guess) - SEARCH_BACK, float(u_guess) + SEARCH_AHEAD
        return float(closest_kernel(self.knots, self.qc, self.qb, self.qa, self.n,
                                    p[0], p[1], p[2], lo, hi, SEARCH_SPACING))  # fmt: skip


class PathArrays(NamedTuple):
    """A `PathBatch`'s arrays, as the compiled kernels take them (one argument, typed)."""

    knots: np.ndarray
    """(N, W) arc-length knots [m], padded by repeating the last."""
    qc: np.ndarray
    """(N, W - 2, 3) quadratic coefficients."""
    qb: np.ndarray
    """(N, W - 2, 3) linear coefficients."""
    qa: np.ndarray
    """(N, W - 2, 3) constant coefficients."""
    n: np.ndarray
    """(N,) int64 waypoints of path i."""
    end: np.ndarray
    """(N, 3) last waypoint [m]."""
    length: np.ndarray
    """(N,) path length [m]."""


class PathBatch:
    """N paths padded into arrays for the compiled kernels (each may have its own length)."""

    def __init__(self, paths: Sequence[QPMIPath]) -> None:
        if len(paths) == 0:
            raise ValueError("PathBatch needs at least one path")
        self.paths = list(paths)
        N = len(self.paths)
        self.n = np.array([p.n for p in self.paths], dtype=np.int64)
        self.length = np.empty(N)
        self.end = np.zeros((N, 3))
        self._pad(max(p.n for p in self.paths))
        for i, p in enumerate(self.paths):
            self.set(i, p)

    def _pad(self, width: int) -> None:
        """(Re)allocate the padded arrays for paths of up to `width` waypoints, empty: `set`
        fills them. Padding repeats the last knot so binary searches stay inside the real
        knots."""
        N = len(self.paths)
        self.knots = np.zeros((N, width))
        self.qc = np.zeros((N, width - 2, 3))
        self.qb = np.zeros((N, width - 2, 3))
        self.qa = np.zeros((N, width - 2, 3))
        self.arrays = PathArrays(self.knots, self.qc, self.qb, self.qa, self.n, self.end,
                                 self.length)  # fmt: skip

    def set(self, i: int, path: QPMIPath) -> None:
        """Replace path i (at an episode reset, or a new plan mid-episode). A path with more
        waypoints than the padded size widens every path's arrays (new arrays: read
        `arrays` again after a `set`)."""
        if path.n > self.knots.shape[1]:
            self._pad(path.n)
            for j, p in enumerate(self.paths):
                if j != i:
                    self.set(j, p)
        self.paths[i] = path
        self.n[i] = path.n
        self.knots[i, : path.n] = path.knots
        self.knots[i, path.n :] = path.knots[-1]
        self.qc[i, : path.n - 2] = path.qc
        self.qb[i, : path.n - 2] = path.qb
        self.qa[i, : path.n - 2] = path.qa
        self.length[i] = path.length
        self.end[i] = path.waypoints[-1]

    def closest(self, p: np.ndarray, u_guess: np.ndarray, out: np.ndarray | None = None):
        """Warm-started closest-point parameters (N,) for positions p (N, 3)."""
        out = np.empty(len(self.paths)) if out is None else out
        with launch_lock:  # a parallel kernel (common/threads.py)
            closest_batch(self.knots, self.qc, self.qb, self.qa, self.n, p, u_guess,
                          SEARCH_BACK, SEARCH_AHEAD, SEARCH_SPACING, out)  # fmt: skip
        return out


def random_waypoints(
    rng: np.random.Generator,
    n: int = 7,
    segment: float = 50.0,
    max_azimuth_deg: float = 45.0,
    max_elevation_deg: float = 45.0,
) -> np.ndarray:
    """Random waypoints (model §8): from the origin, each `segment` m from the last, with
    absolute azimuth ~ U(-45, 45) deg and elevation ~ U(-45, 45) deg (positive = up, -z)."""
    if n < 3 or segment <= 0:
        raise ValueError(f"need n >= 3 waypoints and segment > 0, got n={n}, segment={segment}")
    az = np.radians(rng.uniform(-max_azimuth_deg, max_azimuth_deg, n - 1))
    el = np.radians(rng.uniform(-max_elevation_deg, max_elevation_deg, n - 1))
    # NumPy's sines and cosines (its SIMD ones can differ from libm's in the last bit: the
    # same draws give the same paths as before), chained in one compiled loop
    return _chain(float(segment), np.cos(az), np.sin(az), np.cos(el), np.sin(el))


@njit(cache=True)
def _chain(segment, cos_az, sin_az, cos_el, sin_el):
    """Waypoints (n, 3) from the origin, step k `segment` m along (cos_el cos_az,
    cos_el sin_az, -sin_el)[k] (summed as numpy.cumsum sums: the first step itself, not
    0 + it, which would turn a -0 into +0)."""
    wp = np.zeros((cos_az.shape[0] + 1, 3))
    for k in range(cos_az.shape[0]):
        dx = segment * (cos_el[k] * cos_az[k])
        dy = segment * (cos_el[k] * sin_az[k])
        dz = segment * -sin_el[k]
        if k == 0:
            wp[1, 0], wp[1, 1], wp[1, 2] = dx, dy, dz
        else:
            wp[k + 1, 0], wp[k + 1, 1], wp[k + 1, 2] = wp[k, 0] + dx, wp[k, 1] + dy, wp[k, 2] + dz
    return wp
