"""Where `encmix50-encft2` seed 2 under the closeness-0.6 gate fails on the encounters: each
validation episode's kind and end reason, and for those that end beside the goal the final
distance to it and the cross-track and vertical errors there (experiments/seabed.md, "The
encounters last"), and where along the path each head-on encounter meets the vehicle
(a vehicle at the cruise speed meets the sphere at x = x0 * CRUISE / (CRUISE + v)) against its
end reason ("A level defect"). A diagnostic, run once on that run's policy (a run folder, not
shipped: `python experiments/run.py --name encmix50-encft2 ...`, the command in log.jsonl):

    PYTHONPATH=src python experiments/encounter_failures.py \
        --policy runs/exp/encmix50-encft2/lambda0.5_seed2/policy [--episodes 500]
"""

from __future__ import annotations

import argparse
import collections

import numpy as np

from auv3d.analysis.evaluate import evaluate
from auv3d.analysis.terminal import TerminalConfig, TerminalPolicy
from auv3d.common.threads import set_threads
from auv3d.envs.core import AUVBatch
from auv3d.policies.policy import load_policy
from auv3d.sim import guidance as gd
from auv3d.world.traffic import CRUISE


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", required=True, help="a policy folder")
    ap.add_argument("--episodes", type=int, default=500)
    args = ap.parse_args()
    set_threads(1)
    gate = TerminalConfig(distance_m=40, closeness=0.6, time_to_contact_s=10, confirm_scans=2)
    policy = TerminalPolicy(load_policy(args.policy), gate)
    metrics, rollouts = evaluate(policy, "traffic_encounters", args.episodes, 5000, record=True)
    print(f"success {metrics['success_rate']:.3f}, collisions {metrics['collision_rate']:.3f}")
    ends, beside = collections.Counter(), collections.defaultdict(list)
    for r in rollouts:
        kind, reason = r.meta["scene"], r.meta["end_reason"]
        ends[kind, reason] += 1
        if reason == "end_of_path":
            dist = float(np.linalg.norm(r.x[-1, :3] - r.waypoints[-1]))
            beside[kind].append((round(dist, 2), round(float(r.track[-1, gd.E]), 2),
                                 round(float(r.track[-1, gd.H]), 2)))  # fmt: skip
    for (kind, reason), n in sorted(ends.items()):
        print(kind, reason, n)
    for kind, rows in beside.items():
        print(kind, len(rows), "ending beside the goal: (distance, e, h) [m]", rows)
    # Each episode's own draw again (env i of the evaluation is seeded 5000 + i)
    one, meetings = AUVBatch(1, "traffic_encounters"), collections.defaultdict(collections.Counter)
    for i, r in enumerate(rollouts):
        one.seed_env(0, 5000 + i)
        one.reset_env(0)
        sc = one.scenarios[0]
        if sc.name.endswith("head_on"):
            meet = sc.obstacle_centers[0, 0] * CRUISE / (CRUISE - sc.obstacle_velocities[0, 0])
            band = min(int(meet // 5) * 5, 95)
            meetings[band][r.meta["end_reason"]] += 1
    for band in sorted(meetings):
        print(f"head-on meeting at x {band}-{band + 5} m: {dict(meetings[band])}")


if __name__ == "__main__":
    main()
