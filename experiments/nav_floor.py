"""How far the navigation estimate is from the truth at the end of an episode: the bound it
sets on success (within 1 m of the last waypoint, judged on the truth).

    PYTHONPATH=src NUMBA_NUM_THREADS=1 python experiments/nav_floor.py [--noise 1]
        [--scenario beginner] [--episodes 40] [--seed 5000]

The LOS + PID autopilot flies the episodes (beginner has no obstacles, so it ends them at the
goal); for each, the horizontal estimate error at the last step, and its component across the
direction of travel (what makes a vehicle pass beside the goal). Validation seeds by default.
"""

from __future__ import annotations

import argparse

import numpy as np

from auv3d.analysis.evaluate import AutopilotPolicy, evaluate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--noise", type=float, default=1.0)
    ap.add_argument("--scenario", default="beginner")
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--seed", type=int, default=5000)
    a = ap.parse_args()
    m, ros = evaluate(AutopilotPolicy(), a.scenario, a.episodes, a.seed, noise=a.noise)
    final, across = [], []
    for ro in ros:
        e = ro.meas[-1, :2] - ro.x[-1, :2]
        d = ro.x[-1, :2] - ro.x[-20, :2]
        d /= np.linalg.norm(d)
        final.append(np.hypot(*e))
        across.append(abs(-e[0] * d[1] + e[1] * d[0]))
    final, across = np.array(final), np.array(across)
    print(f"{a.scenario}, noise {a.noise:g}, {a.episodes} episodes from seed {a.seed}: autopilot "
          f"success {m['success_rate']:.2f}")  # fmt: skip
    print(f"final horizontal estimate error: median {np.median(final):.2f} m, 90th percentile "
          f"{np.percentile(final, 90):.2f} m, within 1 m {np.mean(final < 1):.2f}")  # fmt: skip
    print(f"across the direction of travel: median {np.median(across):.2f} m, within 1 m "
          f"{np.mean(across < 1):.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
