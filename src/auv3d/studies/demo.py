"""`auv3d demo`: the classical autopilot on the paper's test path, with and without current.

Runs each scenario, saves the rollout (.npz), draws the figures from the saved files and writes
`demo.json` with one summary per scenario.
"""

from __future__ import annotations

import json
from pathlib import Path

from auv3d.analysis.rollout import Rollout, run_autopilot
from auv3d.world import scenarios

__all__ = ["run_demo"]

DEMO_SCENARIOS = ("test_path", "test_path_current")


def run_demo(out: str | Path = "results", echo=print) -> dict:
    from auv3d.analysis.plotting import plot_timeseries, plot_trajectory_3d

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results, saved = {}, []
    for name in DEMO_SCENARIOS:
        scenario = getattr(scenarios, name)()
        rollout_file = run_autopilot(scenario).save(out / f"{name}.npz")
        ro = Rollout.load(rollout_file)
        s = ro.summary()
        results[name] = s
        saved.append(ro)
        echo(
            f"{name:18s} success={s['success']!s:5s} mean error {s['mean_tracking_error_m']:.3f} m"
            f"  max {s['max_tracking_error_m']:.3f} m  time {s['time_s']:.1f} s"
            f"  ({s['end_reason']})"
        )
        plot_timeseries(ro, out / f"{name}_timeseries.png")
    plot_trajectory_3d(saved, out / "trajectory_3d.png", title="LOS + PID autopilot")
    (out / "demo.json").write_text(json.dumps(results, indent=2) + "\n")
    echo(f"wrote {out}/demo.json, trajectory_3d.png, *_timeseries.png and *.npz rollouts")
    return results
