"""The dead-end escape study of the reproduction report (issue 23).

The report's qualitative dead end is one episode from one start; whether a controller escapes
is better told as a rate. `escape_study` flies every controller (and the replanner baseline)
through `deadend_random` (model §8's dead end, start position and heading perturbed per
episode, seeds ``seed + i``), and gives per controller the escape rate (goal reached without a
collision) with its 95 % Wilson interval, the collision rate, how the episodes ended, and over
the escapes the time to the goal and the length of the path flown. `escape_section` writes the
report's section, `escape_cell` the summary table's dead-end cell.

A section of its own, called from `studies.reproduce` in three lines, so that it moves with
whatever module the report is split into.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from auv3d.analysis.evaluate import evaluate, wilson_interval
from auv3d.analysis.replanning import ReplannerPolicy, hybrid_name
from auv3d.analysis.rollout import Rollout

__all__ = ["ESCAPE_SCENARIO", "escape_cell", "escape_section", "escape_study"]

ESCAPE_SCENARIO = "deadend_random"
FIGURE_EPISODES = 5  # trajectories drawn per controller


def _slug(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", label.replace("λ_r=", "lambda")).strip("_")


def _stats(values) -> dict:
    v = np.asarray(values, dtype=float)
    if not v.size:
        return {"mean": None, "std": None}
    return {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1 else 0.0}


def escape_metrics(policy, episodes: int, seed: int, config=None,
                   scenario: str = ESCAPE_SCENARIO) -> tuple[dict, list[Rollout]]:  # fmt: skip
    """One controller's escape numbers over `episodes` episodes of `scenario`, and its
    rollouts (every episode is recorded: the path length needs the trajectory)."""
    m, ros = evaluate(policy, scenario, episodes, seed, config=config, record=True)
    won = [ro for ro in ros if ro.meta["success"]]
    k = len(won)
    lengths = [float(np.linalg.norm(np.diff(ro.x[:, :3], axis=0), axis=1).sum()) for ro in won]
    return {
        "episodes": episodes,
        "escaped": k,
        "escape_rate": k / episodes,
        "escape_ci95": list(wilson_interval(k, episodes)),
        "collision_rate": m["collision_rate"],
        "end_reasons": m["end_reasons"],
        "time_to_goal_s": _stats([ro.t[-1] for ro in won]),
        "path_length_m": _stats(lengths),
    }, ros


def escape_study(controllers: Sequence[tuple[str, object, object]], episodes: int, seed: int,
                 out: str | Path, workers: int = 1) -> dict:  # fmt: skip
    """`controllers`: (label, policy, env config or None) each, flown in `workers` processes
    (`common.parallel.map_jobs`). Writes a few rollouts per controller to
    out/rollouts/deadend_random/ and the figure out/figures/deadend_escapes.png (drawn from
    those files); returns {label: escape metrics}."""
    from auv3d.analysis.trap_figures import plot_escapes
    from auv3d.common.parallel import map_jobs

    def fly(c):  # the drawn episodes only travel back from a worker
        m, ros = escape_metrics(c[1], episodes, seed, c[2])
        return m, ros[:FIGURE_EPISODES]

    def cost(c):  # 100 episodes, one core: 9-16 s under a planner, 0.3-3 s without
        return 10.0 if isinstance(c[1], ReplannerPolicy) else 1.0

    out = Path(out)
    results, files = {}, {}
    flown = map_jobs(fly, controllers, workers, cost=cost)
    for (label, _, _), (m, ros) in zip(controllers, flown, strict=True):
        results[label] = m
        files[label] = [ro.save(out / "rollouts" / ESCAPE_SCENARIO / f"{_slug(label)}_{k:03d}.npz")
                        for k, ro in enumerate(ros)]  # fmt: skip
    groups = {label: [Rollout.load(f) for f in fs] for label, fs in files.items()}
    plot_escapes(groups, out / "figures" / "deadend_escapes.png",
                 title=f"{ESCAPE_SCENARIO}, first {FIGURE_EPISODES} episodes")  # fmt: skip
    return {"scenario": ESCAPE_SCENARIO, "seed": seed, "results": results}


def _pm(s: dict, fmt: str = "{:.0f}") -> str:
    return "–" if s["mean"] is None else f"{fmt.format(s['mean'])} ± {fmt.format(s['std'])}"


def escape_cell(r: dict, label: str) -> str | None:
    """The summary table's dead-end cell: escape rate [95 % interval], and the same under the
    replanner where the study flew the agent so (None without a study)."""
    results = (r.get("deadend_escape") or {}).get("results", {})
    if label not in results:
        return None

    def rate(res: dict) -> str:
        lo, hi = res["escape_ci95"]
        return f"{100 * res['escape_rate']:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"

    cell = f"{rate(results[label])} escaped"
    hybrid = results.get(hybrid_name(label))
    return cell if hybrid is None else f"{cell}; {rate(hybrid)} with the replanner"


def escape_section(r: dict) -> list[str]:
    """The report's section (Markdown lines) from the results dict; [] without a study."""
    de = r.get("deadend_escape")
    if not de:
        return []
    res = de["results"]
    n = max(v["episodes"] for v in res.values())
    lines = ["## Dead end: escape rate", "",
             f"`{de['scenario']}`: the dead end above, {n} episodes (seeds {de['seed']} + i), "
             "each started at x ~ −U(0, 10) m, y, z ~ U(−5, 5) m, yaw ~ U(−20°, 20°), pitch ~ "
             "U(−10°, 10°) (`auv3d.world.traps`). Escaped: goal reached without a collision "
             "(95 % Wilson interval); time and path length over the escapes. `replanner` is the "
             "deliberative baseline (sonar occupancy map, A*, LOS + PID: "
             "`auv3d.control.replanner`); `+ replanner` is an agent flown under it (the hybrid, "
             "`auv3d evaluate POLICY --replan`): the planner maps the sonar and hands the agent "
             "a new path when the way on leads back out, the agent does the flying.", "",
             "| controller | escaped % [95 % CI] | collision % | time to goal [s] | "
             "path flown [m] | end reasons |", "|---|---|---|---|---|---|"]  # fmt: skip
    for label, v in res.items():
        lo, hi = v["escape_ci95"]
        ends = ", ".join(f"{k} {c}" for k, c in sorted(v["end_reasons"].items()))
        lines.append(f"| {label} | {100 * v['escape_rate']:.0f} [{100 * lo:.0f}, {100 * hi:.0f}] "
                     f"| {100 * v['collision_rate']:.0f} | {_pm(v['time_to_goal_s'])} | "
                     f"{_pm(v['path_length_m'])} | {ends} |")  # fmt: skip
    lines += ["", "![escapes](figures/deadend_escapes.png)",
              f"*{de['scenario']}: the first {FIGURE_EPISODES} episodes of every controller in "
              "3D and from above; green escaped, red did not.*", ""]  # fmt: skip
    return lines
