"""The evaluations a report needs, planned once and run once each (`Evaluations`), and the
results dict (metrics.json) they fill (`evaluate_all`), with the rollouts the figures and the
viewers are drawn from."""

from __future__ import annotations

import copy
import json
import re
from pathlib import Path

import numpy as np

from auv3d.analysis.evaluate import AutopilotPolicy, evaluate
from auv3d.analysis.terminal import TerminalPolicy, can_fly, terminal_name
from auv3d.studies.reproduce.agents import Agent
from auv3d.studies.reproduce.paper import (
    FRONT_LAMBDAS,
    LEVEL_SCENARIOS,
    PATH_TESTS,
    QUALITATIVE,
    ROBUST_LAMBDA,
    ROBUST_SCENARIO,
    ROBUST_SETTINGS,
    SEABED_LEVELS,
    SEABED_TESTS,
)

__all__ = ["Evaluations", "evaluate_all", "level_average"]


def _config_at(policy, lam: float | None):
    """The environment to evaluate `policy` in: its own, with lambda_r fixed at `lam` if given
    (a lambda-conditioned policy observes it)."""
    cfg = getattr(policy, "env_config", None)
    if lam is None or cfg is None:
        return cfg
    return cfg.replace(reward={"lambda_r": float(lam), "lambda_r_range": []})


def _policy_key(policy):
    """Equal for policies that fly identically: every field of policy.json (the weights'
    digest, action bounds, observation layout and normalisation, environment) but the training
    summary, so that copies of one network with other summaries are evaluated once."""
    meta = getattr(policy, "meta", None)
    if meta and meta.get("policy_sha256"):
        flight = {k: v for k, v in meta.items() if k not in ("training", "policy_sha256")}
        return ("policy", json.dumps(flight, sort_keys=True))
    if not meta or not meta.get("weights_sha256"):
        return ("object", id(policy))
    return (meta["weights_sha256"], json.dumps(meta.get("env_config"), sort_keys=True),
            json.dumps(meta.get("obs_normalization"), sort_keys=True))  # fmt: skip


class Evaluations:
    """Collects the evaluations the report needs, runs each distinct one once."""

    def __init__(self) -> None:
        self.jobs: dict = {}
        self.done: dict = {}

    @staticmethod
    def key(policy, lam, scenario, episodes, noise=None):
        # the noise level the policy's own environment has is that evaluation, run once
        cfg = getattr(policy, "env_config", None)
        if noise is not None and float(noise) == (cfg.sensors.noise if cfg is not None else 0.0):
            noise = None
        return (_policy_key(policy), None if lam is None else float(lam), str(scenario), episodes,
                None if noise is None else float(noise))  # fmt: skip

    def add(self, label: str, policy, lam, scenario, episodes: int, record: bool = False,
            noise: float | None = None) -> None:  # fmt: skip
        """One evaluation; `noise` (None: the policy's own) sets the sensor noise level."""
        k = self.key(policy, lam, scenario, episodes, noise)
        old = self.jobs.get(k)
        self.jobs[k] = (label, policy, lam, scenario, episodes, record or bool(old and old[5]),
                        noise)  # fmt: skip

    def run(self, seed: int, progress: bool, workers: int = 1) -> None:
        """Run every evaluation, in `workers` processes (`common.parallel.map_jobs`), those
        of the most episodes first."""
        from auv3d.common.parallel import map_jobs
        from auv3d.common.progress import progress_bar

        keys = list(self.jobs)
        jobs = [(self.jobs[k], seed) for k in keys]
        bar = progress_bar(total=len(jobs), desc="reproduce", unit="eval", enabled=progress)

        def done(i, _):
            label, _p, lam, sc, _n, _r, noise = jobs[i][0]
            bar.set_postfix_str(f"{label} {Path(str(sc)).stem}"
                                + (f" λ_r={lam:g}" if lam is not None else "")
                                + (f" noise {noise:g}" if noise is not None else ""),
                                refresh=False)  # fmt: skip
            bar.update()

        try:
            results = map_jobs(_run_job, jobs, workers, done, cost=lambda job: job[0][4])
        finally:
            bar.close()
        self.done.update(zip(keys, results, strict=True))

    def metrics(self, policy, lam, scenario, episodes, noise=None) -> dict:
        return self.done[self.key(policy, lam, scenario, episodes, noise)][0]

    def rollout(self, policy, lam, scenario):
        return self.done[self.key(policy, lam, scenario, 1)][1]


def _run_job(job) -> tuple:
    """One planned evaluation: its metrics, and its first rollout if it is recorded."""
    (_label, policy, lam, sc, n, record, noise), seed = job
    m, ros = evaluate(policy, sc, n, seed, config=_config_at(policy, lam), record=record,
                      noise=noise)  # fmt: skip
    return m, ros[0] if record else None


def robustness(controllers: list[Agent], episodes: int, seed: int, progress: bool,
               workers: int = 1) -> dict:  # fmt: skip
    """The robustness study: each controller on ROBUST_SCENARIO at every ROBUST_SETTINGS
    setting, with the navigation bound and success on the estimate of its own episodes
    (`auv3d.analysis.navigation.evaluate_setting`; every episode recorded for that)."""
    from auv3d.analysis.navigation import evaluate_setting
    from auv3d.common.parallel import map_jobs
    from auv3d.common.progress import progress_bar

    jobs = [(c, s) for c in controllers for s in ROBUST_SETTINGS]
    bar = progress_bar(total=len(jobs), desc="robustness", unit="eval", enabled=progress)
    try:
        res = map_jobs(lambda job: evaluate_setting(job[0].policy, job[1], ROBUST_SCENARIO,
                                                    episodes, seed),
                       jobs, workers, lambda i, r: bar.update())  # fmt: skip
    finally:
        bar.close()
    out: dict = {c.label: [] for c in controllers}
    for (c, _), r in zip(jobs, res, strict=True):
        out[c.label].append(r)
    return {"scenario": ROBUST_SCENARIO, "settings": list(ROBUST_SETTINGS), "results": out}


def seabed(controllers: list[Agent], episodes: int, seed: int, progress: bool,
           workers: int = 1) -> dict:  # fmt: skip
    """The seabed and traffic study: each controller on SEABED_LEVELS (`episodes` each) and
    SEABED_TESTS (one episode each), alone and, where it observes the distance to the end,
    with terminal guidance (`auv3d.analysis.terminal`)."""
    from auv3d.common.parallel import map_jobs
    from auv3d.common.progress import progress_bar

    flyers = []
    for c in controllers:
        flyers.append((c.label, c.policy))
        if can_fly(c.policy):
            flyers.append((terminal_name(c.label), TerminalPolicy(c.policy)))
    jobs = [(label, p, sc, episodes if sc in SEABED_LEVELS else 1)
            for label, p in flyers for sc in (*SEABED_LEVELS, *SEABED_TESTS)]  # fmt: skip

    def fly(job):
        _, policy, sc, n = job
        return evaluate(policy, sc, n, seed, config=_config_at(policy, None), record=False)[0]

    bar = progress_bar(total=len(jobs), desc="seabed", unit="eval", enabled=progress)
    try:
        res = map_jobs(fly, jobs, workers, lambda i, r: bar.update(), cost=lambda job: job[3])
    finally:
        bar.close()
    out: dict = {}
    for (label, _, sc, _), m in zip(jobs, res, strict=True):
        out.setdefault(label, {})[sc] = m
    return {"levels": list(SEABED_LEVELS), "tests": list(SEABED_TESTS), "results": out}


def _slug(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", label.replace("λ_r=", "lambda")).strip("_")


def level_average(res: dict, key: str) -> float:
    """The average of `key` over the four levels of one controller's results."""
    return float(np.mean([res[s][key] for s in LEVEL_SCENARIOS]))


def _agent_info(a: Agent) -> dict:
    def training(policy):
        t = getattr(policy, "meta", {}).get("training", {})
        return t.get("total_steps"), t.get("wall_time_s")

    steps, wall = training(a.policy)
    seed_walls = [w for w in (training(s.policy)[1] for s in a.seeds) if w is not None]
    seed_steps = [training(s.policy)[0] for s in a.seeds]
    return {"label": a.label, "folder": str(a.folder) if a.folder else "", "version": a.version,
            "lambda_r": a.lambda_r, "conditioned": a.conditioned,
            "seeds": [s.name for s in a.seeds], "total_steps": steps, "wall_time_s": wall,
            "seeds_total_steps": seed_steps,
            "training_seed": getattr(a.policy, "meta", {}).get("training", {}).get("seed"),
            "seeds_wall_time_s": float(sum(seed_walls)) if seed_walls else None,
            "trained_noise": _trained_noise(a.policy)}  # fmt: skip


def _trained_noise(policy) -> float:
    cfg = getattr(policy, "env_config", None)
    return float(cfg.sensors.noise) if cfg is not None else 0.0


def evaluate_all(agents: list[Agent], episodes: int, seed: int, heldout_files: list[Path],
                 heldout: str | Path | None, progress: bool, rollout_dir: Path,
                 workers: int = 1) -> tuple[dict, dict]:  # fmt: skip
    """Every evaluation of the report for `agents` and the autopilot, each distinct one run
    once; returns the results dict (metrics.json, without trends and wall time) and the
    recorded rollouts per test scenario (saved into `rollout_dir`, each labelled); `workers`
    processes run the evaluations (`common.parallel.map_jobs`)."""
    controllers = [*agents, Agent("autopilot", None, AutopilotPolicy(), "–", "autopilot")]

    def op(c: Agent):  # the lambda_r a controller is evaluated at (None: its own env)
        return c.lambda_r if c.conditioned else None

    ev = Evaluations()
    for c in controllers:
        members = [c.policy, *(s.policy for s in c.seeds)]
        for p in members:
            for sc in LEVEL_SCENARIOS:
                ev.add(c.label, p, op(c), sc, episodes)
            for sc in PATH_TESTS:
                ev.add(c.label, p, op(c), sc, 1, record=p is c.policy)
        for sc in QUALITATIVE:
            ev.add(c.label, c.policy, op(c), sc, 1, record=True)
        if c.conditioned:
            for lam in FRONT_LAMBDAS:
                for p in members:
                    for sc in LEVEL_SCENARIOS:
                        ev.add(c.label, p, lam, sc, episodes)
        for f in heldout_files:
            ev.add(c.label, c.policy, op(c), f, 1)
    robust = [c for c in controllers if c.name == "autopilot"
              or (not c.conditioned and c.lambda_r == ROBUST_LAMBDA)]  # fmt: skip
    robust += [c._replace(label=terminal_name(c.label), policy=TerminalPolicy(c.policy), seeds=())
               for c in robust if can_fly(c.policy)]  # fmt: skip
    ev.run(seed, progress, workers)

    results: dict = {"agents": [_agent_info(a) for a in agents], "retrain": None,
                     "quantitative": {}, "path_following": {}, "qualitative": {},
                     "front": {}, "heldout": None}  # fmt: skip
    rollouts: dict = {}
    for c in controllers:
        base = {"lambda_r": c.lambda_r, "version": c.version, "conditioned": c.conditioned,
                "trained_noise": _trained_noise(c.policy)}  # fmt: skip
        q = results["quantitative"][c.label] = dict(base)
        pf = results["path_following"][c.label] = dict(base)
        ql = results["qualitative"][c.label] = dict(base)
        for sc in LEVEL_SCENARIOS:
            q[sc] = ev.metrics(c.policy, op(c), sc, episodes)
        for sc in (*PATH_TESTS, *QUALITATIVE):
            (pf if sc in PATH_TESTS else ql)[sc] = ev.metrics(c.policy, op(c), sc, 1)
            ro = copy.copy(ev.rollout(c.policy, op(c), sc))
            ro.meta = {**ro.meta, "label": c.label}
            ro.save(rollout_dir / f"{sc}_{_slug(c.label)}.npz")
            rollouts.setdefault(sc, []).append(ro)
        if c.seeds:
            q["seeds"] = {s.name: {sc: ev.metrics(s.policy, op(c), sc, episodes)
                                   for sc in LEVEL_SCENARIOS} for s in c.seeds}  # fmt: skip
            pf["seeds"] = {s.name: {sc: ev.metrics(s.policy, op(c), sc, 1) for sc in PATH_TESTS}
                           for s in c.seeds}  # fmt: skip
        if c.conditioned:
            results["front"][c.label] = {
                "version": c.version,
                "lambdas": list(FRONT_LAMBDAS),
                "shipped": {f"{lam:g}": {sc: ev.metrics(c.policy, lam, sc, episodes)
                                         for sc in LEVEL_SCENARIOS} for lam in FRONT_LAMBDAS},
                "seeds": {s.name: {f"{lam:g}": {sc: ev.metrics(s.policy, lam, sc, episodes)
                                                for sc in LEVEL_SCENARIOS}
                                   for lam in FRONT_LAMBDAS} for s in c.seeds},
            }  # fmt: skip
    if heldout_files:
        results["heldout"] = {
            "folder": str(heldout),
            "files": [f.name for f in heldout_files],
            "controllers": [c.label for c in controllers],
            "results": {f.name: {c.label: ev.metrics(c.policy, op(c), f, 1) for c in controllers}
                        for f in heldout_files},
        }  # fmt: skip
    results["robustness"] = robustness(robust, episodes, seed, progress, workers)
    bed = [c for c in controllers if c.name == "autopilot" or (
        c.version == "v1" and not c.conditioned and c.lambda_r == ROBUST_LAMBDA
        and not _trained_noise(c.policy))]  # fmt: skip
    results["seabed"] = seabed(bed, episodes, seed, progress, workers)
    return results, rollouts
