"""Typed, validated configuration: nested frozen dataclasses filled from dicts or TOML files.

Each concept owns its dataclass (`VehicleParams`, `SpeedController`, `CurrentParams`,
`SonarConfig`, `RewardConfig`, `ObservationConfig`, `ScenarioConfig`, `EpisodeConfig`,
`SensorConfig`, `RandomizationConfig`, `AltimeterConfig`) and
validates its own ranges in ``__post_init__``. `EnvConfig` groups them; `from_dict` fills any
such tree and turns every problem into one `ConfigError` line naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from auv3d.common.config import (
    ConfigError,
    dump_toml,
    from_dict,
    load_toml,
    merge_dicts,
    read_toml,
)
from auv3d.envs.action import ActionConfig
from auv3d.envs.observation import ObservationConfig
from auv3d.envs.reward import RewardConfig
from auv3d.sensors.altimeter import AltimeterConfig
from auv3d.sensors.navigation import SensorConfig
from auv3d.sensors.sonar import SonarConfig
from auv3d.sim.episode import EpisodeConfig
from auv3d.vehicle.actuators import SpeedController
from auv3d.vehicle.current import MAX_CURRENT_SPEED, CurrentParams
from auv3d.vehicle.parameters import VehicleParams
from auv3d.vehicle.randomization import RandomizationConfig
from auv3d.world.scenarios import MAX_START_SPEED, ScenarioConfig

__all__ = [
    "ConfigError",
    "EnvConfig",
    "EpisodeConfig",
    "VERSIONS",
    "default_env_config",
    "env_dict",
    "dump_toml",
    "from_dict",
    "load_toml",
    "merge_dicts",
    "read_toml",
]


VERSIONS = ("v0", "v1")
H_MAX = 0.2  # [s] largest step the integration is stable at (tests/envs/test_config.py)
H_MIN = 1e-3  # [s] smallest step (a 1 Hz sonar is then 1000 steps apart)
MAX_NUM_ENVS = 1 << 17  # environments of one batch: ~3 kB each before their episodes, ~0.5 GB


def top_speed(vehicle: VehicleParams, randomization: RandomizationConfig) -> float:
    """[m/s] Steady surge speed at full thrust, T = -X_u u - X_uu u^2, with the strongest
    thrust and the weakest damping the randomisation draws (1.97 m/s for the default
    vehicle); inf for a vehicle whose surge damping does not dissipate (X_u or X_uu > 0, or
    both 0): it has no steady speed and accelerates until the divergence rule ends its episode
    (`EpisodeConfig.max_speed`)."""
    thrust = vehicle.thrust_max * randomization.thrust[1]
    a = -vehicle.X_u * randomization.damping[0]
    b = -vehicle.X_uu * randomization.damping[0]
    if a < 0 or b < 0 or a == b == 0:
        return math.inf
    if b > 0:
        return (-a + math.sqrt(a * a + 4 * b * thrust)) / (2 * b)
    return thrust / a


def ground_speed_bound(config: EnvConfig) -> float:
    """[m/s] Bound on the vehicle's speed over ground: its speed through the water, at most
    its start speed (scenario files: <= `MAX_START_SPEED`) or its full-thrust `top_speed`
    (drag only slows it down to that), plus the current (<= `MAX_CURRENT_SPEED`)."""
    return max(MAX_START_SPEED, top_speed(config.vehicle, config.randomization)) + (
        MAX_CURRENT_SPEED
    )


PRESET_DIR = Path(__file__).parents[1] / "presets"


@dataclass(frozen=True)
class EnvConfig:
    """Everything an environment needs; every number of the spec is a field somewhere below.

    `version` names the task: "v0" is the paper's (`PathColav3d-v0`), and requires every
    v1-only option (cross-track and arrival rewards, lambda_r sampling, observation extras,
    residual actions, action repeat) to be off; "v1" (`PathColav3d-v1`) allows them, and its
    defaults are `presets/env_v1.toml` (`default_env_config("v1")`)."""

    version: str = "v0"
    """Task version: "v0" (the paper's, docs/model.md) or "v1"."""
    h: float = 0.1
    """Integration and control step [s]."""
    lookahead: float = 3.0
    """LOS look-ahead distance Delta [m]."""
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    speed: SpeedController = field(default_factory=SpeedController)
    current: CurrentParams = field(default_factory=CurrentParams)
    sonar: SonarConfig = field(default_factory=SonarConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    episode: EpisodeConfig = field(default_factory=EpisodeConfig)
    action: ActionConfig = field(default_factory=ActionConfig)
    sensors: SensorConfig = field(default_factory=SensorConfig)
    """Sensor models and navigation; `sensors.noise = 0` (default): exact sensing."""
    randomization: RandomizationConfig = field(default_factory=RandomizationConfig)
    """Per-episode vehicle-model scales and current at every level (default: off)."""
    altimeter: AltimeterConfig = field(default_factory=AltimeterConfig)
    """The downward altimeter (runs only for the v1 observation's ``altitude``)."""

    def __post_init__(self) -> None:
        if self.version not in VERSIONS:
            raise ValueError(f"version must be one of {', '.join(VERSIONS)}, got {self.version!r}")
        if self.version == "v0":
            r = self.reward
            v1_only = {
                "reward.c_track": r.c_track != 0.0,
                "reward.success_bonus": r.success_bonus != 0.0,
                "reward.c_miss": r.c_miss != 0.0,
                "reward.lambda_r_range": bool(r.lambda_r_range),
                "reward.path_on_estimate": r.path_on_estimate,
                "reward.oa_floor_removed": r.oa_floor_removed,
                "observation (extras)": self.observation.any_extra,
                "observation.frame_stack": self.observation.frame_stack != 1,
                "action.residual": self.action.residual,
                "action.repeat": self.action.repeat != 1,
                "sensors.sonar_floor_m": self.sensors.sonar_floor_m != 0.0,
            }
            used = [k for k, on in v1_only.items() if on]
            if used:
                raise ValueError(
                    f"{', '.join(used)}: v1 options, not part of the paper's task; set "
                    'version = "v1"'
                )
        # RK4 keeps this vehicle bounded up to h = 0.2 s: the LOS autopilot on test_path and
        # expert stays within 1.7 m/s for h <= 0.2 s and blows up (|nu| > 1e10) from 0.25 s.
        if not (math.isfinite(self.h) and H_MIN <= self.h <= H_MAX):
            raise ValueError(f"h must be in [{H_MIN}, {H_MAX}] s (RK4 is unstable for this "
                             f"vehicle beyond; below, the 1 Hz sonar period in steps and the "
                             f"time limit lose their meaning), got {self.h}")  # fmt: skip
        if not (math.isfinite(self.lookahead) and self.lookahead > 0):
            raise ValueError(f"lookahead must be > 0, got {self.lookahead}")
        # Collisions are sampled: the clearance is computed at each step's position. Between
        # two samples the vehicle covers at most d = h * ground_speed_bound (0.6 m at h = 0.1 s
        # for the default vehicle), so every point it passes is within d/2 of a sample; the
        # clearance is 1-Lipschitz in the position, so an approach the samples miss comes at
        # most d/2 inside the safety radius and never reaches an obstacle while
        # d < 2 safety_radius. Anything faster could pass through an obstacle unseen: refused.
        # (A vehicle without dissipative surge damping, top speed inf, is an unphysical model
        # that the divergence rule ends: it is left to that rule, as tests of it need.)
        speed = ground_speed_bound(self)
        step = self.h * speed
        if math.isfinite(speed) and not step < 2 * self.episode.safety_radius:
            raise ValueError(
                f"episode.safety_radius = {self.episode.safety_radius} m is too small for h = "
                f"{self.h} s and a speed over ground of up to {speed:.3g} m/s (vehicle top "
                f"speed and current): a step covers {step:.3g} m and collisions are checked "
                f"once a step; need safety_radius > {step / 2:.3g} m"
            )
        if self.scenario.end_clearance < self.episode.safety_radius:
            raise ValueError(
                f"scenario.end_clearance = {self.scenario.end_clearance} m is below "
                f"episode.safety_radius = {self.episode.safety_radius} m: random levels could "
                "put the goal inside an obstacle's safety region"
            )

    @property
    def env_id(self) -> str:
        """The Gymnasium id of this config's task (`auv3d.envs.ENV_IDS`)."""
        from auv3d.envs import ENV_IDS

        return ENV_IDS[self.version]

    @classmethod
    def from_toml(cls, path: str | Path) -> EnvConfig:
        return load_toml(cls, path)

    def replace(self, **changes: Any) -> EnvConfig:
        """A copy with some fields replaced; nested sections may be given as dicts."""
        return from_dict(type(self), merge_dicts(dataclasses.asdict(self), changes))


def default_env_config(version: str = "v0") -> EnvConfig:
    """The defaults of a task version: v0 the spec's, v1 those of presets/env_v1.toml."""
    if version not in VERSIONS:
        raise ConfigError(f"unknown task version {version!r}; choose from {', '.join(VERSIONS)}")
    if version == "v0":
        return EnvConfig()
    return load_toml(EnvConfig, PRESET_DIR / "env_v1.toml")


def upgrade_recorded(data: dict) -> dict:
    """An env table as recorded by an older version of the package (a policy's env_config, a
    run's config.toml), with fields added since filled so that it keeps meaning what it
    meant (`sensors.navigation.recorded_sensors`)."""
    from auv3d.sensors.navigation import recorded_sensors

    if isinstance(data.get("sensors"), dict):
        return {**data, "sensors": recorded_sensors(data["sensors"])}
    return data


def env_dict(changes: dict, version: str | None = None) -> dict:
    """The full env table: `changes` applied to the defaults of the task version (`version`,
    else the one `changes` names, else v0); a `version` in `changes` must agree with it."""
    if not isinstance(changes, dict):
        raise ConfigError("env must be a table")
    named = changes.get("version", version or "v0")
    if version is not None and named != version:
        raise ConfigError(f"config has version {named!r}, but version {version!r} was asked for")
    return merge_dicts(dataclasses.asdict(default_env_config(named)), upgrade_recorded(changes))
