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
`TerminalConfig.distance_m` (40 m), no cell of the observed sonar image is closer than
`TerminalConfig.closeness` (0.8: nothing within 5 m of the 25 m sonar), and nothing the sonar
sees is approaching: the nearest return's time to contact, tau = d / closing speed, has not
been below `TerminalConfig.time_to_contact_s` (10 s) over the last
`TerminalConfig.confirm_scans` (2) sonar periods. There the autopilot's command replaces the
follower's, and the follower takes back over as soon as something comes that close or
approaches that fast. Both controllers read the observation the follower reads (the estimate
under sensor noise), nothing else: tau comes from the sonar images of consecutive decisions
(`TerminalPolicy.time_to_contact`: d is the least range over the cells that return in two
scans one sonar period, 1 s, apart, and the closing speed how much nearer that is than the
least range of the earlier scan over the same cells), kept per environment stream and
started anew at `episode_start`. A policy with residual actions (`action.residual`) is handed
over by a zero residual, which leaves the environment's own autopilot command. The autopilot's
integrators run at every decision, so it takes over settled. `auv3d evaluate POLICY
--terminal` flies it.

Why a time to contact: the distance-and-closeness rule alone (40 m, 0.8, chosen on the
open-water levels, experiments/README.md "Terminal guidance") sees distance, not closing
speed. A mover coming head-on inside the last 40 m (the `head_on` test: 0.8 m/s against the
vehicle's ~1.5 m/s) was handed back to the agent 2 s before contact, too late: every seed of
agents/traffic/lambda0.5 collided there, and seed 2 in `crossing_traffic`, where each passes
alone. A wider closeness gate does not do it, because over the seabed the floor fills the
sonar (`terrain`: 2-37 % success, experiments/seabed.md). The seabed the vehicle flies along
stays at about the same range, a still obstacle closes at the vehicle's speed (tau = d / 1.5
m/s: the gate hands it back at about 13-15 m), a head-on mover adds its own (in `head_on` the
gate hands the sphere back at about 17 m, 7 s before contact). The nearest return over the
cells seen in both scans, not each cell's own range, because single cells over the seabed jump
as the vehicle pitches and yaws (a per-cell tau < 6 s in a quarter of the autopilot's
decisions over `terrain`, against 1 % for the nearest return); two periods in a row because
one alone is often a transient at sensor noise.

How it was chosen (experiments/terminal_gate.md has every command, the grid and the test
numbers): on validation episodes (seeds 5000 + i, 100 per level) of
agents/v1/lambda0.5/seeds/seed{0,1,2} and agents/traffic/lambda0.5/seeds/seed{0,1,2},
keeping success on `terrain` (setting 0) and `expert` (setting 1) within ~2 points of the
40:0.8 rule and collisions as they were, with the
fixed traffic tests (`head_on`, `crossing_traffic`, `turning_traffic`: test scenes, used as the
design target) passed wherever the agent alone passes them. Single-period gates pass the
tests from tau = 6 s up (crossing_traffic seed 2 fails at 5 s, head_on at 4 s) but, at 6-12 s,
cost 4-12 points of mean success on `terrain` at setting 1 for the v1 seeds and 7-15 for the
traffic seeds; two periods in a row pass them from 8 s up (6 s fails crossing_traffic seed 2),
at 8 and 10 s within 2.3 points of 40:0.8 there (12 s: 3-4 points below). 10 s, chosen:
validation `terrain` 100/100/100 % (v1) and 100/100/100 % (traffic seeds), 40:0.8: 100 and
100/100/99; `expert` at setting 1 86/83/88 % and 85/84/88 %, the same as 40:0.8; `terrain`
at setting 1 64/63/69 % (40:0.8: 63/66/70) and 60/63/60 % (59/62/59). A hold (`hold_s`,
the agent keeping control some seconds after an approach) was not needed for the tests and
cost `terrain` success (at 2 s: 75-88 % for the traffic seeds), so it is off.

Test episodes (seeds 1000 + i) of the traffic seeds: `head_on` and `crossing_traffic` passed
by every seed (40:0.8: 0 of 3 and 2 of 3), `turning_traffic` 2 of 3 (seed 0 collides alone
too, before the last 40 m), `terrain` 98/97/99 % (40:0.8: 99/98/100), `traffic` 95/98/98 %
with 5/2/2 % collisions (the same as alone and under 40:0.8), `terrain_following`, `canyon`,
`seamount` passed. The v1 seeds on `expert`: the same as 40:0.8 at settings 0, 1, 2 and
stress30. Its limits: a mover that crosses slowly enough to close at under d / 10 s is still
handed back only at 5 m; the nearest return stands for the whole image, so a mover behind a
nearer still thing (the seabed) is not timed until it is the nearest; over the seabed at sensor
noise it still hands back now and then (validation `terrain` at setting 1: the v1 seeds 1
point below 40:0.8 on average, seed 1 3 points; the traffic seeds 1 point above).

Re-capture from far off the path (`TerminalConfig.max_elevation_deg`, off): with the
environment's 3 m lookahead the LOS elevation reference asks for a 69 degree dive 8 m above
the path, and an agent handed over that high in a canyon overshot into the floor. Limiting
the correction, recomputed from the observed e and h, took away every such collision on
validation but cost the traffic encounters 2-4 points of success (a slower re-capture
arrives too late after giving way), so by the rule written before the run it stays off
(experiments/seabed.md, "Re-capture from above the path under terminal guidance").

Clutter (`RULES["persistent"]`, `TerminalConfig.closeness_scans`): under sensor noise the
sonar has spurious returns at uniform ranges (`SensorConfig.sonar_clutter`, 0.5 % of the rays
at noise 1, 1 % at noise 2: about one and two a scan), of which one in five falls within the
5 m gate, so at setting 2 about one scan in three hands the vehicle back to the agent, which
dodges what is not there. A spurious return lights one ray of one scan; a thing that is there
stays. The ``persistent`` rule counts a cell as close only where it was in two scans in a
row. On validation episodes (experiments/terminal_clutter.md) it raised the v1 seeds' success
on `expert` from 38.7 to 41.5 % at setting 2 and from 72.3 to 74.3 % at stress30 (200
episodes a seed), and on `terrain` at setting 1 from 64 to 87 %, without a collision more on
the still levels; but among crossing traffic (`traffic_encounters`) the traffic seeds
collided in 28.3 % instead of 25.0 %, and the seabed seeds in 8.0 instead of 4.7 % (100
episodes a seed): the autopilot, which ignores a mover until it closes fast or comes within
5 m, then flies more of the last 40 m that clutter used to hand the agent. That failed the
rule written before the run, so the default stays; ``persistent`` is the rule to fly where
the sensors are noisy and nothing moves (`auv3d evaluate POLICY --terminal persistent`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auv3d.analysis.layered import OverFollower, follower_name
from auv3d.envs.stacking import FrameStack

__all__ = ["RULES", "TERMINAL", "TerminalConfig", "TerminalPolicy", "can_fly", "terminal_name",
           "terminal_rule"]  # fmt: skip


def terminal_name(name: str, rule: str = "default") -> str:
    """What a controller named `name` is called when the autopilot flies its last metres
    under the named rule (`RULES`)."""
    return f"{name} + terminal" + ("" if rule == "default" else f" ({rule})")


@dataclass(frozen=True)
class TerminalConfig:
    """When the autopilot takes over (module docstring)."""

    distance_m: float = 40.0
    """The hand-over distance: the observed distance to the end of the path below this [m]
    (below the observation's `distance_scale`, where that distance saturates)."""
    closeness: float = 0.8
    """...and every observed sonar cell's closeness below this (1 - d / range: 0.8 is nothing
    within 5 m of the 25 m sonar)..."""
    closeness_scans: int = 1
    """...where a cell counts as that close only if it was in each of the last this many
    sonar scans, one sonar period apart (1: the latest scan alone). A spurious return
    (`SensorConfig.sonar_clutter`) lights one ray of one scan, so a gate of 2 lets it pass;
    a thing that is there stays (module docstring, "Clutter")."""
    time_to_contact_s: float = 10.0
    """...and the nearest sonar return's time to contact tau = d / (-dd/dt) not below this [s]
    (`TerminalPolicy.time_to_contact`: d is the least range over the cells that return in two
    scans one sonar period apart; 0: no such gate, the distance-and-closeness rule alone)."""
    confirm_scans: int = 2
    """The time to contact counts as below `time_to_contact_s` where it was below it over
    this many consecutive sonar periods (2: the latest scan against the one before, and that
    one against the one before it; 1: the latest period alone)."""
    hold_s: float = 0.0
    """Hysteresis: after such an approach the agent keeps control until none has been seen
    for this long [s] (0: none; measured worse over the seabed, module docstring)."""
    max_elevation_deg: float = 0.0
    """Re-capture from off the path: the autopilot's LOS elevation correction
    atan(h / sqrt(e^2 + Delta^2)) (`auv3d.sim.guidance`, Delta the environment's 3 m
    lookahead) is limited to this angle [deg], with e, h the observed track errors (0: not
    limited, the default; module docstring)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.distance_m) and self.distance_m > 0):
            raise ValueError(f"terminal distance_m must be finite and > 0, got {self.distance_m}")
        if not (math.isfinite(self.closeness) and 0 < self.closeness <= 1):
            raise ValueError(f"terminal closeness must be in (0, 1], got {self.closeness}")
        for name in ("confirm_scans", "closeness_scans"):
            c = getattr(self, name)
            if isinstance(c, bool) or not isinstance(c, int) or not 1 <= c <= 8:
                raise ValueError(f"terminal {name} must be an integer in [1, 8], got {c!r}")
        m = self.max_elevation_deg
        if isinstance(m, bool) or not isinstance(m, (int, float)) or not 0 <= m < 90:
            raise ValueError(f"terminal max_elevation_deg must be in [0, 90) [deg], got {m!r}")
        for name in ("time_to_contact_s", "hold_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v >= 0):  # fmt: skip
                raise ValueError(f"terminal {name} must be a finite number >= 0 [s], got {v!r}")


TERMINAL = TerminalConfig()

RULES = {"default": TERMINAL, "persistent": TerminalConfig(closeness_scans=2)}
"""The named hand-over rules. ``persistent``: the default with a close sonar cell counted only
where it returns in two scans in a row, so that clutter does not hand the last metres back to
the agent; it raises success under sensor noise and costs collisions among crossing traffic
(module docstring, "Clutter")."""


def terminal_rule(name: str) -> TerminalConfig:
    """The `TerminalConfig` of a named rule (`RULES`); an unknown name is a ValueError."""
    if name not in RULES:
        raise ValueError(f"unknown terminal rule {name!r}; choose from {', '.join(RULES)}")
    return RULES[name]


def _frame_names(policy) -> list[str]:
    """One frame's observation names (a frame-stacking policy is handed the environment's
    observation)."""
    return list(getattr(policy, "frame_names", None)
                or (getattr(policy, "meta", None) or {}).get("obs_names", ()))  # fmt: skip


def can_fly(policy) -> bool:
    """Whether terminal guidance can fly over `policy`: it has an environment and observes the
    distance to the end of the path (v1's ``observation.distance_to_end``)."""
    return getattr(policy, "env_config", None) is not None and "distance_to_end" in _frame_names(
        policy
    )


class TerminalPolicy(OverFollower):
    """`follower` (SB3's `predict`, an `env_config` and `meta["obs_names"]`, as a loaded
    policy has) with the autopilot over its last metres; actions (N, 2) float32."""

    def __init__(self, follower, cfg: TerminalConfig | None = None) -> None:
        from auv3d.analysis.evaluate import AutopilotPolicy
        from auv3d.control.autopilot import LOSAutopilot

        env = getattr(follower, "env_config", None)
        names = _frame_names(follower)
        if not can_fly(follower):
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
        self._range = env.sonar.range_m
        self._decision_s = env.h * env.action.repeat
        # the frames compared are one sonar period apart (1 s: two decisions of 0.5 s)
        self._lag = max(1, round(env.sonar.update_period_steps / env.action.repeat))
        self._frames: FrameStack | None = None  # the sonar closeness of the last decisions
        self._hold = np.zeros(0)  # [s] left of the agent's hold after an approach
        self.taken = np.zeros(0, dtype=bool)  # where the autopilot acted at the last decision
        self._recapture = None  # (upsilon_err, e, h) columns where the correction is limited
        if self.cfg.max_elevation_deg > 0:
            if "e" not in names or "h" not in names:
                raise ValueError("terminal max_elevation_deg needs a policy that observes the "
                                 "track errors (v1: observation.track_errors)")  # fmt: skip
            self._recapture = (names.index("upsilon_err"), names.index("e"), names.index("h"))
            self._track_scale = env.observation.track_error_scale
            self._lookahead = env.lookahead
        ap = AutopilotPolicy().for_env(env)
        # it acts once per decision: its integrators step over the held action's duration
        ap.autopilot = LOSAutopilot(1, ap.autopilot.gains, env.h * env.action.repeat)
        self.autopilot = ap

    @property
    def rule(self) -> str:
        """The name of its rule in `RULES` (``custom`` for another `TerminalConfig`)."""
        return next((k for k, v in RULES.items() if v == self.cfg), "custom")

    @property
    def path(self) -> str:
        """What `controller_meta` names it: ``<follower> + terminal`` (with its rule's name
        where that is not the default)."""
        return terminal_name(follower_name(self.follower), self.rule)

    def bind(self, core) -> None:
        """Bind the follower, if it reads the environment (the replanner hybrid)."""
        if hasattr(self.follower, "bind"):
            self.follower.bind(core)

    def handed_over(self, obs, scans=None) -> np.ndarray:
        """(N,) bool: where the autopilot acts on these observations (the distance and
        closeness gates). `scans` (N, S, cells): the closeness images of the last S sonar
        scans, oldest first (`recent_scans`), of which a cell must be close in the last
        `TerminalConfig.closeness_scans`; None: the observations' own image alone."""
        obs = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        near = obs[:, self._dist] * self._scale < self.cfg.distance_m
        if not self._sonar.size:
            return near
        img = obs[:, self._sonar]
        if scans is not None and self.cfg.closeness_scans > 1:
            img = np.asarray(scans)[:, -self.cfg.closeness_scans :].min(axis=1)
        return near & (img.max(axis=1) < self.cfg.closeness)

    def recent_scans(self) -> np.ndarray:
        """(N, S, cells): the sonar closeness images `approaching` last read in, one sonar
        period apart, oldest first (S = max(1 + confirm_scans, closeness_scans))."""
        st = self._frames
        return st.stacked().reshape(st.hist.shape[0], st.frames, st.dim)

    def time_to_contact(self, now, before) -> np.ndarray:
        """(N,) [s]: the nearest return's time to contact, d / closing speed, from the
        closeness images `now` and `before` (N, cells), one sonar period apart: d is the
        least range over the cells that return in both images, the closing speed how much
        nearer it is than the least range `before` over the same cells; inf where nothing
        returns in both or the nearest is not closing."""
        now, before = np.atleast_2d(now), np.atleast_2d(before)
        seen = (now > 0) & (before > 0)  # a return in both scans (not a dropout or clutter)
        d = np.where(seen, self._range * (1.0 - now), np.inf).min(axis=1, initial=np.inf)
        d0 = np.where(seen, self._range * (1.0 - before), np.inf).min(axis=1, initial=np.inf)
        closing = np.subtract(d0, d, out=np.zeros(d.shape), where=np.isfinite(d))
        closing /= self._lag * self._decision_s  # [m/s]
        return np.divide(d, closing, out=np.full(d.shape, np.inf), where=closing > 0)

    def approaching(self, obs, episode_start=None) -> np.ndarray:
        """(N,) bool: where the agent keeps control for what the sonar sees approach (the
        time-to-contact gate and its hold). Reads these observations into the per-stream
        history, so it is called once per decision; streams start anew where `episode_start`
        is true, and all of them on the first call or a new N."""
        obs = np.atleast_2d(np.asarray(obs, dtype=np.float64))
        img = obs[:, self._sonar].astype(np.float32)
        n = len(obs)
        st = self._frames
        if st is None or st.hist.shape[0] != n:
            depth = max(1 + self.cfg.confirm_scans, self.cfg.closeness_scans)
            st = self._frames = FrameStack(n, img.shape[1], depth, self._lag)
            st.reset(slice(None), img)
            self._hold = np.zeros(n)
        else:
            st.push(img)
            if episode_start is not None:
                rows = np.flatnonzero(np.broadcast_to(np.asarray(episode_start, bool), (n,)))
                st.reset(rows, img[rows])
                self._hold[rows] = 0.0
        if self.cfg.time_to_contact_s <= 0:
            return np.zeros(n, dtype=bool)
        # scans one period apart, oldest first: an approach in each consecutive pair
        scans = self.recent_scans()[:, -1 - self.cfg.confirm_scans :]
        alarm = np.ones(n, dtype=bool)
        for j in range(self.cfg.confirm_scans):
            alarm &= self.time_to_contact(scans[:, j + 1], scans[:, j]) < self.cfg.time_to_contact_s
        self._hold = np.where(alarm, self.cfg.hold_s, np.maximum(self._hold - self._decision_s, 0))
        return alarm | (self._hold > 0)

    def autopilot_view(self, obs) -> np.ndarray:
        """The observations as the autopilot reads them, (N, obs): as given, or, with
        `TerminalConfig.max_elevation_deg` set, a float64 copy whose elevation error has its
        LOS correction limited. The correction is recomputed from the observed e, h, which
        saturate at the observation's track_error_scale: beyond it the part above the scale
        is left in."""
        if self._recapture is None:
            return np.atleast_2d(obs)
        obs = np.array(np.atleast_2d(obs), dtype=np.float64)
        ups, e, h = self._recapture
        e_m, h_m = obs[:, e] * self._track_scale, obs[:, h] * self._track_scale
        corr = np.arctan(h_m / np.sqrt(e_m**2 + self._lookahead**2))  # [rad]
        cap = math.radians(self.cfg.max_elevation_deg)
        obs[:, ups] += (np.clip(corr, -cap, cap) - corr) / math.pi  # ups_err is observed / pi
        return obs

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        action, state = self.follower.predict(obs, state, episode_start, deterministic)
        # the autopilot acts at every decision, so its integrators stay settled
        auto, _ = self.autopilot.predict(self.autopilot_view(obs), None, episode_start)
        approach = self.approaching(obs, episode_start)  # reads this scan into the history
        scans = self.recent_scans() if self.cfg.closeness_scans > 1 else None
        take = self.handed_over(obs, scans) & ~approach
        self.taken = take
        out = np.array(action, dtype=np.float32, copy=True)
        flat = np.atleast_2d(out)  # a view: a single observation's action is written through
        flat[take] = 0.0 if self._residual else np.atleast_2d(auto)[take]
        return out, state
