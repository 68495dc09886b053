"""What limits success at sensor noise 1: the navigation, or the controller? Agents flown on
the expert level at noise 1 with the USBL fix every 30 s (the realistic default) and more
often, and with one sensor model at a time made exact, on validation episodes (seeds
5000 + i).

    PYTHONPATH=src NUMBA_NUM_THREADS=1 python experiments/fix_period.py
        [--policies agents/v1/lambda0.5/seeds/seed0 ...] [--periods 30 10] [--episodes 100]
        [--ablate agents/v1/lambda0.5/seeds/seed2] [--nominal] [--late-fix]

For each policy and fix period: success and collision rates, and the lateral offset from the
path (sqrt(e^2 + h^2), mean over the last 8 m before the end) of the truth and of the
estimate (what the agent steers on), median over the episodes; and the navigation bound:
the share of episodes whose final position estimate is off the truth by less than the success
radius across the path (the error's component normal to the path's end tangent). A
controller that flies the estimated path exactly to the estimated goal passes the true goal at
that normal offset, so no path-following controller steering on the estimate succeeds more
often (an upper bound, not a target: the along-track part of the error does not matter, and
an offset just under 1 m can still end by the end-of-path rule first). At noise 0 the same
numbers for comparison. Each policy flies the environment it was trained in (a robust agent:
its randomised vehicle) but for the sensor settings; `--nominal` flies every policy on the
nominal vehicle instead.

`--ablate POLICY`: a table before it, that policy at noise 1 (fix every 30 s) with each group
of sensor models of `ABLATIONS` switched off in turn. `--late-fix`: a table before both, each
policy at noise 1 (fix every 30 s) with its episodes grouped by how long before the end the
last fix came, success and navigation bound per group. Writes nothing; the tables go to
stdout as Markdown.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from auv3d.analysis.evaluate import evaluate
from auv3d.analysis.navigation import end_normal_error, navigation_bound
from auv3d.envs import with_noise
from auv3d.policies.policy import load_policy
from auv3d.sim import guidance as gd
from auv3d.vehicle.randomization import RandomizationConfig

DEFAULT_POLICIES = [f"agents/{v}/lambda0.5/seeds/seed{s}" for v in ("v1", "robust")
                    for s in range(3)]  # fmt: skip
NEAR_END_M = 8.0
# Groups of SensorConfig fields set to 0 (that model exact) in the --ablate table
ABLATIONS = {
    "AHRS heading white noise": ["heading_sigma_deg"],
    "AHRS roll/pitch and gyro noise, all biases": [
        "attitude_sigma_deg", "attitude_bias_deg", "heading_bias_deg", "attitude_bias_walk_deg",
        "heading_bias_walk_deg", "rate_sigma_deg_s", "rate_bias_deg_s", "rate_bias_walk_deg_s"],
    "DVL noise and dropouts": ["dvl_sigma_frac", "dvl_sigma_m_s", "dvl_water_sigma_frac",
                               "dvl_water_sigma_m_s", "dvl_dropout"],
    "position-fix noise (exact fixes)": ["fix_sigma_m", "fix_range_frac"],
    "sonar noise, dropouts, clutter": ["sonar_sigma_m", "sonar_sigma_frac", "sonar_dropout",
                                       "sonar_clutter"],
}  # fmt: skip


def lateral_near_end(track: np.ndarray) -> float:
    """Mean lateral offset [m] over the samples within NEAR_END_M of the end (nan if none)."""
    k = track[:, gd.DIST_END] < NEAR_END_M
    return float(np.hypot(track[k, gd.E], track[k, gd.H]).mean()) if k.any() else float("nan")


def fly(policy: str, noise: float, episodes: int, seed: int, nominal: bool = False,
        **sensors) -> tuple:  # fmt: skip
    """(config, metrics, rollouts) of `policy` on expert at `noise`, with the given
    SensorConfig fields changed; `nominal`: without the vehicle randomisation."""
    pol = load_policy(policy)
    cfg = with_noise(pol.env_config, "v1", noise)
    cfg = dataclasses.replace(cfg, sensors=dataclasses.replace(cfg.sensors, **sensors))
    if nominal:
        cfg = dataclasses.replace(cfg, randomization=RandomizationConfig())
    m, ros = evaluate(pol, "expert", episodes, seed, config=cfg)
    return cfg, m, ros


def measure(policy: str, noise: float, episodes: int, seed: int, nominal: bool = False,
            **sensors) -> tuple:  # fmt: skip
    """(metrics, truth offset, estimate offset, navigation bound) of `policy` on expert at
    `noise`, with the given SensorConfig fields changed; the bound is nan at noise 0."""
    cfg, m, ros = fly(policy, noise, episodes, seed, nominal, **sensors)
    truth = np.nanmedian([lateral_near_end(r.track) for r in ros])
    if noise == 0:
        return m, truth, truth, float("nan")
    belief = np.nanmedian([lateral_near_end(r.track_est) for r in ros])
    radius = cfg.episode.success_radius
    bound = navigation_bound(ros, radius)
    return m, truth, belief, bound


def late_fix_rows(policy: str, episodes: int, seed: int, nominal: bool = False) -> list[str]:
    """Table rows: `policy` at noise 1, its episodes grouped by the time from the last
    position fix to the end (fixes at the reset and every fix_period_s after)."""
    cfg, _, ros = fly(policy, 1.0, episodes, seed, nominal)
    period, radius = cfg.sensors.fix_period_s, cfg.episode.success_radius
    since = np.array([r.t[-1] - period * np.floor(r.t[-1] / period + 1e-9) for r in ros])
    won = np.array([bool(r.meta["success"]) for r in ros])
    inside = np.array([end_normal_error(r) < radius for r in ros])
    rows = []
    for lo in np.arange(0.0, period, period / 3):
        k = (since >= lo) & (since < lo + period / 3)
        rows.append(f"| {policy} | {lo:g}–{lo + period / 3:g} | {k.sum()} | "
                    f"{100 * won[k].mean():.0f} | {100 * inside[k].mean():.0f} |")  # fmt: skip
    return rows


def cells(m: dict, truth: float, belief: float, bound: float) -> str:
    nav = "-" if np.isnan(bound) else f"{100 * bound:.0f}"
    return (
        f"{100 * m['success_rate']:.0f} | {100 * m['collision_rate']:.0f} | {truth:.2f} | "
        f"{belief:.2f} | {nav} |"
    )


def row(policy: str, noise: float, period: float | None, episodes: int, seed: int,
        nominal: bool = False) -> str:  # fmt: skip
    extra = {} if period is None else {"fix_period_s": period}
    fix = "-" if noise == 0 else f"{period:g}"
    return f"| {policy} | {noise:g} | {fix} | " + cells(*measure(policy, noise, episodes, seed,
                                                                  nominal, **extra))  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policies", nargs="*", default=DEFAULT_POLICIES)
    ap.add_argument(
        "--periods",
        nargs="*",
        type=float,
        default=[30.0, 10.0],
        help="fix periods of the main table (none: no main table)",
    )
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--seed", type=int, default=5000)
    ap.add_argument("--ablate", default=None, metavar="POLICY")
    ap.add_argument("--nominal", action="store_true", help="no vehicle randomisation")
    ap.add_argument("--late-fix", action="store_true", help="success by the last fix's time")
    a = ap.parse_args()
    if a.late_fix:
        print("| policy | last fix before the end [s] | episodes | success % | navigation "
              "bound % |\n|---|---|---|---|---|")  # fmt: skip
        for p in a.policies:
            print("\n".join(late_fix_rows(p, a.episodes, a.seed, a.nominal)), flush=True)
        print()
    if a.ablate:
        print(f"{a.ablate} at noise 1, one group of sensor models exact at a time:\n")
        print(
            "| exact | success % | collision % | lateral offset, truth [m] | lateral offset, "
            "estimate [m] | navigation bound % |"
        )
        print("|---|---|---|---|---|---|")
        print(
            "| nothing (noise 1) | " + cells(*measure(a.ablate, 1.0, a.episodes, a.seed, a.nominal))
        )
        for name, fields in ABLATIONS.items():
            print(
                f"| {name} | "
                + cells(
                    *measure(
                        a.ablate, 1.0, a.episodes, a.seed, a.nominal, **dict.fromkeys(fields, 0.0)
                    )
                ),
                flush=True,
            )
        print()
    if not (a.policies and a.periods):
        return
    print(
        "| policy | noise | fix every [s] | success % | collision % | lateral offset, "
        "truth [m] | lateral offset, estimate [m] | navigation bound % |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for p in a.policies:
        print(row(p, 0.0, None, a.episodes, a.seed, a.nominal), flush=True)
        for period in a.periods:
            print(row(p, 1.0, period, a.episodes, a.seed, a.nominal), flush=True)


if __name__ == "__main__":
    main()
