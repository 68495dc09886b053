"""Which obstacle each collision hit, and when the sonar's field of view first held it.

    PYTHONPATH=src python experiments/traffic_hits.py --policies \
        agents/traffic/lambda0.5/seeds/seed0 ... [--scenario traffic] [--seed 5000] \
        [--episodes 100]

For every collision of the episodes (seed 5000 + i: validation) it prints the obstacle
nearest the vehicle at contact, whether it moves and at what speed, how long before contact
it first came within the sonar's range and field of view (its centre's angle off the
vehicle's x axis, less its angular radius, within half the apex; checked every 5 steps), and
its bearing in the body frame at contact (0 ahead, +-180 behind).
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from auv3d.analysis.evaluate import evaluate
from auv3d.policies.policy import load_policy
from auv3d.vehicle.rotations import Rzyx


def hits(ro) -> dict:
    t_end, p = ro.t[-1], ro.x[-1, :3]
    centers, _ = ro.obstacles_at(t_end)
    j = int(np.argmin(np.linalg.norm(centers - p, axis=1) - ro.obstacle_radii))
    r = float(ro.obstacle_radii[j])
    rng, apex = ro.meta["sonar_range_m"], ro.meta["sonar_apex_deg"]
    seen = None
    for k in range(0, len(ro.t), 5):
        d = ro.obstacles_at(ro.t[k])[0][j] - ro.x[k, :3]
        L = float(np.linalg.norm(d))
        if L - r > rng:
            continue
        db = Rzyx(*ro.x[k, 3:6]).T @ d
        off = math.degrees(math.acos(max(-1.0, min(1.0, db[0] / L))))
        if off - math.degrees(math.asin(min(1.0, r / L))) <= apex / 2:
            seen = float(t_end - ro.t[k])
            break
    db = Rzyx(*ro.x[-1, 3:6]).T @ (centers[j] - p)
    v = ro.obstacle_velocities[j] if len(ro.obstacle_velocities) else np.zeros(3)
    return {"episode": ro.meta["episode"], "obstacle": j, "radius_m": r,
            "speed_m_s": float(np.linalg.norm(v)), "seen_s_before": seen,
            "bearing_deg": math.degrees(math.atan2(db[1], db[0]))}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--policies", nargs="+", required=True)
    ap.add_argument("--scenario", default="traffic")
    ap.add_argument("--seed", type=int, default=5000)
    ap.add_argument("--episodes", type=int, default=100)
    args = ap.parse_args()
    for path in args.policies:
        m, ros = evaluate(load_policy(path), args.scenario, episodes=args.episodes, seed=args.seed)
        print(f"{path}: success {m['success_rate']:.2f}, collision {m['collision_rate']:.2f}")
        for ro in ros:
            if ro.meta["end_reason"] == "collision":
                print("  ", hits(ro))


if __name__ == "__main__":
    main()
