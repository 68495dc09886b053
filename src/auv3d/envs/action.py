"""The action interface: what the agent's two numbers mean.

v0 (the paper): the action is the commanded [rudder, elevator] as fractions of the fin limit,
one per step of h = 0.1 s.

v1 may hold each action for `repeat` steps (action repeat; the rewards of those steps are
summed), so that the agent decides less often and the discount reaches further in time.

v1 may instead make the action a *residual* on the LOS + PID autopilot (`autopilot.py`):

    command = clip(autopilot(chi_err, upsilon_err, r, q) + residual_scale * action, -1, 1)

The autopilot holds the path on its own (0.05 m mean error on test_path), so the agent only has
to learn when and how far to leave it; with residual_scale = 2 it can still command any fin
angle. The autopilot's integrators are part of the env state, reset with each episode, and
integrate only while the autopilot's own command is not saturated (as `LOSAutopilot`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from numba import njit

from auv3d.control.autopilot import AutopilotGains, pid_axis

__all__ = ["ActionConfig", "residual_command"]


@dataclass(frozen=True)
class ActionConfig:
    """How actions become fin commands."""

    residual: bool = False
    """v1: the action is added to the LOS + PID autopilot's command (False in v0)."""
    residual_scale: float = 2.0
    """Action scale of the residual (command units per unit of action)."""
    gains: AutopilotGains = field(default_factory=AutopilotGains)
    """Gains of the autopilot under the residual."""
    repeat: int = 1
    """v1: each action is held for this many steps of h (rewards summed); 1 in v0."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.residual_scale) and self.residual_scale > 0):
            raise ValueError(f"residual_scale must be > 0, got {self.residual_scale}")
        if (
            isinstance(self.repeat, bool)
            or not isinstance(self.repeat, int)
            or not (1 <= self.repeat <= 100)
        ):
            raise ValueError(f"repeat must be an integer in [1, 100], got {self.repeat!r}")

    def gain_array(self):
        import numpy as np

        g = self.gains
        return np.array([g.K_p_chi, g.K_i_chi, g.K_d_chi, g.K_p_ups, g.K_i_ups, g.K_d_ups])


@njit(cache=True)
def residual_command(n, action, chi_err, ups_err, r, q, integ, gains, scale, h):
    """Fin command fractions (rudder, elevator) of vehicle n: the autopilot's PID
    (`autopilot.pid_axis`) on the course / elevation errors [rad] and yaw / pitch rates
    [rad/s] plus scale * action[n]; integ[n] (2,) holds the integrators (updated in place)."""
    ap_r, integ[n, 0] = pid_axis(chi_err, integ[n, 0], r, gains[0], gains[1], gains[2], h)
    ap_s, integ[n, 1] = pid_axis(ups_err, integ[n, 1], q, gains[3], gains[4], gains[5], h)
    cmd_r = min(max(ap_r + scale * action[n, 0], -1.0), 1.0)
    cmd_s = min(max(ap_s + scale * action[n, 1], -1.0), 1.0)
    return cmd_r, cmd_s
