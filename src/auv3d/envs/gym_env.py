"""Gymnasium environments `auv3d/PathColav3d-v0` and `auv3d/PathColav3dPlus-v1`: the batched
core with N = 1."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium.error import ResetNeeded

from auv3d.envs.config import EnvConfig
from auv3d.envs.core import AUVBatch
from auv3d.envs.observation import observation_layout

__all__ = ["PathColav3dEnv", "as_config", "renamed_env"]


class PathColav3dEnv(gym.Env):
    """## Description

    3D path following and collision avoidance by an AUV with a forward-looking sonar
    (Havenstrøm, Rasheed & San 2020). A 6-DOF vehicle (`docs/model.md` §1) cruises at 1.5 m/s
    under a PI speed controller; the agent commands rudder and elevator to follow a smooth QPMI
    path (§3) while avoiding spherical obstacles it sees through a 15 x 15-ray sonar (§4).

    ## Action space

    `Box(-1, 1, (2,), float32)`: commanded [rudder, elevator] as fractions of the 30 deg fin
    limit. Values outside [-1, 1] are clipped; NaN/inf, non-real values (complex, strings) or
    a wrong shape raise `ValueError`. The fins follow the command through a first-order servo
    (T_f = 0.2 s). A positive rudder yaws the vehicle to port, a positive elevator pitches the
    nose down.

    ## Observation space

    `Box(-1, 1, (78,), float32)`, each value divided by its scale and clipped:

    | index | quantity | unit | scale |
    |---|---|---|---|
    | 0-2 | relative velocity u_r, v_r, w_r | m/s | 2, 0.3, 0.3 |
    | 3-5 | roll, pitch, yaw | rad | pi |
    | 6-8 | angular rates p, q, r | rad/s | 1.2, 0.4, 0.4 |
    | 9-10 | course error, elevation error (LOS, look-ahead 3 m) | rad | pi |
    | 11-13 | current in the body frame u_c, v_c, w_c | m/s | 1 |
    | 14-77 | sonar closeness 1 - d/25 m, 2 x 2 max-pooled to 8 x 8 (row 0 up, col 0 port) | - | 1 |

    The sonar scans at reset and then every 10 steps (1 Hz); between scans the image is held.

    ## Rewards

    Per step (§5), all terms reported in `info["reward_terms"]`, the reward is their sum:
    `path_following` = lambda_r (c_chi (chi_err/pi)^2 + c_ups (ups_err/pi)^2),
    `obstacle_avoidance` = (1 - lambda_r) r_oa (sector-weighted inverse closeness),
    `roll` = c_phi phi^2, `roll_rate` = c_p p^2, `rudder`, `elevator` = c (delta / delta_max)^2,
    `terminal` = the collision penalty (-1000 by default) at the first collision, also paid
    if the simulation diverges.

    ## Starting state

    Training levels: at rest, x = -5 U(0, 2), y, z ~ 5 N(0, 1) m, roll 0, pitch and yaw
    along the path's start. Test scenarios and TOML files: their own start (default: the
    first waypoint, aligned with the path, at rest).

    ## Episode end

    Terminated: success (within 1 m of the last waypoint without any collision), end of path
    (progress within 0.5 m of its end), collision (< 1 m to an obstacle surface; with
    `collision_terminates=False` in `EpisodeConfig` the episode goes on and success becomes
    impossible), or numerical divergence (`info["diverged"]`). Truncated: 4000 steps (400 s),
    or a cumulative reward (terminal penalties excluded) below -1000 (truncated, not
    terminated: with only negative rewards, a terminal floor would teach the agent to reach it
    quickly).

    `step()` before the first `reset()`, or after the episode has ended (terminated or
    truncated) until the next `reset()`, raises `gymnasium.error.ResetNeeded`, for the raw
    class as for `gymnasium.make`'s order-enforcing wrapper. `reset(options=...)` takes no
    options yet; an unknown key is a `ValueError` that names it and the valid keys.

    ## Arguments

    `gymnasium.make("auv3d/PathColav3d-v0", scenario="expert", lambda_r=0.5, config=None,
    render_mode=None)` (the id sets `version`, "v0" or "v1"): `scenario` is one of beginner,
    intermediate, proficient, advanced, expert, test_path, test_path_current, horizontal,
    vertical, deadend, or a path to a TOML scenario file; `lambda_r` overrides
    `config.reward.lambda_r`; `config` an `EnvConfig` of that version, or a dict or TOML file
    of changes to the version's defaults. `render_mode="rgb_array"` returns a
    3D view of path, obstacles and the vehicle's trail.

    ## PathColav3dPlus-v1

    `gymnasium.make("auv3d/PathColav3dPlus-v1", ...)` (or `version="v1"`; first released as
    `auv3d/PathColav3d-v1`, still accepted with a `DeprecationWarning`) is auv3d's own task
    formulation: the same vehicle, scenarios, sonar, success and collision definitions and
    metrics, so that every number compares one to one with v0. Its defaults are
    `presets/env_v1.toml`; every difference from v0, each a config field that is off in v0:

    * **reward `cross_track`** = lambda_r c_track (1 - exp(-sqrt(e^2 + h^2) / 3 m)), c_track =
      -1: sharp at zero, where (chi_err/pi)^2 is flat (the v0 agents' 1 m dead band), and
      saturating far from the path, so that an avoidance manoeuvre stays affordable.
    * **reward `arrival`**: +100 at success, -10 per metre of miss distance when the path ends
      without success: the objective itself, paid where it is decided.
    * **observation extras**, after the sonar: e and h (/5 m), the distance to the last
      waypoint (/50 m), the actual fin angles (/30 deg; v0's observation is not Markov in the
      servo state) and the change of path azimuth and elevation 10 m and 20 m ahead (/pi).
    * **action repeat**: each action is held for 5 steps (0.5 s), the rewards summed, so that
      gamma = 0.99 reaches 50 s ahead instead of 10 s.
    * **reward floor and collision penalty** -2000 (v0: -1000): v1's per-step costs are
      larger; the penalty stays equal to the floor, so a collision never pays better.
    * **lambda_r** may be drawn per episode (`reward.lambda_r_range`) and observed
      (`observation.lambda_r`): one lambda-conditioned network for the whole trade-off front.
    * optional, off: **a residual on the LOS + PID autopilot** (`action.residual`), command =
      clip(autopilot + 2 a, -1, 1); measured worse (the agents did not learn to leave the path).

    The measured effect of each is in the README's ablation table.

    ## Version history

    * v0: first release (`docs/model.md` as of 2026-12; dead end closed as the spec's updated
      §8 describes).
    * v1: auv3d's formulation (above), 2026-12; registered as `auv3d/PathColav3dPlus-v1`
      since its first id `auv3d/PathColav3d-v1` made Gymnasium call v0 "out of date".
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}
    reset_options: tuple[str, ...] = ()  # the keys `reset(options=...)` accepts (none yet)

    def __init__(
        self,
        scenario: str | Path = "beginner",
        lambda_r: float | None = None,
        config: EnvConfig | dict | str | Path | None = None,
        render_mode: str | None = None,
        version: str = "v0",
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.core = AUVBatch(1, scenario, lambda_r, as_config(config, version))
        self.config = self.core.config
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (self.core.obs_dim,), np.float32)
        # Names and slices of the observation's parts (`observation.ObservationLayout`)
        self.observation_layout = observation_layout(self.config)
        self.observation_structure = self.observation_layout.structure()
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._trail: list[np.ndarray] = []
        self._episode = "unset"  # "unset" (never reset), "running" or "ended": step runs only
        # in "running", as Gymnasium's OrderEnforcing and PassiveEnvChecker expect

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if options:
            unknown = sorted(map(str, set(options) - set(self.reset_options)))
            valid = ", ".join(self.reset_options) or "none"
            if unknown:
                raise ValueError(f"unknown reset option(s) {', '.join(unknown)}; valid keys: "
                                 f"{valid}")  # fmt: skip
        super().reset(seed=seed)
        self._episode = "running"
        self.core.rngs[0] = self.np_random  # same stream as default_rng(seed)
        self.core.reset_env(0)
        self._trail = [self.core.sim.x[0, :3].copy()]
        return self.core.obs[0].copy(), self.core.info(0)

    def step(self, action):
        if self._episode != "running":  # the raw class refuses too, not only gym.make's wrapper
            raise gym.error.ResetNeeded(
                "cannot call step() before reset()" if self._episode == "unset"
                else "the episode has ended (terminated or truncated): call reset() first"
            )  # fmt: skip
        raw = np.asarray(action)
        if raw.dtype.kind not in "fiu":  # complex numbers, strings, objects, booleans: as the
            raise ValueError(f"action must be real numbers, got dtype {raw.dtype}")  # VecEnv
        a = raw.astype(np.float64, copy=False)
        if a.shape != (2,):
            raise ValueError(f"action must have shape (2,), got {a.shape}")
        obs, reward, terminated, truncated = self.core.step(a[None, :])
        done = bool(terminated[0] or truncated[0])
        if done:
            self._episode = "ended"
        if self.render_mode is not None:
            self._trail.append(self.core.sim.x[0, :3].copy())
        return (obs[0].copy(), float(reward[0]), bool(terminated[0]), bool(truncated[0]),
                self.core.info(0, done))  # fmt: skip

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if not self._trail:
            raise ResetNeeded("render() needs an episode: call reset() first")
        from auv3d.envs.render import render_frame

        sc = self.core.scenarios[0]
        return render_frame(sc, np.array(self._trail), self.core.sim.x[0])


def as_config(config, version: str = "v0") -> EnvConfig:
    """An `EnvConfig` of task `version` from None (its defaults), an `EnvConfig` (which must
    be of that version), or a dict / TOML file of changes to the version's defaults."""
    from auv3d.envs.config import ConfigError, default_env_config, env_dict, from_dict, read_toml

    if isinstance(config, EnvConfig):
        if config.version != version:
            raise ConfigError(f"config is a {config.version} EnvConfig, but version {version!r} "
                              "was asked for")  # fmt: skip
        return config
    if config is None:
        return default_env_config(version)
    if not isinstance(config, (dict, str, Path)):
        raise ConfigError(f"config must be an EnvConfig, a dict of changes or a TOML file, got "
                          f"{type(config).__name__}")  # fmt: skip
    data = config if isinstance(config, dict) else read_toml(config)  # errors name the file
    try:
        return from_dict(EnvConfig, env_dict(data, version))
    except ConfigError as exc:
        where = "" if isinstance(config, dict) else f"{config}: "
        raise ConfigError(f"{where}{exc}") from None


def renamed_env(renamed_to: str, **kwargs) -> PathColav3dEnv:
    """The entry point of an old id (`auv3d.envs.ENV_ALIASES`): the environment of its new
    id `renamed_to`, with a `DeprecationWarning` that names it."""
    import warnings

    from auv3d.envs import ENV_ALIASES

    old = next((o for o, n in ENV_ALIASES.items() if n == renamed_to), "this id")
    warnings.warn(f"{old} is now {renamed_to} (the same task); the old id will be removed",
                  DeprecationWarning, stacklevel=3)  # fmt: skip
    return PathColav3dEnv(**kwargs)
