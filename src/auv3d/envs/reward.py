"""Per-step reward (model §5; paper eqs. reward_pf, reward_colav and the full reward).

    r = lambda r_pf + (1 - lambda) r_oa + c_phi phi^2 + c_p p^2 + c_dr dr^2 + c_ds ds^2
    r_pf = c_chi (chi_err / pi)^2 + c_ups (ups_err / pi)^2
    r_oa = - sum_ij beta_ij / (gamma_c max((1 - c_ij)^2, eps_c)) / sum_ij beta_ij

beta_ij is the sonar sector weight (largest straight ahead, `sonar.sector_weights`), c_ij the
closeness of ray (i, j). Fin angles enter as fractions of their limit (delta / delta_max), as
the action does; roll [rad] and roll rate [rad/s] enter raw. Every term is reported by name;
the reward is their sum. The last term, ``terminal``, is the collision penalty of
`EpisodeConfig` (also paid when a vehicle diverges numerically).

Two terms are zero in the paper's task (v0) and belong to `PathColav3d-v1`:

    cross_track = lambda c_track (1 - exp(-|eps| / sigma)),   |eps| = sqrt(e^2 + h^2)
    arrival     = success_bonus at success, c_miss * (distance to the last waypoint [m]) when
                  the path ends without success

The cross-track term is sharp at zero (slope c_track / sigma per metre), where the paper's
(chi_err / pi)^2 is flat, and saturates far from the path, so an avoidance manoeuvre costs at
most c_track per step (after Meyer et al. 2020's exp(-gamma |e|) in gym-auv).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

from auv3d.sensors.sonar import closeness_kernel

__all__ = [
    "REWARD_TERMS",
    "RewardConfig",
    "cross_track_reward",
    "obstacle_reward",
    "reward_terms_one",
]

REWARD_TERMS = ("path_following", "obstacle_avoidance", "roll", "roll_rate", "rudder",
                "elevator", "cross_track", "arrival", "terminal")  # fmt: skip
CROSS_TRACK, ARRIVAL, TERMINAL = 6, 7, 8  # columns of the terms array


@dataclass(frozen=True)
class RewardConfig:
    """Reward weights (defaults: the original's; all penalty weights are <= 0)."""

    lambda_r: float = 0.5
    """Trade-off lambda_r in [0, 1]: 1 = pure path following, 0 = pure avoidance."""
    c_chi: float = -1.0
    """Course-error weight."""
    c_upsilon: float = -1.0
    """Elevation-error weight."""
    c_phi: float = -1.0
    """Roll weight [1/rad^2]."""
    c_p: float = -1.0
    """Roll-rate weight [s^2/rad^2]."""
    c_delta_r: float = -0.1
    """Rudder-use weight (on delta_r / delta_max)."""
    c_delta_s: float = -0.1
    """Elevator-use weight (on delta_s / delta_max)."""
    gamma_c: float = 12.5
    """Obstacle-closeness scale gamma_c (d_max / 2)."""
    eps_c: float = 0.05
    """Floor of (1 - c)^2 that removes the singularity at closeness 1."""
    eps_oa: float = 0.05
    """Sector-weight offset that still penalises obstacles at the image edge."""
    c_track: float = 0.0
    """v1: weight of the cross-track term 1 - exp(-|eps| / track_sigma) (0 in v0)."""
    track_sigma: float = 1.0
    """v1: length scale of the cross-track term [m]."""
    success_bonus: float = 0.0
    """v1: reward at success (0 in v0)."""
    c_miss: float = 0.0
    """v1: reward per metre of final distance to the last waypoint when the path ends
    without success (<= 0; 0 in v0)."""
    lambda_r_range: tuple[float, ...] = ()
    """v1: empty (lambda_r fixed), or [low, high]: lambda_r drawn per episode, U(low, high),
    from the env's generator (a lambda-conditioned policy observes it)."""
    path_on_estimate: bool = False
    """With sensor noise on: the path-following terms (course and elevation errors, v1's
    cross-track term) read the guidance errors of the navigation estimate, which the agent
    observes, instead of the truth's. Everything else (obstacles, roll, fins, arrival) and the
    episode rules keep the truth. No effect under exact sensing (docs/decisions.md)."""
    oa_floor_removed: bool = False
    """v1, with seabed removal on (`sensors.sonar_floor_m` > 0): the obstacle term reads the
    true scan after the vehicle's own seabed removal (`sonar_noise.floor_filter`, with the
    altimeter's reading), so the flat floor that the path is commanded above costs nothing;
    what stands up from it, or lies less than `sensors.sonar_floor_clear_m` below the vehicle,
    still costs, and touching the seabed is still a collision. No effect without seabed
    removal (experiments/seabed.md, "The avoidance reward over the seabed")."""

    def __post_init__(self) -> None:
        for name in ("path_on_estimate", "oa_floor_removed"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"{name} must be true or false, got {getattr(self, name)!r}")
        for name, value in self.__dict__.items():
            if name in ("lambda_r_range", "path_on_estimate", "oa_floor_removed"):
                continue
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite number, got {value!r}")
        lr = self.lambda_r_range
        if lr and not (len(lr) == 2 and all(math.isfinite(v) for v in lr)
                       and 0.0 <= lr[0] <= lr[1] <= 1.0):  # fmt: skip
            raise ValueError(f"lambda_r_range must be [] or [low, high] in [0, 1], got {list(lr)}")
        if self.c_track > 0 or self.c_miss > 0:
            raise ValueError("c_track and c_miss must be <= 0 (penalties)")
        if not self.track_sigma > 0 or self.success_bonus < 0:
            raise ValueError("track_sigma > 0 and success_bonus >= 0 required")
        if not 0.0 <= self.lambda_r <= 1.0:
            raise ValueError(f"lambda_r must be in [0, 1], got {self.lambda_r}")
        for name in ("c_chi", "c_upsilon", "c_phi", "c_p", "c_delta_r", "c_delta_s"):
            if getattr(self, name) > 0:
                raise ValueError(f"{name} must be <= 0 (a penalty), got {getattr(self, name)}")
        if self.gamma_c <= 0 or self.eps_c <= 0 or self.eps_oa < 0:
            raise ValueError("gamma_c > 0, eps_c > 0 and eps_oa >= 0 required")


@njit(cache=True)
def obstacle_reward(dist, beta, beta_sum, range_m, gamma_c, eps_c):
    """r_oa (paper eq. reward_colav) from one sonar image of distances dist (R, C) [m]."""
    acc = 0.0
    for i in range(beta.shape[0]):
        for j in range(beta.shape[1]):
            c = closeness_kernel(dist[i, j], range_m)
            acc += beta[i, j] / (gamma_c * max((1.0 - c) ** 2, eps_c))
    return -acc / beta_sum


@njit(cache=True)
def reward_terms_one(n, lambda_r, c_chi, c_ups, c_phi, c_p, c_dr, c_ds, chi_err, ups_err, r_oa,
                     phi, p, fin_frac_r, fin_frac_s, terms):  # fmt: skip
    """Write the first six named terms of vehicle n into terms[n, :6] (order REWARD_TERMS)."""
    r_pf = c_chi * (chi_err / math.pi) ** 2 + c_ups * (ups_err / math.pi) ** 2
    terms[n, 0] = lambda_r * r_pf
    terms[n, 1] = (1.0 - lambda_r) * r_oa
    terms[n, 2] = c_phi * phi * phi
    terms[n, 3] = c_p * p * p
    terms[n, 4] = c_dr * fin_frac_r * fin_frac_r
    terms[n, 5] = c_ds * fin_frac_s * fin_frac_s


@njit(cache=True)
def cross_track_reward(lambda_r, c_track, sigma, e, h):
    """v1's cross-track term lambda c_track (1 - exp(-sqrt(e^2 + h^2) / sigma))."""
    return lambda_r * c_track * (1.0 - math.exp(-math.sqrt(e * e + h * h) / sigma))
