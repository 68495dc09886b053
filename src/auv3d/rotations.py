"""Attitude kinematics: skew matrices, zyx Euler rotations and angle wrapping.

Fossen (2011), *Handbook of Marine Craft Hydrodynamics and Motion Control*, ch. 2.
Every function is compiled with numba so that the batched kernels can call it; all of them
also work on plain Python floats / NumPy arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["Rzyx", "Tzyx", "skew", "ssa"]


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


@njit(cache=True)
def Rzyx(phi: float, theta: float, psi: float) -> np.ndarray:
    """Rotation matrix R_b^n from {b} to {n}, zyx convention. Fossen (2011) eq. 2.18."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    R = np.empty((3, 3))
    R[0, 0] = cpsi * cth
    R[0, 1] = -spsi * cphi + cpsi * sth * sphi
    R[0, 2] = spsi * sphi + cpsi * cphi * sth
    R[1, 0] = spsi * cth
    R[1, 1] = cpsi * cphi + sphi * sth * spsi
    R[1, 2] = -cpsi * sphi + sth * spsi * cphi
    R[2, 0] = -sth
    R[2, 1] = cth * sphi
    R[2, 2] = cth * cphi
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
