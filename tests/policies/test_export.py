"""export.py: the ONNX actor equals the PyTorch policy it came from."""

from __future__ import annotations

import json

import numpy as np
import pytest

from auv3d.cli import main

ort = pytest.importorskip("onnxruntime")


def _recorded_observations(n: int = 1000) -> np.ndarray:
    from auv3d.envs.vec_env import AUVVecEnv

    env = AUVVecEnv(50, "expert", seed=3)
    obs = [env.reset()]
    rng = np.random.default_rng(0)
    while sum(len(o) for o in obs) < n:
        obs.append(env.step(rng.uniform(-1, 1, (50, 2)))[0])
    return np.concatenate(obs)[:n]


@pytest.mark.parametrize(
    ("net_arch", "act"), [([64, 64], "tanh"), ([32], "relu"), ([16, 8], "elu")]
)
def test_onnx_matches_the_pytorch_policy(tmp_path, net_arch, act):
    import torch
    from stable_baselines3 import PPO

    from auv3d.envs.vec_env import AUVVecEnv
    from auv3d.policies.export import export_onnx
    from auv3d.policies.policy import export_policy

    fn = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU, "elu": torch.nn.ELU}[act]
    model = PPO(
        "MlpPolicy",
        AUVVecEnv(2, "beginner", seed=0),
        n_steps=8,
        batch_size=16,
        seed=1,
        device="cpu",
        policy_kwargs={"net_arch": net_arch, "activation_fn": fn},
    )
    with torch.no_grad():  # a policy whose actions reach the bounds, so the clip is exercised
        model.policy.action_net.weight.mul_(1000.0)
    export_policy(model, tmp_path / "pol", {"lambda_r": 0.5})
    onnx_file = export_onnx(tmp_path / "pol", tmp_path / "pol.onnx")
    obs = _recorded_observations()
    sess = ort.InferenceSession(str(onnx_file))
    ours = sess.run(["action"], {"observation": obs})[0]
    torch_actions = model.predict(obs, deterministic=True)[0]
    np.testing.assert_allclose(ours, torch_actions, atol=1e-5, rtol=0)
    assert np.abs(torch_actions).max() == 1.0  # some actions are clipped
    single = sess.run(["action"], {"observation": obs[:1]})[0]
    np.testing.assert_allclose(single[0], torch_actions[0], atol=1e-5)
    meta = sess.get_modelmeta().custom_metadata_map
    assert json.loads(meta["obs_names"])[9] == "chi_err" and meta["obs_dim"] == "78"
    assert json.loads(meta["training"]) == {"lambda_r": 0.5}
    inp, out = sess.get_inputs()[0], sess.get_outputs()[0]
    assert (inp.name, inp.shape[1], out.name, out.shape[1]) == ("observation", 78, "action", 2)


def test_cli_export_and_errors(tmp_path, capsys):
    from stable_baselines3 import PPO

    from auv3d.envs.vec_env import AUVVecEnv
    from auv3d.policies.policy import export_policy

    model = PPO("MlpPolicy", AUVVecEnv(2, "beginner", seed=0), n_steps=8, batch_size=16,
                device="cpu")  # fmt: skip
    export_policy(model, tmp_path / "pol")
    assert main(["export", str(tmp_path / "pol"), "--onnx", str(tmp_path / "a.onnx")]) == 0
    assert (tmp_path / "a.onnx").stat().st_size > 1000
    assert main(["export", str(tmp_path / "pol"), "--onnx", str(tmp_path / "a.bin")]) == 2
    assert ".onnx" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "nope"), "--onnx", str(tmp_path / "b.onnx")]) == 2
    assert "not found" in capsys.readouterr().err


def test_onnx_applies_the_observation_normalization(tmp_path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from auv3d.envs.vec_env import AUVVecEnv
    from auv3d.policies.export import export_onnx
    from auv3d.policies.policy import export_policy

    venv = VecNormalize(AUVVecEnv(8, "expert", seed=2), clip_obs=4.0)
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=16, seed=1, device="cpu")
    venv.reset()
    rng = np.random.default_rng(0)
    for _ in range(40):
        venv.step(rng.uniform(-1, 1, (8, 2)))
    export_policy(model, tmp_path / "pol", vec_normalize=venv)
    sess = ort.InferenceSession(str(export_onnx(tmp_path / "pol", tmp_path / "pol.onnx")))
    obs = _recorded_observations(500)
    ours = sess.run(["action"], {"observation": obs})[0]
    expected = model.predict(venv.normalize_obs(obs), deterministic=True)[0]
    np.testing.assert_allclose(ours, expected, atol=1e-5, rtol=0)
    unnormalized = model.predict(obs, deterministic=True)[0]
    assert np.abs(unnormalized - expected).max() > 1e-4  # the normalisation matters here
