"""Traps (issue 23): controllers on the dead end, the trap levels and the held-out traps.

    python experiments/traps.py --policies agents/v1/lambda0.5/seeds/seed{0,1,2} replanner
        [--replan] [--seed 1000] [--episodes 100] [--scenarios deadend_random traps ...]
        [--out runs/traps] [--json experiments/traps.json]

Per controller and scenario: success (for deadend_random: escaped) with its 95 % Wilson
interval, collisions, end reasons, and over the successes the time to the goal and the path
length flown, and for the trap scenarios the same per trap kind. With --replan every policy
flies under the replanner (the hybrid, `auv3d.analysis.replanning`); its rows are keyed
"<policy> + replanner". Seeds 1000 + i are the test
set (report), 5000 + i validation (choose there).
With --out, the gallery of trap kinds (one episode of each, flown by the first controller) and
the escape figure are drawn from saved rollouts.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

SCENARIOS = ("deadend_random", "traps", "heldout_traps", "intermediate", "proficient",
             "advanced", "expert")  # fmt: skip


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policies", nargs="+", required=True)
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=1000)
    ap.add_argument("--out", default=None, help="rollouts and figures here")
    ap.add_argument("--json", default=None, help="append the results (one line) to this file")
    ap.add_argument("--replan", action="store_true", help="every policy under the replanner")
    ap.add_argument("--lambda-r", type=float, default=None,
                    help="the lambda_r a lambda-conditioned policy flies at (default: drawn "
                    "per episode, as in training)")
    args = ap.parse_args(argv)
    from auv3d.analysis.evaluate import load_controller
    from auv3d.analysis.rollout import Rollout
    from auv3d.studies.escape import escape_metrics
    from auv3d.studies.reproduce.evaluations import _config_at

    rows = {}
    rollouts = {}
    stems = {}  # result key -> the controller's file stem in the figures' rollouts
    for given in args.policies:
        policy = load_controller(given, replan=args.replan)
        spec = policy.path if args.replan else given
        stems[spec] = Path(given).name
        rows[spec] = {}
        for sc in args.scenarios:
            t = time.perf_counter()
            config = _config_at(policy, args.lambda_r) if args.lambda_r is not None else None
            m, ros = escape_metrics(policy, args.episodes, args.seed, config, scenario=sc)
            m["wall_s"] = round(time.perf_counter() - t, 1)
            kinds: dict = {}  # success per trap kind (scene traps/<kind>)
            for ro in ros:
                k = kinds.setdefault(ro.meta["scene"].split("/")[-1], [0, 0, 0])
                k[0] += 1
                k[1] += bool(ro.meta["success"])
                k[2] += ro.meta["end_reason"] == "collision"
            if len(kinds) > 1:
                m["by_kind"] = {k: {"episodes": n, "success": w, "collision": c}
                                for k, (n, w, c) in sorted(kinds.items())}  # fmt: skip
            rows[spec][sc] = m
            rollouts[(spec, sc)] = ros[:5]
            ends = ", ".join(f"{k} {v}" for k, v in sorted(m["end_reasons"].items()))
            print(f"{spec} {sc}: success {100 * m['escape_rate']:.0f} % "
                  f"[{100 * m['escape_ci95'][0]:.0f}, {100 * m['escape_ci95'][1]:.0f}], "
                  f"collision {100 * m['collision_rate']:.0f} %, time "
                  f"{m['time_to_goal_s']['mean'] or 0:.0f} s, path "
                  f"{m['path_length_m']['mean'] or 0:.0f} m ({ends})", flush=True)  # fmt: skip
            for k, v in m.get("by_kind", {}).items():
                print(f"    {k}: {v['success']}/{v['episodes']} success, {v['collision']} "
                      "collisions", flush=True)  # fmt: skip
    if args.out:
        from auv3d.analysis.trap_figures import plot_escapes, plot_trap_gallery
        from auv3d.world.traps import HELDOUT_KINDS, TRAINING_KINDS

        out = Path(args.out)
        first = next(iter(stems))
        files = []
        for sc in ("traps", "heldout_traps"):
            seen = set()
            for ro in rollouts.get((first, sc), []):
                kind = ro.meta["scene"].split("/")[-1]
                if kind not in seen:
                    seen.add(kind)
                    files.append(ro.save(out / "rollouts" / f"{kind}.npz"))
        if files:
            order = {k: i for i, k in enumerate(TRAINING_KINDS + HELDOUT_KINDS)}
            ros = sorted((Rollout.load(f) for f in files),
                         key=lambda r: order.get(r.meta["scene"].split("/")[-1], 99))  # fmt: skip
            plot_trap_gallery(ros, out / "trap_gallery.png")
        groups = {}
        for spec, stem in stems.items():
            fs = [ro.save(out / "rollouts" / "deadend_random" / f"{stem}_{k}.npz")
                  for k, ro in enumerate(rollouts.get((spec, "deadend_random"), []))]  # fmt: skip
            groups[spec] = [Rollout.load(f) for f in fs]
        if any(groups.values()):
            plot_escapes(groups, out / "deadend_escapes.png", title="deadend_random")
        print(f"wrote {out}")
    if args.json:
        with open(args.json, "a") as f:
            f.write(json.dumps({"seed": args.seed, "episodes": args.episodes,
                                "command": " ".join(["python", "experiments/traps.py",
                                                     *(argv or sys.argv[1:])]),
                                "results": rows}) + "\n")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
