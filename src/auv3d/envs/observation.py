"""The agent's observation (model §6): 14 normalised states and errors + the 8x8 sonar image.

Index  quantity                               scale
0-2    u_r, v_r, w_r       [m/s]              2, 0.3, 0.3
3-5    phi, theta, psi     [rad]              pi
6-8    p, q, r             [rad/s]            1.2, 0.4, 0.4
9-10   chi_err, ups_err    [rad]              pi
11-13  u_c, v_c, w_c       [m/s] (body frame) 1
14-77  pooled sonar closeness, row by row     1

Each value is divided by its scale and clipped to [-1, 1]; float32.

The sonar part follows `SonarConfig` (its pooled shape), and `PathColav3d-v1` appends
optional values after it (`ObservationConfig` flags, all off in v0): the cross- and
vertical-track errors e, h; the distance to the last waypoint; the actual fin angles (the
servo's state, which makes the observation Markov); the path's turn ahead (change of path
azimuth and elevation from the closest point to points further along); and lambda_r for a
lambda-conditioned policy; the altitude above what lies below (`auv3d.sensors.altimeter`).
`obs_names(config)` gives the layout for any configuration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from auv3d.vehicle.rotations import rzyx_entries

__all__ = [
    "OBS_NAMES",
    "ObservationConfig",
    "ObservationLayout",
    "obs_names",
    "observation_layout",
    "policy_obs_names",
    "observe_extras_one",
    "observe_one",
]

STATE_NAMES = ("u_r", "v_r", "w_r", "phi", "theta", "psi", "p", "q", "r", "chi_err",
               "upsilon_err", "u_c", "v_c", "w_c")  # fmt: skip


def _sonar_names(rows: int, cols: int) -> tuple[str, ...]:
    return tuple(f"sonar_{i}_{j}" for i in range(rows) for j in range(cols))


OBS_NAMES = STATE_NAMES + _sonar_names(8, 8)  # the paper's layout (default SonarConfig)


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
    track_errors: bool = False
    """v1: observe e / track_error_scale and h / track_error_scale."""
    track_error_scale: float = 5.0
    """[m]"""
    distance_to_end: bool = False
    """v1: observe the distance to the last waypoint / distance_scale."""
    distance_scale: float = 50.0
    """[m]"""
    fins: bool = False
    """v1: observe the actual rudder and elevator angles / fin limit."""
    path_ahead: tuple[float, ...] = ()
    """v1: path-parameter offsets [m] at which the change of path azimuth and elevation from
    the closest point is observed (/ pi), e.g. [10, 20]."""
    lambda_r: bool = False
    """v1: observe lambda_r (a lambda-conditioned policy)."""
    altitude: bool = False
    """v1: observe the altimeter's altitude / altitude_scale, clipped to [0, 1]."""
    altitude_scale: float = 20.0
    """[m]"""
    frame_stack: int = 1
    """v1: the policy sees this many observations side by side (`envs.stacking`; 1: none)."""
    frame_stride: int = 1
    """v1: decisions between two stacked observations."""

    def __post_init__(self) -> None:
        for name in ("frame_stack", "frame_stride"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 32:
                raise ValueError(f"{name} must be an integer in [1, 32], got {v!r}")
        for name, value in self.__dict__.items():
            if isinstance(value, bool) or name == "path_ahead":
                continue
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if any(not (math.isfinite(d) and d > 0) for d in self.path_ahead):
            raise ValueError(f"path_ahead distances must be > 0, got {list(self.path_ahead)}")

    def extra_names(self) -> tuple[str, ...]:
        names: list[str] = []
        if self.track_errors:
            names += ["e", "h"]
        if self.distance_to_end:
            names.append("distance_to_end")
        if self.fins:
            names += ["delta_r", "delta_s"]
        for d in self.path_ahead:
            names += [f"path_dchi_{d:g}m", f"path_dupsilon_{d:g}m"]
        if self.lambda_r:
            names.append("lambda_r")
        if self.altitude:
            names.append("altitude")
        return tuple(names)

    @property
    def any_extra(self) -> bool:
        return bool(self.extra_names())

    def scales(self) -> np.ndarray:
        pi = math.pi
        return np.array([self.u_max, self.v_max, self.w_max, pi, pi, pi, self.p_max, self.q_max,
                         self.r_max, pi, pi, self.V_c_max, self.V_c_max, self.V_c_max])  # fmt: skip


@njit(cache=True)
def observe_one(n, meas, chi_err, ups_err, pooled, scales, out):
    """Fill out[n] (14 + P) float32 from the measured state meas[n] (15,) = [eta, nu_r,
    v_c^n] (`auv3d.sensors.navigation`), the errors [rad] and the pooled closeness image
    pooled[n] (P_r, P_c), flattened row by row."""
    x = meas
    phi, theta, psi = x[n, 3], x[n, 4], x[n, 5]
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = rzyx_entries(phi, theta, psi)
    vx, vy, vz = x[n, 12], x[n, 13], x[n, 14]
    # v_c^b = R_b^n(Theta)^T v_c^n (paper eq. currentbody)
    uc = R00 * vx + R10 * vy + R20 * vz
    vc = R01 * vx + R11 * vy + R21 * vz
    wc = R02 * vx + R12 * vy + R22 * vz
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


def obs_names(config=None) -> tuple[str, ...]:
    """Observation names in order for an `EnvConfig` (default: the paper's 78)."""
    if config is None:
        return OBS_NAMES
    return STATE_NAMES + _sonar_names(*config.sonar.pooled_shape) + config.observation.extra_names()


def policy_obs_names(config=None) -> tuple[str, ...]:
    """What a policy trained in `config` takes: `obs_names`, stacked when the config stacks
    frames (`observation.frame_stack`, `envs.stacking.stacked_names`)."""
    names = obs_names(config)
    ob = None if config is None else config.observation
    if ob is None or ob.frame_stack == 1:
        return names
    from auv3d.envs.stacking import stacked_names

    return stacked_names(names, ob.frame_stack, ob.frame_stride)


class ObservationLayout(NamedTuple):
    """Where each part of the observation sits, derived from an `EnvConfig` (Gymnasium's
    ``observation_structure``): the 14 states, the pooled sonar image (rows x cols, row by
    row), then v1's extras."""

    names: tuple[str, ...]
    state: slice
    sonar: slice
    sonar_shape: tuple[int, int]
    extras: slice

    @property
    def size(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Position of observation `name`; a ValueError naming the layout if absent."""
        try:
            return self.names.index(name)
        except ValueError:
            raise ValueError(f"the observation has no {name!r} (it has {self.size} values: "
                             f"{', '.join(self.names[:14])}, ...)") from None  # fmt: skip

    def structure(self) -> dict:
        """Gymnasium-style ``observation_structure``: part -> shape."""
        return {"state": (len(STATE_NAMES),), "sonar": self.sonar_shape,
                "extras": (self.extras.stop - self.extras.start,)}  # fmt: skip


def observation_layout(config=None) -> ObservationLayout:
    """The `ObservationLayout` of an `EnvConfig` (default: the paper's)."""
    names = obs_names(config)
    shape = (8, 8) if config is None else tuple(config.sonar.pooled_shape)
    k = len(STATE_NAMES)
    p = shape[0] * shape[1]
    return ObservationLayout(names, slice(0, k), slice(k, k + p), shape, slice(k + p, len(names)))


@njit(cache=True)
def observe_extras_one(n, k, e, h, dist_end, fins, fin_max, ahead, lam, flags, scales, out,
                       altitude=0.0):  # fmt: skip
    """v1's values after the sonar, from column k of out[n]: flags = (track_errors,
    distance_to_end, fins, lambda_r, altitude) as 0/1, scales = (track_error_scale,
    distance_scale, altitude_scale), ahead (A, 2) the path's azimuth and elevation changes
    [rad] at the path_ahead offsets, altitude [m] the altimeter's."""
    if flags[0]:
        out[n, k] = min(max(e / scales[0], -1.0), 1.0)
        out[n, k + 1] = min(max(h / scales[0], -1.0), 1.0)
        k += 2
    if flags[1]:
        out[n, k] = min(dist_end / scales[1], 1.0)
        k += 1
    if flags[2]:
        out[n, k] = fins[n, 0] / fin_max
        out[n, k + 1] = fins[n, 1] / fin_max
        k += 2
    for a in range(ahead.shape[0]):
        out[n, k] = ahead[a, 0] / math.pi
        out[n, k + 1] = ahead[a, 1] / math.pi
        k += 2
    if flags[3]:
        out[n, k] = lam
        k += 1
    if flags[4]:
        out[n, k] = min(max(altitude / scales[2], 0.0), 1.0)
