"""Environments: the batched core, the Gymnasium env (N = 1), the Gymnasium vector env and
the SB3 VecEnv.

Two tasks share the core: ``auv3d/PathColav3d-v0`` (the paper's task, docs/model.md) and
``auv3d/PathColav3dPlus-v1`` (auv3d's formulation, task version "v1"; `PathColav3dEnv`'s card
lists every difference). `make(..., version="v1")` and `make_vec(..., version="v1")` select it.

They are two names, not two versions of one name: Gymnasium reads ``-vN`` as revisions of one
environment and warns that an older one is "out of date", but the paper's task is not
superseded. The v1 task keeps its version number under its new name (as Gymnasium's ``ALE/``
ids continued the old Atari ids' ``-v4`` at ``-v5``), so that ``-v1`` still means task v1;
its first id, ``auv3d/PathColav3d-v1``, stays an alias (`ENV_ALIASES`) that makes the same
environment with a `DeprecationWarning`.
"""

from __future__ import annotations

from pathlib import Path

from auv3d.envs.config import EnvConfig

__all__ = ["ENV_ALIASES", "ENV_ID", "ENV_IDS", "make", "make_vec"]

ENV_ID = "auv3d/PathColav3d-v0"
ENV_IDS = {"v0": ENV_ID, "v1": "auv3d/PathColav3dPlus-v1"}
# Old id -> its current id; registered with the current id's name (`auv3d._register`)
ENV_ALIASES = {"auv3d/PathColav3d-v1": ENV_IDS["v1"]}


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
         noise: float | None = None, threads: int | None = None, **kwargs):  # fmt: skip
    """A Gymnasium environment through `gymnasium.make` (with its checker wrappers).

    `noise` sets the sensor noise level (`SensorConfig.noise`: 0 exact, 1 realistic, 2 twice
    as bad) on top of `config`. `threads`: the process's numba threads, as the CLI's
    ``--threads`` (None: ``$AUV3D_THREADS``, else 0, the CPUs this process may use;
    `auv3d.common.threads.library_threads`)."""
    import gymnasium as gym

    from auv3d.common.threads import library_threads

    if version not in ENV_IDS:
        raise ValueError(f"unknown version {version!r}; choose from {', '.join(ENV_IDS)}")
    library_threads(threads)
    return gym.make(ENV_IDS[version], scenario=scenario, lambda_r=lambda_r,
                    config=with_noise(config, version, noise), **kwargs)  # fmt: skip


def make_vec(num_envs: int, scenario: str | Path = "beginner", lambda_r: float | None = None,
             seed: int | None = None, config: EnvConfig | dict | str | Path | None = None,
             version: str = "v0", noise: float | None = None, threads: int | None = None,
             **kwargs):  # fmt: skip
    """The batched Stable-Baselines3 VecEnv (`AUVVecEnv`) of task `version`; `noise` and
    `threads` as in `make`. (Gymnasium's vector API: ``gymnasium.make_vec(id, num_envs)``,
    `auv3d.envs.vector_env.AUVVectorEnv`.)"""
    from auv3d.common.threads import library_threads
    from auv3d.envs.vec_env import AUVVecEnv

    library_threads(threads)
    return AUVVecEnv(num_envs, scenario, lambda_r, with_noise(config, version, noise), seed,
                     version=version, **kwargs)  # fmt: skip
