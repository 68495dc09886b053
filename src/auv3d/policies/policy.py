"""Trained policies in a shareable, no-pickle format, and a NumPy runtime for them.

A policy is two files side by side:

* ``policy.npz``: the actor's weights as plain float32 arrays (`numpy.load(...,
  allow_pickle=False)` reads them; nothing is unpickled);
* ``policy.json``: format and version, architecture (hidden sizes, activation), the observation
  layout it was trained on (names and size), action bounds, spec version, training summary, the
  resolved `EnvConfig` it was trained in (``env_config``, with ``env_id``) and the SHA-256 of
  the weights file.

A policy trained on normalised observations (SB3's `VecNormalize`) carries the running mean
and variance in ``policy.npz`` (``obs_mean``, ``obs_var``) and the clip and epsilon in
``policy.json`` (``obs_normalization``); the runtime applies them exactly as `VecNormalize`
does, so the policy takes the environment's raw observation.

`load_policy(path)` gives a `Policy` whose `predict(obs, deterministic=True)` matches the SB3
policy it came from (Gaussian actor: the mean, clipped to the action bounds) for one (78,) or a
batch (N, 78) of observations, with NumPy only.
"""

from __future__ import annotations

import hashlib
import json
import math
import zipfile
import zlib
from pathlib import Path

import numpy as np

from auv3d.envs.observation import OBS_NAMES, obs_names

__all__ = ["FORMAT", "Policy", "export_policy", "load_policy"]

FORMAT = "auv3d-policy"
FORMAT_VERSION = 1
SPEC_VERSION = "MODEL.md 2026-12"
_ACTIVATIONS = {
    "tanh": np.tanh,
    "relu": lambda z: np.maximum(z, 0.0),
    "elu": lambda z: np.where(z > 0, z, np.expm1(np.minimum(z, 0.0))),
}


class PolicyFormatError(ValueError):
    """A file that is not a readable auv3d policy, or one made for another layout."""


class Policy:
    """An MLP actor: obs -> hidden layers (activation) -> action mean; log_std for sampling."""

    def __init__(self, weights: list[tuple[np.ndarray, np.ndarray]], log_std: np.ndarray,
                 meta: dict, obs_mean: np.ndarray | None = None,
                 obs_var: np.ndarray | None = None) -> None:  # fmt: skip
        self.weights = weights
        self.log_std = log_std
        self.meta = meta
        norm = meta.get("obs_normalization")
        self.obs_mean = self.obs_std = None
        if norm is not None:
            self.obs_mean = np.asarray(obs_mean, dtype=np.float32)
            self.obs_std = np.sqrt(np.asarray(obs_var, np.float64) + norm["epsilon"]).astype(
                np.float32
            )
            self.obs_clip = float(norm["clip"])
        self.activation = _ACTIVATIONS[meta["activation"]]
        self.obs_dim = int(meta["obs_dim"])
        self.action_low = np.asarray(meta["action_low"], dtype=np.float32)
        self.action_high = np.asarray(meta["action_high"], dtype=np.float32)

    def __repr__(self) -> str:
        return (f"Policy(hidden={self.meta['hidden_sizes']}, activation={self.meta['activation']}, "
                f"obs_dim={self.obs_dim})")  # fmt: skip

    @property
    def env_config(self):
        """The `EnvConfig` the policy was trained in (None for policies saved without it)."""
        data = self.meta.get("env_config")
        if data is None:
            return None
        from auv3d.envs.config import EnvConfig, from_dict

        return from_dict(EnvConfig, data)

    def normalize(self, obs) -> np.ndarray:
        """The network's input: obs normalised as in training (unchanged without statistics)."""
        z = np.asarray(obs, dtype=np.float32)
        if self.obs_mean is None:
            return z
        return np.clip((z - self.obs_mean) / self.obs_std, -self.obs_clip, self.obs_clip)

    def action_mean(self, obs) -> np.ndarray:
        z = self.normalize(obs)
        for W, b in self.weights[:-1]:
            z = self.activation(z @ W.T + b)
        W, b = self.weights[-1]
        return z @ W.T + b

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True,
                rng: np.random.Generator | None = None,
                lambda_r: float | None = None):  # fmt: skip
        """(actions, None) like SB3's `predict`: obs (D,) -> (2,), (N, D) -> (N, 2).

        `lambda_r` sets the trade-off of a lambda-conditioned policy (one that observes
        ``lambda_r``): the observation's lambda_r entry is replaced by it."""
        obs = np.asarray(obs, dtype=np.float32)
        if lambda_r is not None:
            names = self.meta["obs_names"]
            if "lambda_r" not in names:
                raise ValueError("lambda_r given, but this policy does not observe lambda_r")
            if not 0.0 <= float(lambda_r) <= 1.0:
                raise ValueError(f"lambda_r must be in [0, 1], got {lambda_r}")
            obs = obs.copy()
            obs[..., names.index("lambda_r")] = float(lambda_r)
        if obs.shape[-1:] != (self.obs_dim,) or obs.ndim not in (1, 2):
            d = self.obs_dim
            raise ValueError(f"observation must have shape ({d},) or (N, {d}), got {obs.shape}")
        if not np.isfinite(obs).all():
            raise ValueError("observation contains NaN or inf")
        mean = self.action_mean(obs)
        if not deterministic:
            rng = rng or np.random.default_rng()
            mean = mean + np.exp(self.log_std) * rng.standard_normal(mean.shape).astype(np.float32)
        return np.clip(mean, self.action_low, self.action_high), None


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def export_policy(model, out_dir: str | Path, summary: dict | None = None, env_config=None,
                  vec_normalize=None) -> Path:  # fmt: skip
    """Write `model`'s actor (an SB3 PPO with an MLP policy) to out_dir/policy.{npz,json}.

    `env_config` (an `EnvConfig`) is stored so that evaluation rebuilds the training
    environment; `vec_normalize` (SB3 `VecNormalize` with `norm_obs`) adds its observation
    statistics."""
    import dataclasses

    import torch

    policy = model.policy
    layers = [m for m in policy.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)]
    acts = {type(m).__name__.lower() for m in policy.mlp_extractor.policy_net
            if not isinstance(m, torch.nn.Linear)}  # fmt: skip
    if len(acts) > 1 or not acts <= set(_ACTIVATIONS):
        raise ValueError(f"cannot export activation(s) {acts}; supported: {sorted(_ACTIVATIONS)}")
    layers.append(policy.action_net)
    arrays = {}
    for k, lin in enumerate(layers):
        arrays[f"W{k}"] = lin.weight.detach().cpu().numpy().astype(np.float32)
        arrays[f"b{k}"] = lin.bias.detach().cpu().numpy().astype(np.float32)
    arrays["log_std"] = policy.log_std.detach().cpu().numpy().astype(np.float32)
    normalization = None
    if vec_normalize is not None and vec_normalize.norm_obs:
        arrays["obs_mean"] = np.asarray(vec_normalize.obs_rms.mean, dtype=np.float64)
        arrays["obs_var"] = np.asarray(vec_normalize.obs_rms.var, dtype=np.float64)
        normalization = {"clip": float(vec_normalize.clip_obs),
                         "epsilon": float(vec_normalize.epsilon)}  # fmt: skip
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    npz = out_dir / "policy.npz"
    tmp = out_dir / "policy.tmp.npz"
    np.savez(tmp, **arrays)
    tmp.replace(npz)
    space = model.action_space
    meta = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "spec": SPEC_VERSION,
        "algorithm": type(model).__name__,
        "activation": acts.pop() if acts else "tanh",
        "hidden_sizes": [int(lin.out_features) for lin in layers[:-1]],
        "obs_dim": int(layers[0].in_features),
        "act_dim": int(layers[-1].out_features),
        "obs_names": list(obs_names(env_config)),
        "obs_normalization": normalization,
        "action_names": ["rudder", "elevator"],
        "action_low": np.asarray(space.low, dtype=float).tolist(),
        "action_high": np.asarray(space.high, dtype=float).tolist(),
        "n_layers": len(layers),
        "weights_sha256": _sha256(npz),
        "training": summary or {},
    }
    if env_config is not None:
        meta["env_id"] = env_config.env_id
        meta["env_config"] = dataclasses.asdict(env_config)
    if len(meta["obs_names"]) != meta["obs_dim"]:
        raise ValueError(f"the model observes {meta['obs_dim']} values, but its environment "
                         f"config gives {len(meta['obs_names'])} names")  # fmt: skip
    js = out_dir / "policy.json"
    tmp_js = out_dir / "policy.tmp.json"
    tmp_js.write_text(json.dumps(meta, indent=2) + "\n")
    tmp_js.replace(js)
    return out_dir


def load_policy(path: str | Path) -> Policy:
    """Load a policy folder (or its policy.npz / policy.json) without unpickling anything."""
    path = Path(path)
    folder = path if path.is_dir() else path.parent
    npz, js = folder / "policy.npz", folder / "policy.json"
    if not path.exists():
        raise FileNotFoundError(f"policy not found: {path}")
    for f in (npz, js):
        if not f.is_file():
            raise PolicyFormatError(f"{folder}: not a policy folder (missing {f.name})")
    try:
        meta = json.loads(js.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise PolicyFormatError(f"{js}: not valid JSON ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        fmt = meta.get("format") if isinstance(meta, dict) else None
        raise PolicyFormatError(f"{js}: not an auv3d policy (format {fmt!r})")
    if meta.get("format_version") != FORMAT_VERSION:
        version = meta.get("format_version")
        raise PolicyFormatError(
            f"{js}: policy format version {version} is not supported (reads {FORMAT_VERSION})"
        )
    expected = OBS_NAMES
    if meta.get("env_config") is not None:
        from auv3d.envs.config import ConfigError, EnvConfig, from_dict

        try:
            expected = obs_names(from_dict(EnvConfig, meta["env_config"]))
        except ConfigError as exc:
            raise PolicyFormatError(f"{js}: env_config is not valid here ({exc})") from None
    if meta.get("obs_names") != list(expected):
        raise PolicyFormatError(
            f"{js}: trained for another observation layout ({meta.get('obs_dim')} values); its "
            f"environment observes {len(expected)} values ({expected[0]} ... {expected[-1]})"
        )
    if meta.get("weights_sha256") != _sha256(npz):
        raise PolicyFormatError(f"{npz}: weights do not match policy.json (corrupt or replaced)")
    try:
        with np.load(npz, allow_pickle=False) as f:
            data = {k: f[k] for k in f.files}
        n = int(meta["n_layers"])
        weights = [(data[f"W{k}"], data[f"b{k}"]) for k in range(n)]
        log_std = data["log_std"]
        if meta["activation"] not in _ACTIVATIONS:
            raise KeyError(f"activation {meta['activation']}")
        norm = meta.get("obs_normalization")
        obs_mean = obs_var = None
        if norm is not None:
            obs_mean, obs_var = data["obs_mean"], data["obs_var"]
            d = int(meta["obs_dim"])
            if obs_mean.shape != (d,) or obs_var.shape != (d,) or not (obs_var >= 0).all():
                raise ValueError("observation statistics do not match obs_dim")
            if not (float(norm["clip"]) > 0 and float(norm["epsilon"]) > 0):
                raise ValueError("obs_normalization needs clip > 0 and epsilon > 0")
    except (KeyError, ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise PolicyFormatError(f"{npz}: not a readable policy file ({exc})") from None
    prev = int(meta["obs_dim"])
    for k, (W, b) in enumerate(weights):
        if W.ndim != 2 or W.shape[1] != prev or b.shape != (W.shape[0],):
            raise PolicyFormatError(
                f"{npz}: layer {k} has inconsistent shapes {W.shape}, {b.shape}"
            )
        if not (np.isfinite(W).all() and np.isfinite(b).all()):
            raise PolicyFormatError(f"{npz}: layer {k} contains NaN or inf")
        prev = W.shape[0]
    if prev != int(meta["act_dim"]) or not all(math.isfinite(v) for v in log_std.tolist()):
        raise PolicyFormatError(f"{npz}: output layer does not match act_dim {meta['act_dim']}")
    return Policy(weights, log_std, meta, obs_mean, obs_var)
