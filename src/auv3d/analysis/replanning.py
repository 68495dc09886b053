"""The replanner baseline (`auv3d.control.replanner`) flown in a batch of environments.

`ReplannerPolicy` has SB3's `predict` signature, so `evaluate` flies it like any policy; it
reads what the vehicle itself has from the environment it is bound to (`bind`, called by
`evaluate` once per batch): the navigation's pose and velocity (`AUVBatch.arrays.meas`, the
truth at noise 0), the sonar's ray distances (`AUVBatch.dist`) and the body-frame ray
directions, the path and the last waypoint. It never reads the obstacle list.

The map gets a scan at each decision after which the sonar has scanned (every
`SonarConfig.update_period_steps` steps); under action repeat (v1) that scan may be up to
`repeat - 1` steps older than the pose it is placed with (at most 0.6 m at 1.5 m/s).

With a `follower` (a learned policy), the replanner is the deliberative layer over it, the
hybrid of the paper's introduction: each new plan becomes the environment's path for that
vehicle (`AUVBatch.reroute`), so the follower's observation (the guidance errors and the
turns ahead), the reward's path terms and the success radius refer to the plan, whose last
point is the goal; the follower alone acts. Over a follower the planner leaves the path only
for a way out that first leads back (`control.replanner.HYBRID`): a learned agent avoids
single obstacles itself. `auv3d evaluate POLICY --replan` flies it.
"""

from __future__ import annotations

import numpy as np

from auv3d.analysis.layered import OverFollower, follower_name
from auv3d.control.autopilot import AutopilotGains
from auv3d.control.replanner import HYBRID, Replanner, ReplannerConfig

__all__ = ["ReplannerPolicy", "hybrid_name"]


def hybrid_name(name: str) -> str:
    """What a controller named `name` is called when it flies under the replanner."""
    return f"{name} + replanner"


class ReplannerPolicy(OverFollower):
    """One `Replanner` per environment of the bound batch; actions (N, 2) float32, from its
    LOS + PID autopilot, or from `follower` (a policy with SB3's `predict`) on the plan
    (then `cfg` defaults to `HYBRID`)."""

    def __init__(self, cfg: ReplannerConfig | None = None,
                 gains: AutopilotGains | None = None, follower=None) -> None:  # fmt: skip
        self.cfg = cfg or (ReplannerConfig() if follower is None else HYBRID)
        self.gains = gains
        self.follower = follower
        self.core = None
        self.planners: list[Replanner] = []

    @property
    def path(self) -> str:
        """What `controller_meta` names it: ``replanner``, or ``<follower> + replanner``."""
        if self.follower is None:
            return "replanner"
        return hybrid_name(follower_name(self.follower))

    def bind(self, core) -> None:
        """Fly the environments of `core` (an `AUVBatch`, its episodes just reset)."""
        self.core = core
        c = core.config
        self.planners = [Replanner(self.cfg, self.gains, c.h, c.lookahead)
                         for _ in range(core.num_envs)]  # fmt: skip
        self._scans = np.full(core.num_envs, -1, dtype=np.int64)

    @property
    def replans(self) -> list[int]:
        return [p.replans for p in self.planners]

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        core = self.core
        if core is None:
            raise ValueError("the replanner reads the sonar and navigation: bind it to an "
                             "environment batch first (ReplannerPolicy.bind)")  # fmt: skip
        N = core.num_envs
        obs = np.atleast_2d(np.asarray(obs))
        if obs.shape[0] != N:
            raise ValueError(f"observation batch of {obs.shape[0]}, bound to {N} environments")
        start = np.zeros(N, bool) if episode_start is None else np.asarray(episode_start, bool)
        meas, period = core.arrays.meas, core.config.sonar.update_period_steps
        rays, range_m = core.rays, core.config.sonar.range_m
        out = np.zeros((N, 2), dtype=np.float32)
        rerouted = []
        for i in range(N):
            if core.arrays.reason[i] != 0:  # the episode has ended: nothing to plan
                continue
            pl, m = self.planners[i], meas[i]
            if start[i] or pl.grid is None:
                pl.reset(core.sim.paths.paths[i], m[:3])
                self._scans[i] = -1
            scan = int(core.steps[i]) // period
            if scan > self._scans[i]:
                self._scans[i] = scan
                if pl.scan(m[:6], core.dist[i], rays, range_m) and self.follower is not None:
                    core.reroute(i, pl.plan)
                    rerouted.append(i)
            if self.follower is None:
                out[i] = pl.act(m[:6], m[6:12], m[12:15])
        if self.follower is None:
            return out, None
        if rerouted:  # those observations now refer to the new plan
            obs = obs.copy()
            obs[rerouted] = core.obs[rerouted]
        return self.follower.predict(obs, state, episode_start, deterministic)
