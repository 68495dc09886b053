"""`auv3d bench`: environment throughput with random actions (single env and batched VecEnv).

Figures are env-steps per second of wall time, including auto-resets, with the thread count
numba uses; the single env of each scenario is the baseline its batched figures are divided by.
Each figure has the 1-minute load average beside it, and a busy machine (other work on at least
one of the CPUs this process may use) is warned about: its figures are not idle figures.

With `noise` (``auv3d bench --noise 1``), each batched figure is measured with exact sensing
and with every sensor model on at that level (navigation, current estimator, sonar noise and
one scan of latency), in `NOISE_PAIRS` alternating pairs, and the median of the noisy figures
is divided by the median of the exact ones: on the idle 2-core VM a single pair's ratio
spread over 0.67-0.92 from one run to the next (benchmarks/measured/before_after.json,
2026-12-24), the pairs' medians over a few hundredths.

`version` picks the task (``--version v1``: PathColav3d-v1, whose actions are held for
`action.repeat` steps); figures are steps of the simulation (h = 0.1 s) either way, so a v1
decision counts `action.repeat` of them.
"""

from __future__ import annotations

import json
import math
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from auv3d.common.threads import available_cpus, busy_cpus, load_average, machine_line

__all__ = ["bench_config", "run_env_bench", "run_train_bench"]

BENCH_SCENARIOS = ("beginner", "advanced", "expert", "deadend")
BATCH_SIZES = (64, 1024)
MAX_SECONDS = 3600.0
NOISE_PAIRS = 3  # alternating exact / noisy measurements per figure with `noise`


def check_seconds(seconds: float) -> None:
    """Time per measurement: finite, > 0 and at most an hour (inf would never end)."""
    if not (math.isfinite(seconds) and 0 < seconds <= MAX_SECONDS):
        raise ValueError(f"--seconds must be in (0, {MAX_SECONDS:g}], got {seconds}")


def bench_config(version: str, noise: float | None = None):
    """The task's default configuration; with `noise`, every sensor model on at that level,
    one scan of sonar latency included."""
    from auv3d.envs.gym_env import as_config

    cfg = as_config(None, version)
    if noise is None:
        return cfg
    from auv3d.envs import with_noise

    return with_noise(cfg, version, noise).replace(sensors={"sonar_latency": True})


def _single(scenario: str, seconds: float, version: str = "v0") -> float:
    from auv3d.envs.gym_env import PathColav3dEnv

    cfg = bench_config(version)
    env = PathColav3dEnv(scenario, config=cfg)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (4096, 2)).astype(np.float32)
    for k in range(200):  # warm-up (compilation is cached on disk after the first run)
        _, _, terminated, truncated, _ = env.step(actions[k])
        if terminated or truncated:  # random actions end some episodes (the seabed) early
            env.reset()
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        for k in range(512):
            _, _, terminated, truncated, _ = env.step(actions[(n + k) % 4096])
            if terminated or truncated:
                env.reset()
        n += 512
    return n * cfg.action.repeat / (time.perf_counter() - t0)


def _batched(scenario: str, num_envs: int, seconds: float, noise: float | None = None,
             version: str = "v0") -> float:  # fmt: skip
    from auv3d.envs.vec_env import AUVVecEnv

    config = bench_config(version, noise)
    env = AUVVecEnv(num_envs, scenario, config=config, seed=0)
    env.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, (16, num_envs, 2)).astype(np.float32)
    for k in range(20):
        env.step(actions[k % 16])
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        env.step(actions[n % 16])
        n += 1
    return n * num_envs * config.action.repeat / (time.perf_counter() - t0)


def busy_warning() -> str | None:
    """A warning line when other work keeps at least one of our CPUs busy, else None."""
    load = load_average()
    busy = busy_cpus(load)
    if not busy:
        return None
    return (f"warning: the machine is busy (load average {load:.2f} on {available_cpus()} "
            f"CPUs): figures are lower than on an idle machine")  # fmt: skip


def _write_json(records: list[dict], json_path, echo) -> None:
    """The records as a JSON file at `json_path` (nothing without one)."""
    if json_path:
        Path(json_path).parent.mkdir(parents=True, exist_ok=True)
        Path(json_path).write_text(json.dumps(records, indent=2) + "\n")
        echo(f"wrote {json_path}")


def _load() -> float:
    load = load_average()
    return float("nan") if load is None else load


def run_env_bench(scenarios=BENCH_SCENARIOS, batch_sizes=BATCH_SIZES, seconds: float = 2.0,
                  json_path: str | Path | None = None, echo=print,
                  noise: float | None = None, version: str = "v0") -> list[dict]:  # fmt: skip
    import numba

    check_seconds(seconds)
    bench_config(version)  # an unknown version fails before any measurement
    threads = numba.get_num_threads()
    echo(f"machine: {platform.machine()}, {machine_line()}; task {version}")
    if (warning := busy_warning()) is not None:
        echo(warning)
    if noise is not None:
        return _noise_bench(scenarios, batch_sizes, seconds, json_path, echo, noise, threads,
                            version)  # fmt: skip
    echo(f"{'scenario':12s} {'mode':8s} {'num_envs':>8s} {'env-steps/s':>14s} {'x single':>9s} "
         f"{'load':>6s}")  # fmt: skip
    records = []
    for sc in scenarios:
        single = _single(sc, seconds, version)
        load = _load()
        records.append({"scenario": sc, "mode": "single", "num_envs": 1, "steps_per_s": single,
                        "threads": threads, "version": version,
                        "load_average": load})  # fmt: skip
        echo(f"{sc:12s} {'single':8s} {1:8d} {single:14,.0f} {1.0:9.1f} {load:6.2f}")
        for N in batch_sizes:
            rate = _batched(sc, N, seconds, version=version)
            load = _load()
            records.append({"scenario": sc, "mode": "batched", "num_envs": N,
                            "steps_per_s": rate, "threads": threads, "version": version,
                            "load_average": load})  # fmt: skip
            echo(f"{sc:12s} {'batched':8s} {N:8d} {rate:14,.0f} {rate / single:9.1f} "
                 f"{load:6.2f}")  # fmt: skip
    _write_json(records, json_path, echo)
    return records


def run_train_bench(presets=("default", "paper"), steps: int = 200_000, warmup: int = 20_000,
                    json_path: str | Path | None = None, echo=print,
                    threads: int = 0) -> list[dict]:  # fmt: skip
    """End-to-end training throughput (env steps incl. PPO updates per second of wall time).

    Each preset trains a warm-up stage, then `steps` more on `beginner` through
    `auv3d.training.train`; the second stage's wall time gives the figure (compilation and
    set-up excluded)."""
    import tempfile

    import numba
    import torch

    from auv3d.training.train import resolve_config, train

    echo(f"machine: {platform.machine()}, {machine_line()}; torch threads "
         f"{torch.get_num_threads()}")  # fmt: skip
    if (warning := busy_warning()) is not None:
        echo(warning)
    records = []
    for preset in presets:
        stages = [
            'curriculum.stages=["beginner", "beginner"]',
            f"curriculum.steps=[{warmup}, {steps}]",
        ]
        cfg = resolve_config(preset, overrides=stages, threads=threads)
        with tempfile.TemporaryDirectory() as tmp:
            state = train(cfg, Path(tmp) / "run", echo=lambda *a: None, progress=False)
        stage = state["stages"][1]
        rate = stage["steps"] / stage["wall_time_s"]
        rec = {"preset": preset, "env_steps_per_s": rate, "num_envs": cfg.num_envs,
               "threads": numba.get_num_threads(), "torch_threads": torch.get_num_threads(),
               "steps": stage["steps"], "load_average": _load()}  # fmt: skip
        records.append(rec)
        echo(f"{preset:8s} num_envs {cfg.num_envs:4d}  {rate:10,.0f} env-steps/s "
             f"({stage['steps']:,} steps in {stage['wall_time_s']:.1f} s; numba threads "
             f"{rec['threads']}, torch {rec['torch_threads']})")  # fmt: skip
    _write_json(records, json_path, echo)
    return records


def _noise_bench(scenarios, batch_sizes, seconds, json_path, echo, noise, threads,
                 version="v0") -> list[dict]:  # fmt: skip
    bench_config(version, noise)  # a bad level fails before any measurement
    echo(f"{'scenario':12s} {'num_envs':>8s} {'exact steps/s':>14s} "
         f"{'noise ' + format(noise, 'g') + ' steps/s':>18s} {'ratio':>6s} "
         f"{'load':>6s}")  # fmt: skip
    records = []
    for sc in scenarios:
        for N in batch_sizes:
            pairs = [(_batched(sc, N, seconds, version=version),
                      _batched(sc, N, seconds, noise, version))
                     for _ in range(NOISE_PAIRS)]  # fmt: skip
            exact = statistics.median(p[0] for p in pairs)
            noisy = statistics.median(p[1] for p in pairs)
            records.append({"scenario": sc, "mode": "batched", "num_envs": N, "noise": noise,
                            "version": version,
                            "exact_steps_per_s": exact, "noisy_steps_per_s": noisy,
                            "ratio": noisy / exact, "pairs": pairs, "threads": threads,
                            "load_average": (load := _load())})  # fmt: skip
            echo(f"{sc:12s} {N:8d} {exact:14,.0f} {noisy:18,.0f} {noisy / exact:6.2f} "
                 f"{load:6.2f}")  # fmt: skip
    _write_json(records, json_path, echo)
    return records
