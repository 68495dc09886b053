"""The env kernel drives the vehicle exactly as the simulator does for the same commands, and
its parallel and serial compilations agree bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

import auv3d.envs.core as core_mod
from auv3d.envs.config import EnvConfig
from auv3d.envs.core import PARALLEL_MIN_ENVS, AUVBatch
from auv3d.sim.simulator import Simulator


def _batch(n, scenario="advanced", seed=300, config=None):
    core = AUVBatch(n, scenario, config=config)
    for i in range(n):
        core.seed_env(i, seed + i)
        core.reset_env(i)
    return core


@pytest.mark.parametrize("parallel", [False, True])
def test_env_steps_match_the_simulator_for_the_same_fin_commands(parallel, monkeypatch):
    monkeypatch.setattr(core_mod, "get_num_threads", lambda: 2)  # the parallel kernel runs
    n = PARALLEL_MIN_ENVS  # even where numba has one thread
    core = _batch(n)
    core._parallel = parallel
    sim = Simulator([sc.path for sc in core.scenarios])
    for i, sc in enumerate(core.scenarios):
        sim.reset(i, sc.x0, current=sc.current, current_params=sc.current_params)
    fin_max = sim.model.params.fin_max
    rng = np.random.default_rng(1)
    for _ in range(20):
        a = rng.uniform(-1, 1, (n, 2))
        core.step(a)
        sim.step(a * fin_max)
        np.testing.assert_array_equal(core.sim.fins, sim.fins)
        np.testing.assert_array_equal(core.sim.x, sim.x)
    assert np.abs(sim.fins).min() > 0  # the commands did reach the fins
    assert np.all(core.steps == 20)
    used = core_mod._step_parallel if parallel else core_mod._step_serial
    assert used in core._entries


NOISY = {"version": "v1", "sensors": {"noise": 1.0, "sonar_latency": True},
         "observation": {"altitude": True}}  # fmt: skip


@pytest.mark.parametrize("config", [None, NOISY], ids=["exact", "noisy"])
def test_parallel_and_serial_kernels_agree_on_every_output(monkeypatch, config):
    """Both compilations in one process, on a level with obstacles and a noisy current, with
    exact sensing and with every sensor model on (their counter-based draws are made inside
    the parallel loop): every per-env output the step writes is the same to the bit."""
    monkeypatch.setattr(core_mod, "get_num_threads", lambda: 2)
    n = PARALLEL_MIN_ENVS
    cfg = None if config is None else EnvConfig().replace(**config)
    runs = []
    for parallel in (True, False):
        core = _batch(n, "expert", seed=1000, config=cfg)
        core._parallel = parallel
        acts = np.random.default_rng(3).uniform(-1, 1, (30, n, 2))
        for t in range(30):
            core.step(acts[t])
        runs.append(core)
    par, ser = runs
    for name in ("obs", "reward", "terms", "steps", "stats", "flags", "reason", "clearance"):
        np.testing.assert_array_equal(getattr(par.arrays, name), getattr(ser.arrays, name))
    np.testing.assert_array_equal(par.sim.x, ser.sim.x)
    np.testing.assert_array_equal(par.sonar.pooled, ser.sonar.pooled)
    np.testing.assert_array_equal(par.nav.p_est, ser.nav.p_est)
    np.testing.assert_array_equal(par.altimeter.altitude, ser.altimeter.altitude)
    assert np.all(par.steps == 30) and np.any(par.reward != 0)
