"""The agent's observation (spec §6): 14 normalised states and errors + the 8x8 sonar image.

Index  quantity                               scale
0-2    u_r, v_r, w_r       [m/s]              2, 0.3, 0.3
3-5    phi, theta, psi     [rad]              pi
6-8    p, q, r             [rad/s]            1.2, 0.4, 0.4
9-10   chi_err, ups_err    [rad]              pi
11-13  u_c, v_c, w_c       [m/s] (body frame) 1
14-77  pooled sonar closeness, row by row     1

Each value is divided by its scale and clipped to [-1, 1]; float32.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["OBS_NAMES", "ObservationConfig", "observe_one"]

STATE_NAMES = ("u_r", "v_r", "w_r", "phi", "theta", "psi", "p", "q", "r", "chi_err",
               "upsilon_err", "u_c", "v_c", "w_c")  # fmt: skip
OBS_NAMES = STATE_NAMES + tuple(f"sonar_{i}_{j}" for i in range(8) for j in range(8))


@dataclass(frozen=True)
class ObservationConfig:
    """Normalisation scales (the paper's 'true or empirical maxima')."""

    u_max: float = 2.0
    v_max: float = 0.3
    w_max: float = 0.3
    p_max: float = 1.2
    q_max: float = 0.4
    r_max: float = 0.4
    V_c_max: float = 1.0

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")

    def scales(self) -> np.ndarray:
        pi = math.pi
        return np.array([self.u_max, self.v_max, self.w_max, pi, pi, pi, self.p_max, self.q_max,
                         self.r_max, pi, pi, self.V_c_max, self.V_c_max, self.V_c_max])  # fmt: skip


@njit(cache=True)
def observe_one(n, x, chi_err, ups_err, v_c_n, pooled, scales, out):
    """Fill out[n] (14 + P) float32 from state x[n] (12,), errors [rad], NED current v_c_n[n]
    [m/s] and the pooled closeness image pooled[n] (P_r, P_c), flattened row by row."""
    phi, theta, psi = x[n, 3], x[n, 4], x[n, 5]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    vx, vy, vz = v_c_n[n, 0], v_c_n[n, 1], v_c_n[n, 2]
    # v_c^b = R_b^n(Theta)^T v_c^n (paper eq. currentbody)
    uc = cpsi * cth * vx + spsi * cth * vy - sth * vz
    vc = ((-spsi * cphi + cpsi * sth * sphi) * vx + (cpsi * cphi + sphi * sth * spsi) * vy
          + cth * sphi * vz)  # fmt: skip
    wc = ((spsi * sphi + cpsi * cphi * sth) * vx + (-cpsi * sphi + sth * spsi * cphi) * vy
          + cth * cphi * vz)  # fmt: skip
    vals = (x[n, 6], x[n, 7], x[n, 8], phi, theta, psi, x[n, 9], x[n, 10], x[n, 11],
            chi_err, ups_err, uc, vc, wc)  # fmt: skip
    for i in range(14):
        out[n, i] = min(max(vals[i] / scales[i], -1.0), 1.0)
    img = pooled[n]
    k = 14
    for a in range(img.shape[0]):
        for b in range(img.shape[1]):
            out[n, k] = min(max(img[a, b], -1.0), 1.0)
            k += 1
