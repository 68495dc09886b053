"""Domain randomisation: per-episode scale factors on the vehicle model (off by default).

Each episode draws, uniformly within its configured bounds, one factor per group:

    column  group                                         applied to
    0       inertia: rigid-body and added mass            M and C(nu) (M^-1 / s)
    1       hydrodynamic damping and lift                 D(nu)
    2       fin effectiveness                             Y_uudr, Z_uuds, M_uuds, N_uudr
    3       thrust                                        thrust_max

(`dynamics.derivative_scaled`, `simulator.vehicle_step`). Weight and buoyancy are not scaled:
the factor models uncertainty in the hydrodynamic and inertial identification, not a lighter
vehicle. Bounds (1, 1) for every group, the default, draw nothing and leave the nominal vehicle
bit for bit. `current_all_levels` gives every level (beginner, intermediate, ...) the expert
level's Gauss-Markov current as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["SCALE_GROUPS", "RandomizationConfig"]

SCALE_GROUPS = ("inertia", "damping", "fins", "thrust")


def _bounds(name: str, value) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"randomization.{name} must be [low, high], got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
        raise ValueError(f"randomization.{name} must be [low, high] with 0 < low <= high, "
                         f"got {list(value)!r}")  # fmt: skip
    return lo, hi


@dataclass(frozen=True)
class RandomizationConfig:
    """Per-episode scale factors [-] on the vehicle model, drawn uniformly in [low, high]."""

    inertia: tuple[float, float] = (1.0, 1.0)
    """Scale on rigid-body and added mass and inertia (M, C) [-], e.g. [0.9, 1.1]."""
    damping: tuple[float, float] = (1.0, 1.0)
    """Scale on every hydrodynamic damping and lift coefficient (D) [-]."""
    fins: tuple[float, float] = (1.0, 1.0)
    """Scale on the fin lift coefficients [-]."""
    thrust: tuple[float, float] = (1.0, 1.0)
    """Scale on the maximum propeller thrust [-]."""
    current_all_levels: bool = False
    """Give every level the expert level's current (V_c ~ U(V_min, V_max), random direction,
    Gauss-Markov speed); fixed scenarios (TOML files) keep their own."""

    def __post_init__(self) -> None:
        for name in SCALE_GROUPS:
            object.__setattr__(self, name, _bounds(name, getattr(self, name)))
        if not isinstance(self.current_all_levels, bool):
            raise ValueError("randomization.current_all_levels must be true or false, got "
                             f"{self.current_all_levels!r}")  # fmt: skip

    @property
    def scales_model(self) -> bool:
        """Whether any group is randomised (some bounds differ from (1, 1))."""
        return any(getattr(self, g) != (1.0, 1.0) for g in SCALE_GROUPS)

    def draw(self, rng: np.random.Generator, out: np.ndarray) -> None:
        """One episode's factors into out (4,), columns as SCALE_GROUPS; a group with
        low == high is that number without a draw."""
        for j, g in enumerate(SCALE_GROUPS):
            lo, hi = getattr(self, g)
            out[j] = lo if lo == hi else rng.uniform(lo, hi)
