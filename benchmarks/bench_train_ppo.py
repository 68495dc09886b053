"""Training throughput of PPO settings on one preset, measured back to back in one process.

    python benchmarks/bench_train_ppo.py --preset v1 --steps 200000 \
        --variant base: --variant b4096e3:ppo.batch_size=4096,ppo.n_epochs=3

Each variant trains a warm-up stage and then `--steps` more on `beginner`
(`auv3d.studies.bench.run_train_bench`'s protocol); the figure is the second stage's
env-steps per second of wall time, rollouts and updates included. Variants are
interleaved over `--rounds` rounds and the median is printed, so that a change in the
machine's load hits every variant alike. Issue 20, item 3.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="v1")
    ap.add_argument("--steps", type=int, default=200_000)
    ap.add_argument("--warmup", type=int, default=20_000)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--variant", action="append", required=True, metavar="NAME:K=V,K=V")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    from auv3d.common.threads import machine_line
    from auv3d.training.train import resolve_config, train

    variants = {}
    for v in args.variant:
        name, _, sets = v.partition(":")
        variants[name] = [s for s in sets.split(",") if s]
    rates: dict[str, list[float]] = {k: [] for k in variants}
    print(machine_line(), flush=True)
    for r in range(args.rounds):
        for name, sets in variants.items():
            stages = ['curriculum.stages=["beginner", "beginner"]',
                      f"curriculum.steps=[{args.warmup}, {args.steps}]"]  # fmt: skip
            cfg = resolve_config(args.preset, overrides=[*stages, *sets], threads=args.threads)
            with tempfile.TemporaryDirectory() as tmp:
                state = train(cfg, Path(tmp) / "run", echo=lambda *a: None, progress=False)
            st = state["stages"][1]
            rates[name].append(st["steps"] / st["wall_time_s"])
            print(f"round {r} {name}: {rates[name][-1]:,.0f} env-steps/s", flush=True)
    out = {k: {"sets": variants[k], "median_env_steps_per_s": statistics.median(v),
               "runs": v} for k, v in rates.items()}  # fmt: skip
    base = next(iter(out))
    for k, v in out.items():
        ratio = v["median_env_steps_per_s"] / out[base]["median_env_steps_per_s"]
        print(f"{k:12s} {v['median_env_steps_per_s']:10,.0f} env-steps/s  {ratio:5.2f}x {base}")
    if args.json:
        Path(args.json).write_text(json.dumps({"preset": args.preset, "threads": args.threads,
                                               "machine": machine_line(), "variants": out},
                                              indent=2) + "\n")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
