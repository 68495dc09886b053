"""`auv3d bench`: environment throughput with random actions (single env and batched VecEnv).

Figures are env-steps per second of wall time, including auto-resets, with the thread count
numba uses; the single env of each scenario is the baseline its batched figures are divided by.
"""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path

import numpy as np

__all__ = ["run_env_bench"]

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


def _batched(scenario: str, num_envs: int, seconds: float) -> float:
    from auv3d.envs.vec_env import AUVVecEnv

    env = AUVVecEnv(num_envs, scenario, seed=0)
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
                  json_path: str | Path | None = None, echo=print) -> list[dict]:  # fmt: skip
    import numba

    threads = numba.get_num_threads()
    echo(f"machine: {platform.machine()}, {os.cpu_count()} CPUs; numba threads: {threads}")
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
