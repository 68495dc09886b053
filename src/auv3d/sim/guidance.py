"""Serret-Frenet tracking errors and the 3D LOS guidance law (model §3; paper eqs. 11-12).

    epsilon = R_zyx(0, upsilon_p, chi_p)^T (p - p_path) = [0, e, h]
    chi_d = chi_p + atan(-e / Delta),   upsilon_d = upsilon_p + atan(h / sqrt(e^2 + Delta^2))
    chi = atan2(y_dot, x_dot),  upsilon = atan2(-z_dot, sqrt(x_dot^2 + y_dot^2))   (NED velocity)

e > 0: the vehicle is to starboard of the path; h > 0: below it (z is down). The errors used by
the agent, the reward and the autopilot are chi_err = ssa(chi_d - chi), upsilon_err = ssa(...).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from auv3d.vehicle.rotations import ssa
from auv3d.world.path import QPMIPath, closest_kernel, path_eval

__all__ = [
    "LOOKAHEAD",
    "Guidance",
    "GuidanceConsts",
    "guidance",
    "guidance_kernel",
    "track_batch",
    "track_one",
    "track_one_arrays",
]

LOOKAHEAD = 3.0  # Delta [m] *(orig)*

# Columns of the (N, 10) array written by `track_batch`
U, E, H, CHI_P, UPS_P, CHI_D, UPS_D, CHI_ERR, UPS_ERR, DIST_END = range(10)
TRACK_FIELDS = ("u", "e", "h", "chi_p", "upsilon_p", "chi_d", "upsilon_d", "chi_err",
                "upsilon_err", "dist_end")  # fmt: skip


@njit(cache=True)
def guidance_kernel(P, D, p, v_n, lookahead):
    """Errors and LOS commands from the closest path point P (3-tuple), the path tangent D,
    the vehicle position p and NED velocity v_n. Returns
    (e, h, chi_p, upsilon_p, chi_d, upsilon_d, chi_err, upsilon_err)."""
    hxy = math.hypot(D[0], D[1])
    chi_p = math.atan2(D[1], D[0])
    ups_p = math.atan2(-D[2], hxy)
    dx, dy, dz = p[0] - P[0], p[1] - P[1], p[2] - P[2]
    # Rows 2 and 3 of R_zyx(0, upsilon_p, chi_p)^T: the SF frame's y and z axes in {n}. The
    # cosines and sines come from the tangent itself (|D| > 0 on a path of distinct points).
    norm = math.sqrt(hxy * hxy + D[2] * D[2])
    cu, su = hxy / norm, -D[2] / norm
    if hxy > 0.0:
        cc, sc = D[0] / hxy, D[1] / hxy
    else:  # vertical tangent: azimuth atan2(0, 0) = 0
        cc, sc = 1.0, 0.0
    e = -sc * dx + cc * dy
    h = cc * su * dx + sc * su * dy + cu * dz
    chi_d = chi_p + math.atan(-e / lookahead)
    ups_d = ups_p + math.atan(h / math.sqrt(e * e + lookahead * lookahead))
    chi = math.atan2(v_n[1], v_n[0])
    ups = math.atan2(-v_n[2], math.hypot(v_n[0], v_n[1]))
    return e, h, chi_p, ups_p, chi_d, ups_d, ssa(chi_d - chi), ssa(ups_d - ups)


class GuidanceConsts(NamedTuple):
    """The closest-point search window and the LOS lookahead, as the kernels take them."""

    back: float
    """Search from this far behind the last closest point [m]."""
    ahead: float
    """... to this far ahead of it [m]."""
    spacing: float
    """Sample spacing of the search before Newton refines it [m]."""
    lookahead: float
    """LOS lookahead distance Delta [m]."""


@njit(cache=True)
def track_one(i, pa, p, v_n, g, track):
    """Closest point (warm-started from track[i, U]) and guidance for vehicle i of a batch.

    pa: the batch's `PathArrays`; p: (N, >= 3) positions in columns 0-2 (a state array will
    do); v_n: (N, 3) NED velocities; g: `GuidanceConsts`; track: (N, 10) in/out, columns as
    TRACK_FIELDS. The env step calls `track_one_arrays` with pa's arrays bound before its
    loop.
    """
    track_one_arrays(i, pa.knots, pa.qc, pa.qb, pa.qa, pa.n, pa.end, p, v_n, g, track)


@njit(cache=True)
def track_one_arrays(i, knots, qc, qb, qa, m, end, p, v_n, g, track):
    """`track_one` on the arrays of `PathArrays` (m: its `n`). A struct's array fields read
    inside the env step's loop cost an atomic reference count up and down per field and call
    (`auv3d.world.obstacles.clearance_arrays`)."""
    u0 = track[i, U]
    kn, c, b, a, n = knots[i], qc[i], qb[i], qa[i], m[i]
    u = closest_kernel(kn, c, b, a, n, p[i, 0], p[i, 1], p[i, 2], u0 - g.back, u0 + g.ahead,
                       g.spacing)  # fmt: skip
    P, D, _ = path_eval(kn, c, b, a, n, u)
    r = guidance_kernel(P, D, p[i], v_n[i], g.lookahead)
    track[i, U] = u
    for j in range(8):
        track[i, E + j] = r[j]
    # Distance to the last waypoint (success test, model §7)
    track[i, DIST_END] = math.sqrt(
        (p[i, 0] - end[i, 0]) ** 2 + (p[i, 1] - end[i, 1]) ** 2 + (p[i, 2] - end[i, 2]) ** 2
    )


@njit(cache=True, parallel=True)
def track_batch(pa, p, v_n, g, track):
    """`track_one` for every vehicle of the batch, in parallel."""
    for i in prange(p.shape[0]):
        track_one(i, pa, p, v_n, g, track)


class Guidance(NamedTuple):
    """Tracking errors [m] and angles [rad] at one instant."""

    u: float
    e: float
    h: float
    chi_p: float
    upsilon_p: float
    chi_d: float
    upsilon_d: float
    chi_err: float
    upsilon_err: float


def guidance(
    path: QPMIPath, p, v_n, u_guess: float | None = None, lookahead: float = LOOKAHEAD
) -> Guidance:
    """Tracking errors and LOS references for one vehicle at position p with NED velocity v_n."""
    p = np.asarray(p, dtype=np.float64)
    v_n = np.asarray(v_n, dtype=np.float64)
    if p.shape != (3,) or v_n.shape != (3,):
        raise ValueError(f"p and v_n must have shape (3,), got {p.shape} and {v_n.shape}")
    u = path.closest(p, u_guess)
    P, D = path.position(u), path.derivative(u)
    return Guidance(u, *guidance_kernel((P[0], P[1], P[2]), (D[0], D[1], D[2]), p, v_n,
                                        float(lookahead)))  # fmt: skip
