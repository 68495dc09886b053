"""Robustness to sensor noise: success on the truth and on the estimate, collisions, the
navigation bound, against the sensor setting.

    PYTHONPATH=src NUMBA_NUM_THREADS=1 python experiments/robustness.py \
        [--episodes 100] [--seed 1000] [--scenario expert] [--settings 0 1 2 stress30] \
        [--controllers autopilot agents/v1/lambda0.5 ...] [--out experiments/robustness.md] \
        [--workers 2]

Settings (`auv3d.sensors.navigation.SETTINGS`, docs/sensing.md): 0 exact, 1 realistic (the
USBL model that follows the geometry), 2 every sigma and the fix period doubled, stress30 one
1 m fix every 30 s. Each controller flies the same episodes (seeds seed + i) at every
setting, in the environment it was trained in but for its sensors, which are the setting's
(not the numbers a policy was trained with; its sonar despeckling, `sonar_persistence_m`, is
the vehicle's processing and stays as trained). The navigation bound (auv3d.analysis.navigation)
is measured on each controller's own episodes. An agent folder with seeds
(<folder>/seeds/seed*/) is evaluated seed by seed and reported as mean ± std (ddof = 1) over
its seeds, beside its shipped policy. The default seed 1000 is the test set: these numbers
are reported, nothing is chosen on them (choose on --seed 5000, the validation episodes).
A controller PATH+terminal is the policy with terminal guidance (auv3d.analysis.terminal),
PATH+terminal:persistent the same under its `persistent` rule.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from auv3d.analysis.evaluate import load_controller
from auv3d.analysis.navigation import evaluate_setting
from auv3d.common.parallel import map_jobs
from auv3d.common.threads import set_threads
from auv3d.sensors.navigation import SETTINGS

CONTROLLERS = ("autopilot", "agents/v0/lambda0.5", "agents/v1/lambda0.5",
               "agents/robust/lambda0.5")  # fmt: skip
KEYS = ("success_rate", "estimate_success_rate", "collision_rate", "navigation_bound",
        "reachable_bound", "mean_tracking_error_m")  # fmt: skip
SCALES = (100, 100, 100, 100, 100, 1)


TERMINAL = "+terminal"  # PATH+terminal[:RULE]: the policy with terminal guidance (its rule)


def split(name: str) -> tuple[str, str]:
    """(policy path, suffix) of a controller name: the suffix ``+terminal`` or
    ``+terminal:RULE`` (auv3d.analysis.terminal.RULES), or empty."""
    base, sep, rule = name.partition(TERMINAL)
    return base, sep + rule


def members(name: str) -> list[tuple[str, str]]:
    """(label, policy path) of a controller's shipped policy and of each of its seeds."""
    base, tail = split(name)
    out = [(name, name)]
    seeds = sorted(Path(base).glob("seeds/*/policy.json")) if base != "autopilot" else []
    out += [(f"{name} {p.parent.name}", f"{p.parent}{tail}") for p in seeds]
    return out


def load(path: str):
    """The controller of a `members` path (auv3d.analysis.terminal with the suffix)."""
    base, tail = split(path)
    rule = tail.removeprefix(TERMINAL).removeprefix(":") or "default"
    return load_controller(base, terminal=rule if tail else False)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--scenario", default="expert")
    ap.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=list(SETTINGS))
    ap.add_argument("--controllers", nargs="+", default=list(CONTROLLERS))
    ap.add_argument("--out", default="experiments/robustness.md")
    ap.add_argument("--workers", type=int, default=1,
                    help="processes the evaluations run in (common.parallel)")  # fmt: skip
    args = ap.parse_args()
    set_threads(1)
    t_all = time.perf_counter()
    results: dict = {}  # controller -> noise -> {"shipped": m, "seeds": [m, ...]}
    jobs = [(name, label, path, setting) for name in args.controllers
            for label, path in members(name) for setting in args.settings]  # fmt: skip
    policies = {path: load(path) for _, _, path, _ in jobs}

    def run(job):
        t0 = time.perf_counter()
        m = evaluate_setting(policies[job[2]], job[3], args.scenario, args.episodes, args.seed)
        return m, time.perf_counter() - t0

    def done(i, res):
        (_, label, _, setting), (m, wall) = jobs[i], res
        print(f"{label:34s} {setting:8s}: success {m['success_rate']:.2f} (estimate "
              f"{m['estimate_success_rate']:.2f}, bound {m['navigation_bound']:.2f}) "
              f"collision {m['collision_rate']:.2f} ({wall:.0f} s)", flush=True)  # fmt: skip

    for (name, label, _, setting), (m, _) in zip(jobs, map_jobs(run, jobs, args.workers, done),
                                                 strict=True):  # fmt: skip
        slot = results.setdefault(name, {}).setdefault(setting, {"seeds": []})
        if label == name:
            slot["shipped"] = m
        else:
            slot["seeds"].append(m)
    out = Path(args.out)
    command = ("PYTHONPATH=src NUMBA_NUM_THREADS=1 python experiments/robustness.py "
               f"--episodes {args.episodes} --seed {args.seed} --scenario {args.scenario} "
               f"--settings {' '.join(args.settings)} "
               f"--controllers {' '.join(args.controllers)} --out {args.out} "
               f"--workers {args.workers}")  # fmt: skip
    lines = [f"# Robustness to sensor noise ({args.scenario}, {args.episodes} episodes, seeds "
             f"{args.seed} + i)", "", f"Command: `{command}`", "",
             "Settings (docs/sensing.md): 0 exact, 1 realistic (USBL fixes every 5 s, sigma = "
             "max(0.3 m, 1 % of the slant range), 10 % lost), 2 every sigma and the fix period "
             "doubled, stress30 one 1 m fix every 30 s. Success: on the truth (what counts); "
             "on the estimate: the estimated position reached the goal without a collision. "
             "Navigation bound: the share of episodes whose final estimate lies within the "
             "success radius of the truth across the path; reachable bound: the same within "
             "sqrt(r^2 - m^2) = 0.87 m, the widest miss the end-of-path rule (margin m = 0.5 m) "
             "lets a controller turn into a success (auv3d.analysis.navigation). "
             "'seeds' rows are mean ± std over the training seeds, the others the shipped "
             f"policy (success with its 95 % Wilson interval). Wall time "
             f"{time.perf_counter() - t_all:.0f} s (2-core machine, {args.workers} worker "
             "process(es) of one numba thread). '+terminal': the policy with terminal guidance "
             "(auv3d.analysis.terminal).", "",
             "| controller | setting | success % | success 95 % CI | success on the estimate % "
             "| collision % | navigation bound % | reachable bound % | tracking error [m] "
             "| end reasons |", "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for name, by_setting in results.items():
        for setting, slot in by_setting.items():
            m = slot["shipped"]
            s = m["success_ci95"]
            ends = ", ".join(f"{k} {v}" for k, v in sorted(m["end_reasons"].items()))
            bound, reach = ("-", "-") if setting == "0" else (
                f"{100 * m['navigation_bound']:.0f}", f"{100 * m['reachable_bound']:.0f}")
            lines.append(f"| {name} | {setting} | {100 * m['success_rate']:.0f} | "
                         f"[{100 * s[0]:.0f}, {100 * s[1]:.0f}] | "
                         f"{100 * m['estimate_success_rate']:.0f} | "
                         f"{100 * m['collision_rate']:.0f} | {bound} | {reach} | "
                         f"{m['mean_tracking_error_m']:.2f} | {ends} |")  # fmt: skip
            if len(slot["seeds"]) >= 2:
                c = []
                for key, scale in zip(KEYS, SCALES, strict=True):
                    v = np.array([sm[key] for sm in slot["seeds"]]) * scale
                    c.append(f"{v.mean():.{0 if scale == 100 else 2}f} ± "
                             f"{v.std(ddof=1):.{0 if scale == 100 else 2}f}")  # fmt: skip
                if setting == "0":
                    c[3] = c[4] = "-"
                lines.append(f"| {name}, {len(slot['seeds'])} seeds | {setting} | {c[0]} | | "
                             f"{c[1]} | {c[2]} | {c[3]} | {c[4]} | {c[5]} | |")  # fmt: skip
    out.write_text("\n".join(lines) + "\n")
    out.with_suffix(".json").write_text(json.dumps(
        results, indent=1,
        default=float) + "\n")  # fmt: skip
    print(f"wrote {out} and {out.with_suffix('.json')}")


if __name__ == "__main__":
    main()
