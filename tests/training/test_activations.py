"""The training policies' tanh (`auv3d.training.activations.Tanh`) is tanh."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import torch

from auv3d.envs.vec_env import AUVVecEnv
from auv3d.policies.policy import actor_layers, export_policy, load_policy
from auv3d.training.activations import Tanh
from auv3d.training.train import _make_model, resolve_config


def test_values_and_gradient_are_tanh_s():
    x = torch.cat([torch.linspace(-30.0, 30.0, 20001), torch.tensor([0.0, 1e-30, -1e-8, 88.0])])
    y = Tanh()(x)
    assert y.dtype == torch.float32
    np.testing.assert_allclose(y.numpy(), np.tanh(x.double().numpy()), rtol=0, atol=2e-7)
    assert Tanh()(torch.tensor([0.0])).item() == 0.0
    assert torch.isnan(Tanh()(torch.tensor([float("nan")]))).all()
    xr = x.clone().requires_grad_()
    Tanh()(xr).sum().backward()
    np.testing.assert_allclose(xr.grad.numpy(), 1 - np.tanh(x.double().numpy()) ** 2, atol=5e-7)
    xd = torch.randn(6, 5, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    assert torch.autograd.gradcheck(Tanh(), (xd.requires_grad_(),))


def test_a_training_model_uses_it_and_exports_as_tanh():
    cfg = resolve_config("v1", overrides=[], threads=1)
    model = _make_model(cfg, AUVVecEnv(4, "beginner", config=cfg.env, seed=0),
                        Path(tempfile.mkdtemp()))  # fmt: skip
    assert any(isinstance(m, Tanh) for m in model.policy.mlp_extractor.policy_net)
    assert model.policy.optimizer.param_groups[0]["fused"]
    assert actor_layers(model)[1] == "tanh"
    with tempfile.TemporaryDirectory() as tmp:
        policy = load_policy(export_policy(model, Path(tmp) / "p", env_config=cfg.env))
        obs = np.random.default_rng(0).normal(size=(200, model.observation_space.shape[0]))
        want, _ = model.predict(obs.astype(np.float32), deterministic=True)
        got, _ = policy.predict(obs, deterministic=True)
    np.testing.assert_allclose(got, want, atol=1e-5)
