"""Typed, validated configuration: nested frozen dataclasses filled from dicts or TOML files.

Each concept owns its dataclass (`VehicleParams`, `SpeedController`, `CurrentParams`,
`SonarConfig`, `RewardConfig`, `ObservationConfig`, `ScenarioConfig`, `EpisodeConfig`) and
validates its own ranges in ``__post_init__``. `EnvConfig` groups them; `from_dict` fills any
such tree and turns every problem into one `ConfigError` line naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from auv3d.action import ActionConfig
from auv3d.actuators import SpeedController
from auv3d.current import CurrentParams
from auv3d.observation import ObservationConfig
from auv3d.reward import RewardConfig
from auv3d.scenarios import ScenarioConfig
from auv3d.sonar import SonarConfig
from auv3d.vehicle import VehicleParams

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


class ConfigError(ValueError):
    """A configuration value, key or file is invalid; the message names where."""


@dataclass(frozen=True)
class EpisodeConfig:
    """When an episode ends and what a collision does (spec §7)."""

    success_radius: float = 1.0
    """Success: distance to the last waypoint below this [m] without any collision."""
    end_of_path_margin: float = 0.5
    """The episode ends when the progress is within this of the path's end parameter [m]."""
    safety_radius: float = 1.0
    """Collision: distance to an obstacle surface below this [m]."""
    reward_floor: float = -1000.0
    """The episode is truncated when the cumulative reward, terminal penalties excluded,
    drops below this."""
    max_steps: int = 4000
    """Time limit [steps] (truncation, not termination)."""
    collision_terminates: bool = True
    """End the episode at the first collision (default) or fly on, as the original did."""
    collision_penalty: float = -1000.0
    """Reward added at the first collision; as large as the reward floor, so ending an
    episode by a collision never pays better than any way of flying on."""

    def __post_init__(self) -> None:
        if isinstance(self.max_steps, bool) or not isinstance(self.max_steps, int):
            raise ValueError(f"max_steps must be an integer, got {self.max_steps!r}")
        if not isinstance(self.collision_terminates, bool):
            raise ValueError(
                f"collision_terminates must be true or false, got {self.collision_terminates!r}"
            )
        for name in ("success_radius", "end_of_path_margin", "safety_radius"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {getattr(self, name)}")
        if not (math.isfinite(self.reward_floor) and self.reward_floor < 0):
            raise ValueError(f"reward_floor must be finite and < 0, got {self.reward_floor}")
        if self.max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {self.max_steps}")
        if not (math.isfinite(self.collision_penalty) and self.collision_penalty <= 0):
            raise ValueError(
                f"collision_penalty must be finite and <= 0, got {self.collision_penalty}"
            )


VERSIONS = ("v0", "v1")
PRESET_DIR = Path(__file__).parent / "presets"


@dataclass(frozen=True)
class EnvConfig:
    """Everything an environment needs; every number of the spec is a field somewhere below.

    `version` names the task: "v0" is the paper's (`PathColav3d-v0`), and requires every
    v1-only option (cross-track and arrival rewards, lambda_r sampling, observation extras,
    residual actions, action repeat) to be off; "v1" (`PathColav3d-v1`) allows them, and its
    defaults are `presets/env_v1.toml` (`default_env_config("v1")`)."""

    version: str = "v0"
    """Task version: "v0" (the paper's, spec MODEL.md) or "v1"."""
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
                "observation (extras)": self.observation.any_extra,
                "action.residual": self.action.residual,
                "action.repeat": self.action.repeat != 1,
            }
            used = [k for k, on in v1_only.items() if on]
            if used:
                raise ValueError(
                    f"{', '.join(used)}: v1 options, not part of the paper's task; set "
                    'version = "v1"'
                )
        if not (math.isfinite(self.h) and 0 < self.h <= 1.0):
            raise ValueError(f"h must be in (0, 1] s, got {self.h}")
        if not (math.isfinite(self.lookahead) and self.lookahead > 0):
            raise ValueError(f"lookahead must be > 0, got {self.lookahead}")

    @property
    def env_id(self) -> str:
        return f"auv3d/PathColav3d-{self.version}"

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


def env_dict(changes: dict, version: str | None = None) -> dict:
    """The full env table: `changes` applied to the defaults of the task version (`version`,
    else the one `changes` names, else v0); a `version` in `changes` must agree with it."""
    if not isinstance(changes, dict):
        raise ConfigError("env must be a table")
    named = changes.get("version", version or "v0")
    if version is not None and named != version:
        raise ConfigError(f"config has version {named!r}, but version {version!r} was asked for")
    return merge_dicts(dataclasses.asdict(default_env_config(named)), changes)


def merge_dicts(base: dict, changes: dict) -> dict:
    """A new dict: `base` with `changes` applied, nested tables merged key by key."""
    out = dict(base)
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge_dicts(out[key], value)
        elif dataclasses.is_dataclass(value):
            out[key] = dataclasses.asdict(value)
        else:
            out[key] = value
    return out


def _convert(tp, value, where: str):
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if dataclasses.is_dataclass(value):
            return value
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a table, got {type(value).__name__}")
        return from_dict(tp, value, where)
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        return _convert(next(a for a in args if a is not type(None)), value, where)
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:  # tuple[T, ...]: any length
            if not isinstance(value, (list, tuple)):
                raise ConfigError(f"{where}: expected a list, got {value!r}")
            return tuple(_convert(args[0], v, f"{where}[{i}]") for i, v in enumerate(value))
        if not isinstance(value, (list, tuple)) or len(value) != len(args):
            raise ConfigError(f"{where}: expected a list of {len(args)} values, got {value!r}")
        return tuple(
            _convert(a, v, f"{where}[{i}]")
            for i, (a, v) in enumerate(zip(args, value, strict=True))
        )
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    return value


def from_dict(cls, data: dict, where: str = ""):
    """Build dataclass `cls` from a (nested) dict; unknown keys and bad values raise
    `ConfigError` naming the dotted key."""
    if not isinstance(data, dict):
        raise ConfigError(f"{where or cls.__name__}: expected a table, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    prefix = f"{where}." if where else ""
    unknown = sorted(set(data) - names)
    if unknown:
        raise ConfigError(
            f"unknown key {prefix}{unknown[0]!s} (valid keys of {cls.__name__}: "
            f"{', '.join(sorted(names))})"
        )
    kwargs = {k: _convert(hints[k], v, f"{prefix}{k}") for k, v in data.items()}
    try:
        return cls(**kwargs)
    except ConfigError:
        raise
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"{where or cls.__name__}: {exc}") from None


def read_toml(path: str | Path) -> dict:
    """The tables of a TOML file; a missing or malformed file is a `ConfigError` naming it."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from None


def load_toml(cls, path: str | Path):
    """Read a TOML file into dataclass `cls`; errors name the file."""
    data = read_toml(path)
    try:
        return from_dict(cls, data)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        if isinstance(v, float) and not math.isfinite(v):
            return ("inf" if v > 0 else "-inf") if not math.isnan(v) else "nan"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if v is None:
        raise ConfigError("TOML has no null: leave the key out instead")
    raise ConfigError(f"cannot write {type(v).__name__} to TOML")


def dump_toml(data: dict) -> str:
    """TOML text for a nested dict of scalars and lists (what `dataclasses.asdict` gives);
    `tomllib.loads(dump_toml(d)) == d` for such dicts."""
    lines: list[str] = []

    def table(d: dict, prefix: str) -> None:
        scalars = {k: v for k, v in d.items() if v is not None and not isinstance(v, dict)}
        if prefix and scalars:
            lines.append(f"\n[{prefix}]")
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in scalars.items())
        for k, v in d.items():
            if isinstance(v, dict):
                table(v, f"{prefix}.{k}" if prefix else k)

    table(data, "")
    return "\n".join(lines).lstrip("\n") + "\n"
