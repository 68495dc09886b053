"""Trained policies in a shareable, no-pickle format, and a NumPy runtime for them.

A policy is two files side by side:

* ``policy.npz``: the actor's weights as plain float32 arrays (`numpy.load(...,
  allow_pickle=False)` reads them; nothing is unpickled);
* ``policy.json``: format and version, architecture (hidden sizes, activation), the observation
  layout it was trained on (names and size), action bounds, spec version, training summary, the
  resolved `EnvConfig` it was trained in (``env_config``, with ``env_id``), the SHA-256 of
  the weights file (``weights_sha256``) and the SHA-256 of the whole policy
  (``policy_sha256``: the weights file and every other field of policy.json, see
  `policy_digest`), so that an edit of either file is refused on loading.

A policy trained on normalised observations (SB3's `VecNormalize`) carries the running mean
and variance in ``policy.npz`` (``obs_mean``, ``obs_var``) and the clip and epsilon in
``policy.json`` (``obs_normalization``); the runtime applies them exactly as `VecNormalize`
does, so the policy takes the environment's raw observation.

`load_policy(path)` reads only the arrays policy.json announces, with the shapes it announces
(float arrays only; anything else in the archive is refused before it is decompressed), and
gives a `Policy` whose `predict(obs, deterministic=True)` matches the SB3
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

from auv3d.envs.observation import OBS_NAMES, policy_obs_names
from auv3d.envs.stacking import FrameStack

__all__ = ["FORMAT", "Policy", "actor_layers", "export_policy", "load_policy", "policy_digest",
           "seal_policy"]  # fmt: skip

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
        self.path: Path | None = None  # the folder it was loaded from (`load_policy` sets it)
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
        # v1 frame stacking (envs.stacking): the network takes `frames` observations; predict
        # accepts one (and stacks them itself, resetting on episode_start) or the stack
        ob = (meta.get("env_config") or {}).get("observation") or {}
        self.frames, self.stride = int(ob.get("frame_stack", 1)), int(ob.get("frame_stride", 1))
        names = list(meta["obs_names"])
        self.frame_names = names[len(names) - len(names) // self.frames :]
        self._stack: FrameStack | None = None

    def __repr__(self) -> str:
        return (f"Policy(hidden={self.meta['hidden_sizes']}, activation={self.meta['activation']}, "
                f"obs_dim={self.obs_dim})")  # fmt: skip

    @property
    def env_config(self):
        """The `EnvConfig` the policy was trained in (None for policies saved without it)."""
        data = self.meta.get("env_config")
        if data is None:
            return None
        from auv3d.envs.config import EnvConfig, from_dict, upgrade_recorded

        return from_dict(EnvConfig, upgrade_recorded(data))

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
        raw = np.asarray(obs)
        if raw.dtype.kind not in "fiu":  # complex, strings, objects, booleans: not cast silently
            raise ValueError(f"observation must be real numbers, got dtype {raw.dtype}")
        obs = raw.astype(np.float32)
        if lambda_r is not None:
            names = self.meta["obs_names"]
            if "lambda_r" not in names:
                raise ValueError("lambda_r given, but this policy does not observe lambda_r")
            if not 0.0 <= float(lambda_r) <= 1.0:
                raise ValueError(f"lambda_r must be in [0, 1], got {lambda_r}")
            obs = obs.copy()
            k = self.frame_names.index("lambda_r")  # in the newest frame
            obs[..., k if obs.shape[-1] == len(self.frame_names) else names.index("lambda_r")] = (
                float(lambda_r)
            )
        if self.frames > 1 and obs.shape[-1:] == (len(self.frame_names),) and obs.ndim in (1, 2):
            obs = self._stacked(obs, episode_start)
        if obs.shape[-1:] != (self.obs_dim,) or obs.ndim not in (1, 2):
            d = self.obs_dim
            raise ValueError(f"observation must have shape ({d},) or (N, {d}), got {obs.shape}")
        if not np.isfinite(obs).all():
            raise ValueError("observation contains NaN or inf")
        with np.errstate(over="ignore", invalid="ignore"):  # reported below, as one error
            mean = self.action_mean(obs)
        if not deterministic:
            rng = rng or np.random.default_rng()
            mean = mean + np.exp(self.log_std) * rng.standard_normal(mean.shape).astype(np.float32)
        if not np.isfinite(mean).all():  # the network's fault, not the environment's
            raise ValueError("the policy's network gave NaN or inf actions (its float32 sums "
                             "overflowed) for a finite observation")  # fmt: skip
        return np.clip(mean, self.action_low, self.action_high), None

    def _stacked(self, obs: np.ndarray, episode_start) -> np.ndarray:
        """One frame per stream (D,) or (N, D) -> the stack the network takes; streams start
        anew where `episode_start` is true, and all of them on the first call or a new N."""
        if not np.isfinite(obs).all():
            raise ValueError("observation contains NaN or inf")
        batch = np.atleast_2d(obs)
        n = batch.shape[0]
        st = self._stack
        if st is None or st.hist.shape[0] != n:
            st = self._stack = FrameStack(n, batch.shape[1], self.frames, self.stride)
            st.reset(slice(None), batch)
        else:
            st.push(batch)
            if episode_start is not None:
                rows = np.flatnonzero(np.broadcast_to(np.asarray(episode_start, bool), (n,)))
                st.reset(rows, batch[rows])
        out = st.stacked()
        return out[0] if obs.ndim == 1 else out


POLICY_FILES = ("policy.npz", "policy.json")
MAX_JSON_BYTES = 1 << 22  # [B] a policy.json is a few kB; refuse anything near this
MAX_PARAMETERS = 1 << 26  # actor weights; the shipped ones have ~10^4
MAX_WEIGHT = 1e4  # |W|, |b|: trained actors stay below 10; float32 sums of larger ones overflow
MAX_LOG_STD = 20.0  # |log_std|: exp(20) = 5e8 is already no policy
MAX_OBS_CLIP = 1e3  # normalised observations are clipped at 10 by default
ACTION_NAMES = ["rudder", "elevator"]
_NPY_HEADER_BYTES = 4096  # [B] allowance per array for the .npy header and the zip entry
_FLOATS = (np.float16, np.float32, np.float64)


def _sha256_update(h, path: Path):
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h


def _sha256(path: Path) -> str:
    return _sha256_update(hashlib.sha256(), path).hexdigest()


def policy_digest(npz: str | Path, meta: dict) -> str:
    """SHA-256 of a whole policy: the bytes of policy.npz, then policy.json's fields (all but
    ``policy_sha256`` itself) as canonical JSON (sorted keys, no spaces), so that
    re-indenting policy.json keeps the digest and changing any value changes it."""
    body = {k: v for k, v in meta.items() if k != "policy_sha256"}
    h = _sha256_update(hashlib.sha256(), Path(npz))
    h.update(b"\n" + json.dumps(body, sort_keys=True, separators=(",", ":")).encode())
    return h.hexdigest()


def seal_policy(folder: str | Path) -> Path:
    """Add ``policy_sha256`` to a policy folder written before auv3d hashed whole policies.

    Only for a policy whose weights still match its ``weights_sha256``; the folder must then
    load with `load_policy`."""
    folder = Path(folder)
    npz, js = folder / "policy.npz", folder / "policy.json"
    meta = json.loads(js.read_text())
    if meta.get("weights_sha256") != _sha256(npz):
        raise PolicyFormatError(f"{npz}: weights do not match policy.json; not sealing it")
    meta["policy_sha256"] = policy_digest(npz, meta)
    tmp = folder / "policy.tmp.json"
    tmp.write_text(json.dumps(meta, indent=2) + "\n")
    tmp.replace(js)
    load_policy(folder)
    return folder


def actor_layers(model) -> tuple[list, str]:
    """The actor of `model` (an SB3 PPO with an MLP policy): its linear layers, input to
    action mean (hidden layers, then `action_net`), and the name of their activation, one of
    the runtime's (`tanh` where there is no hidden layer). The layout the no-pickle format
    stores (`export_policy`) and fine-tuning copies back (`training.train`)."""
    import torch

    net = model.policy.mlp_extractor.policy_net
    layers = [m for m in net if isinstance(m, torch.nn.Linear)]
    acts = {type(m).__name__.lower() for m in net if not isinstance(m, torch.nn.Linear)}
    if len(acts) > 1 or not acts <= set(_ACTIVATIONS):
        raise ValueError(f"cannot export activation(s) {acts}; supported: {sorted(_ACTIVATIONS)}")
    return [*layers, model.policy.action_net], acts.pop() if acts else "tanh"


def export_policy(model, out_dir: str | Path, summary: dict | None = None, env_config=None,
                  vec_normalize=None) -> Path:  # fmt: skip
    """Write `model`'s actor (an SB3 PPO with an MLP policy) to out_dir/policy.{npz,json}.

    `env_config` (an `EnvConfig`) is stored so that evaluation rebuilds the training
    environment; `vec_normalize` (SB3 `VecNormalize` with `norm_obs`) adds its observation
    statistics."""
    import dataclasses

    policy = model.policy
    layers, activation = actor_layers(model)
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
        "activation": activation,
        "hidden_sizes": [int(lin.out_features) for lin in layers[:-1]],
        "obs_dim": int(layers[0].in_features),
        "act_dim": int(layers[-1].out_features),
        "obs_names": list(policy_obs_names(env_config)),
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
    meta = json.loads(json.dumps(meta))  # the digest is of what policy.json will hold
    meta["policy_sha256"] = policy_digest(npz, meta)
    js = out_dir / "policy.json"
    tmp_js = out_dir / "policy.tmp.json"
    tmp_js.write_text(json.dumps(meta, indent=2) + "\n")
    tmp_js.replace(js)
    return out_dir


def _policy_paths(path: Path) -> tuple[Path, Path, Path]:
    """(folder, policy.npz, policy.json) of a policy folder or of one of its two files."""
    if not path.exists():
        raise FileNotFoundError(f"policy not found: {path}")
    if path.is_dir():
        folder = path
    elif path.name in POLICY_FILES:
        folder = path.parent
    else:
        raise PolicyFormatError(
            f"{path}: not a policy file; give the policy folder or its policy.npz / policy.json"
        )
    npz, js = folder / "policy.npz", folder / "policy.json"
    for f in (npz, js):
        if not f.is_file():
            raise PolicyFormatError(f"{folder}: not a policy folder (missing {f.name})")
    return folder, npz, js


def _count(v, name: str, js: Path) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 1:
        raise PolicyFormatError(f"{js}: {name} must be a positive integer, got {v!r}")
    return v


def _expected_arrays(meta: dict, js: Path) -> dict[str, tuple[int, ...]]:
    """The arrays policy.json announces and their shapes: W0/b0 ... log_std (and obs_mean /
    obs_var for a normalised policy)."""
    hidden = meta.get("hidden_sizes")
    if not isinstance(hidden, list):
        raise PolicyFormatError(f"{js}: hidden_sizes must be a list, got {hidden!r}")
    sizes = [_count(meta.get("obs_dim"), "obs_dim", js)]
    sizes += [_count(h, "hidden_sizes entry", js) for h in hidden]
    sizes.append(_count(meta.get("act_dim"), "act_dim", js))
    n = _count(meta.get("n_layers"), "n_layers", js)
    if n != len(sizes) - 1:
        raise PolicyFormatError(
            f"{js}: n_layers {n} does not match hidden_sizes {hidden} (expected {len(sizes) - 1})"
        )
    shapes: dict[str, tuple[int, ...]] = {}
    for k in range(n):
        shapes[f"W{k}"] = (sizes[k + 1], sizes[k])
        shapes[f"b{k}"] = (sizes[k + 1],)
    shapes["log_std"] = (sizes[-1],)
    if meta.get("obs_normalization") is not None:
        shapes["obs_mean"] = shapes["obs_var"] = (sizes[0],)
    total = sum(math.prod(s) for s in shapes.values())
    if total > MAX_PARAMETERS:
        raise PolicyFormatError(f"{js}: announces {total:,} parameters (at most "
                                f"{MAX_PARAMETERS:,} are read)")  # fmt: skip
    return shapes


def _read_arrays(npz: Path, shapes: dict[str, tuple[int, ...]]) -> dict[str, np.ndarray]:
    """Exactly the announced arrays of `npz`, each checked (name, float dtype, shape) from its
    header before its data are decompressed; nothing else in the archive is read."""
    wanted = {f"{k}.npy": k for k in shapes}
    data = {}
    with zipfile.ZipFile(npz) as zf:
        names = zf.namelist()
        extra = sorted(set(names) - set(wanted))
        if extra or len(names) != len(set(names)):
            what = ", ".join(extra) if extra else "duplicate entries"
            raise ValueError(f"unexpected arrays {what} (a policy holds {', '.join(shapes)})")
        missing = [k for name, k in wanted.items() if name not in names]
        if missing:
            raise KeyError(f"missing arrays {', '.join(missing)}")
        for name, key in wanted.items():
            info = zf.getinfo(name)
            limit = math.prod(shapes[key]) * 8 + _NPY_HEADER_BYTES
            if info.file_size > limit:
                raise ValueError(f"{key} holds {info.file_size:,} bytes, more than its "
                                 f"announced shape {shapes[key]} needs")  # fmt: skip
            with zf.open(info) as fp:
                version = np.lib.format.read_magic(fp)
                read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                               else np.lib.format.read_array_header_2_0)  # fmt: skip
                shape, fortran, dtype = read_header(fp)
                if dtype.type not in _FLOATS:
                    raise ValueError(f"{key} is {dtype}, not a float array")
                if tuple(shape) != shapes[key]:
                    raise ValueError(f"{key} has shape {tuple(shape)}, policy.json announces "
                                     f"{shapes[key]}")  # fmt: skip
                nbytes = math.prod(shape) * dtype.itemsize
                raw = fp.read(nbytes)
                if len(raw) != nbytes:
                    raise ValueError(f"{key} is truncated")
            arr = np.frombuffer(raw, dtype=dtype)
            order = "F" if fortran else "C"
            data[key] = arr.reshape(shape, order=order).copy(order="C")
    return data


def _check_fields(meta: dict, js: Path) -> None:
    """The fields of policy.json that the digest cannot vouch for (a resealed policy passes
    it), cross-checked against each other and against the environment the policy flies in:
    action layout and bounds, normalisation numbers, env_id against env_config."""
    from auv3d.envs import ENV_ALIASES, ENV_IDS

    if meta.get("act_dim") != len(ACTION_NAMES) or meta.get("action_names") != ACTION_NAMES:
        raise PolicyFormatError(f"{js}: act_dim {meta.get('act_dim')!r} / action_names "
                                f"{meta.get('action_names')!r} are not the environment's "
                                f"{len(ACTION_NAMES)} actions {ACTION_NAMES}")  # fmt: skip
    if meta.get("obs_dim") != len(meta.get("obs_names") or ()):
        raise PolicyFormatError(f"{js}: obs_dim {meta.get('obs_dim')!r} does not match its "
                                f"{len(meta.get('obs_names') or ())} obs_names")  # fmt: skip
    for name, want in (("action_low", -1.0), ("action_high", 1.0)):
        v = meta.get(name)
        if not (isinstance(v, list) and len(v) == len(ACTION_NAMES)
                and all(type(x) in (int, float) and x == want for x in v)):  # fmt: skip
            raise PolicyFormatError(f"{js}: {name} must be the environment's action bound "
                                    f"{[want] * len(ACTION_NAMES)}, got {v!r}")  # fmt: skip
    norm = meta.get("obs_normalization")
    if norm is not None:
        if not isinstance(norm, dict) or set(norm) != {"clip", "epsilon"}:
            raise PolicyFormatError(f"{js}: obs_normalization must hold clip and epsilon, got "
                                    f"{norm!r}")  # fmt: skip
        for key, top in (("clip", MAX_OBS_CLIP), ("epsilon", 1.0)):
            v = norm[key]
            if type(v) not in (int, float) or not 0 < v <= top:
                raise PolicyFormatError(f"{js}: obs_normalization.{key} must be in (0, {top:g}],"
                                        f" got {v!r}")  # fmt: skip
    env_id, env_config = meta.get("env_id"), meta.get("env_config")
    if env_config is not None:
        want = ENV_IDS.get(env_config.get("version", "v0"))
        if ENV_ALIASES.get(env_id, env_id) != want:  # saved under an old id: the same task
            raise PolicyFormatError(
                f"{js}: env_id {env_id!r} does not match its env_config "
                f"(version {env_config.get('version', 'v0')!r}: {want})"
            )
    elif env_id is not None and env_id != ENV_IDS["v0"]:
        raise PolicyFormatError(f"{js}: env_id {env_id!r} without an env_config (a policy "
                                f"without one flies in {ENV_IDS['v0']})")  # fmt: skip


def load_policy(path: str | Path) -> Policy:
    """Load a policy folder (or its policy.npz / policy.json) without unpickling anything.

    Refused with a `PolicyFormatError` (a `ValueError`) naming the problem: any other file, a
    policy.json that is not this format or was edited after export (``policy_sha256``),
    weights that do not match it, arrays it does not announce, non-float arrays, arrays of
    other shapes, NaN or inf (weights, log_std, observation statistics), numbers beyond what
    a trained actor holds, and fields that contradict each other or the environment (action
    bounds other than the env's [-1, 1], an env_id that is not its env_config's): a policy
    edited and resealed (`seal_policy`) passes the digest, so the digest is not the check."""
    folder, npz, js = _policy_paths(Path(path))
    size = js.stat().st_size
    if size > MAX_JSON_BYTES:
        raise PolicyFormatError(f"{js}: {size:,} bytes, too large for a policy.json")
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
            expected = policy_obs_names(from_dict(EnvConfig, meta["env_config"]))
        except ConfigError as exc:
            raise PolicyFormatError(f"{js}: env_config is not valid here ({exc})") from None
    if meta.get("obs_names") != list(expected):
        raise PolicyFormatError(
            f"{js}: trained for another observation layout ({meta.get('obs_dim')} values); its "
            f"environment observes {len(expected)} values ({expected[0]} ... {expected[-1]})"
        )
    shapes = _expected_arrays(meta, js)
    size = npz.stat().st_size
    limit = sum(math.prod(s) * 8 + _NPY_HEADER_BYTES for s in shapes.values())
    if size > limit:
        raise PolicyFormatError(f"{npz}: {size:,} bytes, more than the arrays policy.json "
                                f"announces can take ({limit:,})")  # fmt: skip
    if meta.get("weights_sha256") != _sha256(npz):
        raise PolicyFormatError(f"{npz}: weights do not match policy.json (corrupt or replaced)")
    if "policy_sha256" not in meta:
        raise PolicyFormatError(
            f"{js}: no policy_sha256 (written before auv3d hashed whole policies); add it with "
            "auv3d.policies.policy.seal_policy(folder) if the folder is as exported"
        )
    if meta["policy_sha256"] != policy_digest(npz, meta):
        raise PolicyFormatError(
            f"{js}: edited after export (its fields and weights do not match policy_sha256)"
        )
    try:
        data = _read_arrays(npz, shapes)
        n = int(meta["n_layers"])
        weights = [(data[f"W{k}"], data[f"b{k}"]) for k in range(n)]
        log_std = data["log_std"]
        if meta["activation"] not in _ACTIVATIONS:
            raise KeyError(f"activation {meta['activation']}")
        norm = meta.get("obs_normalization")
        obs_mean = obs_var = None
        if norm is not None:
            obs_mean, obs_var = data["obs_mean"], data["obs_var"]
            for name, a in (("obs_mean", obs_mean), ("obs_var", obs_var)):
                if not np.isfinite(a).all():
                    raise ValueError(f"observation statistics: {name} contains NaN or inf")
            if not (obs_var >= 0).all():
                raise ValueError("observation statistics: obs_var must be >= 0")
            if not (float(norm["clip"]) > 0 and float(norm["epsilon"]) > 0):
                raise ValueError("obs_normalization needs clip > 0 and epsilon > 0")
    except (KeyError, ValueError, TypeError, OSError, EOFError, zipfile.BadZipFile,
            zlib.error) as exc:  # fmt: skip
        raise PolicyFormatError(f"{npz}: not a readable policy file ({exc})") from None
    for k, (W, b) in enumerate(weights):
        if not (np.isfinite(W).all() and np.isfinite(b).all()):
            raise PolicyFormatError(f"{npz}: layer {k} contains NaN or inf")
        if max(np.abs(W).max(initial=0.0), np.abs(b).max(initial=0.0)) > MAX_WEIGHT:
            raise PolicyFormatError(
                f"{npz}: layer {k} has weights beyond +-{MAX_WEIGHT:g} "
                "(no trained actor has them; float32 sums would overflow)"
            )
    if not all(math.isfinite(v) for v in log_std.tolist()):
        raise PolicyFormatError(f"{npz}: log_std contains NaN or inf")
    if np.abs(log_std).max() > MAX_LOG_STD:
        raise PolicyFormatError(f"{npz}: log_std beyond +-{MAX_LOG_STD:g}")
    _check_fields(meta, js)
    policy = Policy(weights, log_std, meta, obs_mean, obs_var)
    policy.path = folder
    return policy
