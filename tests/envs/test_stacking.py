"""envs/stacking.py: frame stacking, a v1 observation option. Training's StackedVecEnv and the
policy runtime's stacking give the same stacks from the same episodes; a one-frame actor
starting a stacked run acts as before; export and ONNX carry the stack."""

from __future__ import annotations

import numpy as np
import pytest

from auv3d.envs.config import default_env_config
from auv3d.envs.observation import obs_names, policy_obs_names
from auv3d.envs.stacking import FrameStack, stacked_names
from auv3d.envs.vec_env import AUVVecEnv, StackedVecEnv


def test_frames_are_taken_stride_apart_oldest_first():
    fs = FrameStack(1, 2, frames=3, stride=2)
    fs.reset(slice(None), np.array([[0.0, 0.0]]))
    for t in range(1, 8):
        fs.push(np.array([[t, -t]], dtype=np.float32))
    # at t = 7 the frames are t = 3, 5, 7
    np.testing.assert_array_equal(fs.stacked()[0], [3, -3, 5, -5, 7, -7])
    fs.reset([0], np.array([[9.0, 9.0]]))
    np.testing.assert_array_equal(fs.stacked()[0], [9] * 6)


def test_stacked_names_end_with_the_newest_frame():
    names = stacked_names(("a", "b"), 3, 2)
    assert names == ("a@-4", "b@-4", "a@-2", "b@-2", "a", "b")


def _stacked_config(frames=3, stride=2):
    return default_env_config("v1").replace(observation={"frame_stack": frames,
                                                         "frame_stride": stride})  # fmt: skip


def test_v0_refuses_frame_stacking_and_bad_values_are_errors():
    from auv3d.envs.config import EnvConfig

    with pytest.raises(ValueError, match="observation.frame_stack: v1 options"):
        EnvConfig().replace(observation={"frame_stack": 2})
    with pytest.raises(ValueError, match="frame_stack must be an integer in"):
        _stacked_config(frames=0)


def test_training_stack_equals_the_policy_runtime_stack():
    """Episodes of a StackedVecEnv (with resets) stacked by the wrapper and, from the same raw
    observations and episode starts, by `Policy._stacked`: the same arrays."""
    from auv3d.policies.policy import Policy

    cfg = _stacked_config().replace(episode={"max_steps": 100})  # 20 decisions an episode
    env = StackedVecEnv(AUVVecEnv(3, "beginner", config=cfg, seed=4), 3, 2)
    names = policy_obs_names(cfg)
    d = len(names)
    stack = {"observation": {"frame_stack": 3, "frame_stride": 2}}
    meta = {"activation": "tanh", "obs_dim": d, "action_low": [-1, -1], "action_high": [1, 1],
            "obs_names": list(names), "env_config": stack}  # fmt: skip
    policy = Policy([(np.zeros((2, d), np.float32), np.zeros(2, np.float32))],
                    np.zeros(2, np.float32), meta)  # fmt: skip
    assert policy.frame_names == list(obs_names(cfg))
    stacked = env.reset()
    raw = env.venv.core.obs.copy()
    start = np.ones(3, bool)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(120):
        np.testing.assert_array_equal(policy._stacked(raw, start), stacked)
        stacked, _, done, _ = env.step(rng.uniform(-1, 1, (3, 2)))
        raw, start = env.venv.core.obs.copy(), done.copy()
        ends += int(done.sum())
    assert stacked.shape == (3, d)
    assert ends >= 9  # every env went through several resets


def test_a_one_frame_actor_starts_a_stacked_run_unchanged(tmp_path):
    """`init_policy` from a one-frame actor: the newest frame gets its weights, older frames
    zero; the stacked actor then acts as the one-frame one whatever the older frames hold."""
    from auv3d.policies.policy import load_policy
    from auv3d.training.train import _init_actor, _make_model, resolve_config

    src = load_policy("agents/v1/lambda0.5/seeds/seed0")
    cfg = resolve_config("v1", overrides=["env.observation.frame_stack=3", "num_envs=2",
                                          "ppo.n_steps=8", "ppo.batch_size=16"])  # fmt: skip
    env = StackedVecEnv(AUVVecEnv(2, "beginner", config=cfg.env, seed=0), 3, 1)
    model = _make_model(cfg, env, None)
    _init_actor(model, "agents/v1/lambda0.5/seeds/seed0", cfg.env)
    obs = np.random.default_rng(1).uniform(-1, 1, (5, src.obs_dim)).astype(np.float32)
    older = np.random.default_rng(2).uniform(-1, 1, (5, 2 * src.obs_dim)).astype(np.float32)
    act, _ = model.predict(np.hstack([older, obs]), deterministic=True)
    np.testing.assert_allclose(act, src.predict(obs)[0], atol=1e-5)


def test_stacked_policy_exports_and_onnx_matches(tmp_path):
    pytest.importorskip("onnxruntime")
    import onnxruntime as ort

    from auv3d.policies.export import export_onnx
    from auv3d.policies.policy import export_policy, load_policy
    from auv3d.training.train import _make_model, resolve_config

    cfg = resolve_config("v1", overrides=["env.observation.frame_stack=2", "num_envs=2",
                                          "ppo.n_steps=8", "ppo.batch_size=16"])  # fmt: skip
    env = StackedVecEnv(AUVVecEnv(2, "beginner", config=cfg.env, seed=0), 2, 1)
    model = _make_model(cfg, env, None)
    export_policy(model, tmp_path / "p", env_config=cfg.env)
    p = load_policy(tmp_path / "p")
    assert (p.frames, p.stride, p.obs_dim) == (2, 1, 2 * len(p.frame_names))
    x = np.random.default_rng(0).uniform(-1, 1, (4, p.obs_dim)).astype(np.float32)
    np.testing.assert_allclose(p.predict(x)[0], model.predict(x, deterministic=True)[0],
                               atol=1e-5)  # fmt: skip
    sess = ort.InferenceSession(str(export_onnx(p, tmp_path / "p.onnx")))
    meta = sess.get_modelmeta().custom_metadata_map
    assert meta["frame_stack"] == "2"
    np.testing.assert_allclose(sess.run(["action"], {"observation": x})[0], p.predict(x)[0],
                               atol=1e-5)  # fmt: skip
