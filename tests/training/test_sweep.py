"""sweep.py: a two-trial Ray Tune sweep on a local Ray, and its restore."""

from __future__ import annotations

import csv
import time

import pytest

ray = pytest.importorskip("ray")

TINY = [
    'curriculum.stages=["beginner", "intermediate"]',
    "curriculum.steps=[1024, 1024]",
    "ppo.n_steps=64",
    "ppo.batch_size=256",
    "checkpoint_every=512",
    "env.episode.max_steps=200",
]


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    from auv3d.training.sweep import run_sweep

    storage = tmp_path_factory.mktemp("sweeps")
    kwargs = dict(lambdas=[0.9, 0.1], seeds=[0], overrides=TINY, cpus_per_trial=1, num_envs=8,
                  storage=storage, name="tiny", episodes=2, echo=lambda *a: None)  # fmt: skip
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    rows = run_sweep(**kwargs)
    yield storage / "tiny", rows, kwargs
    ray.shutdown()


@pytest.mark.slow  # Ray start-ups: 40-60 s each (make test-slow)
def test_two_trial_sweep_writes_table_checkpoints_and_best_policies(sweep):
    exp, rows, _ = sweep
    assert [(r["lambda_r"], r["status"]) for r in rows] == [(0.9, "finished"), (0.1, "finished")]
    for r in rows:
        assert r["num_timesteps"] == 2 * 1024
        assert 0.0 <= r["success_rate"] <= 1.0 and r["tracking_error_m"] > 0
    with (exp / "results.csv").open() as f:
        table = list(csv.DictReader(f))
    assert len(table) == 2 and table[0]["status"] == "finished"
    assert "Best policy per λ_r" in (exp / "results.md").read_text()
    trials = sorted(p for p in exp.iterdir() if p.is_dir() and p.name.startswith("_trial"))
    assert len(trials) == 2
    for trial in trials:  # Ray checkpoints of each trial: training state, and the final policy
        ckpts = sorted(trial.glob("checkpoint_*"))
        assert ckpts, trial
        assert (ckpts[-1] / "policy" / "policy.npz").is_file()
        assert (ckpts[0] / "checkpoints" / "last.zip").is_file() or len(ckpts) == 1
    from auv3d.policies.policy import load_policy

    for lam in ("0.9", "0.1"):
        policy = load_policy(exp / "best" / f"lambda{lam}")
        assert policy.meta["training"]["lambda_r"] == float(lam)


@pytest.mark.slow  # Ray start-ups: 40-60 s each (make test-slow)
def test_restored_sweep_keeps_finished_trials(sweep):
    from auv3d.training.sweep import run_sweep

    exp, rows, kwargs = sweep
    before = {p: p.stat().st_mtime for p in exp.glob("_trial*/checkpoint_*/policy/policy.npz")}
    t0 = time.perf_counter()
    again = run_sweep(**kwargs)
    assert [r["status"] for r in again] == ["finished", "finished"]
    assert [r["success_rate"] for r in again] == [r["success_rate"] for r in rows]
    after = {p: p.stat().st_mtime for p in exp.glob("_trial*/checkpoint_*/policy/policy.npz")}
    assert after == before  # nothing was trained again
    assert time.perf_counter() - t0 < 60


def test_bad_sweep_arguments_fail_before_ray_work(tmp_path):
    from auv3d.envs.config import ConfigError
    from auv3d.training.sweep import run_sweep

    with pytest.raises(ValueError, match="at least one"):
        run_sweep([], [0], storage=tmp_path)
    with pytest.raises(ConfigError, match="lambda_r"):
        run_sweep([1.5], [0], storage=tmp_path)


def test_every_seed_is_checked_before_ray_starts(tmp_path, monkeypatch):
    from auv3d.envs.config import ConfigError
    from auv3d.training import sweep

    def no_ray():
        raise AssertionError("Ray was started")

    monkeypatch.setattr(sweep, "_need_ray", no_ray)
    with pytest.raises(ConfigError, match=r"seed=-1: .*seed must be >= 0"):
        sweep.run_sweep([0.5], [0, 1, -1], storage=tmp_path)
    with pytest.raises(ValueError, match="--threads must be positive"):
        sweep.run_sweep([0.5], [0], storage=tmp_path, threads=0)


@pytest.mark.slow  # Ray start-ups: 40-60 s each (make test-slow)
def test_interrupted_sweep_resumes_unfinished_trials(tmp_path):
    """SIGINT the sweep once its first trial has finished; the rerun keeps that trial and
    completes the other (about 40 s: two Ray start-ups)."""
    import os
    import signal
    import subprocess
    import sys

    cmd = [sys.executable, "-m", "auv3d.cli", "sweep", "--lambda-r", "0.9", "0.1", "--seeds", "0",
           "--cpus-per-trial", "2", "--num-envs", "8", "--episodes", "2", "--storage",
           str(tmp_path), "--name", "intr"] + [a for o in TINY for a in ("--set", o)]  # fmt: skip
    env = {**os.environ, "RAY_DEDUP_LOGS": "0"}
    proc = subprocess.Popen(
        cmd,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    # (Ctrl-C's default in the child even when the suite runs in the background, test_cli.py)
    deadline = time.time() + 600
    finished = []
    while time.time() < deadline and not finished:
        finished = list(tmp_path.glob("intr/_trial*/checkpoint_*/policy/policy.npz"))
        time.sleep(1)
    assert finished, "the first trial did not finish in time"
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=300)
    first = {p: p.stat().st_mtime for p in finished}
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    with (tmp_path / "intr" / "results.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["status"] for r in rows] == ["finished", "finished"]
    assert all(p.stat().st_mtime == m for p, m in first.items())  # the finished trial was kept


def test_sweep_progress_counts_reported_steps_and_finished_trials(monkeypatch):
    """The sweep's progress line (a Ray Tune callback), fed as Ray feeds it; it pickles, as Ray
    saves callbacks with the experiment."""
    import io
    import pickle
    from types import SimpleNamespace

    from auv3d.common import progress
    from auv3d.training.sweep_progress import SweepProgress

    monkeypatch.setattr(progress, "LOG_INTERVAL_S", 0.0)  # every refresh writes its line
    log = io.StringIO()
    cb = SweepProgress(trials=2, budget=1000, stream=log)
    a, b = SimpleNamespace(trial_id="a"), SimpleNamespace(trial_id="b")
    cb.on_step(0, [a, b])
    cb.on_trial_result(1, [a, b], a, {"num_timesteps": 400, "done": False})
    cb.on_trial_result(2, [a, b], b, {"num_timesteps": 1000, "done": True})
    cb.on_trial_complete(3, [a, b], b)
    pickle.loads(pickle.dumps(cb))
    cb.on_experiment_end([a, b])
    last = log.getvalue().splitlines()[-1]
    assert last.startswith("sweep: 1400/2000 step (70%)") and "ETA" in last
    assert last.endswith("1/2 trials finished")
