"""Batched step time of a base revision against this checkout, alternated, one thread.

    python benchmarks/ab_step.py --base 18239eb [--scenario advanced deadend] [--rounds 5]

Each round runs, for the base (its `src/` exported as by `before_after.py`) and then for this
checkout, one fresh process per scenario: N = 1024 envs, one numba thread (the serial
kernel, so that the other core's neighbours and the thread pool's wake-ups stay out of it),
random actions, `--steps` batch steps after a warm-up. Prints ms per batch step, the
minimum and median over the rounds per side and scenario, and new / base. On this VM a
single run's figure moves by 5-10 % from run to run; alternating and taking medians over five
rounds separates a change of a few per cent.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from before_after import ROOT, export, run  # noqa: E402

STEP = r"""
import json, sys, time
import numba, numpy as np
numba.set_num_threads(1)
from auv3d.envs.vec_env import AUVVecEnv
scenario, steps = sys.argv[1], int(sys.argv[2])
env = AUVVecEnv(1024, scenario, seed=0)
env.reset()
acts = np.random.default_rng(0).uniform(-1, 1, (16, 1024, 2)).astype(np.float32)
for k in range(30):
    env.step(acts[k % 16])
t = time.perf_counter()
for k in range(steps):
    env.step(acts[k % 16])
print(json.dumps((time.perf_counter() - t) / steps * 1e3))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="revision to compare against")
    ap.add_argument("--scenario", nargs="+", default=["advanced", "deadend"])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    srcs = {"base": export(args.base), "new": ROOT / "src"}
    ms: dict[str, dict[str, list[float]]] = {s: {k: [] for k in srcs} for s in args.scenario}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for label, src in srcs.items():
                for sc in args.scenario:
                    ms[sc][label].append(run(src, ["-c", STEP, sc, str(args.steps)], Path(tmp)))
            print(f"round {r + 1}/{args.rounds} done", flush=True)
    print("| scenario | base ms/step (min, median) | new ms/step (min, median) | new / base |")
    print("|---|---|---|---|")
    for sc, d in ms.items():
        b, n = statistics.median(d["base"]), statistics.median(d["new"])
        print(f"| {sc} | {min(d['base']):.3f}, {b:.3f} | {min(d['new']):.3f}, {n:.3f} | "
              f"{n / b:.3f} |")  # fmt: skip
    if args.json:
        Path(args.json).write_text(json.dumps({"base": args.base, "ms_per_step": ms},
                                              indent=2) + "\n")  # fmt: skip


if __name__ == "__main__":
    main()
