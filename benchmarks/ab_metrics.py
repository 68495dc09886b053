"""Full-precision evaluation metrics of the shipped agents, to compare two code versions.

Run it once per source tree and compare the two JSON files (every metric and the sum of every
recorded state must be identical when a change is meant to keep the numbers):

    PYTHONPATH=/path/to/old/src python benchmarks/ab_metrics.py old.json
    PYTHONPATH=src python benchmarks/ab_metrics.py new.json
    python benchmarks/ab_metrics.py --compare old.json new.json

(Trees from before the layered packages import `auv3d.evaluate`; both are tried.)
"""

from __future__ import annotations

import json
import sys

CASES = [
    ("agents/v0/lambda0.5", "expert", 30),
    ("agents/v1/lambda0.5", "expert", 30),
    ("autopilot", "advanced", 30),
    ("agents/v0/lambda0.9", "test_path_current", 1),
]


def measure(path: str) -> None:
    try:
        from auv3d.analysis.evaluate import evaluate, load_controller
    except ImportError:  # a tree from before the layered packages
        from auv3d.evaluate import evaluate, load_controller
    out = {}
    for spec, scenario, n in CASES:
        metrics, rollouts = evaluate(load_controller(spec), scenario, episodes=n, seed=2000)
        row = {k: repr(v) for k, v in sorted(metrics.items()) if isinstance(v, (int, float))}
        row["x_sum"] = repr(float(sum(r.x.sum() for r in rollouts)))
        out[f"{spec}@{scenario}"] = row
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
    print(f"wrote {path} ({len(out)} cases)")


def compare(a_path: str, b_path: str) -> int:
    a, b = (json.load(open(p)) for p in (a_path, b_path))
    bad = 0
    for case in a:
        diff = {k: (a[case][k], b[case].get(k)) for k in a[case] if a[case][k] != b[case].get(k)}
        bad += bool(diff)
        print(case, "identical" if not diff else diff)
    return 1 if bad else 0


if __name__ == "__main__":
    if sys.argv[1] == "--compare":
        sys.exit(compare(sys.argv[2], sys.argv[3]))
    measure(sys.argv[1])
