"""Environments: the batched core, the Gymnasium env (N = 1) and the SB3 VecEnv."""

from __future__ import annotations

from pathlib import Path

from auv3d.config import EnvConfig

__all__ = ["ENV_ID", "make", "make_vec"]

ENV_ID = "auv3d/PathColav3d-v0"


def make(scenario: str | Path = "beginner", lambda_r: float | None = None,
         config: EnvConfig | dict | str | Path | None = None, **kwargs):  # fmt: skip
    """A Gymnasium environment through `gymnasium.make` (with its checker wrappers)."""
    import gymnasium as gym

    return gym.make(ENV_ID, scenario=scenario, lambda_r=lambda_r, config=config, **kwargs)


def make_vec(num_envs: int, scenario: str | Path = "beginner", lambda_r: float | None = None,
             seed: int | None = None, config: EnvConfig | dict | str | Path | None = None,
             **kwargs):  # fmt: skip
    """The batched Stable-Baselines3 VecEnv (`AUVVecEnv`)."""
    from auv3d.envs.vec_env import AUVVecEnv

    return AUVVecEnv(num_envs, scenario, lambda_r, config, seed, **kwargs)
