"""The parallel and the serial compilation of the env step agree step for step.

Batches of at least PARALLEL_MIN_ENVS environments run the parallel kernel; smaller ones the
serial one. Both used to share one numba cache file, so whichever compiled first served both,
which hid a parallel compilation that dropped the step's writes to steps, reward and fin
commands (the episode never advanced). They now have cache files of their own, and this test
runs both in one process."""

from __future__ import annotations

import numpy as np
import pytest

from auv3d.envs.config import EnvConfig
from auv3d.envs.core import PARALLEL_MIN_ENVS, AUVBatch


def _run(n, config, steps=30):
    b = AUVBatch(n, "expert", config=config)
    for i in range(n):
        b.seed_env(i, 1000 + i)
        b.reset_env(i)
    acts = np.random.default_rng(3).uniform(-1, 1, (steps, PARALLEL_MIN_ENVS, 2))[:, :n]
    out = []
    for t in range(steps):
        b.step(acts[t])
        out.append(
            [
                a[:2].copy()
                for a in (
                    b.obs,
                    b.reward,
                    b.steps,
                    b.sim.x,
                    b.clearance,
                    b.stats,
                    b.flags,
                    b.terms,
                    b.arrays.reason,
                )
            ]
        )
    return b, out


@pytest.mark.parametrize("noise", [0.0, 1.0])
def test_parallel_batch_equals_serial_batch(noise):
    cfg = EnvConfig().replace(sensors={"noise": noise})
    par, a = _run(PARALLEL_MIN_ENVS, cfg)
    ser, b = _run(2, cfg)
    assert par._parallel and not ser._parallel
    assert np.all(par.steps == 30) and np.all(par.arrays.fin_cmd != 0)
    for got, want in zip(a, b, strict=True):
        for g, w in zip(got, want, strict=True):
            assert np.array_equal(g, w)


def test_parallel_batch_records_why_episodes_end():
    # deadend with the fins at rest: the vehicle flies into the wall (a collision)
    for n in (2, PARALLEL_MIN_ENVS):
        b = AUVBatch(n, "deadend")
        for i in range(n):
            b.seed_env(i, i)
            b.reset_env(i)
        for _ in range(2000):
            b.step(np.zeros((n, 2)))
            if b.flags[0, 2]:
                break
        assert b.end_reason(0) == "collision", n
