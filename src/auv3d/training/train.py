"""Curriculum training with Stable-Baselines3 PPO on the batched environment (model §9).

    auv3d train --lambda-r 0.5 --seed 0 [--preset default|paper] [--config train.toml]
                [--set ppo.learning_rate=3e-4 ...] [--total-steps N] [--out runs/NAME]
    auv3d train --resume runs/NAME

A run folder holds: ``config.toml`` (the resolved `TrainConfig`), ``meta.json`` (seed, package
version, git revision, command), ``tb/`` (TensorBoard: SB3's losses and episode reward, plus
``episode/success_rate``, ``collision_rate``, ``mean_tracking_error_m`` and the stage),
``episodes.csv`` (one row per finished episode), ``checkpoints/`` (``last.zip`` every
`checkpoint_every` steps and at Ctrl-C or SIGTERM, ``stage<k>_<name>.zip`` at each stage's end,
written to a temporary file and renamed), ``state.json`` (stage and step counters), ``policy/``
(the final actor in the no-pickle format of `auv3d.policies.policy`) and ``.lock``.

Stages are numbered from 1 everywhere a person reads them: the console ("stage 1/5"),
episodes.csv, TensorBoard's ``curriculum/stage``, state.json and the checkpoint names.

One run at a time per folder: ``.lock`` is held (``flock``) while a run trains, with its PID
and host in it for the message; the kernel drops the lock when the process ends, even by
``kill -9``, so a lock left by a dead run is stale and simply taken over. A new run refuses a
folder that is not empty. On resume, episodes.csv is cut back to the checkpoint's step count,
and an interrupt (Ctrl-C, or SIGTERM from a scheduler) checkpoints only the steps the model
has been updated on.

Promotion: ``fixed`` trains each stage for its step budget; ``adaptive`` promotes as soon as
the success rate over the last `window` episodes reaches `threshold`, at most the budget.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from auv3d import __version__
from auv3d.common.config import parse_override, set_nested
from auv3d.common.files import safe_filename
from auv3d.common.threads import TORCH_THREADS, available_cpus, set_threads, threading_layer
from auv3d.envs.config import (
    MAX_NUM_ENVS,
    ConfigError,
    EnvConfig,
    dump_toml,
    env_dict,
    from_dict,
    merge_dicts,
    read_toml,
)
from auv3d.world.scenarios import LEVELS

__all__ = [
    "CurriculumConfig",
    "NormalizeConfig",
    "PPOConfig",
    "TrainConfig",
    "resolve_config",
    "train",
]

PRESET_DIR = Path(__file__).parents[1] / "presets"
PRESETS = ("default", "paper", "v1", "robust", "smoke")
# `auv3d train --help`: what each preset is (tests/test_cli.py checks that it names them all)
PRESET_HELP = (
    "default (v0, auv3d's PPO), paper (v0, the paper's PPO), v1 (the v1 task), "
    "robust (v1 at sensor noise 1, randomised vehicle), smoke (a minute-long check)"
)


@dataclass(frozen=True)
class PPOConfig:
    """Stable-Baselines3 PPO hyperparameters (names as in `stable_baselines3.PPO`)."""

    learning_rate: float = 3e-4
    n_steps: int = 256
    """Rollout length per environment."""
    batch_size: int = 1024
    n_epochs: int = 10
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    net_arch: tuple[int, ...] = (64, 64)
    """Hidden layers of the actor and of the critic (separate networks)."""
    activation: str = "tanh"
    log_std_init: float = 0.0
    lr_schedule: str = "constant"
    """'constant', or 'linear': from learning_rate down to learning_rate * lr_final_fraction
    over the whole curriculum (not per stage)."""
    lr_final_fraction: float = 0.0
    """Linear schedule: the learning rate at the last step, as a fraction of the first."""
    use_sde: bool = False
    """Generalised state-dependent exploration (Raffin et al. 2022) instead of white noise."""
    sde_sample_freq: int = -1
    """gSDE: resample the exploration matrix every this many steps (-1: once per rollout)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.learning_rate) and self.learning_rate > 0):
            raise ValueError(f"learning_rate must be > 0, got {self.learning_rate}")
        for name in ("n_steps", "batch_size", "n_epochs"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("gamma", "gae_lambda"):
            if not 0 < getattr(self, name) <= 1:
                raise ValueError(f"{name} must be in (0, 1], got {getattr(self, name)}")
        # written so that NaN fails too (it compares false with everything)
        if not (math.isfinite(self.clip_range) and self.clip_range > 0):
            raise ValueError(f"clip_range must be finite and > 0, got {self.clip_range}")
        for name in ("ent_coef", "vf_coef"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {getattr(self, name)}")
        if not (math.isfinite(self.max_grad_norm) and self.max_grad_norm > 0):
            raise ValueError(f"max_grad_norm must be finite and > 0, got {self.max_grad_norm}")
        if not self.net_arch or any(h < 1 for h in self.net_arch):
            raise ValueError(
                f"net_arch must be a non-empty list of positive sizes, got {self.net_arch}"
            )
        if self.activation not in ("tanh", "relu", "elu"):
            raise ValueError(f"activation must be tanh, relu or elu, got {self.activation!r}")
        if self.lr_schedule not in ("constant", "linear"):
            raise ValueError(
                f"lr_schedule must be 'constant' or 'linear', got {self.lr_schedule!r}"
            )
        if not 0.0 <= self.lr_final_fraction <= 1.0:  # NaN fails here too
            raise ValueError(f"lr_final_fraction must be in [0, 1], got {self.lr_final_fraction}")
        if not math.isfinite(self.log_std_init):
            raise ValueError(f"log_std_init must be finite, got {self.log_std_init}")


@dataclass(frozen=True)
class NormalizeConfig:
    """Running normalisation of observations and rewards (SB3 `VecNormalize`).

    The observation statistics are frozen into the exported policy, whose runtime applies
    them; reward normalisation only rescales what the critic learns."""

    obs: bool = False
    reward: bool = False
    clip_obs: float = 10.0
    clip_reward: float = 10.0

    def __post_init__(self) -> None:
        for name in ("clip_obs", "clip_reward"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v}")

    @property
    def enabled(self) -> bool:
        return self.obs or self.reward


@dataclass(frozen=True)
class CurriculumConfig:
    """Stages and the promotion rule."""

    stages: tuple[str, ...] = LEVELS
    """Scenario of each stage, in order (names or TOML files)."""
    steps: tuple[int, ...] = (300_000, 450_000, 600_000, 750_000, 900_000)
    """Step budget of each stage (the cap under the adaptive rule)."""
    rule: str = "fixed"
    """'fixed' (train each stage for its budget) or 'adaptive' (promote on success rate)."""
    window: int = 100
    """Adaptive rule: episodes in the success-rate window (K)."""
    threshold: float = 0.8
    """Adaptive rule: promote when the success rate over the window reaches this."""

    def __post_init__(self) -> None:
        if not self.stages:
            raise ValueError("curriculum.stages must not be empty")
        if len(self.steps) != len(self.stages):
            raise ValueError(f"curriculum.steps has {len(self.steps)} budgets for "
                             f"{len(self.stages)} stages")  # fmt: skip
        if any(s < 1 for s in self.steps):
            raise ValueError(f"curriculum.steps must be positive, got {list(self.steps)}")
        if self.rule not in ("fixed", "adaptive"):
            raise ValueError(f"curriculum.rule must be 'fixed' or 'adaptive', got {self.rule!r}")
        if self.window < 1 or not 0 < self.threshold <= 1:  # NaN fails too
            raise ValueError("curriculum.window >= 1 and 0 < threshold <= 1 required")


@dataclass(frozen=True)
class TrainConfig:
    """A training run: PPO, curriculum and the environment (a separate `EnvConfig` tree)."""

    preset: str = "default"
    seed: int = 0
    num_envs: int = 64
    """Environments in the batched VecEnv."""
    threads: int = 0
    """numba threads; 0 = from the machine (the CPUs this process may use, see
    `auv3d.common.threads`); torch and BLAS keep one. A run's config.toml records the count
    it used (meta.json also what was asked). 1 makes a run bit-reproducible."""
    total_steps: int = 0
    """If > 0, scale every stage's budget so that they add up to this."""
    checkpoint_every: int = 200_000
    """Steps between periodic checkpoints."""
    init_policy: str = ""
    """A policy folder (the no-pickle format, e.g. `agents/v1/lambda0.5/seeds/seed1`) whose
    actor starts this run: fine-tuning. Its layers, activation and observation must be this
    run's; the critic and the optimiser start fresh (the format keeps only the actor)."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    normalize: NormalizeConfig = field(default_factory=NormalizeConfig)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    env: EnvConfig = field(default_factory=EnvConfig)

    def __post_init__(self) -> None:
        if not 1 <= self.num_envs <= MAX_NUM_ENVS:
            raise ValueError(f"num_envs must be >= 1 and <= {MAX_NUM_ENVS:,}, got {self.num_envs}")
        if self.threads < 0:
            raise ValueError(f"threads must be >= 0, got {self.threads}")
        if self.total_steps < 0:
            raise ValueError(f"total_steps must be >= 0, got {self.total_steps}")
        if self.checkpoint_every < 1:
            raise ValueError(f"checkpoint_every must be >= 1, got {self.checkpoint_every}")
        if self.seed < 0:
            raise ValueError(f"seed must be >= 0, got {self.seed}")

    @property
    def rollout(self) -> int:
        """Env-steps per PPO update (n_steps x num_envs): the unit a stage trains in."""
        return self.ppo.n_steps * self.num_envs

    def stage_budgets(self) -> list[int]:
        """Step budget per stage. With `total_steps`, the budgets are whole rollouts in
        proportion to `curriculum.steps` that add up to `total_steps` rounded once to whole
        rollouts (at least one rollout per stage), so that the run trains what was asked."""
        steps = list(self.curriculum.steps)
        if not self.total_steps:
            return steps
        rollout = self.rollout
        n = len(steps)
        total = max(round(self.total_steps / rollout), n)
        # one rollout each, the rest shared in proportion (largest remainders get the leftovers)
        quotas = [(total - n) * s / sum(steps) for s in steps]
        counts = [1 + math.floor(q) for q in quotas]
        order = sorted(range(n), key=lambda i: (math.floor(quotas[i]) - quotas[i], i))
        for i in order[: total - sum(counts)]:
            counts[i] += 1
        return [c * rollout for c in counts]


# --------------------------------------------------------------------------------------------
# Configuration resolution
# --------------------------------------------------------------------------------------------


def resolve_config(preset: str = "default", config_file: str | Path | None = None,
                   overrides: list[str] | None = None, **fields: Any) -> TrainConfig:  # fmt: skip
    """Preset < config file < --set overrides < explicit fields (lambda_r, seed, ...).

    Every step validates: unknown keys and bad values raise `ConfigError` naming them."""
    if preset not in PRESETS:
        raise ConfigError(f"unknown preset {preset!r}; choose from {', '.join(PRESETS)}")
    # Tables are kept as changes until the end: the env table changes the defaults of its
    # task version (v0: the spec's; v1: presets/env_v1.toml), whichever layer sets it.
    data = read_toml(PRESET_DIR / f"{preset}.toml")
    if config_file is not None:
        data = merge_dicts(data, read_toml(config_file))
        try:
            from_dict(TrainConfig, _with_env_defaults(data))  # errors in the file name the file
        except ConfigError as exc:
            raise ConfigError(f"{config_file}: {exc}") from None
    for item in overrides or []:
        keys, value = parse_override(item)
        set_nested(data, keys, value, item)
    lambda_r = fields.pop("lambda_r", None)
    if lambda_r is not None:
        set_nested(data, ["env", "reward", "lambda_r"], lambda_r, "lambda_r")
    data.update({k: v for k, v in fields.items() if v is not None})
    data["preset"] = preset
    cfg = from_dict(TrainConfig, _with_env_defaults(data))
    check_stages(cfg)
    return cfg


def _with_env_defaults(data: dict) -> dict:
    """`data` with its env table applied to the defaults of the env's task version."""
    return {**data, "env": env_dict(data.get("env", {}))}


def stage_label(name: str) -> str:
    """A stage as progress lines and checkpoint names show it: a scenario file by its stem,
    a level or a mix (whose weights hold dots) as written."""
    return Path(name).stem if name.endswith(".toml") else name


def check_stages(cfg: TrainConfig) -> None:
    """Every stage names a scenario that exists (checked before any training starts)."""
    from auv3d.world.scenarios import ScenarioSource
    from auv3d.world.traps import TRAP_SCENARIOS

    for i, stage in enumerate(cfg.curriculum.stages):
        try:
            parts = ScenarioSource(stage, cfg.env.scenario).parts  # a mix: each of its levels
        except (ValueError, FileNotFoundError) as exc:
            raise ConfigError(f"curriculum.stages[{i}]: {exc}") from None
        for name in parts:
            if name in TRAP_SCENARIOS and cfg.env.version == "v0":  # v0 is the paper's task
                raise ConfigError(f"curriculum.stages[{i}]: {name!r} is a v1 option (traps "
                                  "are not part of the paper's task); set "
                                  'env.version = "v1"')  # fmt: skip
            if name in TRAP_SCENARIOS and not TRAP_SCENARIOS[name].training:
                raise ConfigError(f"curriculum.stages[{i}]: {name!r} is held out for "
                                  "evaluation, not a training level")  # fmt: skip


# --------------------------------------------------------------------------------------------
# The run
# --------------------------------------------------------------------------------------------


def _git_revision() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent,
                             capture_output=True, text=True, timeout=5)  # fmt: skip
        return out.stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _save_model_atomic(model, path: Path) -> None:
    tmp = path.with_name(path.stem + ".tmp.zip")
    model.save(tmp)
    os.replace(tmp, path)


_RMS_FIELDS = ("mean", "var", "count")
LOCK_NAME = ".lock"


def _owner_alive(owner: str) -> bool:
    """Whether the lock line "process PID on HOST" names a live process of this host (another
    host's process cannot be checked, so it counts as alive)."""
    parts = owner.split()
    if len(parts) != 4 or not parts[1].isdigit():
        return False
    if parts[3] != socket.gethostname():
        return True
    try:
        os.kill(int(parts[1]), 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, owned by another user
        return True
    return int(parts[1]) != os.getpid()


class Terminated(KeyboardInterrupt):
    """SIGTERM (what SLURM and other schedulers send before killing a job), handled like Ctrl-C:
    a checkpoint, then exit code 143."""

    exit_code = 143


@contextmanager
def _sigterm_interrupts():
    """While training, SIGTERM raises `Terminated` (main thread only: Ray runs trials in
    other threads, where Python cannot install signal handlers)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Terminated

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _save_normalize_atomic(vec_normalize, path: Path) -> None:
    """VecNormalize's running statistics as plain arrays (no pickle)."""
    arrays = {f"obs_{k}": np.asarray(getattr(vec_normalize.obs_rms, k)) for k in _RMS_FIELDS}
    arrays |= {f"ret_{k}": np.asarray(getattr(vec_normalize.ret_rms, k)) for k in _RMS_FIELDS}
    tmp = path.with_name(path.stem + ".tmp.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


def _load_normalize(vec_normalize, path: Path) -> None:
    with np.load(path, allow_pickle=False) as f:
        for prefix, rms in (("obs", vec_normalize.obs_rms), ("ret", vec_normalize.ret_rms)):
            rms.mean = f[f"{prefix}_mean"].astype(np.float64)
            rms.var = f[f"{prefix}_var"].astype(np.float64)
            rms.count = float(f[f"{prefix}_count"])


class LinearSchedule:
    """Learning rate falling linearly over the whole curriculum.

    SB3 passes each `learn()` call its own progress (1 -> 0 at the end of that call, which ends
    at `stage_end` steps); this maps it back onto the run's `total` steps."""

    def __init__(self, lr0: float, lr_end: float, stage_end: int, total: int) -> None:
        self.lr0, self.lr_end = lr0, lr_end
        self.ratio = stage_end / max(total, 1)

    def __call__(self, progress_remaining: float) -> float:
        done = min(max((1.0 - progress_remaining) * self.ratio, 0.0), 1.0)
        return self.lr0 + (self.lr_end - self.lr0) * done


def _make_callback(run: TrainRun, stage: int, budget: int, stage_start: int):
    """The SB3 callback of stage number `stage` (from 1; built here so that `auv3d` imports
    without torch)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class RunCallback(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.promoted = False
            self.window = deque(maxlen=run.cfg.curriculum.window)
            self.recent = deque(maxlen=100)

        def _on_rollout_start(self) -> None:
            # Here the model has been updated on every rollout counted so far: a clean point
            run.trained_steps = self.num_timesteps
            if self.num_timesteps - run.last_checkpoint >= run.cfg.checkpoint_every:
                run.checkpoint(self.model, stage, stage_start)

        def _on_step(self) -> bool:
            for info, done in zip(self.locals["infos"], self.locals["dones"], strict=True):
                if done and "episode_summary" in info:
                    s = info["episode_summary"]
                    run.log_episode(stage, self.num_timesteps, s)
                    self.window.append(s["success"])
                    self.recent.append(s)
            if (
                run.cfg.curriculum.rule == "adaptive"
                and len(self.window) == self.window.maxlen
                and sum(self.window) / len(self.window) >= run.cfg.curriculum.threshold
            ):
                self.promoted = True  # fmt: skip
                return False
            return True

        def _on_rollout_end(self) -> None:
            done_steps = self.num_timesteps - stage_start
            stats = run.recent_stats(self.recent)
            for k, v in stats.items():
                self.logger.record(f"episode/{k}", v)
            self.logger.record("curriculum/stage", stage)
            # One success rate in TensorBoard: episode/success_rate (this stage's last 100
            # episodes). SB3 would also log rollout/success_rate from `is_success` over the
            # last 100 episodes of any stage; emptying its buffer here, before it logs, keeps
            # the two from disagreeing.
            if self.model.ep_success_buffer is not None:
                self.model.ep_success_buffer.clear()
            run.progress(done_steps, budget, stats)

    return RunCallback()


class TrainRun:
    """One run folder: config, logs, checkpoints, progress."""

    def __init__(self, cfg: TrainConfig, out: Path, echo=print) -> None:
        self.cfg = cfg
        self.out = out
        self.echo = echo
        self.ckpt_dir = out / "checkpoints"
        self.state_path = out / "state.json"
        self.last_checkpoint = 0
        self.bar = None
        self.t_start = time.perf_counter()
        self.steps_at_start = 0
        self.budgets = cfg.stage_budgets()
        self.on_checkpoint = None
        self.vec_normalize = None

    # -- files -------------------------------------------------------------------------------
    def lock(self) -> None:
        """Hold ``out/.lock`` for this process, or raise ValueError naming the run that does."""
        import fcntl

        self.out.mkdir(parents=True, exist_ok=True)
        f = (self.out / LOCK_NAME).open("a+")
        f.seek(0)
        owner = f.read().strip()
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            busy = False
        except BlockingIOError:
            busy = True
        except OSError:  # no flock here (some network file systems): judge by the PID
            busy = _owner_alive(owner)
        if busy:
            f.close()
            raise ValueError(f"{self.out} is in use by another run ({owner or 'unknown'}); "
                             "wait for it to end or choose another --out")  # fmt: skip
        f.seek(0)
        f.truncate()
        f.write(f"process {os.getpid()} on {socket.gethostname()}\n")
        f.flush()
        self._lock_file = f

    def unlock(self) -> None:
        f = getattr(self, "_lock_file", None)
        if f is not None:
            f.close()  # releases the flock; the file stays (removing it would race)
            self._lock_file = None

    def check_new_folder(self) -> None:
        """A new run goes into an empty (or new) folder only."""
        if (self.out / "state.json").exists() or (self.out / "config.toml").exists():
            raise ValueError(f"{self.out} already holds a run; use --resume {self.out} or "
                             "another --out")  # fmt: skip
        others = sorted(p.name for p in self.out.iterdir() if p.name != LOCK_NAME)
        if others:
            raise ValueError(f"{self.out} is not empty and not a run folder (it has "
                             f"{', '.join(others[:3])}{', ...' if len(others) > 3 else ''}); "
                             "choose a new or empty --out")  # fmt: skip

    def logged_episodes(self) -> int:
        """Rows of episodes.csv (0 without it)."""
        path = self.out / "episodes.csv"
        if not path.exists():
            return 0
        with path.open(newline="") as f:
            return max(sum(1 for _ in csv.reader(f)) - 1, 0)

    def truncate_episodes(self, timesteps: int) -> int:
        """Drop episodes.csv rows logged after `timesteps` (the checkpoint resumed from), so
        that a resumed run does not log them twice; returns how many were dropped."""
        path = self.out / "episodes.csv"
        if not path.exists():
            return 0
        with path.open(newline="") as f:
            rows = list(csv.reader(f))
        if not rows:
            return 0
        col = rows[0].index("timesteps")
        keep = [
            r for r in rows[1:] if len(r) > col and r[col].isdigit() and int(r[col]) <= timesteps
        ]
        dropped = len(rows) - 1 - len(keep)
        if dropped:
            tmp = path.with_name(path.name + ".tmp")
            with tmp.open("w", newline="") as f:
                csv.writer(f).writerows([rows[0], *keep])
            os.replace(tmp, path)
        return dropped

    def init_folder(self, command: list[str], threads_asked: int | None = None) -> None:
        self.ckpt_dir.mkdir(parents=True, exist_ok=True)
        _write_atomic(self.out / "config.toml", dump_toml(dataclasses.asdict(self.cfg)))
        meta = {
            "seed": self.cfg.seed,
            "threads": self.cfg.threads,  # numba's, as used (config.toml too)
            "threads_asked": self.cfg.threads if threads_asked is None else threads_asked,
            "auv3d_version": __version__,
            "git_revision": _git_revision(),
            "python": sys.version.split()[0],
            "command": command,
            "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        }
        _write_atomic(self.out / "meta.json", json.dumps(meta, indent=2) + "\n")

    def read_state(self) -> dict:
        """state.json with stages numbered from 1 (`stage` is the next stage to train; one
        past the last when all are done)."""
        try:
            state = json.loads(self.state_path.read_text())
        except FileNotFoundError:
            return {"stage": 1, "stage_start": 0, "finished": False, "stages": [],
                    "stage_numbers_from": 1}  # fmt: skip
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ValueError(f"{self.state_path}: corrupt state file ({exc})") from None
        if not isinstance(state, dict):
            raise ValueError(f"{self.state_path}: corrupt state file (not a JSON object)")
        if state.get("stage_numbers_from") != 1:  # written before stages counted from 1
            state["stage"] = int(state.get("stage", 0)) + 1
            for st in state.get("stages", []):
                st["stage"] = int(st["stage"]) + 1
            state["stage_numbers_from"] = 1
        n = len(self.cfg.curriculum.stages)
        stage = state.get("stage")
        if isinstance(stage, bool) or not isinstance(stage, int) or not 1 <= stage <= n + 1:
            raise ValueError(f"{self.state_path}: stage {stage!r} is not one of this run's "
                             f"stages 1..{n} (or {n + 1}: all done)")  # fmt: skip
        for key in ("stage_start", "num_timesteps"):
            v = state.get(key, 0)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ValueError(f"{self.state_path}: {key} must be a count >= 0, got {v!r}")
        return state

    def write_state(self, state: dict) -> None:
        _write_atomic(self.state_path, json.dumps(state, indent=2) + "\n")

    def checkpoint(self, model, stage: int, stage_start: int, name: str = "last") -> None:
        """Save the model (and normalisation) and record `stage` (numbered from 1) as the
        stage to go on with."""
        if self.vec_normalize is not None:  # the statistics first: a checkpoint needs both
            _save_normalize_atomic(self.vec_normalize, self.ckpt_dir / "normalize.npz")
        _save_model_atomic(model, self.ckpt_dir / f"{name}.zip")
        if name != "last":
            _save_model_atomic(model, self.ckpt_dir / "last.zip")
        state = self.read_state()
        state.update(stage=stage, stage_start=stage_start, num_timesteps=int(model.num_timesteps))
        self.write_state(state)
        self.last_checkpoint = model.num_timesteps
        if self.on_checkpoint is not None:
            self.on_checkpoint(state, self.out)

    def log_episode(self, stage: int, timesteps: int, s: dict) -> None:
        path = self.out / "episodes.csv"
        fields = ["stage", "timesteps", *s.keys()]
        new = not path.exists()
        with path.open("a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields)
            if new:
                w.writeheader()
            w.writerow({"stage": stage, "timesteps": timesteps, **s})

    @staticmethod
    def recent_stats(recent) -> dict:
        if not recent:
            return {}
        n = len(recent)
        return {
            "success_rate": sum(s["success"] for s in recent) / n,
            "collision_rate": sum(s["collision"] for s in recent) / n,
            "mean_tracking_error_m": sum(s["mean_tracking_error_m"] for s in recent) / n,
            "return": sum(s["return"] for s in recent) / n,
        }

    # -- progress ----------------------------------------------------------------------------
    def progress(self, done: int, budget: int, stats: dict) -> None:
        if self.bar is None:
            return
        self.bar.n = min(done, budget)
        fps = (self.model_steps() - self.steps_at_start) / max(
            time.perf_counter() - self.t_start, 1e-9
        )
        left = sum(self.budgets[self.stage + 1 :]) + max(budget - done, 0)
        post = {"fps": f"{fps:,.0f}", "eta_total": _fmt_time(left / fps) if fps > 0 else "?"}
        if stats:
            post["success"] = f"{stats['success_rate']:.2f}"
            post["collision"] = f"{stats['collision_rate']:.2f}"
        self.bar.set_postfix(post, refresh=False)
        self.bar.refresh()

    def model_steps(self) -> int:
        return int(self.model.num_timesteps) if self.model is not None else 0


def _fmt_time(seconds: float) -> str:
    seconds = int(seconds)
    return f"{seconds // 60}m{seconds % 60:02d}s"


def _make_model(cfg: TrainConfig, env, tb_dir: Path):
    import torch
    from stable_baselines3 import PPO

    from auv3d.training.activations import Tanh
    from auv3d.training.buffers import GatherRolloutBuffer

    p = cfg.ppo
    act = {"tanh": Tanh, "relu": torch.nn.ReLU, "elu": torch.nn.ELU}[p.activation]
    # SB3's Adam with its eps, fused where PyTorch has a fused CPU Adam (2.4 on): one kernel
    # per tensor instead of ~10 (192 -> 51 us a step for the two 64-unit MLPs, the same
    # update to float32 rounding; experiments/train_speed.md)
    adam = {"eps": 1e-5}
    if torch.__version__ >= (2, 4):  # a TorchVersion compares with a tuple
        adam["fused"] = True
    return PPO(
        "MlpPolicy", env, learning_rate=p.learning_rate, n_steps=p.n_steps,
        batch_size=p.batch_size, n_epochs=p.n_epochs, gamma=p.gamma, gae_lambda=p.gae_lambda,
        clip_range=p.clip_range, ent_coef=p.ent_coef, vf_coef=p.vf_coef,
        max_grad_norm=p.max_grad_norm, use_sde=p.use_sde, sde_sample_freq=p.sde_sample_freq,
        seed=cfg.seed, device="cpu", verbose=0,
        tensorboard_log=str(tb_dir), rollout_buffer_class=GatherRolloutBuffer,
        policy_kwargs={"net_arch": {"pi": list(p.net_arch), "vf": list(p.net_arch)},
                       "activation_fn": act, "log_std_init": p.log_std_init,
                       "optimizer_kwargs": adam},
    )  # fmt: skip


def _init_actor(model, folder: str, env_config) -> None:
    """Copy the actor of the policy in `folder` into `model` (an SB3 PPO), after checking
    that the two networks have the same shape, activation and observation."""
    import torch

    from auv3d.envs.observation import policy_obs_names
    from auv3d.policies.policy import actor_layers, load_policy

    try:
        src = load_policy(folder)
    except (OSError, ValueError) as exc:
        raise ConfigError(f"init_policy: {exc}") from None
    if src.obs_mean is not None:
        raise ConfigError(f"init_policy: {folder} normalises its observation; fine-tuning "
                          "starts only from policies without normalisation")  # fmt: skip
    names = list(policy_obs_names(env_config))
    # The first layer's columns are matched by observation name, so the run may observe more
    # than the source: what the source did not see starts at zero weight and the actor starts
    # as the source's function. A one-frame actor starting a frame-stacking run reads the
    # newest frame (its names are the plain ones), the older frames start at zero; a value
    # added to the observation (e.g. observation.altitude) likewise.
    src_names = list(src.meta["obs_names"])
    missing = [n for n in src_names if n not in names]
    if missing:
        raise ConfigError(f"init_policy: {folder} observes {len(src_names)} values, "
                          f"{len(missing)} of them not in this run's observation (first: "
                          f"{missing[0]!r})")  # fmt: skip
    layers, act = actor_layers(model)
    want = [tuple(lin.weight.shape) for lin in layers]
    weights = [(W.copy(), b) for W, b in src.weights]
    if src_names != names:
        W0 = np.zeros((weights[0][0].shape[0], len(names)), dtype=np.float32)
        W0[:, [names.index(n) for n in src_names]] = weights[0][0]
        weights[0] = (W0, weights[0][1])
    have = [tuple(W.shape) for W, _ in weights]
    if want != have:
        raise ConfigError(f"init_policy: {folder} has layers {have}, this run's actor {want} "
                          "(ppo.net_arch and the observation must match)")  # fmt: skip
    if src.meta["activation"] != act:
        raise ConfigError(f"init_policy: {folder} uses {src.meta['activation']}, this run "
                          f"{act} (ppo.activation)")  # fmt: skip
    with torch.no_grad():
        for lin, (W, b) in zip(layers, weights, strict=True):
            lin.weight.copy_(torch.as_tensor(W))
            lin.bias.copy_(torch.as_tensor(b))
        model.policy.log_std.copy_(torch.as_tensor(src.log_std))


def _wrap_normalize(cfg: TrainConfig, env, previous, ckpt_dir: Path):
    """VecNormalize around a stage's env, carrying the statistics of the previous stage (or,
    on resume, of the last checkpoint)."""
    from stable_baselines3.common.vec_env import VecNormalize

    n = cfg.normalize
    wrapped = VecNormalize(env, norm_obs=n.obs, norm_reward=n.reward, clip_obs=n.clip_obs,
                           clip_reward=n.clip_reward, gamma=cfg.ppo.gamma)  # fmt: skip
    if previous is not None:
        wrapped.obs_rms, wrapped.ret_rms = previous.obs_rms, previous.ret_rms
    elif (ckpt_dir / "normalize.npz").exists():
        _load_normalize(wrapped, ckpt_dir / "normalize.npz")
    return wrapped


def train(cfg: TrainConfig, out: str | Path, resume: bool = False, echo=print,
          command: list[str] | None = None, progress: bool = True,
          on_checkpoint=None) -> dict:  # fmt: skip
    """Run (or resume) the curriculum; returns a summary dict (also in state.json).

    `on_checkpoint(state: dict, run_dir: Path)`, if given, is called after every checkpoint
    (periodic, stage end, Ctrl-C) with the new state; `auv3d sweep` reports to Ray Tune there.
    The folder is locked for the run's duration (one run at a time)."""
    check_stages(cfg)
    out = Path(out)
    run = TrainRun(cfg, out, echo)
    run.lock()
    try:
        with _sigterm_interrupts():
            return _train_locked(run, resume, command, progress, on_checkpoint)
    finally:
        run.unlock()


def _stage_notes(cfg: TrainConfig, budgets: list[int]) -> list[str]:
    """What a person should know before a run starts: how --total-steps was rounded, and
    stages too short for an episode to end by the time limit."""
    notes = []
    if cfg.total_steps and sum(budgets) != cfg.total_steps:
        notes.append(f"total_steps {cfg.total_steps:,} -> {sum(budgets):,}: stages train in "
                     f"whole rollouts of {cfg.rollout:,} steps (n_steps {cfg.ppo.n_steps} x "
                     f"{cfg.num_envs} envs), at least one per stage")  # fmt: skip
    limit = -(-cfg.env.episode.max_steps // cfg.env.action.repeat)  # decisions per episode
    short = []
    for k, (name, budget) in enumerate(zip(cfg.curriculum.stages, budgets, strict=True)):
        per_env = -(-budget // cfg.rollout) * cfg.ppo.n_steps
        if per_env < limit:
            short.append((f"{k + 1} {stage_label(name)}", per_env))
    if short:
        notes.append(f"warning: stage {', '.join(n for n, _ in short)} "
                     f"give{'s' if len(short) == 1 else ''} each environment "
                     f"{min(p for _, p in short):,} steps or fewer, under the {limit:,}-step "
                     "time limit: episodes end there only by success, collision or the reward "
                     "floor (more: --total-steps; a quick check: --preset smoke)")  # fmt: skip
    return notes


def _train_locked(run: TrainRun, resume: bool, command, progress: bool, on_checkpoint) -> dict:
    from stable_baselines3 import PPO

    from auv3d.common.progress import progress_bar
    from auv3d.envs.vec_env import AUVVecEnv, StackedVecEnv
    from auv3d.policies.policy import export_policy

    cfg, out, echo = run.cfg, run.out, run.echo
    run.model = None
    run.on_checkpoint = on_checkpoint
    if not resume:
        run.check_new_folder()
        # config.toml records the threads used, not 0 ("from the machine"): what ran
        asked = cfg.threads
        run.cfg = cfg = dataclasses.replace(cfg, threads=set_threads(cfg.threads, torch=True))
        run.init_folder(command or [], threads_asked=asked)
    elif not (out / "config.toml").is_file():
        raise ValueError(f"{out}: not a run folder (no config.toml)")
    state = run.read_state()
    if state.get("finished"):
        echo(f"{out}: the run is already finished")
        return state
    used = set_threads(cfg.threads, torch=True)
    echo(f"threads: numba {used} ({threading_layer()}), torch {TORCH_THREADS}, BLAS 1; "
         f"{available_cpus()} CPUs available")  # fmt: skip
    budgets = run.budgets
    cur = cfg.curriculum
    n_stages = len(cur.stages)
    if not resume:
        for note in _stage_notes(cfg, budgets):
            echo(note)
    last = out / "checkpoints" / "last.zip"
    tb_dir = out / "tb"
    start_stage = state["stage"] - 1  # index of the stage to go on with
    stage_start = int(state["stage_start"])
    model = None
    if resume and not last.exists():  # input check: resuming from nothing would lose the run
        logged = run.logged_episodes()
        if state.get("num_timesteps", 0) or state.get("stages") or logged:
            raise ValueError(
                f"{out}: cannot resume: {last} is missing, but state.json records "
                f"{state.get('num_timesteps', 0):,} steps and episodes.csv {logged} episodes; "
                "nothing was changed (restore the checkpoint, or train anew in another --out)"
            )
    if resume and last.exists():
        model = PPO.load(last, device="cpu")  # includes the optimiser state
        model.tensorboard_log = str(tb_dir)
        if start_stage < n_stages:
            echo(f"resuming {out} at stage {start_stage + 1}/{n_stages} "
                 f"({cur.stages[start_stage]}), {model.num_timesteps:,} steps done")  # fmt: skip
    done_steps = model.num_timesteps if model is not None else 0
    if resume and (dropped := run.truncate_episodes(done_steps)):
        echo(f"episodes.csv: dropped {dropped} episodes logged after the checkpoint")
    run.last_checkpoint = done_steps
    run.trained_steps = done_steps
    t0 = time.perf_counter()
    run.stage = start_stage
    try:
        for k in range(start_stage, n_stages):
            name = cur.stages[k]
            number = k + 1
            # Stage bookkeeping first: an interrupt from here on checkpoints this stage
            run.stage = k
            if k != start_stage:
                stage_start = model.num_timesteps
            env_seed = cfg.seed * 1_000_003 + k * 10_007 + (model.num_timesteps if model else 0)
            env = AUVVecEnv(cfg.num_envs, name, config=cfg.env, seed=env_seed)
            if cfg.env.observation.frame_stack > 1:  # v1 memory (envs.stacking)
                ob = cfg.env.observation
                env = StackedVecEnv(env, ob.frame_stack, ob.frame_stride)
            if cfg.normalize.enabled:
                env = _wrap_normalize(cfg, env, run.vec_normalize, out / "checkpoints")
                run.vec_normalize = env
            if model is None:
                model = _make_model(cfg, env, tb_dir)
                if cfg.init_policy:
                    _init_actor(model, cfg.init_policy, cfg.env)
                    echo(f"actor from {cfg.init_policy}; the critic starts fresh")
            else:
                model.set_env(env)
            run.model = model
            remaining = budgets[k] - (model.num_timesteps - stage_start)
            run.steps_at_start = model.num_timesteps
            run.t_start = time.perf_counter()
            callback = _make_callback(run, number, budgets[k], stage_start)
            if cfg.ppo.lr_schedule == "linear":
                model.lr_schedule = LinearSchedule(
                    cfg.ppo.learning_rate, cfg.ppo.learning_rate * cfg.ppo.lr_final_fraction,
                    model.num_timesteps + max(remaining, 0), sum(budgets),
                )  # fmt: skip
            run.bar = progress_bar(total=budgets[k], initial=model.num_timesteps - stage_start,
                                   desc=f"stage {number}/{n_stages} {stage_label(name)}",
                                   unit="step", enabled=progress)  # fmt: skip
            t_stage = time.perf_counter()
            if remaining > 0:
                model.learn(remaining, callback=callback, reset_num_timesteps=False,
                            tb_log_name="ppo")  # fmt: skip
            run.trained_steps = model.num_timesteps  # learn() ends after its last update
            run.bar.close()
            run.bar = None
            steps = model.num_timesteps - stage_start
            stats = run.recent_stats(callback.recent)
            reason = "promoted" if callback.promoted else "budget"
            per_env = steps // cfg.num_envs
            result = (
                f"success {stats['success_rate']:.2f}, collision {stats['collision_rate']:.2f}, "
                f"tracking error {stats['mean_tracking_error_m']:.2f} m"
                if stats
                else f"no finished episode ({per_env:,} steps per environment; give the stage "
                "more steps, e.g. --total-steps, or try --preset smoke)"
            )
            wall = time.perf_counter() - t_stage
            trained = model.num_timesteps - run.steps_at_start  # this call's (not a resume's)
            rate = trained / wall if wall > 0 else 0.0  # PPO updates included
            echo(f"stage {number}/{n_stages} {stage_label(name)}: {steps:,} steps in "
                 f"{wall:.0f} s, {rate:,.0f} env-steps/s ({reason}); {result}")  # fmt: skip
            state = run.read_state()
            state["stages"] = [s for s in state.get("stages", []) if s["stage"] != number] + [
                {
                    "stage": number,
                    "scenario": name,
                    "steps": int(steps),
                    "end": reason,
                    "wall_time_s": wall,
                    "env_steps_per_s": rate,
                    "threads": used,
                    **stats,
                }  # fmt: skip
            ]
            run.write_state(state)
            ckpt_name = f"stage{number}_{safe_filename(stage_label(name))}"
            run.checkpoint(model, number + 1, model.num_timesteps, name=ckpt_name)
            env.close()
    except KeyboardInterrupt:
        if run.bar is not None:
            run.bar.close()
        if model is not None:
            # count only what the model was updated on: a rollout cut short is not trained
            model.num_timesteps = min(int(model.num_timesteps), int(run.trained_steps))
            run.checkpoint(model, run.stage + 1, stage_start)
            echo(f"interrupted: checkpoint saved at {model.num_timesteps:,} steps; "
                 f"continue with: auv3d train --resume {out}")  # fmt: skip
        raise
    state = run.read_state()
    summary = {
        "total_steps": int(model.num_timesteps),
        "wall_time_s": time.perf_counter() - t0,
        "stages": state.get("stages", []),
        "lambda_r": cfg.env.reward.lambda_r,
        "seed": cfg.seed,
        "preset": cfg.preset,
    }
    export_policy(model, out / "policy", summary, env_config=cfg.env,
                  vec_normalize=run.vec_normalize)  # fmt: skip
    state.update(finished=True, summary=summary)
    run.write_state(state)
    echo(f"done: {summary['total_steps']:,} steps in {summary['wall_time_s']:.0f} s; "
         f"policy in {out / 'policy'}")  # fmt: skip
    return state
