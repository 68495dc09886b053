"""The Gymnasium vector env (`AUVVectorEnv`), the ids' registration and the library's thread
rule.

Gymnasium 1.x ships no checker for vector envs; the checks here are its contract: batched
spaces that hold what reset and step return, dtypes, the info layout with masks, the three
autoreset modes, and agreement with `SyncVectorEnv` over N `PathColav3dEnv` (Gymnasium's own
reference implementation of every rule), key for key and bit for bit.
"""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import auv3d
from auv3d.envs import ENV_IDS
from auv3d.envs.vector_env import AUVVectorEnv


def _without_wall_time(infos: dict) -> dict:
    """infos without the episodes' wall-clock time (``episode.t``, measured, not simulated)."""
    out = {}
    for k, v in infos.items():
        if isinstance(v, dict):
            v = {kk: vv for kk, vv in v.items() if not (k == "episode" and kk in ("t", "_t"))}
            v = _without_wall_time(v)
        out[k] = v
    return out


def _sync(n, version, scenario, config, mode):
    def one():
        return gym.make(ENV_IDS[version], scenario=scenario, config=config)

    return SyncVectorEnv([one] * n, autoreset_mode=mode)


CASES = [
    ("v0", "advanced", {"episode": {"max_steps": 30}}),
    ("v0", "horizontal", {}),  # a collision
    ("v1", "intermediate", {"episode": {"max_steps": 60}}),  # held actions (repeat 5)
]


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
@pytest.mark.parametrize(("version", "scenario", "config"), CASES)
def test_equals_sync_vector_env_of_single_envs_step_for_step(mode, version, scenario, config):
    n, seed = 3, 11
    ref = _sync(n, version, scenario, config, mode)
    vec = gym.make_vec(ENV_IDS[version], num_envs=n, vectorization_mode="vector_entry_point",
                       scenario=scenario, config=config, autoreset_mode=mode,
                       info_every_step=True)  # fmt: skip
    assert isinstance(vec.unwrapped, AUVVectorEnv)
    assert vec.metadata["autoreset_mode"] == ref.metadata["autoreset_mode"] == mode
    o_ref, i_ref = ref.reset(seed=seed)
    o_vec, i_vec = vec.reset(seed=seed)
    assert np.array_equal(o_ref, o_vec)
    assert data_equivalence(i_ref, i_vec, exact=True)
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(90 if scenario != "horizontal" else 400):
        a = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        if scenario == "horizontal":
            a[:] = 0.0  # straight on into the wall of spheres
        r1, r2 = ref.step(a), vec.step(a)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            assert x.dtype == y.dtype and np.array_equal(x, y)
        assert data_equivalence(_without_wall_time(r1[4]), _without_wall_time(r2[4]), exact=True)
        assert vec.observation_space.contains(r2[0])
        ended += int(np.sum(r2[2] | r2[3]))
    assert ended >= n  # the comparison crossed episode ends and autoresets


@pytest.mark.parametrize("mode", ["next_step", "same_step"])
def test_default_infos_only_for_ended_envs_as_sync_has_them(mode):
    n, config = 4, {"episode": {"max_steps": 25}}
    ref = _sync(n, "v0", "advanced", config, _mode(mode))
    vec = AUVVectorEnv(n, "advanced", config=config, autoreset_mode=mode)
    ref.reset(seed=3)
    _, infos = vec.reset(seed=3)
    assert set(infos["_success"]) == {True}
    seen = 0
    for t in range(60):
        a = np.full((n, 2), 0.3, dtype=np.float32)
        *_, term, trunc, i_ref = ref.step(a)
        *_, term2, trunc2, i_vec = vec.step(a)
        done = term | trunc
        assert np.array_equal(term2 | trunc2, done)
        if not done.any():
            assert i_vec == {}  # running envs carry no info
            continue
        seen += 1
        top_v = i_vec["final_info"] if mode == "same_step" else i_vec
        top_r = i_ref["final_info"] if mode == "same_step" else i_ref
        assert set(top_v) <= set(top_r)  # the keys Sync has
        assert np.array_equal(top_v["_episode_summary"], done)
        for key in ("return", "steps", "end_reason", "min_clearance_m"):
            got, want = top_v["episode_summary"][key], top_r["episode_summary"][key]
            assert np.array_equal(got[done], want[done])
        # every env ends by the time limit at 25 steps; next-step spends one on the reset
        assert t in ((24, 49) if mode == "same_step" else (24, 50))
    assert seen == 2


def _mode(name: str) -> AutoresetMode:
    return {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP}[name]


def test_next_step_autoreset_ignores_the_action_and_pays_nothing():
    vec = AUVVectorEnv(2, "advanced", config={"episode": {"max_steps": 5}})
    vec.reset(seed=0)
    for _ in range(5):
        obs, r, term, trunc, _ = vec.step(np.zeros((2, 2), np.float32))
    assert trunc.all() and not term.any()
    obs2, r2, term2, trunc2, infos = vec.step(np.ones((2, 2), np.float32))
    first, _ = AUVVectorEnv(2, "advanced", config={"episode": {"max_steps": 5}}).reset(seed=0)
    assert not np.array_equal(obs2, obs)
    assert np.all(r2 == 0.0) and not (term2 | trunc2).any() and infos == {}
    # the restart drew the next episode from each env's stream, not the seed's first
    assert not np.array_equal(obs2, first)


def test_disabled_autoreset_needs_a_masked_reset():
    vec = AUVVectorEnv(3, "advanced", config={"episode": {"max_steps": 4}},
                       autoreset_mode=AutoresetMode.DISABLED)  # fmt: skip
    vec.reset(seed=0)
    for _ in range(4):
        *_, trunc, _ = vec.step(np.zeros((3, 2), np.float32))
    assert trunc.all()
    with pytest.raises(gym.error.ResetNeeded, match="reset_mask"):
        vec.step(np.zeros((3, 2), np.float32))
    obs, infos = vec.reset(options={"reset_mask": np.array([True, True, True])})
    assert list(infos["_step"]) == [True] * 3 and list(infos["step"]) == [0] * 3
    vec.step(np.zeros((3, 2), np.float32))
    with pytest.raises(ValueError, match="reset_mask"):
        vec.reset(options={"reset_mask": np.array([1, 0, 1])})
    with pytest.raises(ValueError, match="unknown reset option"):
        vec.reset(options={"level": 3})


def test_bad_arguments_are_one_line_errors():
    with pytest.raises(ValueError, match="autoreset_mode must be one of"):
        AUVVectorEnv(2, autoreset_mode="sometimes")
    vec = AUVVectorEnv(2)
    with pytest.raises(gym.error.ResetNeeded):
        vec.step(np.zeros((2, 2), np.float32))
    with pytest.raises(ValueError, match="seed must be"):
        vec.reset(seed=[1])
    vec.reset(seed=[5, None])
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((3, 2), np.float32))


def test_seed_list_equals_single_env_seeds():
    vec = AUVVectorEnv(2, "expert")
    obs, _ = vec.reset(seed=[7, 3])
    for i, s in enumerate((7, 3)):
        single = gym.make(ENV_IDS["v0"], scenario="expert")
        assert np.array_equal(single.reset(seed=s)[0], obs[i])


def test_gymnasium_vector_wrappers_run_on_it():
    """Gymnasium's own vector wrappers read its infos and spaces as they read SyncVectorEnv's.
    (The env's info already holds ``episode`` = {r, l, t}, as RecordEpisodeStatistics writes
    it; that wrapper needs another `stats_key` beside it.)"""
    from gymnasium.wrappers.vector import DictInfoToList, RecordEpisodeStatistics

    base = AUVVectorEnv(2, "advanced", config={"episode": {"max_steps": 6}})
    vec = DictInfoToList(RecordEpisodeStatistics(base, stats_key="stats"))
    vec.reset(seed=1)
    mine, theirs = [], []
    for _ in range(7):
        *_, infos = vec.step(vec.action_space.sample())
        mine += [(i["episode"]["l"], i["episode"]["r"]) for i in infos if "episode" in i]
        theirs += [(i["stats"]["l"], i["stats"]["r"]) for i in infos if "stats" in i]
    assert [m[0] for m in mine] == [6, 6]
    assert np.allclose(mine, theirs, rtol=1e-5)  # (its return sums float32 rewards)


def test_paper_task_is_made_without_any_warning_and_the_old_v1_id_is_an_alias():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make("auv3d/PathColav3d-v0")
        env.reset(seed=0)
        gym.make("auv3d/PathColav3dPlus-v1").reset(seed=0)
        gym.make_vec("auv3d/PathColav3d-v0", num_envs=2).reset(seed=0)
    with pytest.warns(DeprecationWarning, match="now auv3d/PathColav3dPlus-v1"):
        old = gym.make("auv3d/PathColav3d-v1", scenario="expert")
    new = gym.make("auv3d/PathColav3dPlus-v1", scenario="expert")
    assert old.unwrapped.config == new.unwrapped.config and new.unwrapped.config.version == "v1"
    assert np.array_equal(old.reset(seed=2)[0], new.reset(seed=2)[0])
    with pytest.warns(DeprecationWarning, match="now auv3d/PathColav3dPlus-v1"):
        vold = gym.make_vec("auv3d/PathColav3d-v1", num_envs=2)
    assert vold.unwrapped.config.version == "v1"
    assert auv3d.EnvConfig(version="v1").env_id == "auv3d/PathColav3dPlus-v1"
    # policies saved under the old id load, and fly the renamed task
    shipped = auv3d.load_policy(Path(__file__).parents[2] / "agents/v1/lambda0.5")
    assert shipped.meta["env_id"] == "auv3d/PathColav3d-v1"
    assert shipped.env_config.env_id == "auv3d/PathColav3dPlus-v1"


def test_make_vec_without_a_mode_gives_the_batched_env():
    vec = gym.make_vec("auv3d/PathColav3d-v0", num_envs=4)
    assert isinstance(vec.unwrapped, AUVVectorEnv)
    assert vec.observation_space.shape == (4, 78) and vec.action_space.shape == (4, 2)
    assert vec.single_observation_space.shape == (78,)


# -- the thread rule ---------------------------------------------------------------------------
def _threads_after(code: str, env: dict | None = None) -> str:
    """numba's thread count printed after each line of `code`, run in a fresh interpreter (one
    line per printed count, then the end of stderr)."""
    import os

    e = {**os.environ, "NUMBA_NUM_THREADS": "2", **(env or {})}
    e.pop("AUV3D_THREADS", None) if env is None or "AUV3D_THREADS" not in env else None
    prog = "".join(f"{line}\nprint(numba.get_num_threads())\n" for line in code.splitlines())
    out = subprocess.run([sys.executable, "-c", "import numba, auv3d\n" + prog],
                         capture_output=True, text=True, env=e, timeout=120)  # fmt: skip
    return " ".join(out.stdout.split()) + out.stderr.strip()[-300:]


@pytest.mark.skipif(len(__import__("os").sched_getaffinity(0)) < 2, reason="needs 2 CPUs")
def test_library_applies_the_cli_thread_rule_and_can_be_overridden():
    # One interpreter for the calls without an environment variable: each call applies the
    # rule again (the CPUs: 2) after numba was set to 1, and `threads=` overrides it
    set_one = "numba.set_num_threads(1); "
    assert _threads_after(
        set_one + "auv3d.make_vec(2)\n"
        + set_one + "auv3d.make()\n"
        + set_one + "import gymnasium as g; g.make_vec('auv3d/PathColav3d-v0', 2)\n"
        + "auv3d.make_vec(2, threads=1)"
    ) == "2 2 2 1"  # fmt: skip
    assert _threads_after("auv3d.make_vec(2)", {"AUV3D_THREADS": "1"}) == "1"
    err = _threads_after("auv3d.make_vec(2)", {"AUV3D_THREADS": "many"})
    assert "AUV3D_THREADS must be an integer" in err
