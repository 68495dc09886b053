"""Gymnasium vector env throughput: the compiled batch (``vector_entry_point``) against
Gymnasium's ``SyncVectorEnv`` over N single envs, env-steps/s with random actions.

    python benchmarks/bench_vector_env.py [--num-envs 8 1024] [--seconds 3] [--threads 0]
                                          [--version v0] [--json PATH]

Baseline, measured in the same run: ``gymnasium.make_vec(id, N, vectorization_mode="sync")``,
what a Gymnasium user got before the vector entry point. Both run next-step autoreset, the
default infos (the batch: only envs that ended; Sync: every env, every step, as it has no
other mode). Beside them, for scale, the Stable-Baselines3 shell over the same batch
(`auv3d.make_vec`). Numbers are env-steps (decisions) per second; for v1 a decision is 5 steps of h.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np

import auv3d
from auv3d.common.threads import library_threads, machine_line


def _steps_per_s(step, acts: np.ndarray, num_envs: int, seconds: float) -> float:
    """env-steps/s of `step` cycling through the action batches `acts`, after a warm-up."""
    for k in range(20):  # warm-up: compile or load the cache, first scans
        step(acts[k % len(acts)])
    n, t0 = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - t0) < seconds:
        step(acts[n % len(acts)])
        n += 1
    return n * num_envs / elapsed


def rate(vec, seconds: float, seed: int = 0) -> float:
    vec.reset(seed=seed)
    rng = np.random.default_rng(seed)
    acts = rng.uniform(-1, 1, (64, *vec.action_space.shape)).astype(np.float32)
    return _steps_per_s(vec.step, acts, vec.num_envs, seconds)


def sb3_rate(venv, seconds: float, seed: int = 0) -> float:
    """The same loop on the Stable-Baselines3 shell (`auv3d.make_vec`) over the same core."""
    venv.seed(seed)
    venv.reset()
    rng = np.random.default_rng(seed)
    acts = rng.uniform(-1, 1, (64, venv.num_envs, 2)).astype(np.float32)
    return _steps_per_s(venv.step, acts, venv.num_envs, seconds)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--num-envs", type=int, nargs="+", default=[8, 1024])
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--scenario", default="advanced")
    ap.add_argument("--version", default="v0", choices=sorted(auv3d.ENV_IDS))
    ap.add_argument("--threads", type=int, default=0, help="numba threads (0: the CPUs)")
    ap.add_argument("--json", help="write the records to this file")
    args = ap.parse_args()
    env_id = auv3d.ENV_IDS[args.version]
    threads = library_threads(args.threads)
    print(f"{machine_line()}; {env_id}, scenario {args.scenario}")
    records = []
    for n in args.num_envs:
        kw = {"scenario": args.scenario, "threads": threads}
        batch = rate(gym.make_vec(env_id, n, vectorization_mode="vector_entry_point", **kw),
                     args.seconds)  # fmt: skip
        sync = rate(gym.make_vec(env_id, n, vectorization_mode="sync",
                                 scenario=args.scenario), args.seconds)  # fmt: skip
        sb3 = sb3_rate(auv3d.make_vec(n, args.scenario, version=args.version, threads=threads),
                       args.seconds)  # fmt: skip
        rec = {"num_envs": n, "vector_entry_point": batch, "sync": sync, "ratio": batch / sync,
               "sb3_vec_env": sb3, "threads": threads, "env_id": env_id,
               "scenario": args.scenario}  # fmt: skip
        records.append(rec)
        print(f"N = {n:5d}: vector entry point {batch:12,.0f} env-steps/s, sync {sync:10,.0f} "
              f"(ratio {batch / sync:5.1f}x); SB3 VecEnv, same batch {sb3:12,.0f}")  # fmt: skip
    print(machine_line())
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": machine_line(), "records": records}, f, indent=2)


if __name__ == "__main__":
    main()
