"""Terminal guidance (auv3d.analysis.terminal): the hand-over rule against sensor settings and
levels, on validation episodes.

    PYTHONPATH=src python experiments/terminal.py --policies agents/v1/lambda0.5/seeds/seed0 \
        --rules none 30:0.6 40:0.6 --settings 1 --scenarios expert [--seed 5000] \
        [--episodes 100] [--workers 2] [--log experiments/terminal.jsonl]

A rule is ``none`` (the policy alone) or ``D:c[:T[:H[:M[:E[:P]]]]]``: the autopilot takes over
within D metres of the end of the path where no sonar cell is closer than c (in each of the last
P scans) and (with T > 0) the
nearest return's time to contact has not been below T seconds over M consecutive sonar
periods, the agent keeping control H seconds after the last such approach, and flies with its
LOS elevation correction limited to E degrees (`TerminalConfig`: distance_m, closeness,
time_to_contact_s, hold_s, confirm_scans, max_elevation_deg, closeness_scans). Omitted, T, H
and E are 0 (no time-to-contact gate: ``D:c`` is the distance-and-closeness rule), M and P 1;
``D:c:T:confirm=M`` (the screening's spelling) is ``D:c:T:0:M``. The default rule,
`auv3d.analysis.terminal.TERMINAL`, is ``40:0.8:10:0:2``. Every (policy, rule, setting,
scenario) is one evaluation (`auv3d.analysis.navigation.evaluate_setting`: the policy's own
environment at the setting's sensors), run in `--workers` processes, one numba thread each;
each appends one JSON line to `--log` and the table of success / collision % is printed. The
default seed 5000 is the validation set; seed 1000 (the test set) is for reporting only.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from auv3d.analysis.evaluate import load_controller
from auv3d.analysis.navigation import evaluate_setting
from auv3d.analysis.terminal import TerminalConfig, TerminalPolicy
from auv3d.common.parallel import map_jobs
from auv3d.common.threads import set_threads
from auv3d.sensors.navigation import SETTINGS


def rule(text: str) -> TerminalConfig | None:
    if text == "none":
        return None
    parts, confirm = [], None
    for x in text.split(":"):
        if x.startswith("confirm="):  # the screening's spelling of the fifth field
            confirm = x.removeprefix("confirm=")
        else:
            parts.append(x)
    if confirm is not None and len(parts) < 5:
        parts += ["0"] * (4 - len(parts)) + [confirm]
    if not 2 <= len(parts) <= 7:
        raise SystemExit(f"a rule is none or D:c[:T[:H[:M[:E[:P]]]]], got {text!r}")
    d, c, tau, hold = [float(v) for v in parts[:4]] + [0.0] * (4 - len(parts[:4]))
    scans = int(parts[4]) if len(parts) >= 5 else 1
    cap = float(parts[5]) if len(parts) >= 6 else 0.0
    persist = int(parts[6]) if len(parts) == 7 else 1
    return TerminalConfig(distance_m=d, closeness=c, time_to_contact_s=tau, hold_s=hold,
                          confirm_scans=scans, max_elevation_deg=cap,
                          closeness_scans=persist)  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policies", nargs="+", required=True)
    ap.add_argument("--rules", nargs="+", default=["none", "40:0.6"])
    ap.add_argument("--settings", nargs="+", default=["1"], choices=list(SETTINGS))
    ap.add_argument("--scenarios", nargs="+", default=["expert"])
    ap.add_argument("--seed", type=int, default=5000)
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--log", default="experiments/terminal.jsonl")
    args = ap.parse_args()
    set_threads(1)
    rules = {r: rule(r) for r in args.rules}
    policies = {p: load_controller(p) for p in args.policies}
    jobs = [(p, r, s, sc) for p in args.policies for r in args.rules for s in args.settings
            for sc in args.scenarios]  # fmt: skip

    def run(job):
        p, r, s, sc = job
        pol = policies[p] if rules[r] is None else TerminalPolicy(policies[p], rules[r])
        t = time.perf_counter()
        m = evaluate_setting(pol, s, sc, args.episodes, args.seed)
        return m, time.perf_counter() - t

    def done(i, res):
        (p, r, s, sc), (m, wall) = jobs[i], res
        line = {"policy": p, "rule": r, "setting": s, "scenario": sc, "seed": args.seed,
                "episodes": args.episodes, "success_rate": m["success_rate"],
                "collision_rate": m["collision_rate"], "end_reasons": m["end_reasons"],
                "navigation_bound": m.get("navigation_bound"), "wall_s": round(wall, 1)}
        with Path(args.log).open("a") as f:
            f.write(json.dumps(line) + "\n")
        print(f"{p} {r} setting {s} {sc}: success {m['success_rate']:.2f} collision "
              f"{m['collision_rate']:.2f} ({wall:.0f} s)", flush=True)  # fmt: skip

    results = map_jobs(run, jobs, args.workers, done)
    cols = [(s, sc) for s in args.settings for sc in args.scenarios]
    print("\n| policy | rule | " + " | ".join(f"setting {s} {sc}" for s, sc in cols) + " |")
    print("|---|---|" + "---|" * len(cols))
    by = {job: m for job, (m, _) in zip(jobs, results, strict=True)}
    for p in args.policies:
        for r in args.rules:
            cells = [f"{100 * by[p, r, s, sc]['success_rate']:.0f} / "
                     f"{100 * by[p, r, s, sc]['collision_rate']:.0f}" for s, sc in cols]
            print(f"| {p} | {r} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
