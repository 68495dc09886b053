"""One training experiment: `auv3d train`, then evaluation on the validation seeds, one log line.

    python experiments/run.py --name NAME --lambda-r 0.5 --seed 1 [--preset default]
        [--set KEY=VALUE ...] [--total-steps N] [--threads 1] [--log experiments/log.jsonl]

Validation episodes are seeded 5000 + i (100 per level, intermediate ... expert): they are
disjoint from the evaluation (test) seeds 1000 + i, which no choice is ever made on. The run
folder is runs/exp/NAME/lambda<L>_seed<S>; the log line holds the command, the resolved
overrides, the seed, the validation metrics per level and the wall time, so every table in
experiments/README.md can be regenerated from the log.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

VALIDATION_SEED = 5000
LEVELS = ("intermediate", "proficient", "advanced", "expert")
ROOT = Path(__file__).resolve().parent.parent


def validate(policy_dir: Path, episodes: int, seed: int = VALIDATION_SEED,
             scenarios=LEVELS, lambda_r: float | None = None) -> dict:  # fmt: skip
    """Validation metrics per level; a lambda-conditioned policy is validated at lambda_r."""
    from auv3d.analysis.evaluate import evaluate
    from auv3d.policies.policy import load_policy

    policy = load_policy(policy_dir)
    config = None
    if "lambda_r" in policy.meta["obs_names"] and lambda_r is not None:
        config = policy.env_config.replace(reward={"lambda_r": lambda_r, "lambda_r_range": []})
    out = {}
    for sc in scenarios:
        m, _ = evaluate(policy, sc, episodes, seed, config=config, record=False)
        out[sc] = {k: m[k] for k in ("success_rate", "collision_rate", "mean_tracking_error_m",
                                     "median_final_distance_m", "end_reasons")}  # fmt: skip
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--name", required=True)
    ap.add_argument("--lambda-r", type=float, required=True)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--preset", default="default")
    ap.add_argument("--config", default=None, help="TrainConfig TOML on top of the preset")
    ap.add_argument("--set", action="append", default=[], dest="overrides")
    ap.add_argument("--total-steps", type=int, default=None)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--episodes", type=int, default=100, help="validation episodes per level")
    ap.add_argument("--levels", nargs="+", default=list(LEVELS),
                    help="validation levels and scenarios (default: %(default)s)")  # fmt: skip
    ap.add_argument("--extra", nargs="*", default=[],
                    help="scenarios validated besides the levels (e.g. deadend_random traps "
                    "heldout_traps), logged under validation_extra, not in the means")  # fmt: skip
    ap.add_argument("--log", default=str(ROOT / "experiments" / "log.jsonl"))
    ap.add_argument("--runs", default=str(ROOT / "runs" / "exp"))
    args = ap.parse_args(argv)
    run_dir = Path(args.runs) / args.name / f"lambda{args.lambda_r:g}_seed{args.seed}"
    cmd = [sys.executable, "-m", "auv3d.cli", "train", "--lambda-r", str(args.lambda_r),
           "--seed", str(args.seed), "--preset", args.preset, "--threads", str(args.threads),
           "--out", str(run_dir)]  # fmt: skip
    if args.config:
        cmd += ["--config", args.config]
    for o in args.overrides:
        cmd += ["--set", o]
    if args.total_steps:
        cmd += ["--total-steps", str(args.total_steps)]
    t0 = time.perf_counter()
    if not (run_dir / "policy" / "policy.json").exists():
        resume = (run_dir / "state.json").exists()
        c = [*cmd[:4], "--resume", str(run_dir), "--threads", str(args.threads)] if resume else cmd
        subprocess.run(c, check=True, env={**__import__("os").environ, "NUMBA_NUM_THREADS":
                                           str(args.threads)})  # fmt: skip
    train_s = time.perf_counter() - t0
    import numba

    numba.set_num_threads(min(args.threads, numba.config.NUMBA_NUM_THREADS))
    t1 = time.perf_counter()
    val = validate(run_dir / "policy", args.episodes, lambda_r=args.lambda_r,
                   scenarios=args.levels)  # fmt: skip
    extra = validate(run_dir / "policy", args.episodes, scenarios=args.extra,
                     lambda_r=args.lambda_r) if args.extra else {}  # fmt: skip
    state = json.loads((run_dir / "state.json").read_text())
    row = {
        "name": args.name,
        "lambda_r": args.lambda_r,
        "seed": args.seed,
        "preset": args.preset,
        "config": args.config,
        "overrides": args.overrides,
        "total_steps": state.get("summary", {}).get("total_steps"),
        "train_wall_s": round(state.get("summary", {}).get("wall_time_s", train_s), 1),
        "validation_wall_s": round(time.perf_counter() - t1, 1),
        "threads": args.threads,
        "command": " ".join(["python", "experiments/run.py", *(argv or sys.argv[1:])]),
        "run_dir": str(run_dir.relative_to(ROOT)) if run_dir.is_relative_to(ROOT) else str(run_dir),
        "validation_seed": VALIDATION_SEED,
        "validation": val,
        **({"validation_extra": extra} if extra else {}),
        "mean_success": sum(v["success_rate"] for v in val.values()) / len(val),
        "mean_collision": sum(v["collision_rate"] for v in val.values()) / len(val),
        "mean_error_m": sum(v["mean_tracking_error_m"] for v in val.values()) / len(val),
    }
    with open(args.log, "a") as f:
        f.write(json.dumps(row) + "\n")
    print(f"{args.name} lambda {args.lambda_r} seed {args.seed}: success "
          f"{row['mean_success']:.2f} collision {row['mean_collision']:.2f} error "
          f"{row['mean_error_m']:.2f} m ({row['train_wall_s']:.0f} s train)")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
