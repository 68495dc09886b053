"""`AUVVecEnv`: the batched core behind Stable-Baselines3's `VecEnv` contract.

Auto-reset as SB3 expects: when env i ends, its `info` carries `terminal_observation` and
`TimeLimit.truncated`, and the returned observation is the first of its next episode. To keep
the hot path free of Python objects, running envs get an empty info dict unless
`info_every_step=True`; finished envs always get the full info with the episode summary
(`episode` for SB3's logger, `is_success`, `episode_summary`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvWrapper

from auv3d.envs.config import EnvConfig
from auv3d.envs.core import AUVBatch
from auv3d.envs.gym_env import as_config
from auv3d.envs.stacking import FrameStack

__all__ = ["AUVVecEnv", "StackedVecEnv"]


class AUVVecEnv(VecEnv):
    """`num_envs` environments of one scenario, stepped in one compiled call.

    Seeding follows SB3: env i is seeded with ``seed + i`` (`seed()` or the constructor's
    `seed`), which is what `PathColav3dEnv.reset(seed=seed + i)` would use, so the batch equals
    N single environments step for step.
    """

    def __init__(
        self,
        num_envs: int,
        scenario: str | Path = "beginner",
        lambda_r: float | None = None,
        config: EnvConfig | dict | str | Path | None = None,
        seed: int | None = None,
        info_every_step: bool = False,
        version: str = "v0",
    ) -> None:
        if isinstance(config, EnvConfig):  # a resolved config names its own version
            version = config.version
        self.core = AUVBatch(num_envs, scenario, lambda_r, as_config(config, version))
        self.config = self.core.config
        self.info_every_step = info_every_step
        self.render_mode = None
        obs_space = gym.spaces.Box(-1.0, 1.0, (self.core.obs_dim,), np.float32)
        act_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        super().__init__(num_envs, obs_space, act_space)
        self._actions = np.zeros((num_envs, 2))
        if seed is not None:
            self.seed(seed)

    # -- VecEnv API ---------------------------------------------------------------------------
    def seed(self, seed: int | None = None):
        """Seed env i with ``seed + i`` at the next reset (None: fresh random seeds)."""
        if seed is not None and (
            isinstance(seed, bool) or not isinstance(seed, (int, np.integer))
            or not 0 <= seed <= 2**63 - 1 - self.num_envs
        ):  # fmt: skip
            raise ValueError(f"seed must be None or an integer in [0, 2**63 - num_envs), "
                             f"got {seed!r}")  # fmt: skip
        return super().seed(None if seed is None else int(seed))

    def reset(self):
        for i in range(self.num_envs):
            if self._seeds[i] is not None:
                self.core.seed_env(i, self._seeds[i])
            self.core.reset_env(i)
        self.reset_infos = [self.core.info(i) for i in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return self.core.obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = self.core.check_actions(actions).copy()

    def step_wait(self):
        core = self.core
        obs, reward, terminated, truncated = core.step(self._actions)
        done = terminated | truncated
        if self.info_every_step:
            infos = [core.info(i, bool(done[i])) for i in range(self.num_envs)]
        else:
            infos = [{} for _ in range(self.num_envs)]
        obs = obs.copy()
        for i in np.flatnonzero(done):
            if not self.info_every_step:
                infos[i] = core.info(i, True)
            infos[i]["terminal_observation"] = obs[i].copy()
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            core.reset_env(i)
            obs[i] = core.obs[i]
        return obs, reward.astype(np.float32), done, infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attributes of the shared core (`config`, `scenario_name`, ...); per-env arrays
        (first axis num_envs) are indexed per env."""
        value = getattr(self.core, attr_name) if attr_name != "render_mode" else None
        idx = list(self._get_indices(indices))
        if isinstance(value, np.ndarray) and value.ndim and value.shape[0] == self.num_envs:
            return [value[i] for i in idx]
        if isinstance(value, list) and len(value) == self.num_envs:
            return [value[i] for i in idx]
        return [value for _ in idx]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(
            f"AUVVecEnv has no per-env attribute {attr_name!r} to set: build a new env with "
            "another config instead"
        )

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None,
                   **method_kwargs) -> list[Any]:  # fmt: skip
        """Call ``core.<method_name>(i, *args, **kwargs)`` for each env index i (e.g.
        ``env_method("info")`` or ``env_method("reset_env", indices=[3])``)."""
        method = getattr(self.core, method_name)
        return [method(i, *method_args, **method_kwargs) for i in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None):
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]


class StackedVecEnv(VecEnvWrapper):
    """A VecEnv whose observations are stacked (`FrameStack`); a finished episode's
    ``terminal_observation`` is stacked with its own history."""

    def __init__(self, venv, frames: int, stride: int = 1) -> None:
        d = venv.observation_space.shape[0]
        space = gym.spaces.Box(-1.0, 1.0, (frames * d,), np.float32)
        super().__init__(venv, observation_space=space)
        self.stack = FrameStack(venv.num_envs, d, frames, stride)

    def reset(self):
        obs = self.venv.reset()
        self.stack.reset(slice(None), obs)
        return self.stack.stacked()

    def step_wait(self):
        obs, reward, done, infos = self.venv.step_wait()
        step = np.array(obs, dtype=np.float32)
        for i in np.flatnonzero(done):
            step[i] = infos[i]["terminal_observation"]
        self.stack.push(step)
        for i in np.flatnonzero(done):
            infos[i]["terminal_observation"] = self.stack.stacked(i)
            self.stack.reset(i, obs[i])
        return self.stack.stacked(), reward, done, infos
