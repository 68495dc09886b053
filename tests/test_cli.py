"""`auv3d train` end to end: a run folder's files, kill -9 and --resume, Ctrl-C, bad configs.

Runs are subprocesses of the real command (`python -m auv3d.cli`) with tiny budgets: 8
environments, rollouts of 64 steps (512 env-steps per PPO update), 100-step episodes so that
episodes finish. Each pays a few seconds of numba/torch start-up.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

import auv3d
import auv3d.training.train
from auv3d.cli import main
from auv3d.envs.config import load_toml
from auv3d.envs.observation import OBS_NAMES
from auv3d.policies.policy import load_policy

TINY = [
    "--set", "num_envs=8", "--set", "ppo.n_steps=64", "--set", "ppo.batch_size=256",
    "--set", "env.episode.max_steps=100", "--set", 'curriculum.stages=["beginner","intermediate"]',
]  # fmt: skip
ROLLOUT = 8 * 64
TWO_STAGES = [*TINY, "--set", "curriculum.steps=[2048,2048]"]


def cli(*args: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "auv3d.cli", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)  # fmt: skip


def _sigint_default() -> None:
    # A suite started in the background by a script (`cmd &` without job control) ignores
    # SIGINT, and a child that starts with SIGINT ignored never sees Ctrl-C: the run under
    # test gets the disposition an interactive user's process has, whatever the suite's.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(*args: str, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "auv3d.cli", *args], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_sigint_default)  # fmt: skip


def wait_for(path: Path, proc: subprocess.Popen, timeout: float = 90) -> None:
    t0 = time.monotonic()
    while not path.exists():
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(
                f"run ended (rc {proc.returncode}) before {path.name} appeared:\n{out}{err}"
            )
        if time.monotonic() - t0 > timeout:
            proc.kill()
            pytest.fail(f"{path} did not appear within {timeout} s")
        time.sleep(0.02)


def zip_timesteps(path: Path) -> int:
    """num_timesteps of an SB3 checkpoint, read from its JSON member (no torch, no pickle)."""
    with zipfile.ZipFile(path) as z:
        return int(json.loads(z.read("data"))["num_timesteps"])


def state_of(run: Path) -> dict:
    return json.loads((run / "state.json").read_text())


def real_observations(n: int = 200) -> np.ndarray:
    from auv3d.envs.vec_env import AUVVecEnv

    env = AUVVecEnv(8, "intermediate", seed=5)
    rng = np.random.default_rng(5)
    obs = [env.reset()]
    while sum(len(o) for o in obs) < n:
        obs.append(env.step(rng.uniform(-1, 1, (8, 2)))[0])
    return np.concatenate(obs)[:n]


def assert_policy_acts(policy_dir: Path) -> None:
    policy = load_policy(policy_dir)
    obs = np.concatenate([real_observations(), np.random.default_rng(0).uniform(-1, 1, (200, 78))])
    actions, _ = policy.predict(obs, deterministic=True)
    assert actions.shape == (400, 2)
    assert np.isfinite(actions).all()
    assert actions.min() >= -1.0 and actions.max() <= 1.0
    single, _ = policy.predict(obs[0])
    assert single.shape == (2,)


# --------------------------------------------------------------------------------------------
# A tiny end-to-end run: two stages of 2048 steps
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def e2e(tmp_path_factory):
    cwd = tmp_path_factory.mktemp("e2e")
    out = cwd / "run"
    proc = cli("train", "--seed", "7", "--lambda-r", "0.3", "--no-progress", "--out", str(out),
               *TWO_STAGES, cwd=cwd)  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out, proc


def test_e2e_config_reloads_to_the_resolved_config(e2e):
    from auv3d.training.train import TrainConfig, resolve_config

    out, _ = e2e
    sets = [a for a in TWO_STAGES if a != "--set"]
    expected = resolve_config("default", None, sets, seed=7, lambda_r=0.3)
    got = load_toml(TrainConfig, out / "config.toml")
    assert expected.threads == 0 and got.threads >= 1  # the count that ran, not "0: machine"
    assert got == dataclasses.replace(expected, threads=got.threads)
    assert expected.env.reward.lambda_r == 0.3 and expected.seed == 7


def test_e2e_meta(e2e):
    out, _ = e2e
    meta = json.loads((out / "meta.json").read_text())
    assert meta["seed"] == 7
    assert meta["auv3d_version"] == auv3d.__version__
    assert re.fullmatch(r"[0-9a-f]{40}|unknown", meta["git_revision"])
    assert "train" in meta["command"] and "--lambda-r" in meta["command"]
    assert meta["threads_asked"] == 0
    assert meta["threads"] == load_toml(auv3d.training.train.TrainConfig,
                                        out / "config.toml").threads  # fmt: skip


def test_e2e_prints_threads_and_env_steps_per_second_per_stage(e2e):
    out, proc = e2e
    assert re.search(r"^threads: numba \d+ \(\w+\), torch 1, BLAS 1", proc.stdout, re.M)
    rates = re.findall(r"^stage \d/2 \w+: 2,048 steps in \d+ s, ([\d,]+) env-steps/s", proc.stdout,
                       re.M)  # fmt: skip
    assert len(rates) == 2 and all(int(r.replace(",", "")) > 0 for r in rates)
    stages = state_of(out)["summary"]["stages"]
    assert all(s["env_steps_per_s"] > 0 and s["threads"] >= 1 for s in stages)


def test_e2e_state_and_stage_switches(e2e):
    out, proc = e2e
    state = state_of(out)
    assert state["finished"] is True
    stages = state["summary"]["stages"]
    assert [(s["stage"], s["scenario"]) for s in stages] == [(1, "beginner"), (2, "intermediate")]
    assert [s["steps"] for s in stages] == [2048, 2048]
    assert all(s["end"] == "budget" for s in stages)
    assert state["summary"]["total_steps"] == 4096
    assert state["summary"]["seed"] == 7 and state["summary"]["lambda_r"] == 0.3
    assert state["stage"] == 3  # numbered from 1: one past the last stage
    assert "stage 1/2 beginner" in proc.stdout and "stage 2/2 intermediate" in proc.stdout


def test_e2e_checkpoints(e2e):
    out, _ = e2e
    ckpt = out / "checkpoints"
    assert sorted(p.name for p in ckpt.iterdir()) == [
        "last.zip", "stage1_beginner.zip", "stage2_intermediate.zip",
    ]  # fmt: skip
    assert zip_timesteps(ckpt / "stage1_beginner.zip") == 2048
    assert zip_timesteps(ckpt / "stage2_intermediate.zip") == 4096
    assert zip_timesteps(ckpt / "last.zip") == 4096


def test_e2e_episodes_csv(e2e):
    import csv

    out, _ = e2e
    with (out / "episodes.csv").open() as f:
        rows = list(csv.DictReader(f))
    # 2048 steps = 256 per env per stage: two 100-step episodes (or more, if they end earlier)
    assert len(rows) >= 2 * 8 * 2
    assert {r["stage"] for r in rows} == {"1", "2"}  # as the console numbers them
    assert {r["scenario"] for r in rows} == {"beginner", "intermediate"}
    assert all(1 <= int(r["steps"]) <= 100 for r in rows)
    assert all(math.isfinite(float(r["return"])) for r in rows)
    timesteps = [int(r["timesteps"]) for r in rows]
    assert timesteps == sorted(timesteps) and timesteps[-1] <= 4096


def test_e2e_tensorboard_has_finite_losses(e2e):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    out, _ = e2e
    events = list((out / "tb").rglob("events.out.tfevents.*"))
    assert events
    scalars: dict[str, list] = {}
    for d in {e.parent for e in events}:
        acc = EventAccumulator(str(d))
        acc.Reload()
        for tag in acc.Tags()["scalars"]:
            scalars.setdefault(tag, []).extend(acc.Scalars(tag))
    for tag in ("train/loss", "train/value_loss", "train/policy_gradient_loss"):
        values = [e.value for e in scalars[tag]]
        assert len(values) >= 2, tag
        assert all(math.isfinite(v) for v in values), (tag, values)
    stage = {(e.step, e.value) for e in scalars["curriculum/stage"]}
    assert {v for _, v in stage} == {1.0, 2.0}
    assert all(v == (1.0 if step <= 2048 else 2.0) for step, v in stage)
    assert "episode/success_rate" in scalars and "episode/mean_tracking_error_m" in scalars
    assert "rollout/success_rate" not in scalars  # one success rate, not two that disagree


def test_e2e_policy(e2e):
    out, _ = e2e
    assert sorted(p.name for p in (out / "policy").iterdir()) == ["policy.json", "policy.npz"]
    policy = load_policy(out / "policy")
    assert policy.meta["training"]["total_steps"] == 4096
    assert policy.meta["obs_names"] == list(OBS_NAMES)
    assert_policy_acts(out / "policy")


def test_e2e_policy_matches_final_checkpoint(e2e):
    from stable_baselines3 import PPO

    out, _ = e2e
    model = PPO.load(out / "checkpoints" / "last.zip", device="cpu")
    obs = real_observations(300)
    expected, _ = model.predict(obs, deterministic=True)
    got, _ = load_policy(out / "policy").predict(obs)
    np.testing.assert_allclose(got, expected, atol=1e-5, rtol=0)


def test_existing_run_is_refused(e2e, capsys):
    out, _ = e2e

    def files():  # .lock names whichever process held the folder last
        return {p: p.read_bytes() for p in out.rglob("*") if p.is_file() and p.name != ".lock"}

    before = files()
    rc = main(["train", "--seed", "7", "--no-progress", "--out", str(out), *TWO_STAGES])
    err = capsys.readouterr().err
    assert rc == 2
    assert "already holds a run" in err and "--resume" in err
    assert files() == before


def test_resume_refuses_new_settings(e2e, capsys):
    out, _ = e2e
    rc = main(["train", "--resume", str(out), "--set", "ppo.learning_rate=1e-3"])
    err = capsys.readouterr().err
    assert rc == 2 and "drop --set" in err
    rc = main(["train", "--resume", str(out), "--lambda-r", "0.9"])
    assert rc == 2 and "drop --lambda-r" in capsys.readouterr().err


def test_resume_of_a_finished_run_does_nothing(e2e):
    out, _ = e2e
    before = (out / "policy" / "policy.npz").read_bytes()
    proc = cli("train", "--resume", str(out), "--no-progress", cwd=out.parent)
    assert proc.returncode == 0
    assert "already finished" in proc.stdout
    assert (out / "policy" / "policy.npz").read_bytes() == before


# --------------------------------------------------------------------------------------------
# kill -9, Ctrl-C, --resume
# --------------------------------------------------------------------------------------------

LONG = [*TINY, "--set", "curriculum.steps=[8192,8192]"]


def test_resume_after_sigkill_reaches_the_same_total(tmp_path):
    """Killed right after its first periodic checkpoint (1024 steps), the resumed run ends
    where an uninterrupted one does: every stage's budget, a whole number of rollouts."""
    out = tmp_path / "run"
    proc = start("train", "--no-progress", "--out", str(out), *LONG,
                 "--set", "checkpoint_every=1024", cwd=tmp_path)  # fmt: skip
    wait_for(out / "checkpoints" / "last.zip", proc)
    assert proc.poll() is None, "the run finished before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    done = zip_timesteps(out / "checkpoints" / "last.zip")
    assert 0 < done < 16384 and done % ROLLOUT == 0
    assert not (out / "policy").exists()
    assert not state_of(out).get("finished") if (out / "state.json").exists() else True

    resumed = cli("train", "--resume", str(out), "--no-progress", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert "resuming" in resumed.stdout
    state = state_of(out)
    assert state["finished"] is True
    # an uninterrupted run: ceil(budget / rollout) rollouts per stage = 2 x 8192
    assert [s["steps"] for s in state["summary"]["stages"]] == [8192, 8192]
    assert state["summary"]["total_steps"] == 16384
    assert zip_timesteps(out / "checkpoints" / "stage1_beginner.zip") == 8192
    assert_policy_acts(out / "policy")


def test_ctrl_c_saves_a_checkpoint_and_resume_finishes(tmp_path):
    """SIGINT once episodes are being logged (no periodic checkpoint yet): the run saves
    last.zip, says how to resume and exits non-zero; --resume finishes it."""
    out = tmp_path / "run"
    proc = start("train", "--no-progress", "--out", str(out), *LONG,
                 "--set", "checkpoint_every=1000000", cwd=tmp_path)  # fmt: skip
    wait_for(out / "episodes.csv", proc)
    assert proc.poll() is None
    assert not (out / "checkpoints" / "last.zip").exists()
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stdout + stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    assert "checkpoint saved" in stdout and f"--resume {out}" in stdout
    state = state_of(out)
    assert not state["finished"]
    assert state["stage"] == 1
    assert state["num_timesteps"] > 0 and state["num_timesteps"] % ROLLOUT == 0
    assert zip_timesteps(out / "checkpoints" / "last.zip") == state["num_timesteps"]
    interrupted_at = state["num_timesteps"]

    resumed = cli("train", "--resume", str(out), "--no-progress", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert f"{interrupted_at:,} steps done" in resumed.stdout
    state = state_of(out)
    assert state["finished"] is True
    steps = [s["steps"] for s in state["summary"]["stages"]]
    # only trained steps were counted at the interrupt: each stage ends on its budget
    assert steps == [8192, 8192]
    assert state["summary"]["total_steps"] == sum(steps) >= 16384
    assert_policy_acts(out / "policy")


# --------------------------------------------------------------------------------------------
# Bad configurations: exit code 2, one line naming the problem, nothing created
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "args, pattern",
    [
        (["--set", "ppo.bogus=1"], "unknown key ppo.bogus"),
        (["--set", "curriculum.steps=[-5, 10]"], "curriculum.steps"),
        (
            [
                "--set",
                'curriculum.stages=["beginner","expert"]',
                "--set",
                "curriculum.steps=[-5, 10]",
            ],
            "curriculum.steps must be positive",
        ),
        (
            ["--set", 'curriculum.stages=["beginner","expert"]', "--set", "curriculum.steps=[10]"],
            "curriculum.steps has 1 budgets for 2 stages",
        ),
        (["--lambda-r", "1.5"], r"lambda_r must be in \[0, 1\], got 1.5"),
        (["--preset", "fast"], "unknown preset 'fast'"),
        (["--seed", "-3"], "seed must be >= 0"),
        (["--total-steps", "-1"], "total_steps must be >= 0"),
        (["--set", "ppo.n_steps"], "--set expects KEY=VALUE"),
        (["--config", "missing.toml"], "missing.toml: file not found"),
    ],
)
def test_bad_config_exits_2_with_one_line(tmp_path, capsys, args, pattern):
    out = tmp_path / "run"
    t0 = time.perf_counter()
    rc = main(["train", "--no-progress", "--out", str(out), *args])
    assert time.perf_counter() - t0 < 5.0
    captured = capsys.readouterr()
    assert rc == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("auv3d train: error: ")
    assert re.search(pattern, lines[0]), lines[0]
    assert not out.exists()


def test_bad_config_file_exits_2(tmp_path, capsys):
    cfg = tmp_path / "train.toml"
    cfg.write_text("[ppo]\nlearning_rate = 1e-4\nbogus = 3\n")
    rc = main(["train", "--config", str(cfg), "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert rc == 2
    assert f"{cfg}: unknown key ppo.bogus" in err
    assert not (tmp_path / "run").exists()


def test_unknown_stage_scenario_fails_before_training(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["train", "--no-progress", "--out", str(out), *TINY,
               "--set", "curriculum.steps=[512,512]",
               "--set", 'curriculum.stages=["beginner","bogus"]'])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 2 and "bogus" in err
    assert not (out / "checkpoints").exists(), "stage 1 trained before the bad stage 2 was seen"


def test_bad_config_via_entry_point_no_traceback(tmp_path):
    """The installed command: exit code 2, one stderr line, no traceback, quickly."""
    exe = Path(sys.executable).parent / "auv3d"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "auv3d.cli"]
    t0 = time.perf_counter()
    proc = subprocess.run([*cmd, "train", "--out", str(tmp_path / "run"), "--set", "ppo.bogus=1"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=60)  # fmt: skip
    assert time.perf_counter() - t0 < 30
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
    assert "unknown key ppo.bogus" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "run").exists()
    assert not (tmp_path / "runs").exists()


def test_resume_of_a_non_run_folder(tmp_path, capsys):
    rc = main(["train", "--resume", str(tmp_path)])
    assert rc == 2 and "not a run folder" in capsys.readouterr().err


def test_train_help():
    proc = subprocess.run([sys.executable, "-m", "auv3d.cli", "train", "--help"],
                          capture_output=True, text=True, timeout=60)  # fmt: skip
    assert proc.returncode == 0
    for flag in ("--lambda-r", "--seed", "--preset", "--config", "--set", "--total-steps",
                 "--threads", "--out", "--resume", "--no-progress"):  # fmt: skip
        assert flag in proc.stdout


# --------------------------------------------------------------------------------------------
# Hardening (issue 10): one run per folder, SIGTERM, bad input as one line, help, __main__
# --------------------------------------------------------------------------------------------


def one_line_error(proc_or_err: str, pattern: str) -> None:
    err = proc_or_err.strip()
    assert len(err.splitlines()) == 1, err
    assert "Traceback" not in err
    assert re.search(pattern, err), err


def test_a_second_run_into_a_busy_folder_is_refused(tmp_path):
    """The issue's case: two `train --out R` at once both exited 0 and interleaved their
    files. The second is refused while the first trains; the first is untouched."""
    out = tmp_path / "R"
    first = start("train", "--no-progress", "--out", str(out), "--lambda-r", "0.5", *LONG,
                  cwd=tmp_path)  # fmt: skip
    wait_for(out / "config.toml", first)
    config_before = (out / "config.toml").read_text()
    second = cli("train", "--no-progress", "--out", str(out), "--lambda-r", "0.9", "--seed",
                 "2", *LONG, cwd=tmp_path)  # fmt: skip
    first.send_signal(signal.SIGKILL)
    first.communicate(timeout=30)
    assert second.returncode == 2
    one_line_error(second.stderr, rf"in use by another run \(process {first.pid} on ")
    assert (out / "config.toml").read_text() == config_before
    # after kill -9 the lock is stale: --resume takes the folder over and finishes
    resumed = cli("train", "--resume", str(out), "--no-progress", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    with (out / "episodes.csv").open() as f:
        import csv

        timesteps = [int(r["timesteps"]) for r in csv.DictReader(f)]
    assert timesteps == sorted(timesteps), "episodes logged twice after the resume"


def test_sigterm_saves_a_checkpoint_of_trained_steps_and_resume_finishes(tmp_path):
    out = tmp_path / "run"
    proc = start("train", "--no-progress", "--out", str(out), *LONG,
                 "--set", "checkpoint_every=1000000", cwd=tmp_path)  # fmt: skip
    wait_for(out / "episodes.csv", proc)
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 143, stdout + stderr
    assert "terminated" in stderr and "Traceback" not in stderr
    assert "checkpoint saved" in stdout
    done = state_of(out)["num_timesteps"]
    assert done % ROLLOUT == 0, "a rollout cut short was counted as trained"
    assert zip_timesteps(out / "checkpoints" / "last.zip") == done
    resumed = cli("train", "--resume", str(out), "--no-progress", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    steps = [s["steps"] for s in state_of(out)["summary"]["stages"]]
    assert steps == [8192, 8192]


@pytest.mark.parametrize("flag", [["--seed", "3"], ["--preset", "paper"], ["--out", "x"]])
def test_resume_refuses_options_it_would_ignore(e2e, capsys, flag):
    out, _ = e2e
    rc = main(["train", "--resume", str(out), *flag])
    assert rc == 2
    one_line_error(capsys.readouterr().err, f"drop {flag[0]}")


def test_total_steps_rounding_is_said(tmp_path):
    proc = cli("train", "--no-progress", "--out", str(tmp_path / "r"), *TINY,
               "--set", "curriculum.steps=[2048,2048]", "--total-steps", "3000",
               cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "total_steps 3,000 -> 3,072: stages train in whole rollouts of 512" in proc.stdout
    assert state_of(tmp_path / "r")["summary"]["total_steps"] == 3072


def test_python_dash_m_auv3d_runs_the_cli(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "auv3d", "--version"], capture_output=True,
                          text=True, timeout=60, cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 0 and proc.stdout.strip() == f"auv3d {auv3d.__version__}"
    proc = subprocess.run([sys.executable, "-m", "auv3d", "bench", "--seconds", "nan"],
                          capture_output=True, text=True, timeout=60, cwd=tmp_path)  # fmt: skip
    assert proc.returncode == 2
    one_line_error(proc.stderr, r"--seconds must be in \(0, 3600\], got nan")


def test_every_option_has_help_with_its_default():
    from auv3d.cli import build_parser

    parser = build_parser()
    sub = next(
        a for a in parser._actions if isinstance(a, __import__("argparse")._SubParsersAction)
    )
    for name, p in sub.choices.items():
        text = p.format_help()
        assert "%%" not in text, name
        for action in p._actions:
            if action.option_strings and action.dest != "help":
                assert action.help, f"{name} {action.option_strings[0]} has no help"
                takes_value = action.nargs != 0
                if takes_value and action.default not in (None, [], False) and not action.required:
                    assert "default" in action.help, f"{name} {action.option_strings[0]}"
    assert "95% Wilson" in sub.choices["evaluate"].format_help()


@pytest.mark.parametrize(
    ("args", "pattern"),
    [
        (["bench", "--seconds", "inf"], r"--seconds must be in \(0, 3600\], got inf"),
        (["bench", "--seconds", "nan"], r"--seconds must be in \(0, 3600\], got nan"),
        (["bench", "--threads", "-2"], r"--threads must be >= 0"),
        (["render", "autopilot", "--every", "0"], "--every must be positive, got 0"),
        (["render", "autopilot", "--fps", "-1"], "--fps must be positive"),
        (["render", "autopilot", "--scenario", "nowhere"], "unknown scenario 'nowhere'"),
        (["render", "autopilot", "--out", "x.mp4"], "only .gif output"),
        (["evaluate", "autopilot", "--episodes", "0"], "--episodes must be positive"),
        (["evaluate", "autopilot", "--seed", "-1"], "--seed must be >= 0"),
        (["evaluate", "replanner", "--replan"], "--replan puts the replanner over a policy"),
        (["evaluate", "autopilot", "--terminal"], "--terminal hands a policy's last metres"),
    ],
)
def test_bad_arguments_are_one_line_before_any_work(tmp_path, capsys, monkeypatch, args,
                                                     pattern):  # fmt: skip
    monkeypatch.chdir(tmp_path)
    import auv3d.analysis.evaluate as ev

    monkeypatch.setattr(ev, "evaluate", lambda *a, **k: pytest.fail("flew before checking"))
    assert main(args) == 2
    one_line_error(capsys.readouterr().err, pattern)
    assert not list(tmp_path.iterdir())


def test_a_file_where_an_output_folder_should_be(tmp_path, capsys):
    (tmp_path / "blocker").write_text("x")
    for args in (["evaluate", "autopilot", "--out", str(tmp_path / "blocker" / "ev")],
                 ["render", "autopilot", "--out", str(tmp_path / "blocker" / "a.gif")],
                 ["bench", "--json", str(tmp_path / "blocker" / "b.json")],
                 ["train", "--out", str(tmp_path / "blocker")]):  # fmt: skip
        assert main(args) == 2
        one_line_error(capsys.readouterr().err, "blocker is a file, not a folder")


def test_binary_toml_and_random_rollout_bytes(tmp_path, capsys):
    (tmp_path / "bin.toml").write_bytes(bytes(range(256)))
    assert main(["train", "--config", str(tmp_path / "bin.toml"), "--out", str(tmp_path / "r")])
    one_line_error(capsys.readouterr().err, r"bin.toml: not a TOML file \(not UTF-8 text")
    assert main(["evaluate", "autopilot", "--scenario", str(tmp_path / "bin.toml")]) == 2
    one_line_error(capsys.readouterr().err, r"bin.toml: not a TOML file \(not UTF-8 text")
    (tmp_path / "noise.npz").write_bytes(np.random.default_rng(0).bytes(4096))
    assert main(["plot", str(tmp_path / "noise.npz"), "--out", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err
    one_line_error(err, r"noise.npz: not a rollout file \(not an .npz archive\)")
    assert "pickled" not in err


def test_a_scenario_name_cannot_write_outside_out(tmp_path, capsys):
    sc = tmp_path / "sc.toml"
    sc.write_text('name = "../../escape/y"\nwaypoints = [[0, 0, 0], [20, 0, 0], [40, 0, 0]]\n')
    out = tmp_path / "a" / "b" / "ev"
    rc = main(["evaluate", "autopilot", "--scenario", str(sc), "--episodes", "1", "--out",
               str(out), "--no-progress"])  # fmt: skip
    assert rc == 0, capsys.readouterr().err
    assert not (tmp_path / "a" / "escape").exists() and not (tmp_path / "escape").exists()
    assert [p.name for p in (out / "rollouts").iterdir()] == ["escape_y_000.npz"]


def test_render_before_reset_is_a_clear_error():
    from gymnasium.error import ResetNeeded

    from auv3d.envs.gym_env import PathColav3dEnv

    with pytest.raises(ResetNeeded, match="call reset"):
        PathColav3dEnv(render_mode="rgb_array").render()


@pytest.mark.parametrize("seed", [-1, 1.5, "7", 2**70, True])
def test_bad_make_vec_seeds_are_one_clear_error(seed):
    with pytest.raises(ValueError, match=r"seed must be None or an integer in \[0, 2\*\*63"):
        auv3d.make_vec(2, seed=seed)


def test_evaluate_and_render_override_the_policys_environment_and_say_so(tmp_path, capsys):
    """A policy flies in its training environment unless --config / --set change it; the
    change is announced, and a layout the policy cannot read is refused."""
    agent = str(Path(__file__).resolve().parents[1] / "agents" / "v0" / "lambda0.5")
    assert main(["evaluate", agent, "--scenario", "test_path", "--episodes", "1",
                 "--no-progress", "--set", "sonar.range_m=30"]) == 0  # fmt: skip
    err = capsys.readouterr().err
    assert (
        "note: the environment is its training environment changed by --set sonar.range_m=30" in err
    )
    cfg = tmp_path / "env.toml"
    cfg.write_text("[sonar]\npool = 1\n")
    assert main(["evaluate", agent, "--scenario", "test_path", "--episodes", "1",
                 "--no-progress", "--config", str(cfg)]) == 2  # fmt: skip
    assert "the policy observes 78 values" in capsys.readouterr().err
    assert main(["render", "autopilot", "--scenario", "test_path", "--out",
                 str(tmp_path / "a.gif"), "--set", "bogus=1", "--no-progress"]) == 2  # fmt: skip
    assert "unknown key bogus" in capsys.readouterr().err


def test_evaluate_replan_flies_a_policy_under_the_replanner(tmp_path, capsys):
    agent = str(Path(__file__).resolve().parents[1] / "agents" / "v1" / "lambda0.5")
    out = tmp_path / "ev"
    assert main(["evaluate", agent, "--replan", "--scenario", "deadend_random", "--episodes",
                 "2", "--seed", "5000", "--no-progress", "--out", str(out)]) == 0  # fmt: skip
    m = json.loads((out / "metrics.json").read_text())["deadend_random"]
    assert m["success_rate"] == 1.0  # the agent alone collides in both (test_replanning.py)
    from auv3d.analysis.rollout import Rollout

    ro = Rollout.load(next((out / "rollouts").glob("*.npz")))
    assert ro.meta["controller"].endswith("agents/v1/lambda0.5 + replanner")


def test_evaluate_terminal_hands_the_last_metres_to_the_autopilot(tmp_path):
    agent = str(Path(__file__).resolve().parents[1] / "agents" / "v1" / "lambda0.5")
    out = tmp_path / "ev"
    assert main(["evaluate", agent, "--terminal", "--replan", "--scenario", "beginner",
                 "--episodes", "2", "--seed", "5000", "--no-progress",
                 "--out", str(out)]) == 0  # fmt: skip
    assert json.loads((out / "metrics.json").read_text())["beginner"]["success_rate"] == 1.0
    from auv3d.analysis.rollout import Rollout

    ro = Rollout.load(next((out / "rollouts").glob("*.npz")))
    assert ro.meta["controller"].endswith("agents/v1/lambda0.5 + replanner + terminal")


def test_evaluate_terminal_takes_a_named_rule(tmp_path, capsys):
    from auv3d.analysis.rollout import Rollout
    from auv3d.analysis.terminal import RULES
    from auv3d.cli import TERMINAL_RULES

    assert TERMINAL_RULES == tuple(RULES)
    agent = str(Path(__file__).resolve().parents[1] / "agents" / "v1" / "lambda0.5")
    out = tmp_path / "ev"
    assert main(["evaluate", agent, "--terminal", "persistent", "--scenario", "beginner",
                 "--episodes", "1", "--seed", "5000", "--no-progress",
                 "--out", str(out)]) == 0  # fmt: skip
    ro = Rollout.load(next((out / "rollouts").glob("*.npz")))
    assert ro.meta["controller"].endswith("agents/v1/lambda0.5 + terminal (persistent)")
    with pytest.raises(SystemExit):
        main(["evaluate", agent, "--terminal", "sticky", "--scenario", "beginner"])
    assert "invalid choice: 'sticky'" in capsys.readouterr().err


# --------------------------------------------------------------------------------------------
# Issue 21: outputs never land on a file the user did not name, counts are bounded, 0 is not
# "the default" where a number was given
# --------------------------------------------------------------------------------------------

AGENT_V0 = Path(__file__).resolve().parents[1] / "agents" / "v0" / "lambda0.5"


def _policy_copy(tmp_path: Path) -> Path:
    import shutil

    p = tmp_path / "P"
    shutil.copytree(AGENT_V0, p, ignore=shutil.ignore_patterns("seeds"))
    return p


def test_render_into_a_policy_folder_is_refused_and_its_weights_kept(tmp_path, capsys):
    """Case 1: `render P --out P/policy.gif` wrote its rollout over P/policy.npz."""
    p = _policy_copy(tmp_path)
    before = {f.name: f.read_bytes() for f in p.iterdir() if f.is_file()}
    rc = main(["render", str(p), "--scenario", "test_path", "--out", str(p / "policy.gif"),
               "--every", "50", "--no-progress"])  # fmt: skip
    assert rc == 2
    one_line_error(capsys.readouterr().err, r"P is a policy folder \(policy.npz, policy.json\)")
    assert {f.name: f.read_bytes() for f in p.iterdir() if f.is_file()} == before
    load_policy(p)


@pytest.mark.parametrize(
    "args",
    [
        ["evaluate", "autopilot", "--out", "{P}"],
        ["evaluate", "autopilot", "--out", "{P}/eval"],
        ["plot", "x.npz", "--out", "{P}"],
        ["view", "x.npz", "--out", "{P}/view.html"],
        ["demo", "--out", "{P}"],
        ["reproduce", "--out", "{P}/report"],
        ["bench", "--json", "{P}/bench.json"],
        ["export", "{P}", "--onnx", "{P}/policy.onnx"],
        ["train", "--out", "{P}/run"],
        ["render", "autopilot", "--out", "{P}/seeds/x.gif"],
    ],
)
def test_no_command_writes_into_a_policy_folder(tmp_path, capsys, monkeypatch, args):
    p = _policy_copy(tmp_path)
    (p / "seeds").mkdir()
    monkeypatch.chdir(tmp_path)
    before = sorted(str(f) for f in p.rglob("*"))
    assert main([a.replace("{P}", str(p)) for a in args]) == 2
    one_line_error(capsys.readouterr().err, "is a policy folder")
    assert sorted(str(f) for f in p.rglob("*")) == before


def test_render_never_overwrites_an_unrelated_file_beside_its_gif(tmp_path, capsys):
    data = tmp_path / "episode.npz"
    data.write_bytes(b"my measurements")
    gif = tmp_path / "episode.gif"
    assert main(["render", "autopilot", "--scenario", "test_path", "--out", str(gif),
                 "--every", "400", "--no-progress"]) == 2  # fmt: skip
    one_line_error(capsys.readouterr().err, r"episode.npz, which exists and is not an earlier")
    assert data.read_bytes() == b"my measurements" and not gif.exists()
    data.unlink()  # its own earlier rollout is replaced
    for _ in range(2):
        assert main(["render", "autopilot", "--scenario", "test_path", "--out", str(gif),
                     "--every", "400", "--no-progress"]) == 0  # fmt: skip
    from auv3d.analysis.rollout import Rollout

    assert Rollout.load(data).meta["rendered_as"] == "episode.gif"


def test_a_new_evaluation_replaces_the_rollouts_of_an_earlier_one(tmp_path, capsys):
    """Case 18: old rollouts/advanced_*.npz stayed beside metrics of other scenarios."""
    out = tmp_path / "ev"
    common = ["--episodes", "2", "--save-rollouts", "2", "--out", str(out), "--no-progress"]
    assert main(["evaluate", "autopilot", "--scenario", "test_path", *common]) == 0
    assert sorted(p.name for p in (out / "rollouts").iterdir()) == [
        "test_path_000.npz", "test_path_001.npz",
    ]  # fmt: skip
    assert main(["evaluate", "autopilot", "--scenario", "horizontal", *common[:-3],
                 "--save-rollouts", "1", "--out", str(out), "--no-progress"]) == 0  # fmt: skip
    assert [p.name for p in (out / "rollouts").iterdir()] == ["horizontal_000.npz"]
    assert list(json.loads((out / "metrics.json").read_text())) == ["horizontal"]
    assert not [p for p in out.iterdir() if p.name.startswith(".rollouts")]
    # a file evaluate did not write is refused, before any work, and kept
    (out / "rollouts" / "notes.txt").write_text("mine")
    capsys.readouterr()
    assert main(["evaluate", "autopilot", "--scenario", "test_path", *common]) == 2
    one_line_error(capsys.readouterr().err, r"holds files evaluate did not write \(notes.txt\)")
    assert sorted(p.name for p in (out / "rollouts").iterdir()) == [
        "horizontal_000.npz", "notes.txt",
    ]  # fmt: skip


@pytest.mark.parametrize(
    ("args", "pattern"),
    [
        # case 3: no bound, 16 GB in 60 s
        (["evaluate", "autopilot", "--episodes", "1000000000"],
         r"--episodes must be at most 100,000 \(each is held in memory\), got 1,000,000,000"),
        (["evaluate", "autopilot", "--save-rollouts", "5000"], "--save-rollouts must be at most"),
        (["reproduce", "--episodes", "1000000000"], "--episodes must be at most 100,000"),
        (["bench", "--num-envs", "1000000000"], "--num-envs must be at most 131,072"),
        (["sweep", "--num-envs", "1000000000"], "--num-envs must be at most 131,072"),
        (["sweep", "--total-steps", "0"], "--total-steps must be positive, got 0"),
        (["render", "autopilot", "--fps", "1000000"], "--fps must be at most 100"),
        # case 17: --total-steps 0 trained the preset's 4,096 steps
        (["train", "--preset", "smoke", "--total-steps", "0"],
         "--total-steps must be positive, got 0"),
        (["train", "--preset", "smoke", "--set", "num_envs=1000000000"],
         "num_envs must be >= 1 and <= 131,072"),
        # case 19: the noise level is named, and bounded
        (["evaluate", "autopilot", "--noise", "1e300"],
         r"noise must be a number >= 0 and <= 10 \(0 exact, 1 realistic\), got 1e\+300"),
        (["evaluate", "autopilot", "--noise", "1e9"], "noise must be a number >= 0 and <= 10"),
        (["evaluate", "autopilot", "--scenario", "."], r"\.: is a folder, not a scenario file"),
    ],
)  # fmt: skip
def test_unbounded_counts_and_levels_are_one_line_before_work(tmp_path, capsys, monkeypatch,
                                                              args, pattern):  # fmt: skip
    monkeypatch.chdir(tmp_path)
    import auv3d.analysis.evaluate as ev
    import auv3d.training.train as tr

    monkeypatch.setattr(tr, "train", lambda *a, **k: pytest.fail("trained before checking"))
    if "--noise" not in args and "." not in args:
        monkeypatch.setattr(ev, "evaluate", lambda *a, **k: pytest.fail("flew before checking"))
    assert main(args) == 2
    one_line_error(capsys.readouterr().err, pattern)
    assert not list(tmp_path.iterdir())


def test_train_help_lists_every_preset(capsys):
    from auv3d.training.train import PRESET_DIR, PRESETS

    with pytest.raises(SystemExit):
        main(["train", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert set(PRESETS) == {p.stem for p in PRESET_DIR.glob("*.toml")} - {"env_v1"}
    for name in PRESETS:
        assert f"{name} (" in text, name


def test_plot_keeps_the_figures_of_rollouts_with_the_same_file_name(tmp_path, capsys):
    from auv3d.analysis.evaluate import AutopilotPolicy, evaluate

    _, ros = evaluate(AutopilotPolicy(), "beginner", 2, 5, record=True,
                      config=auv3d.EnvConfig().replace(episode={"max_steps": 30}))  # fmt: skip
    paths = [ros[i].save(tmp_path / f"eval{i}" / "rollouts" / "beginner_000.npz") for i in (0, 1)]
    out = tmp_path / "figs"
    assert main(["plot", *map(str, paths), "--out", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert "eval0_rollouts_beginner_000_timeseries.png" in names
    assert "eval1_rollouts_beginner_000_timeseries.png" in names
    assert main(["plot", str(paths[0]), str(paths[0]), "--out", str(out)]) == 2
    assert "given more than once" in capsys.readouterr().err
