"""`auv3d reproduce`: the paper's evaluation in one command, into a self-contained report.

    auv3d reproduce [--agents agents/] [--out report/] [--episodes 100] [--seed 1000]
                    [--heldout scenarios/heldout] [--train [--train-steps N]]

Agents are found in ``--agents`` laid out as ``<version>/<name>/`` (``v0/lambda0.5/``,
``v1/conditioned/``), each the shipped policy (policy.json + policy.npz + train_config.toml)
with every trained seed below it in ``seeds/<seed>/`` (the shipped one included); the old flat
layout ``<name>/policy.json`` is read as v0 agents without seeds. For every agent and the
LOS+PID autopilot baseline:

* the quantitative table: intermediate, proficient, advanced, expert, ``episodes`` each (the
  same seeded episodes for every controller), success/collision rates with 95 % Wilson
  intervals and the mean tracking error of the shipped agent, the mean ± std over its seeds,
  and the paper's Table 3 at the same lambda_r;
* success, collision and error against lambda_r with the paper's fits (quadratic, exponential)
  for the v0 agents, and the trade-off front (success and collision against tracking error) of
  every controller family, the paper's agents and the autopilot (figures/front.png);
* a lambda-conditioned agent (one that observes lambda_r) at lambda_r = 0.1, 0.3, ..., 0.9;
* pure path following on test_path without and with current (ideal, perturbed, disturbance
  sensitivity, with the mean ± std over seeds), beside the paper's Table 4;
* the qualitative tests (horizontal, vertical, dead end) as 3D figures, time series, the sonar
  image of the dead end and the sector weighting beta_oa;
* every scenario file in ``--heldout`` (if that folder exists), one episode per controller.

With ``--train``, every seed is first retrained from its train_config.toml (optionally with
``--train-steps`` steps) into ``--out``/retrained/, and the retrained policies are evaluated.

Everything is written to ``--out``: report.md, report.html, metrics.json, figures/*.png,
rollouts/*.npz.
"""

from __future__ import annotations

import copy
import dataclasses
import html
import json
import math
import re
import time
import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np

from auv3d.analysis.evaluate import AutopilotPolicy, evaluate

__all__ = [
    "PAPER",
    "Agent",
    "SeedPolicy",
    "discover_agents",
    "front_table",
    "heldout_table",
    "quantitative_table",
    "reproduce",
    "retrain_agents",
]

LEVEL_SCENARIOS = ("intermediate", "proficient", "advanced", "expert")
PATH_TESTS = ("test_path", "test_path_current")
QUALITATIVE = ("horizontal", "vertical", "deadend")
FRONT_LAMBDAS = (0.1, 0.3, 0.5, 0.7, 0.9)
# The robustness study: these sensor noise levels (SensorConfig.noise) on this level, for the
# autopilot and every fixed-lambda agent at ROBUST_LAMBDA (the shipped policy of each)
NOISE_LEVELS = (0.0, 0.5, 1.0, 2.0)
ROBUST_SCENARIO = "expert"
ROBUST_LAMBDA = 0.5
METRICS = (("success_rate", "success"), ("collision_rate", "collision"),
           ("mean_tracking_error_m", "error"))  # fmt: skip

# Havenstrøm et al. (2020), Table 3 (rates in %) and Table 4 (tracking error in m).
PAPER = {
    "quantitative": {
        0.9: {"success": (68, 66, 62, 52), "collision": (16, 28, 34, 38),
              "error": (1.67, 2.91, 3.14, 3.09)},
        0.5: {"success": (100, 100, 86, 59), "collision": (0, 0, 8, 36),
              "error": (1.97, 3.76, 4.44, 4.33)},
        0.1: {"success": (65, 68, 45, 54), "collision": (0, 0, 0, 3),
              "error": (3.98, 6.15, 7.91, 7.33)},
    },
    # ideal, perturbed [m], disturbance sensitivity as published [%] (for 0.5 the published 81 %
    # does not follow from 0.54 and 0.81 m, which give 50 %; we print what the paper prints)
    "path_following": {0.9: (0.45, 0.52, 15), 0.5: (0.54, 0.81, 81), 0.1: (1.64, 3.95, 141)},
}  # fmt: skip


class SeedPolicy(NamedTuple):
    """One trained seed of an agent: its folder name (``seed0``), folder and policy."""

    name: str
    folder: Path
    policy: object


class Agent(NamedTuple):
    """A shipped agent. The first three fields are the (label, lambda_r, policy) of old.

    `lambda_r` is the trade-off it is evaluated at: its training lambda_r, or for a
    lambda-conditioned agent (`conditioned`, one that observes lambda_r) the lambda_r of its
    env config, at which it flies every single-lambda test (its whole front is evaluated
    besides)."""

    label: str
    lambda_r: float | None
    policy: object
    version: str = "v0"
    name: str = ""
    folder: Path | None = None
    seeds: tuple[SeedPolicy, ...] = ()
    conditioned: bool = False


def _natural(path: Path):
    return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", path.name)]


def _policy_version(policy, fallback: str) -> str:
    version = (policy.meta.get("env_config") or {}).get("version")
    if version:
        return str(version)
    env_id = str(policy.meta.get("env_id", ""))
    m = re.search(r"-(v\d+)$", env_id)
    return m.group(1) if m else fallback


def is_conditioned(policy) -> bool:
    """A lambda-conditioned policy: it observes lambda_r."""
    return "lambda_r" in (getattr(policy, "meta", {}).get("obs_names") or ())


def _load_agent(folder: Path, version_fallback: str) -> Agent:
    from auv3d.policies.policy import load_policy

    policy = load_policy(folder)
    version = _policy_version(policy, version_fallback)
    seeds = tuple(
        SeedPolicy(js.parent.name, js.parent, load_policy(js.parent))
        for js in sorted((folder / "seeds").glob("*/policy.json"), key=lambda p: _natural(p.parent))
    )
    conditioned = is_conditioned(policy)
    if conditioned:
        lam = float(policy.env_config.reward.lambda_r)
        label = f"{version} conditioned"
    else:
        lam = policy.meta.get("training", {}).get("lambda_r")
        if lam is None and policy.env_config is not None:
            lam = float(policy.env_config.reward.lambda_r)
        label = f"{version} λ_r={lam:g}" if lam is not None else f"{version} {folder.name}"
    noise = policy.env_config.sensors.noise if policy.env_config is not None else 0.0
    if noise:  # trained on noisy sensing (and whatever randomisation its env has)
        label += f", trained at noise {noise:g}"
    return Agent(label, lam, policy, version, folder.name, folder, seeds, conditioned)


def discover_agents(folder: str | Path) -> list[Agent]:
    """Every shipped agent below `folder`, as `Agent` records (label, lambda_r, policy, ...).

    Layout: ``<folder>/<version>/<name>/policy.json`` (version from the policy's env config,
    else the folder name), seeds in ``<name>/seeds/*/policy.json``; the old flat layout
    ``<folder>/<name>/policy.json`` is read too (version from the env config, else v0).
    Sorted by version, fixed-lambda agents by decreasing lambda_r, then conditioned ones."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"agents folder not found: {folder}")
    agents: list[Agent] = []
    if (folder / "policy.json").is_file():  # a single agent folder
        agents.append(_load_agent(folder, "v0"))
    for d in sorted((p for p in folder.iterdir() if p.is_dir()), key=_natural):
        if (d / "policy.json").is_file():  # old flat layout: <folder>/<name>/
            agents.append(_load_agent(d, "v0"))
            continue
        for js in sorted(d.glob("*/policy.json"), key=lambda p: _natural(p.parent)):
            agents.append(_load_agent(js.parent, d.name))
    if not agents:
        raise ValueError(f"{folder}: no policy folders (policy.json + policy.npz) found")
    labels: set[str] = set()
    for i, a in enumerate(agents):  # keep labels unique: they key the tables
        if a.label in labels:
            agents[i] = a = a._replace(label=f"{a.label} ({a.folder.relative_to(folder)})")
        labels.add(a.label)

    def order(a: Agent):
        return a.version, a.conditioned, -(a.lambda_r if a.lambda_r is not None else -1)

    return sorted(agents, key=order)


# --------------------------------------------------------------------------------------------
# Retraining (--train)
# --------------------------------------------------------------------------------------------


def _weights_id(policy) -> str | None:
    return getattr(policy, "meta", {}).get("weights_sha256")


def _train_one(cfg, run_dir: Path, echo, progress: bool) -> dict:
    """Train `cfg` into `run_dir`; a finished (or interrupted) run there with the same
    config is reused (or resumed), one with another config is an error."""
    from auv3d.envs.config import dump_toml
    from auv3d.training.train import train

    resume = (run_dir / "state.json").exists()
    if resume:
        old = (run_dir / "config.toml").read_text() if (run_dir / "config.toml").exists() else ""
        if old != dump_toml(dataclasses.asdict(cfg)):
            raise ValueError(f"{run_dir} holds a run with another config; remove it to retrain")
    return train(cfg, run_dir, resume=resume, echo=echo, progress=progress)


def retrain_agents(agents: list[Agent], out: str | Path, train_steps: int | None = None,
                   echo=print, progress: bool = True) -> tuple[list[Agent], dict]:  # fmt: skip
    """Retrain every seed of every agent from its train_config.toml into
    ``out/<version>/<name>/<seed>`` (``total_steps`` replaced by `train_steps` if given).

    Returns the agents with the retrained policies in place of the stored ones (the shipped
    policy is replaced by the retrained run of the seed it came from, matched by weights, else
    by training seed) and a summary: the runs with their steps and wall times."""
    from auv3d.envs.config import load_toml
    from auv3d.policies.policy import load_policy
    from auv3d.training.train import TrainConfig

    out = Path(out)
    runs, new = [], []
    t0 = time.perf_counter()

    def retrain(agent: Agent, source: SeedPolicy) -> SeedPolicy:
        cfg_path = source.folder / "train_config.toml"
        if not cfg_path.is_file():
            raise FileNotFoundError(f"{cfg_path} not found: --train retrains from it")
        cfg = load_toml(TrainConfig, cfg_path)
        if train_steps:
            cfg = dataclasses.replace(cfg, total_steps=int(train_steps))
        run_dir = out / agent.version / agent.name / source.name
        echo(f"retraining {agent.label} {source.name} from {cfg_path} into {run_dir}")
        state = _train_one(cfg, run_dir, echo, progress)
        summary = state.get("summary", {})
        runs.append({"agent": agent.label, "seed": source.name, "config": str(cfg_path),
                     "out": str(run_dir), "total_steps": int(summary.get("total_steps", 0)),
                     "wall_time_s": float(summary.get("wall_time_s", math.nan))})  # fmt: skip
        return SeedPolicy(source.name, run_dir / "policy", load_policy(run_dir / "policy"))

    for a in agents:
        shipped_seed = a.policy.meta.get("training", {}).get("seed")
        if not a.seeds:  # nothing but the shipped agent: retrain that
            name = f"seed{shipped_seed}" if shipped_seed is not None else "shipped"
            shipped = retrain(a, SeedPolicy(name, a.folder, a.policy))
            new.append(a._replace(policy=shipped.policy))
            continue
        seeds = [retrain(a, s) for s in a.seeds]
        match = [i for i, s in enumerate(a.seeds) if _weights_id(s.policy) == _weights_id(a.policy)]
        if not match and shipped_seed is not None:
            match = [i for i, s in enumerate(a.seeds)
                     if s.policy.meta.get("training", {}).get("seed") == shipped_seed]  # fmt: skip
        if match:
            shipped = seeds[match[0]]
        else:  # the shipped agent is none of its seeds: retrain it on its own
            shipped = retrain(a, SeedPolicy("shipped", a.folder, a.policy))
        new.append(a._replace(policy=shipped.policy, seeds=tuple(seeds)))
    summary = {"runs": runs, "train_steps": train_steps,
               "wall_time_s": float(sum(r["wall_time_s"] for r in runs)),
               "elapsed_s": time.perf_counter() - t0}  # fmt: skip
    return new, summary


def _exp(x, a, b, c):
    return a * np.exp(b * x) + c


def fit_trends(lams, success, collision, error) -> dict:
    """The paper's fits: success quadratic, collision rate and error y = a e^{bx} + c."""
    from scipy.optimize import OptimizeWarning, curve_fit

    lams = np.asarray(lams, dtype=float)
    n = len(np.unique(lams))
    out = {"success": {"model": "a x^2 + b x + c",
                       "params": np.polyfit(lams, success, 2).tolist()}}  # fmt: skip
    for name, y in (("collision", collision), ("error", error)):
        y = np.asarray(y, dtype=float)
        try:
            with warnings.catch_warnings():  # three points fit exactly: no covariance, no matter
                warnings.simplefilter("ignore", OptimizeWarning)
                p, _ = curve_fit(_exp, lams, y, p0=(max(y.max() - y.min(), 1e-3), 1.0, y.min()),
                                 maxfev=20000)  # fmt: skip
            out[name] = {"model": "a exp(b x) + c", "params": p.tolist()}
        except (RuntimeError, ValueError) as exc:
            out[name] = {"model": "a exp(b x) + c", "params": None, "error": str(exc)}
    for fit in out.values():  # three parameters through three points: an exact interpolation
        fit["points"] = n
        fit["interpolates"] = n <= 3
    return out


def _pct(x: float) -> str:
    return f"{100 * x:.0f}"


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


class _Evaluations:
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

    def run(self, seed: int, progress: bool) -> None:
        from tqdm import tqdm

        bar = tqdm(list(self.jobs.items()), desc="reproduce", unit="eval", disable=not progress)
        for k, (label, policy, lam, sc, n, record, noise) in bar:
            name = Path(str(sc)).stem
            bar.set_postfix_str(f"{label} {name}" + (f" λ_r={lam:g}" if lam is not None else "")
                                + (f" noise {noise:g}" if noise is not None else ""))  # fmt: skip
            m, ros = evaluate(policy, sc, n, seed, config=_config_at(policy, lam), record=record,
                              noise=noise)  # fmt: skip
            self.done[k] = (m, ros[0] if record else None)
        bar.close()

    def metrics(self, policy, lam, scenario, episodes, noise=None) -> dict:
        return self.done[self.key(policy, lam, scenario, episodes, noise)][0]

    def rollout(self, policy, lam, scenario):
        return self.done[self.key(policy, lam, scenario, 1)][1]


def _slug(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", label.replace("λ_r=", "lambda")).strip("_")


def _avg(res: dict, key: str) -> float:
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
            "seeds_wall_time_s": float(sum(seed_walls)) if seed_walls else None}  # fmt: skip


def reproduce(agents_dir: str | Path = "agents", out: str | Path = "report", episodes: int = 100,
              seed: int = 1000, echo=print, progress: bool = True,
              heldout: str | Path | None = Path("scenarios/heldout"), train: bool = False,
              train_steps: int | None = None,
              readme: str | Path | None = None) -> dict:  # fmt: skip
    """Evaluate every agent of `agents_dir` and the autopilot; write the report into `out`.

    `heldout`: a folder of scenario files flown once by every controller (skipped if it does
    not exist or is None). `train`: retrain every seed first (`retrain_agents`, into
    out/retrained, `train_steps` steps each if given) and evaluate the retrained policies."""
    from auv3d.analysis import plotting

    t0 = time.perf_counter()
    out = Path(out)
    figs = out / "figures"
    figs.mkdir(parents=True, exist_ok=True)
    agents = discover_agents(agents_dir)
    retrain = None
    if train:
        agents, retrain = retrain_agents(agents, out / "retrained", train_steps, echo, progress)
    controllers = [*agents, Agent("autopilot", None, AutopilotPolicy(), "–", "autopilot")]
    heldout_files = []
    if heldout is not None and Path(heldout).is_dir():
        heldout_files = sorted(Path(heldout).glob("*.toml"))

    def op(c: Agent):  # the lambda_r a controller is evaluated at (None: its own env)
        return c.lambda_r if c.conditioned else None

    ev = _Evaluations()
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
    for c in robust:
        for k in NOISE_LEVELS:
            ev.add(c.label, c.policy, op(c), ROBUST_SCENARIO, episodes, noise=k)
    ev.run(seed, progress)

    results: dict = {"agents": [_agent_info(a) for a in agents], "retrain": retrain,
                     "quantitative": {}, "path_following": {}, "qualitative": {},
                     "front": {}, "heldout": None}  # fmt: skip
    rollouts: dict = {}
    for c in controllers:
        base = {"lambda_r": c.lambda_r, "version": c.version, "conditioned": c.conditioned}
        q = results["quantitative"][c.label] = dict(base)
        pf = results["path_following"][c.label] = dict(base)
        ql = results["qualitative"][c.label] = dict(base)
        for sc in LEVEL_SCENARIOS:
            q[sc] = ev.metrics(c.policy, op(c), sc, episodes)
        for sc in (*PATH_TESTS, *QUALITATIVE):
            (pf if sc in PATH_TESTS else ql)[sc] = ev.metrics(c.policy, op(c), sc, 1)
            ro = copy.copy(ev.rollout(c.policy, op(c), sc))
            ro.meta = {**ro.meta, "label": c.label}
            ro.save(out / "rollouts" / f"{sc}_{_slug(c.label)}.npz")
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

    results["robustness"] = {
        "scenario": ROBUST_SCENARIO,
        "noise": list(NOISE_LEVELS),
        "results": {c.label: [ev.metrics(c.policy, op(c), ROBUST_SCENARIO, episodes, k)
                              for k in NOISE_LEVELS] for c in robust},
    }  # fmt: skip

    # Figures, the rollout ones drawn from the saved rollouts
    for sc, ros in rollouts.items():
        plotting.plot_trajectory_3d(ros, figs / f"{sc}_3d.png", title=sc)
    for ro in rollouts["test_path_current"][:1]:
        plotting.plot_timeseries(ro, figs / "test_path_current_timeseries.png")
    plotting.plot_timeseries_compare(rollouts["test_path"], figs / "test_path_compare.png")
    plotting.plot_sonar(rollouts["deadend"][0], figs / "sonar_deadend.png")
    plotting.plot_sector_weights(figs / "sector_weights.png")
    q = results["quantitative"]
    v0 = [a for a in agents if a.version == "v0" and not a.conditioned and a.lambda_r is not None]
    trends = None
    if len(v0) >= 3:
        lams = [a.lambda_r for a in v0]
        succ = [_avg(q[a.label], "success_rate") for a in v0]
        coll = [_avg(q[a.label], "collision_rate") for a in v0]
        err = [_avg(q[a.label], "mean_tracking_error_m") for a in v0]
        trends = fit_trends(lams, succ, coll, err)
        plotting.plot_lambda_fits(lams, succ, coll, err, trends, figs / "lambda_fits.png",
                                  paper=PAPER["quantitative"])  # fmt: skip
    results["trends"] = trends
    rb = results["robustness"]
    plotting.plot_robustness(rb["noise"], rb["results"], figs / "robustness.png", rb["scenario"])
    curves, points = front_series(results)
    plotting.plot_front(curves, figs / "front.png", points=points)
    results["wall_time_s"] = time.perf_counter() - t0
    (out / "metrics.json").write_text(json.dumps(results, indent=2, default=float) + "\n")
    md = _report(results, episodes, seed)
    (out / "report.md").write_text(md)
    (out / "summary.md").write_text(summary_table(results))
    (out / "report.html").write_text(markdown_to_html(md, "auv3d reproduction report", base=out))
    if readme is not None:
        update_readme(readme, summary_table(results))
    echo(f"wrote {out}/report.md, report.html, metrics.json, figures/ and rollouts/ in "
         f"{results['wall_time_s']:.0f} s")  # fmt: skip
    return results


# --------------------------------------------------------------------------------------------
# Tables and the front, from the results dict (metrics.json)
# --------------------------------------------------------------------------------------------


def _seed_stats(seeds: dict, scenarios, key: str):
    """Mean and std (ddof=1) over seeds of `key` per scenario and of its scenario average."""
    vals = np.array([[res[s][key] for s in scenarios] for res in seeds.values()], dtype=float)
    avg = vals.mean(axis=1)
    return vals.mean(axis=0), vals.std(axis=0, ddof=1), float(avg.mean()), float(avg.std(ddof=1))


def _pm(mean: float, std: float, rate: bool) -> str:
    return f"{100 * mean:.0f} ± {100 * std:.0f}" if rate else f"{mean:.2f} ± {std:.2f}"


def _front_point(levels: dict) -> dict:
    return {"error": _avg(levels, "mean_tracking_error_m"),
            "success": _avg(levels, "success_rate"),
            "collision": _avg(levels, "collision_rate")}  # fmt: skip


def front_series(r: dict) -> tuple[list[dict], list[dict]]:
    """The curves and points of figures/front.png from the results: one curve per family
    (v0 agents, v1 fixed-lambda agents if at least two, each conditioned agent's front),
    points for the paper's agents, the autopilot and a lone v1 fixed-lambda agent. Rates are
    fractions, errors in m; seed stds where there are at least two seeds."""
    q = r["quantitative"]

    def series(label, items):  # items: (lam, levels, {seed: levels} or None)
        items = sorted(items, key=lambda it: it[0])
        s = {"label": label, "lambda_r": [it[0] for it in items]}
        for k in ("error", "success", "collision"):
            s[k] = [_front_point(it[1])[k] for it in items]
        if all(it[2] and len(it[2]) >= 2 for it in items):
            for k in ("error", "success", "collision"):
                s[f"{k}_std"] = [float(np.std([_front_point(lv)[k] for lv in it[2].values()],
                                              ddof=1)) for it in items]  # fmt: skip
        return s

    curves, points = [], []
    fixed = [(lbl, res) for lbl, res in q.items() if lbl != "autopilot"
             and not res.get("conditioned") and res["lambda_r"] is not None]  # fmt: skip
    for version in sorted({res["version"] for _, res in fixed}):
        fam = [(res["lambda_r"], res, res.get("seeds")) for _, res in fixed
               if res["version"] == version]  # fmt: skip
        s = series(f"{version} agents" if len(fam) > 1 else f"{version} agent", fam)
        (curves if version == "v0" or len(fam) >= 2 else points).append(s)
    for label, fr in r.get("front", {}).items():
        items = [(lam, fr["shipped"][f"{lam:g}"],
                  {k: v[f"{lam:g}"] for k, v in fr["seeds"].items()} or None)
                 for lam in fr["lambdas"]]  # fmt: skip
        curves.append(series(label, items))
    paper = PAPER["quantitative"]
    lams = sorted(paper)
    scale = {"error": 1.0, "success": 0.01, "collision": 0.01}  # the paper's rates are in %
    points.append({"label": "paper (original code)", "lambda_r": lams,
                   **{k: [float(np.mean(paper[lam][k])) * f for lam in lams]
                      for k, f in scale.items()}})  # fmt: skip
    if "autopilot" in q:
        ap = _front_point(q["autopilot"])
        points.append({"label": "autopilot (LOS+PID)", "lambda_r": None,
                       **{k: [v] for k, v in ap.items()}})  # fmt: skip
    return curves, points


def quantitative_table(q: dict) -> list[str]:
    """Markdown rows of the quantitative table: per controller and metric, the shipped agent
    (Wilson intervals), the mean ± std over its seeds (at least two) and the paper at the
    same lambda_r."""
    lines = ["| controller | metric | " + " | ".join(LEVEL_SCENARIOS) + " | avg. |",
             "|---|---|" + "---|" * (len(LEVEL_SCENARIOS) + 1)]  # fmt: skip
    for label, res in q.items():
        lam = res["lambda_r"]
        paper = PAPER["quantitative"].get(lam) if lam is not None else None
        seeds = res.get("seeds") or {}
        for key, name in METRICS:
            rate = key != "mean_tracking_error_m"
            fmt = _pct if rate else (lambda v: f"{v:.2f}")
            vals = [res[s][key] for s in LEVEL_SCENARIOS]
            cells = []
            for s, v in zip(LEVEL_SCENARIOS, vals, strict=True):
                cell = fmt(v)
                if rate:
                    lo, hi = res[s][key.replace("rate", "ci95")]
                    cell += f" [{_pct(lo)}–{_pct(hi)}]"
                cells.append(cell)
            avg = fmt(np.mean(vals))
            lines.append(f"| {label} | {name} | " + " | ".join(cells) + f" | {avg} |")
            if len(seeds) >= 2:
                mean, std, amean, astd = _seed_stats(seeds, LEVEL_SCENARIOS, key)
                lines.append(f"| {label}, mean ± std over {len(seeds)} seeds | {name} | "
                             + " | ".join(_pm(m, s, rate) for m, s in zip(mean, std, strict=True))
                             + f" | {_pm(amean, astd, rate)} |")  # fmt: skip
            if paper is not None:
                p = paper[name]
                pf = (lambda v: f"{v:.0f}") if rate else (lambda v: f"{v:.2f}")
                lines.append(f"| paper λ_r={lam:g} | {name} | " + " | ".join(pf(v) for v in p)
                             + f" | {pf(np.mean(p))} |")  # fmt: skip
    return lines


def path_following_table(pf: dict) -> list[str]:
    lines = ["| controller | ideal [m] | perturbed [m] | disturbance sensitivity | success "
             "(ideal, perturbed) | paper ideal | paper perturbed | paper sensitivity |",
             "|---|---|---|---|---|---|---|---|"]  # fmt: skip

    def sens(a, b):
        return (b - a) / a if a > 0 else math.nan

    for label, res in pf.items():
        a = res["test_path"]["mean_tracking_error_m"]
        b = res["test_path_current"]["mean_tracking_error_m"]
        ok = ", ".join(f"{res[s]['success_rate']:.0f}" for s in PATH_TESTS)
        paper = PAPER["path_following"].get(res["lambda_r"])
        pcells = f"{paper[0]:.2f} | {paper[1]:.2f} | {paper[2]} %" if paper else "– | – | –"
        lines.append(
            f"| {label} | {a:.2f} | {b:.2f} | {100 * sens(a, b):.0f} % | {ok} | {pcells} |"
        )
        seeds = res.get("seeds") or {}
        if len(seeds) >= 2:
            ea = np.array([s["test_path"]["mean_tracking_error_m"] for s in seeds.values()])
            eb = np.array([s["test_path_current"]["mean_tracking_error_m"] for s in seeds.values()])
            ss = np.array([sens(x, y) for x, y in zip(ea, eb, strict=True)])
            ok = ", ".join(f"{sum(s[t]['success_rate'] for s in seeds.values()):.0f}/{len(seeds)}"
                           for t in PATH_TESTS)  # fmt: skip
            cells = [_pm(v.mean(), v.std(ddof=1), rate) for v, rate in
                     ((ea, False), (eb, False), (ss, True))]  # fmt: skip
            lines.append(f"| {label}, mean ± std over {len(seeds)} seeds | {cells[0]} | "
                         f"{cells[1]} | {cells[2]} % | {ok} | – | – | – |")  # fmt: skip
    return lines


def front_table(label: str, fr: dict) -> list[str]:
    """A lambda-conditioned agent's front: per lambda_r, the shipped policy's success per
    level and its averages, the mean ± std over seeds and the paper at the same lambda_r."""
    seeds = fr.get("seeds") or {}
    n = len(seeds)
    head = ("| λ_r | " + " | ".join(f"success {s}" for s in LEVEL_SCENARIOS)
            + " | success avg. | collision avg. | error avg. [m] |")  # fmt: skip
    cols = len(LEVEL_SCENARIOS) + 4
    if n >= 2:
        head += f" success, {n} seeds | collision, {n} seeds | error [m], {n} seeds |"
        cols += 3
    head += " paper success / collision / error |"
    lines = [f"{label}, evaluated with λ_r fixed at each value (observed by the policy):", "",
             head, "|" + "---|" * (cols + 1)]  # fmt: skip
    for lam in fr["lambdas"]:
        res = fr["shipped"][f"{lam:g}"]
        row = f"| {lam:g} | " + " | ".join(_pct(res[s]["success_rate"]) for s in LEVEL_SCENARIOS)
        row += (f" | {_pct(_avg(res, 'success_rate'))} | {_pct(_avg(res, 'collision_rate'))} | "
                f"{_avg(res, 'mean_tracking_error_m'):.2f} |")  # fmt: skip
        if n >= 2:
            per = {k: v[f"{lam:g}"] for k, v in seeds.items()}
            for key, _ in METRICS:
                *_, m, s = _seed_stats(per, LEVEL_SCENARIOS, key)
                row += f" {_pm(m, s, key != 'mean_tracking_error_m')} |"
        p = PAPER["quantitative"].get(lam)
        row += (f" {np.mean(p['success']):.0f} / {np.mean(p['collision']):.0f} / "
                f"{np.mean(p['error']):.2f} |" if p else " – |")  # fmt: skip
        lines.append(row)
    return lines


def _clearance(v: float) -> str:
    return f"{v:.1f} m" if math.isfinite(v) else "–"


def robustness_table(rb: dict) -> list[str]:
    """Success / collision [%] and true tracking error [m] per controller and noise level."""
    noise = rb["noise"]
    lines = ["| controller | " + " | ".join(f"noise {k:g}" for k in noise) + " |",
             "|---|" + "---|" * len(noise)]  # fmt: skip
    for label, ms in rb["results"].items():
        cells = [f"{_pct(m['success_rate'])} / {_pct(m['collision_rate'])} / "
                 f"{m['mean_tracking_error_m']:.2f}" for m in ms]  # fmt: skip
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("Cells: success % / collision % / tracking error [m].")
    return lines


def heldout_table(h: dict) -> list[str]:
    """Held-out scenarios: one row per file, one column per controller (end reason and
    minimum clearance), then success and collision rates per controller over all files."""
    ctrl = h["controllers"]
    lines = ["| scenario | " + " | ".join(ctrl) + " |", "|---|" + "---|" * len(ctrl)]
    for f in h["files"]:
        cells = []
        for c in ctrl:
            m = h["results"][f][c]
            reason = ", ".join(m["end_reasons"])
            cells.append(f"{reason}, clearance {_clearance(m['min_clearance_m'])}")
        lines.append(f"| {Path(f).stem} | " + " | ".join(cells) + " |")
    n = len(h["files"])
    for key, name in (("success_rate", "success"), ("collision_rate", "collision")):
        cells = []
        for c in ctrl:
            k = round(sum(h["results"][f][c][key] for f in h["files"]))
            cells.append(f"{_pct(k / n)} % ({k}/{n})")
        lines.append(f"| **{name} rate** | " + " | ".join(cells) + " |")
    return lines


def _fmt_s(v) -> str:
    return f"{v:.0f} s" if isinstance(v, (int, float)) and math.isfinite(v) else "–"


def _report(r: dict, episodes: int, seed: int) -> str:
    lines = [
        "# Reproduction of Havenstrøm, Rasheed & San (2020)",
        "",
        f"Generated by `auv3d reproduce` in {r['wall_time_s']:.0f} s. Every controller flies the "
        f"same {episodes} episodes per level (episode i seeded {seed} + i), deterministically. "
        "Rates in %, with 95 % Wilson intervals; tracking error = mean over time of "
        "sqrt(e² + h²), averaged over episodes. The paper's numbers (Tables 3 and 4) stand beside "
        "ours; the paper's agents were trained and evaluated with the original code, whose "
        "defects (model §10) this implementation does not repeat, so the numbers compare "
        "behaviour, not bit-identical set-ups.",
        "",
        "## Agents",
        "",
        "Every agent's folder, its number of trained seeds (the shipped policy is one of them), "
        "its training budget in environment steps (the shipped policy's and each seed's) and "
        "the training wall time. Every seed flies the same episodes as the shipped policy.",
        "",
        "| agent | folder | version | λ_r | seeds (count: names) | training budget [env steps] | "
        "seeds' budgets [env steps] | training wall time | seeds' training wall time (sum) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for a in r["agents"]:
        lam = "–" if a["lambda_r"] is None else f"{a['lambda_r']:g}"
        if a["conditioned"]:
            lam = f"conditioned (single-λ tests at {lam})"
        steps = f"{a['total_steps']:,}" if a["total_steps"] is not None else "–"
        seeds = f"{len(a['seeds'])} ({', '.join(a['seeds'])})" if a["seeds"] else "0"
        budgets = ", ".join(f"{v:,}" if v is not None else "–"
                            for v in a.get("seeds_total_steps") or []) or "–"  # fmt: skip
        walls = f"{_fmt_s(a['wall_time_s'])} | {_fmt_s(a['seeds_wall_time_s'])}"
        lines.append(f"| {a['label']} | `{a['folder']}` | {a['version']} | {lam} | {seeds} | "
                     f"{steps} | {budgets} | {walls} |")  # fmt: skip
    rt = r.get("retrain")
    if rt:
        steps = f"{rt['train_steps']:,} steps each" if rt["train_steps"] else "their stored budgets"
        lines += ["", "## Retraining", "",
                  f"Every seed was retrained from its stored train_config.toml ({steps}) before "
                  f"the evaluation, {len(rt['runs'])} runs, training wall time "
                  f"{rt['wall_time_s']:.0f} s in all; the tables below evaluate the retrained "
                  "policies (the shipped agent: the retrained run of its seed).", "",
                  "| agent | seed | steps | wall time | run folder |",
                  "|---|---|---|---|---|"]  # fmt: skip
        for run in rt["runs"]:
            lines.append(f"| {run['agent']} | {run['seed']} | {run['total_steps']:,} | "
                         f"{_fmt_s(run['wall_time_s'])} | `{run['out']}` |")  # fmt: skip
    lines += [
        "",
        "## Quantitative results",
        "",
        "Success is strict here: an episode that collides never counts as a success. The "
        "paper's code counted an episode as a success when it reached the end of the path even "
        "after a collision (model §10.8), and the paper's agents were evaluated in the original "
        "code, so its success rates (and those beside ours) are not held to that rule. Seed "
        "rows: mean ± standard deviation (ddof = 1) over the trained seeds' rates, the shipped "
        "agent included. A λ-conditioned agent flies these at the λ_r given in the agents table.",
        "",
        *quantitative_table(r["quantitative"]),
    ]
    if r.get("trends"):
        lines += ["", "### Trends against λ_r (v0 agents, averages over the four levels)", ""]
        n_points = next(iter(r["trends"].values())).get("points")
        if n_points is not None and n_points <= 3:
            lines += [f"The paper's three-parameter curves fitted to our {n_points} λ_r values: "
                      "with as many parameters as points, each curve passes through the points "
                      "exactly. The fits interpolate; they neither test the paper's models nor "
                      "predict between the points (more λ_r values would).", ""]  # fmt: skip
        for name, t in r["trends"].items():
            params = (
                ("fit failed: " + t.get("error", ""))
                if t["params"] is None
                else ", ".join(f"{k} = {v:.4g}" for k, v in zip("abc", t["params"], strict=True))
            )
            unit = "m" if name == "error" else "rate as a fraction"
            lines.append(f"* {name} ({unit}): y = {t['model']}; {params}")
        lines += ["", *_figure("lambda_fits", "trends",
                               "Success and collision rate [%] and mean tracking error [m] "
                               "against λ_r, averages over the four levels: auv3d's v0 agents "
                               "(dots) with the paper's curve models fitted to them (lines), and "
                               "the paper's Table 3 (squares).")]  # fmt: skip
    lines += ["", "### Trade-off front", "",
              "Success and collision rate against the mean tracking error (averages over the "
              "four levels), one curve per controller family, labelled with λ_r; error bars: "
              "std over seeds.", "",
              *_figure("front", "front", "The trade-off front: success rate (left) and "
                       "collision rate (right) [%] against the mean tracking error [m], averages "
                       "over the four levels, one curve per controller family, each marker "
                       "labelled with its λ_r; error bars: std over seeds.")]  # fmt: skip
    for label, fr in r.get("front", {}).items():
        lines += ["", f"### λ-conditioned agent: {label}", "", *front_table(label, fr)]
    lines += ["", "## Pure path following (test_path)", "",
              "One episode of test_path without current (ideal) and with a constant current "
              "(perturbed, test_path_current). **Disturbance sensitivity** = (perturbed − "
              "ideal) / ideal: the relative increase of the mean tracking error that the "
              "current causes. The paper does not define the term; this definition "
              "reproduces two of its three published values (λ_r = 0.9: (0.52 − 0.45) / 0.45 "
              "= 15 %; λ_r = 0.1: (3.95 − 1.64) / 1.64 = 141 %).", "",
              *path_following_table(r["path_following"]), "",
              "Note on the paper's Table 4: for λ_r = 0.5 it prints 81 %, but its own 0.54 m "
              "and 0.81 m give (0.81 − 0.54) / 0.54 = 50 %; the paper columns above print "
              "what the paper prints.", "",
              *_figure("test_path_3d", "test path", "test_path without current: the path "
                       "(dashed) and every controller's trajectory in 3D, from above and from "
                       "the side, with the tracking error along the path (zoomed)."),
              *_figure("test_path_current_3d", "test path with current", "The same with the "
                       "constant current of test_path_current."),
              *_figure("test_path_compare", "tracking errors", "test_path without current: "
                       "tracking error, rudder and elevator of every controller over time."),
              *_figure("test_path_current_timeseries", "time series", "test_path_current, "
                       "the first controller: attitude, velocities, fins and thrust, tracking "
                       "errors and the current over time."),
              "## Qualitative tests", "",
              "| controller | " + " | ".join(QUALITATIVE) + " |",
              "|---|" + "---|" * len(QUALITATIVE)]  # fmt: skip
    for label, res in r["qualitative"].items():
        cells = []
        for s in QUALITATIVE:
            m = res[s]
            end = ", ".join(m["end_reasons"])
            cells.append(f"{end}; clearance {m['min_clearance_m']:.1f} m, "
                         f"error {m['mean_tracking_error_m']:.1f} m")  # fmt: skip
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    lines.append("")
    for s in QUALITATIVE:
        lines += _figure(f"{s}_3d", s, f"{s}: every controller's trajectory among the "
                         "obstacles in 3D, from above and from the side (which shows whether it "
                         "passed over, under or beside an obstacle), with the tracking error "
                         "along the path.")  # fmt: skip
    lines.append(
        "The dead end is the closed shell of the updated model §8 (101 spheres of radius "
        "R·Δ/√2 on an 18° grid): no 1 m safety sphere fits through it, so a controller that "
        "holds the path collides and only one that turns back out of the opening escapes. "
        "(The original's 20° grid of R·Δ/2 spheres left 1.76 m gaps on its diagonals.)"
    )
    lines += [
        "",
        *_figure(
            "sonar_deadend",
            "sonar",
            "The dead end, first controller: the sonar scan that "
            "sees most, as the closeness image 1 − d / 25 m (seen from behind the vehicle, "
            "row 0 up) and as rays (red: hit) in 3D, from above and from the side.",
        ),
        *_figure(
            "sector_weights",
            "weights",
            "The obstacle reward's sector weight β_oa over the sonar's field of view (model §5).",
        ),
    ]
    rb = r.get("robustness")
    if rb and rb["results"]:
        lines += ["## Robustness to sensing and navigation errors", "",
                  f"{rb['scenario']}, {episodes} episodes (seeds {seed} + i), at sensor noise "
                  "levels 0 (exact: the paper's assumption that every state and the current are "
                  "known), 1 (realistic: AHRS, DVL, depth sensor and USBL fixes of a small AUV, "
                  "dead reckoning and a navigation filter, a noisy sonar) and 2 (twice as bad); "
                  "the models, their numbers and sources are in docs/sensing.md. Success and "
                  "collision are judged on the truth; the tracking error is the true one.", "",
                  *robustness_table(rb), "",
                  *_figure("robustness", "robustness", "Success rate, collision rate (95 % "
                           "Wilson intervals) and true tracking error against the sensor "
                           "noise level."), ""]  # fmt: skip
    h = r.get("heldout")
    if h:
        lines += ["## Held-out scenarios", "",
                  f"Every scenario file in `{h['folder']}`, one episode each (seed {seed}); no "
                  "agent trained on them. Cells: end reason and the minimum clearance to an "
                  "obstacle surface (– without obstacles).", "", *heldout_table(h), ""]  # fmt: skip
    return "\n".join(lines)


def _figure(name: str, alt: str, caption: str) -> list[str]:
    """A figure of figures/ in the report: the image, then its caption (an italic line)."""
    return [f"![{alt}](figures/{name}.png)", f"*{caption}*", ""]


def _inline(text: str) -> str:
    text = html.escape(text, quote=False)
    text = re.sub(r"!\[([^\]]*)\]\(([^)]+)\)", r'<img alt="\1" src="\2">', text)
    text = re.sub(r"`([^`]+)`", r"<code>\1</code>", text)
    return re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", text)


def _embed(page: str, base: Path) -> str:
    """Replace every ``src="figures/x.png"`` by the file's bytes as a base64 data URI."""
    import base64

    def data(match):
        f = base / match.group(1)
        if not f.is_file():
            raise FileNotFoundError(f"report figure not found: {f}")
        return 'src="data:image/png;base64,' + base64.b64encode(f.read_bytes()).decode() + '"'

    return re.sub(r'src="([^"]+\.png)"', data, page)


def markdown_to_html(md: str, title: str, base: str | Path | None = None) -> str:
    """The small Markdown subset the report uses (headings, tables, lists, images with an
    italic caption line, paragraphs) as one HTML page; with `base` (the report folder) the
    figures are embedded as base64 data URIs, so that the page is self-contained."""
    body, table, items = [], [], []

    def flush():
        if table:
            rows = [r for r in table if not set(r.replace("|", "").strip()) <= set("-: ")]
            cells = [[c.strip() for c in r.strip().strip("|").split("|")] for r in rows]
            head = "".join(f"<th>{_inline(c)}</th>" for c in cells[0])
            rest = "".join("<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>"
                           for r in cells[1:])  # fmt: skip
            body.append(f"<table><tr>{head}</tr>{rest}</table>")
            table.clear()
        if items:
            body.append("<ul>" + "".join(f"<li>{_inline(i)}</li>" for i in items) + "</ul>")
            items.clear()

    for line in md.splitlines():
        if line.startswith("|"):
            table.append(line)
            continue
        if line.startswith("* "):
            items.append(line[2:])
            continue
        flush()
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{_inline(line[level:].strip())}</h{level}>")
        elif re.fullmatch(r"!\[[^\]]*\]\([^)]+\)", line.strip()):
            body.append(f"<figure>{_inline(line.strip())}</figure>")
        elif len(line) > 2 and line.startswith("*") and line.endswith("*") and body \
                and body[-1].startswith("<figure>"):  # fmt: skip
            body[-1] = body[-1][: -len("</figure>")] + (
                f"<figcaption>{_inline(line[1:-1])}</figcaption></figure>"
            )
        elif line.strip():
            body.append(f"<p>{_inline(line)}</p>")
    flush()
    style = (
        "body{font-family:sans-serif;max-width:1200px;margin:2em auto;padding:0 1em}"
        "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;"
        "padding:3px 8px;text-align:right}img{max-width:100%;display:block;margin:1em 0}"
        "figure{margin:1.5em 0}figcaption{font-style:italic;color:#333;max-width:900px}"
    )
    page = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
            f"</title><style>{style}</style></head><body>\n" + "\n".join(body)
            + "\n</body></html>\n")  # fmt: skip
    return page if base is None else _embed(page, Path(base))


# --------------------------------------------------------------------------------------------
# The README's results section, regenerated from the report
# --------------------------------------------------------------------------------------------

README_START = "<!-- results:start (written by `auv3d reproduce --readme README.md`) -->"
README_END = "<!-- results:end -->"


def summary_table(r: dict) -> str:
    """The headline table (success / collision per level, tracking error, path following,
    dead end) for every controller beside the paper, from a results dict (metrics.json)."""
    head = ("| controller | success % (int / prof / adv / exp) | collision % (avg) | "
            "tracking error [m] (avg) | test_path ideal / current [m] | dead end |")  # fmt: skip
    lines = [head, "|---|---|---|---|---|---|"]
    pf, ql = r["path_following"], r["qualitative"]
    for label, res in r["quantitative"].items():
        succ = " / ".join(_pct(res[s]["success_rate"]) for s in LEVEL_SCENARIOS)
        coll = _pct(_avg(res, "collision_rate"))
        err = f"{_avg(res, 'mean_tracking_error_m'):.2f}"
        if res.get("seeds") and len(res["seeds"]) >= 2:
            seeds = res["seeds"].values()
            ps = [np.mean([lv[s]["success_rate"] for s in LEVEL_SCENARIOS]) for lv in seeds]
            pc = [np.mean([lv[s]["collision_rate"] for s in LEVEL_SCENARIOS]) for lv in seeds]
            pe = [np.mean([lv[s]["mean_tracking_error_m"] for s in LEVEL_SCENARIOS])
                  for lv in seeds]  # fmt: skip
            n = len(ps)
            succ += f" (avg {_pct(np.mean(ps))} ± {_pct(np.std(ps, ddof=1))} over {n} seeds)"
            coll += f" ({_pct(np.mean(pc))} ± {_pct(np.std(pc, ddof=1))})"
            err += f" ({np.mean(pe):.2f} ± {np.std(pe, ddof=1):.2f})"
        p = pf[label]
        tp = (f"{p['test_path']['mean_tracking_error_m']:.2f} / "
              f"{p['test_path_current']['mean_tracking_error_m']:.2f}")  # fmt: skip
        de = ", ".join(ql[label]["deadend"]["end_reasons"])
        lines.append(f"| {label} | {succ} | {coll} | {err} | {tp} | {de} |")
    for lam, paper in PAPER["quantitative"].items():
        pp = PAPER["path_following"][lam]
        lines.append(
            f"| paper λ_r={lam:g} | " + " / ".join(f"{v:.0f}" for v in paper["success"])
            + f" | {np.mean(paper['collision']):.0f} | {np.mean(paper['error']):.2f} | "
            f"{pp[0]:.2f} / {pp[1]:.2f} | escaped |"
        )  # fmt: skip
    return "\n".join(lines) + "\n"


def update_readme(readme: str | Path, summary: str) -> None:
    """Replace the text between the results markers of `readme` by `summary`."""
    readme = Path(readme)
    text = readme.read_text()
    if README_START not in text or README_END not in text:
        raise ValueError(f"{readme}: no results markers ({README_START} ... {README_END})")
    head, rest = text.split(README_START, 1)
    _, tail = rest.split(README_END, 1)
    readme.write_text(f"{head}{README_START}\n{summary}{README_END}{tail}")
