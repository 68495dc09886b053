"""Robustness to sensor noise: success / collision / tracking error against the noise level.

    PYTHONPATH=src NUMBA_NUM_THREADS=1 python experiments/robustness.py \
        [--episodes 100] [--seed 1000] [--scenario expert] [--noise 0 0.5 1 2] \
        [--controllers autopilot agents/v0/lambda0.5 ...] [--out experiments/robustness.md]

Each controller flies the same episodes (seeds seed + i) at every noise level
(`SensorConfig.noise`: 0 exact, 1 realistic, 2 twice as bad; docs/sensing.md lists the models
and their numbers), each in the environment it was trained in but for the noise level. An agent
folder with seeds (<folder>/seeds/seed*/) is evaluated seed by seed and reported as mean ± std
(ddof = 1) over its seeds, beside its shipped policy. The default seed 1000 is the test set:
these numbers are reported, nothing is chosen on them.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from auv3d.analysis.evaluate import evaluate, load_controller

CONTROLLERS = ("autopilot", "agents/v0/lambda0.5", "agents/v1/lambda0.5",
               "agents/robust/lambda0.5")  # fmt: skip
KEYS = ("success_rate", "collision_rate", "mean_tracking_error_m")


def members(name: str) -> list[tuple[str, str]]:
    """(label, policy path) of a controller's shipped policy and of each of its seeds."""
    out = [(name, name)]
    seeds = sorted(Path(name).glob("seeds/*/policy.json")) if name != "autopilot" else []
    out += [(f"{name} {p.parent.name}", str(p.parent)) for p in seeds]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--scenario", default="expert")
    ap.add_argument("--noise", type=float, nargs="+", default=[0.0, 0.5, 1.0, 2.0])
    ap.add_argument("--controllers", nargs="+", default=list(CONTROLLERS))
    ap.add_argument("--out", default="experiments/robustness.md")
    args = ap.parse_args()
    t_all = time.perf_counter()
    results: dict = {}  # controller -> noise -> {"shipped": m, "seeds": [m, ...]}
    for name in args.controllers:
        for label, path in members(name):
            policy = load_controller(path)
            for noise in args.noise:
                t0 = time.perf_counter()
                m, _ = evaluate(policy, args.scenario, args.episodes, args.seed, record=False,
                                noise=noise)  # fmt: skip
                slot = results.setdefault(name, {}).setdefault(noise, {"seeds": []})
                if label == name:
                    slot["shipped"] = m
                else:
                    slot["seeds"].append(m)
                print(f"{label:34s} noise {noise:3g}: success {m['success_rate']:.2f} collision "
                      f"{m['collision_rate']:.2f} error {m['mean_tracking_error_m']:.2f} m "
                      f"({time.perf_counter() - t0:.0f} s)", flush=True)  # fmt: skip
    out = Path(args.out)
    command = ("PYTHONPATH=src NUMBA_NUM_THREADS=1 python experiments/robustness.py "
               f"--episodes {args.episodes} --seed {args.seed} --scenario {args.scenario} "
               f"--noise {' '.join(f'{k:g}' for k in args.noise)} "
               f"--controllers {' '.join(args.controllers)}")  # fmt: skip
    lines = [f"# Robustness to sensor noise ({args.scenario}, {args.episodes} episodes, seeds "
             f"{args.seed} + i)", "", f"Command: `{command}`", "",
             "noise: `SensorConfig.noise` (0 exact, 1 realistic, 2 twice as bad; "
             "docs/sensing.md). Cells: success % / collision % / true tracking error [m]; "
             "'seeds' rows are mean ± std over the training seeds, the others the shipped "
             f"policy with 95 % Wilson intervals. Wall time {time.perf_counter() - t_all:.0f} s "
             "(2-core machine, one numba thread).", "",
             "| controller | noise | success % | success 95 % CI | collision % "
             "| collision 95 % CI | tracking error [m] | end reasons |",
             "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, by_noise in results.items():
        for noise, slot in by_noise.items():
            m = slot["shipped"]
            s, c = m["success_ci95"], m["collision_ci95"]
            ends = ", ".join(f"{k} {v}" for k, v in sorted(m["end_reasons"].items()))
            lines.append(f"| {name} | {noise:g} | {100 * m['success_rate']:.0f} | "
                         f"[{100 * s[0]:.0f}, {100 * s[1]:.0f}] | {100 * m['collision_rate']:.0f} "
                         f"| [{100 * c[0]:.0f}, {100 * c[1]:.0f}] | "
                         f"{m['mean_tracking_error_m']:.2f} | {ends} |")  # fmt: skip
            if len(slot["seeds"]) >= 2:
                cells = []
                for key, scale in zip(KEYS, (100, 100, 1), strict=True):
                    v = np.array([sm[key] for sm in slot["seeds"]]) * scale
                    cells.append(f"{v.mean():.{0 if scale == 100 else 2}f} ± "
                                 f"{v.std(ddof=1):.{0 if scale == 100 else 2}f}")  # fmt: skip
                lines.append(f"| {name}, {len(slot['seeds'])} seeds | {noise:g} | {cells[0]} | "
                             f"| {cells[1]} | | {cells[2]} | |")  # fmt: skip
    out.write_text("\n".join(lines) + "\n")
    out.with_suffix(".json").write_text(json.dumps(
        {n: {f"{k:g}": v for k, v in d.items()} for n, d in results.items()}, indent=1,
        default=float) + "\n")  # fmt: skip
    print(f"wrote {out} and {out.with_suffix('.json')}")


if __name__ == "__main__":
    main()
