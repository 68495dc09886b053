"""Environments: the batched core, the Gymnasium env (N = 1) and the SB3 VecEnv.

Two task versions share the core: ``auv3d/PathColav3d-v0`` (the paper's task, docs/model.md)
and ``auv3d/PathColav3d-v1`` (auv3d's formulation; `PathColav3dEnv`'s card lists every
difference). `make(..., version="v1")` and `make_vec(..., version="v1")` select it.
"""

from __future__ import annotations

from pathlib import Path

from auv3d.envs.config import EnvConfig

__all__ = ["ENV_ID", "ENV_IDS", "make", "make_vec"]

ENV_ID = "auv3d/PathColav3d-v0"
ENV_IDS = {"v0": ENV_ID, "v1": "auv3d/PathColav3d-v1"}


def with_noise(config, version: str, noise: float | None):
    """`config` (anything `as_config` takes) at sensor noise level `noise` (None: as is)."""
    if noise is None:
        return config
    from auv3d.envs.gym_env import as_config
    from auv3d.sensors.navigation import MAX_NOISE

    if (isinstance(noise, bool) or not isinstance(noise, (int, float))
            or not 0 <= noise <= MAX_NOISE):  # fmt: skip
        raise ValueError(f"noise must be a number >= 0 and <= {MAX_NOISE:g} (0 exact, 1 "
                         f"realistic), got {noise!r}")  # fmt: skip
    cfg = as_config(config, config.version if isinstance(config, EnvConfig) else version)
    return cfg.replace(sensors={"noise": float(noise)})


def make(scenario: str | Path = "beginner", lambda_r: float | None = None,
         config: EnvConfig | dict | str | Path | None = None, version: str = "v0",
         noise: float | None = None, **kwargs):  # fmt: skip
    """A Gymnasium environment through `gymnasium.make` (with its checker wrappers).

    `noise` sets the sensor noise level (`SensorConfig.noise`: 0 exact, 1 realistic, 2 twice
    as bad) on top of `config`.

    Gymnasium warns that an id is "out of date" when a higher version of it is registered;
    v0 is kept on purpose (the paper's task), so asking for it by `version` is not warned."""
    import warnings

    import gymnasium as gym

    if version not in ENV_IDS:
        raise ValueError(f"unknown version {version!r}; choose from {', '.join(ENV_IDS)}")
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r".*is out of date", category=DeprecationWarning)
        return gym.make(ENV_IDS[version], scenario=scenario, lambda_r=lambda_r,
                        config=with_noise(config, version, noise), **kwargs)  # fmt: skip


def make_vec(num_envs: int, scenario: str | Path = "beginner", lambda_r: float | None = None,
             seed: int | None = None, config: EnvConfig | dict | str | Path | None = None,
             version: str = "v0", noise: float | None = None, **kwargs):  # fmt: skip
    """The batched Stable-Baselines3 VecEnv (`AUVVecEnv`) of task `version`; `noise` as in
    `make`."""
    from auv3d.envs.vec_env import AUVVecEnv

    return AUVVecEnv(num_envs, scenario, lambda_r, with_noise(config, version, noise), seed,
                     version=version, **kwargs)  # fmt: skip
