"""`GatherRolloutBuffer` yields SB3's minibatches to the bit, so PPO trains the same."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.buffers import RolloutBuffer

from auv3d.training.buffers import GatherRolloutBuffer


def _filled(cls, seed: int = 0):
    rng = np.random.default_rng(seed)
    obs_space = gym.spaces.Box(-1.0, 1.0, (5,), np.float32)
    act_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
    buf = cls(16, obs_space, act_space, device="cpu", n_envs=3)
    for _ in range(16):
        buf.add(rng.standard_normal((3, 5)).astype(np.float32),
                rng.standard_normal((3, 2)).astype(np.float32), rng.standard_normal(3),
                rng.random(3) < 0.1, torch.as_tensor(rng.standard_normal((3, 1))),
                torch.as_tensor(rng.standard_normal(3)))  # fmt: skip
    buf.compute_returns_and_advantage(torch.as_tensor(rng.standard_normal((3, 1))),
                                      rng.random(3) < 0.5)  # fmt: skip
    return buf


def test_minibatches_are_sb3s_to_the_bit():
    ours, sb3 = _filled(GatherRolloutBuffer), _filled(RolloutBuffer)
    for epoch in range(3):  # tensors are made once a rollout and reused by every epoch
        # SB3's `get` permutes with NumPy's global generator: seed it alike for both
        np.random.seed(epoch)  # noqa: NPY002
        a = list(ours.get(10))
        np.random.seed(epoch)  # noqa: NPY002
        b = list(sb3.get(10))
        assert len(a) == len(b) == 5  # 48 samples: four of 10 and the rest
        for x, y in zip(a, b, strict=True):
            for name, t, u in zip(x._fields, x, y, strict=True):
                assert t.shape == u.shape and t.dtype == u.dtype, name
                assert torch.equal(t, u), name


def test_ppo_trains_the_same_to_the_bit():
    """Three rollouts of three epochs: a minibatch from a stale rollout would show."""

    def trained(buffer_class):
        model = PPO("MlpPolicy", gym.make("Pendulum-v1"), n_steps=64, batch_size=16, n_epochs=3,
                    seed=3, device="cpu", rollout_buffer_class=buffer_class)  # fmt: skip
        model.learn(192)
        return model.policy.state_dict()

    ours, sb3 = trained(GatherRolloutBuffer), trained(RolloutBuffer)
    assert ours.keys() == sb3.keys()
    for key in ours:
        assert torch.equal(ours[key], sb3[key]), key
