"""Ocean current: Gauss-Markov speed with a direction fixed per episode (model §2).

    V_c_dot = -mu V_c + w,     v_c^n = V_c [cos a cos b, sin b, sin a cos b]   (Fossen 2011 §8.3)

with a = alpha_c (angle of attack), b = beta_c (sideslip). White noise w of intensity sigma is
integrated with Euler-Maruyama, V_{k+1} = V_k + h (-mu V_k) + sigma sqrt(h) xi_k, xi_k ~ N(0, 1),
so the process statistics do not depend on the step (the original drew w without sqrt(h),
model §10.6). The speed is kept inside [V_min, V_max] by clipping. Noise is drawn by the caller
from its seeded `numpy.random.Generator` and passed in; compiled code draws nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["MAX_CURRENT_SPEED", "CurrentParams", "current_velocity_ned", "gauss_markov_step",
           "GaussMarkovCurrent"]  # fmt: skip

MAX_CURRENT_SPEED = 3.0
"""[m/s] Fastest current accepted anywhere (twice the vehicle's 1.5 m/s cruise, above any
current it could make headway in). Collisions are checked at every step's position, which is
sound because this bounds the distance covered in a step: see `EnvConfig`'s check of
`episode.safety_radius` against `h` (docs/scenarios.md, "Bounds")."""
MAX_MU = 10.0
"""[1/s] Largest Gauss-Markov rate mu (a 0.1 s time constant; faster is white noise)."""
MAX_SIGMA = 10.0
"""[m/s per sqrt(s)] Largest Gauss-Markov noise intensity (the speed is clipped anyway)."""


@dataclass(frozen=True)
class CurrentParams:
    """Parameters of the current model. Defaults are the expert scenario's *(orig)*."""

    mu: float = 0.2
    """Gauss-Markov time constant inverse [1/s]."""
    V_min: float = 0.5
    """Lower speed limit [m/s]."""
    V_max: float = 1.0
    """Upper speed limit [m/s]."""
    sigma: float = 0.1
    """White-noise intensity [m/s per sqrt(s)] (not given by the paper; our choice)."""

    def __post_init__(self) -> None:
        for name in ("mu", "V_min", "V_max", "sigma"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"CurrentParams.{name} must be finite and >= 0, got {value!r}")
        if self.V_min > self.V_max:
            raise ValueError(f"CurrentParams.V_min ({self.V_min}) > V_max ({self.V_max})")
        for name, top in (("V_max", MAX_CURRENT_SPEED), ("mu", MAX_MU), ("sigma", MAX_SIGMA)):
            if getattr(self, name) > top:
                raise ValueError(f"CurrentParams.{name} must be <= {top:g}, got "
                                 f"{getattr(self, name)!r}")  # fmt: skip


@njit(cache=True)
def gauss_markov_step(V: float, xi: float, mu: float, sigma: float, h: float, V_min: float,
                      V_max: float) -> float:  # fmt: skip
    """Next current speed [m/s] given a standard-normal draw xi."""
    V = V - h * mu * V + sigma * math.sqrt(h) * xi
    return min(max(V, V_min), V_max)


def current_velocity_ned(V: float, alpha: float, beta: float) -> np.ndarray:
    """v_c^n [m/s] (3,) for speed V and direction angles alpha, beta [rad] (paper eq. 6)."""
    return V * np.array(
        [math.cos(alpha) * math.cos(beta), math.sin(beta), math.sin(alpha) * math.cos(beta)]
    )


class GaussMarkovCurrent:
    """One current realisation: speed V evolving by `gauss_markov_step`, fixed direction.

    A constant current is the case sigma = mu = 0 with V_min <= V <= V_max."""

    def __init__(self, V0: float, alpha: float, beta: float, params: CurrentParams | None = None):
        self.params = params or CurrentParams()
        self.V = float(V0)
        self.alpha = float(alpha)
        self.beta = float(beta)

    @classmethod
    def constant(cls, V: float, alpha: float, beta: float) -> GaussMarkovCurrent:
        return cls(V, alpha, beta, CurrentParams(mu=0.0, V_min=V, V_max=V, sigma=0.0))

    @classmethod
    def random(cls, rng: np.random.Generator, params: CurrentParams | None = None):
        """Expert-scenario draw: V0 ~ U(V_min, V_max), alpha ~ U(-pi, pi), beta ~ U(-pi/4, pi/4)."""
        p = params or CurrentParams()
        return cls(rng.uniform(p.V_min, p.V_max), rng.uniform(-np.pi, np.pi),
                   rng.uniform(-np.pi / 4, np.pi / 4), p)  # fmt: skip

    def velocity_ned(self) -> np.ndarray:
        return current_velocity_ned(self.V, self.alpha, self.beta)

    def step(self, h: float, rng: np.random.Generator) -> None:
        p = self.params
        xi = rng.standard_normal() if p.sigma > 0 else 0.0
        self.V = gauss_markov_step(self.V, xi, p.mu, p.sigma, h, p.V_min, p.V_max)
