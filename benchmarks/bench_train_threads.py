"""Training throughput at 1 and at 2 numba threads, interleaved in one process.

    python benchmarks/bench_train_threads.py [--rounds 3] [--rollouts 4] [--json PATH]

The process starts numba's pool the way the CLI does (`set_threads` before torch is first
imported), builds one SB3 PPO model with the default preset's hyperparameters on the batched
env (beginner, 64 envs), then trains `--rollouts` rollouts at a time, alternating 1 and 2
numba threads for `--rounds` rounds; each figure is env-steps (PPO updates included) per
second of wall time, the best and the median over the rounds. The ratio of the best figures
(robust to this VM's transient slow-downs of up to 20 %), 2 threads / 1 thread, is what
`tests/common/test_threads.py` holds at >= 0.9: on this 2-core VM the omp layer with torch
beside it ran 8x slower at 2 threads (common/threads.py).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time


def measure(rounds: int = 3, rollouts: int = 4, threads=(1, 2)) -> dict:
    from auv3d.common.threads import set_threads, threading_layer

    set_threads(max(threads), torch=False)  # the pool starts first, as in `auv3d train`
    import numba
    import torch
    from stable_baselines3 import PPO

    from auv3d.envs.vec_env import AUVVecEnv
    from auv3d.training.train import resolve_config

    set_threads(max(threads), torch=True)
    cfg = resolve_config("default")
    p = cfg.ppo
    env = AUVVecEnv(cfg.num_envs, "beginner", config=cfg.env, seed=0)
    model = PPO("MlpPolicy", env, learning_rate=p.learning_rate, n_steps=p.n_steps,
                batch_size=p.batch_size, n_epochs=p.n_epochs, gamma=p.gamma,
                gae_lambda=p.gae_lambda, clip_range=p.clip_range,
                policy_kwargs={"net_arch": list(p.net_arch)}, seed=0, device="cpu")  # fmt: skip
    steps = rollouts * cfg.num_envs * p.n_steps
    model.learn(cfg.num_envs * p.n_steps)  # warm-up: compilation, first rollout
    rates: dict[int, list[float]] = {t: [] for t in threads}
    for _ in range(rounds):
        for t in threads:
            numba.set_num_threads(t)
            t0 = time.perf_counter()
            model.learn(steps, reset_num_timesteps=False)
            rates[t].append(steps / (time.perf_counter() - t0))
    env.close()
    med = {t: statistics.median(r) for t, r in rates.items()}
    best = {t: max(r) for t, r in rates.items()}
    return {
        "layer": threading_layer(),
        "torch_threads": torch.get_num_threads(),
        "steps_per_measurement": steps,
        "env_steps_per_s": {str(t): r for t, r in rates.items()},
        "median": {str(t): m for t, m in med.items()},
        "best": {str(t): b for t, b in best.items()},
        "ratio": best[threads[-1]] / best[threads[0]],
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--rollouts", type=int, default=4)
    ap.add_argument("--json")
    args = ap.parse_args()
    res = measure(args.rounds, args.rollouts)
    for t, m in res["median"].items():
        print(f"{t} numba thread(s): best {res['best'][t]:10,.0f}, median {m:10,.0f} "
              f"env-steps/s ({args.rounds} rounds)")  # fmt: skip
    print(f"ratio 2/1 (best): {res['ratio']:.2f} (layer {res['layer']}, torch threads "
          f"{res['torch_threads']})")  # fmt: skip
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=2)
    sys.stdout.flush()


if __name__ == "__main__":
    main()
