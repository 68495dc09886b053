"""Attitude kinematics: skew matrices, zyx Euler rotations and angle wrapping.

Fossen (2011), *Handbook of Marine Craft Hydrodynamics and Motion Control*, ch. 2.
Every function is compiled with numba so that the batched kernels can call it; all of them
also work on plain Python floats / NumPy arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["NEAR_RAD", "Rzyx", "Tzyx", "rzyx_entries", "rzyx_sincos", "sin_cos_near", "skew", "ssa"]


@njit(cache=True)
def ssa(angle: float) -> float:
    """Smallest signed angle: wrap ``angle`` [rad] into [-pi, pi). Fossen (2011) eq. 2.72."""
    w = (angle + math.pi) % (2.0 * math.pi) - math.pi
    # Just below -pi the remainder can round up to exactly 2 pi
    return -math.pi if w >= math.pi else w


@njit(cache=True)
def skew(a: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix S(a) with S(a) b = a x b. Fossen (2011) eq. 2.10."""
    S = np.zeros((3, 3))
    S[0, 1] = -a[2]
    S[0, 2] = a[1]
    S[1, 0] = a[2]
    S[1, 2] = -a[0]
    S[2, 0] = -a[1]
    S[2, 1] = a[0]
    return S


@njit(cache=True, inline="always")
def rzyx_entries(phi: float, theta: float, psi: float):
    """The nine entries (R00, R01, R02, R10, ..., R22) of R_b^n(phi, theta, psi), zyx
    convention, Fossen (2011) eq. 2.18: for the compiled kernels, which rotate vectors without
    allocating a matrix (a NED vector v has body components R^T v)."""
    return rzyx_sincos(math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                       math.cos(psi), math.sin(psi))  # fmt: skip


@njit(cache=True, inline="always")
def rzyx_sincos(cphi, sphi, cth, sth, cpsi, spsi):
    """`rzyx_entries` from the cosines and sines of the three angles."""
    return (
        cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth,
        spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi,
        -sth, cth * sphi, cth * cphi,
    )  # fmt: skip


NEAR_RAD = 0.05
"""Largest |a - a0| [rad] for which `sin_cos_near` uses its series."""


@njit(cache=True, inline="always")
def sin_cos_near(a: float, a0: float, s0: float, c0: float):
    """(sin a, cos a) from s0 = sin a0 and c0 = cos a0 of a nearby angle a0, by the angle sum
    with d = a - a0: sin d and cos d from their Taylor series to d^7 and d^8, whose remainders
    (below d^9 / 9! and d^10 / 10!) are under 1e-17 for |d| < NEAR_RAD, beneath the rounding
    of the sum itself; libm's beyond (a wrapped, or far). For a reading near the truth."""
    d = a - a0
    if not abs(d) < NEAR_RAD:
        return math.sin(a), math.cos(a)
    d2 = d * d
    sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0)))
    cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0)))
    return s0 * cd + c0 * sd, c0 * cd - s0 * sd


@njit(cache=True)
def Rzyx(phi: float, theta: float, psi: float) -> np.ndarray:
    """Rotation matrix R_b^n from {b} to {n}, zyx convention. Fossen (2011) eq. 2.18."""
    R = np.empty((3, 3))
    (R[0, 0], R[0, 1], R[0, 2], R[1, 0], R[1, 1], R[1, 2],
     R[2, 0], R[2, 1], R[2, 2]) = rzyx_entries(phi, theta, psi)  # fmt: skip
    return R


@njit(cache=True)
def Tzyx(phi: float, theta: float) -> np.ndarray:
    """Euler-angle rate transform T(Theta): Theta_dot = T omega_b. Fossen (2011) eq. 2.28.

    Singular at theta = +-90 deg (the zyx representation's gimbal lock).
    """
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, tth = math.cos(theta), math.tan(theta)
    T = np.zeros((3, 3))
    T[0, 0] = 1.0
    T[0, 1] = sphi * tth
    T[0, 2] = cphi * tth
    T[1, 1] = cphi
    T[1, 2] = -sphi
    T[2, 1] = sphi / cth
    T[2, 2] = cphi / cth
    return T
