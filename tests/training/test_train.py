"""train.py: configuration resolution and in-process training runs with tiny budgets.

Runs here use 8 environments, rollouts of 64 steps (512 env-steps per PPO update) and budgets
of a few rollouts, so each takes a second or two once numba and torch are warm. The
command-line runs (files of a run folder, kill and resume, Ctrl-C) are in test_cli.py.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import pytest

from auv3d.envs.config import ConfigError, dump_toml, load_toml
from auv3d.policies.policy import load_policy
from auv3d.training.train import CurriculumConfig, PPOConfig, TrainConfig, resolve_config, train

TINY = [
    "num_envs=8",
    "ppo.n_steps=64",
    "ppo.batch_size=256",
    "ppo.n_epochs=2",
    "env.episode.max_steps=100",
]
ROLLOUT = 8 * 64


def tiny(stages=("beginner",), steps=(1024,), extra=(), **fields) -> TrainConfig:
    overrides = [*TINY, f"curriculum.stages={json.dumps(list(stages))}",
                 f"curriculum.steps={json.dumps(list(steps))}", *extra]  # fmt: skip
    return resolve_config("default", None, overrides, **fields)


def run(cfg: TrainConfig, out: Path, resume: bool = False) -> tuple[dict, list[str]]:
    msgs: list[str] = []
    state = train(cfg, out, resume=resume, echo=msgs.append, progress=False)
    return state, msgs


def read_state(out: Path) -> dict:
    return json.loads((out / "state.json").read_text())


def npz_arrays(folder: Path) -> dict[str, np.ndarray]:
    with np.load(folder / "policy.npz", allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


# --------------------------------------------------------------------------------------------
# resolve_config
# --------------------------------------------------------------------------------------------


def test_paper_preset_has_the_papers_numbers():
    cfg = resolve_config("paper")
    assert cfg.preset == "paper"
    assert cfg.num_envs == 4
    p = cfg.ppo
    assert (p.n_steps, p.batch_size, p.n_epochs) == (1024, 128, 4)
    assert p.n_steps * cfg.num_envs // p.batch_size == 32  # 32 minibatches
    assert p.learning_rate == 1e-5 and p.ent_coef == 0.01
    assert (p.gamma, p.gae_lambda, p.clip_range) == (0.99, 0.95, 0.2)
    assert cfg.curriculum.stages == ("beginner", "intermediate", "proficient", "advanced", "expert")
    assert cfg.curriculum.steps == (300_000, 450_000, 600_000, 750_000, 900_000)
    assert cfg.curriculum.rule == "fixed"
    assert cfg.stage_budgets() == [300_000, 450_000, 600_000, 750_000, 900_000]
    assert sum(cfg.stage_budgets()) == 3_000_000


def test_default_preset():
    cfg = resolve_config()
    assert cfg.preset == "default"
    assert (cfg.num_envs, cfg.ppo.n_steps, cfg.ppo.batch_size) == (64, 256, 1024)
    assert cfg.ppo.n_epochs == 10  # the measured choice documented in default.toml
    assert (cfg.ppo.lr_schedule, cfg.ppo.lr_final_fraction) == ("linear", 0.0)  # likewise
    assert sum(cfg.stage_budgets()) == 3_000_000


def test_v1_preset_trains_the_v1_task():
    cfg = resolve_config("v1", lambda_r=0.3)
    assert cfg.env.version == "v1" and cfg.env.env_id == "auv3d/PathColav3dPlus-v1"
    assert cfg.env.action.repeat == 5 and cfg.env.reward.c_track == -1.0
    assert cfg.env.reward.lambda_r == 0.3 and cfg.ppo.log_std_init == -1.0
    # an override changes one v1 default and keeps the others
    cfg = resolve_config("v1", overrides=["env.action.repeat=1"])
    assert cfg.env.action.repeat == 1 and cfg.env.observation.fins


def test_linear_schedule_spans_the_whole_curriculum():
    from auv3d.training.train import LinearSchedule

    # stage ending at 1M of 3M steps: SB3's progress 1 -> 0 within the stage maps to 0 -> 1/3
    s = LinearSchedule(3e-4, 0.0, 1_000_000, 3_000_000)
    assert s(1.0) == pytest.approx(3e-4) and s(0.0) == pytest.approx(2e-4)
    last = LinearSchedule(3e-4, 0.0, 3_000_000, 3_000_000)
    assert last(0.0) == pytest.approx(0.0) and last(0.5) == pytest.approx(1.5e-4)


def test_precedence_preset_file_set_fields(tmp_path):
    cfg_file = tmp_path / "train.toml"
    cfg_file.write_text(
        "num_envs = 16\nseed = 1\ncheckpoint_every = 5000\n"
        "[ppo]\nlearning_rate = 1e-3\nn_epochs = 7\n"
        "[env.reward]\nlambda_r = 0.2\n"
    )
    cfg = resolve_config(
        "paper", cfg_file,
        ["ppo.learning_rate=2e-3", "seed=2", "env.reward.lambda_r=0.3", "ppo.net_arch=[32]"],
        seed=3, lambda_r=0.9,
    )  # fmt: skip
    assert cfg.preset == "paper"
    assert cfg.ppo.batch_size == 128  # preset (not overridden)
    assert cfg.ppo.ent_coef == 0.01  # preset
    assert cfg.num_envs == 16  # file over preset
    assert cfg.ppo.n_epochs == 7  # file over preset
    assert cfg.checkpoint_every == 5000  # file
    assert cfg.ppo.learning_rate == 2e-3  # --set over file
    assert cfg.ppo.net_arch == (32,)  # --set over preset
    assert cfg.seed == 3  # field over --set and file
    assert cfg.env.reward.lambda_r == 0.9  # --lambda-r over --set and file
    # a field left as None does not override
    assert resolve_config("paper", cfg_file, ["seed=2"], seed=None).seed == 2
    assert resolve_config("paper", cfg_file).env.reward.lambda_r == 0.2
    # the file's nested table replaced one key only, not the whole table
    assert resolve_config("paper", cfg_file).env.reward == dataclasses.replace(
        TrainConfig().env.reward, lambda_r=0.2
    )


def test_set_parses_toml_values():
    cfg = resolve_config(
        "default", None,
        ["ppo.activation=relu", "curriculum.rule='adaptive'", "curriculum.threshold=0.5",
         'curriculum.stages=["beginner", "expert"]', "curriculum.steps=[1000, 2000]",
         "env.episode.collision_terminates=false"],
    )  # fmt: skip
    assert cfg.ppo.activation == "relu"
    assert cfg.curriculum == CurriculumConfig(("beginner", "expert"), (1000, 2000), "adaptive",
                                              100, 0.5)  # fmt: skip
    assert cfg.env.episode.collision_terminates is False


def test_total_steps_scales_budgets_proportionally():
    """Budgets are whole rollouts (what SB3 trains) adding up to total_steps rounded once."""
    cfg = resolve_config("paper", total_steps=300_000)  # rollout = 4 * 1024 = 4096
    budgets = cfg.stage_budgets()
    assert budgets == [32_768, 45_056, 61_440, 73_728, 86_016]
    assert sum(budgets) == round(300_000 / 4096) * 4096 == 299_008
    assert all(b % 4096 == 0 for b in budgets)
    wanted = [30_000, 45_000, 60_000, 75_000, 90_000]
    assert all(abs(b - w) <= 4096 for b, w in zip(budgets, wanted, strict=True))
    big = resolve_config("paper", total_steps=6_000_000).stage_budgets()
    assert sum(big) == round(6_000_000 / 4096) * 4096
    # every stage gets at least one rollout
    assert resolve_config("paper", total_steps=1000).stage_budgets() == [4096] * 5
    # 0 = the configured budgets
    assert resolve_config("paper", total_steps=0).stage_budgets() == list(
        resolve_config("paper").curriculum.steps
    )


@pytest.mark.parametrize(("total", "expected"), [(60_000, 81_920), (20_000, 81_920),
                                                 (200_000, 196_608)])  # fmt: skip
def test_total_steps_is_honoured_and_the_rounding_said(tmp_path, total, expected):
    """The issue's cases: --total-steps 60000 ran 98,304 steps (each stage rounded up twice);
    now the budgets add up to the total in whole rollouts of 16,384, one per stage at least."""
    from auv3d.training.train import _stage_notes

    cfg = resolve_config("default", total_steps=total)
    assert sum(cfg.stage_budgets()) == expected
    notes = _stage_notes(cfg, cfg.stage_budgets())
    assert any(f"total_steps {total:,} -> {expected:,}" in n for n in notes)


def test_short_stages_are_warned_about():
    from auv3d.training.train import _stage_notes

    cfg = tiny(steps=(1024,))  # 8 envs x 128 steps, 100-step episodes: fine
    assert not [n for n in _stage_notes(cfg, cfg.stage_budgets()) if "warning" in n]
    cfg = tiny(steps=(1024,), extra=["env.episode.max_steps=4000"])
    (note,) = _stage_notes(cfg, cfg.stage_budgets())
    assert "stage 1 beginner" in note and "128 steps" in note and "4,000-step" in note


def test_dump_toml_round_trips_a_train_config(tmp_path):
    stage_file = tmp_path / "a.toml"  # stages must exist (checked before training)
    stage_file.write_text("waypoints = [[0, 0, 0], [20, 0, 0], [40, 0, 0]]\n")
    cfg = resolve_config(
        "paper", None,
        ["ppo.net_arch=[16, 8]", "ppo.activation=elu",
         f'curriculum.stages=["{stage_file}", "expert"]',
         "curriculum.steps=[7, 9]", "curriculum.rule=adaptive", "curriculum.threshold=0.25",
         "env.episode.collision_terminates=false", "env.h=0.05"],
        seed=17, lambda_r=0.3, total_steps=12345, threads=1,
    )  # fmt: skip
    path = tmp_path / "config.toml"
    path.write_text(dump_toml(dataclasses.asdict(cfg)))
    back = load_toml(TrainConfig, path)
    assert back == cfg
    assert back.ppo.net_arch == (16, 8) and back.curriculum.stages == (str(stage_file), "expert")
    assert resolve_config("paper", path) == cfg  # a run's config.toml works as --config


# --------------------------------------------------------------------------------------------
# Bad configurations: a ConfigError that names the problem
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "overrides, fields, pattern",
    [
        (["ppo.bogus=1"], {}, "unknown key ppo.bogus"),
        (["bogus=1"], {}, "unknown key bogus"),
        (["env.episode.bogus=1"], {}, "unknown key env.episode.bogus"),
        # five stages: the length mismatch is reported (either names curriculum.steps)
        (["curriculum.steps=[-5, 10]"], {}, r"curriculum.steps"),
        (
            ['curriculum.stages=["beginner", "expert"]', "curriculum.steps=[-5, 10]"],
            {},
            r"curriculum.steps must be positive.*-5",
        ),
        (
            ['curriculum.stages=["beginner", "expert"]', "curriculum.steps=[10]"],
            {},
            "curriculum.steps has 1 budgets for 2 stages",
        ),
        (["curriculum.steps=[1, 2]"], {}, "curriculum.steps has 2 budgets for 5 stages"),
        ([], {"lambda_r": 1.5}, r"lambda_r must be in \[0, 1\], got 1.5"),
        ([], {"lambda_r": -0.1}, r"lambda_r must be in \[0, 1\]"),
        (["env.reward.lambda_r=2"], {}, r"lambda_r must be in \[0, 1\]"),
        (["ppo.learning_rate=abc"], {}, "ppo.learning_rate: expected a number"),
        (["ppo.learning_rate=-1e-4"], {}, "learning_rate must be > 0"),
        (["ppo.net_arch=[]"], {}, "net_arch"),
        (["ppo.activation=sigmoid"], {}, "activation must be tanh, relu or elu"),
        (["num_envs=0"], {}, "num_envs must be >= 1"),
        (["curriculum.rule=sometimes"], {}, "curriculum.rule"),
        (["curriculum.threshold=1.5"], {}, "threshold"),
        (["ppo.n_steps"], {}, "--set expects KEY=VALUE"),
        (["num_envs.x=1"], {}, "num_envs is not a table"),
        ([], {"seed": -1}, "seed must be >= 0"),
        ([], {"total_steps": -10}, "total_steps must be >= 0"),
        ([], {"threads": -1}, "threads must be >= 0"),
    ],
)
def test_resolve_config_errors_name_the_key(overrides, fields, pattern):
    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=pattern) as exc:
        resolve_config("default", None, overrides, **fields)
    assert "\n" not in str(exc.value)
    assert time.perf_counter() - t0 < 2.0


def test_unknown_preset():
    with pytest.raises(ConfigError, match="unknown preset 'fast'; choose from default, paper, v1"):
        resolve_config("fast")


@pytest.mark.parametrize(
    "text, pattern",
    [
        ("bogus = 1\n", "unknown key bogus"),
        ("[ppo]\nbogus = 1\n", "unknown key ppo.bogus"),
        ("[env.sonar]\nbogus = 1\n", "unknown key env.sonar.bogus"),
        ("[curriculum]\nsteps = [-5, 10, 1, 1, 1]\n", "curriculum.steps must be positive"),
        ("num_envs = 'many'\n", "num_envs: expected an integer"),
        ("[ppo\n", "invalid TOML"),
    ],
)
def test_config_file_errors_name_the_file_and_key(tmp_path, text, pattern):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=pattern) as exc:
        resolve_config("default", path)
    assert str(path) in str(exc.value)


def test_missing_config_file(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        resolve_config("default", tmp_path / "nope.toml")


@pytest.mark.parametrize("stage", ["bogus", "missing_file.toml"])
def test_unknown_stage_scenario_is_a_config_error(stage):
    """A stage that names no scenario must fail when the config is resolved, not after the
    previous stages have trained for hours."""
    with pytest.raises(ConfigError, match=stage):
        stages = f'curriculum.stages=["beginner", "{stage}"]'
        resolve_config("default", None, [stages, "curriculum.steps=[1, 1]"])


def test_dataclasses_validate_directly():
    with pytest.raises(ValueError, match="batch_size must be >= 1"):
        PPOConfig(batch_size=0)
    with pytest.raises(ValueError, match="must not be empty"):
        CurriculumConfig(stages=(), steps=())
    with pytest.raises(ValueError, match="checkpoint_every"):
        TrainConfig(checkpoint_every=0)


# --------------------------------------------------------------------------------------------
# Training runs (in-process)
# --------------------------------------------------------------------------------------------


def test_fixed_rule_runs_each_budget_and_reports(tmp_path):
    cfg = tiny(("beginner", "intermediate"), (1024, 700))  # 700: rounds up to two rollouts
    state, msgs = run(cfg, tmp_path / "r")
    assert state["finished"] is True
    stages = state["summary"]["stages"]
    assert [s["scenario"] for s in stages] == ["beginner", "intermediate"]
    assert [s["steps"] for s in stages] == [1024, 2 * ROLLOUT]
    assert [s["end"] for s in stages] == ["budget", "budget"]
    assert state["summary"]["total_steps"] == 1024 + 2 * ROLLOUT
    assert state["summary"]["lambda_r"] == cfg.env.reward.lambda_r
    assert any(m.startswith("done:") for m in msgs)
    assert load_policy(tmp_path / "r" / "policy").meta["training"]["total_steps"] == 2048


def test_finished_run_is_refused_without_resume(tmp_path):
    out = tmp_path / "r"
    cfg = tiny()
    run(cfg, out)
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    with pytest.raises(ValueError, match="already holds a run.*--resume"):
        run(cfg, out)
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    # --resume on a finished run trains nothing and reports it
    t0 = time.perf_counter()
    state, msgs = run(cfg, out, resume=True)
    assert state["finished"] and msgs == [f"{out}: the run is already finished"]
    assert time.perf_counter() - t0 < 2.0
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before


def test_adaptive_rule_promotes_after_window(tmp_path):
    """A success radius larger than the world: every episode succeeds at its first step, so
    the window of 20 episodes fills (and promotes) after ceil(20 / 8) = 3 steps."""
    cfg = tiny(("beginner", "intermediate"), (4096, 4096),
               ["curriculum.rule=adaptive", "curriculum.window=20", "curriculum.threshold=0.9",
                "env.episode.success_radius=1e6"])  # fmt: skip
    state, _ = run(cfg, tmp_path / "r")
    stages = state["summary"]["stages"]
    assert [s["end"] for s in stages] == ["promoted", "promoted"]
    assert [s["steps"] for s in stages] == [24, 24]
    assert [s["success_rate"] for s in stages] == [1.0, 1.0]
    assert state["summary"]["total_steps"] == 48
    out = tmp_path / "r"
    assert (out / "checkpoints" / "stage1_beginner.zip").is_file()
    assert (out / "checkpoints" / "stage2_intermediate.zip").is_file()
    rows = (out / "episodes.csv").read_text().splitlines()[1:]
    assert len(rows) == 48  # 8 envs x 3 steps x 2 stages


def test_adaptive_rule_caps_at_budget(tmp_path):
    """Threshold 1.0 on expert with 100-step episodes: never reached, so the budget ends it."""
    adaptive = ["curriculum.rule=adaptive", "curriculum.window=5", "curriculum.threshold=1.0"]
    cfg = tiny(("expert",), (1024,), adaptive)
    state, _ = run(cfg, tmp_path / "r")
    (stage,) = state["summary"]["stages"]
    assert stage["end"] == "budget"
    assert stage["steps"] == 1024
    assert stage["success_rate"] < 1.0


def test_same_seed_same_weights_different_seed_different(tmp_path):
    cfg = tiny(("beginner",), (1024,), threads=1, seed=3)
    run(cfg, tmp_path / "a")
    run(cfg, tmp_path / "b")
    run(dataclasses.replace(cfg, seed=4), tmp_path / "c")
    a, b, c = (npz_arrays(tmp_path / n / "policy") for n in "abc")
    assert a.keys() == b.keys() == c.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    assert any(not np.array_equal(a[k], c[k]) for k in a if k != "log_std")
    # the episodes (seeded environments) are the same too
    csv_a, csv_b, csv_c = ((tmp_path / n / "episodes.csv").read_text() for n in "abc")
    assert csv_a == csv_b and csv_a != csv_c


# --------------------------------------------------------------------------------------------
# Ctrl-C inside the process (KeyboardInterrupt at chosen points)
# --------------------------------------------------------------------------------------------


def _interrupt_env_construction(monkeypatch, on_call: int) -> None:
    """KeyboardInterrupt when the on_call-th environment of the run is built."""
    import auv3d.envs.vec_env as vec_env

    real = vec_env.AUVVecEnv
    calls = {"n": 0}

    def factory(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == on_call:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(vec_env, "AUVVecEnv", factory)


def test_interrupt_during_learning_checkpoints_and_resumes(tmp_path, monkeypatch):
    from auv3d.training.train import TrainRun

    out = tmp_path / "r"
    cfg = tiny(("beginner", "intermediate"), (1024, 1024), ["checkpoint_every=1000000"])
    real_log = TrainRun.log_episode
    seen = {"n": 0}

    def log_then_interrupt(self, *args):
        real_log(self, *args)
        seen["n"] += 1
        if seen["n"] == 4:  # the first episodes end at step 100: 800 env-steps
            raise KeyboardInterrupt

    with monkeypatch.context() as m:
        m.setattr(TrainRun, "log_episode", log_then_interrupt)
        msgs: list[str] = []
        with pytest.raises(KeyboardInterrupt):
            train(cfg, out, echo=msgs.append, progress=False)
    state = read_state(out)
    assert not state["finished"]
    assert state["stage"] == 1 and state["stage_start"] == 0
    # interrupted 800 steps in, during the second rollout: only the first was trained on
    assert state["num_timesteps"] == ROLLOUT
    assert (out / "checkpoints" / "last.zip").is_file()
    assert not (out / "policy").exists()
    assert any("checkpoint saved" in m and "--resume" in m for m in msgs)

    final, msgs = run(cfg, out, resume=True)
    assert any(m.startswith("resuming") for m in msgs)
    steps = [s["steps"] for s in final["summary"]["stages"]]
    # the untrained part of the cut rollout is not counted: the stage ends on its budget
    assert steps == [1024, 1024]
    assert final["summary"]["total_steps"] == sum(steps)
    assert load_policy(out / "policy").meta["training"]["total_steps"] == sum(steps)


def test_interrupt_between_stages_keeps_the_finished_stage(tmp_path, monkeypatch):
    """Ctrl-C while stage 2's environment is built (stage 1 done and recorded): resume must go
    on with stage 2 and keep stage 1's record, not train stage 1 again."""
    cfg = tiny(("beginner", "intermediate"), (4096, 4096),
               ["curriculum.rule=adaptive", "curriculum.window=20", "curriculum.threshold=0.9",
                "env.episode.success_radius=1e6"])  # fmt: skip
    out = tmp_path / "r"
    with monkeypatch.context() as m:
        _interrupt_env_construction(m, on_call=2)
        with pytest.raises(KeyboardInterrupt):
            run(cfg, out)
    state = read_state(out)
    assert [s["end"] for s in state["stages"]] == ["promoted"]
    assert state["stage"] == 2, "the interrupt checkpoint sent the run back to stage 1"
    final, _ = run(cfg, out, resume=True)
    stages = final["summary"]["stages"]
    assert [(s["stage"], s["steps"], s["end"]) for s in stages] == [
        (1, 24, "promoted"), (2, 24, "promoted"),
    ]  # fmt: skip


def test_interrupt_while_resuming_before_training(tmp_path, monkeypatch):
    """Ctrl-C after the checkpoint is loaded but before the first environment exists."""
    out = tmp_path / "r"
    cfg = tiny(("beginner", "intermediate"), (1024, 1024))
    with monkeypatch.context() as m:
        _interrupt_env_construction(m, on_call=2)  # after stage 0
        with pytest.raises(KeyboardInterrupt):
            run(cfg, out)
    with monkeypatch.context() as m:
        _interrupt_env_construction(m, on_call=1)
        with pytest.raises(KeyboardInterrupt):  # not AttributeError
            run(cfg, out, resume=True)
    final, _ = run(cfg, out, resume=True)
    assert final["summary"]["total_steps"] == 2048


# --------------------------------------------------------------------------------------------
# Data safety: one run per folder, episodes.csv on resume, state.json, NaN
# --------------------------------------------------------------------------------------------


def test_a_locked_folder_is_refused_and_a_stale_lock_taken_over(tmp_path):
    from auv3d.training.train import TrainRun

    out = tmp_path / "r"
    cfg = tiny()
    holder = TrainRun(cfg, out)
    holder.lock()  # another run holds the folder (flock: separate open files conflict)
    try:
        with pytest.raises(ValueError, match=r"in use by another run \(process \d+ on "):
            run(cfg, out)
        assert sorted(p.name for p in out.iterdir()) == [".lock"], "the refused run wrote"
    finally:
        holder.unlock()
    # what kill -9 leaves: the lock file with a dead run's PID, but no lock held
    (out / ".lock").write_text("process 999999999 on elsewhere\n")
    state, _ = run(cfg, out)
    assert state["finished"]


def test_a_non_empty_folder_that_is_not_a_run_is_refused(tmp_path):
    out = tmp_path / "thesis"
    out.mkdir()
    (out / "chapter1.tex").write_text("x")
    with pytest.raises(ValueError, match="not empty and not a run folder .*chapter1.tex"):
        run(tiny(), out)
    assert sorted(p.name for p in out.iterdir()) == [".lock", "chapter1.tex"]


def test_resume_drops_episodes_logged_after_the_checkpoint(tmp_path):
    import csv

    out = tmp_path / "r"
    cfg = tiny(("beginner",), (2048,), ["checkpoint_every=512"])
    run(cfg, out)
    # as if the run had died after logging episodes beyond its last checkpoint
    state = read_state(out)
    state.update(finished=False, stage=1, stage_start=0, num_timesteps=1024)
    (out / "state.json").write_text(json.dumps(state))
    from stable_baselines3 import PPO

    model = PPO.load(out / "checkpoints" / "last.zip", device="cpu")
    model.num_timesteps = 1024
    model.save(out / "checkpoints" / "last.zip")
    with (out / "episodes.csv").open() as f:
        before = [int(r["timesteps"]) for r in csv.DictReader(f)]
    assert max(before) > 1024
    _, msgs = run(cfg, out, resume=True)
    assert any("dropped" in m and "after the checkpoint" in m for m in msgs)
    with (out / "episodes.csv").open() as f:
        after = [int(r["timesteps"]) for r in csv.DictReader(f)]
    assert after == sorted(after), "timesteps went backwards: rows were logged twice"
    assert after[: sum(t <= 1024 for t in before)] == [t for t in before if t <= 1024]


@pytest.mark.parametrize(
    ("state", "pattern"),
    [
        ({"stage": 99, "stage_start": 0}, r"stage 99 is not one of this run's stages 1\.\.1"),
        ({"stage": "x", "stage_start": 0}, "stage 'x' is not one of"),
        ({"stage": 1, "stage_start": -4}, "stage_start must be a count >= 0"),
        ([1, 2], "not a JSON object"),
    ],
)
def test_a_bad_state_file_is_one_clear_error(tmp_path, state, pattern):
    out = tmp_path / "r"
    run(tiny(), out)
    if isinstance(state, dict):
        state = {**state, "stage_numbers_from": 1}
    (out / "state.json").write_text(json.dumps(state))
    with pytest.raises(ValueError, match=pattern):
        run(tiny(), out, resume=True)


def test_state_files_of_older_runs_count_stages_from_0(tmp_path):
    """state.json written before stages were numbered from 1 is read as such."""
    from auv3d.training.train import TrainRun

    out = tmp_path / "r"
    out.mkdir()
    (out / "state.json").write_text(json.dumps(
        {"stage": 1, "stage_start": 1024, "finished": False,
         "stages": [{"stage": 0, "scenario": "beginner", "steps": 1024, "end": "budget"}]}
    ))  # fmt: skip
    state = TrainRun(tiny(("beginner", "intermediate"), (1024, 1024)), out).read_state()
    assert state["stage"] == 2 and [s["stage"] for s in state["stages"]] == [1]


@pytest.mark.parametrize("key", ["ent_coef", "vf_coef", "max_grad_norm", "log_std_init",
                                 "clip_range", "learning_rate", "gamma"])  # fmt: skip
@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_nan_and_inf_are_refused_for_every_float(key, value):
    with pytest.raises(ConfigError, match=f"ppo.{key}: expected a finite number, got {value}"):
        resolve_config("default", None, [f"ppo.{key}={value}"])


@pytest.mark.parametrize("key", ["ent_coef", "vf_coef", "max_grad_norm", "clip_range"])
def test_nan_is_refused_when_built_directly(key):
    with pytest.raises(ValueError, match=f"{key} must be finite"):
        PPOConfig(**{key: float("nan")})


def test_nan_in_env_and_curriculum_tables_too():
    for item in ["env.reward.lambda_r=nan", "curriculum.threshold=nan", "normalize.clip_obs=nan",
                 "env.episode.safety_radius=inf"]:  # fmt: skip
        with pytest.raises(ConfigError, match="expected a finite number"):
            resolve_config("default", None, [item])


def test_huge_integers_are_config_errors():
    with pytest.raises(ConfigError, match=r"env.episode.max_steps must be in \[1, 10\^7\]"):
        resolve_config("default", None, ["env.episode.max_steps=9223372036854775807"])
    from auv3d.envs.config import EnvConfig, from_dict

    with pytest.raises(ConfigError, match="does not fit in a 64-bit integer"):
        from_dict(EnvConfig, {"episode": {"max_steps": 2**70}})


def test_smoke_preset_finishes_episodes_in_every_stage(tmp_path):
    cfg = resolve_config("smoke")
    assert cfg.preset == "smoke" and sum(cfg.stage_budgets()) <= 8192
    from auv3d.training.train import _stage_notes

    assert not [n for n in _stage_notes(cfg, cfg.stage_budgets()) if "warning" in n]
    state, msgs = run(cfg, tmp_path / "r")
    assert state["finished"]
    assert all(s.get("success_rate") is not None for s in state["summary"]["stages"])
    assert not any("no finished episode" in m for m in msgs)


def test_without_flock_a_stale_lock_is_judged_by_its_pid(tmp_path, monkeypatch):
    """Where flock is not available (some network file systems), the PID in .lock decides."""
    import fcntl
    import os
    import socket

    def no_flock(*args):
        raise OSError(37, "No locks available")

    monkeypatch.setattr(fcntl, "flock", no_flock)
    out = tmp_path / "r"
    out.mkdir()
    host = socket.gethostname()
    (out / ".lock").write_text(f"process {os.getppid()} on {host}\n")  # alive: pytest's parent
    with pytest.raises(ValueError, match=f"in use by another run \\(process {os.getppid()}"):
        run(tiny(), out)
    (out / ".lock").write_text(f"process 999999999 on {host}\n")  # dead: stale
    state, _ = run(tiny(), out)
    assert state["finished"]


# --------------------------------------------------------------------------------------------
# Fine-tuning (init_policy)
# --------------------------------------------------------------------------------------------

V1_AGENT = Path(__file__).resolve().parents[2] / "agents" / "v1" / "lambda0.5" / "seeds" / "seed1"
V1_TINY = ['env.version="v1"', "ppo.net_arch=[64, 64]", 'ppo.activation="tanh"']


def test_init_policy_starts_from_the_shipped_actor(tmp_path):
    # one update at a vanishing learning rate: the exported actor is the one it started from
    cfg = tiny(("beginner",), (ROLLOUT,), [*V1_TINY, "ppo.learning_rate=1e-12",
               f'init_policy="{V1_AGENT}"'], threads=1)  # fmt: skip
    state, msgs = run(cfg, tmp_path / "ft")
    assert state["finished"] and any("critic starts fresh" in m for m in msgs)
    src, out = npz_arrays(V1_AGENT), npz_arrays(tmp_path / "ft" / "policy")
    assert src.keys() == out.keys()
    for k in src:
        np.testing.assert_allclose(out[k], src[k], atol=1e-6, err_msg=k)
    # without init_policy the same run starts elsewhere
    run(dataclasses.replace(cfg, init_policy=""), tmp_path / "scratch")
    fresh = npz_arrays(tmp_path / "scratch" / "policy")
    assert not np.allclose(fresh["W0"], src["W0"], atol=1e-3)


def test_init_policy_into_a_wider_observation_matches_columns_by_name(tmp_path):
    """A run that observes more than the source (here the altimeter's altitude) starts as the
    source's actor: its columns where the names match, zero weight on the new value."""
    extra = [*V1_TINY, "ppo.learning_rate=1e-12", "env.observation.altitude=true",
             f'init_policy="{V1_AGENT}"']  # fmt: skip
    cfg = tiny(("beginner",), (ROLLOUT,), extra, threads=1)
    state, _ = run(cfg, tmp_path / "ft")
    assert state["finished"]
    src, out = npz_arrays(V1_AGENT), npz_arrays(tmp_path / "ft" / "policy")
    names = json.loads((tmp_path / "ft" / "policy" / "policy.json").read_text())["obs_names"]
    src_names = json.loads((V1_AGENT / "policy.json").read_text())["obs_names"]
    assert names == [*src_names, "altitude"]
    np.testing.assert_allclose(out["W0"][:, :-1], src["W0"], atol=1e-6)
    np.testing.assert_allclose(out["W0"][:, -1], 0.0, atol=1e-6)
    for k in src:
        if k != "W0":
            np.testing.assert_allclose(out[k], src[k], atol=1e-6, err_msg=k)


@pytest.mark.parametrize(
    "extra, pattern",
    [
        ([], r"init_policy: .* observes 87 values, 9 of them not in this run's"),  # a v0 run
        (['env.version="v1"', "ppo.net_arch=[32]"], r"init_policy: .* has layers"),
        ([*V1_TINY[:2], 'ppo.activation="relu"'], r"init_policy: .* uses tanh, this run relu"),
    ],
)
def test_init_policy_that_does_not_fit_is_one_clear_error(tmp_path, extra, pattern):
    cfg = tiny(("beginner",), (ROLLOUT,), [*extra, f'init_policy="{V1_AGENT}"'], threads=1)
    with pytest.raises(ConfigError, match=pattern):
        run(cfg, tmp_path / "ft")


def test_init_policy_missing_folder_is_one_clear_error(tmp_path):
    cfg = tiny(("beginner",), (ROLLOUT,), [*V1_TINY, f'init_policy="{tmp_path / "nope"}"'])
    with pytest.raises(ConfigError, match=r"init_policy: .*nope"):
        run(cfg, tmp_path / "ft")


def test_resume_without_its_checkpoint_is_refused_and_nothing_deleted(tmp_path):
    """Issue 21, case 2: with checkpoints/ gone, --resume started from step 0 and deleted the
    logged episodes ("dropped 80 episodes") although state.json recorded the steps."""
    import shutil

    out = tmp_path / "r"
    cfg = tiny(("beginner",), (2048,), ["checkpoint_every=512"])
    run(cfg, out)
    state = read_state(out)
    state.update(finished=False, stage=1, stage_start=0)  # as if interrupted
    (out / "state.json").write_text(json.dumps(state))
    shutil.rmtree(out / "checkpoints")
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert (out / "episodes.csv").read_text().count("\n") > 2
    with pytest.raises(
        ValueError,
        match=r"cannot resume: .*last.zip is missing, but state.json "
        r"records 2,048 steps and episodes.csv \d+ episodes; nothing was changed",
    ):
        run(cfg, out, resume=True)
    after = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert {p: b for p, b in after.items() if p.name != ".lock"} == {
        p: b for p, b in before.items() if p.name != ".lock"
    }
