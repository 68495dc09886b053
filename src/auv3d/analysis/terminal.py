"""Terminal guidance: the LOS + PID autopilot flies the last metres to the goal (issue 22).

Success asks for the vehicle within 1 m of the last waypoint, and with realistic navigation
(sensor noise 1) the estimate it steers on jumps at each USBL fix, every 5 s. The learned
agents re-converge on the estimated path less tightly than the autopilot does: on 100
validation episodes at noise 1 with nothing in the way (beginner) the v1 λ_r = 0.5 agent
(seed 0) reaches the goal in 79 %, the autopilot in 85 %, and a controller that would fly its
estimate exactly along the path in 87 % (experiments/README.md, "Terminal guidance"). The
autopilot cannot avoid anything; the agent can.

`TerminalPolicy(follower)` composes them: at each decision the follower (a learned policy, or
the replanner hybrid) acts, except where the observed distance to the end of the path is below
`TerminalConfig.distance_m` (40 m) and no cell of the observed sonar image is closer than
`TerminalConfig.closeness` (0.8: nothing within 5 m of the 25 m sonar); there the autopilot's
command replaces the follower's, and the follower takes back over as soon as something comes
that close. Both were chosen on validation episodes (experiments/README.md). Both controllers
read the observation the follower reads (the estimate under sensor noise), nothing else. A
policy with residual actions (`action.residual`) is handed over by a zero residual, which
leaves the environment's own autopilot command. The autopilot's integrators run at every
decision, so it takes over settled. `auv3d evaluate POLICY --terminal` flies it.

Its limit: the gate sees distance, not closing speed. A mover coming head-on inside the last
40 m (the `head_on` test) is handed back to the agent 2 s before contact, too late; every
shipped seed collides there under terminal guidance (experiments/seabed.md). Over the seabed,
where the agents alone pass several metres above the goal, it brings them down onto it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auv3d.analysis.layered import OverFollower, follower_name

__all__ = ["TERMINAL", "TerminalConfig", "TerminalPolicy", "terminal_name"]


def terminal_name(name: str) -> str:
    """What a controller named `name` is called when the autopilot flies its last metres."""
    return f"{name} + terminal"


@dataclass(frozen=True)
class TerminalConfig:
    """When the autopilot takes over (module docstring)."""

    distance_m: float = 40.0
    """The hand-over distance: the observed distance to the end of the path below this [m]
    (below the observation's `distance_scale`, where that distance saturates)."""
    closeness: float = 0.8
    """...and every observed sonar cell's closeness below this (1 - d / range: 0.8 is nothing
    within 5 m of the 25 m sonar)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.distance_m) and self.distance_m > 0):
            raise ValueError(f"terminal distance_m must be finite and > 0, got {self.distance_m}")
        if not (math.isfinite(self.closeness) and 0 < self.closeness <= 1):
            raise ValueError(f"terminal closeness must be in (0, 1], got {self.closeness}")


TERMINAL = TerminalConfig()


class TerminalPolicy(OverFollower):
    """`follower` (SB3's `predict`, an `env_config` and `meta["obs_names"]`, as a loaded
    policy has) with the autopilot over its last metres; actions (N, 2) float32."""

    def __init__(self, follower, cfg: TerminalConfig | None = None) -> None:
        from auv3d.analysis.evaluate import AutopilotPolicy
        from auv3d.control.autopilot import LOSAutopilot

        env = getattr(follower, "env_config", None)
        # one frame's names: a frame-stacking policy is handed the environment's observation
        names = list(getattr(follower, "frame_names", None)
                     or getattr(follower, "meta", {}).get("obs_names", ()))  # fmt: skip
        if env is None or "distance_to_end" not in names:
            raise ValueError("terminal guidance needs a policy that observes the distance to "
                             "the end of the path (v1: observation.distance_to_end)")  # fmt: skip
        self.follower, self.cfg = follower, cfg or TERMINAL
        self._dist = names.index("distance_to_end")
        self._scale = env.observation.distance_scale
        if self.cfg.distance_m >= self._scale:
            raise ValueError(f"terminal distance_m = {self.cfg.distance_m:g} m: the policy's "
                             f"observed distance to the end saturates at {self._scale:g} m "
                             "(observation.distance_scale); use less")  # fmt: skip
        self._sonar = np.array([k for k, n in enumerate(names) if n.startswith("sonar_")])
        self._residual = env.action.residual
        ap = AutopilotPolicy().for_env(env)
        # it acts once per decision: its integrators step over the held action's duration
        ap.autopilot = LOSAutopilot(1, ap.autopilot.gains, env.h * env.action.repeat)
        self.autopilot = ap

    @property
    def path(self) -> str:
        """What `controller_meta` names it: ``<follower> + terminal``."""
        return terminal_name(follower_name(self.follower))

    def bind(self, core) -> None:
        """Bind the follower, if it reads the environment (the replanner hybrid)."""
        if hasattr(self.follower, "bind"):
            self.follower.bind(core)

    def handed_over(self, obs) -> np.ndarray:
        """(N,) bool: where the autopilot acts on these observations."""
        obs = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        near = obs[:, self._dist] * self._scale < self.cfg.distance_m
        clear = obs[:, self._sonar].max(axis=1) < self.cfg.closeness if self._sonar.size else True
        return near & clear

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        action, state = self.follower.predict(obs, state, episode_start, deterministic)
        auto, _ = self.autopilot.predict(obs, None, episode_start)  # always: it stays settled
        take = self.handed_over(obs)
        out = np.array(action, dtype=np.float32, copy=True)
        flat = np.atleast_2d(out)  # a view: a single observation's action is written through
        flat[take] = 0.0 if self._residual else np.atleast_2d(auto)[take]
        return out, state
