"""Validation metrics of trained policies at a sensor noise level, as one log line each.

    PYTHONPATH=src NUMBA_NUM_THREADS=1 python experiments/validate_noise.py --name NAME \
        --noise 1 POLICY_DIR [POLICY_DIR ...] [--episodes 100] [--log experiments/log.jsonl]

Used to compare, on the validation episodes (seeds 5000 + i, the levels of run.py), agents
trained on exact sensing with agents trained on noisy sensing, both flown at `--noise`: the
choice of what ships as the robust agent is made on these lines, never on the test seeds.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from run import LEVELS, VALIDATION_SEED

from auv3d.analysis.evaluate import evaluate
from auv3d.policies.policy import load_policy


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policies", nargs="+")
    ap.add_argument("--name", required=True)
    ap.add_argument("--noise", type=float, required=True)
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--log", default=str(Path(__file__).parent / "log.jsonl"))
    a = ap.parse_args()
    for folder in a.policies:
        policy = load_policy(folder)
        t0 = time.perf_counter()
        val = {}
        for sc in LEVELS:
            m, _ = evaluate(policy, sc, a.episodes, VALIDATION_SEED, record=False, noise=a.noise)
            val[sc] = {k: m[k] for k in ("success_rate", "collision_rate",
                                         "mean_tracking_error_m", "median_final_distance_m",
                                         "end_reasons")}  # fmt: skip
        training = policy.meta.get("training", {})
        line = {
            "name": a.name,
            "lambda_r": training.get("lambda_r"),
            "seed": training.get("seed"),
            "policy": folder,
            "noise": a.noise,
            "validation_seed": VALIDATION_SEED,
            "validation": val,
            "validation_wall_s": round(time.perf_counter() - t0, 1),
            "command": " ".join(["python", "experiments/validate_noise.py", *sys.argv[1:]]),
            "note": f"validation only: an existing policy flown at sensor noise {a.noise:g}",
            "train_wall_s": training.get("wall_time_s", float("nan")),
        }
        n = len(val)
        line["mean_success"] = sum(v["success_rate"] for v in val.values()) / n
        line["mean_collision"] = sum(v["collision_rate"] for v in val.values()) / n
        line["mean_error_m"] = sum(v["mean_tracking_error_m"] for v in val.values()) / n
        with open(a.log, "a") as f:
            f.write(json.dumps(line) + "\n")
        print(f"{folder}: mean validation success {line['mean_success']:.2f} at noise "
              f"{a.noise:g}", flush=True)  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
