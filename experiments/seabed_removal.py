"""Seabed removal (`sensors.sonar_floor_m`) under frozen agents, on validation episodes.

    PYTHONPATH=src python experiments/seabed_removal.py --agent agents/traffic/lambda0.5 \
        --seeds seed0 seed1 seed2 --margins 0 8 12 [--clears 0 3] [--slopes 0 30] \
        --levels terrain expert advanced traffic \
        [--seed 5000] [--episodes 100] [--log experiments/seabed_removal.jsonl]
    PYTHONPATH=src python experiments/seabed_removal.py --policies RUN/policy ... \
        --levels terrain --terminal

Each (seed folder, margin, clearance, level) is one evaluation of ``AGENT/seeds/SEED`` in its
own environment with ``sensors.sonar_floor_m`` set to the margin (0: off),
``sensors.sonar_floor_clear_m`` to the clearance and ``sensors.sonar_floor_slope_deg`` to each
of `--slopes` (the fitted floor's largest slope; 0: flat). With `--policies`, each policy flies
its own environment as trained (its margin), at each of `--slopes` where given, and with
`--terminal` also
under terminal guidance (`auv3d.analysis.terminal`). Each evaluation appends one JSON line
to `--log` (success and collision rates, end reasons, wall time). The default seed 5000 is
the validation set.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from auv3d.analysis.evaluate import evaluate
from auv3d.analysis.terminal import TerminalPolicy
from auv3d.policies.policy import load_policy
from auv3d.sensors.sonar_noise import FLOOR_LOCK, FLOOR_LOCK_M

FLOOR_CHECK = (f"{FLOOR_LOCK * 100:g} % of the downward rays within {FLOOR_LOCK_M:g} m "
               "(FLOOR_LOCK, FLOOR_LOCK_M)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--agent", help="an agent folder with seeds/<name>/")
    ap.add_argument("--seeds", nargs="+", default=["seed0", "seed1", "seed2"])
    ap.add_argument("--margins", nargs="+", type=float, default=[0.0, 8.0])
    ap.add_argument("--clears", nargs="+", type=float, default=[0.0],
                    help="sensors.sonar_floor_clear_m values, each with every margin")
    ap.add_argument("--slopes", nargs="+", type=float, default=None,
                    help="sensors.sonar_floor_slope_deg values [deg] (default: the policy's)")
    ap.add_argument("--policies", nargs="+", help="policy folders, each in its own environment")
    ap.add_argument("--terminal", action="store_true", help="also under terminal guidance")
    ap.add_argument("--levels", nargs="+", default=["terrain", "expert", "advanced", "traffic"])
    ap.add_argument("--seed", type=int, default=5000, help="first episode seed (validation)")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--log", type=Path, default=Path("experiments/seabed_removal.jsonl"))
    args = ap.parse_args()
    if (args.agent is None) == (args.policies is None):
        ap.error("give either --agent (with --seeds and --margins) or --policies")
    jobs = []  # (name, policy, (margin, clearance) or None: as trained, slope or None)
    slopes = args.slopes or [None]
    if args.agent:
        for name in args.seeds:
            policy = load_policy(Path(args.agent) / "seeds" / name)
            jobs += [(name, policy, (margin, clear), slope) for margin in args.margins
                     for clear in (args.clears if margin > 0 else [0.0])
                     for slope in (slopes if margin > 0 else [None])]  # fmt: skip
    else:
        jobs = [(path, load_policy(path), None, slope) for path in args.policies
                for slope in slopes]  # fmt: skip
    for name, policy, setting, slope in jobs:
        config = policy.env_config
        if setting is not None:
            config = config.replace(sensors={"sonar_floor_m": setting[0],
                                             "sonar_floor_clear_m": setting[1]})  # fmt: skip
        if slope is not None:
            config = config.replace(sensors={"sonar_floor_slope_deg": slope})
        controllers = [("alone", policy)]
        if args.terminal:
            controllers.append(("terminal guidance", TerminalPolicy(policy)))
        for level in args.levels:
            for how, controller in controllers:
                t0 = time.time()
                m, _ = evaluate(controller, level, episodes=args.episodes, seed=args.seed,
                                config=config, record=False)  # fmt: skip
                rec = {"agent": args.agent, "seed": name,
                       "margin_m": config.sensors.sonar_floor_m,
                       "clear_m": config.sensors.sonar_floor_clear_m,
                       "slope_deg": config.sensors.sonar_floor_slope_deg, "controller": how,
                       "level": level, "episode_seed": args.seed, "episodes": args.episodes,
                       "success": m["success_rate"], "collision": m["collision_rate"],
                       "end_reasons": m.get("end_reasons"), "wall_s": round(time.time() - t0, 1),
                       "floor_check": FLOOR_CHECK}  # fmt: skip
                print(f"{name} margin {rec['margin_m']:g} m clear {rec['clear_m']:g} m slope "
                      f"{rec['slope_deg']:g} deg {level} "
                      f"{how}: "
                      f"{100 * rec['success']:.0f} % / {100 * rec['collision']:.0f} %",
                      flush=True)  # fmt: skip
                with args.log.open("a") as f:
                    f.write(json.dumps(rec) + "\n")

if __name__ == "__main__":
    main()
