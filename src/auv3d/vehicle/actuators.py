"""Actuators: fin servos (first-order low-pass) and the PI surge-speed controller.

Model §1. The agent (or autopilot) commands rudder and elevator; thrust is not learned but set by
a PI controller holding the cruise speed, as in the paper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from numba import njit

__all__ = ["SpeedController", "fin_filter_gain", "fin_lowpass", "speed_pi"]


def fin_filter_gain(h: float, T_f: float) -> float:
    """Discrete low-pass gain a = h / (T_f + h) (Haugen 2008; paper eq. (lowpass))."""
    return h / (T_f + h)


@njit(cache=True)
def fin_lowpass(delta_prev: float, delta_cmd: float, a: float, delta_max: float) -> float:
    """Fin angle after one step: delta_t = (1 - a) delta_{t-1} + a clip(delta_cmd) [rad]."""
    cmd = min(max(delta_cmd, -delta_max), delta_max)
    return (1.0 - a) * delta_prev + a * cmd


@dataclass(frozen=True)
class SpeedController:
    """PI surge-speed controller with anti-windup (model §1; defaults are the original's)."""

    u_d: float = 1.5
    """Cruise (desired relative surge) speed [m/s]."""
    K_p: float = 2.0
    """Proportional gain [-] on the normalised error."""
    K_i: float = 1.5
    """Integral gain [1/s] on the normalised error."""
    error_scale: float = 2.0
    """The error is e = clip((u_d - u) / error_scale, -1, 1) [m/s]."""

    def __post_init__(self) -> None:
        for name in ("u_d", "K_p", "K_i", "error_scale"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"SpeedController.{name} must be a finite number, got {value!r}")
        if self.u_d <= 0 or self.error_scale <= 0 or self.K_p < 0 or self.K_i < 0:
            raise ValueError("SpeedController: u_d, error_scale > 0 and K_p, K_i >= 0 required")


@njit(cache=True)
def speed_pi(u: float, integral: float, u_d: float, K_p: float, K_i: float, error_scale: float,
             h: float):  # fmt: skip
    """PI speed control. Returns (thrust fraction in [0, 1], new integral state).

    e = clip((u_d - u) / error_scale, -1, 1); out = K_p e + K_i int(e) dt; the integrator is
    frozen while |out| >= 1 (conditional-integration anti-windup); thrust = clip(out, 0, 1)."""
    e = min(max((u_d - u) / error_scale, -1.0), 1.0)
    out = K_p * e + K_i * integral
    if abs(out) < 1.0:
        integral += e * h
    return min(max(out, 0.0), 1.0), integral
