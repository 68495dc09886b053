"""`auv3d sweep`: many training runs (lambda_r x seeds) on Ray Tune, on one machine or a cluster.

    auv3d sweep --lambda-r 0.9 0.5 0.1 --seeds 0 1 2 [--preset default] [--set KEY=VALUE ...]
                [--address auto|HOST:PORT] [--cpus-per-trial 2] [--num-envs 64]
                [--storage sweeps/] [--name NAME] [--episodes 100]

Needs the extra ``pip install 'auv3d[cluster]'`` (Ray Tune). Each trial is one curriculum run
through `auv3d.training.train.train` (the same code as ``auv3d train``) inside its Ray trial folder;
every training checkpoint is reported to Tune with the run's state and a Ray checkpoint of the
run folder (config, state, last SB3 checkpoint), so a failed or interrupted trial restarts from
it. At the end the trial evaluates its policy with `auv3d.analysis.evaluate` (its default seeds,
1000 + i) on intermediate, proficient, advanced and expert, and reports those metrics.

Resources are explicit: each trial takes ``--cpus-per-trial`` CPUs (numba and torch use that
many threads) and runs ``--num-envs`` environments, so Ray never oversubscribes a node. Without
``--address`` a local Ray starts on this machine; with one the sweep joins that cluster.
Running the same command again restores the sweep (Ray Tune's restore): finished trials are
kept as they are, unfinished and errored ones resume from their last checkpoint.

Outputs in ``STORAGE/NAME``: Ray's experiment folder, ``results.csv`` and ``results.md`` (one
row per trial), and ``best/lambda<l>/`` (the policy with the highest mean success rate per
lambda_r, collision rate breaking ties).
"""

from __future__ import annotations

import csv
import os
import shutil
import tempfile
from pathlib import Path

from auv3d.common.files import safe_filename

__all__ = ["run_sweep"]

EVAL_SCENARIOS = ("intermediate", "proficient", "advanced", "expert")
_CKPT_FILES = ("config.toml", "meta.json", "state.json", "episodes.csv")


def _need_ray():
    try:
        import ray
        from ray import tune
    except ImportError:
        raise ImportError("auv3d sweep needs Ray Tune: pip install 'auv3d[cluster]'") from None
    return ray, tune


def _trial(config: dict) -> None:
    """One Ray Tune trial: train (or resume) a run, report checkpoints, evaluate at the end."""
    from ray import tune

    from auv3d.analysis.evaluate import evaluate
    from auv3d.policies.policy import load_policy
    from auv3d.training.train import resolve_config, train

    run_dir = Path(tune.get_context().get_trial_dir()) / "run"
    ckpt = tune.get_checkpoint()
    resume = False
    if ckpt is not None:  # restart from the last reported checkpoint of this trial
        with ckpt.as_directory() as d:
            if run_dir.exists():
                shutil.rmtree(run_dir)
            shutil.copytree(d, run_dir)
        resume = True
    elif run_dir.exists():  # restarted before its first checkpoint: start that trial afresh
        shutil.rmtree(run_dir)
    cfg = resolve_config(config["preset"], None, list(config["overrides"]),
                         lambda_r=config["lambda_r"], seed=config["seed"],
                         threads=config["threads"], num_envs=config["num_envs"],
                         total_steps=config["total_steps"] or None)  # fmt: skip

    def report(state: dict, out: Path) -> None:
        with tempfile.TemporaryDirectory() as tmp:
            for name in _CKPT_FILES:
                if (out / name).exists():
                    shutil.copy2(out / name, Path(tmp) / name)
            (Path(tmp) / "checkpoints").mkdir()
            shutil.copy2(out / "checkpoints" / "last.zip", Path(tmp) / "checkpoints" / "last.zip")
            stages = state.get("stages", [])
            metrics = {
                "num_timesteps": state.get("num_timesteps", 0),
                "stage": state.get("stage", 0),
                "train_success_rate": stages[-1].get("success_rate", 0.0) if stages else 0.0,
                "done": False,
            }
            tune.report(metrics, checkpoint=tune.Checkpoint.from_directory(tmp))

    state = train(cfg, run_dir, resume=resume, echo=lambda *a: None, progress=False,
                  on_checkpoint=report)  # fmt: skip
    policy = load_policy(run_dir / "policy")
    metrics = {"num_timesteps": state["summary"]["total_steps"], "done": True,
               "policy_dir": str(run_dir / "policy")}  # fmt: skip
    succ, coll, err = [], [], []
    for sc in EVAL_SCENARIOS:
        m, _ = evaluate(policy, sc, config["episodes"], 1000, config=cfg.env, record=False)
        metrics[f"{sc}_success_rate"] = m["success_rate"]
        metrics[f"{sc}_collision_rate"] = m["collision_rate"]
        metrics[f"{sc}_tracking_error_m"] = m["mean_tracking_error_m"]
        succ.append(m["success_rate"])
        coll.append(m["collision_rate"])
        err.append(m["mean_tracking_error_m"])
    metrics.update(success_rate=sum(succ) / len(succ), collision_rate=sum(coll) / len(coll),
                   tracking_error_m=sum(err) / len(err))  # fmt: skip
    with tempfile.TemporaryDirectory() as tmp:
        shutil.copytree(run_dir / "policy", Path(tmp) / "policy")
        for name in _CKPT_FILES:
            if (run_dir / name).exists():
                shutil.copy2(run_dir / name, Path(tmp) / name)
        tune.report(metrics, checkpoint=tune.Checkpoint.from_directory(tmp))


def run_sweep(lambdas, seeds, preset: str = "default", overrides=(), address: str | None = None,
              cpus_per_trial: int = 2, num_envs: int = 64, total_steps: int = 0,
              storage: str | Path = "sweeps", name: str | None = None, episodes: int = 100,
              echo=print, threads: int | None = None) -> list[dict]:  # fmt: skip
    """Run or resume a sweep; returns one row per trial (see the module docstring).

    `threads`: numba/torch threads per trial (default: `cpus_per_trial`). Every trial's
    configuration is resolved before Ray starts, so a bad seed or key fails at once."""
    from auv3d.training.train import resolve_config

    lambdas, seeds = [float(v) for v in lambdas], [int(s) for s in seeds]
    if not lambdas or not seeds:
        raise ValueError("a sweep needs at least one --lambda-r and one --seeds value")
    if cpus_per_trial < 1 or num_envs < 1 or episodes < 1:
        raise ValueError("--cpus-per-trial, --num-envs and --episodes must be positive")
    if threads is None:
        threads = cpus_per_trial
    if threads < 1:
        raise ValueError(f"--threads must be positive, got {threads}")
    budget = 0
    for lam in lambdas:  # every trial's config must resolve before anything starts
        for seed in seeds:
            try:
                cfg = resolve_config(preset, None, list(overrides), lambda_r=lam, seed=seed,
                                     num_envs=num_envs, threads=threads,
                                     total_steps=total_steps or None)  # fmt: skip
            except ValueError as exc:
                raise type(exc)(f"trial lambda_r={lam:g}, seed={seed}: {exc}") from None
            budget = max(budget, sum(cfg.stage_budgets()))
    ray, tune = _need_ray()
    from auv3d.training.sweep_progress import SweepProgress

    storage = Path(storage).resolve()
    name = safe_filename(name or f"{preset}_sweep")
    exp_dir = storage / name
    if not ray.is_initialized():
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=os.cpu_count(), include_dashboard=False, log_to_driver=False)
    trainable = tune.with_resources(_trial, {"cpu": cpus_per_trial})
    space = {
        "lambda_r": tune.grid_search(lambdas),
        "seed": tune.grid_search(seeds),
        "preset": preset,
        "overrides": list(overrides),
        "threads": threads,
        "num_envs": num_envs,
        "total_steps": total_steps,
        "episodes": episodes,
    }
    if tune.Tuner.can_restore(str(exp_dir)):
        echo(f"restoring sweep {exp_dir} (finished trials are kept)")
        tuner = tune.Tuner.restore(str(exp_dir), trainable, resume_unfinished=True,
                                   resume_errored=True, param_space=space)  # fmt: skip
    else:
        tuner = tune.Tuner(
            trainable, param_space=space,
            run_config=tune.RunConfig(
                name=name, storage_path=str(storage), verbose=0,
                callbacks=[SweepProgress(len(lambdas) * len(seeds), budget)],
                checkpoint_config=tune.CheckpointConfig(num_to_keep=2),
                failure_config=tune.FailureConfig(max_failures=2),
            ),
        )  # fmt: skip
    grid = tuner.fit()
    rows = []
    for result in grid:
        m = result.metrics or {}
        row = {"lambda_r": result.config["lambda_r"], "seed": result.config["seed"],
               "status": "finished" if m.get("done") else "error" if result.error else "incomplete",
               "num_timesteps": m.get("num_timesteps", 0)}  # fmt: skip
        for key in ("success_rate", "collision_rate", "tracking_error_m"):
            row[key] = m.get(key)
        for sc in EVAL_SCENARIOS:
            row[f"{sc}_success_rate"] = m.get(f"{sc}_success_rate")
        row["checkpoint"] = result.checkpoint.path if result.checkpoint else ""
        rows.append(row)
    rows.sort(key=lambda r: (-r["lambda_r"], r["seed"]))
    _write_results(rows, exp_dir)
    echo((exp_dir / "results.md").read_text())
    return rows


def _write_results(rows: list[dict], exp_dir: Path) -> None:
    exp_dir.mkdir(parents=True, exist_ok=True)
    with (exp_dir / "results.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)

    def fmt(v):
        return "–" if v is None else f"{v:.2f}" if isinstance(v, float) else str(v)

    cols = ["lambda_r", "seed", "status", "num_timesteps", "success_rate", "collision_rate",
            "tracking_error_m", *(f"{sc}_success_rate" for sc in EVAL_SCENARIOS)]  # fmt: skip
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(fmt(r[c]) for c in cols) + " |" for r in rows]
    best_dir = exp_dir / "best"
    best = {}
    for r in rows:
        if r["status"] != "finished":
            continue
        key = (r["success_rate"], -r["collision_rate"])
        if r["lambda_r"] not in best or key > best[r["lambda_r"]][0]:
            best[r["lambda_r"]] = (key, r)
    lines += ["", "Best policy per λ_r (highest mean success, then lowest collision rate):", ""]
    for lam, (_, r) in sorted(best.items(), reverse=True):
        src = Path(r["checkpoint"]) / "policy"
        dst = best_dir / f"lambda{lam:g}"
        if src.is_dir():
            if dst.exists():
                shutil.rmtree(dst)
            shutil.copytree(src, dst)
        lines.append(f"* λ_r = {lam:g}: seed {r['seed']} → `{dst}`")
    (exp_dir / "results.md").write_text("\n".join(lines) + "\n")
