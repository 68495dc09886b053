"""Evaluation: a policy over many episodes of a scenario, all at once, with defensible statistics.

    auv3d evaluate POLICY --scenario advanced --episodes 100 --seed 1000 [--out DIR]

POLICY is a policy folder or file (`auv3d.policies.policy`), ``autopilot`` for the LOS+PID
baseline, or ``replanner`` for the map + A* + autopilot baseline (`auv3d.analysis.replanning`);
with ``--replan`` a policy flies under that replanner, following its plans, and with
``--terminal`` the autopilot flies its last metres (`auv3d.analysis.terminal`).
Episode i is the first episode of environment i of one batch, seeded ``seed + i``: the same
episodes for every policy, and the same numbers as running them one by one (tested). Batches
hold at most `EVAL_BATCH` episodes, so that memory does not grow with the episode count beyond
one summary per episode (at most `MAX_EPISODES` per scenario). The policy acts
deterministically. Rates come with 95 % Wilson score intervals.
"""

from __future__ import annotations

import csv
import json
import math
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from auv3d.analysis.rollout import Rollout
from auv3d.control.autopilot import AutopilotGains, LOSAutopilot
from auv3d.envs.config import EnvConfig
from auv3d.envs.observation import ObservationConfig, ObservationLayout, observation_layout
from auv3d.world.terrain import height_at

__all__ = [
    "EVAL_BATCH",
    "MAX_EPISODES",
    "MAX_RECORDED",
    "AutopilotPolicy",
    "controller_meta",
    "evaluate",
    "load_controller",
    "wilson_interval",
    "write_tables",
]


EVAL_BATCH = 1024
"""Episodes flown at once; more are flown in successive batches of this size (the same
numbers: each episode is its own environment, seeded seed + i)."""
MAX_EPISODES = 100_000
"""Episodes per scenario: each keeps a summary of ~1 kB (100 MB at most)."""
MAX_RECORDED = 1024
"""Recorded episodes per scenario: each rollout holds its whole history (~2 MB at 4000 steps)."""


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (Wilson 1927); (0, 1) for n = 0."""
    if n <= 0:
        return 0.0, 1.0
    if not 0 <= successes <= n:
        raise ValueError(f"successes must be in [0, n], got {successes} of {n}")
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


class AutopilotPolicy:
    """The LOS+PID autopilot acting on observations, with SB3's `predict` signature.

    It reads the course and elevation errors and the pitch and yaw rates from the observation
    by name (``chi_err``, ``upsilon_err``, ``q``, ``r`` of `layout`, de-normalised with the
    observation scales); `episode_start` resets the integrators. `for_env` binds it to an
    environment's layout and scales."""

    def __init__(self, num: int = 1, gains: AutopilotGains | None = None, h: float = 0.1,
                 scales: ObservationConfig | None = None,
                 layout: ObservationLayout | None = None) -> None:  # fmt: skip
        self.autopilot = LOSAutopilot(num, gains, h)
        s = scales or ObservationConfig()
        self.q_max, self.r_max = s.q_max, s.r_max
        self.layout = layout or observation_layout()
        self._idx = [self.layout.index(k) for k in ("chi_err", "upsilon_err", "r", "q")]

    def for_env(self, config: EnvConfig) -> AutopilotPolicy:
        """The same autopilot (gains) for the observation layout and scales of `config`."""
        return AutopilotPolicy(1, self.autopilot.gains, config.h, config.observation,
                               observation_layout(config))  # fmt: skip

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        raw = np.asarray(obs)
        if raw.dtype.kind not in "fiu":  # as `Policy.predict`: nothing cast silently
            raise ValueError(f"observation must be real numbers, got dtype {raw.dtype}")
        obs = raw.astype(np.float64)
        single = obs.ndim == 1
        obs = np.atleast_2d(obs)
        if obs.shape[0] != self.autopilot.int_chi.shape[0]:
            self.autopilot = LOSAutopilot(obs.shape[0], self.autopilot.gains, self.autopilot.h)
        if episode_start is not None:
            self.autopilot.reset(np.asarray(episode_start, dtype=bool))
        chi, ups, r, q = self._idx
        a = self.autopilot(obs[:, chi] * math.pi, obs[:, ups] * math.pi, obs[:, r] * self.r_max,
                           obs[:, q] * self.q_max)  # fmt: skip
        a = a.astype(np.float32)
        return (a[0] if single else a), None


def load_controller(spec: str | Path, replan: bool = False, terminal: bool | str = False):
    """A policy folder/file, or the word 'autopilot' or 'replanner'; `replan`: a policy
    folder/file under the replanner (the hybrid, `auv3d.analysis.replanning`); `terminal`:
    the autopilot flies its last metres (`auv3d.analysis.terminal`), over the hybrid too,
    under the default rule (True) or the one named (`auv3d.analysis.terminal.RULES`)."""
    from auv3d.analysis.replanning import ReplannerPolicy
    from auv3d.analysis.terminal import TerminalPolicy, terminal_rule

    rule = None
    if terminal:
        rule = terminal_rule("default" if terminal is True else terminal)

    if str(spec) in ("autopilot", "replanner"):
        if replan:
            raise ValueError(f"--replan puts the replanner over a policy, not over {spec!r}")
        if terminal:
            raise ValueError(f"--terminal hands a policy's last metres to the autopilot; it "
                             f"needs a policy, not {spec!r}")  # fmt: skip
        return AutopilotPolicy() if str(spec) == "autopilot" else ReplannerPolicy()
    from auv3d.policies.policy import load_policy

    policy = load_policy(spec)
    policy = ReplannerPolicy(follower=policy) if replan else policy
    return TerminalPolicy(policy, rule) if rule is not None else policy


def controller_meta(policy, config: EnvConfig) -> dict:
    """What flew an episode, for its rollout file and every legend drawn from it: the
    controller (``autopilot`` or the policy folder), its lambda_r (the environment's, which a
    lambda-conditioned policy observes; None for the autopilot, which has no reward),
    the task version and the auv3d version."""
    from auv3d import __version__

    path = getattr(policy, "path", None)
    if isinstance(policy, AutopilotPolicy):
        name = "autopilot"
    elif path is not None:
        name = str(path)
    else:
        name = type(policy).__name__
    drawn = list(config.reward.lambda_r_range)  # lambda_r drawn per episode in this range
    baseline = name in ("autopilot", "replanner")  # no reward, no lambda_r
    lam = None if baseline or drawn else float(config.reward.lambda_r)
    meta = {"controller": name, "lambda_r": lam, "version": config.version,
            "auv3d_version": __version__}  # fmt: skip
    if drawn and not baseline:
        meta["lambda_r_range"] = drawn
    return meta


@dataclass
class _Recorder:
    """Per-step histories of the recorded episodes (float32; only those asked for, so that
    memory is bounded by the number of rollouts kept, not by the number of episodes)."""

    x: list
    fins: list
    action: list
    thrust: list
    v_c_n: list
    track: list
    reward: list
    terms: list
    sonar: list
    sonar_step: list
    steps: list
    meas: list  # the measured / estimated state row (sensors.navigation), with noise on
    track_est: list  # guidance from the estimate, with noise on


def evaluate(
    policy,
    scenario: str | Path,
    episodes: int = 100,
    seed: int = 1000,
    config: EnvConfig | None = None,
    record: bool | int = True,
    progress: bool = False,
    noise: float | None = None,
) -> tuple[dict, list]:
    """Run `episodes` episodes of `scenario` at once; returns (metrics, rollouts).

    `record`: True records every episode, False none, an integer k the first k (episodes
    0 ... k-1); the metrics come from per-episode summaries whatever is recorded.

    Without `config`, a policy that carries its training environment (`Policy.env_config`)
    is evaluated in it, anything else under the defaults.
    `metrics` has at least episodes, success_rate, collision_rate, success_ci95,
    collision_ci95, mean_tracking_error_m; `rollouts` is a list of `Rollout`, one per recorded
    episode (`record`: all, none, or the first k). `progress` shows a bar of decisions (up to
    the time limit) with the episodes finished. `noise` sets the sensor noise level
    (`SensorConfig.noise`) on that environment; with noise on, rollouts also hold the
    estimate (`meas`, `track_est`)."""
    from auv3d.common.progress import progress_bar
    from auv3d.envs import with_noise
    from auv3d.envs.core import AUVBatch

    if config is None:  # a policy flies in the environment it was trained in
        config = getattr(policy, "env_config", None)
    if noise is not None:
        config = with_noise(config, getattr(config, "version", "v0"), noise)
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    if episodes > MAX_EPISODES:
        raise ValueError(f"episodes must be at most {MAX_EPISODES:,} per scenario (each keeps "
                         f"its summary in memory), got {episodes:,}")  # fmt: skip
    if isinstance(record, bool):
        n_rec = episodes if record else 0
    elif isinstance(record, int) and record >= 0:
        n_rec = min(record, episodes)
    else:
        raise ValueError(f"record must be True, False or a count >= 0, got {record!r}")
    if n_rec > MAX_RECORDED:
        raise ValueError(f"record at most {MAX_RECORDED:,} episodes (each rollout keeps its "
                         f"whole history in memory), got {n_rec:,}")  # fmt: skip
    batches = -(-episodes // EVAL_BATCH)
    summaries: list[dict] = []
    rollouts: list = []
    bar = None
    for b in range(batches):
        first = b * EVAL_BATCH
        n = min(EVAL_BATCH, episodes - first)
        core = AUVBatch(n, scenario, config=config)
        if b == 0:
            if isinstance(policy, AutopilotPolicy):  # reads the observation by name
                policy = policy.for_env(core.config)
            names = getattr(policy, "frame_names", None)  # one frame of a stacking policy
            names = names or getattr(policy, "meta", {}).get("obs_names")
            if names is not None and list(names) != list(core.obs_names):
                raise ValueError(
                    f"the policy observes {len(names)} values ({names[-1]} last) but this "
                    f"environment gives {len(core.obs_names)} ({core.obs_names[-1]} last): "
                    "evaluate it in the environment it was trained in (its policy.json "
                    "env_config)"
                )
            limit = -(-core.config.episode.max_steps // core.repeat)
            bar = progress_bar(total=limit * batches, desc=f"evaluate {core.scenario_name}",
                               unit="step", enabled=progress)  # fmt: skip
        s, r = _evaluate_batch(policy, core, first, episodes, seed, max(n_rec - first, 0), bar)
        summaries += s
        rollouts += r
    bar.set_postfix_str(f"{episodes}/{episodes} episodes done")  # shown once more, as it ended
    bar.close()
    metrics = summarise(summaries, core.scenario_name)
    metrics["noise"] = float(core.config.sensors.noise)  # the sensor noise level it ran at
    return metrics, rollouts


def _evaluate_batch(policy, core, first: int, total: int, seed: int, n_rec: int, bar):
    """Episodes first ... first + N - 1 (N = core.num_envs) of an evaluation of `total`,
    the first `n_rec` of them recorded: (summaries, rollouts)."""
    N = core.num_envs
    n_rec = min(n_rec, N)
    for i in range(N):
        core.seed_env(i, seed + first + i)
        core.reset_env(i)
    if hasattr(policy, "bind"):  # the replanner reads the sonar and navigation of the batch
        policy.bind(core)
    running = np.ones(N, dtype=bool)
    summaries: list[dict | None] = [None] * N
    end_step = np.zeros(N, dtype=np.int64)
    rec = _Recorder(*([] for _ in range(13)))
    estimating = core.nav_consts.nav_on
    period = core.config.sonar.update_period_steps

    K = slice(0, n_rec)  # the recorded episodes

    def snapshot(action, reward):
        sim = core.sim
        rec.x.append(sim.x[K].astype(np.float32))
        rec.fins.append(sim.fins[K].astype(np.float32))
        rec.action.append(np.asarray(action, dtype=np.float32)[K])
        rec.thrust.append(sim.tau[K, 0].astype(np.float32))
        rec.v_c_n.append(sim.v_c_n[K].astype(np.float32))
        rec.track.append(sim.track[K].astype(np.float32))
        rec.reward.append(np.asarray(reward, dtype=np.float32)[K])
        rec.terms.append(core.terms[K].astype(np.float32))
        rec.steps.append(core.steps[K].copy())
        if estimating:
            rec.meas.append(core.arrays.meas[K].astype(np.float32))
            rec.track_est.append(core.nav.track[K].astype(np.float32))

    alt = _AltitudeStats(core)
    record = n_rec > 0
    obs = core.obs.copy()
    if record:
        snapshot(np.zeros((N, 2)), np.zeros(N))
        rec.sonar.append(core.dist[K].astype(np.float32))
        rec.sonar_step.append(0)
    start = np.ones(N, dtype=bool)
    step = 0
    limit = -(-core.config.episode.max_steps // core.repeat)
    at_start = bar.n
    while running.any():
        action, _ = policy.predict(obs, episode_start=start, deterministic=True)
        start[:] = False
        obs, reward, terminated, truncated = core.step(action)
        obs = obs.copy()
        step += 1
        if record and running[K].any():  # (nothing to keep once the recorded ones ended)
            snapshot(core.check_actions(action), reward)
            # a scan happened within this decision (several steps of h under action repeat)
            if (step * core.repeat) // period > ((step - 1) * core.repeat) // period:
                rec.sonar.append(core.dist[K].astype(np.float32))
                rec.sonar_step.append(step)
        alt.update(running)
        done = running & (terminated | truncated)
        for i in np.flatnonzero(done):
            summaries[i] = {**core.info(i, done=True)["episode_summary"], **alt.summary(i)}
            end_step[i] = step
        running &= ~done
        bar.update(1)
        finished = first + N - int(running.sum())
        bar.set_postfix_str(f"{finished}/{total} episodes done", refresh=False)
    bar.update(at_start + limit - bar.n)  # a batch that ended early: its share of the bar
    rollouts = []
    if record:
        stack = {
            k: np.stack(getattr(rec, k))
            for k in ("x", "fins", "action", "thrust", "v_c_n", "track", "reward", "terms")
        }
        sonar = np.stack(rec.sonar)
        sonar_step = np.asarray(rec.sonar_step) * core.repeat
        steps = np.stack(rec.steps)
        est = {k: np.stack(getattr(rec, k)) for k in ("meas", "track_est")} if estimating else {}
        h = core.config.h
        who = controller_meta(policy, core.config)
        for i in range(n_rec):
            T = end_step[i] + 1
            sc = core.scenarios[i]
            keep = sonar_step <= steps[T - 1, i]
            rollouts.append(
                Rollout(
                    scenario=core.scenario_name,
                    waypoints=sc.path.waypoints.copy(),
                    t=steps[:T, i] * h,
                    **{
                        k: stack[k][:T, i].astype(np.float64)
                        for k in ("x", "fins", "action", "thrust", "v_c_n", "track", "reward")
                    },
                    reward_terms=stack["terms"][:T, i].astype(np.float64),
                    **{k: v[:T, i].astype(np.float64) for k, v in est.items()},
                    sonar=sonar[keep, i],
                    sonar_t=sonar_step[keep] * h,
                    **Rollout.obstacle_arrays(sc),
                    meta={
                        "episode": first + i,
                        "seed": seed + first + i,
                        "scene": sc.name,  # a drawn episode's own name (traps: traps/<kind>)
                        "success": summaries[i]["success"],
                        "end_reason": summaries[i]["end_reason"],
                        "h": h,
                        "sonar_range_m": float(core.config.sonar.range_m),
                        "sonar_apex_deg": float(core.config.sonar.apex_deg),
                        "noise": core.config.sensors.noise,
                        **({} if sc.altitude is None else {"altitude": sc.altitude}),
                        **who,
                    },
                )
            )
    return summaries, rollouts


class _AltitudeStats:
    """Per-episode altitude error |a - a_cmd| [m] over the seabed straight below the vehicle,
    for scenarios that command an altitude (`Scenario.altitude`: terrain following)."""

    def __init__(self, core) -> None:
        self.core = core
        N = core.num_envs
        self.on = np.array([sc.altitude is not None and sc.terrain is not None
                            for sc in core.scenarios])  # fmt: skip
        self.sum, self.max = np.zeros(N), np.zeros(N)
        self.low, self.n = np.full(N, np.inf), np.zeros(N, dtype=np.int64)

    def update(self, running: np.ndarray) -> None:
        idx = np.flatnonzero(self.on & running)
        if not idx.size:
            return
        x = self.core.sim.x
        groups: dict[int, list[int]] = {}  # envs sharing one map (a fixed scenario: all)
        for i in idx:
            groups.setdefault(id(self.core.scenarios[i].terrain), []).append(i)
        for members in groups.values():
            sc = self.core.scenarios[members[0]]
            a = height_at(sc.terrain, x[members, 0], x[members, 1]) - x[members, 2]
            ok = np.isfinite(a)
            m = np.asarray(members)[ok]
            err = np.abs(a[ok] - sc.altitude)
            self.sum[m] += err
            self.max[m] = np.maximum(self.max[m], err)
            self.low[m] = np.minimum(self.low[m], a[ok])
            self.n[m] += 1

    def summary(self, i: int) -> dict:
        if not self.on[i] or self.n[i] == 0:
            return {}
        return {"mean_altitude_error_m": float(self.sum[i] / self.n[i]),
                "max_altitude_error_m": float(self.max[i]),
                "min_altitude_m": float(self.low[i])}  # fmt: skip


def summarise(summaries: list[dict], scenario: str) -> dict:
    """Scenario metrics from episode summaries (see `AUVBatch.info`)."""
    n = len(summaries)
    succ = sum(bool(s["success"]) for s in summaries)
    coll = sum(bool(s["collision"]) for s in summaries)

    def mean(key):
        vals = [s[key] for s in summaries if math.isfinite(s[key])]
        return float(np.mean(vals)) if vals else math.nan

    clear = [s["min_clearance_m"] for s in summaries if math.isfinite(s["min_clearance_m"])]
    altitude = {}
    followed = [s for s in summaries if "mean_altitude_error_m" in s]  # a commanded altitude
    if followed:  # (a level may mix episodes with and without one)
        errors = [s["mean_altitude_error_m"] for s in followed
                  if math.isfinite(s["mean_altitude_error_m"])]  # fmt: skip
        altitude = {
            "mean_altitude_error_m": float(np.mean(errors)) if errors else math.nan,
            "max_altitude_error_m": float(max(s["max_altitude_error_m"] for s in followed)),
            "min_altitude_m": float(min(s["min_altitude_m"] for s in followed)),
        }
    return {
        "scenario": scenario,
        "episodes": n,
        "success_rate": succ / n,
        "success_ci95": list(wilson_interval(succ, n)),
        "collision_rate": coll / n,
        "collision_ci95": list(wilson_interval(coll, n)),
        "mean_tracking_error_m": mean("mean_tracking_error_m"),
        "iae_cross_track_m_s": mean("iae_cross_track_m_s"),
        "iae_vertical_track_m_s": mean("iae_vertical_track_m_s"),
        "mean_min_clearance_m": float(np.mean(clear)) if clear else math.inf,
        "min_clearance_m": float(np.min(clear)) if clear else math.inf,
        "control_effort": mean("control_effort"),
        "episode_time_s": mean("time_s"),
        "progress_fraction": mean("progress_fraction"),
        "median_final_distance_m": float(np.median([s["final_distance_m"] for s in summaries])),
        "end_reasons": dict(Counter(s["end_reason"] for s in summaries)),
        **altitude,
    }


# (metrics key, table header, format); rates are printed in % as README and report print
# them (the JSON and CSV keep the fractions their keys name)
_COLUMNS = (
    ("scenario", "scenario", "{}"),
    ("episodes", "episodes", "{}"),
    ("success_rate", "success [%]", "{:.0f}%"),
    ("success_ci95", "success 95% CI [%]", "[{:.0f}, {:.0f}]%"),
    ("collision_rate", "collision [%]", "{:.0f}%"),
    ("collision_ci95", "collision 95% CI [%]", "[{:.0f}, {:.0f}]%"),
    ("mean_tracking_error_m", "tracking error [m]", "{:.2f}"),
    ("iae_cross_track_m_s", "IAE e [m s]", "{:.0f}"),
    ("iae_vertical_track_m_s", "IAE h [m s]", "{:.0f}"),
    ("mean_min_clearance_m", "min clearance, mean of the episodes' [m]", "{:.2f}"),
    ("min_clearance_m", "min clearance, least episode's [m]", "{:.2f}"),
    ("control_effort", "effort", "{:.2f}"),
    ("episode_time_s", "time [s]", "{:.0f}"),
)


def _fmt(fmt: str, v) -> str:
    if fmt.endswith("%"):  # a rate (or its interval) as a percentage
        fmt = fmt[:-1]
        v = [100 * x for x in v] if isinstance(v, (list, tuple)) else 100 * v
    return fmt.format(*v) if isinstance(v, (list, tuple)) else fmt.format(v)


def _altitude_cell(m: dict) -> str:
    """Mean / max altitude error [m] of a terrain-following scenario, else a dash."""
    if "mean_altitude_error_m" not in m:
        return "–"
    return f"{m['mean_altitude_error_m']:.2f} / {m['max_altitude_error_m']:.2f}"


def markdown_table(results: dict[str, dict]) -> str:
    """The metrics of `evaluate` per scenario as a Markdown table (rates in %; "min
    clearance" is each episode's smallest distance to an obstacle surface, as the mean over
    the episodes and as the least of them; inf: no obstacle; the altitude error only where a
    scenario measures it)."""
    altitude = any("mean_altitude_error_m" in m for m in results.values())
    head = "| " + " | ".join(c[1] for c in _COLUMNS)
    head += " | altitude error mean / max [m]" if altitude else ""
    head += " | end reasons |"
    sep = "|" + "---|" * (len(_COLUMNS) + 1 + altitude)
    rows = []
    for m in results.values():
        ends = ", ".join(f"{k} {v}" for k, v in sorted(m["end_reasons"].items()))
        cells = [_fmt(c[2], m[c[0]]) for c in _COLUMNS] + ([_altitude_cell(m)] if altitude else [])
        rows.append("| " + " | ".join(cells) + f" | {ends} |")
    return "\n".join([head, sep, *rows]) + "\n"


def write_tables(results: dict[str, dict], out: str | Path) -> None:
    """metrics.json, metrics.csv and metrics.md in `out`."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(results, indent=2) + "\n")
    with (out / "metrics.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow([c[0] for c in _COLUMNS] + ["end_reasons"])
        for m in results.values():
            w.writerow(
                [json.dumps(m[c[0]]) if isinstance(m[c[0]], list) else m[c[0]] for c in _COLUMNS]
                + [json.dumps(m["end_reasons"])]
            )
    (out / "metrics.md").write_text(markdown_table(results))
