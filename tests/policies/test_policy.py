"""policy.py: the no-pickle export of an SB3 actor and its NumPy runtime.

The exported policy must act like the SB3 policy it came from (deterministic actions within
1e-5, for one observation and for batches, on random and real observations), and
`load_policy` must refuse, with a clear `ValueError`, anything that is not a policy written
for this observation layout, without ever unpickling.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO

from auv3d.envs.observation import OBS_NAMES
from auv3d.envs.vec_env import AUVVecEnv
from auv3d.policies.policy import (
    FORMAT,
    Policy,
    export_policy,
    load_policy,
    policy_digest,
    seal_policy,
)

OBS_DIM = len(OBS_NAMES)
ACTIVATIONS = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU, "elu": torch.nn.ELU}


def make_model(env, net_arch=(64, 64), activation="tanh", seed=0, log_std_init=0.0) -> PPO:
    """A PPO with separate actor and critic MLPs, as `auv3d.training.train` builds it."""
    return PPO(
        "MlpPolicy", env, n_steps=64, batch_size=64, seed=seed, device="cpu", verbose=0,
        policy_kwargs={"net_arch": {"pi": list(net_arch), "vf": list(net_arch)},
                       "activation_fn": ACTIVATIONS[activation], "log_std_init": log_std_init},
    )  # fmt: skip


@pytest.fixture(scope="module")
def env():
    return AUVVecEnv(8, "intermediate", seed=11)


@pytest.fixture(scope="module")
def observations(env) -> np.ndarray:
    """1,000 observations: 500 uniform in [-1, 1] and 500 from an env flown with random fins."""
    rng = np.random.default_rng(0)
    random_obs = rng.uniform(-1.0, 1.0, (500, OBS_DIM)).astype(np.float32)
    real = [env.reset()]
    for _ in range(500 // env.num_envs):
        obs, _, _, _ = env.step(rng.uniform(-1.0, 1.0, (env.num_envs, 2)))
        real.append(obs)
    real_obs = np.concatenate(real)[:500].astype(np.float32)
    assert real_obs.shape == (500, OBS_DIM) and np.isfinite(real_obs).all()
    assert real_obs.std(axis=0).max() > 0.01  # really a rollout, not 500 copies
    return np.concatenate([random_obs, real_obs])


@pytest.fixture(scope="module")
def exported(env, tmp_path_factory) -> Path:
    """A policy folder exported from a fresh [64, 64] tanh model."""
    out = tmp_path_factory.mktemp("policy")
    export_policy(make_model(env), out, {"total_steps": 123})
    return out


# --------------------------------------------------------------------------------------------
# The exported actor equals the SB3 actor
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "net_arch, activation",
    [
        ((32,), "tanh"),
        ((64, 64), "tanh"),
        ((64, 64), "relu"),
        ((16, 24, 8), "relu"),
        ((32, 32), "elu"),
    ],  # fmt: skip
)
def test_exported_actions_match_sb3(env, observations, tmp_path, net_arch, activation):
    model = make_model(env, net_arch, activation, seed=len(net_arch))
    export_policy(model, tmp_path)
    policy = load_policy(tmp_path)
    assert isinstance(policy, Policy)
    assert policy.meta["hidden_sizes"] == list(net_arch)
    assert policy.meta["activation"] == activation
    assert policy.meta["obs_dim"] == OBS_DIM and policy.meta["act_dim"] == 2

    expected, _ = model.predict(observations, deterministic=True)
    got, state = policy.predict(observations, deterministic=True)
    assert state is None
    assert got.shape == expected.shape == (len(observations), 2)
    np.testing.assert_allclose(got, expected, atol=1e-5, rtol=0)
    # the actions are not all (nearly) the same, so the comparison means something
    assert got.std(axis=0).min() > 1e-3

    for obs in observations[::97]:  # single (78,) observations
        one, _ = policy.predict(obs, deterministic=True)
        ref, _ = model.predict(obs, deterministic=True)
        assert one.shape == ref.shape == (2,)
        np.testing.assert_allclose(one, ref, atol=1e-5, rtol=0)


def test_saturated_actions_are_clipped_like_sb3(env, observations, tmp_path):
    """A large output layer drives the mean far outside [-1, 1]: both clip to the bounds."""
    model = make_model(env, (32,), "tanh", seed=5)
    with torch.no_grad():
        model.policy.action_net.weight.mul_(1000.0)  # SB3 initialises it with gain 0.01
    export_policy(model, tmp_path)
    policy = load_policy(tmp_path)
    got, _ = policy.predict(observations)
    expected, _ = model.predict(observations, deterministic=True)
    np.testing.assert_allclose(got, expected, atol=1e-5, rtol=0)
    assert np.mean(np.abs(got) == 1.0) > 0.3  # clipping is exercised
    assert got.min() >= -1.0 and got.max() <= 1.0
    raw = policy.action_mean(observations)
    assert np.abs(raw).max() > 2.0


def test_load_accepts_folder_or_either_file(exported, observations):
    ref, _ = load_policy(exported).predict(observations[:50])
    for p in (exported / "policy.npz", exported / "policy.json", str(exported)):
        got, _ = load_policy(p).predict(observations[:50])
        np.testing.assert_array_equal(got, ref)


def test_metadata(exported):
    meta = json.loads((exported / "policy.json").read_text())
    assert meta["format"] == FORMAT
    assert meta["obs_names"] == list(OBS_NAMES)
    assert meta["action_low"] == [-1.0, -1.0] and meta["action_high"] == [1.0, 1.0]
    assert meta["training"] == {"total_steps": 123}
    assert (
        meta["weights_sha256"] == hashlib.sha256((exported / "policy.npz").read_bytes()).hexdigest()
    )
    with np.load(exported / "policy.npz", allow_pickle=False) as f:
        assert all(f[k].dtype == np.float32 for k in f.files)
        assert set(f.files) == {"W0", "b0", "W1", "b1", "W2", "b2", "log_std"}
    assert not list(exported.glob("*.tmp*"))  # no temporary files left behind


def test_stochastic_actions_use_log_std(env, tmp_path):
    model = make_model(env, (32,), "tanh", seed=3, log_std_init=-2.0)
    export_policy(model, tmp_path)
    policy = load_policy(tmp_path)
    np.testing.assert_allclose(policy.log_std, model.policy.log_std.detach().numpy(), atol=0)
    obs = np.zeros((20_000, OBS_DIM), dtype=np.float32)
    mean = policy.action_mean(obs[:1])[0]
    a1, _ = policy.predict(obs, deterministic=False, rng=np.random.default_rng(1))
    a2, _ = policy.predict(obs, deterministic=False, rng=np.random.default_rng(1))
    np.testing.assert_array_equal(a1, a2)  # seeded
    np.testing.assert_allclose(a1.mean(axis=0), mean, atol=0.01)
    np.testing.assert_allclose(a1.std(axis=0), np.exp(-2.0), rtol=0.05)


@pytest.mark.parametrize(
    "obs", [np.zeros(OBS_DIM - 1), np.zeros((3, OBS_DIM + 1)), np.zeros((2, 3, OBS_DIM))]
)
def test_predict_rejects_wrong_shapes(exported, obs):
    with pytest.raises(ValueError, match=r"shape \(78,\) or \(N, 78\)"):
        load_policy(exported).predict(obs)


def test_predict_rejects_nan(exported):
    obs = np.zeros((4, OBS_DIM))
    obs[2, 5] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        load_policy(exported).predict(obs)


def test_export_refuses_unsupported_activation(env, tmp_path):
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, device="cpu",
                policy_kwargs={"net_arch": [8], "activation_fn": torch.nn.LeakyReLU})  # fmt: skip
    with pytest.raises(ValueError, match="activation"):
        export_policy(model, tmp_path)
    assert not (tmp_path / "policy.json").exists()


# --------------------------------------------------------------------------------------------
# load_policy refuses what is not a policy for this layout
# --------------------------------------------------------------------------------------------


def _copy(exported: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "p"
    shutil.copytree(exported, dst)
    return dst


def _edit_json(folder: Path, reseal: bool = True, **changes) -> None:
    """Change policy.json's fields; `reseal` recomputes policy_sha256 (as a deliberate
    re-export would), so that the checks after the hash are reached."""
    js = folder / "policy.json"
    meta = json.loads(js.read_text())
    meta.update(changes)
    if reseal:
        meta["policy_sha256"] = policy_digest(folder / "policy.npz", meta)
    js.write_text(json.dumps(meta))


def _rehash(folder: Path) -> None:
    """Make policy.json's sha256 match policy.npz (so the later checks are reached)."""
    _edit_json(
        folder, weights_sha256=hashlib.sha256((folder / "policy.npz").read_bytes()).hexdigest()
    )


def _rewrite_npz(folder: Path, allow_pickle: bool = False, **arrays) -> None:
    with np.load(folder / "policy.npz") as f:
        data = {k: f[k] for k in f.files}
    data.update(arrays)
    with open(folder / "policy.npz", "wb") as fh:
        np.savez(fh, **data)
    _rehash(folder)


def test_missing_path(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope"):
        load_policy(tmp_path / "nope")


def test_folder_without_policy_files(tmp_path):
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(ValueError, match="not a policy folder.*policy.npz"):
        load_policy(tmp_path)


def test_folder_missing_json(exported, tmp_path):
    p = _copy(exported, tmp_path)
    (p / "policy.json").unlink()
    with pytest.raises(ValueError, match="missing policy.json"):
        load_policy(p)


@pytest.mark.parametrize("keep", [0, 100, "half"])
def test_truncated_npz_detected_by_hash(exported, tmp_path, keep):
    p = _copy(exported, tmp_path)
    raw = (p / "policy.npz").read_bytes()
    (p / "policy.npz").write_bytes(raw[: len(raw) // 2 if keep == "half" else keep])
    with pytest.raises(ValueError, match="weights do not match"):
        load_policy(p)


@pytest.mark.parametrize("damage", ["truncate", "garble", "not_a_zip"])
def test_corrupt_npz_with_matching_hash(exported, tmp_path, damage):
    """A damaged weights file whose hash was (re)computed must still read as a ValueError,
    not as zipfile's or numpy's own exceptions."""
    p = _copy(exported, tmp_path)
    raw = bytearray((p / "policy.npz").read_bytes())
    if damage == "truncate":
        raw = raw[: len(raw) // 2]
    elif damage == "garble":  # flip bytes inside the first array's data, size unchanged
        for i in range(400, 600):
            raw[i] ^= 0xFF
    else:
        raw = bytearray(b"this is not an npz file at all" * 10)
    (p / "policy.npz").write_bytes(bytes(raw))
    _rehash(p)
    with pytest.raises(ValueError, match="policy.npz"):
        load_policy(p)


@pytest.mark.parametrize("text", ["{not json", "", "\xff\xfe"])
def test_invalid_json(exported, tmp_path, text):
    p = _copy(exported, tmp_path)
    (p / "policy.json").write_bytes(text.encode("latin-1"))
    with pytest.raises(ValueError, match="policy.json"):
        load_policy(p)


def test_json_not_an_object(exported, tmp_path):
    p = _copy(exported, tmp_path)
    (p / "policy.json").write_text("[1, 2, 3]")
    with pytest.raises(ValueError, match="not an auv3d policy"):
        load_policy(p)


def test_other_format(exported, tmp_path):
    p = _copy(exported, tmp_path)
    _edit_json(p, format="sb3-zip")
    with pytest.raises(ValueError, match="not an auv3d policy.*sb3-zip"):
        load_policy(p)


def test_other_format_version(exported, tmp_path):
    p = _copy(exported, tmp_path)
    _edit_json(p, format_version=2)
    with pytest.raises(ValueError, match="format version 2 is not supported"):
        load_policy(p)


@pytest.mark.parametrize(
    "obs_names",
    [list(OBS_NAMES)[:-1], list(OBS_NAMES)[::-1], [*OBS_NAMES, "extra"], None],
)
def test_other_observation_layout(exported, tmp_path, obs_names):
    p = _copy(exported, tmp_path)
    _edit_json(p, obs_names=obs_names)
    with pytest.raises(ValueError, match="another observation layout"):
        load_policy(p)


def test_obs_dim_inconsistent_with_weights(exported, tmp_path):
    p = _copy(exported, tmp_path)
    _edit_json(p, obs_dim=OBS_DIM + 2)
    with pytest.raises(ValueError, match=rf"W0 has shape \(64, {OBS_DIM}\), policy.json announces"):
        load_policy(p)


def test_weights_replaced(exported, env, tmp_path):
    """Weights of another (valid) policy under this policy.json: the hash catches it."""
    p = _copy(exported, tmp_path)
    other = tmp_path / "other"
    export_policy(make_model(env, (64, 64), "tanh", seed=99), other)
    shutil.copy(other / "policy.npz", p / "policy.npz")
    with pytest.raises(ValueError, match="weights do not match"):
        load_policy(p)


def test_missing_array(exported, tmp_path):
    p = _copy(exported, tmp_path)
    with np.load(p / "policy.npz") as f:
        data = {k: f[k] for k in f.files if k != "W1"}
    with open(p / "policy.npz", "wb") as fh:
        np.savez(fh, **data)
    _rehash(p)
    with pytest.raises(ValueError, match="not a readable policy file"):
        load_policy(p)


def test_nan_weights(exported, tmp_path):
    p = _copy(exported, tmp_path)
    with np.load(p / "policy.npz") as f:
        w = f["W1"].copy()
    w[0, 0] = np.nan
    _rewrite_npz(p, W1=w)
    with pytest.raises(ValueError, match="layer 1 contains NaN"):
        load_policy(p)


def test_wrong_output_size(exported, tmp_path):
    p = _copy(exported, tmp_path)
    _edit_json(p, act_dim=3)
    with pytest.raises(ValueError, match=r"W2 has shape \(2, 64\), policy.json announces \(3, 64"):
        load_policy(p)


def test_unknown_activation(exported, tmp_path):
    p = _copy(exported, tmp_path)
    _edit_json(p, activation="gelu")
    with pytest.raises(ValueError, match="gelu"):
        load_policy(p)


# --------------------------------------------------------------------------------------------
# Only the policy's own files, only its announced float arrays, the whole policy hashed
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["train_config.toml", "selection.json", "notes.txt"])
def test_other_files_of_a_policy_folder_are_not_policies(exported, tmp_path, name):
    p = _copy(exported, tmp_path)
    (p / name).write_text("x = 1\n")
    with pytest.raises(ValueError, match=f"{name}: not a policy file; give the policy folder"):
        load_policy(p / name)


def test_policy_json_edit_is_detected(exported, tmp_path, observations):
    p = _copy(exported, tmp_path)
    _edit_json(p, reseal=False, action_low=[-0.1, -0.1])
    with pytest.raises(ValueError, match="edited after export"):
        load_policy(p)
    # re-indenting keeps the canonical digest: the same policy loads
    q = _copy(exported, tmp_path / "q")
    meta = json.loads((q / "policy.json").read_text())
    (q / "policy.json").write_text(json.dumps(meta, indent=8))
    ref, _ = load_policy(exported).predict(observations[:20])
    np.testing.assert_array_equal(load_policy(q).predict(observations[:20])[0], ref)


def test_unsealed_policy_is_refused_until_sealed(exported, tmp_path, observations):
    p = _copy(exported, tmp_path)
    meta = json.loads((p / "policy.json").read_text())
    del meta["policy_sha256"]
    (p / "policy.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="no policy_sha256.*seal_policy"):
        load_policy(p)
    seal_policy(p)
    ref, _ = load_policy(exported).predict(observations[:20])
    np.testing.assert_array_equal(load_policy(p).predict(observations[:20])[0], ref)
    # sealing refuses weights that do not match weights_sha256
    with open(p / "policy.npz", "ab") as fh:
        fh.write(b"junk")
    with pytest.raises(ValueError, match="weights do not match"):
        seal_policy(p)


def test_shipped_agents_are_sealed():
    root = Path(__file__).parents[2] / "agents"
    folders = sorted(j.parent for j in root.rglob("policy.json"))
    assert len(folders) >= 20
    for f in folders:
        assert load_policy(f).meta["policy_sha256"]


@pytest.mark.parametrize("dtype", [np.int64, np.int8, np.bool_, np.complex64, np.uint16])
def test_non_float_weights_are_refused(exported, tmp_path, dtype):
    p = _copy(exported, tmp_path)
    with np.load(p / "policy.npz") as f:
        w = f["W0"]
    _rewrite_npz(p, W0=w.astype(dtype))
    with pytest.raises(ValueError, match=f"W0 is {np.dtype(dtype)}, not a float array"):
        load_policy(p)


def test_unexpected_array_is_refused(exported, tmp_path):
    p = _copy(exported, tmp_path)
    _rewrite_npz(p, extra=np.zeros(3, np.float32))
    with pytest.raises(ValueError, match="unexpected arrays extra.npy"):
        load_policy(p)


def test_huge_compressed_array_is_refused_without_decompressing(exported, tmp_path):
    """A 400 MB array of zeros compresses to ~0.4 MB: refused before it is inflated."""
    import tracemalloc
    import zipfile

    p = _copy(exported, tmp_path)
    with zipfile.ZipFile(p / "policy.npz", "a", compression=zipfile.ZIP_DEFLATED) as zf:
        with zf.open("extra.npy", "w", force_zip64=True) as fh:
            header = np.lib.format.header_data_from_array_1_0(np.zeros(1, np.float32))
            header["shape"] = (100_000_000,)
            np.lib.format.write_array_header_1_0(fh, header)
            block = bytes(1 << 20)
            for _ in range(400):
                fh.write(block)
    assert (p / "policy.npz").stat().st_size < 2_000_000
    _rehash(p)
    tracemalloc.start()
    with pytest.raises(ValueError, match="more than the arrays policy.json announces"):
        load_policy(p)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 20e6


def test_array_larger_than_announced_is_refused_from_its_header(exported, tmp_path):
    p = _copy(exported, tmp_path)
    with np.load(p / "policy.npz") as f:
        w = f["W0"]
    _rewrite_npz(p, W0=np.zeros((w.shape[0] + 1, w.shape[1]), np.float32))
    with pytest.raises(ValueError, match=r"W0 has shape \(65, .*\), policy.json announces"):
        load_policy(p)


def test_policy_json_announcing_huge_layers_is_refused(exported, tmp_path):
    p = _copy(exported, tmp_path)
    _edit_json(p, hidden_sizes=[100_000, 100_000])
    with pytest.raises(ValueError, match="announces 10,0.* parameters"):
        load_policy(p)


@pytest.mark.parametrize("field, value", [("n_layers", 5), ("hidden_sizes", "64"),
                                          ("obs_dim", -1), ("act_dim", 2.5)])  # fmt: skip
def test_inconsistent_architecture_fields(exported, tmp_path, field, value):
    p = _copy(exported, tmp_path)
    _edit_json(p, **{field: value})
    with pytest.raises(ValueError, match=field):
        load_policy(p)


class _Payload:
    """Unpickling this creates a file: proof that something was unpickled."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_never_unpickles(exported, tmp_path):
    p = _copy(exported, tmp_path)
    sentinel = tmp_path / "unpickled"
    obj = np.empty(1, dtype=object)
    obj[0] = _Payload(str(sentinel))
    _rewrite_npz(p, W1=obj)
    # the payload works: loading with pickles allowed would run it
    with np.load(p / "policy.npz", allow_pickle=True) as f:
        f["W1"]
    assert sentinel.exists()
    sentinel.unlink()
    with pytest.raises(ValueError, match="policy.npz"):
        load_policy(p)
    assert not sentinel.exists()


# --------------------------------------------------------------------------------------------
# Observation normalisation (VecNormalize) and the environment the policy carries
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def normalized(tmp_path_factory):
    """A model behind VecNormalize whose running statistics have moved away from (0, 1)."""
    from stable_baselines3.common.vec_env import VecNormalize

    venv = VecNormalize(AUVVecEnv(8, "intermediate", seed=5), clip_obs=3.0)
    model = make_model(venv, (32, 32), "tanh", seed=3)
    venv.reset()
    rng = np.random.default_rng(1)
    for _ in range(60):
        venv.step(rng.uniform(-1, 1, (8, 2)))
    out = tmp_path_factory.mktemp("normalized")
    export_policy(model, out, vec_normalize=venv)
    return model, venv, out


def test_normalized_policy_takes_raw_observations(normalized, observations):
    model, venv, out = normalized
    policy = load_policy(out)
    assert policy.meta["obs_normalization"] == {"clip": 3.0, "epsilon": venv.epsilon}
    assert np.abs(venv.obs_rms.mean).max() > 0.05  # the statistics are not the identity
    expected, _ = model.predict(venv.normalize_obs(observations), deterministic=True)
    got, _ = policy.predict(observations)
    np.testing.assert_allclose(got, expected, atol=1e-5, rtol=0)
    # without the statistics the actions differ: the runtime really applies them
    plain, _ = model.predict(observations, deterministic=True)
    assert np.abs(plain - expected).max() > 1e-3
    z = policy.normalize(observations)
    assert z.min() >= -3.0 and z.max() <= 3.0 and np.mean(np.abs(z) == 3.0) > 0


def test_normalization_statistics_are_checked(normalized, tmp_path):
    _, _, out = normalized
    bad = tmp_path / "bad"
    shutil.copytree(out, bad)
    with np.load(bad / "policy.npz") as f:
        arrays = {k: f[k] for k in f.files}
    arrays["obs_var"] = -np.ones_like(arrays["obs_var"])
    np.savez(bad / "policy.npz", **arrays)
    _rehash(bad)
    with pytest.raises(ValueError, match="observation statistics"):
        load_policy(bad)


def test_policy_carries_its_env_config(tmp_path):
    from auv3d.analysis.evaluate import evaluate
    from auv3d.envs.config import default_env_config
    from auv3d.envs.observation import obs_names

    cfg = default_env_config("v1").replace(
        reward={"lambda_r_range": [0.1, 0.9]}, observation={"lambda_r": True}
    )
    env = AUVVecEnv(4, "beginner", config=cfg, seed=0)
    assert (
        env.observation_space.shape == (len(obs_names(cfg)),) and obs_names(cfg)[-1] == "lambda_r"
    )
    export_policy(make_model(env), tmp_path, env_config=cfg)
    policy = load_policy(tmp_path)
    assert policy.meta["env_id"] == "auv3d/PathColav3dPlus-v1"
    assert policy.env_config == cfg
    assert policy.meta["obs_names"] == list(obs_names(cfg))
    # evaluate() rebuilds the policy's environment by default, and refuses another layout
    m, _ = evaluate(policy, "beginner", 2, 0, record=False)
    assert m["episodes"] == 2
    with pytest.raises(ValueError, match="environment it was trained in"):
        evaluate(policy, "beginner", 2, 0, config=default_env_config("v0"), record=False)
    # predict(lambda_r=...) sets the observed trade-off
    obs = env.reset()
    a1, _ = policy.predict(obs, lambda_r=0.1)
    a2, _ = policy.predict(obs, lambda_r=0.9)
    obs[:, -1] = 0.9
    np.testing.assert_array_equal(a2, policy.predict(obs)[0])
    assert not np.array_equal(a1, a2)
    with pytest.raises(ValueError, match="lambda_r must be in"):
        policy.predict(obs, lambda_r=1.5)


def test_lambda_r_refused_for_a_policy_that_does_not_observe_it(exported, observations):
    with pytest.raises(ValueError, match="does not observe lambda_r"):
        load_policy(exported).predict(observations[:2], lambda_r=0.5)


# --------------------------------------------------------------------------------------------
# Resealed but inconsistent policies (issue 21): the digest vouches for nothing once a policy
# is edited and resealed, so every field is cross-checked on its own
# --------------------------------------------------------------------------------------------

AGENT = Path(__file__).resolve().parents[2] / "agents" / "v0" / "lambda0.5"


def test_nan_observation_statistics_are_refused(normalized, tmp_path):
    """Case 13: a NaN obs_mean loaded, and predict() returned NaN."""
    _, _, out = normalized
    for key in ("obs_mean", "obs_var"):
        bad = tmp_path / key
        shutil.copytree(out, bad)
        with np.load(bad / "policy.npz") as f:
            value = f[key].copy()
        value[3] = np.nan
        _rewrite_npz(bad, **{key: value})
        with pytest.raises(ValueError, match=f"{key} contains NaN or inf"):
            load_policy(bad)


@pytest.mark.parametrize(
    ("changes", "pattern"),
    [
        # case 14: inverted bounds clipped every action to -1
        ({"action_low": [1.0, 1.0], "action_high": [-1.0, -1.0]},
         r"action_low must be the environment's action bound \[-1.0, -1.0\], got \[1.0, 1.0\]"),
        ({"action_high": [0.5, 1.0]}, r"action_high must be the environment's action bound"),
        ({"action_low": [-1.0, float("nan")]}, "action_low must be"),
        ({"action_low": "x"}, "action_low must be"),
        ({"action_names": ["thrust", "rudder"]}, "not the environment's 2 actions"),
        ({"obs_normalization": {"clip": 1e300, "epsilon": 1e-8}},
         r"obs_normalization.clip must be in \(0, 1000\]"),
    ],
)  # fmt: skip
def test_resealed_action_and_normalisation_fields_are_checked(exported, normalized, tmp_path,
                                                             changes, pattern):  # fmt: skip
    p = _copy(normalized[2] if "obs_normalization" in changes else exported, tmp_path)
    _edit_json(p, **changes)
    with pytest.raises(ValueError, match=pattern):
        load_policy(p)


@pytest.mark.parametrize(
    ("env_id", "version", "pattern"),
    [
        (
            "CartPole-v1",
            None,
            r"env_id 'CartPole-v1' does not match its env_config \(version "
            r"'v0': auv3d/PathColav3d-v0\)",
        ),  # case 15
        (
            "auv3d/PathColav3d-v0",
            "v1",
            "env_id 'auv3d/PathColav3d-v0' does not match its env_config",
        ),  # case 16: a v0 id beside a v1 config
        (None, None, "env_id None does not match"),
    ],
)
def test_env_id_is_checked_against_the_env_config(tmp_path, env_id, version, pattern):
    p = tmp_path / "p"
    shutil.copytree(AGENT, p, ignore=shutil.ignore_patterns("seeds"))
    meta = json.loads((p / "policy.json").read_text())
    assert meta["env_id"] == "auv3d/PathColav3d-v0"
    changes = {"env_id": env_id}
    if version == "v1":  # the same numbers as a v1 config: the same observation, valid
        changes["env_config"] = dict(meta["env_config"], version="v1")
    _edit_json(p, **changes)
    with pytest.raises(ValueError, match=pattern):
        load_policy(p)


def test_env_id_without_env_config_must_be_v0(exported, tmp_path):
    p = _copy(exported, tmp_path)
    _edit_json(p, env_id="CartPole-v1")
    with pytest.raises(ValueError, match="env_id 'CartPole-v1' without an env_config"):
        load_policy(p)
    _edit_json(p, env_id="auv3d/PathColav3d-v0")
    assert load_policy(p).meta["env_id"] == "auv3d/PathColav3d-v0"


def test_weights_that_overflow_float32_are_refused_and_predict_never_nan(exported, tmp_path):
    p = _copy(exported, tmp_path)
    with np.load(p / "policy.npz") as f:
        w = f["W2"].copy()
    w[:] = 1e30
    _rewrite_npz(p, W2=w)
    with pytest.raises(ValueError, match=r"layer 2 has weights beyond \+-10000"):
        load_policy(p)
    # a runtime built by hand from such weights says so instead of handing out NaN
    policy = load_policy(exported)
    W0, b0 = policy.weights[0]
    policy.weights[0] = (np.full_like(W0, 3e38), b0)
    policy.weights[1] = (
        np.where(
            np.arange(policy.weights[1][0].size).reshape(policy.weights[1][0].shape) % 2,
            3e38,
            -3e38,
        ).astype(np.float32),
        policy.weights[1][1],
    )
    with pytest.raises(ValueError, match="network gave NaN or inf actions"):
        policy.predict(np.full(OBS_DIM, 0.5, dtype=np.float32))


@pytest.mark.parametrize("dtype", [complex, object, bool, str])
def test_predict_refuses_non_real_observations(exported, dtype):
    """A complex observation lost its imaginary part behind a ComplexWarning."""
    with pytest.raises(ValueError, match="observation must be real numbers"):
        load_policy(exported).predict(np.zeros(OBS_DIM, dtype=dtype))
