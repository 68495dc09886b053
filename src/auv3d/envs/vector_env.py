"""`AUVVectorEnv`: the batched core behind Gymnasium's `VectorEnv` API.

``gymnasium.make_vec("auv3d/PathColav3d-v0", num_envs=1024)`` makes it (it is each id's
vector entry point; ``vectorization_mode="sync"`` still gives Gymnasium's loop over single
envs). One compiled call steps all N vehicles, as in `AUVVecEnv`, the Stable-Baselines3 shell
over the same core; this one speaks Gymnasium's API, which CleanRL-style loops, TorchRL and
skrl read:

* batched spaces (`observation_space` (N, D), `action_space` (N, 2)) beside
  `single_observation_space` / `single_action_space`;
* ``reset(seed=..., options=...) -> (obs, infos)``: an integer seed gives env i ``seed + i``
  (as `SyncVectorEnv` and `AUVVecEnv` do), a list one seed per env;
* ``step(actions) -> (obs, rewards, terminations, truncations, infos)``, rewards float64;
* infos as a dict of arrays, each key ``k`` with its mask ``_k`` (Gymnasium's layout); nested
  dicts (``reward_terms``, ``episode``, ``episode_summary``) nest the same way;
* `metadata["autoreset_mode"]`: next-step (default), same-step or disabled, chosen with
  `autoreset_mode` (Gymnasium's three; docs/environments.md shows each).

Infos, to keep the hot path free of Python objects (STYLE "Speed"): by default only the envs
whose episode just ended carry one, their last step's info with the episode summary
(``episode`` = {r, l, t} as Gymnasium's RecordEpisodeStatistics writes it, ``is_success``,
``episode_summary``). ``info_every_step=True`` gives every env its info at every step and
reset, as `SyncVectorEnv` over `PathColav3dEnv` does (tests/envs/test_vector_env.py checks
that the two agree key for key, step for step).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from auv3d.envs.config import EnvConfig
from auv3d.envs.core import AUVBatch
from auv3d.envs.gym_env import as_config

__all__ = ["AUVVectorEnv", "renamed_vector_env"]


def _autoreset_mode(mode) -> AutoresetMode:
    if isinstance(mode, AutoresetMode):
        return mode
    names = {m.value.lower(): m for m in AutoresetMode}
    names |= {m.name.lower(): m for m in AutoresetMode}  # "next_step" as well as "NextStep"
    key = str(mode).lower()
    if key not in names:
        valid = ", ".join(f"{m.name.lower()}" for m in AutoresetMode)
        raise ValueError(f"autoreset_mode must be one of {valid} (or an AutoresetMode), "
                         f"got {mode!r}")  # fmt: skip
    return names[key]


class AUVVectorEnv(VectorEnv):
    """`num_envs` environments of one scenario behind Gymnasium's `VectorEnv`, stepped in one
    compiled call; each env equals `PathColav3dEnv` seeded alike, step for step.

    Arguments as `PathColav3dEnv`'s (`scenario`, `lambda_r`, `config`, `version`), and
    `noise` (`auv3d.make`'s), `autoreset_mode` (next_step, same_step or disabled),
    `info_every_step` (module docstring) and `threads` (numba threads, the CLI's rule:
    None reads ``$AUV3D_THREADS``, else 0, the CPUs this process may use; `self.threads` is
    the count in use). Rendering is the single env's (``render_mode="rgb_array"`` there).

    Autoreset, as Gymnasium defines it:

    * next_step: the step that ends env i returns its last observation; the next step resets
      it (its action ignored) and returns the first observation of the new episode with
      reward 0 and neither flag set.
    * same_step: the step that ends env i resets it at once and returns the new episode's
      first observation; the last one is in ``infos["final_obs"][i]`` and that step's info
      in ``infos["final_info"]`` (masks ``_final_obs``, ``_final_info``).
    * disabled: an ended env must be reset by ``reset(options={"reset_mask": mask})``
      before it steps again (stepping it raises `gymnasium.error.ResetNeeded`).
    """

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str | Path = "beginner",
        lambda_r: float | None = None,
        config: EnvConfig | dict | str | Path | None = None,
        version: str = "v0",
        noise: float | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        info_every_step: bool = False,
        threads: int | None = None,
        render_mode: str | None = None,
    ) -> None:
        from auv3d.common.threads import library_threads
        from auv3d.envs import with_noise

        if render_mode is not None:
            raise ValueError(
                f"AUVVectorEnv does not render (render_mode={render_mode!r}); "
                "render a single env: gymnasium.make(id, render_mode='rgb_array')"
            )
        mode = _autoreset_mode(autoreset_mode)
        if isinstance(config, EnvConfig):  # a resolved config names its own version
            version = config.version
        cfg = as_config(with_noise(config, version, noise), version)
        self.threads = library_threads(threads)
        self.core = AUVBatch(num_envs, scenario, lambda_r, cfg)
        self.config = self.core.config
        self.num_envs = N = self.core.num_envs
        self.info_every_step = bool(info_every_step)
        self.metadata = {"autoreset_mode": mode, "render_modes": []}
        self.render_mode = None
        self.single_observation_space = gym.spaces.Box(-1.0, 1.0, (self.core.obs_dim,),
                                                       np.float32)  # fmt: skip
        self.single_action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, N)
        self.action_space = batch_space(self.single_action_space, N)
        self._ended = np.zeros(N, dtype=bool)  # finished at the last step, not yet reset
        self._was_reset = False

    @property
    def autoreset_mode(self) -> AutoresetMode:
        return self.metadata["autoreset_mode"]

    # ----------------------------------------------------------------------------------------
    def reset(self, *, seed: int | list[int | None] | None = None,
              options: dict[str, Any] | None = None):  # fmt: skip
        """Reset every env (or, with ``options={"reset_mask": mask}``, those where mask is
        True); returns (obs (N, D), infos)."""
        N, core = self.num_envs, self.core
        seeds = self._seeds(seed)
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if options:  # the single env takes none either (PathColav3dEnv.reset_options)
            unknown = ", ".join(sorted(map(str, options)))
            raise ValueError(f"unknown reset option(s) {unknown}; valid keys: reset_mask")
        if mask is None:
            mask = np.ones(N, dtype=bool)
        elif not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_ and mask.shape == (N,)):
            raise ValueError(f"options['reset_mask'] must be a bool array of shape ({N},)")
        elif not mask.any():
            raise ValueError("options['reset_mask'] must select at least one env")
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(mask):
            if seeds[i] is not None:
                core.seed_env(i, seeds[i])
            core.reset_env(i)
            infos = self._add_info(infos, core.info(i), i)
        self._ended[mask] = False
        self._was_reset = True
        return core.obs.copy(), infos

    def _seeds(self, seed) -> list[int | None]:
        N = self.num_envs
        if seed is None:
            return [None] * N
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            if not 0 <= seed <= 2**63 - 1 - N:
                raise ValueError(f"seed must be an integer in [0, 2**63 - num_envs), got {seed}")
            return [int(seed) + i for i in range(N)]
        if isinstance(seed, (list, tuple)) and len(seed) == N:
            if all(s is None or (isinstance(s, (int, np.integer)) and not isinstance(s, bool)
                                 and s >= 0) for s in seed):  # fmt: skip
                return [None if s is None else int(s) for s in seed]
        raise ValueError(f"seed must be None, an integer >= 0 or a list of {N} such seeds "
                         f"(or None), got {seed!r}")  # fmt: skip

    def step(self, actions):
        """One step of every env (module docstring: autoreset); returns (obs, rewards,
        terminations, truncations, infos)."""
        if not self._was_reset:
            raise gym.error.ResetNeeded("cannot call step() before reset()")
        core, mode, every = self.core, self.autoreset_mode, self.info_every_step
        ended = self._ended
        infos: dict[str, Any] = {}
        restarted = np.zeros(0, dtype=np.int64)
        if ended.any():
            if mode == AutoresetMode.DISABLED:
                first = int(np.flatnonzero(ended)[0])
                raise gym.error.ResetNeeded(
                    f"env {first} has ended (autoreset_mode disabled): reset it with "
                    "reset(options={'reset_mask': mask}) before stepping it")  # fmt: skip
            restarted = np.flatnonzero(ended)  # next-step: these reset instead of stepping
            for i in restarted:
                core.reset_env(i)
            obs, reward, terminated, truncated = core.step(actions, active=~ended)
        else:
            obs, reward, terminated, truncated = core.step(actions)
        done = terminated | truncated
        rewards = reward.astype(np.float64)  # copies (the core's buffers are reused)
        terminations, truncations = terminated.copy(), truncated.copy()
        finished = np.flatnonzero(done)
        if mode == AutoresetMode.SAME_STEP:
            for i in finished:
                final = {"final_obs": obs[i].copy(), "final_info": core.info(i, True)}
                infos = self._add_info(infos, final, i)
                core.reset_env(i)
            if every:
                for i in range(self.num_envs):
                    infos = self._add_info(infos, core.info(i), i)
        elif every:
            for i in range(self.num_envs):
                infos = self._add_info(infos, core.info(i, bool(done[i])), i)
        else:
            for i in finished:
                infos = self._add_info(infos, core.info(i, True), i)
        if mode != AutoresetMode.SAME_STEP:
            ended[:] = done  # (the restarted did not step: done is False for them)
        return core.obs.copy(), rewards, terminations, truncations, infos


def renamed_vector_env(renamed_to: str, **kwargs) -> AUVVectorEnv:
    """The vector entry point of an old id (`auv3d.envs.ENV_ALIASES`), with the
    `DeprecationWarning` of `auv3d.envs.gym_env.renamed_env`."""
    import warnings

    from auv3d.envs import ENV_ALIASES

    old = next((o for o, n in ENV_ALIASES.items() if n == renamed_to), "this id")
    warnings.warn(f"{old} is now {renamed_to} (the same task); the old id will be removed",
                  DeprecationWarning, stacklevel=3)  # fmt: skip
    return AUVVectorEnv(**kwargs)
