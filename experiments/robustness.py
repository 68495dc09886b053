"""Robustness to sensor noise: success / collision / tracking error against the noise level.

    PYTHONPATH=src NUMBA_NUM_THREADS=1 python experiments/robustness.py \
        [--episodes 100] [--seed 1000] [--scenario expert] [--noise 0 0.5 1 2] \
        [--out experiments/robustness.md]

Each controller (the LOS+PID autopilot and the shipped agents agents/v0/lambda0.5 and
agents/v1/lambda0.5, each in the environment it was trained in) flies the same episodes
(test seeds seed + i) at every noise level (`SensorConfig.noise`: 0 exact, 1 realistic,
2 twice as bad; `auv3d.sensors.navigation` lists the models and their numbers). The agents
were trained with exact sensing: this measures what the paper's assumption costs them.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from auv3d.analysis.evaluate import evaluate, load_controller

CONTROLLERS = ("autopilot", "agents/v0/lambda0.5", "agents/v1/lambda0.5")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--scenario", default="expert")
    ap.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.5, 1.0, 2.0])
    ap.add_argument("--controllers", nargs="+", default=list(CONTROLLERS))
    ap.add_argument("--out", default="experiments/robustness.md")
    args = ap.parse_args()
    rows = []
    for name in args.controllers:
        policy = load_controller(name)
        for noise in args.noise:
            t0 = time.perf_counter()
            m, _ = evaluate(policy, args.scenario, args.episodes, args.seed, record=False,
                            noise=noise)  # fmt: skip
            rows.append((name, noise, m, time.perf_counter() - t0))
            print(f"{name:22s} noise {noise:3g}: success {m['success_rate']:.2f} collision "
                  f"{m['collision_rate']:.2f} error {m['mean_tracking_error_m']:.2f} m "
                  f"({rows[-1][3]:.0f} s)", flush=True)  # fmt: skip
    head = (f"# Robustness to sensor noise ({args.scenario}, {args.episodes} episodes, seeds "
            f"{args.seed}+i)\n\n"
            "Command: `PYTHONPATH=src NUMBA_NUM_THREADS=1 python experiments/robustness.py "
            f"--episodes {args.episodes} --seed {args.seed} --scenario {args.scenario}`\n\n"
            "noise: `SensorConfig.noise` (0 exact, 1 realistic, 2 twice as bad; models and "
            "numbers in `auv3d.sensors.navigation`). Rates with 95 % Wilson intervals; tracking "
            "error is the true one (the reward's), not the estimate's.\n\n")  # fmt: skip
    table = [
        "| controller | noise | success | success 95% CI | collision | collision 95% CI "
        "| tracking error [m] | end reasons |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, noise, m, _ in rows:
        ends = ", ".join(f"{k} {v}" for k, v in sorted(m["end_reasons"].items()))
        s, c = m["success_ci95"], m["collision_ci95"]
        table.append(f"| {name} | {noise:g} | {m['success_rate']:.2f} | [{s[0]:.2f}, {s[1]:.2f}] "
                     f"| {m['collision_rate']:.2f} | [{c[0]:.2f}, {c[1]:.2f}] "
                     f"| {m['mean_tracking_error_m']:.2f} | {ends} |")  # fmt: skip
    Path(args.out).write_text(head + "\n".join(table) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
