"""Altimeter: the range to whatever lies below the vehicle, along its body z axis.

A single downward beam (an echo-sounder altimeter, or one DVL beam pointed straight down)
cast from the true pose against every obstacle kind, the seabed included
(`auv3d.world.obstacles.cast_rays`, the sonar's exact geometry), and reported as the
altitude

    a = r cos(phi) cos(theta)      (r the slant range along z_b [m])

that is, the height above the return point the beam's range implies, as an altimeter on
a pitching vehicle is read. Nothing within `AltimeterConfig.range_m` reads `range_m`.

Noise follows `SensorConfig.noise` (`auv3d.sensors.navigation`): 0 exact, bit for bit and
nothing drawn; at noise k the range gets white noise of k (sigma_m + sigma_frac r) on a
return, and a ping is lost (the last reading is held) with probability k dropout. Values at
noise 1 are those of a 500 kHz echo-sounder altimeter (Tritech PA500 / Imagenex class:
~1 cm resolution, ~0.25 % of range). The draws are counter-based (`auv3d.sensors.counter_rng`):
step k's are numbers 2k (the ping lost) and 2k + 1 (the range noise) of the episode's key
`AltimeterArrays.keys[n]`, which the env draws from its own generator at each reset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from auv3d.sensors.counter_rng import normal, uniform
from auv3d.world.obstacles import cast_rays

__all__ = ["AltimeterArrays", "AltimeterConfig", "altimeter_one"]
DOWN_B = np.array([[[0.0, 0.0, 1.0]]])  # the beam, body z (down), as a 1 x 1 ray image


@dataclass(frozen=True)
class AltimeterConfig:
    """The downward altimeter (section ``[altimeter]``); its noise scales with
    ``sensors.noise``."""

    range_m: float = 50.0
    """Largest range [m]; no return reads this."""
    sigma_m: float = 0.01
    """Range noise, constant part [m], 1 sigma at noise 1."""
    sigma_frac: float = 0.0025
    """Range noise, proportional part [-] of the range, at noise 1."""
    dropout: float = 0.01
    """Probability of a lost ping at noise 1 (the last reading is held)."""

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"altimeter.{name} must be a finite number >= 0, got {value!r}")
        if self.range_m <= 0:
            raise ValueError(f"altimeter.range_m must be > 0 m, got {self.range_m}")
        if self.dropout > 0.5:
            raise ValueError(f"altimeter.dropout must be <= 0.5, got {self.dropout}")


class AltimeterArrays(NamedTuple):
    """Per-env altimeter readings and the noise streams' keys."""

    rays: np.ndarray  # (1, 1, 3) the beam in {b}
    dist: np.ndarray  # (N, 1, 1) true slant ranges [m]
    altitude: np.ndarray  # (N,) measured altitude [m]
    keys: np.ndarray  # (N,) uint64: the episode's noise stream (`counter_rng`)

    @staticmethod
    def empty(num_envs: int, range_m: float) -> AltimeterArrays:
        return AltimeterArrays(DOWN_B.copy(), np.full((num_envs, 1, 1), range_m),
                               np.full(num_envs, range_m),
                               np.zeros(num_envs, dtype=np.uint64))  # fmt: skip


@njit(cache=True)
def altimeter_one(n, ob, p_n, attitude, al, range_m, s0, frac, drop, noisy, step):
    """Altimeter of vehicle n at p_n (3,) [m], attitude (3,) [rad] into al.altitude[n], in m:
    the beam's range from `cast_rays`, with noise when `noisy` (s0 [m], frac [-], drop [-]
    already scaled by the noise level), step `step`'s draws of its stream."""
    cast_rays(ob, n, p_n, attitude, al.rays, range_m, al.dist[n])
    r = al.dist[n, 0, 0]
    if noisy:
        key = al.keys[n]
        if step > 0 and uniform(key, 2 * step) < drop:
            return  # lost ping: hold the last reading
        if r < range_m:
            r = min(max(r + (s0 + frac * r) * normal(key, 2 * step + 1), 0.0), range_m)
    if r >= range_m:
        al.altitude[n] = range_m
    else:
        al.altitude[n] = r * math.cos(attitude[0]) * math.cos(attitude[1])
