"""`auv3d bench`: environment throughput with random actions (single env and batched VecEnv).

Figures are env-steps per second of wall time, including auto-resets, with the thread count
numba uses; the single env of each scenario is the baseline its batched figures are divided by.

With `noise` (``auv3d bench --noise 1``), each batched figure is measured twice back to back,
with exact sensing and with every sensor model on at that level (navigation, current
estimator, sonar noise and one scan of latency), and the second is divided by the first.
"""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

import numpy as np

__all__ = ["run_env_bench", "run_train_bench"]

BENCH_SCENARIOS = ("beginner", "advanced", "expert", "deadend")
BATCH_SIZES = (64, 1024)


def _single(scenario: str, seconds: float) -> float:
    from auv3d.envs.gym_env import PathColav3dEnv

    env = PathColav3dEnv(scenario)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (4096, 2)).astype(np.float32)
    for k in range(200):  # warm-up (compilation is cached on disk after the first run)
        env.step(actions[k])
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for k in range(512):
            _, _, terminated, truncated, _ = env.step(actions[(n + k) % 4096])
            if terminated or truncated:
                env.reset()
        n += 512
    return n / (time.perf_counter() - t0)


def _noisy_config(noise: float):
    """Every sensor model on at level `noise`, one scan of sonar latency included."""
    from auv3d.envs.config import EnvConfig

    return EnvConfig().replace(sensors={"noise": float(noise), "sonar_latency": True})


def _batched(scenario: str, num_envs: int, seconds: float, noise: float | None = None) -> float:
    from auv3d.envs.vec_env import AUVVecEnv

    config = None if noise is None else _noisy_config(noise)
    env = AUVVecEnv(num_envs, scenario, config=config, seed=0)
    env.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, (16, num_envs, 2)).astype(np.float32)
    for k in range(20):
        env.step(actions[k % 16])
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        env.step(actions[n % 16])
        n += 1
    return n * num_envs / (time.perf_counter() - t0)


def run_env_bench(scenarios=BENCH_SCENARIOS, batch_sizes=BATCH_SIZES, seconds: float = 2.0,
                  json_path: str | Path | None = None, echo=print,
                  noise: float | None = None) -> list[dict]:  # fmt: skip
    import numba

    threads = numba.get_num_threads()
    echo(f"machine: {platform.machine()}, {os.cpu_count()} CPUs; numba threads: {threads}")
    if noise is not None:
        return _noise_bench(scenarios, batch_sizes, seconds, json_path, echo, noise, threads)
    echo(f"{'scenario':12s} {'mode':8s} {'num_envs':>8s} {'env-steps/s':>14s} {'x single':>9s}")
    records = []
    for sc in scenarios:
        single = _single(sc, seconds)
        records.append({"scenario": sc, "mode": "single", "num_envs": 1, "steps_per_s": single,
                        "threads": threads})  # fmt: skip
        echo(f"{sc:12s} {'single':8s} {1:8d} {single:14,.0f} {1.0:9.1f}")
        for N in batch_sizes:
            rate = _batched(sc, N, seconds)
            records.append({"scenario": sc, "mode": "batched", "num_envs": N,
                            "steps_per_s": rate, "threads": threads})  # fmt: skip
            echo(f"{sc:12s} {'batched':8s} {N:8d} {rate:14,.0f} {rate / single:9.1f}")
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(records, indent=2) + "\n")
        echo(f"wrote {json_path}")
    return records


def run_train_bench(presets=("default", "paper"), steps: int = 200_000, warmup: int = 20_000,
                    json_path: str | Path | None = None, echo=print) -> list[dict]:  # fmt: skip
    """End-to-end training throughput (env steps incl. PPO updates per second of wall time).

    Each preset trains a warm-up stage, then `steps` more on `beginner` through
    `auv3d.training.train`; the second stage's wall time gives the figure (compilation and
    set-up excluded)."""
    import tempfile

    import numba
    import torch

    from auv3d.training.train import resolve_config, train

    echo(f"machine: {platform.machine()}, {os.cpu_count()} CPUs; numba threads "
         f"{numba.get_num_threads()}, torch threads {torch.get_num_threads()}")  # fmt: skip
    records = []
    for preset in presets:
        stages = [
            'curriculum.stages=["beginner", "beginner"]',
            f"curriculum.steps=[{warmup}, {steps}]",
        ]
        cfg = resolve_config(preset, overrides=stages)
        with tempfile.TemporaryDirectory() as tmp:
            state = train(cfg, Path(tmp) / "run", echo=lambda *a: None, progress=False)
        stage = state["stages"][1]
        rate = stage["steps"] / stage["wall_time_s"]
        rec = {"preset": preset, "env_steps_per_s": rate, "num_envs": cfg.num_envs,
               "threads": torch.get_num_threads(), "steps": stage["steps"]}  # fmt: skip
        records.append(rec)
        echo(f"{preset:8s} num_envs {cfg.num_envs:4d}  {rate:10,.0f} env-steps/s "
             f"({stage['steps']:,} steps in {stage['wall_time_s']:.1f} s)")  # fmt: skip
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(records, indent=2) + "\n")
        echo(f"wrote {json_path}")
    return records


def _noise_bench(scenarios, batch_sizes, seconds, json_path, echo, noise, threads) -> list[dict]:
    _noisy_config(noise)  # a bad level fails before any measurement
    echo(f"{'scenario':12s} {'num_envs':>8s} {'exact steps/s':>14s} "
         f"{'noise ' + format(noise, 'g') + ' steps/s':>18s} {'ratio':>6s}")  # fmt: skip
    records = []
    for sc in scenarios:
        for N in batch_sizes:
            exact = _batched(sc, N, seconds)
            noisy = _batched(sc, N, seconds, noise)
            records.append({"scenario": sc, "mode": "batched", "num_envs": N, "noise": noise,
                            "exact_steps_per_s": exact, "noisy_steps_per_s": noisy,
                            "ratio": noisy / exact, "threads": threads})  # fmt: skip
            echo(f"{sc:12s} {N:8d} {exact:14,.0f} {noisy:18,.0f} {noisy / exact:6.2f}")
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(records, indent=2) + "\n")
        echo(f"wrote {json_path}")
    return records
