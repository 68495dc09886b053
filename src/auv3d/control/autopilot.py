"""Classical baseline: LOS guidance with PID course and elevation autopilots.

The same references chi_d, upsilon_d as the agent sees (guidance.py) and the same action
interface: the output is a normalised fin command in [-1, 1]^2 (x fin limit = rudder,
elevator), which goes through the same fin servos. Sign conventions (dynamics.py): a positive
rudder yaws to port and a positive elevator pitches the nose down, hence

    delta_r = -(K_p chi_err + K_i int(chi_err) dt) + K_d r
    delta_s = -(K_p upsilon_err + K_i int(upsilon_err) dt) + K_d q

with the derivative action on the measured yaw / pitch rate (no derivative kick when the
reference jumps). The integrators are frozen while their command saturates (anti-windup).

Gains were tuned by hand on `test_path` and `test_path_current` (see `auv3d demo`): the
proportional gain is as high as the fins allow without a limit cycle through the 0.2 s servo,
the rate feedback damps the yaw/pitch oscillation, and the integral removes the steady
nose-down trim (body-lift moment) and the crab angle in a current.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["AutopilotGains", "LOSAutopilot", "pid_axis"]


@dataclass(frozen=True)
class AutopilotGains:
    """PID gains acting on errors in radians, producing normalised fin commands."""

    K_p_chi: float = 2.0
    """Course-error proportional gain [1/rad]."""
    K_i_chi: float = 0.3
    """Course-error integral gain [1/(rad s)]."""
    K_d_chi: float = 1.0
    """Yaw-rate feedback gain [s/rad]."""
    K_p_ups: float = 2.0
    """Elevation-error proportional gain [1/rad]."""
    K_i_ups: float = 0.3
    """Elevation-error integral gain [1/(rad s)]."""
    K_d_ups: float = 1.0
    """Pitch-rate feedback gain [s/rad]."""

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"AutopilotGains.{name} must be finite and >= 0, got {value!r}")


class LOSAutopilot:
    """PID autopilot for N vehicles; call with the errors and rates, get actions (N, 2)."""

    def __init__(self, num: int = 1, gains: AutopilotGains | None = None, h: float = 0.1):
        self.gains = gains or AutopilotGains()
        self.h = float(h)
        self.int_chi = np.zeros(num)
        self.int_ups = np.zeros(num)

    def reset(self, i: int | slice | np.ndarray = slice(None)) -> None:
        self.int_chi[i] = 0.0
        self.int_ups[i] = 0.0

    def __call__(self, chi_err, ups_err, r, q) -> np.ndarray:
        """Normalised [rudder, elevator] commands in [-1, 1] for errors [rad], rates [rad/s]."""
        g = self.gains
        chi_err, ups_err, r, q = np.broadcast_arrays(
            *(np.asarray(v, dtype=np.float64) for v in (chi_err, ups_err, r, q))
        )
        rudder, elevator = np.empty(chi_err.size), np.empty(chi_err.size)
        _pid_batch(chi_err.ravel(), r.ravel(), self.int_chi, g.K_p_chi, g.K_i_chi, g.K_d_chi,
                   self.h, rudder)  # fmt: skip
        _pid_batch(ups_err.ravel(), q.ravel(), self.int_ups, g.K_p_ups, g.K_i_ups, g.K_d_ups,
                   self.h, elevator)  # fmt: skip
        return np.stack([rudder, elevator], axis=-1).reshape(*chi_err.shape, 2)


@njit(cache=True)
def pid_axis(err, integ, rate, K_p, K_i, K_d, h):
    """One axis of the autopilot: (command clipped to [-1, 1], new integrator) for the error
    [rad], its integral and the measured rate [rad/s] (derivative on the rate, no kick).
    Conditional integration: the integrator moves only while the command is not saturated.
    The env's residual actions (`action.residual_command`) use the same law."""
    cmd = -(K_p * err + K_i * integ) + K_d * rate
    if abs(cmd) < 1.0:
        integ += err * h
    return min(max(cmd, -1.0), 1.0), integ


@njit(cache=True)
def _pid_batch(err, rate, integ, K_p, K_i, K_d, h, out):
    for i in range(err.shape[0]):
        out[i], integ[i] = pid_axis(err[i], integ[i], rate[i], K_p, K_i, K_d, h)
