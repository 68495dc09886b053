"""The agents a report evaluates: discovery in an agents folder (versions, seeds) and
retraining every seed from its train_config.toml (`reproduce --train`)."""

from __future__ import annotations

import dataclasses
import math
import re
import time
from collections import Counter
from pathlib import Path
from typing import NamedTuple

__all__ = ["Agent", "SeedPolicy", "discover_agents", "is_conditioned", "retrain_agents"]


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
    # Labels key the tables, so they are unique: where two agents share one, an agent of a
    # family folder beside its version's (agents/traffic/ beside agents/v1/) is named after
    # its family, and any left over after its folder
    shared = Counter(a.label for a in agents)
    for i, a in enumerate(agents):
        family = a.folder.parent.name if a.folder is not None else a.version
        if shared[a.label] > 1 and family not in (a.version, folder.name):
            agents[i] = a._replace(label=f"{a.label} ({family})")
    labels: set[str] = set()
    for i, a in enumerate(agents):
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
